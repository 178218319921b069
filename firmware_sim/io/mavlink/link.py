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
the control loop. :class:`InputPoller` asks all of a vehicle's links at once
with one ``poll(2)`` per control step, so idle links cost one system call in
all. Every datagram is parsed on its own (the parser is reset in between), so a
truncated frame cannot swallow the start of the next datagram;
frames with a bad CRC, garbage bytes, unknown messages and messages addressed
to another system or component are dropped; so is unsigned or badly signed input
on a link that requires signing (:mod:`uavm_sitl.contracts.protocol.signing`). The
vehicle's links share one stream table (:meth:`MavlinkLink.enable_signing`), so a
signed frame taken on one link is refused as a replay on any other.
"""

from __future__ import annotations

import logging
import select
import socket
from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from typing import Any

from uavm_sitl.contracts.errors import UavmError
from uavm_sitl.contracts.protocol.dialect import load_dialect
from uavm_sitl.contracts.protocol.signing import SignatureCheck, is_signed, signing_timestamp

#: Datagrams read per link per control step (1 ms of simulation time).
MAX_DATAGRAMS_PER_POLL = 8
#: Largest datagram read; a MAVLink 2 frame is at most 280 bytes, several fit one datagram.
MAX_DATAGRAM_BYTES = 65535

Address = tuple[str, int]
_V2_MARKER = 0xFD
_V2_MIN_FRAME = 12  # a MAVLink 2 header (10 bytes) and the checksum (2)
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
        dialect = self._dialect = load_dialect()
        #: encoder: ``link.mav.send(msg)`` or ``link.mav.<name>_send(...)``
        self.mav: Any = dialect.MAVLink(_DatagramWriter(self), srcSystem=system_id, srcComponent=component_id)
        self._parser: Any = dialect.MAVLink(None, srcSystem=system_id, srcComponent=component_id)
        self._parser.robust_parsing = True
        self.dropped_frames = 0  # frames with bad CRC / garbage, for diagnostics
        self.signature: SignatureCheck | None = None  # the stream table, set with signing
        self.require_signed = False  # only signed, fresh input is accepted

    def enable_signing(self, key: bytes, link_id: int, require: bool, check: SignatureCheck | None = None) -> None:
        """Sign every frame sent (MAVLink 2 signing, ``link_id``); if ``require``, accept only signed, fresh input.

        ``check`` is the stream table (default: a new one); a vehicle gives all its links the
        same, as PX4 shares its signing streams. A link that does not require signing accepts
        anything, but a genuine signed frame it takes still advances the table.
        """
        signing = self.mav.signing
        signing.secret_key, signing.link_id, signing.sign_outgoing = key, link_id, True
        self.signature = SignatureCheck(key) if check is None else check
        signing.timestamp = max(signing_timestamp(), self.signature.newest)  # the larger of the clock and the stored
        self.require_signed = require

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

    def send_packed_elsewhere(self, msg: Any) -> None:
        """Send ``msg``, just packed and sent by another link of this vehicle, as :meth:`mav.send <send>` would.

        An unsigned MAVLink 2 frame of the same system and component differs between
        links only in its sequence byte and the checksum over it, so those two are redone
        on the other link's bytes instead of packing again (pymavlink's pack costs several
        microseconds a message). Anything else (a signed frame, MAVLink 1, another
        source, an encoder with a send callback) is packed in full by ``self.mav``.
        """
        frame = msg.get_msgbuf()
        mav = self.mav
        if (
            len(frame) < _V2_MIN_FRAME or frame[0] != _V2_MARKER or frame[2] != 0  # frame[2]: incompat flags
            or frame[5] != mav.srcSystem or frame[6] != mav.srcComponent
            or mav.signing.sign_outgoing or mav.send_callback is not None
        ):  # fmt: skip
            mav.send(msg)
            return
        out = bytearray(frame)
        out[4] = mav.seq
        crc = self._dialect.x25crc(out[1:-2])  # header after the marker, and the payload
        crc.accumulate(bytes((msg.crc_extra,)))
        out[-2:] = crc.crc.to_bytes(2, "little")
        data = bytes(out)
        self.send_bytes(data)
        mav.seq = (mav.seq + 1) % 256  # MAVLink.send's bookkeeping
        mav.total_packets_sent += 1
        mav.total_bytes_sent += len(data)

    def poll(self, max_datagrams: int = MAX_DATAGRAMS_PER_POLL) -> list[Any]:
        """Read at most ``max_datagrams`` waiting datagrams; return their valid messages addressed to us."""
        self.advance_signing_clock()
        messages: list[Any] = []
        for _ in range(max_datagrams):
            try:
                data, address = self.sock.recvfrom(MAX_DATAGRAM_BYTES)
            except (BlockingIOError, InterruptedError):
                break
            except OSError:  # e.g. ECONNREFUSED reported for an earlier send
                continue
            decoded = self.decode_frames(data)
            check = self.signature
            if check is not None and self.require_signed:  # unsigned, forged, replayed or stale frames are dropped here
                decoded = [m for m in decoded if check.accept(bytes(m.get_msgbuf()))]
            elif check is not None:
                for m in decoded:
                    if is_signed(frame := m.get_msgbuf()):
                        check.observe(bytes(frame))
            if decoded:  # only a peer that talks to this vehicle becomes the remote
                self.remote = (address[0], address[1])
                messages.extend(decoded)
        return messages

    def advance_signing_clock(self) -> None:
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


class InputPoller:
    """The waiting input of several links, found with one ``poll(2)`` per control step.

    Asking each link in turn costs a ``recvfrom`` per link per step that fails with
    EAGAIN (a Python exception) when nothing came, which is nearly always. One poll
    with a zero timeout tells which sockets hold a datagram or a pending error (an
    earlier ICMP port unreachable, which :meth:`MavlinkLink.poll` consumes as it always
    has), and only those are read. A datagram already waiting when the step starts is
    therefore read in that same step, as before: the step an input is handled in does
    not change.
    """

    def __init__(self, links: Sequence[MavlinkLink]) -> None:
        self._links = tuple(links)
        self._fds = tuple(link.sock.fileno() for link in self._links)
        self._poll = select.poll()
        for fd in self._fds:
            self._poll.register(fd, select.POLLIN)

    def poll(self) -> Iterator[tuple[MavlinkLink, list[Any]]]:
        """(link, its messages as :meth:`MavlinkLink.poll` returns them) for each link with input, in link order.

        Lazy: a link is read only when the caller has handled the links before it, as
        when each link was polled in turn. Every link's signing clock advances, read or not.
        """
        events = self._poll.poll(0)
        if not events:  # the usual step
            for link in self._links:
                link.advance_signing_clock()
            return iter(())
        return self._read({fd for fd, _ in events})

    def _read(self, ready: set[int]) -> Iterator[tuple[MavlinkLink, list[Any]]]:
        for link, fd in zip(self._links, self._fds, strict=False):
            if fd in ready:
                yield link, link.poll()
            else:
                link.advance_signing_clock()


def _bind(config: LinkConfig) -> socket.socket:
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    try:
        sock.bind(config.bind)
    except OSError as exc:
        sock.close()
        raise UavmError(f"{config.name} link: cannot bind UDP {config.bind[0]}:{config.bind[1]}: {exc.strerror}") from None
    sock.setblocking(False)
    return sock
