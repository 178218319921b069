"""MAVLink 2 message signing on the vehicle's links: ``--signing-key FILE`` with a per-link policy.

A link that *requires* signing accepts a frame only when its signature block
(incompat flag 0x01; link id, 48-bit timestamp in 10 us since 2015-01-01, 6-byte
signature) verifies: SHA-256(key + frame without its 6 signature bytes)[:6]
matches, and the timestamp is newer than the last accepted one of the same
(link id, system, component) stream, or, for a new stream, newer than
:attr:`SignatureCheck.floor` and at most one minute behind the newest timestamp
seen. Only a frame that passes all of this advances the stored timestamps, so a
forged or corrupted frame can neither be replayed nor push the clock of a stream
ahead (pymavlink's own check stores the timestamp before it compares the
signature; this one does not). A link that does not require signing still signs
what it sends and accepts both.

The stream table belongs to the vehicle, not to a link: all its links share one
:class:`SignatureCheck` (PX4 keeps one ``mavlink_signing_streams`` for all its
instances), so a frame accepted on one link is a replay on every other; the link
id of a stream is the *sender's*, from the signature block. A link that does not
require signing still lets a genuine signed frame advance the table
(:meth:`SignatureCheck.observe`). The table survives restarts through
:mod:`firmware_sim.io.mavlink.signing_state` (the ``persist`` hook), as the
signing rules ask; it holds at most :data:`MAX_STREAMS` streams, and a stream
dropped to make room raises the floor to its last timestamp, so nothing it sent
is accepted again.

The key file holds one line: either 64 hex digits (the 32-byte key) or a passphrase,
whose SHA-256 is the key (MAVProxy's ``signing key <passphrase>``); a line of hex
digits only that is not 64 long is refused (see :func:`load_key`). The key is never
logged, never sent and is not a parameter.
"""

from __future__ import annotations

import hashlib
import re
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

from uavm_sitl.contracts.errors import UavmError
from uavm_sitl.contracts.files import KEY_FILE_BYTES, FileLimitError, read_capped

SIGNATURE_BLOCK_LEN = 13
INCOMPAT_SIGNED = 0x01
#: Seconds from the Unix epoch to MAVLink's signing epoch, 2015-01-01T00:00:00Z.
SIGNING_EPOCH_UNIX_S = 1_420_070_400
#: A new stream may start this far (10 us units: one minute) behind the newest timestamp seen.
NEW_STREAM_WINDOW = 6_000_000
#: Streams a :class:`SignatureCheck` remembers; the one with the oldest timestamp makes room for a new one.
MAX_STREAMS = 256
#: The largest signing timestamp (48 bits).
TIMESTAMP_MAX = 2**48 - 1
_HEX_DIGITS = re.compile(r"^[0-9a-fA-F]+$")


def load_key(path: Path) -> bytes:
    """The 32-byte key of a key file: one line, 64 hex digits (optionally ``0x``) or a passphrase.

    The passphrase's SHA-256 is the key (MAVProxy's ``signing key <passphrase>``). A line of
    hex digits only (also grouped by spaces or colons) is taken as a hex key and must be 64
    digits in one word: a key with a digit too few or too many (63, 65) is refused rather
    than silently hashed as a passphrase, which would give a different key than the one
    meant. Refused too: an empty file, more than one line, control characters, text that is
    not UTF-8. UavmError "--signing-key FILE: reason"; errors never show the key.
    """
    where = f"--signing-key {path}"
    try:
        raw = read_capped(path, KEY_FILE_BYTES, "a signing key file")
    except OSError as exc:
        raise UavmError(f"{where}: cannot read it ({exc.strerror or exc.__class__.__name__})") from None
    except FileLimitError as exc:
        raise UavmError(f"{where}: {exc.reason}") from None
    try:
        text = raw.decode("utf-8-sig").strip()
    except UnicodeDecodeError:
        raise UavmError(f"{where}: not UTF-8 text (a key file holds 64 hex digits or a passphrase)") from None
    if not text:
        raise UavmError(f"{where}: the file is empty")
    if "\n" in text or "\r" in text:
        raise UavmError(f"{where}: more than one line (a key file holds one: 64 hex digits or a passphrase)")
    if any(ord(c) < 0x20 or ord(c) == 0x7F for c in text if c != "\t"):
        raise UavmError(f"{where}: control characters (a key file holds 64 hex digits or a passphrase)")
    digits = text[2:] if text[:2].lower() == "0x" else text
    if _HEX_DIGITS.match(re.sub(r"[\s:]", "", digits)):  # hex digits only (perhaps grouped): a hex key was meant
        if not _HEX_DIGITS.match(digits):
            raise UavmError(f"{where}: hex digits with separators; write the 64 digits of a hex key as one word")
        if len(digits) != 64:
            raise UavmError(f"{where}: {len(digits)} hex digits; a hex key has exactly 64"
                            " (a passphrase must not be hex digits only)")  # fmt: skip
        return bytes.fromhex(digits)
    return hashlib.sha256(text.encode()).digest()


def signing_timestamp(unix_s: float | None = None) -> int:
    """Now (or ``unix_s``) in MAVLink signing units: 10 us since 2015-01-01."""
    now = time.time() if unix_s is None else unix_s
    return int((now - SIGNING_EPOCH_UNIX_S) * 100_000)


Stream = tuple[int, int, int]  # (link id of the sender, system, component)


@dataclass
class SignatureCheck:
    """Verification state of a vehicle's links: the newest accepted timestamp of each stream.

    ``floor``: a stream not in :attr:`streams` must be newer than this (streams forgotten:
    dropped for room, or lost with a state file that could not be read). ``persist``, if
    set, is called with (stream, timestamp) of each frame about to be accepted, before
    anything changes (the state file writes ahead of what is accepted).
    """

    key: bytes
    newest: int = field(default_factory=signing_timestamp)
    streams: dict[Stream, int] = field(default_factory=dict)
    rejected: int = 0
    floor: int = 0
    persist: Callable[[Stream, int], None] | None = field(default=None, repr=False)

    def accept(self, frame: bytes) -> bool:
        """Whether ``frame`` (one whole MAVLink 2 frame) is signed with the key and fresh; state changes only if so."""
        verified = self._verify(frame) if is_signed(frame) else None
        if verified is None:
            self.rejected += 1
            return False
        self._store(*verified)
        return True

    def observe(self, frame: bytes) -> None:
        """A frame taken on a link that accepts unsigned input too: if it is signed, genuine and fresh, it counts as seen."""
        verified = self._verify(frame) if is_signed(frame) else None
        if verified is not None:
            self._store(*verified)

    def _verify(self, frame: bytes) -> tuple[Stream, int] | None:
        block = frame[-SIGNATURE_BLOCK_LEN:]
        timestamp = int.from_bytes(block[1:7], "little")
        stream = (block[0], frame[5], frame[6])  # link id, system, component
        last = self.streams.get(stream)
        if last is not None:
            fresh = timestamp > last
        else:
            fresh = timestamp > self.floor and timestamp + NEW_STREAM_WINDOW >= self.newest
        if not fresh or hashlib.sha256(self.key + frame[:-6]).digest()[:6] != block[7:]:
            return None
        return stream, timestamp

    def _store(self, stream: Stream, timestamp: int) -> None:
        if self.persist is not None:
            self.persist(stream, timestamp)
        if stream not in self.streams and len(self.streams) >= MAX_STREAMS:
            oldest = min(self.streams, key=self.streams.__getitem__)
            self.floor = max(self.floor, self.streams.pop(oldest))
        self.streams[stream] = timestamp
        self.newest = max(self.newest, timestamp)


def is_signed(frame: bytes) -> bool:
    """Whether ``frame`` is a MAVLink 2 frame long enough to carry a signature and flagged as signed."""
    return len(frame) >= 10 + SIGNATURE_BLOCK_LEN + 2 and frame[0] == 0xFD and bool(frame[2] & INCOMPAT_SIGNED)


def parse_policy(text: str) -> frozenset[str]:
    """``--signing-require``: a comma-separated subset of gcs, api; or none."""
    names = frozenset(n.strip() for n in text.split(",") if n.strip())
    if names == {"none"}:
        return frozenset()
    unknown = names - {"gcs", "api"}
    if unknown or not names:
        raise UavmError(f"--signing-require expects gcs, api, gcs,api or none, got {text!r}")
    return names
