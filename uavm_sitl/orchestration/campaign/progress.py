"""The campaign's progress: a rich bar on a terminal (cases done, failed, rate, ETA), else one line per case.

Interface: :class:`CampaignProgress` ``(total, skipped, enabled)`` as a context manager;
``started(info)`` once the cluster is up, ``finished(row, label)`` per case, ``tick()`` to
refresh; ``rate_per_min`` and ``span_s``. Lines go to stderr.
"""

from __future__ import annotations

import sys
import time
from typing import Any

from uavm_sitl.orchestration.campaign.runner import ClusterInfo


class CampaignProgress:
    """Cases done (of this run and skipped), failed, the rate in cases per minute and the ETA."""

    def __init__(self, total: int, skipped: int, enabled: bool) -> None:
        self.total, self.skipped, self.enabled = total, skipped, enabled
        self.done = self.failed = self.diverged = 0
        self._start = time.monotonic()
        self._last: float | None = None
        self._bar: Any = None
        self._task: Any = None

    @property
    def span_s(self) -> float:
        """Seconds from the cluster's start to the last case finished (the shutdown and the figure apart)."""
        return (self._last or time.monotonic()) - self._start

    @property
    def rate_per_min(self) -> float:
        return 60.0 * self.done / self.span_s if self.done and self.span_s > 0 else 0.0

    def _fields(self) -> dict[str, str]:
        remaining = self.total - self.skipped - self.done
        eta = remaining / self.rate_per_min * 60.0 if self.rate_per_min > 0 else None
        return {
            "failed": f"{self.failed} failed, {self.diverged} diverged",
            "rate": f"{self.rate_per_min:.1f} cases/min",
            "eta": "ETA --:--" if eta is None else f"ETA {int(eta // 60):02d}:{int(eta % 60):02d}",
        }

    def __enter__(self) -> CampaignProgress:
        if self.enabled:
            from rich.console import Console
            from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn

            self._bar = Progress(TextColumn("campaign"), BarColumn(), MofNCompleteColumn(), TextColumn("{task.fields[failed]}"),
                                 TextColumn("{task.fields[rate]}"), TextColumn("{task.fields[eta]}"), console=Console(stderr=True))  # fmt: skip
            self._bar.__enter__()
            self._task = self._bar.add_task("campaign", total=self.total, completed=self.skipped, **self._fields())
        return self

    def __exit__(self, *exc: object) -> None:
        if self._bar is not None:
            self._bar.__exit__(*exc)

    def started(self, info: ClusterInfo) -> None:
        self._start = time.monotonic()  # the rate counts from the cluster's start
        where = info.address or "a local Ray cluster"
        self._say(f"uavm-sitl campaign: {self.total - self.skipped} cases on {where} "
                  f"({info.nodes} node(s), {info.cpus} CPU(s), {info.window} at a time)"
                  + (f"; {self.skipped} done before, skipped" if self.skipped else ""))  # fmt: skip

    def finished(self, row: dict[str, Any], label: str) -> None:
        self.done += 1
        self._last = time.monotonic()
        self.failed += row.get("status") == "failed"
        self.diverged += row.get("status") == "diverged"
        if self._bar is not None:
            self._bar.update(self._task, completed=self.skipped + self.done, **self._fields())
        else:
            error = f": {row['error']}" if row.get("error") else ""
            wall = row.get("case_wall_s")
            took = f" in {wall:.1f} s" if isinstance(wall, float) else ""
            self._say(f"  [{self.skipped + self.done}/{self.total}] {row.get('status')} {label}{took} on {row.get('worker')}{error}")

    def tick(self) -> None:
        if self._bar is not None:
            self._bar.update(self._task, **self._fields())

    def _say(self, line: str) -> None:
        if self._bar is not None:
            self._bar.console.print(line)
        else:
            print(line, file=sys.stderr, flush=True)
