"""Where the ground client finds a vehicle: connection URLs for MAVSDK and pymavlink, and its Zenoh endpoint.

One URL syntax on the command line (``--connect``), MAVSDK's: ``udpin://HOST:PORT``
(listen; the vehicle sends there), ``udpout://HOST:PORT`` (send to a vehicle's
port), ``tcpout://HOST:PORT``, ``serial:///dev/ttyUSB0:57600``. The default is the
API link of instance 0 as PX4 lays it out: ``udpin://0.0.0.0:14540``.
:func:`pymavlink_url` turns one into pymavlink's ``udpin:HOST:PORT`` form.

With ``--signing-key`` a local relay stands between the client and the vehicle
(:mod:`gcs.signing_relay`): :func:`relayed` routes a ``--connect`` URL through it for
the duration of a command, :func:`parse_connect` then returns an :class:`Endpoint`
whose :attr:`~Endpoint.via` is the relay's client side. Messages name the user's URL
(:attr:`Endpoint.mavsdk_url`); clients connect to :attr:`Endpoint.mavsdk_connect_url`
(MAVSDK) or :attr:`Endpoint.pymavlink_url` (pymavlink), which lead to the relay.

Zenoh: a vehicle of system id S listens on ``tcp/127.0.0.1:7447+(S-1)`` unless it
was started otherwise (:func:`uavm_sitl.transport.ports.zenoh_endpoint`); ``--zenoh
ENDPOINT`` overrides it.
"""

from __future__ import annotations

import contextlib
import re
from collections.abc import Iterator
from dataclasses import dataclass
from typing import Any

from uavm_sitl.contracts.errors import UavmError
from uavm_sitl.contracts.protocol.enums import MavAutopilot, MavType
from uavm_sitl.transport.ports import zenoh_endpoint

DEFAULT_CONNECT = "udpin://0.0.0.0:14540"
_URL = re.compile(r"^(udpin|udpout|tcpout|tcpin)://([^:/\s]*):(\d{1,5})$")
_SERIAL = re.compile(r"^serial://(/[^:\s]+)(?::(\d+))?$")
_PYMAVLINK_SCHEMES = {"udpin": "udpin", "udpout": "udpout", "tcpout": "tcp", "tcpin": "tcpin"}


@dataclass(frozen=True)
class Endpoint:
    """A parsed ``--connect`` URL."""

    scheme: str  # udpin, udpout, tcpout, tcpin, serial
    host: str  # or the device path for serial
    port: int  # or the baud rate for serial (0: the device's default)
    via: Endpoint | None = None  # the signing relay's client side, while one stands in between

    @property
    def sends_first(self) -> bool:
        """``udpout://`` and ``tcpout://``: the vehicle learns where to answer only from what this client sends."""
        return self.scheme in ("udpout", "tcpout")

    @property
    def mavsdk_url(self) -> str:
        """The URL as the user gave it (MAVSDK syntax), for messages."""
        if self.scheme == "serial":
            return f"serial://{self.host}:{self.port}" if self.port else f"serial://{self.host}"
        return f"{self.scheme}://{self.host}:{self.port}"

    @property
    def mavsdk_connect_url(self) -> str:
        """Where MAVSDK connects: the relay's client side if there is one, else :attr:`mavsdk_url`."""
        return (self.via or self).mavsdk_url

    @property
    def pymavlink_url(self) -> str:
        """Where pymavlink connects (its syntax): the relay's client side if there is one."""
        target = self.via or self
        if target.scheme == "serial":
            return target.host
        return f"{_PYMAVLINK_SCHEMES[target.scheme]}:{target.host}:{target.port}"


#: --connect endpoints routed through a signing relay: (scheme, host, port) -> the relay's client side.
_RELAYS: dict[tuple[str, str, int], Endpoint] = {}


@contextlib.contextmanager
def relayed(url: str, via: Endpoint) -> Iterator[None]:
    """While inside, :func:`parse_connect` of ``url`` (the same endpoint) leads to ``via``."""
    endpoint = parse_connect(url)
    key = (endpoint.scheme, endpoint.host, endpoint.port)
    _RELAYS[key] = via
    try:
        yield
    finally:
        _RELAYS.pop(key, None)


def parse_connect(url: str) -> Endpoint:
    """The endpoint of ``url``; UavmError naming the accepted forms."""
    match = _URL.match(url.strip())
    if match:
        scheme, host, port = match.group(1), match.group(2) or "0.0.0.0", int(match.group(3))
        if not 1 <= port <= 65535:
            raise UavmError(f"--connect {url!r}: port must be 1..65535")
        return Endpoint(scheme, host, port, _RELAYS.get((scheme, host, port)))
    serial = _SERIAL.match(url.strip())
    if serial:
        return Endpoint("serial", serial.group(1), int(serial.group(2) or 0))
    raise UavmError(
        f"--connect {url!r} is not a connection URL: use udpin://HOST:PORT, udpout://HOST:PORT, tcpout://HOST:PORT"
        " or serial:///dev/DEVICE:BAUD (default udpin://0.0.0.0:14540)"
    )


def pymavlink_url(url: str) -> str:
    """``url`` (MAVSDK syntax) in pymavlink's syntax."""
    return parse_connect(url).pymavlink_url


def vehicle_zenoh_endpoint(system_id: int, override: str | None = None) -> str:
    """The Zenoh endpoint of the vehicle with ``system_id``: ``override`` or the per-instance default."""
    if override:
        return override
    if not 1 <= system_id <= 255:
        raise UavmError(f"system id {system_id} out of range 1..255")
    return zenoh_endpoint(system_id - 1)


#: Wall seconds between two keepalive heartbeats of a passive client on a link it opens (udpout://, tcpout://).
KEEPALIVE_S = 1.0


def send_keepalive(conn: Any) -> None:
    """One HEARTBEAT of type GENERIC on a pymavlink connection, so the vehicle learns where to answer.

    Never type GCS: a GCS heartbeat would arm the vehicle's GCS-link-loss failsafe for when a
    passive client (monitor, recorder) quits. OSError (the vehicle not there yet) is the caller's.
    """
    conn.mav.heartbeat_send(MavType.GENERIC, MavAutopilot.INVALID, 0, 0, 0)
