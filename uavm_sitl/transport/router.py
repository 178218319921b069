"""``uavm-sitl router``: a Zenoh router for vehicles spread over machines, with or without access control.

Vehicles connect with ``firmware-sim --zenoh-mode client --zenoh-connect ENDPOINT``,
subscribers (``uavm-gcs monitor --zenoh ENDPOINT``, ``uavm_sitl.transport.zenoh_client`` with
``mode="client"``) likewise; the router forwards each vehicle's ``uavm/<sysid>/**`` to
them. No ``zenohd`` is needed: eclipse-zenoh's Python package runs a router session.

With ``--zenoh-auth FILE`` (the vehicle's access file, :mod:`uavm_sitl.transport.zenoh_security`,
with its ``vehicle:`` credentials) the router accepts only the users the file names and
applies :func:`~uavm_sitl.transport.zenoh_security.router_config`'s access control list: only the
vehicle's user publishes under ``uavm/<sysid>/**`` for each ``--sysid`` (default every
system id 1..255), only the subscribers receive. ``--write-config DIR`` writes the same
configuration for ``zenohd`` (``router.json5`` and its ``dictionary``, mode 0600) and
exits instead of running.

Interface: :func:`router_settings` (pure: the configuration dict) -> :func:`run_router`
(blocks until SIGINT/SIGTERM) or :func:`write_config`.
"""

from __future__ import annotations

import json
import os
import signal
import threading
from collections.abc import Iterable, Iterator
from contextlib import contextmanager
from pathlib import Path
from types import FrameType
from typing import Any

from uavm_sitl.contracts.errors import UavmError
from uavm_sitl.transport.zenoh_limits import BLOCK_CLOSE_S, listener_entries, nested, queue_entries
from uavm_sitl.transport.zenoh_security import (
    VehicleAccess,
    dictionary_text,
    private_dictionary,
    router_config,
)

#: Every MAVLink system id a vehicle may have.
ALL_SYSIDS = range(1, 256)
DEFAULT_LISTEN = "tcp/0.0.0.0:7447"


def check_sysids(sysids: Iterable[int]) -> list[int]:
    """The system ids to guard, sorted and unique; UavmError outside 1..255."""
    chosen = sorted(set(sysids))
    bad = [s for s in chosen if not 1 <= s <= 255]
    if bad:
        raise UavmError(f"--sysid must be a MAVLink system id 1..255, got {bad[0]}")
    return chosen or list(ALL_SYSIDS)


def open_router_settings(listen: str) -> dict[str, Any]:
    """A router without access control: anyone who reaches ``listen`` publishes and subscribes."""
    return {
        "mode": "router",
        "listen": {"endpoints": [listen]},
        "connect": {"endpoints": []},
        "scouting": {"multicast": {"enabled": False}},
    }


def router_settings(listen: str, access: VehicleAccess | None, sysids: Iterable[int], dictionary_file: str) -> dict[str, Any]:
    """The router's configuration: open, or locked down for ``sysids`` by ``access`` (needs its ``vehicle:``).

    Either way with :mod:`~uavm_sitl.transport.zenoh_limits`: idle connections cannot keep
    subscribers out, forwarding a DROP sample to a slow subscriber never waits, and forwarding
    a BLOCK sample waits as long as the vehicle's own put may (:data:`BLOCK_CLOSE_S`).
    """
    if access is None:
        settings = open_router_settings(listen)
    else:
        settings = router_config(check_sysids(sysids), access, listen, dictionary_file)
    return nested(settings, {**listener_entries(), **queue_entries(BLOCK_CLOSE_S)})


def write_config(out: Path, listen: str, access: VehicleAccess, sysids: Iterable[int]) -> tuple[Path, Path]:
    """``out/router.json5`` and ``out/dictionary`` (0600) for ``zenohd -c out/router.json5``; their paths."""
    dictionary, config = out / "dictionary", out / "router.json5"
    settings = router_settings(listen, access, sysids, str(dictionary.resolve()))  # refused before anything is written
    try:
        out.mkdir(parents=True, exist_ok=True)
        fd = os.open(dictionary, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o600)
        with os.fdopen(fd, "w", encoding="utf-8") as f:
            f.write(dictionary_text(access.users))
        config.write_text(json.dumps(settings, indent=2) + "\n", encoding="utf-8")
    except OSError as exc:
        raise UavmError(f"--write-config {out}: cannot write it ({exc.strerror or exc})") from None
    return config, dictionary


@contextmanager
def _session(listen: str, access: VehicleAccess | None, sysids: Iterable[int]) -> Iterator[Any]:
    import zenoh

    with private_dictionary(() if access is None else access.users) as dictionary:  # read by zenoh while the session opens, removed after
        settings = router_settings(listen, access, sysids, dictionary)
        try:
            session = zenoh.open(zenoh.Config.from_json5(json.dumps(settings)))
        except Exception as exc:
            raise UavmError(f"cannot start a Zenoh router on {listen}: {str(exc).split(' at /', 1)[0]}") from None
    try:
        yield session
    finally:
        session.close()


def run_router(listen: str, access: VehicleAccess | None, sysids: Iterable[int], ready: Any = print) -> None:
    """Run the router until SIGINT or SIGTERM; ``ready`` gets the one readiness line once it listens.

    An access file without the vehicle's credentials is refused by :func:`router_config`.
    """
    stop = threading.Event()

    def request_stop(signum: int, frame: FrameType | None) -> None:
        stop.set()

    previous = {sig: signal.signal(sig, request_stop) for sig in (signal.SIGINT, signal.SIGTERM)}
    try:
        with _session(listen, access, sysids):
            ready(_readiness(listen, access, sysids))
            while not stop.wait(0.5):  # a signal sets the event; the timeout keeps the main thread responsive
                pass
    finally:
        for sig, handler in previous.items():
            signal.signal(sig, handler)


def _readiness(listen: str, access: VehicleAccess | None, sysids: Iterable[int]) -> str:
    """The one line printed once the router listens; names users, never passwords."""
    if access is None:
        return f"uavm-sitl router ready: zenoh listen {listen}; no access control"
    guarded = check_sysids(sysids)
    scope = "every system id" if guarded == list(ALL_SYSIDS) else "system ids " + ",".join(map(str, guarded))
    vehicle = access.vehicle.user if access.vehicle is not None else "?"
    return (f"uavm-sitl router ready: zenoh listen {listen}; access control for {scope}: "
            f"vehicle user {vehicle}, {len(access.subscribers)} subscribers")  # fmt: skip
