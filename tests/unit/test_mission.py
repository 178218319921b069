"""Mission items, their validation and the executor, on scripted NavState sequences (no I/O)."""

from __future__ import annotations

import math
from dataclasses import replace

import pytest

from firmware_sim.core.flight.mission import (
    EMPTY_MISSION,
    EndEffector,
    FlyTo,
    Hold,
    Land,
    MavCmd,
    MavFrame,
    Mission,
    MissionExecutor,
    MissionItem,
    MissionRejected,
    NavState,
    ReturnToLaunch,
    SetSpeed,
    Takeoff,
    parse_item,
    validate_mission,
    xy_scale,
)
from uavm_sitl.contracts.errors import ProtocolError
from uavm_sitl.contracts.geodesy import Home
from uavm_sitl.contracts.protocol.enums import MavMissionResult
from uavm_sitl.contracts.protocol.mission_items import (
    INT32_MAX,
    MAX_ITEMS,
    ItemFields,
    same_on_the_wire,
)

HOME = Home()
R = MavMissionResult
REL = MavFrame.GLOBAL_RELATIVE_ALT_INT
NAN = math.nan


def latlon(east: float, north: float) -> tuple[int, int]:
    g = HOME.geodetic_from_enu(east, north, 0.0)
    return round(g.lat_deg * 1e7), round(g.lon_deg * 1e7)


def waypoint(seq: int, east: float, north: float, up: float, hold: float = 0.0, **kw: object) -> MissionItem:
    x, y = latlon(east, north)
    fields: dict[str, object] = {"param1": hold, "param4": NAN, "x": x, "y": y, "z": up}
    fields.update(kw)
    return MissionItem(seq, REL, MavCmd.NAV_WAYPOINT, **fields)  # type: ignore[arg-type]


def ee_item(seq: int, pose: tuple[float, ...], hold: float) -> MissionItem:
    x, y, z, roll, pitch, yaw = pose
    return MissionItem(seq, MavFrame.MISSION, MavCmd.UAVM_EE_SETPOINT, 0, 1, hold, roll, pitch, yaw, round(x * 1e4), round(y * 1e4), z)


def nav(t_s: float, east: float = 0.0, north: float = 0.0, up: float = 5.0, **kw: object) -> NavState:
    fields: dict[str, object] = {"yaw": 0.3, "speed": 0.0, "landed": False, "takeoff_done": False}
    fields.update(kw)
    return NavState(round(t_s * 1e6), east, north, up, **fields)  # type: ignore[arg-type]


def executor(*items: MissionItem, radius: float = 0.3, start: int = 0) -> MissionExecutor:
    return MissionExecutor(validate_mission(items, HOME), radius, start)


# --- validation: accepted items -------------------------------------------------------------
def test_waypoint_converts_to_enu_relative_to_home() -> None:
    item = parse_item(waypoint(0, 12.0, -7.0, 4.0, hold=1.5, param2=0.8, param4=90.0), HOME)
    assert item.east == pytest.approx(12.0, abs=0.02) and item.north == pytest.approx(-7.0, abs=0.02)
    assert item.up == 4.0 and item.hold_s == 1.5 and item.acceptance_radius == 0.8
    assert item.yaw == pytest.approx(0.0, abs=1e-12)  # NED 90 deg (east) is ENU yaw 0


def test_amsl_and_local_frames() -> None:
    x, y = latlon(0.0, 0.0)
    amsl = parse_item(MissionItem(0, MavFrame.GLOBAL_INT, MavCmd.NAV_WAYPOINT, x=x, y=y, z=HOME.alt_amsl_m + 3.0), HOME)
    assert amsl.up == pytest.approx(3.0)
    local = parse_item(MissionItem(0, MavFrame.LOCAL_NED, MavCmd.NAV_WAYPOINT, x=25_000, y=-10_000, z=-6.0), HOME)
    assert (local.east, local.north, local.up) == (-1.0, 2.5, 6.0)  # NED (2.5 N, -1 E, 6 up)


def test_an_item_is_the_shared_fields_plus_what_the_vehicle_derives() -> None:
    uploaded = ItemFields(0, MavFrame.LOCAL_NED, MavCmd.NAV_WAYPOINT, 0, 1, 1.0, 0.0, 0.0, NAN, 25_000, -10_000, -6.0)
    item = parse_item(MissionItem.from_message(uploaded), HOME)
    assert isinstance(item, ItemFields) and same_on_the_wire(item, uploaded)  # stored (and sent back) as uploaded
    assert (item.east, item.north, item.up, item.hold_s) == (-1.0, 2.5, 6.0, 1.0)
    plain = MissionItem(0, MavFrame.LOCAL_NED, MavCmd.NAV_WAYPOINT, x=25_000, y=-10_000, z=-6.0)
    assert parse_item(plain, HOME) == plain  # == compares the uploaded fields, never the derived ones
    assert parse_item(plain, HOME) != replace(plain, z=-6.5) and type(plain.frame) is int


def test_nan_optional_params_are_unset_and_yaw_nan_keeps() -> None:
    item = parse_item(waypoint(0, 1.0, 1.0, 5.0, hold=NAN, param2=NAN), HOME)
    assert item.hold_s == 0.0 and item.acceptance_radius == 0.0 and math.isnan(item.yaw)


def test_land_here_and_at_a_point() -> None:
    here = parse_item(MissionItem(0, REL, MavCmd.NAV_LAND, z=NAN), HOME)
    assert here.here
    also_here = parse_item(MissionItem(0, MavFrame.LOCAL_NED, MavCmd.NAV_LAND, x=INT32_MAX, y=INT32_MAX), HOME)
    assert also_here.here
    x, y = latlon(3.0, 4.0)
    there = parse_item(MissionItem(0, REL, MavCmd.NAV_LAND, x=x, y=y), HOME)
    assert not there.here and there.east == pytest.approx(3.0, abs=0.02) and there.north == pytest.approx(4.0, abs=0.02)


def test_end_effector_item_carries_x_e_in_fuselage_frame() -> None:
    pose = (0.6, -0.05, -0.75, 0.0, 0.1, -0.2)
    item = parse_item(ee_item(0, pose, 3.0), HOME)
    assert item.x_e == pytest.approx(pose) and item.hold_s == 3.0


def test_change_speed_values() -> None:
    def speed(p1: float, p2: float) -> float:
        return parse_item(MissionItem(0, MavFrame.MISSION, MavCmd.DO_CHANGE_SPEED, 0, 1, p1, p2), HOME).speed

    assert speed(1, 2.5) == 2.5 and speed(0, 1.0) == 1.0 and speed(NAN, 1.0) == 1.0
    assert math.isnan(speed(1, -1)) and speed(1, -2) == -1.0


def test_start_seq_is_the_item_marked_current() -> None:
    items = [replace(waypoint(i, i, 0, 5), current=int(i == 2)) for i in range(4)]
    assert validate_mission(items, HOME).start_seq == 2
    assert validate_mission([waypoint(0, 0, 0, 5)], HOME).start_seq == 0
    assert validate_mission([], HOME) is EMPTY_MISSION and EMPTY_MISSION.count == 0


def test_xy_scale() -> None:
    assert xy_scale(REL, MavCmd.NAV_WAYPOINT) == 1e7 and xy_scale(MavFrame.GLOBAL, MavCmd.NAV_LAND) == 1e7
    assert xy_scale(MavFrame.LOCAL_NED, MavCmd.NAV_WAYPOINT) == 1e4
    assert xy_scale(MavFrame.MISSION, MavCmd.UAVM_EE_SETPOINT) == 1e4
    assert xy_scale(MavFrame.MISSION, MavCmd.DO_CHANGE_SPEED) == 1.0


def test_download_fields_are_exactly_the_uploaded_ones() -> None:
    raw = waypoint(0, 1.0, 2.0, 3.0, hold=NAN, param3=0.25)
    parsed = parse_item(raw, HOME)
    assert parsed == raw and parsed.raw[:9] == raw.raw[:9] and math.isnan(parsed.param1)
    assert parsed.raw[9:] == raw.raw[9:]


# --- validation: every rejection path ---------------------------------------------------------
_WP = waypoint(0, 1.0, 1.0, 5.0)
_EE = ee_item(0, (0.3, 0.0, -0.75, 0.0, 0.0, 0.0), 1.0)
_SPEED = MissionItem(0, MavFrame.MISSION, MavCmd.DO_CHANGE_SPEED, 0, 1, 1.0, 2.0)
_TAKEOFF = MissionItem(0, REL, MavCmd.NAV_TAKEOFF, z=3.0)
_FAR = latlon(1500.0, 0.0)


@pytest.mark.parametrize(
    ("item", "result", "words"),
    [
        (replace(_WP, frame=10), R.UNSUPPORTED_FRAME, "frame 10"),  # terrain altitude
        (replace(_WP, command=183), R.UNSUPPORTED, "command 183"),  # DO_SET_SERVO
        (replace(_WP, frame=MavFrame.MISSION), R.UNSUPPORTED_FRAME, "NAV_WAYPOINT needs"),
        (replace(_EE, frame=REL), R.UNSUPPORTED_FRAME, "UAVM_EE_SETPOINT needs"),
        (replace(_WP, mission_type=1), R.INVALID, "mission_type"),
        (replace(_WP, param1=-1.0), R.INVALID_PARAM1, "hold time"),
        (replace(_WP, param1=math.inf), R.INVALID_PARAM1, "hold time"),
        (replace(_WP, param2=-0.5), R.INVALID_PARAM2, "acceptance radius"),
        (replace(_WP, param4=math.inf), R.INVALID_PARAM4, "yaw"),
        (replace(_WP, x=910_000_000), R.INVALID_PARAM5_X, "latitude"),
        (replace(_WP, y=1_810_000_000), R.INVALID_PARAM6_Y, "longitude"),
        (replace(_WP, z=NAN), R.INVALID_PARAM7, "altitude"),
        (replace(_WP, z=600.0), R.INVALID_PARAM7, "altitude"),
        (waypoint(0, 2000.0, 0.0, 5.0), R.INVALID_PARAM5_X, "from home"),
        (replace(_TAKEOFF, z=NAN), R.INVALID_PARAM7, "altitude"),
        (MissionItem(0, REL, MavCmd.NAV_LOITER_TIME, 0, 1, -3.0, z=5.0), R.INVALID_PARAM1, "loiter time"),
        (replace(_WP, command=MavCmd.NAV_LAND, x=_FAR[0], y=_FAR[1]), R.INVALID_PARAM5_X, "from home"),
        (replace(_SPEED, param1=2.0), R.INVALID_PARAM1, "speed type"),
        (replace(_SPEED, param2=0.0), R.INVALID_PARAM2, "speed"),
        (replace(_SPEED, param2=1000.0), R.INVALID_PARAM2, "speed"),
        (replace(_SPEED, param2=NAN), R.INVALID_PARAM2, "speed"),
        (replace(_EE, param1=-2.0), R.INVALID_PARAM1, "hold time"),
        (replace(_EE, param2=NAN), R.INVALID_PARAM2, "roll"),
        (replace(_EE, param3=1.5), R.INVALID_PARAM3, "pitch"),
        (replace(_EE, param4=4.0), R.INVALID_PARAM4, "yaw"),
        (replace(_EE, x=30_000), R.INVALID_PARAM5_X, "end-effector x"),
        (replace(_EE, y=-30_000), R.INVALID_PARAM6_Y, "end-effector y"),
        (replace(_EE, z=math.inf), R.INVALID_PARAM7, "end-effector z"),
    ],
)
def test_rejections_carry_the_mission_result(item: MissionItem, result: MavMissionResult, words: str) -> None:
    with pytest.raises(MissionRejected, match=words) as info:
        validate_mission([_WP, replace(item, seq=1)], HOME)
    assert info.value.result == result and info.value.seq == 1
    assert isinstance(info.value, ProtocolError) and isinstance(info.value, ValueError)


def test_sequence_and_size_rejections() -> None:
    with pytest.raises(MissionRejected) as info:
        validate_mission([waypoint(0, 0, 0, 5), waypoint(2, 0, 0, 5)], HOME)
    assert info.value.result == R.INVALID_SEQUENCE and info.value.seq == 2
    with pytest.raises(MissionRejected) as info:
        validate_mission([waypoint(i, 0, 0, 5) for i in range(MAX_ITEMS + 1)], HOME)
    assert info.value.result == R.NO_SPACE


def test_a_rejected_mission_leaves_its_input_unchanged() -> None:
    items = [waypoint(0, 0, 0, 5), replace(_WP, seq=1, z=NAN)]
    before = [i.raw for i in items]
    with pytest.raises(MissionRejected):
        validate_mission(items, HOME)
    assert [i.raw for i in items] == before


# --- executor ---------------------------------------------------------------------------------
def test_waypoint_hold_is_counted_in_simulation_time_from_arrival() -> None:
    ex = executor(waypoint(0, 10.0, 0.0, 5.0, hold=2.0), waypoint(1, 20.0, 0.0, 5.0))
    first = ex.update(nav(0.0))
    assert isinstance(first, FlyTo) and first.target.east == pytest.approx(10.0, abs=0.02)
    assert first.acceptance_radius == 0.3 and first.target.yaw == 0.3  # NaN yaw: the yaw at the start
    assert ex.update(nav(5.0, east=9.0)) is first  # outside the radius: no hold yet
    assert ex.update(nav(6.0, east=9.8)) is first  # arrived at t = 6 s
    assert ex.update(nav(7.999, east=12.0)) is first  # leaving again does not restart the hold (PX4)
    assert ex.drain_reached() == []
    second = ex.update(nav(8.0, east=10.0))
    assert isinstance(second, FlyTo) and second.target.east == pytest.approx(20.0, abs=0.02)
    assert ex.drain_reached() == [0] and ex.current_seq == 1 and ex.last_reached == 0


def test_acceptance_radius_is_3d_and_per_item() -> None:
    ex = executor(waypoint(0, 0.0, 0.0, 5.0, param2=1.0), waypoint(1, 5.0, 0.0, 5.0))
    ex.update(nav(0.0, up=6.2))
    assert ex.current_seq == 0  # 1.2 m above: outside the 1 m sphere
    ex.update(nav(0.1, east=0.6, north=0.6, up=5.4))
    assert ex.current_seq == 1  # 0.93 m away


def test_autocontinue_zero_stops_and_resume_goes_on() -> None:
    ex = executor(replace(waypoint(0, 0.0, 0.0, 5.0), autocontinue=0), waypoint(1, 5.0, 0.0, 5.0))
    assert isinstance(ex.update(nav(0.0)), Hold)
    assert ex.paused and not ex.finished and ex.current_seq == 0 and ex.drain_reached() == [0]
    assert isinstance(ex.update(nav(10.0)), Hold)
    ex.resume()
    assert ex.current_seq == 1 and isinstance(ex.update(nav(10.1)), FlyTo)


def test_set_current_jumps_and_refuses_out_of_range() -> None:
    ex = executor(waypoint(0, 0, 0, 5), waypoint(1, 5, 0, 5), waypoint(2, 9, 0, 5))
    ex.set_current(2)
    directive = ex.update(nav(0.0))
    assert isinstance(directive, FlyTo) and directive.target.east == pytest.approx(9.0, abs=0.02)
    for bad in (-1, 3):
        with pytest.raises(ValueError, match="not in the mission"):
            ex.set_current(bad)
    assert ex.current_seq == 2
    ex.update(nav(1.0, east=9.0))
    assert ex.finished
    ex.set_current(0)
    assert not ex.finished and isinstance(ex.update(nav(2.0, east=9.0)), FlyTo)
    with pytest.raises(ProtocolError):
        MissionExecutor(validate_mission([waypoint(0, 0, 0, 5)], HOME), 0.3, start_seq=1)
    with pytest.raises(ValueError):
        MissionExecutor(EMPTY_MISSION, 0.0)


def test_takeoff_completes_when_done_or_at_altitude() -> None:
    ex = executor(MissionItem(0, REL, MavCmd.NAV_TAKEOFF, z=5.0), waypoint(1, 20, 0, 5))
    assert ex.update(nav(0.0, up=0.0, landed=True)) == Takeoff(5.0)
    assert ex.update(nav(1.0, up=2.0, takeoff_done=False)) == Takeoff(5.0)
    assert isinstance(ex.update(nav(2.0, up=3.0, takeoff_done=True)), FlyTo)
    assert ex.drain_reached() == [0]
    ex2 = executor(MissionItem(0, REL, MavCmd.NAV_TAKEOFF, z=5.0), waypoint(1, 20, 0, 5))
    ex2.update(nav(0.0, up=0.0))
    assert isinstance(ex2.update(nav(1.0, up=4.75)), FlyTo)  # within the radius below the altitude


def test_takeoff_when_already_above_is_done_at_once() -> None:
    ex = executor(MissionItem(0, REL, MavCmd.NAV_TAKEOFF, z=3.0), waypoint(1, 20, 0, 5))
    assert isinstance(ex.update(nav(0.0, up=5.0)), FlyTo) and ex.drain_reached() == [0]


def test_land_and_return_complete_when_landed() -> None:
    x, y = latlon(3.0, 4.0)
    ex = executor(MissionItem(0, REL, MavCmd.NAV_LAND, x=x, y=y), MissionItem(1, MavFrame.MISSION, MavCmd.NAV_RETURN_TO_LAUNCH))
    land = ex.update(nav(0.0, landed=True))  # landed at the start: the directive is still given once
    assert isinstance(land, Land) and land.east == pytest.approx(3.0, abs=0.02) and land.north == pytest.approx(4.0, abs=0.02)
    assert ex.update(nav(1.0, landed=False)) is land
    assert isinstance(ex.update(nav(2.0, landed=True)), ReturnToLaunch)
    assert ex.update(nav(3.0, landed=False)) == ReturnToLaunch()
    assert isinstance(ex.update(nav(4.0, landed=True)), Hold) and ex.finished
    assert ex.drain_reached() == [0, 1]
    here = executor(MissionItem(0, REL, MavCmd.NAV_LAND))
    assert here.update(nav(0.0)) == Land(None, None)


def test_end_effector_item_holds_from_application_not_from_reaching() -> None:
    pose = (0.6, 0.0, -0.75, 0.0, 0.0, 0.0)  # inside the wall: never reached
    ex = executor(waypoint(0, 0, 0, 5), ee_item(1, pose, 3.0), waypoint(2, 5, 0, 5))
    directive = ex.update(nav(1.0))  # the waypoint is reached at once; the EE item starts now
    assert isinstance(directive, EndEffector) and directive.x_e == pytest.approx(pose)
    assert ex.update(nav(3.999)) is directive
    assert isinstance(ex.update(nav(4.0)), FlyTo)
    assert ex.drain_reached() == [0, 1]


def test_end_effector_with_zero_hold_is_delivered_once() -> None:
    ex = executor(ee_item(0, (0.3, 0.0, -0.75, 0.0, 0.0, 0.0), 0.0), waypoint(1, 5, 0, 5))
    assert isinstance(ex.update(nav(0.0)), EndEffector)
    assert isinstance(ex.update(nav(0.001)), FlyTo)


def test_change_speed_is_an_action_between_motions() -> None:
    speed = MissionItem(1, MavFrame.MISSION, MavCmd.DO_CHANGE_SPEED, 0, 1, 1.0, 1.5)
    default = replace(speed, seq=2, param2=-2.0)
    keep = replace(speed, seq=3, param2=-1.0)
    ex = executor(waypoint(0, 0, 0, 5), speed, default, keep, waypoint(4, 5, 0, 5))
    assert ex.update(nav(0.0)) == SetSpeed(1.5)
    assert ex.update(nav(0.001)) == SetSpeed(-1.0)
    assert isinstance(ex.update(nav(0.002)), FlyTo)  # "no change" completes without a directive
    assert ex.drain_reached() == [0, 1, 2, 3]


def test_loiter_here_uses_the_position_at_the_start() -> None:
    loiter = MissionItem(0, REL, MavCmd.NAV_LOITER_TIME, 0, 1, 2.0, param4=NAN, z=6.0)
    ex = executor(loiter, waypoint(1, 5, 0, 5))
    directive = ex.update(nav(0.0, east=3.0, north=-2.0, up=6.0))
    assert isinstance(directive, FlyTo) and (directive.target.east, directive.target.north) == (3.0, -2.0)
    assert ex.update(nav(1.9, east=0.0)) is directive  # the loiter point stays put
    assert isinstance(ex.update(nav(2.0, east=3.0, north=-2.0, up=6.0)), FlyTo) and ex.current_seq == 1


def test_after_the_last_item_hold_and_finished() -> None:
    ex = executor(waypoint(0, 0, 0, 5))
    assert isinstance(ex.update(nav(0.0)), Hold) and ex.finished and ex.current_seq == 0
    assert isinstance(ex.update(nav(1.0)), Hold) and ex.drain_reached() == [0] and ex.drain_reached() == []
    empty = MissionExecutor(EMPTY_MISSION, 0.3)
    assert empty.finished and isinstance(empty.update(nav(0.0)), Hold)


def test_resume_restarts_the_current_item() -> None:
    ex = executor(waypoint(0, 0, 0, 5, hold=2.0), waypoint(1, 5, 0, 5))
    first = ex.update(nav(0.0))
    ex.update(nav(1.0))  # arrived at t = 1 s
    ex.resume()  # the autopilot left AUTO.MISSION and came back
    again = ex.update(nav(2.5))
    assert again == first and again is not first  # a fresh directive for the autopilot to apply
    assert ex.update(nav(4.4)) is again  # the hold restarted at 2.5 s
    assert isinstance(ex.update(nav(4.5)), FlyTo) and ex.current_seq == 1


def test_mission_dataclass() -> None:
    mission = validate_mission([waypoint(0, 0, 0, 5), waypoint(1, 1, 0, 5)], HOME)
    assert isinstance(mission, Mission) and mission.count == 2 and [i.seq for i in mission.items] == [0, 1]
