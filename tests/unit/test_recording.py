"""The recording format of ``uavm-gcs record`` and the pure parts of ``uavm-sitl report``, without a vehicle.

Files are written with :class:`gcs.recording.RecordingWriter` from real pymavlink
frames and Zenoh samples, and read back with pymavlink (the tlog), the ``mcap``
package's own reader and :func:`gcs.recording.read_recording` (also cut short,
as after a ``kill -9``). The report's maths is checked against the vehicle's own
code: eq. (26) of :class:`firmware_sim.core.control.compliance.ComplianceController`,
Lemma 2's T and the frame conventions of :mod:`uavm_sitl.contracts.protocol.frames`.
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import jsonschema
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from mcap.reader import make_reader
from pymavlink import mavutil

from firmware_sim.core.control.compliance import ComplianceController, ComplianceGains
from firmware_sim.core.kinematics import transform_T
from gcs.cli import main as gcs_main
from gcs.record import ArmingWatch, output_paths, parse_rates, summary_line
from gcs.recording import (
    JOIN_SETTLE_SAMPLES,
    RUN_GAP_NS,
    MavlinkClock,
    RecordingWriter,
    SeqTracker,
    Timeline,
    mavlink_document,
    mavlink_schema,
    read_recording,
    tlog_record,
    zenoh_document,
    zenoh_json,
    zenoh_schema,
    zenoh_topic,
)
from uavm_sitl.contracts.errors import UavmError
from uavm_sitl.contracts.params import ParamSet
from uavm_sitl.contracts.protocol import frames
from uavm_sitl.contracts.protocol.dialect import install_for_mavutil, load_dialect
from uavm_sitl.contracts.protocol.zenoh_schema import (
    CommandWrenchSample,
    Kind,
    KinematicState,
    PassivitySample,
    StateSample,
    WrenchSample,
)
from uavm_sitl.contracts.rotations import matrices_from_rpy, matrix_from_rpy, rate_map, rpy_rates, wrap_pi_array
from uavm_sitl.orchestration.cli import main as sitl_main
from uavm_sitl.orchestration.recording_report import (
    Gains,
    SetpointChange,
    attitude_enu_flu,
    ee_setpoint_on_grid,
    hermite,
    infer_scenario,
    origin_row,
    solve_ee_setpoint,
    window_end,
)
from uavm_sitl.orchestration.scenarios import get_scenario

mavutil.set_dialect(install_for_mavutil())
_d = load_dialect()


def _received(*messages: Any) -> list[Any]:
    """The messages as a receiver gets them: packed by one MAVLink 2 encoder (sysid 7), then parsed."""
    tx = _d.MAVLink(None, srcSystem=7, srcComponent=1)
    rx = _d.MAVLink(None)
    out = []
    for msg in messages:
        out.extend(rx.parse_buffer(bytearray(msg.pack(tx))) or [])
    return out


def _telemetry(t_ms: int) -> list[Any]:
    nan = math.nan
    return _received(
        _d.MAVLink_attitude_message(t_ms, 0.01, -0.02, 1.5, 0.1, 0.2, 0.3),
        _d.MAVLink_uavm_ee_state_message(t_ms, 0.3, 0.0, -0.75, 0.0, 0.1, 0.0, 0, 0, 0, 0, 0, 0, -1.0, 0, 0, 1),
        _d.MAVLink_uavm_arm_joint_state_message(t_ms, [0.1] * 6, [0.0] * 6, [nan] * 6),
        _d.MAVLink_statustext_message(6, b"Contact made at t=0.316 s (12.0 N)", 0, 0),
    )


def _samples(step: int, seq: int | None = None) -> list[Any]:
    seq = step if seq is None else seq
    t = step * 1e-3
    return [
        WrenchSample(seq, step, t, (-1.5, 0.0, 0.0), (0.0, 0.0, 0.0)),
        CommandWrenchSample(seq, step, t, (30.0, 0.0, -0.1), (0.0, 0.01, 0.0)),
        PassivitySample(seq, step, t, 0.1, 0.2, 0.0, 0.0, 1.0, 2.0, 3.0, 4.0, False, True),
        StateSample(seq, step, t, _kinematic(0.0), _kinematic(0.01)),
    ]


def _kinematic(offset: float) -> KinematicState:
    return KinematicState((1.0 + offset, 2.0, 3.0), (0.0, 0.0, 0.6, 0.8), (0.1, 0.0, -0.2), (0.0, 0.01, 0.0), (0.1,) * 6)


def _write(path: Path, steps: range, flush_every: int = 0) -> RecordingWriter:
    writer = RecordingWriter(path, path.with_suffix(".tlog"), {"connect": "udpin://127.0.0.1:1"})
    for k in steps:
        if k % 20 == 0:
            for msg in _telemetry(k):
                writer.mavlink(msg, k * 1_000_000, 1_700_000_000_000_000_000 + k * 100_000)
        for s in _samples(k):
            writer.zenoh(s, 7, round(s.t * 1e6) * 1000, 1_700_000_000_000_000_000 + k * 100_000)
        if flush_every and (k + 1) % flush_every == 0:
            writer.flush()
    return writer


# --- the files ------------------------------------------------------------------------------------
def test_tlog_record_is_pymavlink_framing() -> None:
    msg = _telemetry(5)[0]
    record = tlog_record(1_700_000_000_123_456, msg.get_msgbuf())
    assert record[:8] == (1_700_000_000_123_456).to_bytes(8, "big") and record[8:] == bytes(msg.get_msgbuf())


def test_written_files_reopen_with_pymavlink_and_the_mcap_reader(tmp_path: Path) -> None:
    path = tmp_path / "f.mcap"
    _write(path, range(100)).close({"done": True})

    log = mavutil.mavlink_connection(str(path.with_suffix(".tlog")))
    tlog = []
    while (m := log.recv_match()) is not None:
        tlog.append(m)
    assert [m.get_type() for m in tlog[:4]] == ["ATTITUDE", "UAVM_EE_STATE", "UAVM_ARM_JOINT_STATE", "STATUSTEXT"]
    assert len(tlog) == 20 and tlog[4].time_boot_ms == 20
    assert tlog[1]._timestamp == pytest.approx(1_700_000_000.0, abs=1e-6)  # wall time, s
    assert tlog[3].text == "Contact made at t=0.316 s (12.0 N)"

    with open(path, "rb") as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        # and the robot in 3D from the 100 state samples (0.1 s): /tf every 20 ms, /scene with the first
        assert summary is not None and summary.statistics.message_count == 20 + 400 + 5 + 1
        by_topic: dict[str, list[Any]] = {}
        validators: dict[int, Any] = {}
        for schema, channel, message in reader.iter_messages():
            assert schema.encoding == "jsonschema" and channel.message_encoding == "json"
            doc = json.loads(message.data)
            if schema.id not in validators:
                jsonschema.Draft202012Validator.check_schema(json.loads(schema.data))
                validators[schema.id] = jsonschema.Draft202012Validator(json.loads(schema.data))
            validators[schema.id].validate(doc)  # every message fits its schema
            by_topic.setdefault(channel.topic, []).append((message.log_time, message.publish_time, doc))
    assert sorted(by_topic) == [
        "/mavlink/ATTITUDE", "/mavlink/STATUSTEXT", "/mavlink/UAVM_ARM_JOINT_STATE", "/mavlink/UAVM_EE_STATE",
        "/scene", "/tf", "uavm/7/arm/command_wrench", "uavm/7/arm/wrench", "uavm/7/passivity", "uavm/7/state",
    ]  # fmt: skip
    log_time, publish_time, doc = by_topic["uavm/7/passivity"][42]
    assert (log_time, publish_time) == (42_000_000, 1_700_000_000_004_200_000)
    assert doc == zenoh_document(_samples(42)[2])
    state = by_topic["uavm/7/state"][42][2]
    assert state == zenoh_document(_samples(42)[3])
    assert state["truth"]["quaternion"] == {"x": 0.0, "y": 0.0, "z": 0.6, "w": 0.8} and state["estimate"]["r_f"]["x"] == 1.01
    ee = by_topic["/mavlink/UAVM_EE_STATE"][1][2]
    assert ee["time_boot_ms"] == 20 and ee["mavlink_header"] == {"system_id": 7, "component_id": 1, "sequence": 0, "message_id": 56001}
    assert by_topic["/mavlink/UAVM_ARM_JOINT_STATE"][0][2]["torque"] == [None] * 6  # NaN -> null: strict JSON

    recording = read_recording(path)
    assert not recording.truncated and recording.summary() == {"done": True}
    assert recording.metadata["uavm.recording"][0]["format"] == "uavm-recording/1"
    assert [m.data["step"] for m in recording.topic("uavm/7/arm/wrench")] == list(range(100))


def test_a_recording_cut_anywhere_reads_up_to_its_last_complete_chunk(tmp_path: Path) -> None:
    path = tmp_path / "cut.mcap"
    writer = _write(path, range(400), flush_every=100)  # four chunks on disk, then killed: no footer
    writer._mcap_file.flush()
    data = path.read_bytes()
    writer.close()
    full = path.read_bytes()
    assert full.startswith(data)
    seen = []
    for cut in [*range(0, len(data), len(data) // 50 + 1), len(data)]:
        (tmp_path / "c.mcap").write_bytes(data[:cut])
        recording = read_recording(tmp_path / "c.mcap")
        steps = [m.data["step"] for m in recording.topic("uavm/7/passivity")]
        assert recording.truncated and steps == list(range(len(steps)))  # a prefix, nothing garbled
        seen.append(len(steps))
    assert seen == sorted(seen) and set(seen) == {0, 100, 200, 300, 400}  # whole chunks, each one flush
    (tmp_path / "c.mcap").write_bytes(full[: len(data)])
    assert len(read_recording(tmp_path / "c.mcap").topic("uavm/7/passivity")) == 400


def test_read_recording_refuses_what_is_not_mcap(tmp_path: Path) -> None:
    (tmp_path / "x.mcap").write_bytes(b"not an mcap file at all")
    with pytest.raises(UavmError, match="not an MCAP file"):
        read_recording(tmp_path / "x.mcap")
    with pytest.raises(UavmError, match="cannot read"):
        read_recording(tmp_path / "missing.mcap")


# --- JSON ------------------------------------------------------------------------------------------
finite = st.floats(allow_nan=False, allow_infinity=False)
any_float = st.floats(allow_nan=True, allow_infinity=True)


_VALIDATORS = {kind: jsonschema.Draft202012Validator(zenoh_schema(kind)) for kind in Kind}
_KIND = {WrenchSample: Kind.WRENCH, CommandWrenchSample: Kind.COMMAND_WRENCH, PassivitySample: Kind.PASSIVITY,
         StateSample: Kind.STATE}  # fmt: skip


def _strict(text: str) -> Any:
    return json.loads(text, parse_constant=lambda c: pytest.fail(f"non-strict JSON constant {c}"))


@settings(max_examples=80, deadline=None)
@given(st.integers(0, 2**63), finite, st.lists(any_float, min_size=8, max_size=8), st.booleans(), st.booleans())
def test_zenoh_json_is_strict_json_of_the_sample(seq: int, t: float, v: list[float], az: bool, aw: bool) -> None:
    samples = [
        WrenchSample(seq, seq, t, (v[0], v[1], v[2]), (v[3], v[4], v[5])),
        CommandWrenchSample(seq, seq, t, (v[0], v[1], v[2]), (v[3], v[4], v[5])),
        PassivitySample(seq, seq, t, *v, az, aw),
        StateSample(seq, seq, t, _state_of(v, 0), _state_of(v, 0)),  # ideal sensing: both halves equal
        StateSample(seq, seq, t, _state_of(v, 0), _state_of(v, 3)),
    ]
    for sample in samples:
        doc = _strict(zenoh_json(sample).decode())
        expected = _strict(json.dumps(zenoh_document(sample)).replace("-Infinity", "null").replace("Infinity", "null").replace("NaN", "null"))
        assert doc == expected  # the fast template writes what json.dumps would, NaN and Inf as null
        _VALIDATORS[_KIND[type(sample)]].validate(doc)


def _state_of(v: list[float], shift: int) -> KinematicState:
    """A KinematicState of the eight floats ``v`` repeated, rotated by ``shift``."""
    f = [v[(i + shift) % 8] for i in range(19)]
    return KinematicState((f[0], f[1], f[2]), (f[3], f[4], f[5], f[6]), (f[7], f[8], f[9]), (f[10], f[11], f[12]),
                          (f[13], f[14], f[15], f[16], f[17], f[18]))  # fmt: skip


def test_zenoh_topics_are_the_key_expressions() -> None:
    assert [zenoh_topic(s, 12) for s in _samples(1)] == [
        "uavm/12/arm/wrench", "uavm/12/arm/command_wrench", "uavm/12/passivity", "uavm/12/state",
    ]  # fmt: skip


def test_mavlink_schemas_follow_the_dialect() -> None:
    for msg in _telemetry(3):
        schema = mavlink_schema(msg)
        jsonschema.validate(mavlink_document(msg), schema)
    joints = mavlink_schema(_telemetry(3)[2])
    assert joints["title"] == "mavlink.UAVM_ARM_JOINT_STATE"
    assert joints["properties"]["position"]["maxItems"] == 6 and "unit rad" in joints["properties"]["position"]["description"]
    assert mavlink_schema(_telemetry(3)[3])["properties"]["text"]["type"] == "string"


# --- runs, clocks, sequence numbers --------------------------------------------------------------
def test_timeline_continues_across_runs() -> None:
    timeline = Timeline()
    assert timeline.log_time_ns(0, 5_000_000_000) == 5_000_000_000
    assert timeline.log_time_ns(1, 0) == 5_000_000_000 + RUN_GAP_NS  # the next run starts after the last log time
    assert timeline.new_runs == [(1, 5_000_000_000 + RUN_GAP_NS)]
    assert timeline.log_time_ns(0, 5_010_000_000) == 5_010_000_000  # a late sample of run 0 keeps its time
    assert timeline.log_time_ns(1, 20) == 6_000_000_020 and timeline.runs == 2


def test_mavlink_clock_counts_runs_and_simulated_time() -> None:
    clock = MavlinkClock()
    assert [clock.update(t) for t in (100, 100, 2100)] == [False, False, False]
    assert clock.recorded_ms == 2000
    assert clock.update(0) and clock.run == 1  # the vehicle restarted
    clock.update(500)
    assert clock.recorded_ms == 2500 and clock.sim_ns == 500_000_000


def test_seq_tracker_counts_gaps_and_joins() -> None:
    tracker = SeqTracker()
    runs = [tracker.observe(seq, 1, 0) for seq in (40, 41, 45, 46)]  # joined at 40, zenoh skipped 3 while settling
    assert runs == [0] * 4 and (tracker.dropped, tracker.join_skipped) == (0, 3) and tracker.joined == [(0, 40)]
    for seq in range(47, 47 + JOIN_SETTLE_SAMPLES):
        tracker.observe(seq, 1, 0)
    tracker.observe(200, 1, 0)  # a gap once settled: dropped
    assert (tracker.dropped, tracker.join_skipped) == (200 - 47 - JOIN_SETTLE_SAMPLES, 3)
    dropped = tracker.dropped
    assert tracker.observe(0, 1, 0) == 1  # its sequence went back: the vehicle restarted (Zenoh saw it first)
    assert tracker.observe(1, 1, 1) == 1 and tracker.dropped == dropped
    for seq in range(2, 2 + JOIN_SETTLE_SAMPLES):
        tracker.observe(seq, 1, 1)
    assert tracker.observe(900, 2, 1) == 1 and tracker.dropped == dropped + 900 - 2 - JOIN_SETTLE_SAMPLES  # renewed, same run
    assert tracker.observe(20, 3, 2) == 2 and tracker.joined[-1] == (2, 20)  # renewed after a restart MAVLink saw
    assert tracker.received == 4 + JOIN_SETTLE_SAMPLES + 1 + 2 + JOIN_SETTLE_SAMPLES + 2


def test_arming_watch() -> None:
    watch = ArmingWatch()
    assert not watch.update(0)  # disarmed from the start: not a stop
    assert not watch.update(_d.MAV_MODE_FLAG_SAFETY_ARMED | 1)
    assert watch.update(1)


# --- options --------------------------------------------------------------------------------------
def test_output_paths(tmp_path: Path) -> None:
    assert output_paths(tmp_path / "a.mcap", False) == (tmp_path / "a.mcap", tmp_path / "a.tlog")
    with pytest.raises(UavmError, match="suffix .mcap"):
        output_paths(tmp_path / "a.tlog", False)
    (tmp_path / "b.tlog").write_bytes(b"")
    with pytest.raises(UavmError, match="b.tlog exists; use --force"):
        output_paths(tmp_path / "b.mcap", False)
    assert output_paths(tmp_path / "b.mcap", True)[1] == tmp_path / "b.tlog"


def test_parse_rates() -> None:
    assert parse_rates(["local_position_ned=100", "ATTITUDE=2.5"], _d) == {32: 100.0, 30: 2.5}
    for bad in ("NOPE=1", "ATTITUDE", "ATTITUDE=0", "ATTITUDE=x", "ATTITUDE=inf"):
        with pytest.raises(UavmError, match="--rate"):
            parse_rates([bad], _d)


def test_summary_line() -> None:
    summary = {
        "mcap": "f.mcap", "tlog": "f.tlog", "sim_time_s": 12.5, "runs": 2, "mavlink_messages": 10, "mavlink_types": 3,
        "zenoh_dropped": 0,
        "zenoh": {"uavm/1/passivity": {"samples": 5, "dropped": 0, "joined": [{"run": 0, "seq": 4}, {"run": 1, "seq": 9}]}},
    }  # fmt: skip
    assert summary_line(summary) == (
        "recorded 12.500 s of simulation time (2 vehicle runs): 10 MAVLink messages (3 types) -> f.tlog; "
        "Zenoh samples uavm/1/passivity 5, 0 dropped (joined run 0 at seq 4, run 1 at seq 9) -> f.mcap"
    )


# --- the report's maths ---------------------------------------------------------------------------
@settings(max_examples=100, deadline=None)
@given(
    st.lists(st.floats(-1.0, 1.0), min_size=6, max_size=6),
    st.lists(st.floats(-1.0, 1.0), min_size=6, max_size=6),
    st.lists(st.floats(-0.5, 0.5), min_size=6, max_size=6),
)
def test_eq26_solved_for_the_setpoint_gives_it_back(x: list[float], xdot: list[float], step: list[float]) -> None:
    params = ParamSet({"EE_KP_T": 120.0, "EE_KP_R": 80.0, "EE_KD_T": 12.0, "EE_KD_R": 7.0})
    controller = ComplianceController(ComplianceGains.from_params(params))
    x_e = np.array(x) * np.array([1, 1, 1, 1.2, 1.2, 2.5])  # pitch within +-1.2 rad: T is regular
    x_des = x_e + np.array(step)
    x_des[3:] = wrap_pi_array(x_des[3:])
    T = transform_T(matrices_from_rpy(x_e[None, 3:])[0], x_e[3:])
    eta_m = controller.update(x_e, np.array(xdot), x_des, np.eye(6), T, np.zeros(6)).eta_m  # the vehicle's eq. (26)
    solved = solve_ee_setpoint(x_e[None], np.array(xdot)[None], eta_m[None], Gains.from_params(dict(params)))[0]
    error = solved - x_des
    error[3:] = wrap_pi_array(error[3:])
    assert np.abs(error).max() < 1e-9


def test_a_setpoint_change_is_placed_at_the_step_it_acted_from() -> None:
    n = 200
    eta_m = np.cumsum(np.full((n, 6), 0.01), axis=0)  # smooth, then a jump of the spring force at row 123
    eta_m[123:, 0] += 30.0
    rows = np.arange(0, n, 20)
    solutions = np.where((rows >= 123)[:, None], [0.6, 0, -0.75, 0, 0, 0], [0.3, 0, -0.75, 0, 0, 0]) + 1e-7 * np.sin(rows)[:, None]
    x_des, changes = ee_setpoint_on_grid(rows, solutions, eta_m)
    assert [c.row for c in changes] == [123]
    assert x_des[122, 0] == pytest.approx(0.3, abs=1e-6) and x_des[123, 0] == pytest.approx(0.6, abs=1e-6)
    wall = get_scenario("wall")
    assert origin_row(wall, changes, 1e-3) == (123, changes[0])
    free = get_scenario("free-flight")  # its x_e step comes 15 s after the origin; this change is not that step
    assert origin_row(free, changes, 1e-3) == (0, changes[0])
    assert origin_row(wall, [], 1e-3) == (0, None)


def test_hermite_is_exact_for_cubics_and_holds_outside() -> None:
    t = np.array([0.0, 0.02, 0.05, 0.06])
    def f(x):
        return 2.0 * x**3 - x**2 + 0.5 * x + 1.0
    def df(x):
        return 6.0 * x**2 - 2.0 * x + 0.5
    grid = np.linspace(-0.01, 0.07, 81)
    got = hermite(t, f(t), df(t), grid)[:, 0]
    inside = (grid >= 0) & (grid <= 0.06)
    assert np.allclose(got[inside], f(grid[inside]), atol=1e-12)
    assert got[0] == f(0.0) and got[-1] == pytest.approx(f(0.06))


@settings(max_examples=100, deadline=None)
@given(st.floats(-3.0, 3.0), st.floats(-1.4, 1.4), st.floats(-3.1, 3.1), st.lists(st.floats(-2, 2), min_size=3, max_size=3))
def test_attitude_and_rates_convert_like_the_vehicle(roll: float, pitch: float, yaw: float, w: list[float]) -> None:
    R_enu_flu = matrix_from_rpy((roll, pitch, yaw))
    a = frames.attitude_fields(R_enu_flu, w)  # what ATTITUDE carries (NED/FRD)
    rpy = attitude_enu_flu(np.array([a.roll]), np.array([a.pitch]), np.array([a.yaw]))[0]
    assert np.allclose(matrices_from_rpy(rpy[None])[0], R_enu_flu, atol=1e-9)
    w_flu = np.array(frames.flu_from_frd((a.rollspeed, a.pitchspeed, a.yawspeed)))
    assert np.allclose(rate_map(rpy) @ rpy_rates(rpy[None], w_flu[None])[0], w, atol=1e-9)


def test_infer_scenario() -> None:
    none = np.zeros((10, 3))
    wall = np.zeros((10, 3))
    wall[4:, 0] = -12.0
    springs = wall.copy()
    springs[4:, 2] = 3.0
    assert [infer_scenario(f) for f in (none, wall, springs)] == ["free-flight", "wall", "springs"]


def test_the_series_ends_at_the_duration_or_the_next_setpoint_change() -> None:
    step, stow = SetpointChange(1000, (0.6,) + (0.0,) * 5), SetpointChange(30_000, (0.47,) + (0.0,) * 5)
    assert window_end(1000, step, [step, stow], 100_000, 1e-3, 60.0) == 30_000  # the arm stowed for landing
    assert window_end(1000, step, [step], 100_000, 1e-3, 60.0) == 61_000
    assert window_end(1000, step, [step], 20_000, 1e-3, 60.0) == 20_000
    assert window_end(0, None, [], 20_000, 1e-3, 5.0) == 5_000


def test_report_refuses_a_recording_without_its_zenoh_part(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    path = tmp_path / "m.mcap"
    writer = RecordingWriter(path, path.with_suffix(".tlog"), {})
    for k in range(0, 200, 20):
        for msg in _telemetry(k):
            writer.mavlink(msg, k * 1_000_000, k)
    writer.close()
    assert sitl_main(["report", str(path), "--out", str(tmp_path / "out")]) == 2
    assert "has no complete Zenoh part" in capsys.readouterr().err
    assert not (tmp_path / "out").exists()  # nothing written


def test_the_uav_setpoint_comes_from_position_target_or_the_scenario() -> None:
    from uavm_sitl.orchestration.recording_report import RunData, Stream
    from uavm_sitl.orchestration.recording_report.series import _uav_setpoint

    empty = Stream(np.array([]), {})
    target = Stream(np.array([1.0, 2.0]), {"x": np.array([5.0, 6.0]), "y": np.array([1.0, 2.0]), "z": np.array([-3.0, -4.0])})
    data = RunData(0, 1, np.arange(3000.0), 1e-3, np.zeros((3000, 3)), np.zeros((3000, 6)), {}, np.zeros(3000), {},
                   {"POSITION_TARGET_LOCAL_NED": target})  # fmt: skip
    t = np.array([0.5, 1.5, 2.5])
    source, sp = _uav_setpoint(data, get_scenario("wall"), t, 0.0)
    assert source == "POSITION_TARGET_LOCAL_NED"
    assert sp.tolist() == [[1.0, 5.0, 3.0], [1.0, 5.0, 3.0], [2.0, 6.0, 4.0]]  # NED -> ENU, held
    data.mavlink["POSITION_TARGET_LOCAL_NED"] = empty
    source, sp = _uav_setpoint(data, get_scenario("free-flight"), t, 0.5)
    assert source == "scenario" and sp.tolist() == [[10.0, 10.0, 10.0]] * 3  # from the scenario's origin on


class _CountingWriter:
    def __init__(self) -> None:
        self.flushes = 0

    def flush(self) -> None:
        self.flushes += 1


def test_a_writer_behind_does_not_call_a_live_vehicle_lost(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """Silence counts from the last message *received* (the reader thread), not the last one written."""
    from gcs.record import LINK_LOSS_S, Recorder, RecordOptions

    options = RecordOptions(mcap=tmp_path / "r.mcap", tlog=tmp_path / "r.tlog", connect="udpin://127.0.0.1:9",
                            pymavlink_url="udpin:127.0.0.1:9", timeout_s=1.0, until_exit_s=2.0)  # fmt: skip
    writer = _CountingWriter()
    recorder = Recorder(options, conn=None, writer=writer, out=lambda text: None)  # type: ignore[arg-type]
    try:
        recorder.vehicle.sysid, recorder.vehicle.last_mav_wall = 5, 100.0  # the last message written
        recorder.reader.heard[5] = 104.5  # received since, still waiting in the inbox
        recorder._check_stops(105.0)
        assert not recorder.vehicle.lost and recorder.stop_reason is None and writer.flushes == 0
        recorder._check_stops(104.5 + LINK_LOSS_S)  # now silent for LINK_LOSS_S since it was last heard
        assert recorder.vehicle.lost and recorder.vehicle.losses == 1 and writer.flushes == 1
        assert recorder.stop_reason == "the vehicle has been silent for 2 s"
        assert "lost the vehicle: no MAVLink for 3 s of wall time" in capsys.readouterr().err
    finally:
        recorder.zenoh.close()


@pytest.mark.parametrize("args", [[], ["x.mcap", "--out", "d"], ["--out", "d", "x.mcap", "--scenario", "wall", "--json"]])
def test_uavm_gcs_report_says_in_one_line_where_the_report_went(args: list[str], capsys: pytest.CaptureFixture[str]) -> None:
    assert gcs_main(["report", *args]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "uavm-sitl report RECORDING --out DIR" in err
