"""Angles of the report: the pose error and ATTITUDE's angles in the simulator's frames.

Interface: :func:`pose_error` (eq. 26's error) and :func:`attitude_enu_flu` (ATTITUDE's NED/FRD angles ->
gR_f in ENU/FLU). Row-wise on (n, 3) arrays; no I/O. R from RPY, the RPY rates and wrapping are the shared
ones of :mod:`uavm_sitl.contracts.rotations`.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from uavm_sitl.contracts.rotations import wrap_pi_array

Array = NDArray[np.float64]


def pose_error(x_des: Array, x_e: Array) -> Array:
    """x_des - x_e per row, the RPY differences wrapped (eq. 26's error)."""
    e = x_des - x_e
    e[:, 3:] = wrap_pi_array(e[:, 3:])
    return e


def attitude_enu_flu(roll: Array, pitch: Array, yaw: Array) -> Array:
    """(n, 3) RPY of gR_f (ENU/FLU) from ATTITUDE's NED/FRD angles (:mod:`uavm_sitl.contracts.protocol.frames`)."""
    return np.column_stack((roll, -pitch, wrap_pi_array(np.pi / 2.0 - yaw)))
