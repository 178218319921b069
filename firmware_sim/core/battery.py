"""A simple flight battery: charge drained by the rotors' power, for SYS_STATUS, BATTERY_STATUS and failsafes.

Power (W) is SIM_BAT_IDLE_W with the motors off and, with them on,
SIM_BAT_IDLE_W + SIM_BAT_HOVER_W (f_th / (m g))^1.5, the momentum-theory scaling
of induced power with thrust. The open-circuit voltage of each of BAT1_N_CELLS
cells is 3.5 V empty to 4.2 V full, linear in the remaining charge; the current
is power / voltage. As PX4's SITL battery, the charge never drops below
SIM_BAT_MIN_PCT, so long sessions keep flying unless that is set to 0.
I/O-free; :meth:`Battery.update` once per control step.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

CELL_EMPTY_V = 3.5
CELL_FULL_V = 4.2


@dataclass(frozen=True)
class BatteryState:
    voltage_v: float
    current_a: float
    consumed_mah: float
    energy_j: float
    remaining: float  # fraction 0..1
    time_remaining_s: float  # at the present power


class Battery:
    def __init__(self, params: Mapping[str, float], hover_thrust_n: float) -> None:
        self._params = params
        self._hover_thrust = hover_thrust_n
        self.consumed_mah = 0.0
        self.energy_j = 0.0
        self.current_a = 0.0

    @property
    def remaining(self) -> float:
        p = self._params
        drained = 1.0 - self.consumed_mah / p["BAT1_CAPACITY"]
        return max(drained, p["SIM_BAT_MIN_PCT"] / 100.0, 0.0)

    @property
    def voltage_v(self) -> float:
        return self._voltage_at(self.remaining)

    def _voltage_at(self, remaining: float) -> float:
        """Open-circuit voltage (V) at the ``remaining`` charge (fraction)."""
        return self._params["BAT1_N_CELLS"] * (CELL_EMPTY_V + (CELL_FULL_V - CELL_EMPTY_V) * remaining)

    def power_w(self, motors_on: bool, f_th: float) -> float:
        p = self._params
        if not motors_on:
            return p["SIM_BAT_IDLE_W"]
        ratio = max(f_th, 0.0) / self._hover_thrust
        return p["SIM_BAT_IDLE_W"] + p["SIM_BAT_HOVER_W"] * ratio**1.5

    def update(self, motors_on: bool, f_th: float, dt: float) -> None:
        """Drain the charge by one control step of ``dt`` s at thrust ``f_th`` (N)."""
        power = self.power_w(motors_on, f_th)
        remaining = self.remaining  # once: the charge changes only below
        self.current_a = power / self._voltage_at(remaining)
        self.energy_j += power * dt
        if remaining > self._params["SIM_BAT_MIN_PCT"] / 100.0:
            self.consumed_mah += self.current_a * dt / 3.6  # A*s -> mAh

    def state(self) -> BatteryState:
        remaining = self.remaining
        hours = remaining * self._params["BAT1_CAPACITY"] / 1000.0 / self.current_a if self.current_a > 0 else 0.0
        return BatteryState(self._voltage_at(remaining), self.current_a, self.consumed_mah, self.energy_j, remaining, hours * 3600.0)
