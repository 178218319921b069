"""The one clock (simulation time) and the pacing of simulation time to wall time.

:class:`SimClock` counts control steps of dT; every MAVLink time field
(``time_boot_ms``, ``time_usec``, TIMESYNC, SYSTEM_TIME) is derived from it,
never from the wall clock, so a run at ``--speed max`` looks to a client exactly
like a run at 1x. :class:`Pacer` only decides how long the node may sleep so
that simulation time advances ``speed`` times as fast as wall time.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable

from uavm_sitl.contracts.errors import UavmError

#: When the node falls this far behind its wall-time schedule (s of wall time), it
#: re-anchors the schedule instead of racing to catch up (after a stall, a suspend).
MAX_LAG_S = 0.5
#: The pacer sleeps only when it is at least this far ahead (s of wall time), which
#: keeps the number of sleep system calls low; the schedule is absolute, so no drift.
MIN_SLEEP_S = 0.002


class SimClock:
    """Simulation time as a count of control steps of ``dt`` seconds."""

    def __init__(self, dt: float, unix_epoch_s: float | None = None) -> None:
        if not (math.isfinite(dt) and dt > 0.0):
            raise UavmError(f"the control step must be a positive number of seconds, got {dt}")
        self.dt = float(dt)
        self.steps = 0
        #: Unix time (s) that simulation time 0 corresponds to (SYSTEM_TIME.time_unix_usec).
        self.unix_epoch_s = time.time() if unix_epoch_s is None else float(unix_epoch_s)

    def tick(self) -> None:
        """Advance by one control step."""
        self.steps += 1

    @property
    def time_s(self) -> float:
        """Simulation time (s) since start."""
        return self.steps * self.dt

    @property
    def time_us(self) -> int:
        """Simulation time (us) since start: MAVLink ``time_usec`` fields."""
        return round(self.steps * self.dt * 1e6)

    @property
    def time_boot_ms(self) -> int:
        """Simulation time (ms) since start, wrapped to uint32: MAVLink ``time_boot_ms`` fields."""
        return round(self.steps * self.dt * 1e3) & 0xFFFFFFFF

    @property
    def unix_us(self) -> int:
        """Unix time (us) on the simulation clock: the start's wall time plus simulation time."""
        return round(self.unix_epoch_s * 1e6) + self.time_us


def parse_speed(text: str) -> float | None:
    """``--speed``: a finite float > 0 (times real time), or ``max`` (None: unpaced)."""
    if text.strip().lower() == "max":
        return None
    try:
        speed = float(text)
    except ValueError:
        raise UavmError(f"--speed must be a number > 0 or 'max', got {text!r}") from None
    if not (math.isfinite(speed) and speed > 0.0):
        raise UavmError(f"--speed must be a number > 0 or 'max', got {text!r}")
    return speed


class Pacer:
    """Paces simulation time to ``speed`` x wall time (``speed`` None: as fast as possible).

    The schedule is absolute: simulation time ``t`` is due at wall time
    ``anchor + (t - t_anchor) / speed``, so sleeping late never accumulates drift.
    """

    def __init__(
        self,
        speed: float | None,
        now: Callable[[], float] = time.monotonic,
        sleep: Callable[[float], None] = time.sleep,
    ) -> None:
        self.speed = speed
        self._now = now
        self._sleep = sleep
        self._wall_anchor = now()
        self._sim_anchor = 0.0

    def wait(self, sim_time_s: float) -> None:
        """Block until ``sim_time_s`` (s of simulation time) is due on the wall clock."""
        if self.speed is None:
            return
        ahead = self._wall_anchor + (sim_time_s - self._sim_anchor) / self.speed - self._now()
        if ahead >= MIN_SLEEP_S:
            self._sleep(ahead)
        elif ahead < -MAX_LAG_S:
            self._wall_anchor, self._sim_anchor = self._now(), sim_time_s
