"""Mission files (gcs/mission_file/): errors with their line, conversions checked against the vehicle, round trips.

The vehicle's own validator (firmware_sim/core/flight/mission.py) is the judge of every
MISSION_ITEM_INT produced here: it must accept them and derive the positions, yaws and
end-effector poses the file says.
"""

from __future__ import annotations

import dataclasses
import math
import re
import tomllib
from fnmatch import fnmatch
from pathlib import Path

import jsonschema
import pytest
import yaml
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from firmware_sim.core.flight import mission as vehicle_mission
from gcs import mission_file as mf
from gcs.mission_file import (
    EndEffector,
    Hold,
    ItemFields,
    Land,
    MavCmd,
    MavFrame,
    MissionFileError,
    MissionPlan,
    MissionValueError,
    ReturnToLaunch,
    Speed,
    Takeoff,
    Waypoint,
    dump_mission,
    from_mission_items,
    load_mission,
    parse_mission,
    to_mission_items,
)
from uavm_sitl.contracts import limits
from uavm_sitl.contracts.errors import UavmError
from uavm_sitl.contracts.geodesy import Home
from uavm_sitl.contracts.params import PARAMETERS
from uavm_sitl.contracts.protocol import mission_items as shared_items
from uavm_sitl.orchestration.scenarios import get_scenario

REPO = Path(__file__).resolve().parents[2]
MISSIONS = REPO / "gcs" / "missions"
HOME = Home()
INT32_MAX = 2**31 - 1


def vehicle_accepts(items: list[ItemFields], home: Home = HOME) -> vehicle_mission.Mission:
    """The vehicle's validated mission of ``items`` (MissionRejected if it refuses one)."""
    return vehicle_mission.validate_mission([vehicle_mission.MissionItem(*i.raw) for i in items], home)


def wire(items: list[ItemFields]) -> list[object]:
    """What MISSION_ITEM_INT carries of ``items`` (float32 bits: NaN equals NaN), to compare lists on the wire."""
    return [i.wire_key() for i in items]


def error_of(text: str, name: str = "m.yaml") -> MissionFileError:
    with pytest.raises(MissionFileError) as info:
        parse_mission(text, name)
    return info.value


def mission(*items: str, head: str = "") -> str:
    """A mission file: version 1, ``head`` lines, then the given item lines (line 3 + len(head lines) is items[0])."""
    return "version: 1\n" + head + "items:\n" + "".join(f"  - {item}\n" for item in items)


# --- the example missions ---------------------------------------------------------------------
EXAMPLES = sorted(MISSIONS.glob("*.yaml"))


def test_the_four_example_missions_are_shipped() -> None:
    assert [p.name for p in EXAMPLES] == ["free-flight.yaml", "springs.yaml", "takeoff-ee-land.yaml", "wall.yaml"]


@pytest.mark.parametrize("path", EXAMPLES, ids=lambda p: p.name)
def test_an_example_loads_converts_and_the_vehicle_accepts_it(path: Path) -> None:
    plan = load_mission(path)
    items = to_mission_items(plan)
    accepted = vehicle_accepts(items)
    assert accepted.count == len(plan.items)
    # the schema alone (as an editor would use it) accepts the file too
    jsonschema.validate(yaml.safe_load(path.read_text()), mf.SCHEMA)
    # download gives the plan back
    back = from_mission_items(items, frame=plan.frame, name=plan.name, description=plan.description)
    assert back == dataclasses.replace(plan, params=(), requires=())


@pytest.mark.parametrize("name", ["wall", "springs"])
def test_the_contact_scenarios_are_one_end_effector_step_held_for_the_scenarios_duration(name: str) -> None:
    scenario = get_scenario(name)
    plan = load_mission(MISSIONS / f"{name}.yaml")
    (item,) = plan.items
    assert isinstance(item, EndEffector)
    assert item.x_e == pytest.approx(scenario.changes[0].x_e)
    assert item.hold_s == scenario.duration_s
    (derived,) = vehicle_accepts(to_mission_items(plan)).items
    assert derived.x_e == pytest.approx(scenario.changes[0].x_e, abs=1e-6)
    assert derived.hold_s == scenario.duration_s
    assert dict(plan.params) == {n: PARAMETERS[n].default for n in ("EE_KP_T", "EE_KP_R", "EE_KD_T", "EE_KD_R")}
    for param, value in plan.requires:
        assert value == PARAMETERS[param].default  # the scenario runs on the registry's values


def test_the_free_flight_mission_is_the_papers_steps_from_the_hover_point() -> None:
    scenario = get_scenario("free-flight")
    plan = load_mission(MISSIONS / "free-flight.yaml")
    waypoint, ee = plan.items
    assert isinstance(waypoint, Waypoint) and isinstance(ee, EndEffector)
    hover = (0.0, 0.0, PARAMETERS["SIM_HOVER_ALT"].default)
    assert dict(plan.requires) == {"SIM_HOVER_ALT": hover[2]}
    step = scenario.changes[0].uav_position
    assert step is not None
    assert plan.enu(waypoint.x, waypoint.y, waypoint.z) == tuple(h + s for h, s in zip(hover, step, strict=True))
    assert ee.x_e == pytest.approx(scenario.changes[1].x_e)
    # the end-effector step holds until the scenario's end: 15 s (step time) + 35 s = 50 s
    assert scenario.changes[1].t + ee.hold_s == scenario.duration_s


def test_the_ground_start_example_takes_off_first_and_lands_last() -> None:
    plan = load_mission(MISSIONS / "takeoff-ee-land.yaml")
    kinds = [item.kind for item in plan.items]
    assert kinds[0] == "takeoff" and kinds[-1] == "land"
    assert {"waypoint", "ee", "hold"} <= set(kinds)
    items = to_mission_items(plan)
    derived = vehicle_accepts(items).items
    hold = kinds.index("hold")
    assert derived[hold].here and derived[hold].up == 3.0  # the hold takes the waypoint's altitude
    assert all(d.acceptance_radius == pytest.approx(0.3) for d, k in zip(derived, kinds, strict=True) if k == "waypoint")  # defaults.radius_m


# --- conversions, numerically ---------------------------------------------------------------------
def test_a_waypoint_3_m_east_in_enu_is_local_ned_y_30000() -> None:
    plan = parse_mission(mission("waypoint: {x: 3, y: 0, z: 2.5, yaw_deg: 0, hold_s: 1.5, radius_m: 0.5}"))
    (item,) = to_mission_items(plan)
    assert (item.frame, item.command, item.x, item.y, item.z) == (MavFrame.LOCAL_NED, MavCmd.NAV_WAYPOINT, 0, 30000, -2.5)
    assert (item.param1, item.param2, item.param4) == (1.5, 0.5, 90.0)  # ENU yaw 0 (east) is NED yaw 90
    assert (item.seq, item.current, item.autocontinue, item.mission_type) == (0, 0, 1, 0)
    (derived,) = vehicle_accepts([item]).items
    assert (derived.east, derived.north, derived.up) == (3.0, 0.0, 2.5)
    assert derived.yaw == pytest.approx(0.0, abs=1e-12)
    assert (derived.hold_s, derived.acceptance_radius) == (1.5, 0.5)


def test_the_same_waypoint_written_in_ned_gives_the_same_item() -> None:
    enu = parse_mission(mission("waypoint: {x: 3, y: 1, z: 2.5, yaw_deg: 30}"))
    ned = parse_mission(mission("waypoint: {x: 1, y: 3, z: -2.5, yaw_deg: 60}", head="frame: ned\n"))
    assert wire(to_mission_items(enu)) == wire(to_mission_items(ned))
    (item,) = to_mission_items(ned)
    assert (item.x, item.y, item.z, item.param4) == (10000, 30000, -2.5, 60.0)
    (derived,) = vehicle_accepts([item]).items
    assert (derived.east, derived.north, derived.up) == (3.0, 1.0, 2.5)
    assert derived.yaw == pytest.approx(math.radians(30.0))  # ENU yaw 30 deg = NED 60 deg


@pytest.mark.parametrize(("enu_yaw", "ned_yaw"), [(0, 90), (90, 0), (180, -90), (-90, 180), (270, 180), (45, 45), (-135, -135)])
def test_uav_yaw_conversion_enu_to_ned(enu_yaw: float, ned_yaw: float) -> None:
    plan = parse_mission(mission(f"waypoint: {{x: 0, y: 0, z: 3, yaw_deg: {enu_yaw}}}"))
    (item,) = to_mission_items(plan)
    assert item.param4 == ned_yaw
    (derived,) = vehicle_accepts([item]).items
    assert math.remainder(derived.yaw - math.radians(enu_yaw), 2 * math.pi) == pytest.approx(0.0, abs=1e-12)


def test_a_waypoint_without_yaw_keeps_the_heading() -> None:
    (item,) = to_mission_items(parse_mission(mission("waypoint: {x: 0, y: 0, z: 3}")))
    assert math.isnan(item.param4) and item.param2 == 0.0  # NaN: keep; radius 0: the vehicle's NAV_ACC_RAD
    (derived,) = vehicle_accepts([item]).items
    assert math.isnan(derived.yaw)


def test_global_frame_puts_a_waypoint_3_m_east_at_the_right_longitude() -> None:
    home = Home(47.0, 8.0, 400.0)
    plan = parse_mission(mission("waypoint: {x: 3, y: -4, z: 10}"))
    (item,) = to_mission_items(plan, home, position_frame="global_relative_alt_int")
    assert item.frame == MavFrame.GLOBAL_RELATIVE_ALT_INT and item.z == 10.0
    metres_per_deg = math.radians(1.0) * 6_371_000.0
    assert item.x == round((47.0 - 4.0 / metres_per_deg) * 1e7)
    assert item.y == round((8.0 + 3.0 / (metres_per_deg * math.cos(math.radians(47.0)))) * 1e7)
    (derived,) = vehicle_accepts([item], home).items
    assert (derived.east, derived.north, derived.up) == pytest.approx((3.0, -4.0, 10.0), abs=0.01)
    assert from_mission_items([item], home) == plan  # the nicest decimals that encode the same


def test_takeoff_hold_land_and_rtl_fields() -> None:
    lines = ("takeoff: {alt: 2.5}", "hold: {s: 4, yaw_deg: 90}", "hold: {s: 1, x: 1, y: 2, z: 4}", "land: {x: -1, y: 2}")
    plan = parse_mission(mission(*lines, "takeoff: {alt: 3}", "rtl: {}"))
    takeoff, hold, hold_at, land, _, rtl = to_mission_items(plan)
    assert (takeoff.frame, takeoff.command, takeoff.x, takeoff.y, takeoff.z) == (1, 22, INT32_MAX, INT32_MAX, -2.5)
    assert (hold.command, hold.x, hold.y, hold.z, hold.param1, hold.param4) == (19, INT32_MAX, INT32_MAX, -2.5, 4.0, 0.0)
    assert (hold_at.x, hold_at.y, hold_at.z) == (20000, 10000, -4.0)  # north 2, east 1
    assert (land.command, land.x, land.y, land.z) == (21, 20000, -10000, 0.0)
    assert (rtl.frame, rtl.command) == (MavFrame.MISSION, 20)
    d = vehicle_accepts(to_mission_items(plan)).items
    assert d[0].up == 2.5 and d[1].here and d[1].up == 2.5 and d[1].hold_s == 4.0
    assert (d[2].east, d[2].north, d[2].up) == (1.0, 2.0, 4.0)
    assert (d[3].east, d[3].north, d[3].here) == (-1.0, 2.0, False)


def test_a_hold_takes_the_altitude_of_the_item_before_it() -> None:
    plan = parse_mission(mission("takeoff: {alt: 2}", "hold: {s: 1}", "waypoint: {x: 1, y: 0, z: 5}", "hold: {s: 1}",
                                 "hold: {s: 1, z: 7}", "hold: {s: 1}"))  # fmt: skip
    assert [i.z for i in to_mission_items(plan) if i.command == MavCmd.NAV_LOITER_TIME] == [-2.0, -5.0, -7.0, -7.0]
    explicit = parse_mission(mission("takeoff: {alt: 2}", "hold: {s: 1, z: 2}"))
    assert explicit == parse_mission(mission("takeoff: {alt: 2}", "hold: {s: 1}"))  # same flight, same plan


def test_speed_items() -> None:
    plan = parse_mission(mission("speed: {m_s: 1.5}", "speed: {m_s: default}", "speed: {m_s: keep}", "rtl:"))
    items = to_mission_items(plan)
    assert [(i.frame, i.command, i.param1, i.param2) for i in items[:3]] == [(2, 178, 1.0, 1.5), (2, 178, 1.0, -2.0), (2, 178, 1.0, -1.0)]
    derived = vehicle_accepts(items).items
    assert derived[0].speed == 1.5 and derived[1].speed == -1.0 and math.isnan(derived[2].speed)


def test_end_effector_item_in_the_fuselage_frame() -> None:
    plan = parse_mission(mission("ee: {x: 0.45, y: -0.05, z: -0.7, roll_deg: 10, pitch_deg: 5.7, yaw_deg: -20, hold_s: 2}"))
    (item,) = to_mission_items(plan)
    assert (item.frame, item.command, item.x, item.y) == (MavFrame.MISSION, 56000, 4500, -500)
    assert (item.z, item.param1) == (pytest.approx(-0.7, abs=1e-7), 2.0)
    assert (item.param2, item.param3, item.param4) == pytest.approx(tuple(math.radians(a) for a in (10, 5.7, -20)), abs=1e-7)
    (derived,) = vehicle_accepts([item]).items
    assert derived.x_e == pytest.approx((0.45, -0.05, -0.7, math.radians(10), math.radians(5.7), math.radians(-20)), abs=1e-7)


def test_end_effector_angles_at_the_limits_are_still_accepted_by_the_vehicle() -> None:
    # float32(pi) > math.pi: the nearest float32 would be refused by the vehicle's |roll| <= pi
    plan = parse_mission(mission("ee: {x: 0.3, y: 0, z: -0.75, roll_deg: 180, pitch_deg: -80, yaw_deg: -180}"))
    (item,) = to_mission_items(plan)
    assert abs(item.param2) <= math.pi and abs(item.param3) <= math.radians(80) and abs(item.param4) <= math.pi
    vehicle_accepts([item])
    assert from_mission_items([item]) == plan


def test_autocontinue_false_stops_the_mission_there() -> None:
    plan = parse_mission(mission("hold: {s: 1, z: 3, autocontinue: false}", "rtl: {}"))
    assert [i.autocontinue for i in to_mission_items(plan)] == [0, 1]
    assert "autocontinue: false" in dump_mission(plan)


def test_the_items_are_the_shared_mission_item_fields() -> None:
    assert ItemFields is shared_items.ItemFields  # one declaration for the vehicle and the ground client
    assert all(type(i) is ItemFields for i in to_mission_items(parse_mission(mission("takeoff: {alt: 2}", "rtl: {}"))))


# --- download ------------------------------------------------------------------------------------
def test_download_of_a_global_mission_from_another_tool() -> None:
    """The items tests/sitl/test_mission_flight.py uploads (GLOBAL_RELATIVE_ALT_INT, as QGC or MAVSDK would)."""
    g = HOME.geodetic_from_enu(2.0, 0.0, 0.0)
    x1, y1 = round(g.lat_deg * 1e7), round(g.lon_deg * 1e7)
    rel = MavFrame.GLOBAL_RELATIVE_ALT_INT
    items = [
        ItemFields(0, rel, MavCmd.NAV_WAYPOINT, 1, 1, 1.0, 0.3, 0.0, math.nan, x1, y1, 3.0),
        ItemFields(1, MavFrame.MISSION, MavCmd.UAVM_EE_SETPOINT, 0, 1, 2.0, 0.0, 0.1, 0.0, 4500, 500, -0.7),
        ItemFields(2, MavFrame.GLOBAL_INT, MavCmd.NAV_LOITER_TIME, 0, 1, 5.0, 0.0, 0.0, 0.0, 0, 0, HOME.alt_amsl_m + 4.0),
        ItemFields(3, rel, MavCmd.NAV_LAND, 0, 1, 0.0, 0.0, 0.0, math.nan, 0, 0, 0.0),
    ]
    plan = from_mission_items(items, HOME)
    waypoint, ee, hold, land = plan.items
    assert waypoint == Waypoint(2.0, 0.0, 3.0, None, 1.0, 0.3)
    assert isinstance(ee, EndEffector) and ee.x_e == pytest.approx((0.45, 0.05, -0.7, 0.0, 0.1, 0.0), abs=1e-7)
    assert hold == Hold(5.0, None, None, 4.0, 90.0)  # NED yaw 0 (north) is ENU yaw 90
    assert land == Land()
    assert parse_mission(dump_mission(plan)) == plan
    ned = from_mission_items(items, HOME, frame="ned")
    assert ned.items[0] == Waypoint(0.0, 2.0, -3.0, None, 1.0, 0.3) and ned.items[2] == Hold(5.0, None, None, -4.0, 0.0)


@pytest.mark.parametrize(
    ("item", "needle"),
    [
        (ItemFields(0, 1, 31), "command 31 has no mission-file form"),
        (ItemFields(0, 1, 56000), "UAVM_EE_SETPOINT in frame LOCAL_NED not supported"),
        (ItemFields(0, 4, 16), "frame 4 not supported"),
        (ItemFields(0, 1, 16, mission_type=1), "mission_type 1"),
        (ItemFields(0, 6, 16, x=480830000, y=112780000, z=3.0), "home is needed"),
        (ItemFields(0, 1, 16, z=0.0), "items[0].waypoint.z: 0 puts the UAV 0 m above home"),
        (ItemFields(0, 2, 56000, param3=1.5), "items[0].ee.pitch_deg"),
        (ItemFields(0, 1, 16, param1=-1.0, z=-3.0), "items[0].waypoint.hold_s: -1 is outside [0, 86400] s"),
        (ItemFields(0, 1, 16, param4=math.inf, z=-3.0), "items[0].waypoint.yaw_deg: .inf is not a finite number"),
        (ItemFields(3, 2, 20), "sequence number 3 where 0 was expected"),
    ],
)
def test_download_refuses_what_the_format_cannot_hold(item: ItemFields, needle: str) -> None:
    with pytest.raises(MissionValueError, match=re.escape(needle)):
        from_mission_items([item], None)


def test_download_of_an_empty_mission_is_an_error() -> None:
    with pytest.raises(MissionValueError, match="no items"):
        from_mission_items([])


# --- round trips ---------------------------------------------------------------------------------
def decimals(lo: int, hi: int, scale: int) -> st.SearchStrategy[float]:
    """Numbers n / scale, n in [lo, hi]: what people write (a few decimals)."""
    return st.integers(lo, hi).map(lambda n: n / scale)


YAW = st.none() | decimals(-1800, 1800, 10)
ALT = decimals(1, 5000, 10)  # (0, 500] m


@st.composite
def plans(draw: st.DrawFn, frame: str | None = None) -> MissionPlan:
    frame = frame or draw(st.sampled_from(["enu", "ned"]))
    z_sign = 1.0 if frame == "enu" else -1.0
    xy = decimals(-50000, 50000, 100)
    auto = st.booleans()
    flight = st.one_of(
        st.builds(Waypoint, xy, xy, ALT.map(lambda a: z_sign * a), YAW, decimals(0, 600, 10), st.none() | decimals(1, 500, 100), auto),
        st.builds(EndEffector, decimals(-200, 200, 100), decimals(-200, 200, 100), decimals(-200, 200, 100),
                  decimals(-1800, 1800, 10), decimals(-800, 800, 10), decimals(-1800, 1800, 10), decimals(0, 100, 10), auto),
        st.builds(Hold, decimals(0, 100, 10), st.none(), st.none(), ALT.map(lambda a: z_sign * a), YAW, auto),
        st.builds(Hold, decimals(0, 100, 10), xy, xy, ALT.map(lambda a: z_sign * a), YAW, auto),
        st.builds(Speed, st.sampled_from(["default", "keep"]) | decimals(1, 20, 10), auto),
    )  # fmt: skip
    items: list[object] = [draw(st.builds(Takeoff, ALT, auto))] if draw(st.booleans()) else []
    items += draw(st.lists(flight, min_size=1, max_size=8))
    if isinstance(items[-1], Speed):
        items.append(draw(st.builds(Land, st.none(), st.none(), auto)))
    elif draw(st.booleans()):
        items.append(draw(st.builds(Land, xy, xy, auto) | st.builds(ReturnToLaunch, auto)))
    name = draw(st.none() | st.text(min_size=1, max_size=20))
    params = draw(st.lists(st.sampled_from([("EE_KP_T", 150.0), ("PC_Z_EN", 0), ("UAV_DZ", 180.5)]), unique=True, max_size=2))
    return MissionPlan(tuple(items), frame, name, draw(st.none() | st.text(max_size=40)), tuple(params), (("ENV_WALL_X", 0.4),))  # type: ignore[arg-type]


QUICK = settings(max_examples=120, deadline=None, suppress_health_check=[HealthCheck.too_slow])


@QUICK
@given(plans())
def test_round_trip_dump_and_load(plan: MissionPlan) -> None:
    assert parse_mission(dump_mission(plan)) == plan


@QUICK
@given(plans())
def test_round_trip_through_mission_items_and_the_vehicle_accepts_them(plan: MissionPlan) -> None:
    items = to_mission_items(plan)
    back = from_mission_items(items, frame=plan.frame, name=plan.name, description=plan.description)
    assert back == dataclasses.replace(plan, params=(), requires=())
    assert wire(to_mission_items(back)) == wire(items)
    assert parse_mission(dump_mission(back)) == back  # load -> items -> plan -> dump -> load
    derived = vehicle_accepts(items).items
    hold_z = plan.resolved_z()
    for item, d, z in zip(plan.items, derived, hold_z, strict=True):
        if isinstance(item, Waypoint):
            assert (d.east, d.north, d.up) == pytest.approx(plan.enu(item.x, item.y, item.z), abs=1e-5, rel=1e-7)
            if item.yaw_deg is not None:
                enu_yaw = item.yaw_deg if plan.frame == "enu" else 90.0 - item.yaw_deg
                assert math.remainder(d.yaw - math.radians(enu_yaw), 2 * math.pi) == pytest.approx(0.0, abs=1e-6)
        elif isinstance(item, Hold):
            assert z is not None and d.up == pytest.approx(plan.up(z), abs=1e-5, rel=1e-7)
            assert d.here == (item.x is None)
        elif isinstance(item, EndEffector):
            assert d.x_e == pytest.approx(item.x_e, abs=1e-6)


@settings(max_examples=40, deadline=None)
@given(plans(frame="enu"))
def test_round_trip_through_global_frames_within_one_degE7(plan: MissionPlan) -> None:
    home = Home(-33.9, 151.2, 20.0)
    items = to_mission_items(plan, home, position_frame="global_relative_alt_int")
    vehicle_accepts(items, home)
    back = from_mission_items(items, home)
    for a, b in zip(plan.items, back.items, strict=True):
        assert type(a) is type(b)
        for name in ("x", "y", "z"):
            va, vb = getattr(a, name, None), getattr(b, name, None)
            assert (va is None) == (vb is None) and (va is None or vb == pytest.approx(va, abs=0.0112))  # one degE7 of latitude


@settings(max_examples=60, deadline=None)
@given(st.floats(-1000, 1000, allow_nan=False) | st.floats(-1e-6, 1e-6) | st.floats(1e10, 1e14))
def test_dumped_numbers_read_back_as_the_same_float(value: float) -> None:
    assert yaml.safe_load(f"v: {mf._num(value)}")["v"] == value


# --- errors, with their line ----------------------------------------------------------------------
def test_the_error_names_file_line_path_and_reason() -> None:
    text = mission("takeoff: {alt: 2.5}", "waypoint: {x: 1, y: 0, z: 2.5}", "hold: {s: 1}",
                   "ee: {x: 0.6, y: 0, z: -0.75, pitch_deg: 95}")  # fmt: skip
    e = error_of(text, "wall.yaml")
    assert str(e) == "wall.yaml:6: items[3].ee.pitch_deg: 95 is beyond ±80 deg (RPY singular)"
    assert (e.file, e.line) == ("wall.yaml", 6)
    assert isinstance(e, UavmError)


BLOCK_EE = """version: 1
items:
  - ee:
      x: 0.6
      y: 0
      z: -0.75
      pitch_deg: .nan
"""

CASES: list[tuple[str, str, int | None, str]] = [
    # (id, text, line, expected substring)
    ("empty", "", None, "the file is empty"),
    ("comments only", "# nothing\n\n", None, "the file is empty"),
    ("tab", "version: 1\nitems:\n\t- rtl: {}\n", 3, "tab character"),
    ("truncated flow", "version: 1\nitems:\n  - takeoff: {alt: 2.5\n", 3, "ends in the middle"),
    ("truncated quote", "version: 1\nname: 'wall\n", 2, "ends in the middle"),
    ("two documents", "version: 1\nitems: [rtl: {}]\n---\nversion: 1\n", 3, "second YAML document"),
    ("bad indentation", "version: 1\nitems:\n  - rtl: {}\n - land: {}\n", 4, "YAML syntax"),
    ("duplicate top key", "version: 1\nitems: [rtl: {}]\nversion: 1\n", 3, "version: duplicate key (first at line 1)"),
    ("duplicate item key", mission("waypoint: {x: 1, x: 2, y: 0, z: 3}"), 3, "items[0].waypoint.x: duplicate key"),
    ("root list", "- rtl: {}\n", 1, "expected a mapping with version and items"),
    ("non-text key", "version: 1\n1: x\nitems: [rtl: {}]\n", 2, "key '1' is not text (YAML reads it as a number): quote it"),
    ("merge key", "version: 1\n<<: {name: a}\nitems: [rtl: {}]\n", 2, "merge keys"),
    ("python tag", "version: 1\nname: !!python/object:os.system x\nitems: [rtl: {}]\n", 2, "could not determine a constructor"),
    ("no version", "items: [rtl: {}]\n", 1, "missing 'version'"),
    ("version 2", "version: 2\nitems: [rtl: {}]\n", 1, "version: 2 is not supported"),
    ("unknown top key", "version: 1\nitmes: [rtl: {}]\n", 2, "unknown key 'itmes' (did you mean 'items'?)"),
    ("bad frame", mission("rtl: {}", head="frame: ENU\n"), 2, "frame: 'ENU' is not one of enu, ned"),
    ("no items key", "version: 1\nname: x\n", 1, "missing 'items'"),
    ("empty items", "version: 1\nitems: []\n", 2, "items: the mission has no items"),
    ("items not a list", "version: 1\nitems:\n  rtl: {}\n", 2, "expected a list of items"),
    ("item as text", mission("rtl: {}", "land"), 4, "items[1]: expected an item, a mapping such as"),
    ("item as text hint", mission("rtl"), 3, "write `- rtl: {}`"),
    ("two kinds in one item", "version: 1\nitems:\n  - waypoint: {x: 1, y: 0, z: 3}\n    hold: {s: 1}\n", 4, "one item per list entry"),
    ("empty item", mission("{}"), 3, "items[0]: empty item"),
    ("unknown kind", mission("rtl: {}", "wayp: {x: 1, y: 0, z: 3}"), 4, "items[1]: unknown item kind 'wayp' (did you mean 'waypoint'?)"),
    ("radians key", mission("ee: {x: 0.5, y: 0, z: -0.7, pitch: 0.1}"), 3, "unknown key 'pitch' (did you mean 'pitch_deg'? angles are in degrees)"),
    ("typo beats missing", "version: 1\nitems:\n  - takeoff:\n      alt_m: 2\n", 4, "unknown key 'alt_m' (did you mean 'alt'?)"),
    ("missing field", mission("waypoint: {x: 1, y: 0}"), 3, "items[0].waypoint: missing 'z'"),
    ("text for a number", mission("takeoff: {alt: '2.5'}"), 3, "items[0].takeoff.alt: expected a number, got the text '2.5' (remove the quotes)"),
    ("yaml 1.1 exponent", mission("takeoff: {alt: 1e2}"), 3, "has a dot and a sign"),
    ("bool for a number", mission("waypoint: {x: true, y: 0, z: 3}"), 3, "expected a number, got true (a boolean)"),
    ("null for a number", "version: 1\nitems:\n  - waypoint:\n      x: 1\n      y:\n      z: 3\n", 5, "items[0].waypoint.y: expected a number, got nothing"),
    ("nan", BLOCK_EE, 7, "items[0].ee.pitch_deg: .nan is not a finite number"),
    ("inf", mission("hold: {s: .inf, z: 3}"), 3, "items[0].hold.s: .inf is not a finite number"),
    ("takeoff at 0", mission("takeoff: {alt: 0}"), 3, "items[0].takeoff.alt: 0 is outside (0, 500] m (above home)"),
    ("ee out of reach", mission("ee: {x: 2.5, y: 0, z: -0.7}"), 3, "items[0].ee.x: 2.5 is beyond ±2 m (beyond any reach of the arm)"),
    ("underground enu", mission("waypoint: {x: 0, y: 0, z: -1}"), 3, "-1 puts the UAV -1 m above home"),
    ("underground ned", mission("waypoint: {x: 0, y: 0, z: 1}", head="frame: ned\n"), 4, "(frame ned: z down: negative is up)"),
    ("too far", mission("waypoint: {x: 900, y: 900, z: 3}"), 3, "items[0].waypoint.x: (900, 900) is 1273 m from home"),
    ("x without y", mission("land: {x: 1}"), 3, "items[0].land.x: needs 'y' too"),
    ("hold without altitude", mission("hold: {s: 3}"), 3, "items[0].hold: hold needs z"),
    ("after landing", mission("takeoff: {alt: 3}", "land: {}", "ee: {x: 0.3, y: 0, z: -0.75}"), 5, "items[2].ee: the vehicle is on the ground after items[1] (land)"),
    ("goto as written", mission("rtl: {}", "goto: {x: 1, y: 0, z: 3}"), 4, "items[1].goto: the vehicle is on the ground after items[0] (rtl)"),
    ("speed last", mission("takeoff: {alt: 3}", "speed: {m_s: 1}"), 4, "items[1].speed: a speed change as the last item changes nothing"),
    ("speed above the limit", mission("speed: {m_s: 3}", "rtl: {}"), 3, "3 m/s is above UAV_VEL_MAX_XY (2 m/s"),
    ("speed as text", mission("speed: {m_s: fast}", "rtl: {}"), 3, "the text 'fast' is not a speed in m/s in (0, 50], 'default'"),
    ("autocontinue not bool", mission("rtl: {autocontinue: 0}"), 3, "items[0].rtl.autocontinue: expected true or false, got 0"),
    ("unknown param", mission("rtl: {}", head="vehicle:\n  params:\n    EE_KP_X: 10\n"), 4, "vehicle.params.EE_KP_X: unknown parameter (did you mean EE_KP_T?)"),
    ("param name case", mission("rtl: {}", head="vehicle:\n  params: {ee_kp_t: 10}\n"), 3, "'ee_kp_t' is not a parameter name"),
    ("start-only param", mission("rtl: {}", head="vehicle:\n  params: {ENV_WALL_X: 0.5}\n"), 3, "vehicle.params.ENV_WALL_X: fixed at the vehicle's start (firmware-sim --set ENV_WALL_X=...)"),
    ("param out of bounds", mission("rtl: {}", head="vehicle:\n  params: {EE_KP_T: -1}\n"), 3, "vehicle.params.EE_KP_T: -1.0 is outside [0, 10000] N/m"),
    ("int param", mission("rtl: {}", head="vehicle:\n  requires: {PC_Z_EN: 0.5}\n"), 3, "vehicle.requires.PC_Z_EN: 0.5 is not an integer"),
    ("param as text", mission("rtl: {}", head="vehicle:\n  params: {EE_KP_T: high}\n"), 3, "expected a number, got the text 'high'"),
    ("defaults typo", mission("rtl: {}", head="defaults: {radius: 1}\n"), 2, "unknown key 'radius' (did you mean 'radius_m'?)"),
    ("bad default", mission("rtl: {}", head="defaults: {radius_m: 0}\n"), 2, "defaults.radius_m: 0 is outside (0, 100] m"),
]


@pytest.mark.parametrize(("text", "line", "needle"), [c[1:] for c in CASES], ids=[c[0] for c in CASES])
def test_every_error_names_its_line(text: str, line: int | None, needle: str) -> None:
    e = error_of(text)
    assert needle in e.reason, str(e)
    assert e.line == line, str(e)
    assert str(e).startswith("m.yaml:" if line is not None else "m.yaml: ") and "\n" not in str(e)


def test_a_file_that_cannot_be_read(tmp_path: Path) -> None:
    missing = tmp_path / "nope.yaml"
    with pytest.raises(MissionFileError, match=r"nope\.yaml: cannot read the file"):
        load_mission(missing)
    folder = tmp_path / "dir.yaml"
    folder.mkdir()
    with pytest.raises(MissionFileError, match="cannot read the file"):
        load_mission(folder)


def test_not_utf8_names_the_line(tmp_path: Path) -> None:
    path = tmp_path / "latin1.yaml"
    path.write_bytes(b"version: 1\nname: caf\xe9\nitems: [rtl: {}]\n")
    with pytest.raises(MissionFileError) as info:
        load_mission(path)
    assert (info.value.line, info.value.reason) == (2, "not UTF-8 text")


def test_a_control_character_names_the_line() -> None:
    e = error_of("version: 1\nitems:\n  - rtl: {}\nname: a\x00b\n")
    assert e.line == 4 and "not allowed" in e.reason


def test_a_utf8_bom_is_fine(tmp_path: Path) -> None:
    path = tmp_path / "bom.yaml"
    path.write_bytes(b"\xef\xbb\xbf" + mission("rtl: {}").encode())
    assert load_mission(path).items == (ReturnToLaunch(),)


def test_a_huge_file_is_refused(tmp_path: Path) -> None:
    path = tmp_path / "huge.yaml"
    path.write_text(mission("rtl: {}") + "#" * (1 << 20))
    with pytest.raises(MissionFileError, match="at most 1048576 bytes"):
        load_mission(path)


def test_more_than_1000_items_is_the_vehicles_limit() -> None:
    e = error_of("version: 1\nitems:\n" + "  - speed: {m_s: 1}\n" * 1000 + "  - rtl: {}\n")
    assert e.line == 2 and "1001 items, at most 1000" in e.reason


def test_an_alias_bomb_stops_with_an_error() -> None:
    lines = ["a0: &a0 [1, 1, 1, 1, 1, 1, 1, 1, 1, 1]"]
    lines += [f"a{i}: &a{i} [{', '.join([f'*a{i - 1}'] * 10)}]" for i in range(1, 7)]
    e = error_of("version: 1\n" + "\n".join(lines) + "\nitems: [rtl: {}]\n")
    assert "aliases expanding" in e.reason


def test_deep_nesting_stops_with_an_error() -> None:
    e = error_of("version: 1\nname: " + "[" * 40 + "]" * 40 + "\nitems: [rtl: {}]\n")
    assert e.line == 2 and "nested more than" in e.reason


def test_valid_yaml_1_1_spellings() -> None:
    plan = parse_mission(mission("waypoint: {x: 1_00, y: 0x10, z: 3.0e+1}", "rtl: {autocontinue: no}"))
    assert plan.items == (Waypoint(100.0, 16.0, 30.0), ReturnToLaunch(autocontinue=False))
    assert parse_mission(mission("speed:\n      m_s: default", "land:", head="frame: ned\n")).items == (Speed("default"), Land())


# --- programmatic plans are validated too ---------------------------------------------------------
def test_constructing_invalid_items_and_plans_raises() -> None:
    with pytest.raises(MissionValueError, match=r"^pitch_deg: 81 is beyond ±80 deg \(RPY singular\)$"):
        EndEffector(0.3, 0.0, -0.7, pitch_deg=81)
    with pytest.raises(MissionValueError, match="not a finite number"):
        Waypoint(math.nan, 0.0, 3.0)
    with pytest.raises(MissionValueError, match="x and y go together"):
        Land(1.0, None)
    with pytest.raises(MissionValueError, match=r"^items\[0\]\.hold: hold needs z"):
        MissionPlan((Hold(1.0),))
    with pytest.raises(MissionValueError, match="frame"):
        MissionPlan((ReturnToLaunch(),), "xyz")  # type: ignore[arg-type]
    assert Waypoint(0, 0, 3, yaw_deg=-180).yaw_deg == 180.0  # stored in (-180, 180]


def test_to_mission_items_needs_home_for_global_frames() -> None:
    plan = parse_mission(mission("rtl: {}"))
    with pytest.raises(ValueError, match="home"):
        to_mission_items(plan, None, position_frame="global_relative_alt_int")
    with pytest.raises(ValueError, match="position_frame"):
        to_mission_items(plan, HOME, position_frame="local_enu")  # type: ignore[arg-type]


# --- the format enforces the limits it shares with the vehicle (uavm_sitl.contracts) ----------------
def _beyond(bound: float) -> float:
    return math.nextafter(bound, math.inf)


EE_AT = "ee: {{x: {x!r}, y: {y!r}, z: {z!r}, roll_deg: {roll!r}, pitch_deg: {pitch!r}, yaw_deg: {yaw!r}}}"
AT_EE = {"x": 0.3, "y": 0.0, "z": -0.7, "roll": 0.0, "pitch": 0.0, "yaw": 0.0}
LIMIT_CASES = [  # (an item at the limit, the same item beyond it, the error's words)
    *((EE_AT.format(**AT_EE | {a: sign * limits.EE_MAX_PITCH_DEG}), EE_AT.format(**AT_EE | {a: sign * _beyond(limits.EE_MAX_PITCH_DEG)}),
       f"beyond ±{limits.EE_MAX_PITCH_DEG:g} deg (RPY singular)") for a in ("pitch",) for sign in (1.0, -1.0)),
    *((EE_AT.format(**AT_EE | {a: sign * limits.EE_MAX_ROLL_YAW_DEG}), EE_AT.format(**AT_EE | {a: sign * _beyond(limits.EE_MAX_ROLL_YAW_DEG)}),
       f"beyond ±{limits.EE_MAX_ROLL_YAW_DEG:g} deg") for a in ("roll", "yaw") for sign in (1.0, -1.0)),
    (EE_AT.format(**AT_EE | {"x": limits.EE_MAX_OFFSET_M}), EE_AT.format(**AT_EE | {"x": _beyond(limits.EE_MAX_OFFSET_M)}),
     f"beyond ±{limits.EE_MAX_OFFSET_M:g} m"),
    (f"waypoint: {{x: {limits.MAX_HORIZONTAL_M!r}, y: 0, z: 3}}", f"waypoint: {{x: {_beyond(limits.MAX_HORIZONTAL_M)!r}, y: 0, z: 3}}",
     f"beyond ±{limits.MAX_HORIZONTAL_M:g} m (from home)"),
    (f"waypoint: {{x: 0, y: 0, z: {limits.MAX_UP_M!r}}}", f"waypoint: {{x: 0, y: 0, z: {_beyond(limits.MAX_UP_M)!r}}}",
     f"beyond ±{limits.MAX_UP_M:g} m"),
    (f"takeoff: {{alt: {limits.MAX_UP_M!r}}}", f"takeoff: {{alt: {_beyond(limits.MAX_UP_M)!r}}}", f"outside (0, {limits.MAX_UP_M:g}] m"),
]  # fmt: skip


@pytest.mark.parametrize(("at", "beyond", "words"), LIMIT_CASES)
def test_an_item_at_a_shared_limit_loads_and_the_vehicle_accepts_it_and_beyond_it_is_refused(at: str, beyond: str, words: str) -> None:
    vehicle_accepts(to_mission_items(parse_mission(mission("takeoff: {alt: 3}", at))))
    assert words in str(error_of(mission("takeoff: {alt: 3}", beyond)))


def test_the_fastest_speed_is_the_registry_s_bound_of_uav_vel_max_xy() -> None:
    fastest = PARAMETERS["UAV_VEL_MAX_XY"].max
    head = f"vehicle: {{params: {{UAV_VEL_MAX_XY: {fastest!r}}}}}\n"
    vehicle_accepts(to_mission_items(parse_mission(mission(f"speed: {{m_s: {fastest!r}}}", "rtl: {}", head=head))))
    assert f"is not a speed in m/s in (0, {fastest:g}]" in str(error_of(mission(f"speed: {{m_s: {_beyond(fastest)!r}}}", "rtl: {}", head=head)))


def test_the_schema_is_valid_draft_2020_12() -> None:
    jsonschema.Draft202012Validator.check_schema(mf.SCHEMA)
    assert mf.SCHEMA["$schema"] == "https://json-schema.org/draft/2020-12/schema"
    assert set(mf.SCHEMA["$defs"]["item"]["properties"]) == set(mf.KINDS)


def test_pip_install_ships_the_schema_and_the_missions() -> None:
    config = tomllib.loads((REPO / "pyproject.toml").read_text())["tool"]["setuptools"]
    assert any(fnmatch("gcs", pattern) for pattern in config["packages"]["find"]["include"])
    globs = config["package-data"]["gcs"]
    shipped = [p.relative_to(REPO / "gcs").as_posix() for p in (REPO / "gcs").glob("*/*") if p.parent.name in ("schemas", "missions")]
    assert shipped and all(any(fnmatch(f, g) for g in globs) for f in shipped), (shipped, globs)
    assert "jsonschema" in " ".join((tomllib.loads((REPO / "pyproject.toml").read_text()))["project"]["dependencies"])
