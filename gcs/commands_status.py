"""``uavm-gcs status``: one snapshot of the vehicle from MAVLink (MAVSDK) and Zenoh, then exit.

MAVLink: flight mode, armed, landed state, LOCAL_POSITION_NED (relative to home), ATTITUDE,
HOME_POSITION, battery, health (MAVSDK telemetry), UAVM_EE_STATE and MISSION_CURRENT
(mavlink_direct with the UAV-M dialect), all collected at once for at most
:data:`COLLECT_SIM_S` of simulation time (HEARTBEAT, SYS_STATUS and BATTERY_STATUS come at
1 Hz); what did not arrive is shown as n/a. Zenoh: one ``uavm/<sysid>/passivity`` sample
(:mod:`uavm_sitl.transport.zenoh_client`) from the vehicle's endpoint (``--zenoh`` or the
per-instance default), read on a thread meanwhile; an unreachable Zenoh is reported in
the output, not an error. Output: a rich table on a terminal, plain text otherwise or
with ``--plain``, JSON with ``--json``.
"""

from __future__ import annotations

import argparse
import asyncio
import json
import sys
from typing import Any

from gcs.commands_logic import px4_label
from gcs.commands_view import (
    EeState,
    Passivity,
    VehicleStatus,
    status_lines,
    status_rich,
)
from gcs.endpoints import vehicle_zenoh_endpoint
from gcs.errors import VehicleFailed
from gcs.link import Link, Watch
from uavm_sitl.contracts.errors import UavmError

#: Simulation seconds to collect telemetry for (the slowest streams are 1 Hz).
COLLECT_SIM_S = 2.5
#: Wall seconds to connect to Zenoh and to wait for one passivity sample.
ZENOH_CONNECT_S = 1.5
ZENOH_SAMPLE_S = 2.0

_HEALTH_FLAGS = {
    "is_gyrometer_calibration_ok": "gyro", "is_accelerometer_calibration_ok": "accelerometer",
    "is_magnetometer_calibration_ok": "magnetometer", "is_local_position_ok": "local position",
    "is_global_position_ok": "global position", "is_home_position_ok": "home position", "is_armable": "armable",
}  # fmt: skip


def read_passivity(endpoint: str, system_id: int, credentials: Any = None) -> Passivity:
    """One passivity sample of vehicle ``system_id`` at Zenoh ``endpoint`` (blocking); UavmError if none."""
    from uavm_sitl.contracts.protocol.zenoh_schema import Kind, PassivitySample
    from uavm_sitl.transport.zenoh_client import TelemetryStream, open_session

    session = open_session(endpoint, timeout_s=ZENOH_CONNECT_S, credentials=credentials)
    try:
        with TelemetryStream(session, system_id, kinds=(Kind.PASSIVITY,), maxsize=64) as stream:
            try:
                sample = stream.get(timeout=ZENOH_SAMPLE_S)
            except TimeoutError:
                raise UavmError(f"no passivity sample within {ZENOH_SAMPLE_S:g} s") from None
    finally:
        session.close()
    assert isinstance(sample, PassivitySample)
    return Passivity(sample.t, sample.E_obs_z, sample.E_obs_w, sample.D_z_pc, sample.D_w_pc, sample.port_energy_th,
                     sample.port_energy_uav, sample.port_energy_m, sample.port_energy_m_spring_damper,
                     bool(sample.pc_z_active), bool(sample.pc_w_active))  # fmt: skip


async def _zenoh(status: VehicleStatus, endpoint: str, credentials: Any = None) -> None:
    try:
        status.passivity = await asyncio.to_thread(read_passivity, endpoint, status.system_id, credentials)
    except UavmError as exc:
        status.zenoh_error = str(exc).split(" at /", 1)[0]  # zenoh's errors end in its Rust source location


def _latest_fields(link: Link, name: str) -> Watch[dict[str, Any]]:
    return link.watch(link.messages(name))


async def collect(link: Link, zenoh: str | None, zenoh_credentials: Any = None) -> VehicleStatus:
    """A :class:`VehicleStatus` of the vehicle on ``link``."""
    await link.dialect()
    clock = await link.clock()
    tel = link.telemetry
    status = VehicleStatus(link.system_id, link.url, zenoh_endpoint=vehicle_zenoh_endpoint(link.system_id, zenoh))
    zenoh_task = asyncio.ensure_future(_zenoh(status, status.zenoh_endpoint, zenoh_credentials))
    watches: dict[str, Watch[Any]] = {
        "mode": link.watch(tel.subscribe_flight_mode()), "armed": link.watch(tel.subscribe_armed()),
        "landed": link.watch(tel.subscribe_landed_state()), "pv": link.watch(tel.subscribe_position_velocity_ned()),
        "attitude": link.watch(tel.subscribe_attitude_euler()), "home": link.watch(tel.subscribe_home()),
        "battery": link.watch(tel.subscribe_battery()), "health": link.watch(tel.subscribe_health()),
        "health_ok": link.watch(tel.subscribe_health_all_ok()), "ee": _latest_fields(link, "UAVM_EE_STATE"),
        "mission": _latest_fields(link, "MISSION_CURRENT"),
    }  # fmt: skip
    try:
        await clock.until(lambda: all(w.count for w in watches.values()), COLLECT_SIM_S, lambda: "")
    except VehicleFailed:
        pass  # shown as n/a
    await zenoh_task
    _fill(status, {k: w.latest for k, w in watches.items()})
    status.sim_s = clock.now_s
    return status


def _fill(status: VehicleStatus, got: dict[str, Any]) -> None:
    if got["mode"] is not None:
        status.mode = px4_label(got["mode"].name)
    status.armed = got["armed"]
    status.landed = None if got["landed"] is None else got["landed"].name
    if (pv := got["pv"]) is not None:
        status.position_ned = (pv.position.north_m, pv.position.east_m, pv.position.down_m)
        status.velocity_ned = (pv.velocity.north_m_s, pv.velocity.east_m_s, pv.velocity.down_m_s)
    if (a := got["attitude"]) is not None:
        status.attitude_frd_deg = (a.roll_deg, a.pitch_deg, a.yaw_deg)
    if (h := got["home"]) is not None:
        status.home = (h.latitude_deg, h.longitude_deg, h.absolute_altitude_m)
    if (b := got["battery"]) is not None:
        status.battery_v, status.battery_pct = b.voltage_v, b.remaining_percent
    if (health := got["health"]) is not None:
        status.health_failing = [label for flag, label in _HEALTH_FLAGS.items() if getattr(health, flag, True) is False]
    status.health_ok = got["health_ok"]
    if (ee := got["ee"]) is not None:
        pose = tuple(float(ee[k]) for k in ("x", "y", "z", "roll", "pitch", "yaw"))
        status.ee = EeState(pose, bool(ee["contact"]), (float(ee["force_x"]), float(ee["force_y"]), float(ee["force_z"])))  # type: ignore[arg-type]
    if (m := got["mission"]) is not None:
        status.mission = (int(m["seq"]), int(m["total"]), int(m.get("mission_state", 0)))


async def run_status(args: argparse.Namespace) -> int:
    async with Link(args.connect, args.timeout) as link:
        status = await collect(link, args.zenoh, getattr(args, "zenoh_auth", None))
    if args.json:
        print(json.dumps(status.as_json(), indent=2))
    elif sys.stdout.isatty() and not args.plain:
        from rich.console import Console

        Console().print(status_rich(status))
    else:
        print("\n".join(status_lines(status)))
    return 0
