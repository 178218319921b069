"""The queue between the link threads and the writing thread, with the Zenoh part bounded.

Interface
---------
- :class:`Inbox` ``(limit=INBOX_LIMIT, wake_items=WAKE_ITEMS)`` -- ``put(item)`` (never waits),
  ``put_zenoh(item)`` (waits while ``limit`` items are queued), ``take(max_items)``,
  ``wait(timeout_s)``, ``close()``, ``len()``; ``producers_waiting``.
- Items are tuples whose first field is their kind: ``(_MAV, wall_ns, msg)``,
  ``(_ZENOH, wall_ns, generation, sysid, sample)``, ``(_NOTE, text, is_warning)``.
"""

from __future__ import annotations

import collections
import threading
from typing import Any

#: Items waiting to be written before the Zenoh subscriber holds the vehicle back (``--zenoh-delivery block``;
#: with the default ``drop`` the vehicle drops what the recorder has no room for, counted as dropped):
#: ~1 MiB of samples, 0.2 s of wall time at --speed max (see :class:`Inbox`).
INBOX_LIMIT = 2_000
#: An idle writer is woken once this many items are queued (or after its POLL_S, gcs.record.recorder).
WAKE_ITEMS = 64

_MAV, _ZENOH, _NOTE = 0, 1, 2  # kinds of inbox items


class Inbox:
    """What the link threads hand to the writing thread, in arrival order, with the Zenoh part bounded.

    The writer falls behind now and then (another process takes the CPU, a full
    garbage collection, a chunk compressed): whatever waits here then is memory
    that CPython keeps for the rest of the run (its small-object arenas are
    freed only when empty; a sample's item is ~540 bytes, and one backlog of
    10,500 items in the one-hour soak left the arenas 2 MiB larger for good), so
    the largest backlog yet sets the recorder's size. Hence a Zenoh callback waits
    (:meth:`put_zenoh`) while ``limit`` items are queued: at most
    :data:`~uavm_sitl.transport.zenoh_client.CHANNEL_PUTS` puts per key pile up
    upstream meanwhile (zenoh-python's own callback threads would queue 256, 1.3 MiB
    a key), and the vehicle's reliable BLOCK publishers then wait for the recorder,
    which slows the simulation instead of losing samples. Hence too :meth:`close`
    before the subscription is closed: closing waits for a callback held back here.
    MAVLink arrives over UDP and cannot be held back (the socket would drop it), so
    :meth:`put` never waits; it is a small share of the items (~1 in 10 at
    ``--speed max``).

    The writer takes batches (:meth:`take`) and, when there is nothing, waits
    (:meth:`wait`) until ``wake_items`` are queued or ``timeout_s`` passed:
    at 1 kHz of single-sample puts, waking the writer per item would cost more
    than writing the items. After :meth:`close` nothing waits any more.
    """

    def __init__(self, limit: int = INBOX_LIMIT, wake_items: int = WAKE_ITEMS) -> None:
        if not 1 <= wake_items <= limit:
            raise ValueError(f"need 1 <= wake_items <= limit, got {wake_items} and {limit}")
        self.limit, self.wake_items = limit, wake_items
        self._items: collections.deque[tuple[Any, ...]] = collections.deque()
        self._lock = threading.Lock()
        self._not_full = threading.Condition(self._lock)  # a Zenoh callback waits on it
        self._ready = threading.Condition(self._lock)  # the writer waits on it
        self._writer_waiting = False
        self.producers_waiting = 0  # Zenoh callbacks held back right now
        self.closed = False

    def __len__(self) -> int:
        return len(self._items)

    def put(self, item: tuple[Any, ...]) -> None:
        """Queue ``item`` now (MAVLink, notes): never waits."""
        with self._lock:
            self._append(item)

    def put_zenoh(self, item: tuple[Any, ...]) -> None:
        """Queue ``item`` once fewer than ``limit`` are queued (or the inbox is closed)."""
        with self._lock:
            while len(self._items) >= self.limit and not self.closed:
                self.producers_waiting += 1
                try:
                    self._not_full.wait()
                finally:
                    self.producers_waiting -= 1
            self._append(item)

    def _append(self, item: tuple[Any, ...]) -> None:  # with the lock held
        self._items.append(item)
        if self._writer_waiting and len(self._items) >= self.wake_items:
            self._ready.notify()

    def take(self, max_items: int) -> list[tuple[Any, ...]]:
        """Up to ``max_items`` of the oldest items (none: an empty list), making room for waiting callbacks."""
        with self._lock:
            pop = self._items.popleft
            batch = [pop() for _ in range(min(max_items, len(self._items)))]
            if batch and self.producers_waiting:
                self._not_full.notify_all()
        return batch

    def wait(self, timeout_s: float) -> None:
        """Return once ``wake_items`` are queued, the inbox is closed, or after ``timeout_s`` (wall s)."""
        with self._lock:
            if len(self._items) >= self.wake_items or self.closed:
                return
            self._writer_waiting = True
            try:
                self._ready.wait(timeout_s)
            finally:
                self._writer_waiting = False

    def close(self) -> None:
        """From now on nothing waits: held-back callbacks queue their items, and so does every later put."""
        with self._lock:
            self.closed = True
            self._not_full.notify_all()
            self._ready.notify_all()
