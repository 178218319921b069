"""MAVLink 2 message signing on the vehicle's links: ``--signing-key FILE`` with a per-link policy.

A link that *requires* signing accepts a frame only when its signature block
(incompat flag 0x01; link id, 48-bit timestamp in 10 us since 2015-01-01, 6-byte
signature) verifies: SHA-256(key + frame without its 6 signature bytes)[:6]
matches, and the timestamp is newer than the last accepted one of the same
(link id, system, component) stream, or, for a new stream, at most one minute
behind the newest timestamp the link has seen. Only a frame that passes all of
this advances the stored timestamps, so a forged or corrupted frame can neither
be replayed nor push the clock of a stream ahead (pymavlink's own check stores the
timestamp before it compares the signature; this one does not). A link that does
not require signing still signs what it sends and accepts both.

The key file holds one line: either 64 hex digits (the 32-byte key) or a passphrase,
whose SHA-256 is the key (MAVProxy's ``signing key <passphrase>``); a line of hex
digits only that is not 64 long is refused (see :func:`load_key`). The key is never
logged, never sent and is not a parameter.
"""

from __future__ import annotations

import hashlib
import re
import time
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


@dataclass
class SignatureCheck:
    """Verification state of one link: the newest accepted timestamp of each stream."""

    key: bytes
    newest: int = field(default_factory=signing_timestamp)
    streams: dict[tuple[int, int, int], int] = field(default_factory=dict)
    rejected: int = 0

    def accept(self, frame: bytes) -> bool:
        """Whether ``frame`` (one whole MAVLink 2 frame) is signed with the key and fresh; state changes only if so."""
        if len(frame) < 10 + SIGNATURE_BLOCK_LEN + 2 or frame[0] != 0xFD or not frame[2] & INCOMPAT_SIGNED:
            self.rejected += 1
            return False
        block = frame[-SIGNATURE_BLOCK_LEN:]
        link_id = block[0]
        timestamp = int.from_bytes(block[1:7], "little")
        stream = (link_id, frame[5], frame[6])  # link id, system, component
        last = self.streams.get(stream)
        fresh = timestamp > last if last is not None else timestamp + NEW_STREAM_WINDOW >= self.newest
        genuine = hashlib.sha256(self.key + frame[:-6]).digest()[:6] == block[7:]
        if not (fresh and genuine):
            self.rejected += 1
            return False
        self.streams[stream] = timestamp
        self.newest = max(self.newest, timestamp)
        return True


def parse_policy(text: str) -> frozenset[str]:
    """``--signing-require``: a comma-separated subset of gcs, api; or none."""
    names = frozenset(n.strip() for n in text.split(",") if n.strip())
    if names == {"none"}:
        return frozenset()
    unknown = names - {"gcs", "api"}
    if unknown or not names:
        raise UavmError(f"--signing-require expects gcs, api, gcs,api or none, got {text!r}")
    return names
