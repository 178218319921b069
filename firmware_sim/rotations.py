"""RPY angles, their rate maps Q and the skew operator (paper, Section II notation).

Convention (DESIGN.md): R = Rz(gamma) Ry(beta) Rx(alpha), angles in rad. ``Q`` maps
RPY rates to the angular velocity expressed in the rotated (body) frame, as the
paper's ``w_f = fQ_g * d/dt(g phi_f)`` and ``w_e = eQ_f * d/dt(f phi_e)``.

Scalar ``math`` is used on purpose: these run every 1 ms step and numpy's per-call
overhead on 3-vectors is larger than the arithmetic (see shared/notes/performance.md).
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

Array = NDArray[np.float64]


def rpy_from_matrix(rotation: Array) -> Array:
    """RPY angles [alpha, beta, gamma] (rad) of ``rotation = Rz(g) Ry(b) Rx(a)``, beta in [-pi/2, pi/2]."""
    r = rotation
    beta = math.atan2(-r[2, 0], math.hypot(r[0, 0], r[1, 0]))
    alpha = math.atan2(r[2, 1], r[2, 2])
    gamma = math.atan2(r[1, 0], r[0, 0])
    return np.array((alpha, beta, gamma))


def matrix_from_rpy(rpy: Array) -> Array:
    """Rotation matrix Rz(gamma) Ry(beta) Rx(alpha)."""
    ca, sa = math.cos(rpy[0]), math.sin(rpy[0])
    cb, sb = math.cos(rpy[1]), math.sin(rpy[1])
    cg, sg = math.cos(rpy[2]), math.sin(rpy[2])
    return np.array(
        (
            (cg * cb, cg * sb * sa - sg * ca, cg * sb * ca + sg * sa),
            (sg * cb, sg * sb * sa + cg * ca, sg * sb * ca - cg * sa),
            (-sb, cb * sa, cb * ca),
        )
    )


def rate_map(rpy: Array) -> Array:
    """Q(rpy): body angular velocity = Q @ d/dt(rpy) (rad/s); singular at beta = +-pi/2."""
    ca, sa = math.cos(rpy[0]), math.sin(rpy[0])
    cb, sb = math.cos(rpy[1]), math.sin(rpy[1])
    return np.array(((1.0, 0.0, -sb), (0.0, ca, sa * cb), (0.0, -sa, ca * cb)))


def rate_map_inverse(rpy: Array) -> Array:
    """Q(rpy)^-1: d/dt(rpy) = Q^-1 @ body angular velocity."""
    ca, sa = math.cos(rpy[0]), math.sin(rpy[0])
    cb, sb = math.cos(rpy[1]), math.sin(rpy[1])
    tb = sb / cb
    return np.array(((1.0, sa * tb, ca * tb), (0.0, ca, -sa), (0.0, sa / cb, ca / cb)))


def rate_map_derivative(rpy: Array, rpy_rate: Array) -> Array:
    """d/dt Q(rpy) for the given RPY rates (used by the d/dt term of eq. 17)."""
    ca, sa = math.cos(rpy[0]), math.sin(rpy[0])
    cb, sb = math.cos(rpy[1]), math.sin(rpy[1])
    da, db = rpy_rate[0], rpy_rate[1]
    return np.array(
        (
            (0.0, 0.0, -cb * db),
            (0.0, -sa * da, ca * cb * da - sa * sb * db),
            (0.0, -ca * da, -sa * cb * da - ca * sb * db),
        )
    )


def skew(v: Array) -> Array:
    """v^ (the paper's ``(.)^vee``): skew(v) @ w = v x w."""
    return np.array(((0.0, -v[2], v[1]), (v[2], 0.0, -v[0]), (-v[1], v[0], 0.0)))


def wrap_angle(angle: float) -> float:
    """Wrap an angle to (-pi, pi]."""
    return math.atan2(math.sin(angle), math.cos(angle))
