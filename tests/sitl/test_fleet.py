"""``uavm-sitl fleet N``: real vehicles on PX4's multi-instance ports, flown by MAVSDK, seen on one Zenoh router.

The fleet's first instance is one whose ports are all free now (``--base-instance``,
:func:`~uavm_sitl.orchestration.fleet.layout.free_base_instance`); MAVSDK listens on each
instance's API port (14540+N) before the fleet starts. Waits are on readiness lines and in
simulation time (:mod:`tests.sitl.mavsdk_support`); the fleet runs in its own process group,
killed whatever the outcome.
"""

from __future__ import annotations

import asyncio
import contextlib
import json
import os
import queue
import re
import signal
import subprocess
import sys
import threading
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import pytest

from uavm_sitl.contracts.errors import UavmError
from uavm_sitl.contracts.params import PARAMETERS
from uavm_sitl.orchestration.cli import main
from uavm_sitl.orchestration.fleet.layout import fleet_layout, free_base_instance, render_table
from uavm_sitl.transport import ports
from uavm_sitl.transport.zenoh_client import open_session

from .mavsdk_support import Recorder, SimClock, discover, free_api_port
from .test_zenoh_access import _free_port

READY_WALL_S = 90.0  # wall: three vehicles import Pinocchio at once on a shared machine
STOP_WALL_S = 30.0  # wall: SIGTERM to the fleet's exit
#: wall: the safety net of each wait in flight; three vehicles at --speed max share two cores with everything
#: else, so a second of simulation time can take several of wall time (MAVSDK then even misses heartbeats)
FLIGHT_WALL_S = 120.0
TAKEOFF_ALT_M = float(PARAMETERS["MIS_TAKEOFF_ALT"].default)


@dataclass
class Fleet:
    """A running ``uavm-sitl fleet`` process (its own process group), its table and its stderr file."""

    process: subprocess.Popen[str]
    stderr_path: Path
    output: list[str]

    def stderr(self) -> str:
        return self.stderr_path.read_text()


@dataclass
class _Member:
    """What :mod:`tests.sitl.mavsdk_support` needs of a vehicle: its system id, a process to watch, a description."""

    system_id: int
    proc: subprocess.Popen[str]
    fleet: Fleet

    def describe(self) -> str:
        return f"fleet {'running' if self.proc.poll() is None else f'exited {self.proc.returncode}'}: {self.fleet.stderr()[-1500:]}"


@contextlib.contextmanager
def running_fleet(tmp_path: Path, *args: str) -> Iterator[Fleet]:
    """``uavm-sitl fleet *args`` until its readiness line; its whole process group killed on exit."""
    stderr_path = tmp_path / "fleet.stderr"
    cmd = [sys.executable, "-m", "uavm_sitl.orchestration.cli", "fleet", *args, "--out", str(tmp_path / "logs")]
    with stderr_path.open("w") as stderr:
        process = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=stderr, text=True, start_new_session=True)
    fleet = Fleet(process, stderr_path, [])
    lines: queue.Queue[str] = queue.Queue()
    threading.Thread(target=lambda: [lines.put(x) for x in process.stdout or ()] + [lines.put("")], daemon=True).start()
    try:
        deadline = time.monotonic() + READY_WALL_S
        while not (fleet.output and fleet.output[-1].startswith("uavm-sitl fleet ready")):
            try:
                line = lines.get(timeout=max(0.0, deadline - time.monotonic()))
            except queue.Empty:
                raise AssertionError(f"fleet not ready: {fleet.output} {fleet.stderr()}") from None
            assert line, f"fleet exited {process.wait()}: {fleet.stderr()}"
            fleet.output.append(line.rstrip("\n"))
        yield fleet
    finally:
        with contextlib.suppress(ProcessLookupError):
            os.killpg(process.pid, signal.SIGKILL)  # the fleet and every vehicle it started
        process.wait(timeout=STOP_WALL_S)
        if process.stdout is not None:
            process.stdout.close()


def stop_fleet(fleet: Fleet) -> int:
    """SIGTERM the fleet; its exit code once it has stopped every process it started (none is left in its group)."""
    fleet.process.send_signal(signal.SIGTERM)
    code = fleet.process.wait(timeout=STOP_WALL_S)
    with pytest.raises(ProcessLookupError):
        os.killpg(fleet.process.pid, 0)  # the group is empty: every vehicle and the router have exited
    return code


def _rtf(stderr: str) -> dict[int, float]:
    """Each vehicle's real-time factor, from the fleet's closing lines."""
    return {int(m[1]): float(m[2]) for m in re.finditer(r"vehicle (\d+) exit 0: .*real-time factor ([\d.]+)", stderr)}


# --- three vehicles, MAVSDK on each, one Zenoh subscriber ------------------------------------------
async def _listening(port: int) -> tuple[Any, Any]:
    from mavsdk.asyncio import ComponentType, Configuration, Mavsdk

    config = Configuration.create_with_component_type(ComponentType.GROUND_STATION)
    mavsdk = Mavsdk(config)
    try:
        await mavsdk.add_any_connection(f"udpin://0.0.0.0:{port}")
    except BaseException:
        mavsdk.destroy()
        raise
    return mavsdk, config


async def _until(clock: SimClock, cond: Callable[[], object], within_s: float, what: str) -> float:
    """:meth:`SimClock.until` with the fleet's wall-clock net: three vehicles share the machine's cores."""
    deadline_ms, wall_deadline = clock.now_ms + within_s * 1000.0, time.monotonic() + FLIGHT_WALL_S
    while not cond():
        assert clock.now_ms <= deadline_ms, f"{what}: not within {within_s} s of simulation time"
        assert time.monotonic() < wall_deadline, f"{what}: stalled at t = {clock.now_s:.3f} s"
        await clock._next_tick()
    return clock.now_s


async def _take_off(drone: Any) -> float:
    """Arm and take off; the simulation time at which the vehicle holds in the air near MIS_TAKEOFF_ALT."""
    from mavsdk.asyncio.plugins.telemetry import FlightMode, LandedState

    async with SimClock(drone) as clock, \
            Recorder(clock, drone.telemetry.subscribe_health()) as health, \
            Recorder(clock, drone.telemetry.subscribe_landed_state()) as landed, \
            Recorder(clock, drone.telemetry.subscribe_flight_mode()) as mode, \
            Recorder(clock, drone.telemetry.subscribe_position()) as position:  # fmt: skip
        await _until(clock, lambda: health.latest is not None and health.latest.is_armable, 30.0, "ready to arm")
        await drone.action.arm()
        await drone.action.takeoff()

        def up() -> bool:
            pos = position.latest
            return (landed.latest == LandedState.IN_AIR and mode.latest == FlightMode.HOLD and pos is not None
                    and abs(pos.relative_altitude_m - TAKEOFF_ALT_M) < 0.3)  # fmt: skip

        return await _until(clock, up, 30.0, f"system {drone.system_id} holding at {TAKEOFF_ALT_M} m")


async def _fly_all(fleet: Fleet, sysids: list[int], mavsdks: list[tuple[Any, Any]]) -> list[float]:
    drones = [await discover(m, c, _Member(s, fleet.process, fleet)) for s, (m, c) in zip(sysids, mavsdks, strict=True)]
    return list(await asyncio.gather(*(_take_off(d) for d in drones)))


def test_three_vehicles_each_fly_a_takeoff_through_its_own_port_and_one_zenoh_subscriber_sees_all(tmp_path: Path) -> None:
    base, gcs_port, router = free_base_instance(3), free_api_port(), f"tcp/127.0.0.1:{_free_port()}"
    slots = fleet_layout(3, base, gcs_port, router)
    sysids = [s.system_id for s in slots]
    mavsdks = [asyncio.run(_listening(s.api_remote)) for s in slots]  # bound before the vehicles send there
    seen: set[int] = set()
    lock = threading.Lock()

    def on_sample(sample: Any) -> None:
        with lock:
            seen.add(int(str(sample.key_expr).split("/")[1]))

    try:
        with running_fleet(tmp_path, "3", "--base-instance", str(base), "--gcs-port", str(gcs_port), "--router", router,
                           "--speed", "max", "--start", "ground", "--set", "SIM_SENSED=0") as fleet:  # fmt: skip
            assert "\n".join(fleet.output[:-1]) == render_table(slots)
            assert f"system ids {sysids[0]}..{sysids[-1]}" in fleet.output[-1]
            session = open_session(router, mode="client")
            try:
                subscriber = session.declare_subscriber("uavm/**", on_sample)
                times = asyncio.run(asyncio.wait_for(_fly_all(fleet, sysids, mavsdks), 2 * FLIGHT_WALL_S))
                assert all(t > 0 for t in times)
                subscriber.undeclare()
            finally:
                session.close()
            assert seen == set(sysids)
            assert stop_fleet(fleet) == 0
            rtf = _rtf(fleet.stderr())
            assert set(rtf) == set(sysids), fleet.stderr()
            print(f"fleet of 3 at --speed max: real-time factors {rtf}")
    finally:
        for mavsdk, _ in mavsdks:
            mavsdk.destroy()


# --- a vehicle that dies stops the fleet --------------------------------------------------------------
def _child_pids(pid: int) -> list[int]:
    return [int(p) for p in Path(f"/proc/{pid}/task/{pid}/children").read_text().split()]


def _monitor_once(gcs_port: int, sysid: int) -> dict[str, Any]:
    """``uavm-gcs monitor --sysid`` on the fleet's shared GCS port for 1 s of simulation time: its JSON snapshot."""
    cmd = [sys.executable, "-m", "gcs.cli", "monitor", "--connect", f"udpin://127.0.0.1:{gcs_port}", "--sysid", str(sysid),
           "--once", "--json", "--duration", "1", "--timeout", "30"]  # fmt: skip
    done = subprocess.run(cmd, capture_output=True, text=True, timeout=60)
    assert done.returncode == 0, done.stderr
    return dict(json.loads(done.stdout.splitlines()[-1]))


def test_a_monitor_follows_one_system_id_and_a_vehicle_that_dies_stops_the_fleet(tmp_path: Path) -> None:
    base, gcs_port = free_base_instance(2), free_api_port()
    with running_fleet(tmp_path, "2", "--base-instance", str(base), "--gcs-port", str(gcs_port),
                       "--set", "SIM_SENSED=0") as fleet:  # fmt: skip
        assert f"tcp/127.0.0.1:{ports.ZENOH_BASE_PORT + base + 1}" in fleet.output[2]  # peers: each its own endpoint
        snapshot = _monitor_once(gcs_port, base + 2)  # the second vehicle, where both send; Zenoh at its default
        assert (snapshot["link"]["sysid"], snapshot["zenoh"]["status"]) == (base + 2, "connected"), snapshot
        assert all(stream["samples"] > 0 for stream in snapshot["zenoh"]["streams"])
        victim = next(p for p in _child_pids(fleet.process.pid)
                      if f"--instance\0{base + 1}\0" in Path(f"/proc/{p}/cmdline").read_text())  # fmt: skip
        os.kill(victim, signal.SIGKILL)
        assert fleet.process.wait(timeout=STOP_WALL_S) == 1
        stderr = fleet.stderr()
        assert f"vehicle {base + 2} exited with code -9" in stderr and "stopping the fleet" in stderr
        assert f"vehicle {base + 1} exit 0" in stderr  # the other one was stopped cleanly
        with pytest.raises(ProcessLookupError):
            os.killpg(fleet.process.pid, 0)


# --- usage ----------------------------------------------------------------------------------------------
@pytest.mark.parametrize(("args", "message"), [
    (["0"], "1..64 vehicles"),
    (["3", "--base-instance", "253"], "do not fit"),
    (["2", "--gcs-port", "14540"], "one of the fleet's own link ports"),
    (["2", "--speed", "fast"], "speed"),
    (["2", "--set", "NOPE=1"], "NOPE"),
    (["2", "--env", "moon"], "--env"),
])  # fmt: skip
def test_bad_usage_is_one_line_and_exit_2(args: list[str], message: str, capsys: pytest.CaptureFixture[str],
                                          tmp_path: Path) -> None:  # fmt: skip
    assert main(["fleet", *args, "--out", str(tmp_path / "never")]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and message in err, err
    assert not (tmp_path / "never").exists()


def test_the_layout_is_px4s_offset_by_instance() -> None:
    slot = fleet_layout(2, 5)[1]
    assert (slot.system_id, slot.gcs_local, slot.api_local, slot.api_remote) == (7, 18576, 14586, 14546)
    assert slot.zenoh == "tcp/127.0.0.1:7453" and slot.gcs_port == 14550
    assert fleet_layout(1, 0, 14550, "tcp/127.0.0.1:7447")[0].vehicle_args()[-4:] == [
        "--zenoh-mode", "client", "--zenoh-connect", "tcp/127.0.0.1:7447"]  # fmt: skip
    with pytest.raises(UavmError):
        fleet_layout(1, 255)
