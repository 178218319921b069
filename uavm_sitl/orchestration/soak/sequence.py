"""Sequence-number contiguity of one stream (MAVLink's u8 ``seq``, Zenoh's u64 ``seq``): drops and reorders.

Interface: :class:`SeqTracker` (``.feed(seq)``, ``.contiguous``, ``.dropped``, ``.gaps``). No I/O, no clock.
"""

from __future__ import annotations

from dataclasses import dataclass, field


@dataclass
class SeqTracker:
    """Sequence numbers of one stream: received, dropped (gaps) and out-of-order, modulo ``modulus`` (0: none)."""

    modulus: int = 0  # 256 for MAVLink's u8 seq; 0 for Zenoh's u64
    first: int | None = None
    last: int | None = None
    received: int = 0
    dropped: int = 0
    out_of_order: int = 0  # a repeated or earlier number
    gaps: list[tuple[int, int]] = field(default_factory=list)  # (after, before) of the first few gaps

    def feed(self, seq: int) -> None:
        """One received sequence number."""
        self.received += 1
        if self.last is None:
            self.first = self.last = seq
            return
        step = seq - self.last
        if self.modulus:
            step %= self.modulus
            step = step if step < self.modulus // 2 + 1 else step - self.modulus
        if step == 1:
            self.last = seq
            return
        if step <= 0:
            self.out_of_order += 1
            return
        self.dropped += step - 1
        if len(self.gaps) < 10:
            self.gaps.append((self.last, seq))
        self.last = seq

    @property
    def contiguous(self) -> bool:
        return self.received > 0 and self.dropped == 0 and self.out_of_order == 0
