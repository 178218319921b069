"""Environments the end-effector can touch (Section IV, Fig. 4).

Each environment maps the end-effector's position and velocity in {g} to the
force (N, in {g}) it applies at the origin of {e}; no torque. All are passive
(Assumption 2): springs with optional viscous damping.

- :class:`FreeSpace`: no force.
- :class:`Wall`: the plane x = x_wall of {g}, a unilateral spring (Task 1). It
  pushes along -x only while penetrated; its damping acts only while penetrated
  and can never pull (the force is clipped at zero).
- :class:`Springs`: three springs along x, y, z of {g} anchored at a point (Task 2).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Literal, Protocol

import numpy as np
from numpy.typing import NDArray

from uavm_sitl.contracts.errors import ScenarioError

Array = NDArray[np.float64]

EnvironmentKind = Literal["none", "wall", "springs"]
ENVIRONMENT_KINDS: tuple[EnvironmentKind, ...] = ("none", "wall", "springs")


class Environment(Protocol):
    kind: EnvironmentKind

    def force(self, r_e: Array, v_e: Array) -> Array:
        """Force (N, {g}) on the end-effector at position r_e (m) with velocity v_e (m/s), both in {g}."""
        ...


@dataclass(frozen=True)
class FreeSpace:
    kind: EnvironmentKind = "none"

    def force(self, r_e: Array, v_e: Array) -> Array:
        return np.zeros(3)


@dataclass(frozen=True)
class Wall:
    x_wall: float  # m
    stiffness: float  # N/m
    damping: float = 0.0  # N*s/m
    kind: EnvironmentKind = "wall"

    def force(self, r_e: Array, v_e: Array) -> Array:
        penetration = r_e[0] - self.x_wall
        if penetration <= 0.0:
            return np.zeros(3)
        push = max(self.stiffness * penetration + self.damping * v_e[0], 0.0)
        return np.array((-push, 0.0, 0.0))


@dataclass(frozen=True)
class Springs:
    anchor: Array  # m, {g}
    stiffness: float  # N/m, each axis
    damping: float = 0.0  # N*s/m, each axis
    kind: EnvironmentKind = "springs"

    def force(self, r_e: Array, v_e: Array) -> Array:
        return -self.stiffness * (r_e - self.anchor) - self.damping * v_e


def make_environment(kind: str, params: Mapping[str, float], ee_start: Array) -> Environment:
    """Build the environment ``kind`` from the parameter registry; ``ee_start`` anchors the springs."""
    if kind == "none":
        return FreeSpace()
    if kind == "wall":
        return Wall(params["ENV_WALL_X"], params["ENV_WALL_K"], params["ENV_WALL_D"])
    if kind == "springs":
        return Springs(np.array(ee_start, dtype=float), params["ENV_SPRING_K"], params["ENV_SPRING_D"])
    raise ScenarioError(f"unknown environment {kind!r}; choose one of {', '.join(ENVIRONMENT_KINDS)}")
