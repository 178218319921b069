"""``firmware-sim --log DIR``: what the vehicle did and what it was told, enough to replay it exactly.

A log directory holds:

- ``params.yaml``: every parameter value at start (loadable with ``--params``);
- ``run.json``: the command line's start options (start state, environment, home)
  and the vehicle's MAVLink system id (``system_id``: the logged inputs address it);
- ``inputs.jsonl``: every MAVLink message the vehicle acted on, one JSON object
  per line: ``{"step": k, "link": "gcs"|"api", "frame": "<hex>"}``, where ``step``
  is the control step in which it was handled. ``firmware-sim --replay DIR``
  hands the same frames to the same handlers at the same steps, so the flight is
  reproduced bit for bit at any ``--speed``;
- ``state.bin``: the plant state every :data:`STATE_EVERY_STEPS` steps: a JSON
  header line (field names, dT, step stride), then little-endian float64 records
  ``(t, q[0..nq), v[0..nv))`` with t in s, q the Pinocchio configuration (base
  position in {g} ENU m, base quaternion (x, y, z, w), arm joint angles rad) and v
  its velocity (base twist in {f}: m/s, rad/s; joint rates rad/s);
- ``events.log``: the STATUSTEXT events with their simulation time.

A replay ends where the log does: after the last step that ``state.bin``
(:func:`logged_steps`) or ``inputs.jsonl`` holds.

Everything is flushed every :data:`FLUSH_EVERY_STEPS` steps and on close, so a
``kill -9`` loses at most that much; SIGINT/SIGTERM lose nothing.
"""

from __future__ import annotations

import json
import os
import struct
from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import IO, Any

from uavm_sitl.contracts.errors import UavmError
from uavm_sitl.contracts.files import (
    INPUT_LINE_BYTES,
    INPUTS_FILE_BYTES,
    RUN_FILE_BYTES,
    FileLimitError,
    load_json,
    read_text_capped,
)
from uavm_sitl.contracts.params import ParamSet

#: The state is logged every this many control steps (10 ms at the default dT).
STATE_EVERY_STEPS = 10
#: Files are flushed every this many control steps (1 s at the default dT).
FLUSH_EVERY_STEPS = 1000
INPUTS_FILE, STATE_FILE, EVENTS_FILE, PARAMS_FILE, RUN_FILE = (
    "inputs.jsonl", "state.bin", "events.log", "params.yaml", "run.json",
)  # fmt: skip


@dataclass(frozen=True)
class LoggedInput:
    """One logged MAVLink frame: the step that handled it, the link's name and the raw bytes."""

    step: int
    link: str
    frame: bytes


class FlightLog:
    """Writes a log directory (created if needed; existing log files are replaced)."""

    def __init__(self, directory: Path, params: ParamSet, run: dict[str, Any], nq: int, nv: int, dt: float) -> None:
        try:
            directory.mkdir(parents=True, exist_ok=True)
            params.save(directory / PARAMS_FILE)
            (directory / RUN_FILE).write_text(json.dumps(run, indent=2, sort_keys=True) + "\n")
            self._inputs: IO[str] = (directory / INPUTS_FILE).open("w")
            self._events: IO[str] = (directory / EVENTS_FILE).open("w")
            self._state: IO[bytes] = (directory / STATE_FILE).open("wb")
        except OSError as exc:
            raise UavmError(f"--log {directory}: {exc.strerror or exc}") from None
        self.directory = directory
        header = {"fields": ["t", *[f"q{i}" for i in range(nq)], *[f"v{i}" for i in range(nv)]], "dt": dt,
                  "every_steps": STATE_EVERY_STEPS, "format": "<f8 records"}  # fmt: skip
        self._state.write((json.dumps(header) + "\n").encode())
        self._record = struct.Struct(f"<{1 + nq + nv}d")

    def input(self, step: int, link: str, frame: bytes) -> None:
        self._inputs.write(json.dumps({"step": step, "link": link, "frame": frame.hex()}) + "\n")

    def event(self, time_s: float, text: str) -> None:
        self._events.write(f"{time_s:.3f} {text}\n")

    def state(self, step: int, time_s: float, q: Sequence[float], v: Sequence[float]) -> None:
        """Log (t, q, v) when ``step`` is a multiple of STATE_EVERY_STEPS; flush every FLUSH_EVERY_STEPS."""
        if step % STATE_EVERY_STEPS == 0:
            self._state.write(self._record.pack(time_s, *q, *v))
        if step % FLUSH_EVERY_STEPS == 0:
            self.flush()

    def flush(self) -> None:
        for f in (self._inputs, self._events, self._state):
            f.flush()

    def close(self) -> None:
        for f in (self._inputs, self._events, self._state):
            f.close()


#: The keys of one ``inputs.jsonl`` line, and the links a frame may name.
_INPUT_KEYS = frozenset({"step", "link", "frame"})
LINK_NAMES = frozenset({"gcs", "api"})
#: The keys ``run.json`` may hold, and the values of start and env (``firmware-sim --start``, ``--env``).
_RUN_KEYS = frozenset({"start", "env", "home", "system_id"})
_RUN_CHOICES = {"start": ("hover", "ground"), "env": ("none", "wall", "springs")}


def read_inputs(directory: Path) -> Iterator[LoggedInput]:
    """The logged inputs in order; UavmError "FILE:LINE: reason" for a damaged or foreign log.

    Each line must be one JSON object with exactly ``step`` (an integer >= 0, never
    decreasing), ``link`` (gcs or api) and ``frame`` (hex text); the file must be UTF-8 and
    end with a newline (a last line without one was cut short while it was written).
    """
    path = directory / INPUTS_FILE
    text = _read_text(path, INPUTS_FILE_BYTES, "a log's inputs.jsonl")
    lines = text.split("\n")
    if lines[-1]:
        raise UavmError(f"{path}:{len(lines)}: the last line has no newline: the file is cut short")
    last_step = -1
    for number, line in enumerate(lines[:-1], start=1):
        if len(line) > INPUT_LINE_BYTES:  # hex and ASCII: characters are bytes
            raise UavmError(f"{path}:{number}: {len(line)} characters: a logged input has at most {INPUT_LINE_BYTES}")
        entry = _input_of(line, path, number)
        if entry.step < last_step:
            raise UavmError(f"{path}:{number}: steps go backwards ({entry.step} after {last_step})")
        last_step = entry.step
        yield entry


def _input_of(line: str, path: Path, number: int) -> LoggedInput:
    where = f"{path}:{number}"
    item = _json_object(line, path, number)
    if item.keys() != _INPUT_KEYS:
        raise UavmError(f"{where}: not a logged input: expected the keys frame, link, step, got {', '.join(sorted(item)) or 'none'}")
    step, link, frame = item["step"], item["link"], item["frame"]
    if not isinstance(step, int) or isinstance(step, bool) or step < 0:
        raise UavmError(f"{where}: step must be an integer >= 0, got {step!r}")
    if link not in LINK_NAMES:
        raise UavmError(f"{where}: link must be gcs or api, got {link!r}")
    try:
        return LoggedInput(step, link, bytes.fromhex(frame))
    except (ValueError, TypeError):
        raise UavmError(f"{where}: frame must be hex text, got {str(frame)[:40]!r}") from None


def _json_object(text: str, path: Path, line: int | None = None) -> dict[str, Any]:
    """``text`` (line ``line`` of ``path``, or all of it) as one JSON object without duplicate keys;
    UavmError "FILE:LINE: reason" (the line of the fault in a whole file)."""
    where = f"{path}:{line}" if line is not None else str(path)

    def no_duplicates(pairs: list[tuple[str, Any]]) -> dict[str, Any]:
        out: dict[str, Any] = {}
        for key, value in pairs:
            if key in out:
                raise _DuplicateKey(key)
            out[key] = value
        return out

    try:
        item = load_json(text, object_pairs_hook=no_duplicates)
    except FileLimitError as exc:
        raise UavmError(f"{path}:{exc.line if line is None else line}: not JSON: {exc.reason}") from None
    except _DuplicateKey as exc:
        raise UavmError(f"{where}: the key {exc.args[0]!r} appears twice") from None
    except json.JSONDecodeError as exc:
        if not text.strip():
            raise UavmError(f"{where}: {'empty line' if line is not None else 'empty file'}") from None
        at = f"{path}:{exc.lineno if line is None else line}"
        raise UavmError(f"{at}: not JSON: {exc.msg} (column {exc.colno})") from None
    except RecursionError:
        raise UavmError(f"{where}: not JSON: nested too deeply") from None
    if not isinstance(item, dict):
        raise UavmError(f"{where}: expected a JSON object, got {type(item).__name__}")
    return item


class _DuplicateKey(ValueError):
    pass


def _read_text(path: Path, limit: int, what: str) -> str:
    """The UTF-8 text of a log file of at most ``limit`` bytes; UavmError naming the file (and the line of a byte
    that is not UTF-8)."""
    try:
        return read_text_capped(path, limit, what)
    except OSError as exc:
        raise UavmError(f"{path}: {exc.strerror or exc}") from None
    except FileLimitError as exc:
        raise UavmError(f"{path}{'' if exc.line is None else f':{exc.line}'}: {exc.reason}") from None


def read_state(directory: Path) -> tuple[dict[str, Any], list[tuple[float, ...]]]:
    """(header, records) of a ``state.bin``; a truncated last record is dropped (a killed process)."""
    path = directory / STATE_FILE
    try:
        data = path.read_bytes()
    except OSError as exc:
        raise UavmError(f"{path}: {exc.strerror or exc}") from None
    head, _, body = data.partition(b"\n")
    try:
        header = json.loads(head)
        record = struct.Struct(f"<{len(header['fields'])}d")
    except (ValueError, KeyError, TypeError) as exc:
        raise UavmError(f"{path}: bad header ({exc})") from None
    whole = len(body) - len(body) % record.size
    return header, [record.unpack_from(body, i) for i in range(0, whole, record.size)]


def read_run(directory: Path) -> dict[str, Any]:
    """The start options of a logged run (``run.json``), validated: start, env (text), home (LAT, LON, ALT),
    system_id (1..255; absent from a log written before it was recorded)."""
    from uavm_sitl.contracts.geodesy import parse_home

    path = directory / RUN_FILE
    run = _json_object(_read_text(path, RUN_FILE_BYTES, "a log's run.json"), path)
    unknown = sorted(set(run) - _RUN_KEYS)
    if unknown:
        raise UavmError(f"{path}: unknown key {unknown[0]!r}; allowed: {', '.join(sorted(_RUN_KEYS))}")
    for key, choices in _RUN_CHOICES.items():
        if run.get(key) not in choices:
            raise UavmError(f"{path}: {key} must be one of {', '.join(choices)}, got {run.get(key)!r}")
    system_id = run.get("system_id", 1)
    if not isinstance(system_id, int) or isinstance(system_id, bool) or not 1 <= system_id <= 255:
        raise UavmError(f"{path}: system_id must be a MAVLink system id 1..255, got {system_id!r}")
    if "home" in run:
        home = run["home"]
        numbers = isinstance(home, list) and len(home) == 3 and all(isinstance(x, (int, float)) and not isinstance(x, bool) for x in home)
        if not numbers:
            raise UavmError(f"{path}: home must be [LAT, LON, ALT] (deg, deg, m AMSL), got {home!r}")
        try:
            parse_home(",".join(repr(float(x)) for x in home))
        except UavmError as exc:
            raise UavmError(f"{path}: home: {str(exc).removeprefix('--home ')}") from None
    return run


def logged_steps(directory: Path) -> int:
    """How many control steps ``state.bin`` covers: through its last record (a replay also covers the last input).

    Replaying that many steps rewrites ``state.bin`` whole (records are taken every
    STATE_EVERY_STEPS, and the run that wrote the log stopped before the next one).
    Reads only its header line and its size; UavmError if it is missing or its header
    is not one.
    """
    path = directory / STATE_FILE
    try:
        with path.open("rb") as stream:
            head = stream.readline(INPUT_LINE_BYTES)
            size = os.fstat(stream.fileno()).st_size
    except OSError as exc:
        raise UavmError(f"{path}: {exc.strerror or exc} (give --duration to replay without it)") from None
    try:
        header = load_json(head)
        record = struct.calcsize(f"<{len(header['fields'])}d")
        every = int(header["every_steps"])
        if record == 0 or every <= 0:
            raise ValueError("no fields or no stride")
    except (ValueError, KeyError, TypeError, struct.error) as exc:
        raise UavmError(f"{path}: bad header ({exc})") from None
    records = (size - len(head)) // record
    return (records - 1) * every + 1 if records > 0 else 0


def params_file(directory: Path) -> Path:
    path = directory / PARAMS_FILE
    if not path.is_file():
        raise UavmError(f"{path}: no such file")
    return path
