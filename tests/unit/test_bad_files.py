"""Every file the project reads from a user, fed bad content: one line naming the file (and the line), exit 2.

The files:

========================  =========================================  ===================================
command                   file                                       reader
========================  =========================================  ===================================
firmware-sim --params     YAML ``NAME: value``                       uavm_sitl.contracts.params.read_param_file
uavm-sitl scenario        --params FILE, the same                    uavm_sitl.contracts.params.read_param_file
uavm-gcs params load      the same                                   uavm_sitl.contracts.params.read_param_file
firmware-sim --replay     DIR/run.json, DIR/params.yaml,             firmware_sim.io.flight_log.read_run,
                          DIR/inputs.jsonl                           read_param_file, read_inputs
firmware-sim --signing-   one line: 64 hex digits or a passphrase    uavm_sitl.contracts.protocol.signing.load_key
key
uavm-gcs mission upload   YAML mission (gcs/missions/README.md)      gcs.mission_file.load_mission
/ run
uavm-gcs report           the MCAP of ``uavm-gcs record``            gcs.recording.read_recording +
                                                                     uavm_sitl.orchestration.recording_report.make_report
========================  =========================================  ===================================

Each command is run in-process through its ``main`` (the CLI edge, where an error
becomes one line and exit 2); every one of them reads its file before it opens a
socket, so nothing can have been sent (tests/sitl/test_bad_files.py shows it
against a running vehicle for the two ground-client commands that talk to one).
"""

from __future__ import annotations

import json
import re
import tracemalloc
from collections.abc import Callable
from pathlib import Path

import pytest

from firmware_sim.io.flight_log import read_inputs
from firmware_sim.io.node import main as vehicle_main
from gcs.cli import main as gcs_main
from uavm_sitl.contracts.errors import UavmError
from uavm_sitl.contracts.protocol.signing import load_key
from uavm_sitl.orchestration.cli import main as sitl_main

PARAMS_OK = "UAV_DZ: 250.0\nCOM_DL_LOSS_T: 5\nMIS_TAKEOFF_ALT: 3.0\n"
MISSION_OK = 'version: 1\nname: "bad-file test"\nitems:\n  - takeoff: {alt: 3}\n  - waypoint: {x: 2, y: 0, z: 3}\n  - land: {}\n'
RUN_OK = {"start": "hover", "env": "none", "home": [48.0, 11.0, 500.0]}
GARBAGE = bytes(range(256)) * 4
UTF16 = PARAMS_OK.encode("utf-16")
LATIN1 = ("# caf\xe9\n" + PARAMS_OK).encode("latin-1")


def _cut(text: str, after: str, keep: int) -> bytes:
    """``text`` cut ``keep`` characters into the first ``after`` (inside a token, never at a line end)."""
    return text[: text.index(after) + keep].encode()


# --- parameter files: firmware-sim --params, uavm-sitl scenario --params, uavm-gcs params load ---------------
PARAM_CASES = [
    ("empty", b"", r": empty file"),
    ("blank", b"\n  \n", r": empty file"),
    ("binary garbage", GARBAGE, r":2: not UTF-8 text"),
    ("NUL byte", b"UAV_DZ: 1\x00\n", r":1: not valid YAML: character 0x0000"),
    ("UTF-16", UTF16, r":1: not UTF-8 text \(byte 0xff\)"),
    ("Latin-1", LATIN1, r":1: not UTF-8 text \(byte 0xe9\)"),
    ("cut in the first name", _cut(PARAMS_OK, "UAV_DZ", 4), r": expected a mapping of NAME: value"),
    ("cut in the second name", _cut(PARAMS_OK, "COM_DL", 5), r":2: not valid YAML: could not find expected ':'"),
    ("cut in the third name", _cut(PARAMS_OK, "MIS_TAKEOFF", 8), r":3: not valid YAML: could not find expected ':'"),
    ("cut in a value's exponent", b"UAV_DZ: 2.5e", r":1: UAV_DZ: '2.5e' is not a number"),
    ("a list", b"- UAV_DZ\n- 1\n", r": expected a mapping of NAME: value"),
    ("unknown name", b"UAV_DZ: 1\nUAV_DZZ: 2\n", r":2: unknown parameter 'UAV_DZZ' \(did you mean UAV_DZ\?\)"),
    ("lower case", b"uav_dz: 1\n", r":1: unknown parameter 'uav_dz'"),
    ("duplicate", b"UAV_DZ: 1\nEE_KP_T: 3\nUAV_DZ: 2\n", r":3: UAV_DZ appears twice"),
    ("text value", b"UAV_DZ: fast\n", r":1: UAV_DZ: 'fast' is not a number"),
    ("boolean value", b"UAV_DZ: true\n", r":1: UAV_DZ: 'true' is not a number"),
    ("no value", b"UAV_DZ:\n", r":1: UAV_DZ: no value"),
    ("a date", b"UAV_DZ: 2024-01-01\n", r":1: UAV_DZ: '2024-01-01' is not a number"),
    ("a list value", b"UAV_DZ: [1, 2]\n", r":1: expected NAME: value"),
    ("float for an int", b"NAV_DLL_ACT: 1.5\n", r":1: NAV_DLL_ACT: 1.5 is not an integer"),
    ("out of bounds", b"UAV_DZ: 1\nEE_KP_T: 1e9\n", r":2: EE_KP_T: 1000000000.0 is outside"),
    ("not finite", b"UAV_DZ: .nan\n", r":1: UAV_DZ: nan is not finite"),
    ("unknown tag", b"UAV_DZ: !metres 2\n", r":1: UAV_DZ: could not determine a constructor for the tag '!metres'"),
    ("python tag", b"UAV_DZ: !!python/object:os.system 1\n", r":1: UAV_DZ: could not determine a constructor"),
    ("bad explicit float", b"UAV_DZ: !!float fast\n", r":1: UAV_DZ: could not convert string to float"),
    ("two documents", b"UAV_DZ: 1\n---\nUAV_DZ: 2\n", r":2: not valid YAML: but found another document"),
    ("tab", b"UAV_DZ:\t1\n", r":1: not valid YAML: found character '\\t'"),
]


def _firmware_sim_params(path: Path, tmp: Path) -> int:
    return vehicle_main(["--params", str(path), "--zenoh-mode", "off", "--duration", "0.001"])


def _sitl_scenario_params(path: Path, tmp: Path) -> int:
    return sitl_main(["scenario", "free-flight", "--params", str(path), "--out", str(tmp / "out"), "--no-progress"])


def _gcs_params_load(path: Path, tmp: Path) -> int:
    return gcs_main(["params", "load", str(path), "--connect", "udpin://127.0.0.1:9", "--timeout", "0.5"])


PARAM_COMMANDS: dict[str, Callable[[Path, Path], int]] = {
    "firmware-sim --params": _firmware_sim_params,
    "uavm-sitl scenario --params": _sitl_scenario_params,
    "uavm-gcs params load": _gcs_params_load,
}


def _refused(capsys: pytest.CaptureFixture[str], code: int, path: Path, pattern: str) -> str:
    """Exit 2 and exactly one line on stderr, naming ``path`` and matching ``pattern`` right after it."""
    out, err = capsys.readouterr()
    assert code == 2, (out, err)
    lines = err.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in err, err
    assert re.search(re.escape(str(path)) + pattern, lines[0]), lines[0]
    return lines[0]


@pytest.mark.parametrize("command", PARAM_COMMANDS)
@pytest.mark.parametrize(("case", "content", "pattern"), PARAM_CASES, ids=[c[0] for c in PARAM_CASES])
def test_bad_parameter_files_are_refused(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], command: str, case: str, content: bytes, pattern: str
) -> None:
    path = tmp_path / "params.yaml"
    path.write_bytes(content)
    _refused(capsys, PARAM_COMMANDS[command](path, tmp_path), path, pattern)
    assert not (tmp_path / "out").exists()  # uavm-sitl wrote nothing


def test_a_missing_parameter_file_is_refused(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    path = tmp_path / "nowhere.yaml"
    for run in PARAM_COMMANDS.values():
        _refused(capsys, run(path, tmp_path), path, r": cannot read the file: No such file or directory")


def test_the_good_parameter_file_loads(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """The base of the cuts above is valid: every refusal is the cut's, not the file's."""
    from uavm_sitl.contracts.params import ParamSet

    path = tmp_path / "params.yaml"
    path.write_text(PARAMS_OK)
    params = ParamSet()
    params.load(path)
    assert params.changed() == {"UAV_DZ": 250.0, "COM_DL_LOSS_T": 5.0, "MIS_TAKEOFF_ALT": 3.0}


# --- mission files: uavm-gcs mission upload / run ---------------------------------------------------------
MISSION_CASES = [
    ("empty", b"", r": the file is empty"),
    ("binary garbage", GARBAGE, r":2: not UTF-8 text"),
    ("UTF-16", MISSION_OK.encode("utf-16"), r":1: not UTF-8 text"),
    ("NUL byte", b"version: 1\x00\n", r":1: character 0x0000 is not allowed"),
    ("cut in version", _cut(MISSION_OK, "version", 3), r":1: expected a mapping with version and items at the top"),
    ("cut after version", _cut(MISSION_OK, "version: 1", 9), r":1: missing 'items'"),
    ("cut in the name", _cut(MISSION_OK, "bad-file", 4), r":2: the file ends in the middle of something"),
    ("cut before the items", _cut(MISSION_OK, "items:", 7), r":3: items: expected a list of items"),
    ("cut in an item kind", _cut(MISSION_OK, "takeoff", 6), r":4: items\[0\]: expected an item"),
    ("cut in a flow mapping", _cut(MISSION_OK, "{x: 2", 7), r":5: the file ends in the middle of something"),
    ("unknown top-level key", MISSION_OK.replace("name:", "nmae:").encode(), r":2: unknown key 'nmae'"),
    ("unknown item key", MISSION_OK.replace("{alt: 3}", "{alt: 3, speed: 2}").encode(), r":4: items\[0\]\.takeoff"),
    ("wrong type", MISSION_OK.replace("{alt: 3}", "{alt: high}").encode(), r":4: items\[0\]\.takeoff\.alt"),
    ("duplicate key", MISSION_OK.replace("version: 1\n", "version: 1\nversion: 1\n").encode(), r":2: version: duplicate key"),
    ("bad explicit float", MISSION_OK.replace("{alt: 3}", "{alt: !!float x}").encode(), r":4: items\[0\]\.takeoff\.alt: 'x' is not a valid !!float"),
    ("unknown tag", MISSION_OK.replace("{alt: 3}", "{alt: !m 3}").encode(), r":4: could not determine a constructor"),
]  # fmt: skip


@pytest.mark.parametrize("verb", ["upload", "run"])
@pytest.mark.parametrize(("case", "content", "pattern"), MISSION_CASES, ids=[c[0] for c in MISSION_CASES])
def test_bad_mission_files_are_refused(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], verb: str, case: str, content: bytes, pattern: str
) -> None:
    path = tmp_path / "mission.yaml"
    path.write_bytes(content)
    code = gcs_main(["mission", verb, str(path), "--connect", "udpin://127.0.0.1:9", "--timeout", "0.5"])
    _refused(capsys, code, path, pattern)


def test_the_good_mission_file_loads() -> None:
    from gcs.mission_file import parse_mission

    assert [item.kind for item in parse_mission(MISSION_OK).items] == ["takeoff", "waypoint", "land"]


# --- signing keys: firmware-sim --signing-key --------------------------------------------------------------
KEY_CASES = [
    ("empty", b"\n", r": the file is empty"),
    ("63 hex digits", b"a" * 63 + b"\n", r": 63 hex digits; a hex key has exactly 64"),
    ("65 hex digits", b"0123456789abcdef" * 4 + b"0\n", r": 65 hex digits; a hex key has exactly 64"),
    ("0x and 63 digits", b"0x" + b"f" * 63, r": 63 hex digits"),
    ("grouped hex", b" ".join([b"ab" * 8] * 4), r": hex digits with separators"),
    ("two lines", b"a" * 64 + b"\nsecond line\n", r": more than one line"),
    ("control character", b"pass\x00phrase", r": control characters"),
    ("binary garbage", GARBAGE, r": not UTF-8 text"),
    ("UTF-16", "passphrase".encode("utf-16"), r": not UTF-8 text"),
]


@pytest.mark.parametrize(("case", "content", "pattern"), KEY_CASES, ids=[c[0] for c in KEY_CASES])
def test_bad_signing_key_files_are_refused_without_showing_the_key(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], case: str, content: bytes, pattern: str
) -> None:
    path = tmp_path / "key"
    path.write_bytes(content)
    line = _refused(capsys, vehicle_main(["--signing-key", str(path), "--zenoh-mode", "off"]), path, pattern)
    secret = content.strip()[:16].decode("latin-1")
    assert not secret or secret not in line  # the error never shows the key's text


@pytest.mark.parametrize(
    ("content", "key"),
    [
        (b"ab" * 32 + b"\n", bytes.fromhex("ab" * 32)),
        (b"0x" + b"AB" * 32, bytes.fromhex("ab" * 32)),
        (b"correct horse battery staple\n", None),  # a passphrase: SHA-256 (MAVProxy's signing key)
        (b"\xef\xbb\xbfsecret", None),  # a UTF-8 byte-order mark is not part of the passphrase
    ],
)
def test_good_signing_key_files(tmp_path: Path, content: bytes, key: bytes | None) -> None:
    import hashlib

    path = tmp_path / "key"
    path.write_bytes(content)
    phrase = content.decode("utf-8-sig").strip()
    assert load_key(path) == (key if key is not None else hashlib.sha256(phrase.encode()).digest())


# --- replay logs: firmware-sim --replay DIR ------------------------------------------------------------------
def _log_dir(tmp: Path, **files: bytes) -> Path:
    """A log directory with good run.json and params.yaml, and one inputs.jsonl line, then ``files`` over them."""
    from firmware_sim.io.flight_log import PARAMS_FILE
    from uavm_sitl.contracts.params import ParamSet

    log = tmp / "log"
    log.mkdir()
    ParamSet().save(log / PARAMS_FILE)
    (log / "run.json").write_text(json.dumps(RUN_OK))
    (log / "inputs.jsonl").write_text('{"step": 3, "link": "gcs", "frame": "fd00"}\n')
    for name, content in files.items():
        (log / name.replace("_", ".")).write_bytes(content)
    return log


RUN_JSON = json.dumps(RUN_OK, indent=2).encode()
REPLAY_CASES = [
    ("run_json", b"", r"/run\.json: empty file"),
    ("run_json", GARBAGE, r"/run\.json:2: not UTF-8 text"),
    ("run_json", RUN_JSON[: RUN_JSON.index(b"env") + 2], r"/run\.json:3: not JSON: Unterminated string"),
    ("run_json", RUN_JSON[: RUN_JSON.index(b"home") + 10], r"/run\.json:5: not JSON: Expecting value"),
    ("run_json", b"[]", r"/run\.json: expected a JSON object, got list"),
    ("run_json", b'{"start": "hover", "env": "none", "speed": 1}', r"/run\.json: unknown key 'speed'"),
    ("run_json", b'{"start": "hover", "start": "ground", "env": "none"}', r"/run\.json: the key 'start' appears twice"),
    ("run_json", b'{"start": "moon", "env": "none"}', r"/run\.json: start must be one of hover, ground, got 'moon'"),
    ("run_json", b'{"start": "hover", "env": 3}', r"/run\.json: env must be one of none, wall, springs, got 3"),
    ("run_json", b'{"start": "hover", "env": "none", "system_id": 0}', r"/run\.json: system_id must be a MAVLink system id 1\.\.255, got 0"),
    ("run_json", b'{"start": "hover", "env": "none", "system_id": "8"}', r"/run\.json: system_id must be a MAVLink system id"),
    ("run_json", b'{"start": "hover", "env": "none", "home": "here"}', r"/run\.json: home must be \[LAT, LON, ALT\]"),
    ("run_json", b'{"start": "hover", "env": "none", "home": [1, 2]}', r"/run\.json: home must be \[LAT, LON, ALT\]"),
    ("run_json", b'{"start": "hover", "env": "none", "home": [100, 2, 3]}', r"/run\.json: home: latitude must be in"),
    ("params_yaml", b"UAV_DZ: !!float x\n", r"/params\.yaml:1: UAV_DZ: could not convert"),
    ("params_yaml", GARBAGE, r"/params\.yaml:2: not UTF-8 text"),
    ("params_yaml", b"UAV_DZ: 1\nUAV_D", r"/params\.yaml:2: not valid YAML"),
]  # fmt: skip


@pytest.mark.parametrize(("name", "content", "pattern"), REPLAY_CASES, ids=[f"{c[0]}-{i}" for i, c in enumerate(REPLAY_CASES)])
def test_bad_replay_logs_are_refused_before_the_vehicle_starts(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], name: str, content: bytes, pattern: str
) -> None:
    log = _log_dir(tmp_path, **{name: content})
    code = vehicle_main(["--replay", str(log), "--zenoh-mode", "off", "--duration", "0.001"])
    _refused(capsys, code, log, pattern)


def test_a_replay_without_duration_needs_the_logs_state(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """Without --duration a replay ends where the log does, which state.bin says: without it, one line, exit 2."""
    log = _log_dir(tmp_path)
    code = vehicle_main(["--replay", str(log), "--zenoh-mode", "off"])
    _refused(capsys, code, log, r"/state\.bin: No such file or directory \(give --duration to replay without it\)")
    (log / "state.bin").write_bytes(b"[[[[\n")
    code = vehicle_main(["--replay", str(log), "--zenoh-mode", "off"])
    _refused(capsys, code, log, r"/state\.bin: bad header")


GOOD_INPUT = '{"step": 3, "link": "gcs", "frame": "fd00"}\n'
INPUT_CASES = [
    (GARBAGE, r":2: not UTF-8 text"),
    (GOOD_INPUT.encode("utf-16"), r":1: not UTF-8 text"),
    ((GOOD_INPUT * 3)[:-1].encode(), r":3: the last line has no newline: the file is cut short"),
    ((GOOD_INPUT * 3)[: len(GOOD_INPUT) + 20].encode(), r":2: the last line has no newline"),
    ((GOOD_INPUT + "\n").encode(), r":2: empty line"),
    (b'{"step": 3, "link": "gcs", "frame": "fd00"\n', r":1: not JSON"),
    (b"[3, \"gcs\", \"fd00\"]\n", r":1: expected a JSON object, got list"),
    (b'{"step": 3, "link": "gcs"}\n', r":1: not a logged input: expected the keys frame, link, step, got link, step"),
    (b'{"step": 3, "link": "gcs", "frame": "fd00", "x": 1}\n', r":1: not a logged input"),
    (b'{"step": 3, "step": 4, "link": "gcs", "frame": "fd00"}\n', r":1: the key 'step' appears twice"),
    (b'{"step": 1.5, "link": "gcs", "frame": "fd00"}\n', r":1: step must be an integer >= 0, got 1.5"),
    (b'{"step": true, "link": "gcs", "frame": "fd00"}\n', r":1: step must be an integer >= 0, got True"),
    (b'{"step": -1, "link": "gcs", "frame": "fd00"}\n', r":1: step must be an integer >= 0, got -1"),
    (b'{"step": 3, "link": "radio", "frame": "fd00"}\n', r":1: link must be gcs or api, got 'radio'"),
    (b'{"step": 3, "link": "gcs", "frame": "xyz"}\n', r":1: frame must be hex text"),
    (b'{"step": 3, "link": "gcs", "frame": 7}\n', r":1: frame must be hex text"),
    ((GOOD_INPUT + GOOD_INPUT.replace("3", "2", 1)).encode(), r":2: steps go backwards \(2 after 3\)"),
]


@pytest.mark.parametrize(("content", "pattern"), INPUT_CASES)
def test_bad_replay_inputs_are_refused_with_file_and_line(tmp_path: Path, content: bytes, pattern: str) -> None:
    log = _log_dir(tmp_path, inputs_jsonl=content)
    with pytest.raises(UavmError) as caught:
        list(read_inputs(log))
    message = str(caught.value)
    assert "\n" not in message and re.match(re.escape(str(log / "inputs.jsonl")) + pattern, message), message


def test_a_good_log_reads(tmp_path: Path) -> None:
    log = _log_dir(tmp_path)
    assert [(e.step, e.link, e.frame) for e in read_inputs(log)] == [(3, "gcs", b"\xfd\x00")]


# --- recordings: uavm-gcs report ----------------------------------------------------------------------------
def _mcap(path: Path, messages: dict[str, list[bytes]]) -> bytes:
    """A well-formed MCAP with one JSON channel per topic and the given payloads."""
    from mcap.writer import Writer

    with open(path, "wb") as stream:
        writer = Writer(stream)
        writer.start()
        schema = writer.register_schema("json", "jsonschema", b"{}")
        for n, (topic, payloads) in enumerate(messages.items()):
            channel = writer.register_channel(topic, "json", schema)
            for i, data in enumerate(payloads):
                writer.add_message(channel, log_time=(i + 1) * 1_000_000 + n, data=data, publish_time=(i + 1) * 1_000_000)
        writer.finish()
    return path.read_bytes()


def _zenoh(payload: Callable[[int], bytes]) -> dict[str, list[bytes]]:
    return {f"uavm/1/{key}": [payload(i) for i in range(5)] for key in ("arm/wrench", "arm/command_wrench", "passivity")}


@pytest.mark.parametrize(
    ("case", "make", "pattern"),
    [
        ("empty", lambda p: b"", r": not a recording of uavm-gcs record"),
        ("text", lambda p: b"hello\n", r": not a recording of uavm-gcs record"),
        ("binary garbage", lambda p: GARBAGE, r" is not an MCAP file"),
        ("magic only", lambda p: _mcap(p, _zenoh(lambda i: b"{}"))[:8], r": not a recording of uavm-gcs record"),
        ("no Zenoh part", lambda p: _mcap(p, {"/mavlink/HEARTBEAT": [b"{}"]}), r": run 0 has no complete Zenoh part"),
        ("payload not JSON", lambda p: _mcap(p, _zenoh(lambda i: b"{not json")), r": a message is not what uavm-gcs record writes"),
        ("payload without its fields", lambda p: _mcap(p, _zenoh(lambda i: b'{"seq": 1}')), r": a message is not what"),
        ("payload of the wrong type", lambda p: _mcap(p, _zenoh(lambda i: b"[1, 2]")), r": a message is not what"),
    ],
)  # fmt: skip
def test_bad_recordings_are_refused(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], case: str, make: Callable[[Path], bytes], pattern: str
) -> None:
    path = tmp_path / "flight.mcap"
    path.write_bytes(make(tmp_path / "scratch.mcap"))
    _refused(capsys, sitl_main(["report", str(path), "--out", str(tmp_path / "report")]), path, pattern)
    assert not (tmp_path / "report").exists()


# --- hostile files: deep nesting and oversize, for every reader ---------------------------------------------
# Issue 11: 1,000 '[' were a RecursionError of ~3,000 lines in firmware-sim --params, uavm-gcs mission upload and
# --zenoh-auth; a 10 MB parameter file failed at its line 1 after 85 s. Each is now one line, exit 2, at once
# (measured as the memory the refusal traces: a full read or parse of the file would trace megabytes).
REFUSE_PEAK_BYTES = 4 << 20
BRACKETS = b"[" * 1000
DEEP_YAML = b"{a: " * 1000 + b"1" + b"}" * 1000
DEEP_BLOCK_YAML = b"".join(b"  " * i + b"a:\n" for i in range(100)) + b"  " * 100 + b"1\n"  # 10 KB
DEEP_JSON = b'{"a": ' * 1000 + b"1" + b"}" * 1000
NESTED = r":1: nested more than 32 levels deep"


def _lines_over(limit: int) -> bytes:
    """``xN: 1`` lines (the issue's 10 MB parameter file) just over ``limit`` bytes (in blocks: quick to build)."""
    block = b"".join(f"x{n}: 1\n".encode() for n in range(1000))
    return block * (limit // len(block) + 1)


def _exit_code(run: Callable[[], int]) -> int:
    """``run()``'s exit code, also when argparse exits (an argparse ``type=`` refuses the file)."""
    try:
        return run()
    except SystemExit as exc:
        return int(exc.code or 0)


def _refused_quickly(capsys: pytest.CaptureFixture[str], run: Callable[[], int], path: Path, pattern: str) -> None:
    """Refused as ``_refused`` says, and at once: measured in memory, which is deterministic, not in wall time.

    Reading the file whole, parsing it or building its nesting before refusing would trace
    megabytes (the 10 MB parameter file: its text alone; the 256 MiB log: its size); a refusal
    at the reader's cap or depth guard traces a few hundred kB. The second of two runs is traced.
    """
    _exit_code(run)  # once untraced: what the command imports on its first run is not the file's doing
    capsys.readouterr()
    tracemalloc.start()
    try:
        code = _exit_code(run)
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    _refused(capsys, code, path, pattern)
    assert peak < REFUSE_PEAK_BYTES, f"refused after tracing {peak} bytes"


HOSTILE_YAML = [
    ("1000 [", BRACKETS, NESTED),
    ("deep flow mapping", DEEP_YAML, NESTED),
    ("deep block mapping", DEEP_BLOCK_YAML, r":33: nested more than 32 levels deep"),
]
PARAM_OVERSIZE = (_lines_over(10 << 20), r": \d+ bytes: a parameter file has at most 65536 bytes")


@pytest.mark.parametrize("command", PARAM_COMMANDS)
@pytest.mark.parametrize(("case", "content", "pattern"), [*HOSTILE_YAML, ("10 MB", *PARAM_OVERSIZE)],
                         ids=[c[0] for c in HOSTILE_YAML] + ["10 MB"])  # fmt: skip
def test_hostile_parameter_files_are_refused_at_once(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], command: str, case: str, content: bytes, pattern: str
) -> None:
    path = tmp_path / "params.yaml"
    path.write_bytes(content)
    _refused_quickly(capsys, lambda: PARAM_COMMANDS[command](path, tmp_path), path, pattern)


def test_a_parameter_file_stops_at_its_first_bad_line(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """Just under the cap, 7,000 lines of unknown names and a syntax error at the end: refused at line 1, the rest
    never parsed (the whole file was composed first, and its last line reported)."""
    path = tmp_path / "params.yaml"
    path.write_bytes(_lines_over(60_000) + b"UAV_DZ: [\n")
    _refused_quickly(capsys, lambda: _firmware_sim_params(path, tmp_path), path, r":1: unknown parameter 'x0'")


@pytest.mark.parametrize("verb", ["upload", "run"])
@pytest.mark.parametrize(
    ("case", "content", "pattern"),
    [*HOSTILE_YAML, ("over 1 MiB", _lines_over(1 << 20), r": \d+ bytes: a mission file has at most 1048576 bytes")],
    ids=[c[0] for c in HOSTILE_YAML] + ["over 1 MiB"],
)
def test_hostile_mission_files_are_refused_at_once(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], verb: str, case: str, content: bytes, pattern: str
) -> None:
    path = tmp_path / "mission.yaml"
    path.write_bytes(content)
    argv = ["mission", verb, str(path), "--connect", "udpin://127.0.0.1:9", "--timeout", "0.5"]
    _refused_quickly(capsys, lambda: gcs_main(argv), path, pattern)


ACCESS_COMMANDS: dict[str, Callable[[Path, Path], int]] = {
    "firmware-sim --zenoh-auth": lambda path, tmp: vehicle_main(["--zenoh-auth", str(path), "--duration", "0.001"]),
    "uavm-sitl router --zenoh-auth": lambda path, tmp: sitl_main(["router", "--zenoh-auth", str(path),
                                                                   "--write-config", str(tmp / "out")]),
    "uavm-gcs --zenoh-auth": lambda path, tmp: gcs_main(["status", "--zenoh-auth", str(path),
                                                         "--connect", "udpin://127.0.0.1:9", "--timeout", "0.5"]),
}  # fmt: skip


@pytest.mark.parametrize("command", ACCESS_COMMANDS)
@pytest.mark.parametrize(
    ("case", "content", "pattern"),
    [*HOSTILE_YAML, ("over 64 KiB", _lines_over(64 << 10), r": \d+ bytes: an access or credentials file has at most 65536")],
    ids=[c[0] for c in HOSTILE_YAML] + ["over 64 KiB"],
)
def test_hostile_zenoh_access_files_are_refused_at_once(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], command: str, case: str, content: bytes, pattern: str
) -> None:
    path = tmp_path / "access.yaml"
    path.write_bytes(content)
    _refused_quickly(capsys, lambda: ACCESS_COMMANDS[command](path, tmp_path), path, pattern)
    assert not (tmp_path / "out").exists()


@pytest.mark.parametrize(
    ("command", "argv"),
    [
        ("firmware-sim", lambda path: vehicle_main(["--signing-key", str(path), "--zenoh-mode", "off"])),
        ("uavm-gcs", lambda path: gcs_main(["status", "--signing-key", str(path), "--connect", "udpin://127.0.0.1:9",
                                            "--timeout", "0.5"])),
    ],
    ids=["firmware-sim", "uavm-gcs"],
)  # fmt: skip
def test_an_oversize_signing_key_file_is_refused_at_once(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], command: str, argv: Callable[[Path], int]
) -> None:
    """A key file is one line; 1,000 '[' are a passphrase like any other, so only the size is hostile here."""
    path = tmp_path / "key"
    path.write_bytes(b"p" * (10 << 20))
    _refused_quickly(capsys, lambda: argv(path), path, r": \d+ bytes: a signing key file has at most 4096 bytes")


def _sparse(path: Path, size: int) -> bytes:
    """A file of ``size`` zero bytes that takes no disk space (returned as b"": nothing to write over it)."""
    with open(path, "wb") as f:
        f.truncate(size)
    return path.read_bytes()[:0]


HOSTILE_LOGS = [
    ("run_json", "1000 [", BRACKETS, r"/run\.json:1: not JSON: nested more than 32 levels deep"),
    ("run_json", "deep object", DEEP_JSON, r"/run\.json:1: not JSON: nested more than 32 levels deep"),
    ("run_json", "over 64 KiB", b" " * (64 << 10) + b"{}", r"/run\.json: 65538 bytes: a log's run\.json has at most 65536"),
    ("params_yaml", "1000 [", BRACKETS, r"/params\.yaml" + NESTED),
    ("params_yaml", "deep flow mapping", DEEP_YAML, r"/params\.yaml" + NESTED),
    ("params_yaml", "10 MB", PARAM_OVERSIZE[0], r"/params\.yaml" + PARAM_OVERSIZE[1]),
    ("inputs_jsonl", "1000 [", BRACKETS + b"\n", r"/inputs\.jsonl:1: not JSON: nested more than 32 levels deep"),
    ("inputs_jsonl", "deep object", b'{"a": ' * 100 + b"1" + b"}" * 100 + b"\n", r"/inputs\.jsonl:1: not JSON: nested more than 32 levels"),
    ("inputs_jsonl", "a 10 KB line", b'{"frame": "' + b"0" * 10_000 + b'"}\n',
     r"/inputs\.jsonl:1: 10013 characters: a logged input has at most 4096"),
    ("inputs_jsonl", "over 256 MiB", None, r"/inputs\.jsonl: 268435457 bytes: a log's inputs\.jsonl has at most 268435456"),
]  # fmt: skip


@pytest.mark.parametrize(("name", "case", "content", "pattern"), HOSTILE_LOGS, ids=[f"{c[0]}-{c[1]}" for c in HOSTILE_LOGS])
def test_hostile_replay_logs_are_refused_at_once(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], name: str, case: str, content: bytes | None, pattern: str
) -> None:
    log = _log_dir(tmp_path)
    target = log / name.replace("_", ".")
    if content is None:
        _sparse(target, (256 << 20) + 1)
    else:
        target.write_bytes(content)
    argv = ["--replay", str(log), "--zenoh-mode", "off", "--duration", "0.001"]
    _refused_quickly(capsys, lambda: vehicle_main(argv), log, pattern)


@pytest.mark.parametrize(("case", "payload"), [("1000 [", BRACKETS), ("deep object", DEEP_JSON)])
def test_hostile_recordings_are_refused_at_once(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], case: str, payload: bytes
) -> None:
    """A recording has no small size cap (an hour is ~1 GiB), but no payload may make the report recurse."""
    path = tmp_path / "flight.mcap"
    _mcap(path, _zenoh(lambda i: payload))
    argv = ["report", str(path), "--out", str(tmp_path / "report")]
    _refused_quickly(capsys, lambda: sitl_main(argv), path, r": a message is not what uavm-gcs record writes .*nested more than 32")
    assert not (tmp_path / "report").exists()
