"""Rotations and angles of the report: R from RPY, RPY rates from body rates, wrapping, the pose error.

Interface: :func:`rotation_matrices`, :func:`rpy_rates`, :func:`wrap`, :func:`pose_error` (eq. 26's error)
and :func:`attitude_enu_flu` (ATTITUDE's NED/FRD angles -> gR_f in ENU/FLU). Row-wise on (n, 3) arrays; no I/O.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

Array = NDArray[np.float64]


def rotation_matrices(rpy: Array) -> Array:
    """(n, 3, 3) R = Rz(yaw) Ry(pitch) Rx(roll) of each row of ``rpy`` (n, 3)."""
    ca, sa = np.cos(rpy[:, 0]), np.sin(rpy[:, 0])
    cb, sb = np.cos(rpy[:, 1]), np.sin(rpy[:, 1])
    cg, sg = np.cos(rpy[:, 2]), np.sin(rpy[:, 2])
    return np.stack(
        (
            np.stack((cg * cb, cg * sb * sa - sg * ca, cg * sb * ca + sg * sa), axis=-1),
            np.stack((sg * cb, sg * sb * sa + cg * ca, sg * sb * ca - cg * sa), axis=-1),
            np.stack((-sb, cb * sa, cb * ca), axis=-1),
        ),
        axis=1,
    )


def rpy_rates(rpy: Array, w_body: Array) -> Array:
    """d/dt of RPY (rows) from the body angular velocity: Q(rpy)^-1 w (Q of :func:`uavm_sitl.contracts.rotations.rate_map`)."""
    ca, sa = np.cos(rpy[:, 0]), np.sin(rpy[:, 0])
    cb, tb = np.cos(rpy[:, 1]), np.tan(rpy[:, 1])
    p, q, r = w_body[:, 0], w_body[:, 1], w_body[:, 2]
    return np.column_stack((p + sa * tb * q + ca * tb * r, ca * q - sa * r, (sa * q + ca * r) / cb))


def wrap(angle: Array) -> Array:
    """Angles wrapped to (-pi, pi]."""
    return np.pi - np.mod(np.pi - angle, 2.0 * np.pi)


def pose_error(x_des: Array, x_e: Array) -> Array:
    """x_des - x_e per row, the RPY differences wrapped (eq. 26's error)."""
    e = x_des - x_e
    e[:, 3:] = wrap(e[:, 3:])
    return e


def attitude_enu_flu(roll: Array, pitch: Array, yaw: Array) -> Array:
    """(n, 3) RPY of gR_f (ENU/FLU) from ATTITUDE's NED/FRD angles (:mod:`uavm_sitl.contracts.protocol.frames`)."""
    return np.column_stack((roll, -pitch, wrap(np.pi / 2.0 - yaw)))
