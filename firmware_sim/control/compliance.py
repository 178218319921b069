"""End-effector compliance controller in the fuselage frame, eq. (26).

    tau_m = J_eq^T T^T (K_p (x_e^des - x_e) - K_d xdot_e) + g_m        (26)

x_e and its set-point are expressed in {f} (m, and RPY in rad), so the
spring-damper is intrinsically passive on the port (-xi_e, eta_m) (Theorem 1):
its work on the system is bounded by the energy stored in the spring.
The orientation error is wrapped to (-pi, pi] per RPY component.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

Array = NDArray[np.float64]


@dataclass(frozen=True)
class ComplianceGains:
    K_p: Array  # (N/m x3, N*m/rad x3)
    K_d: Array  # (N*s/m x3, N*m*s/rad x3)
    gravity_compensation: bool

    @classmethod
    def from_params(cls, p: Mapping[str, float]) -> ComplianceGains:
        return cls(
            K_p=np.array([p["EE_KP_T"]] * 3 + [p["EE_KP_R"]] * 3),
            K_d=np.array([p["EE_KD_T"]] * 3 + [p["EE_KD_R"]] * 3),
            gravity_compensation=bool(p["EE_GRAV_COMP"]),
        )


@dataclass(frozen=True)
class ComplianceCommand:
    tau_m: Array  # N*m, joint torques sent to the arm
    tau_spring_damper: Array  # N*m, the spring-damper part alone (without g_m)
    spring_energy: float  # J, 1/2 e^T K_p e of the virtual spring


class ComplianceController:
    """Stateless PD in x_e coordinates mapped to joint torques."""

    def __init__(self, gains: ComplianceGains) -> None:
        self.gains = gains

    def update(self, x_e: Array, xdot_e: Array, x_des: Array, J_eq: Array, T: Array, g_m: Array) -> ComplianceCommand:
        error = pose_error(x_des, x_e)
        wrench = self.gains.K_p * error - self.gains.K_d * xdot_e
        tau_sd = J_eq.T @ (T.T @ wrench)
        tau_m = tau_sd + g_m if self.gains.gravity_compensation else tau_sd
        return ComplianceCommand(
            tau_m=tau_m,
            tau_spring_damper=tau_sd,
            spring_energy=0.5 * float(error @ (self.gains.K_p * error)),
        )


def pose_error(x_des: Array, x_e: Array) -> Array:
    """x_des - x_e with the RPY differences wrapped to (-pi, pi]."""
    error = x_des - x_e
    error[3:] = np.arctan2(np.sin(error[3:]), np.cos(error[3:]))
    return error


def spring_energy(K_p: Array, x_des: Array, x_e: Array) -> float:
    """Energy (J) stored in the compliance spring for the given set-point and pose."""
    error = pose_error(x_des, x_e)
    return 0.5 * float(error @ (K_p * error))
