"""The recorder's Zenoh side: the subscription to one vehicle, on its own thread.

Interface
---------
- :class:`ZenohFeed` ``(inbox, credentials=None)`` -- ``subscribe(endpoint, sysid) -> generation``
  ((re)subscribes off the writing thread, retried every ZENOH_RETRY_S until it works),
  ``close()``. Samples go to the inbox as ``_ZENOH`` items tagged with the generation.
"""

from __future__ import annotations

import threading
import time
from typing import Any

from gcs.record.inbox import _NOTE, _ZENOH, Inbox
from uavm_sitl.contracts.errors import UavmError

ZENOH_RETRY_S = 2.0


class ZenohFeed:
    """The Zenoh subscription to one vehicle, (re)opened off the writing thread, retried until it works.

    Samples go to the inbox tagged with the subscription's generation, so the
    writer can tell a renewed subscription's samples from the old ones.
    """

    def __init__(self, inbox: Inbox, credentials: Any = None) -> None:
        self.inbox = inbox
        self._credentials = credentials  # --zenoh-auth, or None
        self.generation = 0
        self._lock = threading.Lock()
        self._subscription: Any = None
        self._wanted: tuple[str, int, int] | None = None  # (endpoint, sysid, generation)
        self._wake = threading.Event()
        self._closed = False
        self._thread = threading.Thread(target=self._run, name="uavm-record-zenoh", daemon=True)
        self._thread.start()

    def subscribe(self, endpoint: str, sysid: int) -> int:
        """(Re)subscribe to vehicle ``sysid`` at ``endpoint``; returns the new generation."""
        with self._lock:
            self.generation += 1
            self._wanted = (endpoint, sysid, self.generation)
        self._wake.set()
        return self.generation

    def _run(self) -> None:
        from uavm_sitl.transport.zenoh_client import subscribe

        warned: set[int] = set()
        while True:
            self._wake.wait(ZENOH_RETRY_S)
            self._wake.clear()
            with self._lock:
                if self._closed:
                    return
                wanted = self._wanted
            if wanted is None:
                continue
            endpoint, sysid, generation = wanted
            self._close_subscription()

            def on_sample(sample: Any, _g: int = generation, _s: int = sysid, _put: Any = self.inbox.put_zenoh) -> None:
                _put((_ZENOH, time.time_ns(), _g, _s, sample))

            def on_error(key: str, exc: Exception) -> None:
                self.inbox.put((_NOTE, f"zenoh: undecodable payload on {key}: {exc}", True))

            try:
                subscription = subscribe(endpoint, sysid, on_sample, on_error=on_error, credentials=self._credentials)
            except UavmError as exc:
                if generation not in warned:
                    warned.add(generation)
                    self.inbox.put((_NOTE, f"{exc}; recording MAVLink only, retrying every {ZENOH_RETRY_S:g} s", True))
                continue  # the wait above retries
            with self._lock:
                superseded = self._closed or self._wanted != wanted  # closed or superseded meanwhile
                if not superseded:
                    self._subscription, self._wanted = subscription, None
            if superseded:  # closed outside the lock: closing waits for a held-back callback, the writer for the lock
                subscription.close()
                continue
            self.inbox.put((_NOTE, f"zenoh: subscribed to uavm/{sysid}/** at {endpoint}", False))

    def _close_subscription(self) -> None:
        with self._lock:
            subscription, self._subscription = self._subscription, None
        if subscription is not None:
            subscription.close()

    def close(self) -> None:
        with self._lock:
            self._closed = True
        self._wake.set()
        self._thread.join(timeout=10.0)
        self._close_subscription()
