"""Sliding windows over simulation time: the rate of a stream, and step counts of the last second.

Interface
---------
- :class:`RateWindow` ``(window_s)`` -- ``add(t, n=1)``, ``rate(now) -> Hz | None`` (samples per
  second of simulation time; a stream silent for STALE_INTERVALS of its intervals decays),
  ``count`` (all samples ever), ``first_t``.
- :class:`StepWindow` ``(window_s)`` -- ``add(t, steps, count_a, count_b, peak)``, ``prune(now)``,
  ``steps`` / ``count_a`` / ``count_b`` and ``peak()`` over the window.
"""

from __future__ import annotations

from collections import deque
from typing import Final

STALE_INTERVALS: Final = 2.5  # a stream silent for this many of its intervals is shown decaying


class RateWindow:
    """Arrivals of a stream, ``(t, n)`` with ``n`` samples at simulation time ``t``, over a sliding window."""

    __slots__ = ("_entries", "_sum", "count", "first_t", "window_s")

    def __init__(self, window_s: float) -> None:
        self.window_s = window_s
        self._entries: deque[tuple[float, int]] = deque()
        self._sum = 0
        self.count = 0  # all samples ever added
        self.first_t: float | None = None

    def add(self, t: float, n: int = 1) -> None:
        if self.first_t is None:
            self.first_t = t
        self._entries.append((t, n))
        self._sum += n
        self.count += n

    def _prune(self, now: float) -> None:
        """Drop what lies before the window, but keep the last arrival before it as the anchor of the span."""
        entries, start = self._entries, now - self.window_s
        while len(entries) > 1 and entries[1][0] <= start:
            self._sum -= entries.popleft()[1]

    def rate(self, now: float) -> float | None:
        """Samples per second of simulation time at ``now``; None until two arrivals are known.

        The samples after the anchor (the last arrival before the window, or the
        first ever) over the time from it to the latest arrival: exact for a
        periodic stream whatever the phase of ``now``, even with a single period
        in the window (counting in a fixed window would give 0.5 or 1.5 Hz for a
        1 Hz stream whose stamps jitter at the window's edge). A stream silent
        for longer than STALE_INTERVALS of its own intervals decays as
        samples / (now - anchor), and shows 0 once nothing is left in the window.
        """
        if self.first_t is None:
            return None
        self._prune(now)
        entries = self._entries
        (t0, n0), (t1, _) = entries[0], entries[-1]
        if t1 <= now - self.window_s:
            return 0.0
        if len(entries) < 2 or t1 <= t0:
            return None
        arrivals = self._sum - n0
        if now - t1 > STALE_INTERVALS * (t1 - t0) / arrivals:
            return arrivals / (now - t0)
        return arrivals / (t1 - t0)


class StepWindow:
    """Batches of the last ``window_s`` of simulation time: steps, two counts of steps, the peak of a value."""

    def __init__(self, window_s: float) -> None:
        self.window_s = window_s
        self._entries: deque[tuple[float, int, int, int, float]] = deque()
        self.steps = self.count_a = self.count_b = 0

    def add(self, t: float, steps: int, count_a: int = 0, count_b: int = 0, peak: float = 0.0) -> None:
        self._entries.append((t, steps, count_a, count_b, peak))
        self.steps += steps
        self.count_a += count_a
        self.count_b += count_b

    def prune(self, now: float) -> None:
        """Drop the batches at or before ``now - window_s``."""
        start = now - self.window_s
        while self._entries and self._entries[0][0] <= start:
            _, n, a, b, _ = self._entries.popleft()
            self.steps -= n
            self.count_a -= a
            self.count_b -= b

    def peak(self) -> float:
        return max((e[4] for e in self._entries), default=0.0)
