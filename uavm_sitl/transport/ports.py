"""Free loopback ports for a ``firmware-sim`` instance (tests, benchmarks, ``uavm-sitl`` orchestration).

An instance N uses PX4's layout: it listens on UDP 18570+N (GCS link) and
14580+N (API link) and sends to a GCS port and to 14540+N (or ``--api-port``); its
Zenoh peer listens on TCP 7447+N of loopback (:func:`zenoh_endpoint`), so a
ground client that knows the system id knows where to subscribe.
:func:`free_layout` finds an instance number and a GCS port whose UDP ports are
all free now; another process can still take one before the vehicle binds it,
which the vehicle then reports as a clear startup error.
"""

from __future__ import annotations

import os
import random
import socket
import time
from dataclasses import dataclass

GCS_LOCAL_BASE, API_LOCAL_BASE, API_REMOTE_BASE = 18570, 14580, 14540
ZENOH_BASE_PORT = 7447  # Zenoh's own default port, for instance 0


def zenoh_endpoint(instance: int, host: str = "127.0.0.1") -> str:
    """The default Zenoh listen endpoint of instance ``instance`` (system id ``instance + 1``)."""
    return f"tcp/{host}:{ZENOH_BASE_PORT + instance}"


@dataclass(frozen=True)
class Layout:
    """An instance number and the ports its links use."""

    instance: int
    gcs_port: int  # where the vehicle sends its GCS link (a ground tool listens here)

    @property
    def system_id(self) -> int:
        return self.instance + 1

    @property
    def gcs_local(self) -> int:
        return GCS_LOCAL_BASE + self.instance

    @property
    def api_local(self) -> int:
        return API_LOCAL_BASE + self.instance

    @property
    def api_remote(self) -> int:
        return API_REMOTE_BASE + self.instance

    @property
    def zenoh_endpoint(self) -> str:
        return zenoh_endpoint(self.instance)

    def args(self) -> list[str]:
        """The ``firmware-sim`` options for this layout."""
        return ["--instance", str(self.instance), "--gcs-port", str(self.gcs_port)]


def udp_port_free(port: int) -> bool:
    return _can_bind(socket.SOCK_DGRAM, "0.0.0.0", port)


def tcp_port_free(port: int) -> bool:
    return _can_bind(socket.SOCK_STREAM, "127.0.0.1", port)


def _can_bind(kind: socket.SocketKind, host: str, port: int) -> bool:
    with socket.socket(socket.AF_INET, kind) as s:
        try:
            s.bind((host, port))
        except OSError:
            return False
    return True


def free_layout(low: int = 20, high: int = 250) -> Layout:
    """A layout (instance in [low, high]) whose four UDP ports and Zenoh TCP port are free; RuntimeError if none."""
    rng = random.Random(os.getpid() ^ time.monotonic_ns())
    for _ in range(200):
        layout = Layout(rng.randint(low, high), rng.randint(30000, 60000))
        ports = (layout.gcs_local, layout.api_local, layout.api_remote, layout.gcs_port)
        zenoh_free = tcp_port_free(ZENOH_BASE_PORT + layout.instance)
        if len(set(ports)) == 4 and zenoh_free and all(udp_port_free(p) for p in ports):
            return layout
    raise RuntimeError("no free UDP port layout found")
