"""Memory growth of a process from VmRSS samples in simulation time, compared from the end of the warm-up.

Interface: :func:`rss_growth` (``(t_s, rss_kib)`` samples) -> :class:`RssResult`. No I/O, no clock;
the samples come from :func:`uavm_sitl.orchestration.soak.meters.read_rss_kib`.
"""

from __future__ import annotations

import statistics
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

from uavm_sitl.orchestration.soak.config import RSS_GROWTH_LIMIT, WARMUP_FRACTION


@dataclass(frozen=True)
class RssResult:
    """VmRSS (KiB) of one process: at the warm-up, at the end, the largest after warm-up, and the growth."""

    warmup_kib: float
    end_kib: float
    max_after_warmup_kib: float
    growth: float  # end / warm-up - 1
    samples: int
    ok: bool

    def to_dict(self) -> dict[str, Any]:
        return {k: (round(v, 4) if isinstance(v, float) else v) for k, v in vars(self).items()}


def rss_growth(samples: Sequence[tuple[float, float]], warmup_fraction: float = WARMUP_FRACTION,
               limit: float = RSS_GROWTH_LIMIT, span: float = 0.025) -> RssResult:  # fmt: skip
    """Memory growth from ``(t_s, rss_kib)`` samples in simulation time.

    The run spans [t_0, t_end] = T. The warm-up value is the median of the samples in
    [w, w + ``span`` T] with w = t_0 + ``warmup_fraction`` T, the end value the median of
    the last ``span`` T. A median rides over a single allocation spike; the spans are
    short so that a steady leak is measured nearly whole. Each median needs many samples
    spread over the span (:data:`~uavm_sitl.orchestration.soak.config.RSS_SAMPLES`): the
    recorder's heap climbs by a few MiB between two trims of its freed memory (every second
    of wall time), and a median of 5 samples, each at a random point of that sawtooth, moved
    the growth by about ±1.5 % from run to run. ValueError with fewer than two samples in
    either span.
    """
    if not samples:
        raise ValueError("no memory samples")
    ordered = sorted(samples)
    t0, t_end = ordered[0][0], ordered[-1][0]
    total = t_end - t0
    w = t0 + warmup_fraction * total
    warm = [kib for t, kib in ordered if w <= t <= w + span * total]
    end = [kib for t, kib in ordered if t >= t_end - span * total]
    if len(warm) < 2 or len(end) < 2:
        raise ValueError(f"too few memory samples ({len(ordered)}) over {total:g} s to compare warm-up and end")
    warm_kib, end_kib = statistics.median(warm), statistics.median(end)
    after = max(kib for t, kib in ordered if t >= w)
    growth = end_kib / warm_kib - 1.0
    return RssResult(warm_kib, end_kib, after, growth, len(ordered), growth < limit)
