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
from math import atan2, cos, sin
from operator import sub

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


@dataclass(slots=True)
class ComplianceCommand:  # read-only by convention (not frozen: built every step)
    tau_m: Array  # N*m, joint torques sent to the arm
    tau_spring_damper: Array  # N*m, the spring-damper part alone (without g_m)
    spring_energy: float  # J, 1/2 e^T K_p e of the virtual spring
    eta_m: Array  # (N x3, N*m x3), the spring-damper wrench T^T (K_p e - K_d xdot_e) on {e}, in {f}


class ComplianceController:
    """Stateless PD in x_e coordinates mapped to joint torques."""

    def __init__(self, gains: ComplianceGains) -> None:
        self.gains = gains

    def update(self, x_e: Array, xdot_e: Array, x_des: Array, J_eq: Array, T: Array, g_m: Array) -> ComplianceCommand:
        gains = self.gains
        error = np.array(pose_error_values(_floats(x_des), x_e.tolist()))
        K_p_error = gains.K_p * error
        wrench = K_p_error - gains.K_d * xdot_e
        eta_m = wrench.dot(T)  # T^T wrench: dual to the twist xi_e in {f}
        tau_spring_damper = eta_m.dot(J_eq)  # J_eq^T eta_m
        tau_m = tau_spring_damper + g_m if gains.gravity_compensation else tau_spring_damper
        spring_energy = 0.5 * float(error.dot(K_p_error))  # 1/2 e^T K_p e
        return ComplianceCommand(tau_m, tau_spring_damper, spring_energy, eta_m)


def pose_error_values(x_des: list[float], x_e: list[float]) -> list[float]:
    """:func:`pose_error` on lists of floats (the wrap is rotations.wrap_angle, inlined)."""
    e0, e1, e2, e3, e4, e5 = map(sub, x_des, x_e)
    return [e0, e1, e2, atan2(sin(e3), cos(e3)), atan2(sin(e4), cos(e4)), atan2(sin(e5), cos(e5))]


def pose_error(x_des: Array, x_e: Array) -> Array:
    """x_des - x_e with the RPY differences wrapped to (-pi, pi]."""
    return np.array(pose_error_values(_floats(x_des), _floats(x_e)))


def _floats(x: Array) -> list[float]:
    return x.tolist() if isinstance(x, np.ndarray) else [float(c) for c in x]
