"""``uavm-gcs --signing-key`` against a real ``firmware-sim`` whose API link (MAVSDK's) requires signing.

One vehicle (``--start ground --signing-require api``, ``--speed max``, ``--log``), shared by
the tests in order: without the key and with a wrong key the commands fail with one line
saying why and change nothing; with the key (the relay of :mod:`gcs.signing_relay` signs
what MAVSDK sends) arm, takeoff, ``params set`` and ``mission upload`` succeed, and
``record`` writes the vehicle's signed frames and ``monitor`` sees it; the vehicle's own log shows that only
signed frames reached its handlers; the key appears in no output, log or recording.
Commands run in-process (``gcs.cli.main``; faster) except one subprocess, whose whole
output (libmavsdk's included) is checked for the key. Every wait is in simulation time
inside the commands; MAVSDK's own retries (wall time) bound the failing ones.
"""

from __future__ import annotations

import hashlib
import json
import logging
import os
import subprocess
import sys
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import pytest

pytest.importorskip("mavsdk", minversion="4.1")

from gcs.cli import main
from uavm_sitl.contracts.protocol.dialect import load_dialect
from uavm_sitl.orchestration.testing import RunningVehicle, running_vehicle

ROOT = Path(__file__).resolve().parents[2]
MISSION = ROOT / "gcs" / "missions" / "takeoff-ee-land.yaml"
PASSPHRASE = "uavm signing test passphrase"
KEY = hashlib.sha256(PASSPHRASE.encode()).digest()
WALL_S = 60.0  # wall seconds the subprocess may take (a safety net)
MAV_CMD_COMPONENT_ARM_DISARM, MAV_CMD_SET_MESSAGE_INTERVAL = 400, 511


@dataclass(frozen=True)
class Vehicle:
    running: RunningVehicle
    key_file: Path
    wrong_key_file: Path
    log_dir: Path

    @property
    def zenoh(self) -> str:
        return self.running.zenoh_endpoint.split(";")[0].strip()  # the readiness line goes on after the endpoint

    def argv(self, *argv: str, key: Path | None = None, timeout: str = "5") -> list[str]:
        extra = ["--signing-key", str(key)] if key is not None else []
        return [*argv, "--connect", self.running.api_url, "--zenoh", self.zenoh, "--timeout", timeout, *extra]


@pytest.fixture(scope="module")
def signed_vehicle(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Vehicle]:
    tmp = tmp_path_factory.mktemp("signing")
    key_file, wrong = tmp / "key", tmp / "wrong-key"
    key_file.write_text(PASSPHRASE + "\n")
    wrong.write_text("not the vehicle's passphrase\n")
    log_dir = tmp / "log"
    with running_vehicle(start="ground", log_dir=log_dir,
                         extra_args=["--signing-key", str(key_file), "--signing-require", "api"]) as running:  # fmt: skip
        assert "signing required on api" in running.ready_line
        yield Vehicle(running, key_file, wrong, log_dir)


@dataclass(frozen=True)
class Result:
    code: int
    out: str
    err: str


_TRANSCRIPT: list[str] = []  # every output of every command of this module, for the key check


def run(capsys: pytest.CaptureFixture[str], argv: list[str]) -> Result:
    capsys.readouterr()
    code = main(argv)
    captured = capsys.readouterr()
    _TRANSCRIPT.extend((captured.out, captured.err))
    return Result(code, captured.out, captured.err)


def ok(result: Result) -> Result:
    assert result.code == 0, f"exit {result.code}\nstdout: {result.out}\nstderr: {result.err}"
    return result


def failed(result: Result, *words: str) -> str:
    """The one-line error of a command that must fail with exit 2 (gcs/errors.py: no answer, refused)."""
    assert result.code == 2, f"exit {result.code}\nstdout: {result.out}\nstderr: {result.err}"
    lines = result.err.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in result.err, result.err
    for word in words:
        assert word in lines[0], lines[0]
    return lines[0]


def status(capsys: pytest.CaptureFixture[str], v: Vehicle) -> dict:  # type: ignore[type-arg]
    return json.loads(ok(run(capsys, v.argv("status", "--json", key=v.key_file))).out)


COMMANDS = (["arm"], ["takeoff", "--alt", "2.5"], ["params", "set", "MIS_TAKEOFF_ALT", "2.5"], ["mission", "upload", str(MISSION)])


def test_without_the_key_commands_get_no_answer_and_say_why(signed_vehicle: Vehicle, capsys: pytest.CaptureFixture[str]) -> None:
    v = signed_vehicle
    for argv in COMMANDS:
        line = failed(run(capsys, v.argv(*argv)), "is heard but does not answer", "ignores our commands", "--signing-key FILE")
        assert line.startswith(f"uavm-gcs: error: {argv[0]}"), line
    # nothing changed (and the vehicle's log shows nothing unsigned reached a handler: the last test)


def test_with_a_wrong_key_the_vehicle_is_not_trusted_and_the_error_says_so(
    signed_vehicle: Vehicle, capsys: pytest.CaptureFixture[str]
) -> None:
    v = signed_vehicle
    for argv in (["arm"], ["params", "set", "MIS_TAKEOFF_ALT", "2.5"]):
        failed(run(capsys, v.argv(*argv, key=v.wrong_key_file, timeout="1.5")),
               f"no vehicle at {v.running.api_url} within 1.5 s", "signed with another key", "is --signing-key right?")  # fmt: skip
    s = status(capsys, v)
    assert s["armed"] is False and s["landed_state"] == "ON_GROUND"


def test_with_the_key_arm_takeoff_params_and_mission_upload_succeed(
    signed_vehicle: Vehicle, capsys: pytest.CaptureFixture[str]
) -> None:
    v = signed_vehicle
    assert "armed" in ok(run(capsys, v.argv("arm", key=v.key_file))).out
    up = ok(run(capsys, v.argv("takeoff", "--alt", "2.5", key=v.key_file))).out
    assert "airborne at" in up and "(target 2.5 m)" in up
    # params set in a subprocess: its whole output (libmavsdk's own lines included) is checked for the key at the end
    argv = [sys.executable, "-m", "gcs.cli", *v.argv("params", "set", "MIS_TAKEOFF_ALT", "3", "--json", key=v.key_file)]
    proc = subprocess.run(argv, capture_output=True, text=True, timeout=WALL_S, cwd=ROOT, check=False)
    _TRANSCRIPT.extend((proc.stdout, proc.stderr))
    assert proc.returncode == 0 and json.loads(proc.stdout)["value"] == 3.0, proc.stderr
    assert "8 items uploaded" in ok(run(capsys, v.argv("mission", "upload", str(MISSION), key=v.key_file))).out
    s = status(capsys, v)
    assert s["armed"] is True and s["landed_state"] == "IN_AIR" and s["connect"] == v.running.api_url  # the user's URL


def test_record_writes_the_vehicles_signed_frames(signed_vehicle: Vehicle, capsys: pytest.CaptureFixture[str], tmp_path: Path) -> None:
    from pymavlink import mavutil

    from uavm_sitl.contracts.protocol.dialect import install_for_mavutil

    v = signed_vehicle
    mcap = tmp_path / "signed.mcap"
    argv = v.argv("record", "--out", str(mcap), "--duration", "5", "--rate", "LOCAL_POSITION_NED=100", "--json", key=v.key_file)
    lines = ok(run(capsys, argv)).out.splitlines()
    summary = json.loads("\n".join(lines[lines.index("{") :]))  # after its progress lines
    assert summary["sysid"] == v.running.system_id and summary["mavlink_messages"] > 0
    tlog = mavutil.mavlink_connection(str(mcap.with_suffix(".tlog")), dialect=install_for_mavutil())
    kinds: dict[str, int] = {}
    acks = []
    try:
        while (msg := tlog.recv_msg()) is not None:
            assert msg.get_msgbuf()[2] & 0x01, msg  # as received: signed (the relay passes verified frames unchanged)
            kinds[msg.get_type()] = kinds.get(msg.get_type(), 0) + 1
            if msg.get_type() == "COMMAND_ACK" and msg.command == MAV_CMD_SET_MESSAGE_INTERVAL:
                acks.append(msg.result)
    finally:
        tlog.close()
    assert kinds.get("HEARTBEAT", 0) >= 4 and kinds.get("LOCAL_POSITION_NED", 0) > 0 and "BAD_DATA" not in kinds
    assert acks and set(acks) == {0}  # the recorder's SET_MESSAGE_INTERVAL went out signed and was ACCEPTED
    blob = mcap.read_bytes() + mcap.with_suffix(".tlog").read_bytes()
    assert KEY not in blob and PASSPHRASE.encode() not in blob


def test_monitor_sees_the_vehicle_through_the_relay(signed_vehicle: Vehicle, capsys: pytest.CaptureFixture[str]) -> None:
    v = signed_vehicle
    out = ok(run(capsys, v.argv("monitor", "--once", "--json", "--no-zenoh", key=v.key_file))).out
    snapshot = json.loads(out.strip().splitlines()[-1])
    assert any(f"vehicle found: system {v.running.system_id}" in entry["text"] for entry in snapshot["log"]), snapshot["log"]


def test_only_signed_frames_reached_the_vehicle_and_no_output_shows_the_key(
    signed_vehicle: Vehicle, caplog: pytest.LogCaptureFixture
) -> None:
    from firmware_sim.io.flight_log import read_inputs

    v = signed_vehicle
    assert v.running.stop() == 0  # SIGTERM: the vehicle's log is complete
    mav = load_dialect().MAVLink(None)
    arms = []
    for entry in read_inputs(v.log_dir):
        if entry.link != "api":
            continue
        # the API link requires signing: every frame it handled carries a signature made with the key
        assert entry.frame[2] & 0x01 and hashlib.sha256(KEY + entry.frame[:-6]).digest()[:6] == entry.frame[-6:], entry
        (msg,) = mav.parse_buffer(entry.frame)
        if msg.get_type() == "COMMAND_LONG" and msg.command == MAV_CMD_COMPONENT_ARM_DISARM:
            arms.append(entry.frame[-13])  # the signature's link id
    # the signed arm got through (MAVSDK may repeat it before the ACK arrives), from this process's relay;
    # the unsigned and wrongly signed attempts never reached the handler
    assert arms and set(arms) == {os.getpid() & 0xFF}
    words = (PASSPHRASE, KEY.hex(), KEY.hex().upper(), repr(KEY))
    texts = [*_TRANSCRIPT, caplog.text]
    assert len(_TRANSCRIPT) > 15 and not any(word in text for word in words for text in texts)


@pytest.fixture(autouse=True)
def _debug_logs(caplog: pytest.LogCaptureFixture) -> Iterator[None]:
    """Every log line of the ground client (libmavsdk's routed ones too) at debug level, kept for the key check."""
    caplog.set_level(logging.DEBUG)
    yield
    _TRANSCRIPT.append(caplog.text)
