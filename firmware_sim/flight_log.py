"""``firmware-sim --log DIR``: what the vehicle did and what it was told, enough to replay it exactly.

A log directory holds:

- ``params.yaml``: every parameter value at start (loadable with ``--params``);
- ``run.json``: the command line's start options (start state, environment, home);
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

Everything is flushed every :data:`FLUSH_EVERY_STEPS` steps and on close, so a
``kill -9`` loses at most that much; SIGINT/SIGTERM lose nothing.
"""

from __future__ import annotations

import json
import struct
from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import IO, Any

from uavm_sitl.errors import UavmError
from uavm_sitl.params import ParamSet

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


def read_inputs(directory: Path) -> Iterator[LoggedInput]:
    """The logged inputs in order; UavmError naming the file and line for a damaged log."""
    path = directory / INPUTS_FILE
    try:
        lines = path.read_text().splitlines()
    except OSError as exc:
        raise UavmError(f"{path}: {exc.strerror or exc}") from None
    last_step = -1
    for number, line in enumerate(lines, start=1):
        try:
            item = json.loads(line)
            entry = LoggedInput(int(item["step"]), str(item["link"]), bytes.fromhex(item["frame"]))
        except (ValueError, KeyError, TypeError) as exc:
            raise UavmError(f"{path}:{number}: not a logged input ({exc})") from None
        if entry.step < last_step:
            raise UavmError(f"{path}:{number}: steps go backwards ({entry.step} after {last_step})")
        last_step = entry.step
        yield entry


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
    """The start options of a logged run (``run.json``)."""
    path = directory / RUN_FILE
    try:
        run = json.loads(path.read_text())
    except (OSError, ValueError) as exc:
        raise UavmError(f"{path}: {exc}") from None
    if not isinstance(run, dict):
        raise UavmError(f"{path}: expected a JSON object")
    return run


def params_file(directory: Path) -> Path:
    path = directory / PARAMS_FILE
    if not path.is_file():
        raise UavmError(f"{path}: no such file")
    return path
