"""Stream rates in simulation time against the configured rates, overall and per window.

Interface: :class:`RateTracker` (``.feed(t_s)``), :func:`rate_result` -> :class:`RateResult`,
:func:`expected_rates` (the vehicle's default intervals overridden by the requests). No I/O, no clock.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

from uavm_sitl.orchestration.soak.config import RATE_TOLERANCE


@dataclass
class RateTracker:
    """Arrival times (s of simulation time) of one stream: count, span, largest gap, counts per window."""

    window_s: float
    count: int = 0
    first_s: float | None = None
    last_s: float | None = None
    max_gap_s: float = 0.0
    windows: dict[int, int] = field(default_factory=dict)  # window index floor(t / window_s) -> messages

    def feed(self, t_s: float) -> None:
        if self.last_s is not None:
            self.max_gap_s = max(self.max_gap_s, t_s - self.last_s)
        else:
            self.first_s = t_s
        self.last_s = t_s
        self.count += 1
        index = math.floor(t_s / self.window_s + 1e-9)
        self.windows[index] = self.windows.get(index, 0) + 1


@dataclass(frozen=True)
class RateResult:
    """A stream's measured rate (Hz of simulation time) against its configured rate."""

    expected_hz: float
    rate_hz: float
    count: int
    max_gap_s: float
    window_min_hz: float | None
    window_max_hz: float | None
    windows_checked: int
    windows_failed: int
    ok: bool
    events_subtracted: int = 0

    def to_dict(self) -> dict[str, Any]:
        return {k: (round(v, 4) if isinstance(v, float) else v) for k, v in vars(self).items()}


def rate_result(tracker: RateTracker, expected_hz: float, tolerance: float = RATE_TOLERANCE,
                events: RateTracker | None = None) -> RateResult:  # fmt: skip
    """Check a stream's overall rate and each whole window's against ``expected_hz`` (relative ``tolerance``).

    The overall rate is (count - 1) / (last - first). A window counts only when the
    stream covered it entirely (it lies between the first and the last arrival); its
    rate is its count over ``window_s``, allowed one message either way for the
    phase of the window's edges on top of the tolerance. ``events``: arrivals of an
    event that makes the vehicle send one extra message of this stream at once
    (MISSION_ITEM_REACHED for MISSION_CURRENT, as PX4 does); they are subtracted,
    overall and per window, so the periodic part is what is checked.
    """
    if not (math.isfinite(expected_hz) and expected_hz > 0):
        raise ValueError(f"expected rate must be > 0 Hz, got {expected_hz!r}")
    extra = 0 if events is None else events.count
    span = (tracker.last_s or 0.0) - (tracker.first_s or 0.0)
    if tracker.count < 2 or span <= 0:
        return RateResult(expected_hz, 0.0, tracker.count, tracker.max_gap_s, None, None, 0, 0, False, extra)
    rate = (tracker.count - extra - 1) / span
    ok = abs(rate / expected_hz - 1.0) <= tolerance
    w = tracker.window_s
    assert tracker.first_s is not None and tracker.last_s is not None
    # whole windows between the first and the last arrival; one without any message counts as zero
    first_whole = math.ceil(tracker.first_s / w - 1e-9)
    last_whole = math.floor(tracker.last_s / w + 1e-9) - 1
    indices = range(first_whole, last_whole + 1) if last_whole >= first_whole else range(0)
    whole = list(indices)
    expected_n = expected_hz * w
    counts = {i: tracker.windows.get(i, 0) - (0 if events is None else events.windows.get(i, 0)) for i in whole}
    failed = [i for i in whole if abs(counts[i] - expected_n) > tolerance * expected_n + 1.0]
    rates = [counts[i] / w for i in whole]
    return RateResult(expected_hz, rate, tracker.count, tracker.max_gap_s, min(rates, default=None),
                      max(rates, default=None), len(whole), len(failed), ok and not failed, extra)  # fmt: skip


def expected_rates(defaults_us: Mapping[int, int], requested_hz: Mapping[int, float]) -> dict[int, float]:
    """Configured rate (Hz) per message id: the vehicle's default intervals (us) overridden by the requests."""
    rates = {msg_id: 1e6 / interval for msg_id, interval in defaults_us.items() if interval > 0}
    rates.update(requested_hz)
    return rates
