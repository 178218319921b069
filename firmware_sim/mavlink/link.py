"""One UDP MAVLink link of the vehicle, in PX4's style.

The link binds a local port and sends to a default remote address. Like PX4's
UDP links, it answers whoever talks to it: the source address of the latest
valid datagram becomes the remote, so a client that sends to the local port is
answered at its own address. The configured remote keeps receiving everything
too: a stray or stale sender (one HEARTBEAT from a client of an earlier vehicle
on the same ports is enough) must not cut off the client listening where the
link was told to send (MAVSDK's ``udpin://`` on ``--api-port``, a GCS on 14550).

Input is non-blocking and capped per call (:data:`MAX_DATAGRAMS_PER_POLL`): a
client flooding the port fills the kernel's buffer (which then drops), never
the control loop. Every datagram is parsed on its own (the parser is reset in
between), so a truncated frame cannot swallow the start of the next datagram;
frames with a bad CRC, garbage bytes, unknown messages and messages addressed
to another system or component are dropped; so is unsigned or badly signed input
on a link that requires signing (:mod:`firmware_sim.mavlink.signing`).
"""

from __future__ import annotations

import logging
import socket
from dataclasses import dataclass
from typing import Any

from firmware_sim.mavlink.signing import SignatureCheck, signing_timestamp
from uavm_sitl.errors import UavmError
from uavm_sitl.protocol.dialect import load_dialect

#: Datagrams read per link per control step (1 ms of simulation time).
MAX_DATAGRAMS_PER_POLL = 8
#: Largest datagram read; a MAVLink 2 frame is at most 280 bytes, several fit one datagram.
MAX_DATAGRAM_BYTES = 65535

Address = tuple[str, int]
_log = logging.getLogger(__name__)


@dataclass(frozen=True)
class LinkConfig:
    """Name (for the readiness line and logs), local bind address and default remote."""

    name: str
    bind: Address
    remote: Address


class _DatagramWriter:
    """The ``file`` of a pymavlink encoder: each ``write`` is one datagram to the link's current remote."""

    def __init__(self, link: MavlinkLink) -> None:
        self._link = link

    def write(self, data: bytes) -> None:
        self._link.send_bytes(data)


class MavlinkLink:
    """A bound UDP socket with a pymavlink encoder (``.mav``) and decoder."""

    def __init__(self, config: LinkConfig, system_id: int, component_id: int = 1) -> None:
        self.config = config
        self.remote: Address = config.remote
        self.sock = _bind(config)
        dialect = load_dialect()
        #: encoder: ``link.mav.send(msg)`` or ``link.mav.<name>_send(...)``
        self.mav: Any = dialect.MAVLink(_DatagramWriter(self), srcSystem=system_id, srcComponent=component_id)
        self._parser: Any = dialect.MAVLink(None, srcSystem=system_id, srcComponent=component_id)
        self._parser.robust_parsing = True
        self.dropped_frames = 0  # frames with bad CRC / garbage, for diagnostics
        self.signature: SignatureCheck | None = None  # set when this link requires signed input

    def enable_signing(self, key: bytes, link_id: int, require: bool) -> None:
        """Sign every frame sent (MAVLink 2 signing, ``link_id``); if ``require``, accept only signed, fresh input."""
        signing = self.mav.signing
        signing.secret_key, signing.link_id, signing.sign_outgoing = key, link_id, True
        signing.timestamp = signing_timestamp()
        self.signature = SignatureCheck(key) if require else None

    @property
    def local(self) -> Address:
        """The bound (host, port)."""
        host, port = self.sock.getsockname()[:2]
        return (host, port)

    def send_bytes(self, data: bytes) -> None:
        """Send one datagram to the configured remote and, if another, the latest peer; no listener is no error."""
        configured = self.config.remote
        for remote in (configured,) if self.remote == configured else (configured, self.remote):
            try:
                self.sock.sendto(data, remote)
            except OSError:  # ECONNREFUSED from an earlier ICMP, ENOBUFS: telemetry is best-effort
                pass

    def poll(self, max_datagrams: int = MAX_DATAGRAMS_PER_POLL) -> list[Any]:
        """Read at most ``max_datagrams`` waiting datagrams; return their valid messages addressed to us."""
        self._advance_signing_clock()
        messages: list[Any] = []
        for _ in range(max_datagrams):
            try:
                data, address = self.sock.recvfrom(MAX_DATAGRAM_BYTES)
            except (BlockingIOError, InterruptedError):
                break
            except OSError:  # e.g. ECONNREFUSED reported for an earlier send
                continue
            decoded = self.decode_frames(data)
            if self.signature is not None:  # unsigned, forged, replayed or stale frames are dropped here
                check = self.signature
                decoded = [m for m in decoded if check.accept(bytes(m.get_msgbuf()))]
            if decoded:  # only a peer that talks to this vehicle becomes the remote
                self.remote = (address[0], address[1])
                messages.extend(decoded)
        return messages

    def _advance_signing_clock(self) -> None:
        """Keep the outgoing signing timestamp at wall time (the spec's clock, not simulation time).

        pymavlink adds only 1 (10 us) per frame signed, so without this the stream
        falls behind by about a second per second, and after a minute pymavlink and
        MAVProxy refuse a fresh vehicle stream as stale.
        """
        signing = self.mav.signing
        if signing.sign_outgoing:
            signing.timestamp = max(signing.timestamp, signing_timestamp())

    def decode_frames(self, data: bytes) -> list[Any]:
        """The valid messages addressed to us in ``data`` (one datagram's bytes), as :meth:`poll` keeps them."""
        return [m for m in self._decode(data) if self._addressed_to_us(m)]

    def _addressed_to_us(self, msg: Any) -> bool:
        """Broadcast (target 0 or no target) or addressed to this system and component."""
        system = getattr(msg, "target_system", 0)
        component = getattr(msg, "target_component", 0)
        return system in (0, self.mav.srcSystem) and component in (0, self.mav.srcComponent)

    def _decode(self, data: bytes) -> list[Any]:
        self._reset_parser()
        try:
            parsed = self._parser.parse_buffer(data) or []
        except Exception as exc:  # pymavlink raises MAVError, struct.error, ... on hostile bytes
            _log.debug("%s: undecodable datagram (%s)", self.config.name, exc)
            self.dropped_frames += 1
            return []
        good = [m for m in parsed if m.get_type() != "BAD_DATA"]
        self.dropped_frames += len(parsed) - len(good)
        return good

    def _reset_parser(self) -> None:
        """Forget any partial frame: each datagram is decoded on its own."""
        parser = self._parser
        parser.buf = bytearray()
        parser.buf_index = 0
        parser.expected_length = load_dialect().HEADER_LEN_V1 + 2
        parser.have_prefix_error = False

    def close(self) -> None:
        self.sock.close()


def _bind(config: LinkConfig) -> socket.socket:
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    try:
        sock.bind(config.bind)
    except OSError as exc:
        sock.close()
        raise UavmError(f"{config.name} link: cannot bind UDP {config.bind[0]}:{config.bind[1]}: {exc.strerror}") from None
    sock.setblocking(False)
    return sock
