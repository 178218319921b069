"""The MAVLink fuzz campaign, short (5,000 frames, fixed seed), plus checks that its checks can fail.

The long campaign (100,000 frames, ``make test-long``) is also a command:
``python -m tests.fuzz.mavlink_fuzz --frames 100000 --seed 1``.
"""

from __future__ import annotations

from pathlib import Path
from types import SimpleNamespace

import pytest

from firmware_sim.io.flight_log import FlightLog
from tests.fuzz.fuzz_frames import IMPLEMENTED_COMMANDS, TEMPLATES, FrameGenerator
from tests.fuzz.mavlink_fuzz import (
    Report,
    StreamChecks,
    changed_params,
    check_states,
    handler_errors,
    run_campaign,
)
from uavm_sitl.contracts.params import ParamSet
from uavm_sitl.contracts.protocol.dialect import load_dialect
from uavm_sitl.contracts.protocol.px4_modes import Px4Mode

_d = load_dialect()
SHORT_FRAMES, SHORT_SEED = 5000, 20261213


@pytest.fixture(scope="module")
def report() -> Report:
    return run_campaign(SHORT_FRAMES, SHORT_SEED)


def test_the_vehicle_survives_the_short_campaign(report: Report) -> None:
    assert report.frames_sent == SHORT_FRAMES
    assert report.failures() == [], report.summary()
    assert report.states_checked > 0 and report.params_checked > 0
    assert report.max_attitude_gap_ms > 0 and report.max_heartbeat_gap_ms > 0  # the streams were watched


def test_every_handled_message_was_sent_mutated_and_truncated(report: Report) -> None:
    for name in TEMPLATES:
        assert report.sent_by_kind[f"mutated:{name}"] > 0, name
        assert report.sent_by_kind[f"truncated:{name}"] > 0, name
        assert report.sent_by_kind[f"header:{name}"] > 0, name
    assert report.sent_by_kind["random"] > 0 and report.sent_by_kind["packed"] > 0


def test_the_handlers_were_reached(report: Report) -> None:
    """Each handler's own reply came back: the frames passed the parser and the address check."""
    for reply in ("COMMAND_ACK", "PARAM_VALUE", "PARAM_ERROR", "MISSION_ACK", "MISSION_COUNT", "MISSION_REQUEST_INT",
                  "MISSION_CURRENT", "STATUSTEXT", "TIMESYNC", "FILE_TRANSFER_PROTOCOL", "MESSAGE_INTERVAL",
                  "AUTOPILOT_VERSION"):  # fmt: skip
        assert report.replies_by_type[reply] > 0, reply
    acked = {command for command, _ in report.acks_by_result}
    assert set(IMPLEMENTED_COMMANDS) <= acked
    assert (176, _d.MAV_RESULT_DENIED) in report.acks_by_result  # a refusal path ran, not only the happy one
    assert any(result == _d.MAV_RESULT_UNSUPPORTED for _, result in report.acks_by_result)


LONG_FRAMES, LONG_SEED = 100_000, 1


@pytest.mark.long
def test_the_vehicle_survives_the_long_campaign() -> None:
    long = run_campaign(LONG_FRAMES, LONG_SEED)
    assert long.frames_sent == LONG_FRAMES
    assert long.failures() == [], long.summary()


def test_the_frame_sequence_is_deterministic() -> None:
    first = [f.data for f in FrameGenerator(7, 21).frames(300)]
    assert first == [f.data for f in FrameGenerator(7, 21).frames(300)]
    assert first != [f.data for f in FrameGenerator(8, 21).frames(300)]


def test_mutated_frames_pass_the_parser() -> None:
    """The CRC is recomputed: a vehicle-side parser decodes every mutated frame."""
    parser = _d.MAVLink(None)
    frames = [f for f in FrameGenerator(3, 21).frames(500) if f.kind.startswith("mutated:")]
    for frame in frames:
        msgs = parser.parse_buffer(frame.data) or []
        assert [m.get_type() for m in msgs] == [frame.kind.split(":", 1)[1]]


# --- the checks themselves fail when they should -----------------------------------------------
def _hb(mode: Px4Mode) -> SimpleNamespace:
    return _msg("HEARTBEAT", custom_mode=int(mode))


def _msg(kind: str, **fields: object) -> SimpleNamespace:
    return SimpleNamespace(get_type=lambda: kind, **fields)


def test_an_unexplained_mode_change_fails() -> None:
    report = Report(0)
    checks = StreamChecks(report)
    checks.on_message(_hb(Px4Mode.AUTO_LOITER))
    checks.on_message(_msg("COMMAND_ACK", command=176, result=_d.MAV_RESULT_DENIED))
    checks.on_message(_hb(Px4Mode.AUTO_LAND))
    assert any("unexplained" in f for f in report.failures())


def test_a_mode_change_with_its_accepted_command_passes() -> None:
    report = Report(0)
    checks = StreamChecks(report)
    checks.on_message(_hb(Px4Mode.AUTO_LOITER))
    checks.on_message(_msg("COMMAND_ACK", command=21, result=_d.MAV_RESULT_ACCEPTED))
    checks.on_message(_hb(Px4Mode.AUTO_LAND))
    checks.on_message(_msg("STATUSTEXT", text="Failsafe: GCS link lost, AUTO.RTL"))
    checks.on_message(_hb(Px4Mode.AUTO_RTL))
    assert report.failures() == [] and len(report.mode_changes) == 2


def test_a_telemetry_pause_fails() -> None:
    report = Report(0)
    checks = StreamChecks(report)
    for t in (0, 20, 40, 71):
        checks.on_message(_msg("ATTITUDE", time_boot_ms=t))
    assert report.failures() == ["ATTITUDE paused 31 ms"]


def test_a_heartbeat_pause_fails() -> None:
    report = Report(0)
    checks = StreamChecks(report)
    for t in (0, 1000, 2501):
        checks.on_message(_msg("SYSTEM_TIME", time_boot_ms=t))
        checks.on_message(_hb(Px4Mode.AUTO_LOITER))
    assert report.failures() == ["HEARTBEAT paused 1501 ms"]


def test_handler_tracebacks_are_found() -> None:
    stderr = (
        "firmware-sim: t=0.100 s: hello\n"
        "firmware-sim: error handling COMMAND_LONG from 250/190\n"
        "Traceback (most recent call last):\n"
        '  File "x.py", line 1, in f\n'
        "ValueError: cannot convert float NaN to integer\n"
        "firmware-sim: t=0.200 s: later\n"
    )
    assert handler_errors(stderr) == ["error handling COMMAND_LONG from 250/190: ValueError: cannot convert float NaN to integer"]
    assert handler_errors("firmware-sim: t=0.1 s: fine\n") == []


def test_a_changed_parameter_fails() -> None:
    before = {0: ("UAV_DZ", 200.0, 9), 1: ("PC_Z_EN", 1.4e-45, 6)}
    assert changed_params(before, dict(before)) == []
    assert changed_params(before, {0: ("UAV_DZ", 250.0, 9), 1: before[1]}) == ["parameter UAV_DZ changed: (200.0, 9) -> (250.0, 9)"]
    assert len(changed_params(before, {0: before[0]})) == 1  # a parameter that no longer answers


def test_a_non_finite_state_fails(tmp_path: Path) -> None:
    log = FlightLog(tmp_path, ParamSet(), {}, 2, 1, 0.001)
    log.state(0, 0.0, [0.0, 1.0], [0.0])
    log.state(10, 0.01, [0.0, float("nan")], [0.0])
    log.close()
    report = Report(0)
    check_states(tmp_path, report)
    assert report.states_checked == 2 and report.failures() == ["non-finite state at t = 0.01 s"]
