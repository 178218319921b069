"""One Zenoh key's samples checked: ``seq`` contiguous, ``step - seq`` constant, ``t == step * SIM_DT``.

Interface: :class:`ZenohKeyTracker` (``.feed(seq, step, t_s)``, ``.ok``, ``.to_dict()``). No I/O, no clock.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

from uavm_sitl.orchestration.soak.sequence import SeqTracker


@dataclass
class ZenohKeyTracker:
    """One Zenoh key's samples: seq contiguity, ``step - seq`` constant, ``t == step * dt``."""

    dt_s: float
    seq: SeqTracker = field(default_factory=SeqTracker)
    step_offset: int | None = None  # step - seq of the first sample
    step_mismatches: int = 0
    time_mismatches: int = 0
    first_step: int | None = None
    last_step: int | None = None

    def feed(self, seq: int, step: int, t_s: float) -> None:
        self.seq.feed(seq)
        if self.step_offset is None:
            self.step_offset = step - seq
            self.first_step = step
        elif step - seq != self.step_offset:
            self.step_mismatches += 1
        if round(t_s * 1e6) != round(step * self.dt_s * 1e6):
            self.time_mismatches += 1
        self.last_step = step if self.last_step is None else max(self.last_step, step)

    @property
    def ok(self) -> bool:
        return self.seq.contiguous and self.step_mismatches == 0 and self.time_mismatches == 0

    def to_dict(self) -> dict[str, Any]:
        return {"received": self.seq.received, "first_seq": self.seq.first, "last_seq": self.seq.last,
                "dropped": self.seq.dropped, "out_of_order": self.seq.out_of_order, "gaps": self.seq.gaps,
                "step_minus_seq": self.step_offset, "step_mismatches": self.step_mismatches,
                "time_mismatches": self.time_mismatches, "first_step": self.first_step,
                "last_step": self.last_step, "ok": self.ok}  # fmt: skip
