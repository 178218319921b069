"""Validated set-points: what may reach the :class:`~firmware_sim.vehicle.Vehicle`.

Everything a client sends (commands, offboard set-points, mission items,
end-effector set-points) passes one of the two checks here first, so no NaN,
no absurd position and no pose beyond the arm's reach ever reaches the
controllers:

- :func:`checked_setpoint`: a UAV position and yaw in {g} (ENU, m, rad),
  finite, within :data:`MAX_HORIZONTAL_M` of home and inside the altitude band.
- :class:`EndEffectorLimits`: an end-effector pose x_e^des in {f} (FLU, m, RPY
  rad, Section II), finite, reachable by the arm's inverse kinematics from the
  current joint angles within the joint limits, and away from singularities of
  the arm's Jacobian and of the RPY map T (eq. 8).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pinocchio as pin
from numpy.typing import NDArray

from firmware_sim.model import UavmModel, configuration, solve_arm_ik
from uavm_sitl.errors import ModelError, ProtocolError

Array = NDArray[np.float64]

#: Horizontal distance from home (m) a UAV set-point may be at.
MAX_HORIZONTAL_M = 1000.0
#: Altitude band above home (m) a UAV set-point may be in.
MIN_UP_M = -100.0
MAX_UP_M = 500.0
#: Smallest singular value of the arm Jacobian (LOCAL, m and rad per rad) accepted at a set-point.
MIN_ARM_SIGMA = 0.02
#: |pitch| of fR_e beyond which the RPY rate map T of eq. (8) is too close to singular (rad).
MAX_EE_PITCH = math.radians(80.0)


@dataclass(frozen=True)
class Target:
    """A validated UAV set-point: ENU position (m) relative to home and ENU yaw (rad, about +z, 0 = east)."""

    east: float
    north: float
    up: float
    yaw: float


def checked_setpoint(east: float, north: float, up: float, yaw: float) -> Target:
    """``Target`` of the given values, or ProtocolError saying why they are refused."""
    for name, value in (("east", east), ("north", north), ("altitude", up), ("yaw", yaw)):
        if not math.isfinite(value):
            raise ProtocolError(f"set-point {name} is not finite")
    if math.hypot(east, north) > MAX_HORIZONTAL_M:
        raise ProtocolError(f"set-point is {math.hypot(east, north):.0f} m from home (max {MAX_HORIZONTAL_M:.0f})")
    if not MIN_UP_M <= up <= MAX_UP_M:
        raise ProtocolError(f"set-point altitude {up:.1f} m outside [{MIN_UP_M:.0f}, {MAX_UP_M:.0f}] m above home")
    return Target(float(east), float(north), float(up), math.remainder(float(yaw), 2.0 * math.pi))


class EndEffectorLimits:
    """Checks an end-effector pose x_e^des in {f} against the arm's reach, joint limits and singularities."""

    def __init__(self, uavm: UavmModel) -> None:
        self._uavm = uavm
        self._data = uavm.create_data()

    def check(self, x_e: tuple[float, ...] | list[float], q_m_now: Array) -> Array:
        """``x_e`` as an array, or ProtocolError naming why it is refused.

        The inverse kinematics starts from the current joint angles ``q_m_now``, so
        the accepted pose is the one the compliance controller would move towards.
        """
        values = [float(v) for v in x_e]
        if len(values) != 6:
            raise ProtocolError(f"end-effector set-point needs 6 values (x, y, z, roll, pitch, yaw), got {len(values)}")
        names = ("x", "y", "z", "roll", "pitch", "yaw")
        for name, value in zip(names, values, strict=True):
            if not math.isfinite(value):
                raise ProtocolError(f"end-effector set-point {name} is not finite")
        if abs(values[4]) > MAX_EE_PITCH:
            raise ProtocolError(f"end-effector pitch {values[4]:.2f} rad beyond +-{MAX_EE_PITCH:.2f} (RPY singular)")
        pose = np.array(values)
        try:
            q_m = solve_arm_ik(self._uavm, pose, seed=np.asarray(q_m_now, dtype=float), tolerance=1e-8, max_iterations=60)
        except ModelError as exc:
            raise ProtocolError(f"end-effector set-point refused: {exc}") from None
        sigma = self._sigma_min(q_m)
        if sigma < MIN_ARM_SIGMA:
            raise ProtocolError(f"end-effector set-point refused: the arm is near a singularity there (sigma {sigma:.3f})")
        return pose

    def _sigma_min(self, q_m: Array) -> float:
        q = configuration(np.zeros(3), np.zeros(3), q_m)
        jac = pin.computeFrameJacobian(self._uavm.model, self._data, q, self._uavm.ee_frame_id, pin.LOCAL)[:, 6:]
        return float(np.linalg.svd(jac, compute_uv=False)[-1])
