"""Per-link message scheduler in simulation time (SET_MESSAGE_INTERVAL semantics).

Each link has its own :class:`TelemetryScheduler`, as PX4 keeps streams per
link. A stream is due when simulation time reaches its next due time; the next
due time then advances by its interval (or restarts from now after a gap), so a
rate holds exactly in simulation time whatever the wall-clock speed. Intervals
are in microseconds of simulation time and at least one control step.

SET_MESSAGE_INTERVAL's ``interval_us``: -1 stops the stream, 0 restores the
default (stopping messages without one), > 0 sets the interval.
"""

from __future__ import annotations

import math

from uavm_sitl.contracts.errors import ProtocolError

#: Fastest stream: one message per control step of 1 ms.
MIN_INTERVAL_US = 1000
#: Slowest stream accepted (us): one message per hour.
MAX_INTERVAL_US = 3_600_000_000


class TelemetryScheduler:
    """Which message ids are due at a simulation time (us)."""

    def __init__(self, defaults: dict[int, int], streamable: set[int] | frozenset[int]) -> None:
        self._defaults = dict(defaults)
        self._streamable = frozenset(streamable)
        self._intervals: dict[int, int] = dict(defaults)
        self._next_due: dict[int, int] = {msg_id: 0 for msg_id in defaults}
        self._earliest = 0

    def interval_us(self, msg_id: int) -> int:
        """Current interval (us) of ``msg_id``; -1 when it is not streamed."""
        return self._intervals.get(msg_id, -1)

    def set_interval(self, msg_id: float, interval_us: float, now_us: int) -> int:
        """Apply SET_MESSAGE_INTERVAL's params 1 and 2; returns the resulting interval (-1 stopped).

        Raises ProtocolError (answered DENIED) for NaN, unknown message ids and
        intervals outside [MIN_INTERVAL_US, MAX_INTERVAL_US].
        """
        ident = _message_id(msg_id)
        if ident not in self._streamable:
            raise ProtocolError(f"message {ident} cannot be streamed")
        if not math.isfinite(interval_us) or interval_us != int(interval_us):
            raise ProtocolError(f"interval {interval_us!r} us is not an integer")
        requested = int(interval_us)
        if requested == 0:
            requested = self._defaults.get(ident, -1)
        if requested == -1:
            self._intervals.pop(ident, None)
            self._next_due.pop(ident, None)
        elif MIN_INTERVAL_US <= requested <= MAX_INTERVAL_US:
            self._intervals[ident] = requested
            self._next_due[ident] = now_us
        else:
            raise ProtocolError(f"interval {requested} us outside [{MIN_INTERVAL_US}, {MAX_INTERVAL_US}] or -1")
        self._earliest = min(self._next_due.values(), default=MAX_INTERVAL_US + now_us)
        return self.interval_us(ident)

    def due(self, now_us: int) -> list[int]:
        """Message ids due at ``now_us`` (us of simulation time); advances their due times."""
        if now_us < self._earliest:
            return []
        due: list[int] = []
        for msg_id, next_due in self._next_due.items():
            if now_us >= next_due:
                due.append(msg_id)
                interval = self._intervals[msg_id]
                following = next_due + interval
                self._next_due[msg_id] = following if following > now_us else now_us + interval
        self._earliest = min(self._next_due.values(), default=now_us + MAX_INTERVAL_US)
        return due


def _message_id(value: float) -> int:
    if not math.isfinite(value) or value != int(value) or not 0 <= value <= 0xFFFFFF:
        raise ProtocolError(f"message id {value!r} is not a MAVLink message id")
    return int(value)
