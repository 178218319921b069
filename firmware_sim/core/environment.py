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

from firmware_sim.core.jit import kernel
from uavm_sitl.contracts.errors import ScenarioError

Array = NDArray[np.float64]

EnvironmentKind = Literal["none", "wall", "springs"]
ENVIRONMENT_KINDS: tuple[EnvironmentKind, ...] = ("none", "wall", "springs")


class Environment(Protocol):
    kind: EnvironmentKind

    def force(self, r_e: Array, v_e: Array) -> Array:
        """Force (N, {g}) on the end-effector at position r_e (m) with velocity v_e (m/s), both in {g}."""
        ...


# The compiled step's view of an environment: a kind code and six floats.
NONE, WALL, SPRINGS = 0, 1, 2
KIND_CODES: dict[EnvironmentKind, int] = {"none": NONE, "wall": WALL, "springs": SPRINGS}
ENVIRONMENT_SIZE = 6  # wall: x_wall, stiffness, damping; springs: stiffness, damping, -, anchor (3)


@kernel
def environment_force(kind: int, environment: Array, r_e: Array, v_e: Array, out: Array) -> None:
    """The force (N, {g}) on {e} at r_e (m) moving at v_e (m/s, both {g}), into ``out`` (3).

    Wall (Task 1): a unilateral spring-damper on the plane x = x_wall, pushing along -x
    only while penetrated and never pulling. Springs (Task 2): three springs along the
    axes of {g} anchored at a point, each with a viscous damper. Free space: no force.
    """
    out[0] = out[1] = out[2] = 0.0
    if kind == WALL:
        penetration = r_e[0] - environment[0]
        if penetration > 0.0:
            out[0] = -max(environment[1] * penetration + environment[2] * v_e[0], 0.0)
    elif kind == SPRINGS:
        for i in range(3):
            out[i] = -environment[0] * (r_e[i] - environment[3 + i]) - environment[1] * v_e[i]


@dataclass(frozen=True)
class FreeSpace:
    kind: EnvironmentKind = "none"

    def force(self, r_e: Array, v_e: Array) -> Array:
        return np.zeros(3)

    def array(self) -> Array:
        return np.zeros(ENVIRONMENT_SIZE)


@dataclass(frozen=True)
class Wall:
    x_wall: float  # m
    stiffness: float  # N/m
    damping: float = 0.0  # N*s/m
    kind: EnvironmentKind = "wall"

    def force(self, r_e: Array, v_e: Array) -> Array:
        out = np.empty(3)
        environment_force(WALL, self.array(), np.asarray(r_e, dtype=float), np.asarray(v_e, dtype=float), out)
        return out

    def array(self) -> Array:
        """The wall packed for :func:`environment_force` (:data:`ENVIRONMENT_SIZE`)."""
        return np.array((self.x_wall, self.stiffness, self.damping, 0.0, 0.0, 0.0))


@dataclass(frozen=True)
class Springs:
    anchor: Array  # m, {g}
    stiffness: float  # N/m, each axis
    damping: float = 0.0  # N*s/m, each axis
    kind: EnvironmentKind = "springs"

    def force(self, r_e: Array, v_e: Array) -> Array:
        out = np.empty(3)
        environment_force(SPRINGS, self.array(), np.asarray(r_e, dtype=float), np.asarray(v_e, dtype=float), out)
        return out

    def array(self) -> Array:
        """The springs packed for :func:`environment_force` (:data:`ENVIRONMENT_SIZE`)."""
        return np.array((self.stiffness, self.damping, 0.0, *self.anchor))


def make_environment(kind: str, params: Mapping[str, float], ee_start: Array) -> Environment:
    """Build the environment ``kind`` from the parameter registry; ``ee_start`` anchors the springs."""
    if kind == "none":
        return FreeSpace()
    if kind == "wall":
        return Wall(params["ENV_WALL_X"], params["ENV_WALL_K"], params["ENV_WALL_D"])
    if kind == "springs":
        return Springs(np.array(ee_start, dtype=float), params["ENV_SPRING_K"], params["ENV_SPRING_D"])
    raise ScenarioError(f"unknown environment {kind!r}; choose one of {', '.join(ENVIRONMENT_KINDS)}")
