"""The paper's three simulations (Section IV) as set-point schedules.

A scenario is an environment, a duration and a list of set-point changes
(piecewise constant, like the paper's step commands). Positions are in {g}
(ENU, m); end-effector poses x_e in the fuselage frame {f} (m, rad).
The set-points are the paper's, exactly; the durations are ours, long enough
for the claims to show (docs/paper-claims.md).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from firmware_sim.core.arm_poses import X_E_INITIAL
from uavm_sitl.contracts.errors import ScenarioError

Array = NDArray[np.float64]

#: x_e^des before a scenario's first change: the vehicle's start pose.
X_E_START: tuple[float, ...] = tuple(X_E_INITIAL.tolist())


@dataclass(frozen=True)
class SetpointChange:
    """From time ``t`` (s) on, the given set-points apply; ``None`` keeps the previous one."""

    t: float
    uav_position: tuple[float, float, float] | None = None
    uav_yaw: float | None = None
    x_e: tuple[float, float, float, float, float, float] | None = None


@dataclass(frozen=True)
class Setpoints:
    uav_position: Array
    uav_yaw: float
    x_e: Array


@dataclass(frozen=True)
class Scenario:
    name: str
    title: str
    paper_figure: str
    environment: str  # "none" | "wall" | "springs"
    duration_s: float
    changes: tuple[SetpointChange, ...]
    ee_step_time_s: float  # when x_e^des steps (for the port-energy metrics)
    initial_position: tuple[float, float, float] = (0.0, 0.0, 0.0)
    initial_x_e: tuple[float, ...] = X_E_START

    def setpoints_at(self, t: float) -> Setpoints:
        """The set-points in force at time ``t`` (s)."""
        position: tuple[float, ...] = self.initial_position
        yaw = 0.0
        x_e: tuple[float, ...] = self.initial_x_e
        for change in self.changes:
            if change.t > t:
                break
            position = change.uav_position if change.uav_position is not None else position
            yaw = change.uav_yaw if change.uav_yaw is not None else yaw
            x_e = change.x_e if change.x_e is not None else x_e
        return Setpoints(np.array(position, dtype=float), float(yaw), np.array(x_e, dtype=float))

    def change_times(self) -> list[float]:
        return [c.t for c in self.changes]


SCENARIOS: dict[str, Scenario] = {
    s.name: s
    for s in (
        Scenario(
            name="free-flight",
            title="Asymptotic stability during free flight",
            paper_figure="Fig. 5",
            environment="none",
            duration_s=50.0,
            changes=(
                SetpointChange(0.0, uav_position=(10.0, 10.0, 10.0)),
                SetpointChange(15.0, x_e=(-0.5, 0.0, -0.75, 0.0, 0.0, 0.0)),
            ),
            ee_step_time_s=15.0,
        ),
        Scenario(
            name="wall",
            title="Task 1: end-effector pushed into a wall at global x = 0.4 m",
            paper_figure="Fig. 6",
            environment="wall",
            duration_s=60.0,
            changes=(SetpointChange(0.0, uav_position=(0.0, 0.0, 0.0), x_e=(0.6, 0.0, -0.75, 0.0, 0.0, 0.0)),),
            ee_step_time_s=0.0,
        ),
        Scenario(
            name="springs",
            title="Task 2: end-effector held by x, y, z springs",
            paper_figure="Fig. 7",
            environment="springs",
            duration_s=90.0,
            changes=(SetpointChange(0.0, uav_position=(0.0, 0.0, 0.0), x_e=(0.6, 0.3, -1.0, 0.0, 0.0, 0.0)),),
            ee_step_time_s=0.0,
        ),
    )
}


def get_scenario(name: str) -> Scenario:
    try:
        return SCENARIOS[name]
    except KeyError:
        raise ScenarioError(f"unknown scenario {name!r}; choose one of {', '.join(SCENARIOS)}") from None
