"""The Zenoh transport's limits for every session that listens or forwards: the vehicle's peer and ``uavm-sitl router``.

Zenoh 1.x's defaults suit a well-behaved network, not a hostile or careless peer
(measured on loopback, zenoh 1.10.2; ``tests/sitl/test_zenoh_limits.py``):

- **Listener.** A TCP connection that never starts the handshake holds one of
  ``transport/unicast/accept_pending`` slots (default 100) for
  ``accept_timeout`` (default 10 s); past the slots zenoh closes new
  connections at once, the legitimate ones too. 300 idle connections, re-opened
  as they were closed, kept every subscriber out. :func:`listener_entries`
  gives :data:`ACCEPT_PENDING` slots (more than such a flood holds; each is one
  file descriptor while it lasts) for :data:`ACCEPT_TIMEOUT_MS` (a loopback or
  LAN handshake, with user/password, takes milliseconds). A flood of more idle
  connections than slots still locks subscribers out: zenoh has no per-source
  limit, and on loopback every source is the same address.
- **Queue.** A put with congestion control DROP waits up to
  ``congestion_control/drop/wait_before_drop`` (default 1 ms) for room in a
  link's transmission queue before it is dropped, per congested link; a router
  waits so on its forwarding thread, holding back every subscriber behind the
  slow one. :func:`queue_entries` makes it 0: a DROP put never waits (nor
  do its fragments, whose waits are multiples of it).
  ``block/wait_before_close`` is how long a BLOCK put may wait before zenoh
  closes the link to the subscriber that holds it (zenoh's default 5 s); a
  router forwarding a BLOCK put waits so too, on its forwarding thread.
  :data:`BLOCK_CLOSE_S` raises it on the vehicle and on ``uavm-sitl router``
  alike: with zenoh's default, a subscriber behind the router that stalled
  7 s lost the rest of a burst in 2 runs of 6 (the router: "Unable to push
  non droppable network message ... Closing transport!"); with 60 s, none
  of 5 lost a sample.

Interface: :func:`listener_entries`, :func:`queue_entries` (config path -> value, for
:func:`uavm_sitl.transport.zenoh_security.apply`), :func:`nested` (the same into a
whole configuration dict, zenohd's JSON5).
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

__all__ = ["ACCEPT_PENDING", "ACCEPT_TIMEOUT_MS", "BLOCK_CLOSE_S", "listener_entries", "nested", "queue_entries"]

#: Connections a listener holds in zenoh's handshake at once (zenoh's default 100).
ACCEPT_PENDING = 1000
#: How long one connection may take to complete zenoh's handshake, ms (zenoh's default 10000).
ACCEPT_TIMEOUT_MS = 3000
#: How long a DROP put waits for room before it is dropped, us (zenoh's default 1000).
WAIT_BEFORE_DROP_US = 0
#: How long one BLOCK put (the vehicle's, or a router's forwarding of one) may wait for a subscriber that does
#: not keep up before zenoh closes the link to it, s of wall time (zenoh's default 5 s).
BLOCK_CLOSE_S = 60.0


def listener_entries() -> dict[str, Any]:
    """The listener's handshake limits (config path -> value)."""
    return {
        "transport/unicast/accept_pending": ACCEPT_PENDING,
        "transport/unicast/accept_timeout": ACCEPT_TIMEOUT_MS,
    }


def queue_entries(block_close_s: float | None = None) -> dict[str, Any]:
    """A DROP put never waits; a BLOCK put waits ``block_close_s`` (None: zenoh's 5 s) before the link is closed."""
    entries: dict[str, Any] = {"transport/link/tx/queue/congestion_control/drop/wait_before_drop": WAIT_BEFORE_DROP_US}
    if block_close_s is not None:
        entries["transport/link/tx/queue/congestion_control/block/wait_before_close"] = round(block_close_s * 1e6)
    return entries


def nested(settings: dict[str, Any], entries: Mapping[str, Any]) -> dict[str, Any]:
    """``settings`` with each path of ``entries`` set (the dicts on the way created or extended); returns ``settings``."""
    for path, value in entries.items():
        *parents, leaf = path.split("/")
        node = settings
        for name in parents:
            node = node.setdefault(name, {})
        node[leaf] = value
    return settings
