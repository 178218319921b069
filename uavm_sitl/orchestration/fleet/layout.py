"""Where each vehicle of a fleet listens and sends: PX4's multi-instance layout, as a table.

Vehicle ``i`` of a fleet whose first instance is ``B`` is PX4 instance ``N = B + i``
(:mod:`uavm_sitl.transport.ports`): system id N+1, its GCS link bound to UDP 18570+N and
sending to the fleet's one GCS port (default 14550, where one ground station sees
every vehicle, as with PX4), its API link bound to 14580+N and sending to 14540+N
(where MAVSDK listens for that vehicle), and its Zenoh peer listening on TCP
7447+N of loopback; behind the fleet's router instead, every vehicle is a client of
the router and a subscriber there sees them all.

Interface: :func:`fleet_layout` (pure: the slots of ``count`` vehicles), :func:`check_layout`
(UavmError for a fleet that does not fit), :func:`render_table` (the table ``uavm-sitl fleet``
prints), :func:`free_base_instance` (a first instance whose ports are all free now, for tests).
"""

from __future__ import annotations

import os
import random
import time
from dataclasses import dataclass

from uavm_sitl.contracts.errors import UavmError
from uavm_sitl.transport import ports

#: Largest instance number a vehicle may have (system id = instance + 1 <= 255), as firmware-sim's --instance.
MAX_INSTANCE = 254
#: Where every vehicle's GCS link sends by default (PX4: QGroundControl listens on 14550 for all instances).
DEFAULT_GCS_PORT = 14550


@dataclass(frozen=True)
class Slot:
    """One vehicle of the fleet: its instance and every port and endpoint it uses."""

    instance: int
    gcs_port: int  # where its GCS link sends (shared by the fleet)
    router: str | None  # the fleet's Zenoh router, or None: the vehicle's own peer endpoint

    @property
    def system_id(self) -> int:
        return self.instance + 1

    @property
    def gcs_local(self) -> int:
        return ports.GCS_LOCAL_BASE + self.instance

    @property
    def api_local(self) -> int:
        return ports.API_LOCAL_BASE + self.instance

    @property
    def api_remote(self) -> int:
        return ports.API_REMOTE_BASE + self.instance

    @property
    def zenoh(self) -> str:
        """Where a subscriber reaches this vehicle's ``uavm/<sysid>/**``: the router, or its own peer."""
        return self.router if self.router is not None else ports.zenoh_endpoint(self.instance)

    def vehicle_args(self) -> list[str]:
        """The ``firmware-sim`` options that put the vehicle on this slot."""
        args = ["--instance", str(self.instance), "--gcs-port", str(self.gcs_port)]
        if self.router is not None:
            return [*args, "--zenoh-mode", "client", "--zenoh-connect", self.router]
        return [*args, "--zenoh-listen", self.zenoh]

    def row(self) -> dict[str, object]:
        """The slot as the table's columns (also the JSON of ``uavm-sitl fleet --json``)."""
        return {"sysid": self.system_id, "instance": self.instance, "mavsdk": f"udpin://0.0.0.0:{self.api_remote}",
                "api_local": self.api_local, "gcs_local": self.gcs_local, "gcs_port": self.gcs_port,
                "zenoh": self.zenoh}  # fmt: skip


def fleet_layout(count: int, base_instance: int = 0, gcs_port: int = DEFAULT_GCS_PORT, router: str | None = None) -> list[Slot]:
    """The slots of ``count`` vehicles from instance ``base_instance`` on (checked by :func:`check_layout`)."""
    check_layout(count, base_instance, gcs_port)
    return [Slot(base_instance + i, gcs_port, router) for i in range(count)]


def check_layout(count: int, base_instance: int, gcs_port: int) -> None:
    """UavmError when the fleet does not fit the system ids or its GCS port collides with a vehicle's own port."""
    if count < 1:
        raise UavmError(f"a fleet needs at least 1 vehicle, got {count}")
    if base_instance < 0 or base_instance + count - 1 > MAX_INSTANCE:
        raise UavmError(f"instances {base_instance}..{base_instance + count - 1} do not fit 0..{MAX_INSTANCE} "
                        f"(system id = instance + 1 <= 255)")  # fmt: skip
    if not 1 <= gcs_port <= 65535:
        raise UavmError(f"--gcs-port must be a UDP port 1..65535, got {gcs_port}")
    instances = range(base_instance, base_instance + count)
    taken = {p for n in instances for p in (ports.GCS_LOCAL_BASE + n, ports.API_LOCAL_BASE + n, ports.API_REMOTE_BASE + n)}
    if gcs_port in taken:
        raise UavmError(f"--gcs-port {gcs_port} is one of the fleet's own link ports; choose another")


def render_table(slots: list[Slot]) -> str:
    """The fleet's endpoints, one vehicle a row: what to connect where."""
    header = ("sysid", "instance", "MAVSDK (API link)", "API local", "GCS local", "GCS sends to", "Zenoh")
    rows = [(str(s.system_id), str(s.instance), f"udpin://0.0.0.0:{s.api_remote}", f"udp {s.api_local}",
             f"udp {s.gcs_local}", f"udp {s.gcs_port}", s.zenoh) for s in slots]  # fmt: skip
    widths = [max(len(r[c]) for r in (header, *rows)) for c in range(len(header))]
    lines = ["  ".join(cell.ljust(w) for cell, w in zip(r, widths, strict=True)).rstrip() for r in (header, *rows)]
    return "\n".join(lines)


def free_base_instance(count: int, low: int = 20, high: int = 240) -> int:
    """A first instance whose ``count`` vehicles' UDP ports and Zenoh TCP ports are all free now.

    As :func:`uavm_sitl.transport.ports.free_layout`: another process can still take a port
    before a vehicle binds it, which that vehicle then reports as a clear startup error.
    """
    rng = random.Random(os.getpid() ^ time.monotonic_ns())
    for _ in range(200):
        base = rng.randint(low, high - count + 1)
        slots = [Slot(base + i, DEFAULT_GCS_PORT, None) for i in range(count)]
        udp = [p for s in slots for p in (s.gcs_local, s.api_local, s.api_remote)]
        tcp = [ports.ZENOH_BASE_PORT + s.instance for s in slots]
        if all(ports.udp_port_free(p) for p in udp) and all(ports.tcp_port_free(p) for p in tcp):
            return base
    raise UavmError(f"no {count} consecutive instances with free ports found")
