"""A mission flown by a real ``firmware-sim`` process: uploaded with pymavlink, started with DO_SET_MODE 1/4/4;
and MAVSDK's mission_raw (upload, download, set current, start, progress, clear) against the same process.

Waits are in simulation time (the vehicle's ``time_boot_ms``) with a wall-clock
safety net (tests/sitl/conftest.py). Needs the mission service and the executor
wired into the node (MISSION_* answered, AUTO.MISSION flown, MISSION_CURRENT streamed,
MISSION_ITEM_REACHED sent).
"""

from __future__ import annotations

import math
from collections.abc import Iterator
from typing import Any

import pytest
from pymavlink import mavutil

from firmware_sim.core.flight.mission import MavCmd, MavFrame, MissionItem
from uavm_sitl.contracts.geodesy import Home
from uavm_sitl.contracts.protocol.dialect import load_dialect
from uavm_sitl.contracts.protocol.mission_items import ItemFields

from .conftest import Sim, start_sim, stop_sim
from .mavsdk_support import (
    Drone,
    Recorder,
    SimClock,
    connected_drone,
    mavsdk_test,
    within_wall,
)

d = load_dialect()
HOME = Home()  # the node's default --home
REL = MavFrame.GLOBAL_RELATIVE_ALT_INT
MISSION_MODE = (1, 4, 4)  # DO_SET_MODE: custom mode enabled, PX4 AUTO (4), MISSION (4)
AUTO_MISSION = (4 << 24) | (4 << 16)
EE_POSE = (0.45, 0.05, -0.7, 0.0, 0.1, 0.0)  # x_e^des in {f}: reachable (see test_flight_modes.py)


def latlon(east: float, north: float) -> tuple[int, int]:
    g = HOME.geodetic_from_enu(east, north, 0.0)
    return round(g.lat_deg * 1e7), round(g.lon_deg * 1e7)


def mission(up: float) -> list[MissionItem]:
    """Fly 2 m east and hold 1 s, move the end-effector and hold 2 s, fly back, land."""
    x1, y1 = latlon(2.0, 0.0)
    x0, y0 = latlon(0.0, 0.0)
    x, y, z, roll, pitch, yaw = EE_POSE
    return [
        MissionItem(0, REL, MavCmd.NAV_WAYPOINT, 1, 1, 1.0, 0.3, 0.0, math.nan, x1, y1, up),
        MissionItem(1, MavFrame.MISSION, MavCmd.UAVM_EE_SETPOINT, 0, 1, 2.0, roll, pitch, yaw, round(x * 1e4), round(y * 1e4), z),
        MissionItem(2, REL, MavCmd.NAV_WAYPOINT, 0, 1, 0.0, 0.3, 0.0, math.nan, x0, y0, up),
        MissionItem(3, REL, MavCmd.NAV_LAND, 0, 1, 0.0, 0.0, 0.0, math.nan, 0, 0, 0.0),
    ]


@pytest.fixture
def fast_sim() -> Iterator[Sim]:
    s = start_sim(speed="max")
    try:
        yield s
    finally:
        stop_sim(s)


def upload(sim: Sim, items: list[MissionItem]) -> Any:
    """pymavlink upload: MISSION_COUNT, a MISSION_ITEM_INT per MISSION_REQUEST_INT; returns the MISSION_ACK."""
    sim.mav.mav.mission_count_send(sim.sysid, 1, len(items), 0)
    for _ in range(len(items)):
        request = sim.wait_for("MISSION_REQUEST_INT", 3.0)
        sim.mav.mav.mission_item_int_send(sim.sysid, 1, *items[request.seq].raw)
    return sim.wait_for("MISSION_ACK", 3.0)


def test_a_mission_flies_through_its_items_in_simulation_time(fast_sim: Sim) -> None:
    sim = fast_sim
    start = sim.wait_for("GLOBAL_POSITION_INT")
    up = start.relative_alt / 1000.0
    items = mission(up)
    ack = upload(sim, items)
    assert ack.type == d.MAV_MISSION_ACCEPTED
    current = sim.wait_for("MISSION_CURRENT", 3.0)
    assert (current.seq, current.total) == (0, len(items))

    ack = sim.command_long(d.MAV_CMD_DO_SET_MODE, *MISSION_MODE, attempts=3)
    assert ack.result == d.MAV_RESULT_ACCEPTED, sim.texts()
    sim.wait_for("HEARTBEAT", 2.0, lambda m: m.custom_mode == AUTO_MISSION)

    reached: dict[int, int] = {}  # seq -> simulation time (ms) it was first reported
    currents: list[int] = []
    ee_x_at_reached: float | None = None
    last_ee_x = math.nan

    def watch(m: Any) -> bool:
        nonlocal ee_x_at_reached, last_ee_x
        kind = m.get_type()
        if kind == "UAVM_EE_STATE":
            last_ee_x = m.x
        elif kind == "MISSION_ITEM_REACHED" and m.seq not in reached:
            reached[m.seq] = sim.sim_ms
            if m.seq == 1:
                ee_x_at_reached = last_ee_x
        elif kind == "MISSION_CURRENT" and (not currents or currents[-1] != m.seq):
            currents.append(m.seq)
        return False

    sim_limit_ms = sim.sim_ms + 60_000
    while len(items) - 1 not in reached:
        assert sim.sim_ms < sim_limit_ms, f"mission not done in 60 s of simulation time: reached {reached}, {sim.texts()}"
        sim.collect(1.0, watch)
    assert list(reached) == [0, 1, 2, 3], reached
    assert currents == sorted(currents) and currents[0] == 0 and currents[-1] == 3
    hold_ms = reached[1] - reached[0]
    assert 2000 - 50 <= hold_ms <= 2000 + 1500  # the EE item's hold, counted in simulation time
    assert ee_x_at_reached is not None and abs(ee_x_at_reached - EE_POSE[0]) < 0.05  # the arm went there
    done = sim.wait_for("MISSION_CURRENT", 3.0, lambda m: m.mission_state == d.MISSION_STATE_COMPLETE)
    assert done.total == len(items)
    sim.wait_for("EXTENDED_SYS_STATE", 5.0, lambda m: m.landed_state == d.MAV_LANDED_STATE_ON_GROUND)


def test_set_current_before_the_start_skips_items(fast_sim: Sim) -> None:
    sim = fast_sim
    up = sim.wait_for("GLOBAL_POSITION_INT").relative_alt / 1000.0
    items = mission(up)
    assert upload(sim, items).type == d.MAV_MISSION_ACCEPTED
    sim.mav.mav.mission_set_current_send(sim.sysid, 1, 2)
    echo = sim.wait_for("MISSION_CURRENT", 2.0, lambda m: m.seq == 2)
    assert echo.total == len(items)
    sim.command_long(d.MAV_CMD_DO_SET_MODE, *MISSION_MODE, attempts=3)
    first = sim.wait_for("MISSION_ITEM_REACHED", 20.0)
    assert first.seq == 2


def test_download_from_the_process_returns_the_upload(fast_sim: Sim) -> None:
    sim = fast_sim
    items = mission(3.0)
    assert upload(sim, items).type == d.MAV_MISSION_ACCEPTED
    sim.mav.mav.mission_request_list_send(sim.sysid, 1, 0)
    assert sim.wait_for("MISSION_COUNT", 3.0).count == len(items)
    got = []
    for seq in range(len(items)):
        sim.mav.mav.mission_request_int_send(sim.sysid, 1, seq, 0)
        got.append(sim.wait_for("MISSION_ITEM_INT", 3.0, lambda m, s=seq: m.seq == s))
    sim.mav.mav.mission_ack_send(sim.sysid, 1, d.MAV_MISSION_ACCEPTED, 0)
    for msg, item in zip(got, items, strict=True):
        assert (msg.frame, msg.command, msg.x, msg.y, msg.autocontinue) == (item.frame, item.command, item.x, item.y, 1)
        assert msg.param1 == pytest.approx(item.param1) and msg.z == pytest.approx(item.z)


def test_auto_mission_without_a_mission_is_refused(fast_sim: Sim) -> None:
    ack = fast_sim.command_long(d.MAV_CMD_DO_SET_MODE, *MISSION_MODE, attempts=3)
    assert ack.result == d.MAV_RESULT_DENIED
    assert any("mission" in t.lower() for t in fast_sim.texts())


def test_a_client_re_sending_mission_count_keeps_others_out_only_until_mis_xfer_max() -> None:
    """A hostile client (system 66) restarts its upload every 2 s; MIS_XFER_MAX = 5 s lets the fixture's client in."""
    sim = start_sim("--set", "MIS_XFER_MAX=5")
    hostile = mavutil.mavlink_connection(f"udpout:127.0.0.1:{sim.vehicle.layout.gcs_local}", source_system=66)
    try:
        items = mission(3.0)
        first_ms = sim.sim_ms
        next_hostile_ms, next_try_ms = first_ms, first_ms + 500
        refused, accepted_ms, uploading = 0, None, False
        while accepted_ms is None:
            assert sim.sim_ms - first_ms < 10_000, f"kept out for 10 s of simulation time ({refused} refusals)"
            if sim.sim_ms >= next_hostile_ms:
                hostile.mav.mission_count_send(sim.sysid, 1, 3, 0)
                next_hostile_ms += 2000
            if sim.sim_ms >= next_try_ms and not uploading:
                sim.mav.mav.mission_count_send(sim.sysid, 1, len(items), 0)
                next_try_ms += 1000
            msg = sim.recv()
            if msg is None or getattr(msg, "target_system", None) != 245:  # the vehicle's answers to the hostile come here too
                continue
            if msg.get_type() == "MISSION_REQUEST_INT":
                uploading = True
                sim.mav.mav.mission_item_int_send(sim.sysid, 1, *items[msg.seq].raw)
            elif msg.get_type() == "MISSION_ACK" and msg.type == d.MAV_MISSION_ERROR:
                refused += 1
            elif msg.get_type() == "MISSION_ACK":
                assert msg.type == d.MAV_MISSION_ACCEPTED
                accepted_ms = sim.sim_ms
        assert refused >= 3  # "another transfer is in progress", as long as the hostile held it
        assert accepted_ms - first_ms <= 5000 + 1000 + 300  # MIS_XFER_MAX, one retry interval, the links' latency
        sim.collect(0.2)
        assert any("cancelled: it took longer than MIS_XFER_MAX = 5 s" in t for t in sim.texts())
    finally:
        hostile.close()
        stop_sim(sim)


# --- MAVSDK mission_raw ------------------------------------------------------------------------------
@pytest.fixture
def drone() -> Iterator[Drone]:
    with connected_drone() as d:
        yield d


def _raw_bits(item: Any) -> object:
    """A mission_raw MissionItem's fields as MISSION_ITEM_INT carries them (float32 bits: NaN compares equal)."""
    return ItemFields.from_message(item).wire_key()


@mavsdk_test
async def test_mavsdk_mission_raw_works_unchanged(drone: Drone) -> None:
    from mavsdk.asyncio.plugins.mission_raw import MissionItem as RawItem
    from mavsdk.asyncio.plugins.mission_raw import MissionRawAsync

    raw = MissionRawAsync(drone.system)
    try:
        items = [RawItem(*item.raw) for item in mission(3.0)[:3]]  # no landing: the vehicle keeps hovering
        await within_wall(raw.upload_mission(items), "mission_raw upload")
        got = await within_wall(raw.download_mission(), "mission_raw download")
        assert [_raw_bits(i) for i in got] == [_raw_bits(i) for i in items]
        await within_wall(raw.set_current_mission_item(1), "mission_raw set current")
        async with SimClock(drone) as clock, Recorder(clock, raw.subscribe_mission_progress()) as progress:
            await within_wall(raw.start_mission(), "mission_raw start")
            await progress.first(30.0, "mission progress at the last item", lambda p: p.current == 2)
            assert all(p.current >= 1 for p in progress.since(0.0))  # item 0 was skipped
            deadline_s = clock.now_s + 30.0
            while not await within_wall(raw.is_mission_finished(), "is_mission_finished"):
                assert clock.now_s < deadline_s, "mission not finished within 30 s of simulation time"
                await clock.sleep(0.2)
        await within_wall(raw.clear_mission(), "mission_raw clear")
        assert list(await within_wall(raw.download_mission(), "download after clear")) == []
    finally:
        raw.destroy()
