"""``uavm-gcs --signing-key FILE``: an in-process relay that signs what the ground client sends (MAVLink 2 signing).

MAVSDK-Python 4 cannot sign MAVLink 2 frames, so with ``--signing-key`` every command
talks to a relay instead of to the vehicle::

    MAVSDK / pymavlink  --unsigned-->  relay (127.0.0.1, private port)  --signed-->  vehicle (--connect)
                        <--verified--                                   <--signed--

Interface
---------
- :func:`around` -- what ``gcs.cli`` wraps a command in: with ``args.signing_key`` set it
  loads the key (:func:`uavm_sitl.contracts.protocol.signing.load_key`: 64 hex digits or a
  passphrase, the vehicle's format), starts a :class:`SigningRelay` on ``args.connect``
  and routes that URL through it (:func:`gcs.endpoints.relayed`), so MAVSDK (``gcs.link``)
  and pymavlink (``monitor``, ``record``) connect to the relay while every message still
  names the user's URL. A :class:`~gcs.errors.NoVehicle` raised inside gets the relay's
  :meth:`Counters.diagnosis` (wrong key, unsigned vehicle) appended.
- :class:`SigningRelay` -- the I/O: two UDP sockets and one thread. Vehicle side: the
  ``--connect`` endpoint (``udpin://HOST:PORT`` binds it and answers the source of the
  latest *verified* frame, as the vehicle's links do; ``udpout://HOST:PORT`` sends
  there); other schemes are refused. Client side: it sends to ``udpin://127.0.0.1:Q``
  (:attr:`SigningRelay.client_endpoint`, Q a free port) and accepts datagrams only from
  there, so only the local client's frames get signed.
- The I/O-free parts: :func:`split_frames` (datagram -> whole frames), :func:`sign_frame`,
  :class:`SigningClock`, :class:`Outbound` (client -> vehicle: check, sign),
  :class:`Inbound` (vehicle -> client: verify), :class:`Counters`.

Outbound (client -> vehicle): each MAVLink 2 frame whose CRC checks (so a corrupted frame is
never laundered into a validly signed one) gets the signed flag (incompat 0x01), a new CRC
(the flag is part of the header it covers) and a 13-byte signature block: link id, a 48-bit
timestamp in 10 us units since 2015-01-01 (:class:`SigningClock`: ``max(now, last + 1)``,
so it never repeats or goes back within a process, and a restarted ``uavm-gcs`` starts
after its predecessor unless that one sent more than 100,000 frames per second or the
wall clock stepped back), and SHA-256(key + frame)[:6]. A frame already signed is
re-signed. MAVLink 1 frames cannot be signed and are dropped (MAVSDK and pymavlink speak
MAVLink 2 to a MAVLink 2 vehicle); so are frames with an unknown message id (no CRC_EXTRA)
or incompatibility flag. The link id is this process's (pid mod 256), so two ``uavm-gcs``
processes signing as the same system and component at the same time are two streams (unless
their pids agree mod 256), and one's frames cannot make the other's look replayed.

Inbound (vehicle -> client): frames signed with the key and newer than the last of their
stream (:class:`uavm_sitl.contracts.protocol.signing.SignatureCheck`) pass *unchanged* (MAVSDK 4 and
pymavlink accept signed frames; ``record`` writes them to the tlog as received); unsigned,
wrongly signed and replayed frames are dropped. The first timestamp of a stream is taken as
it comes (no freshness window): a vehicle whose clock is off still gets through, and only
a key holder can sign.

The key is never printed, logged or sent; it lives in this process's memory only.
"""

from __future__ import annotations

import argparse
import contextlib
import hashlib
import logging
import os
import select
import socket
import threading
from collections.abc import Callable, Iterator, Mapping
from dataclasses import dataclass, field
from typing import Self

from pymavlink.generator.mavcrc import x25crc

from gcs.endpoints import Endpoint, parse_connect, relayed
from gcs.errors import NoVehicle
from uavm_sitl.contracts.errors import UavmError
from uavm_sitl.contracts.protocol.signing import (
    INCOMPAT_SIGNED,
    SIGNATURE_BLOCK_LEN,
    TIMESTAMP_MAX,
    SignatureCheck,
    load_key,
    signing_timestamp,
)

MAGIC_V1, MAGIC_V2 = 0xFE, 0xFD
HEADER_V1, HEADER_V2 = 6, 10  # bytes before the payload, magic included
CRC_LEN = 2
#: Largest datagram read (a MAVLink 2 frame is at most 280 bytes; several may share one).
MAX_DATAGRAM_BYTES = 65535
#: Receive buffer asked for on both sockets: a vehicle at --speed max sends in bursts.
RCVBUF_BYTES = 4 << 20
#: Wall seconds the relay thread gets to stop.
STOP_WAIT_S = 2.0
#: Commands that never talk to a vehicle (no relay for them).
OFFLINE_COMMANDS = frozenset({"report", "recover"})
Address = tuple[str, int]
_log = logging.getLogger("gcs.signing")


# --- framing (pure) ----------------------------------------------------------------------------
def frame_length(data: bytes | bytearray, start: int = 0) -> int | None:
    """Length of the frame starting at ``data[start]`` (a magic byte) from its header; None if the header is cut."""
    magic = data[start]
    if magic == MAGIC_V2:
        if len(data) - start < HEADER_V2:
            return None
        signed = data[start + 2] & INCOMPAT_SIGNED
        return HEADER_V2 + data[start + 1] + CRC_LEN + (SIGNATURE_BLOCK_LEN if signed else 0)
    if len(data) - start < HEADER_V1:
        return None
    return HEADER_V1 + data[start + 1] + CRC_LEN


def split_frames(data: bytes) -> tuple[list[bytes], int]:
    """The whole MAVLink 1 and 2 frames of one datagram, in order, and the number of bytes skipped.

    Bytes before a magic byte are skipped; a frame cut short by the end of the
    datagram is skipped too (UDP never continues a frame in the next datagram).
    Whether a frame is genuine is for its CRC or signature to tell.
    """
    frames: list[bytes] = []
    skipped, i = 0, 0
    while i < len(data):
        if data[i] not in (MAGIC_V1, MAGIC_V2):
            skipped, i = skipped + 1, i + 1
            continue
        n = frame_length(data, i)
        if n is None or i + n > len(data):
            skipped += len(data) - i
            break
        frames.append(data[i : i + n])
        i += n
    return frames, skipped


def message_id(frame: bytes) -> int:
    """The message id of a whole MAVLink 1 or 2 frame."""
    if frame[0] == MAGIC_V2:
        return int.from_bytes(frame[7:10], "little")
    return frame[5]


def is_signed(frame: bytes) -> bool:
    return frame[0] == MAGIC_V2 and bool(frame[2] & INCOMPAT_SIGNED)


def x25_crc(data: bytes) -> int:
    """CRC-16/MCRF4XX, MAVLink's checksum (pymavlink's implementation, the one its parser checks with)."""
    return int(x25crc(data).crc)


def _crc_end(frame: bytes) -> int:
    """Index just after the CRC of a whole MAVLink 2 frame (where the signature block starts)."""
    return HEADER_V2 + frame[1] + CRC_LEN


def crc_ok(frame: bytes, crc_extra: int) -> bool:
    """Whether the CRC of a whole MAVLink 2 frame checks with the message's CRC_EXTRA."""
    end = _crc_end(frame)
    crc = x25_crc(frame[1 : end - CRC_LEN] + bytes([crc_extra]))
    return crc == int.from_bytes(frame[end - CRC_LEN : end], "little")


def sign_frame(frame: bytes, key: bytes, link_id: int, timestamp: int, crc_extra: int) -> bytes:
    """``frame`` (MAVLink 2, CRC checked, signed or not) signed with ``key``: flag, new CRC, signature block.

    The signature is SHA-256(key + header + payload + CRC + link id + timestamp)[:6],
    the MAVLink 2 signing scheme; ``timestamp`` is in 10 us units since 2015-01-01.
    """
    if not 0 <= link_id <= 255:
        raise ValueError(f"link id {link_id} out of 0..255")
    if not 0 <= timestamp <= TIMESTAMP_MAX:
        raise ValueError(f"signing timestamp {timestamp} out of 48 bits")
    body = bytearray(frame[: _crc_end(frame) - CRC_LEN])
    body[2] |= INCOMPAT_SIGNED
    crc = x25_crc(bytes(body[1:]) + bytes([crc_extra]))
    unsigned_part = bytes(body) + crc.to_bytes(2, "little") + bytes([link_id]) + timestamp.to_bytes(6, "little")
    return unsigned_part + hashlib.sha256(key + unsigned_part).digest()[:6]


# --- state of the two directions (pure) --------------------------------------------------------
class SigningClock:
    """Signing timestamps: ``max(now(), last + 1)``, strictly increasing, never behind the clock ``now``.

    ``now`` returns 10 us units since 2015-01-01 (default the wall clock,
    :func:`uavm_sitl.contracts.protocol.signing.signing_timestamp`).
    """

    def __init__(self, now: Callable[[], int] = signing_timestamp, last: int = -1) -> None:
        self._now = now
        self.last = last

    def next(self) -> int:
        stamp = max(self._now(), self.last + 1)
        if stamp > TIMESTAMP_MAX:
            raise UavmError("the signing timestamp ran out of 48 bits (is the clock right?)")
        self.last = stamp
        return stamp


@dataclass
class Counters:
    """What the relay did, per frame; :meth:`diagnosis` explains a silent vehicle from it."""

    signed: int = 0  # client frames signed and sent to the vehicle
    mavlink1: int = 0  # client frames dropped: MAVLink 1 has no signature
    unsignable: int = 0  # client frames dropped: bad CRC, unknown message id or incompatibility flag
    no_vehicle_yet: int = 0  # client frames dropped: on udpin, the vehicle has not been heard yet
    verified: int = 0  # vehicle frames signed with the key, passed on
    unsigned: int = 0  # vehicle frames dropped: no signature
    bad_signature: int = 0  # vehicle frames dropped: another key, corrupted, or replayed
    bad_since_verified: int = 0  # dropped vehicle frames since the last verified one
    skipped_bytes: int = 0  # bytes of either side that were no whole frame

    def diagnosis(self) -> str | None:
        """Why the client heard nothing from the vehicle although its frames arrived; None if that is not the case."""
        if self.verified == 0 and self.bad_signature:
            return (f"{self.bad_signature} frames heard signed with another key and none with this one, so the vehicle"
                    " ignores our commands: is --signing-key right?")  # fmt: skip
        if self.verified == 0 and self.unsigned:
            return (f"{self.unsigned} unsigned frames heard and dropped: the vehicle does not sign (start it with"
                    " --signing-key FILE) or leave --signing-key out")  # fmt: skip
        if self.verified and self.bad_since_verified:
            return (f"the vehicle no longer signs with this key ({self.bad_since_verified} frames dropped since the last"
                    " good one): restarted with another key?")  # fmt: skip
        return None


class Outbound:
    """Client -> vehicle: every MAVLink 2 frame of a datagram checked and signed (see the module docstring)."""

    def __init__(self, key: bytes, link_id: int, crc_extras: Mapping[int, int], clock: SigningClock, counters: Counters) -> None:
        self._key, self.link_id, self._crc_extras = key, link_id, crc_extras
        self.clock, self.counters = clock, counters

    def __repr__(self) -> str:  # never the key
        return f"Outbound(link_id={self.link_id}, last={self.clock.last})"

    def process(self, datagram: bytes) -> bytes:
        """The signed frames of ``datagram``, concatenated (b"" if none could be signed)."""
        frames, skipped = split_frames(datagram)
        self.counters.skipped_bytes += skipped
        out = []
        for frame in frames:
            if frame[0] == MAGIC_V1:
                self.counters.mavlink1 += 1
                continue
            crc_extra = self._crc_extras.get(message_id(frame))
            if crc_extra is None or frame[2] & ~INCOMPAT_SIGNED or not crc_ok(frame, crc_extra):
                self.counters.unsignable += 1
                continue
            out.append(sign_frame(frame, self._key, self.link_id, self.clock.next(), crc_extra))
            self.counters.signed += 1
        return b"".join(out)


class Inbound:
    """Vehicle -> client: only frames signed with the key and fresh in their stream pass, unchanged."""

    def __init__(self, key: bytes, counters: Counters) -> None:
        # newest=0: a stream's first timestamp is taken as it comes (no freshness window on this side)
        self._check = SignatureCheck(key, newest=0)
        self.counters = counters

    def __repr__(self) -> str:  # never the key
        return f"Inbound(streams={len(self._check.streams)})"

    def process(self, datagram: bytes) -> bytes:
        """The verified frames of ``datagram`` (the datagram itself when all of it verified)."""
        frames, skipped = split_frames(datagram)
        self.counters.skipped_bytes += skipped
        good = []
        for frame in frames:
            if not is_signed(frame):
                self.counters.unsigned += 1
                self.counters.bad_since_verified += 1
            elif self._check.accept(frame):
                good.append(frame)
                self.counters.verified += 1
                self.counters.bad_since_verified = 0
            else:
                self.counters.bad_signature += 1
                self.counters.bad_since_verified += 1
        if skipped == 0 and len(good) == len(frames):
            return datagram
        return b"".join(good)


def crc_extras() -> dict[int, int]:
    """CRC_EXTRA of every message of the UAV-M dialect (common.xml + UAVM_*), by message id.

    From pymavlink's precompiled common module and the few messages of ``uavm.xml`` itself
    (parsed with mavparse): the same table as :func:`uavm_sitl.contracts.protocol.dialect.load_dialect`'s
    (a unit test checks), without importing the 1.8 MB generated module (a second or more
    where no bytecode is cached).
    """
    from pymavlink.dialects.v20 import common
    from pymavlink.generator import mavparse

    from uavm_sitl.contracts.protocol.dialect import xml_path

    table = {msg_id: int(cls.crc_extra) for msg_id, cls in common.mavlink_map.items()}
    own = mavparse.MAVXML(str(xml_path()), mavparse.PROTOCOL_2_0)
    table.update({int(msg.id): int(msg.crc_extra) for msg in own.message})
    return table


def process_link_id() -> int:
    """This process's signing link id: pid mod 256 (see the module docstring)."""
    return os.getpid() & 0xFF


# --- the relay (I/O) -----------------------------------------------------------------------------
@dataclass
class _Sockets:
    vehicle: socket.socket
    client: socket.socket
    wake_r: socket.socket
    wake_w: socket.socket

    def close(self) -> None:
        for sock in (self.vehicle, self.client, self.wake_r, self.wake_w):
            sock.close()


def _udp_socket(bind: Address, what: str) -> socket.socket:
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    with contextlib.suppress(OSError):
        sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, RCVBUF_BYTES)
    try:
        sock.bind(bind)
    except OSError as exc:
        sock.close()
        raise UavmError(f"{what}: cannot bind UDP {bind[0]}:{bind[1]}: {exc.strerror or exc}") from None
    sock.setblocking(False)
    return sock


def _free_loopback_port() -> int:
    """A UDP port of 127.0.0.1 free now (the client binds it a moment later)."""
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as probe:
        probe.bind(("127.0.0.1", 0))
        return int(probe.getsockname()[1])


@dataclass
class SigningRelay:
    """The relay between a local client and the vehicle at ``vehicle`` (see the module docstring)."""

    vehicle: Endpoint
    key: bytes = field(repr=False)
    link_id: int = field(default_factory=process_link_id)
    counters: Counters = field(default_factory=Counters)

    def __post_init__(self) -> None:
        if self.vehicle.scheme not in ("udpin", "udpout"):
            raise UavmError(f"--signing-key works with udpin:// and udpout:// connections, not {self.vehicle.mavsdk_url}")
        self.client_endpoint = Endpoint("udpin", "127.0.0.1", _free_loopback_port())
        self._outbound = Outbound(self.key, self.link_id, crc_extras(), SigningClock(), self.counters)
        self._inbound = Inbound(self.key, self.counters)
        self._vehicle_addr: Address | None = None if self.vehicle.scheme == "udpin" else (self.vehicle.host, self.vehicle.port)
        self._client_addr: Address = (self.client_endpoint.host, self.client_endpoint.port)
        self._stopping = threading.Event()
        self._thread: threading.Thread | None = None
        self._sockets: _Sockets | None = None

    def start(self) -> Self:
        """Bind both sockets and start the thread; UavmError if the vehicle side cannot bind."""
        bind = (self.vehicle.host, self.vehicle.port) if self.vehicle.scheme == "udpin" else ("0.0.0.0", 0)
        vehicle = _udp_socket(bind, f"--connect {self.vehicle.mavsdk_url}")
        try:
            client = _udp_socket(("127.0.0.1", 0), "the signing relay")
        except BaseException:
            vehicle.close()
            raise
        wake_r, wake_w = socket.socketpair()
        self._sockets = _Sockets(vehicle, client, wake_r, wake_w)
        self._thread = threading.Thread(target=self._run, name="uavm-gcs-signing-relay", daemon=True)
        self._thread.start()
        return self

    def close(self) -> None:
        """Stop the thread and close the sockets. Idempotent."""
        sockets, self._sockets = self._sockets, None
        if sockets is None:
            return
        self._stopping.set()
        with contextlib.suppress(OSError):
            sockets.wake_w.send(b"x")
        if self._thread is not None:
            self._thread.join(STOP_WAIT_S)
        sockets.close()
        _log.debug("signing relay closed: %s", self.counters)

    def __enter__(self) -> Self:
        return self.start()

    def __exit__(self, *exc: object) -> None:
        self.close()

    def _run(self) -> None:
        sockets = self._sockets
        assert sockets is not None
        try:
            while not self._stopping.is_set():
                readable, _, _ = select.select([sockets.vehicle, sockets.client, sockets.wake_r], [], [])
                if sockets.vehicle in readable:
                    self._drain(sockets.vehicle, self._from_vehicle)
                if sockets.client in readable:
                    self._drain(sockets.client, self._from_client)
        except (OSError, ValueError):  # sockets closed under us at shutdown
            if not self._stopping.is_set():
                _log.warning("uavm-gcs: the signing relay stopped", exc_info=True)

    def _drain(self, sock: socket.socket, handle: Callable[[bytes, Address], None]) -> None:
        while True:
            try:
                data, address = sock.recvfrom(MAX_DATAGRAM_BYTES)
            except (BlockingIOError, InterruptedError):
                return
            except OSError:  # ECONNREFUSED for an earlier send: the peer is not there (yet)
                continue
            handle(data, (address[0], address[1]))

    def _from_vehicle(self, data: bytes, address: Address) -> None:
        verified = self._inbound.process(data)
        if not verified:
            return
        if self.vehicle.scheme == "udpin":
            self._vehicle_addr = address  # answer the latest verified sender, as the vehicle's links do
        self._send(self._sockets.client if self._sockets else None, verified, self._client_addr)

    def _from_client(self, data: bytes, address: Address) -> None:
        if address != self._client_addr:
            return  # only our own client's frames get signed
        signed = self._outbound.process(data)
        if not signed:
            return
        if self._vehicle_addr is None:
            self.counters.no_vehicle_yet += 1
            return
        self._send(self._sockets.vehicle if self._sockets else None, signed, self._vehicle_addr)

    @staticmethod
    def _send(sock: socket.socket | None, data: bytes, address: Address) -> None:
        if sock is None:
            return
        with contextlib.suppress(OSError):  # best effort, like any UDP link: ECONNREFUSED, ENOBUFS
            sock.sendto(data, address)


# --- the CLI's wrapper -----------------------------------------------------------------------------
@contextlib.contextmanager
def around(args: argparse.Namespace) -> Iterator[SigningRelay | None]:
    """Run a ``uavm-gcs`` command signed when ``args.signing_key`` is set (see the module docstring).

    Yields the relay (None without ``--signing-key`` and for commands that talk to no vehicle).
    """
    key_file = getattr(args, "signing_key", None)
    if key_file is None or getattr(args, "command", None) in OFFLINE_COMMANDS:
        yield None
        return
    key = load_key(key_file)
    endpoint = parse_connect(args.connect)
    with SigningRelay(endpoint, key) as relay, relayed(args.connect, relay.client_endpoint):
        try:
            yield relay
        except NoVehicle as exc:
            why = relay.counters.diagnosis()
            if why is None:
                raise
            raise NoVehicle(f"{exc}: {why}") from None
