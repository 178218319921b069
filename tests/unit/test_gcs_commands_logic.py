"""The I/O-free parts of the uavm-gcs commands (gcs/commands_logic.py, gcs/commands_view.py, gcs/link.py's text log).

Conversions are checked against the code the vehicle runs (uavm_sitl.contracts: home, frames,
set-point limits), parameter files against the registry's loader (what ``firmware-sim
--params`` runs), mission following against event sequences the vehicle produces.
"""

from __future__ import annotations

import asyncio
import math
import struct
from pathlib import Path

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from gcs import commands_logic as cl
from gcs import mission_file as mf
from gcs.commands_view import (
    EeState,
    Passivity,
    VehicleStatus,
    param_lines,
    status_lines,
)
from gcs.link import StatusTexts, Text, reason_of
from uavm_sitl.contracts.errors import ParameterError, UavmError
from uavm_sitl.contracts.geodesy import Home
from uavm_sitl.contracts.limits import EE_MAX_PITCH, EE_MAX_ROLL_YAW
from uavm_sitl.contracts.params import PARAMETERS, ParamSet, parse_param_text
from uavm_sitl.contracts.protocol import frames

MISSIONS = Path(__file__).resolve().parents[2] / "gcs" / "missions"


def _f32(x: float) -> float:
    return struct.unpack("<f", struct.pack("<f", x))[0]


# --- UAV set-points ----------------------------------------------------------------------------
def test_enu_and_ned_targets_are_the_same_point_and_heading() -> None:
    enu = cl.uav_target(2.0, 3.0, 4.0, "enu", yaw_deg=90.0)  # 2 m east, 3 m north, 4 m up, facing north
    ned = cl.uav_target(3.0, 2.0, -4.0, "ned", yaw_deg=0.0)
    assert enu == ned
    assert enu.ned == (3.0, 2.0, -4.0) and enu.enu == (2.0, 3.0, 4.0)
    assert cl.uav_target(0, 0, 3, "enu", 0.0).yaw_ned_deg == 90.0  # ENU yaw 0 faces east
    assert cl.uav_target(0, 0, 3, "enu", -90.0).yaw_ned_deg == 180.0
    assert cl.uav_target(0, 0, 3).yaw_ned_deg is None  # keep the heading


@given(st.floats(-700, 700), st.floats(-700, 700), st.floats(0.5, 400), st.floats(-180, 180))
@settings(max_examples=60, deadline=None)
def test_geodetic_target_is_where_the_vehicle_flies(east: float, north: float, up: float, yaw: float) -> None:
    home = Home(47.39, 8.54, 488.0)
    target = cl.uav_target(east, north, up, "enu", yaw)
    lat, lon, alt, yaw_ned = target.geodetic(home)
    e, n, u = home.enu_from_geodetic(lat, lon, alt)  # what the vehicle's DO_REPOSITION handler computes
    assert math.dist((e, n, u), (east, north, up)) < 1e-6
    assert abs(math.remainder(frames.yaw_enu_from_ned(math.radians(yaw_ned)) - math.radians(yaw), 2 * math.pi)) < 1e-9
    assert math.isnan(cl.uav_target(east, north, up).geodetic(home)[3])


@pytest.mark.parametrize(("args", "words"), [
    ((0.0, 0.0, 0.0, "enu"), "0 m above home"),
    ((0.0, 0.0, 3.0, "ned"), "z is down"),
    ((900.0, 900.0, 3.0, "enu"), "m from home"),
    ((0.0, 0.0, 501.0, "enu"), "outside (0, 500]"),
    ((math.nan, 0.0, 3.0, "enu"), "not a finite number"),
])  # fmt: skip
def test_bad_uav_targets_are_refused_with_the_reason(args: tuple[float, float, float, str], words: str) -> None:
    with pytest.raises(UavmError, match=words.replace("(", r"\(").replace("]", r"\]")):
        cl.uav_target(*args)  # type: ignore[arg-type]


def test_uav_error_is_the_3d_distance() -> None:
    target = cl.uav_target(1.0, 2.0, 3.0)
    assert target.error_m(2.0, 1.0, -3.0) == 0.0
    assert target.error_m(2.0, 1.0, -3.0 + 0.3) == pytest.approx(0.3)


# --- end-effector set-points -------------------------------------------------------------------
def test_a_uav_passing_through_its_target_has_not_reached_it() -> None:
    target = cl.uav_target(0.0, 0.0, 3.0)
    assert target.reached(0.05, 0.0, -3.0, 0.0, 0.1)  # within tolerance, stopped
    assert not target.reached(0.05, 0.0, -3.0, 0.3, 0.1)  # within tolerance at 0.3 m/s: it swings on past
    assert not target.reached(0.2, 0.0, -3.0, 0.0, 0.1)  # stopped short
    assert target.reached(0.0, 0.0, -3.0, 0.99 * cl.UAV_STILL_M_S, 0.1) and not target.reached(0.0, 0.0, -3.0, cl.UAV_STILL_M_S, 0.1)


def test_ee_target_in_radians_as_float32_and_its_limits() -> None:
    t = cl.ee_target(0.45, 0.05, -0.7, 0.0, 5.7, 0.0)
    assert (t.x, t.y, t.z) == (_f32(0.45), _f32(0.05), _f32(-0.7))
    assert t.pitch == pytest.approx(math.radians(5.7), abs=1e-7)
    edge = cl.ee_target(0.3, 0.0, -0.75, 180.0, 80.0, -180.0)
    assert abs(edge.pitch) <= EE_MAX_PITCH and abs(edge.roll) <= EE_MAX_ROLL_YAW and abs(edge.yaw) <= EE_MAX_ROLL_YAW  # the vehicle's bounds
    for bad, words in (((2.5, 0, 0), "beyond ±2 m"), ((0.3, 0, -0.7, 0, 85, 0), "RPY singular"),
                       ((0.3, 0, -0.7, 190, 0, 0), "roll 190"), ((0.3, math.inf, 0), "not a finite")):  # fmt: skip
        with pytest.raises(UavmError, match=words):
            cl.ee_target(*bad)


def test_ee_errors_are_position_and_geodesic_angle() -> None:
    target = cl.ee_target(0.3, 0.0, -0.75, 0.0, 0.0, 0.0)
    state = {"x": 0.3, "y": 0.0, "z": -0.75, "roll": 0.0, "pitch": 0.0, "yaw": math.radians(10.0)}
    position, angle = target.errors(state)
    assert position == pytest.approx(0.0, abs=1e-7) and math.degrees(angle) == pytest.approx(10.0, abs=1e-5)
    flipped = cl.ee_target(0.3, 0.0, -0.75, 180.0, 0.0, 0.0)
    assert flipped.errors({**state, "yaw": 0.0, "roll": -math.pi})[1] < 1e-6  # roll pi and -pi are one orientation


def test_settle_needs_stillness_for_its_whole_time() -> None:
    still = {"vx": 0.001, "vy": 0.0, "vz": 0.0, "roll_rate": 0.0, "pitch_rate": 0.001, "yaw_rate": 0.0}
    moving = {**still, "vx": 0.02}
    settle = cl.Settle(for_s=1.0)
    assert not settle.update(0.0, still)
    assert not settle.update(0.9, still)
    assert not settle.update(0.95, moving)  # motion resets the count
    assert not settle.update(1.5, still)
    assert settle.update(2.5, still)
    assert not cl.Settle().update(0.0, {**still, "yaw_rate": 0.05})


def test_flight_mode_labels_are_px4s() -> None:
    assert cl.px4_label("HOLD") == "AUTO.LOITER" and cl.px4_label("MISSION") == "AUTO.MISSION"
    assert cl.px4_label("RETURN_TO_LAUNCH") == "AUTO.RTL" and cl.px4_label("POSCTL") == "POSCTL"


# --- parameters ----------------------------------------------------------------------------------
def test_parameter_values_are_checked_by_the_registry_with_did_you_mean() -> None:
    spec, value = cl.checked_value("uav_dz", "250")
    assert spec.name == "UAV_DZ" and value == 250.0
    with pytest.raises(ParameterError, match=r"did you mean UAV_DZ\?"):
        cl.checked_value("UAV_DZZ", 1)
    with pytest.raises(ParameterError, match=r"outside \[0, 10000\]"):
        cl.checked_value("UAV_DZ", "2e5")
    with pytest.raises(ParameterError, match="not an integer"):
        cl.checked_value("PC_Z_EN", "0.5")


@pytest.mark.parametrize("value", [0.001, 0.07, 2.5, 44000.0, 1e-4, 0.1, 123.25, 6.02e23])
def test_f32_decimal_is_the_shortest_text_of_the_float32(value: float) -> None:
    short = cl.f32_decimal(_f32(value))
    assert _f32(short) == _f32(value)
    assert len(repr(short)) <= len(repr(value)) + 1


def test_saved_parameters_load_back_with_the_vehicles_loader(tmp_path: Path) -> None:
    vehicle = {name: _f32(float(spec.default)) for name, spec in PARAMETERS.items()}  # what get_all_params returns
    vehicle["UAV_DZ"] = _f32(250.1)
    vehicle["GEAR_X"] = _f32(PARAMETERS["GEAR_X"].max)  # 0.4: its float32 is above the bound, the file says 0.4
    text = cl.dump_params(vehicle, header="saved\nby a test")
    assert text.startswith("# saved\n# by a test\n")
    path = tmp_path / "p.yaml"
    path.write_text(text)
    loaded = ParamSet()
    loaded.load(path)  # firmware-sim --params FILE
    assert {n: _f32(v) for n, v in loaded.items()} == vehicle
    assert parse_param_text(text, "p.yaml") == dict(loaded.items())
    assert "UAV_DZ: 250.1\n" in text and "SIM_DT: 0.001\n" in text and "BAT1_N_CELLS: 12\n" in text and "GEAR_X: 0.4\n" in text


@given(st.sampled_from(sorted(PARAMETERS)), st.data())
@settings(max_examples=200, deadline=None)
def test_any_value_in_bounds_survives_save_and_load(name: str, data: st.DataObject) -> None:
    spec = PARAMETERS[name]
    if spec.type == "int":
        value = float(data.draw(st.integers(int(spec.min), int(spec.max))))
    else:
        value = _f32(data.draw(st.floats(spec.min, spec.max)))  # the vehicle's value as the wire carries it
    loaded = parse_param_text(cl.dump_params({name: value}), "f.yaml")
    assert spec.min <= loaded[name] <= spec.max
    assert _f32(loaded[name]) == _f32(min(max(value, spec.min), spec.max)) or loaded[name] in (spec.min, spec.max)


@pytest.mark.parametrize(("text", "words"), [
    ("UAV_DZ: 300\nEE_KP_T: 1e9\n", "f.yaml:2: EE_KP_T: 1000000000.0 is outside"),
    ("UAV_DZ: 300\nuav_dx: 1\n", r"f.yaml:2: unknown parameter 'uav_dx' \(did you mean UAV_D_X\?\)"),
    ("UAV_DZ: 300\n  x: [\n", "f.yaml:2: not valid YAML"),
    ("UAV_DZ: 300\nUAV_DZ: 100\n", "f.yaml:2: UAV_DZ appears twice"),
    ("- UAV_DZ\n", "f.yaml: expected a mapping"),
    ("", "f.yaml: empty file"),
    ("UAV_DZ: [1, 2]\n", "f.yaml:1: expected NAME: value"),
    ("PC_Z_EN: 0.5\n", "f.yaml:1: PC_Z_EN: 0.5 is not an integer"),
])  # fmt: skip
def test_bad_parameter_files_name_file_and_line(text: str, words: str) -> None:
    with pytest.raises(ParameterError, match=words):
        parse_param_text(text, "f.yaml")


def test_param_load_sets_changes_and_skips_start_only_parameters() -> None:
    vehicle = {"UAV_DZ": 200.0, "EE_KP_T": 100.0, "SIM_DT": _f32(0.001), "ENV_WALL_X": 0.4}
    plan = cl.plan_param_load({"UAV_DZ": 250.0, "EE_KP_T": 100.0, "SIM_DT": 0.001, "ENV_WALL_X": 0.5}, vehicle)
    assert plan.to_set == {"UAV_DZ": 250.0}
    assert plan.unchanged == ("EE_KP_T",)
    assert plan.skipped_same == ("SIM_DT",)  # equal as float32
    assert plan.skipped_different == {"ENV_WALL_X": (0.5, 0.4)}


def test_param_rows_filter_by_glob_and_mark_changes() -> None:
    values = {"EE_KP_T": 100.0, "EE_KD_T": 12.5, "UAV_DZ": 200.0, "X_CUSTOM": 1.0}
    rows = cl.param_rows(values, "ee_*")
    assert [r.name for r in rows] == ["EE_KD_T", "EE_KP_T"]
    lines = param_lines(rows)
    assert "12.5*" in lines[0] and "N*s/m" in lines[0] and "[0, 1000]" in lines[0] and "*" not in lines[1].split()[1]
    assert rows[0].as_json()["changed"] is True and rows[1].as_json()["unit"] == "N/m"
    assert "(not in the registry)" in param_lines(cl.param_rows(values, "X_*"))[0]


# --- missions ------------------------------------------------------------------------------------
def test_mission_budget_covers_holds_and_path() -> None:
    wall = mf.load_mission(MISSIONS / "wall.yaml")
    assert cl.mission_budget_s(wall) == pytest.approx(60.0 + 60.0)
    flight = mf.load_mission(MISSIONS / "takeoff-ee-land.yaml")  # flies in about 32 s
    holds = 1 + 2 + 3
    path = 3 + 2 + 2 + 3  # up 3, east 2, back 2, down 3
    assert cl.mission_budget_s(flight) == pytest.approx(60.0 + holds + path / cl.BUDGET_SPEED_M_S)
    assert cl.ends_on_ground(flight) and not cl.ends_on_ground(wall)


def test_item_labels() -> None:
    flight = mf.load_mission(MISSIONS / "takeoff-ee-land.yaml")
    assert [cl.item_label(i) for i in flight.items] == [
        "takeoff to 3 m", "speed 1 m/s", "waypoint (2, 0, 3) hold 1 s", "ee (0.45, 0.05, -0.7) hold 2 s", "hold 3 s",
        "speed default", "waypoint (0, 0, 3)", "land"]  # fmt: skip


def _fly(follower: cl.MissionFollower, events: list[tuple[str, object]]) -> cl.MissionFollower:
    for kind, value in events:
        if kind == "mode":
            follower.on_mode(str(value))
        elif kind == "armed":
            follower.on_armed(bool(value))
        elif kind == "landed":
            follower.on_landed(str(value))
        elif kind == "reached":
            follower.on_reached(int(value))  # type: ignore[call-overload]
        elif kind == "current":
            seq, state = value  # type: ignore[misc]
            follower.on_current(seq, state)
        else:
            follower.on_text(4, str(value))
    return follower


START = [("armed", True), ("landed", "ON_GROUND"), ("mode", "HOLD"), ("mode", "MISSION"), ("landed", "IN_AIR")]


def test_a_mission_that_lands_finishes_once_landed_and_disarmed() -> None:
    f = _fly(cl.MissionFollower(2, ends_on_ground=True), [*START, ("reached", 0), ("current", (1, 3)), ("reached", 1),
                                                         ("current", (1, 5))])  # fmt: skip
    assert f.complete and not f.finished and f.failure is None  # still in the air
    _fly(f, [("landed", "ON_GROUND"), ("mode", "MISSION")])
    assert not f.finished  # armed: COM_DISARM_LAND has not passed
    _fly(f, [("armed", False)])
    assert f.finished and f.failure is None
    assert _fly(cl.MissionFollower(1, ends_on_ground=True, disarms=False), [*START, ("reached", 0), ("landed", "ON_GROUND")]).finished


def test_stale_state_before_the_mission_mode_does_not_finish_it() -> None:
    f = _fly(cl.MissionFollower(1, ends_on_ground=False), [("current", (0, 5)), ("mode", "HOLD")])
    assert not f.complete and f.failure is None  # a COMPLETE from before the start, and the mode it had
    _fly(f, [("mode", "MISSION"), ("current", (0, 5))])
    assert f.finished


@pytest.mark.parametrize(("events", "words"), [
    ([*START, ("mode", "HOLD")], "left AUTO.MISSION for AUTO.LOITER at item 0 of 3"),
    ([*START, ("reached", 0), ("current", (1, 3)), ("armed", False)], "disarmed in the air at item 1"),
    ([*START, ("text", "Failsafe: gcs link lost, AUTO.RTL")], "Failsafe: gcs link lost"),
])  # fmt: skip
def test_mission_failures(events: list[tuple[str, object]], words: str) -> None:
    f = _fly(cl.MissionFollower(3, ends_on_ground=True), events)
    assert f.failure is not None and words in f.failure and not f.finished


def test_refused_items_are_warnings_and_the_mission_goes_on() -> None:
    f = _fly(cl.MissionFollower(1, ends_on_ground=False), [*START, ("text", "Mission item 0: end-effector set-point refused")])
    assert f.failure is None and f.warnings == ["Mission item 0: end-effector set-point refused"]
    assert _fly(f, [("reached", 0)]).finished


# --- views and the text log ------------------------------------------------------------------------
def test_status_with_nothing_received_shows_na_and_says_why_zenoh_is_missing() -> None:
    status = VehicleStatus(1, "udpin://0.0.0.0:14540", zenoh_endpoint="tcp/127.0.0.1:7447", zenoh_error="cannot connect")
    text = "\n".join(status_lines(status))
    assert "mode" in text and "n/a" in text and "unreachable: cannot connect" in text
    assert status.as_json()["end_effector"] is None and status.as_json()["zenoh"]["error"] == "cannot connect"


def test_status_shows_both_frames_degrees_and_no_negative_zero() -> None:
    status = VehicleStatus(
        2, "udpin://127.0.0.1:1", sim_s=12.5, mode="AUTO.LOITER", armed=True, landed="IN_AIR",
        position_ned=(1.0, 2.0, -3.0), velocity_ned=(-1e-9, 0.0, 0.0), attitude_frd_deg=(0.0, -5.0, 90.0),
        ee=EeState((0.3, 0.0, -0.75, 0.0, math.radians(5.7), 0.0), True, (0.0, -20.0, 0.0)),
        passivity=Passivity(12.0, 1.5, 0.25, 100.0, 0.0, 1.0, 2.0, 3.0, 4.0, True, False),
        battery_v=50.2, battery_pct=97.0, health_ok=True,
    )  # fmt: skip
    text = "\n".join(status_lines(status))
    assert "(  2.00,   1.00,   3.00)" in text  # ENU
    assert "(  1.00,   2.00,  -3.00)" in text  # NED
    assert "-0.00" not in text
    assert "5.70" in text and "|F| 20.00 N" in text and "PC z             ACTIVE" in text
    data = status.as_json()
    assert data["attitude_flu_enu_deg"] == {"roll": 0.0, "pitch": 5.0, "yaw": 0.0}
    assert data["end_effector"]["x_e_f_deg"]["pitch"] == pytest.approx(5.7) and data["end_effector"]["force_n"] == 20.0


def test_refusal_reason_is_the_first_warning_after_the_mark() -> None:
    async def scenario() -> tuple[Text | None, Text | None]:
        log = StatusTexts()
        log.add(Text(3, "old warning", 0.0, 0.0))
        mark = log.mark()
        log.add(Text(6 - 5, "Takeoff detected", 1.0, 0.0))  # info: not a reason
        later = asyncio.get_running_loop().call_later(0.05, log.add, Text(3, "disarm refused: vehicle is in the air", 1.1, 0.0))
        found = await log.first_warning(mark, 2.0)
        later.cancel()
        return found, await log.first_warning(log.mark(), 0.05)

    found, none = asyncio.run(scenario())
    assert found is not None and found.text == "disarm refused: vehicle is in the air" and none is None
    assert reason_of(found.text) == "vehicle is in the air"
    assert reason_of("end-effector set-point refused: the arm is stowed") == "the arm is stowed"
    assert reason_of("end-effector set-point is 1.2 m beyond reach") == "end-effector set-point is 1.2 m beyond reach"


def test_rich_views_render_every_section() -> None:
    from rich.console import Console

    from gcs.commands_view import param_table, status_rich

    console = Console(width=100, record=True, color_system=None)
    status = VehicleStatus(3, "udpin://127.0.0.1:2", zenoh_endpoint="tcp/127.0.0.1:3", zenoh_error="timeout", health_ok=False,
                           health_failing=["gyro"])  # fmt: skip
    console.print(status_rich(status))
    console.print(param_table(cl.param_rows({"UAV_DZ": 250.0})))
    text = console.export_text()
    for words in ("vehicle 3 at udpin://127.0.0.1:2", "UAV (relative to home)", "end-effector", "unreachable: timeout",
                  "NOT ok: gyro", "UAV_DZ", "250*", "N*s/m"):  # fmt: skip
        assert words in text, words
