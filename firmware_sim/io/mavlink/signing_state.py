"""The vehicle's signing stream table across restarts: a small file, written ahead of what is accepted.

The MAVLink 2 signing rules ask a system to keep its timestamps in persistent storage
and to start from them, so that a frame captured before a restart cannot be replayed
after it (PX4 keeps the key and timestamp in a file and one stream table for all its
links). Here the file holds the vehicle's stream table
(:class:`~uavm_sitl.contracts.protocol.signing.SignatureCheck`):

- Where: ``--signing-state FILE``; by default beside the key file, named
  ``<key file>.sysid<N>.timestamps`` (N the vehicle's system id, so instances that share a
  key keep apart). It is not secret (timestamps only).
- What: text lines, ``floor T`` once and ``stream LINK SYSTEM COMPONENT T`` per stream
  (T in 10 us since 2015-01-01), at most :data:`MAX_STREAMS` streams, at most
  :data:`MAX_FILE_BYTES` in all.
- When: *before* a frame is accepted whose timestamp is beyond what the file says for its
  stream, the stream is written as :data:`RESERVE` (1 s) ahead of that timestamp (a new
  file, then an atomic rename). So the file always covers every accepted frame, also
  after ``kill -9``, and a stream whose sender keeps the wall clock costs one write a
  second. At start the file is read, then written again (so a missing one appears and an
  unwritable place is reported at once); at exit there is nothing left to write.
- At start: every stream must be newer than what the file says for it, a new stream
  newer than the file's floor (and, as always, at most a minute behind the newest
  timestamp). A sender's stream is therefore refused for up to RESERVE of its own clock
  after a restart (a restart takes longer).
- Missing or corrupt (unreadable, too big, a bad line): one warning line, and the safe
  default: the floor is the wall clock at start, so nothing signed before the start is
  accepted (replays across this restart are then refused as long as the senders' clocks
  were not ahead of the vehicle's); the file is rewritten. A file that cannot be written:
  one warning line, and the vehicle runs on (signed input is not refused for it: a full
  disk must not lock the operator out), its protection across the next restart resting
  on that clock floor.
"""

from __future__ import annotations

import logging
import os
from pathlib import Path

from uavm_sitl.contracts.protocol.signing import (
    MAX_STREAMS,
    TIMESTAMP_MAX,
    SignatureCheck,
    Stream,
    signing_timestamp,
)

#: How far (10 us units: 1 s) ahead of an accepted timestamp a stream is written.
RESERVE = 100_000
#: Largest state file read; a full table is about 10 KB.
MAX_FILE_BYTES = 64 * 1024
_HEADER = "# firmware-sim signing timestamps (10 us since 2015-01-01), written ahead of what is accepted"
_log = logging.getLogger(__name__)


def default_path(key_file: Path, system_id: int) -> Path:
    """The state file beside ``key_file`` for system ``system_id``."""
    return key_file.with_name(f"{key_file.name}.sysid{system_id}.timestamps")


class StateFormatError(ValueError):
    """A state file that is not in the format above."""


class SigningState:
    """The state file of one vehicle: :meth:`open` builds its check; the check's ``persist`` writes ahead."""

    def __init__(self, path: Path) -> None:
        self.path = path
        self._floor = 0
        self._written: dict[Stream, int] = {}
        self._write_failed = False

    def open(self, key: bytes) -> SignatureCheck:
        """The vehicle's :class:`SignatureCheck`, its streams and floor from the file (or the safe default)."""
        now = signing_timestamp()
        try:
            self._floor, self._written = read_state(self.path)
        except FileNotFoundError:
            _log.warning("signing state %s: not found (first start with this key?); accepting only frames "
                         "signed after this start; the file is written from now on", self.path)  # fmt: skip
            self._floor = now
        except (OSError, StateFormatError) as exc:
            what = "corrupt" if isinstance(exc, StateFormatError) else "unreadable"
            _log.warning("signing state %s: %s (%s); accepting only frames signed after this start; "
                         "the file is rewritten", self.path, what, _reason(exc))  # fmt: skip
            self._floor = now
        self._write()
        newest = max([now, self._floor, *self._written.values()])
        return SignatureCheck(key, newest, dict(self._written), floor=self._floor, persist=self.reserve)

    def reserve(self, stream: Stream, timestamp: int) -> None:
        """Before ``timestamp`` of ``stream`` is accepted: write the stream RESERVE ahead if the file is behind it."""
        if timestamp <= self._written.get(stream, -1):
            return  # the usual frame: the file already covers it
        if stream not in self._written and len(self._written) >= MAX_STREAMS:
            oldest = min(self._written, key=self._written.__getitem__)
            self._floor = max(self._floor, self._written.pop(oldest))
        self._written[stream] = min(timestamp + RESERVE, TIMESTAMP_MAX)
        self._write()

    def _write(self) -> None:
        lines = [_HEADER, f"floor {self._floor}"]
        lines += [f"stream {link} {system} {component} {t}" for (link, system, component), t in sorted(self._written.items())]
        temporary = self.path.with_name(self.path.name + ".tmp")
        try:
            fd = os.open(temporary, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o600)
            with os.fdopen(fd, "w", encoding="ascii") as out:
                out.write("\n".join(lines) + "\n")
            os.replace(temporary, self.path)
        except OSError as exc:
            if not self._write_failed:  # once: the next restart's protection rests on the clock floor
                _log.warning("signing state %s: cannot write it (%s); signed input is still accepted, but a "
                             "restart will refuse only frames signed before it", self.path, _reason(exc))  # fmt: skip
            self._write_failed = True
        else:
            self._write_failed = False


def read_state(path: Path) -> tuple[int, dict[Stream, int]]:
    """(floor, streams) of a state file; FileNotFoundError, OSError or StateFormatError (with the line)."""
    with path.open("rb") as f:
        raw = f.read(MAX_FILE_BYTES + 1)
    if len(raw) > MAX_FILE_BYTES:
        raise StateFormatError(f"larger than {MAX_FILE_BYTES} bytes")
    try:
        text = raw.decode("ascii")
    except UnicodeDecodeError:
        raise StateFormatError("not ASCII text") from None
    floor: int | None = None
    streams: dict[Stream, int] = {}
    for number, line in enumerate(text.splitlines(), 1):
        words = line.split()
        if not words or words[0].startswith("#"):
            continue
        if words[0] == "floor" and len(words) == 2 and floor is None:
            floor = _number(words[1], TIMESTAMP_MAX, number)
        elif words[0] == "stream" and len(words) == 5 and len(streams) < MAX_STREAMS:
            link, system, component = (_number(w, 255, number) for w in words[1:4])
            streams[(link, system, component)] = _number(words[4], TIMESTAMP_MAX, number)
        else:
            raise StateFormatError(f"line {number}: expected 'floor T' once and at most {MAX_STREAMS} 'stream L S C T'")
    if floor is None:
        raise StateFormatError("no 'floor T' line")
    return floor, streams


def _number(word: str, largest: int, line: int) -> int:
    if not (word.isascii() and word.isdigit() and len(word) <= len(str(largest))) or int(word) > largest:
        raise StateFormatError(f"line {line}: {word[:20]!r} is not an integer 0..{largest}")
    return int(word)


def _reason(exc: Exception) -> str:
    if isinstance(exc, OSError):
        return exc.strerror or exc.__class__.__name__
    return str(exc)
