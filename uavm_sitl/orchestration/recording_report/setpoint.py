"""The end-effector set-point x_e^des, which no message carries, solved from eq. (26) with the recorded eta_m.

Interface: :class:`Gains` (K_p, K_d from the parameters), :func:`solve_ee_setpoint` (x_e^des at each
UAVM_EE_STATE sample) and :func:`ee_setpoint_on_grid` (piecewise constant on the grid, each change placed
at the step where eta_m jumps -> the :class:`SetpointChange` list). No I/O.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from uavm_sitl.contracts.rotations import matrices_from_rpy, wrap_pi_array

Array = NDArray[np.float64]

#: Two x_e^des solutions farther apart than this (m, rad) are different set-points.
SETPOINT_CHANGE_TOL = 1e-4


@dataclass(frozen=True)
class Gains:
    """K_p and K_d of eq. (26), 6 entries each (translation x3, rotation x3)."""

    K_p: Array
    K_d: Array

    @classmethod
    def from_params(cls, p: dict[str, float]) -> Gains:
        return cls(
            np.array([p["EE_KP_T"]] * 3 + [p["EE_KP_R"]] * 3), np.array([p["EE_KD_T"]] * 3 + [p["EE_KD_R"]] * 3)
        )


def solve_ee_setpoint(x_e: Array, xdot_e: Array, eta_m: Array, gains: Gains) -> Array:
    """x_e^des per row from eq. (26): eta_m = T^T (K_p (x_des - x_e) - K_d xdot_e), T = diag(fR_e, eQ_f^-1)."""
    from firmware_sim.core.kinematics import transform_T

    out = np.empty_like(x_e)
    for i in range(x_e.shape[0]):
        rpy = x_e[i, 3:]
        T = transform_T(matrices_from_rpy(rpy[None, :])[0], rpy)
        wrench = np.linalg.solve(T.T, eta_m[i])
        out[i] = x_e[i] + (wrench + gains.K_d * xdot_e[i]) / gains.K_p
    out[:, 3:] = wrap_pi_array(out[:, 3:])
    return out


@dataclass(frozen=True)
class SetpointChange:
    """A detected change of x_e^des: from grid row ``row`` (the step it acted from) on, ``x_e``."""

    row: int
    x_e: tuple[float, ...]


def ee_setpoint_on_grid(
    sample_rows: Array, solutions: Array, eta_m: Array, tol: float = SETPOINT_CHANGE_TOL
) -> tuple[Array, list[SetpointChange]]:
    """x_e^des on every grid row, piecewise constant, from its solutions at ``sample_rows`` (increasing).

    A change between two samples is placed at the row in between (exclusive of
    the first, inclusive of the second) where eta_m jumps most; each constant
    piece is the median of its samples. Returns (x_des (n, 6), the changes after the first piece).
    """
    n = eta_m.shape[0]
    jumps = np.flatnonzero(np.abs(solutions[1:] - solutions[:-1]).max(axis=1) > tol) + 1  # sample index after a change
    step_change = np.linalg.norm(np.diff(eta_m, axis=0), axis=1)  # [k-1]: between rows k-1 and k
    starts_row, starts_sample = [0], [0]
    for j in jumps:
        a, b = int(sample_rows[j - 1]), int(sample_rows[j])
        row = a + 1 + int(np.argmax(step_change[a:b])) if b > a else b
        starts_row.append(row)
        starts_sample.append(int(j))
    ends_sample = starts_sample[1:] + [solutions.shape[0]]
    x_des = np.empty((n, 6))
    changes: list[SetpointChange] = []
    for i, (row, s0, s1) in enumerate(zip(starts_row, starts_sample, ends_sample, strict=True)):
        value = np.median(solutions[s0:s1], axis=0)
        end = starts_row[i + 1] if i + 1 < len(starts_row) else n
        x_des[row:end] = value
        if i > 0:
            changes.append(SetpointChange(row, tuple(float(v) for v in value)))
    return x_des, changes
