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

from firmware_sim.core.jit import float_array, kernel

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


COMMAND_SIZE = 19  # tau_m (6), tau_spring_damper (6), eta_m (6), spring_energy


class ComplianceController:
    """Stateless PD in x_e coordinates mapped to joint torques (the law is :func:`compliance_law`)."""

    def __init__(self, gains: ComplianceGains) -> None:
        self.gains = gains
        self._gains_array = gains_array(gains)
        self._gains_of = gains

    def gains_array(self) -> Array:
        """(K_p, K_d, gravity compensation 0/1) as :func:`compliance_law` reads them; repacked when replaced."""
        if self._gains_of is not self.gains:
            self._gains_array = gains_array(self.gains)
            self._gains_of = self.gains
        return self._gains_array

    def update(self, x_e: Array, xdot_e: Array, x_des: Array, J_eq: Array, T: Array, g_m: Array) -> ComplianceCommand:
        out = np.empty(COMMAND_SIZE)
        f = float_array
        compliance_law(f(x_e), f(xdot_e), f(x_des), f(J_eq), f(T), f(g_m), self.gains_array(), out)
        return command_of(out)


def gains_array(gains: ComplianceGains) -> Array:
    """:class:`ComplianceGains` packed (13): K_p (6), K_d (6), gravity compensation (0 or 1)."""
    return np.array((*gains.K_p, *gains.K_d, float(gains.gravity_compensation)), dtype=float)


def command_of(out: Array) -> ComplianceCommand:
    """The :class:`ComplianceCommand` viewing a packed command (:data:`COMMAND_SIZE`)."""
    return ComplianceCommand(out[0:6], out[6:12], float(out[18]), out[12:18])


@kernel
def compliance_law(
    x_e: Array, xdot_e: Array, x_des: Array, J_eq: Array, T: Array, g_m: Array, gains: Array, out: Array
) -> None:
    """Eq. (26): tau_m = J_eq^T T^T (K_p (x_e^des - x_e) - K_d xdot_e) + g_m, into ``out`` (:data:`COMMAND_SIZE`).

    x_e, x_e^des: (m x3 in {f}, RPY rad x3); xdot_e (Lemma 2); ``gains``: :func:`gains_array`.
    The RPY differences are wrapped to (-pi, pi] (rotations.wrap_angle).
    """
    error = np.empty(6)
    for i in range(3):
        error[i] = x_des[i] - x_e[i]
        d = x_des[3 + i] - x_e[3 + i]
        error[3 + i] = atan2(sin(d), cos(d))
    energy = 0.0
    wrench = np.empty(6)
    for i in range(6):
        K_p_error = gains[i] * error[i]
        wrench[i] = K_p_error - gains[6 + i] * xdot_e[i]
        energy += error[i] * K_p_error
    compensated = gains[12] != 0.0
    for j in range(6):
        eta = 0.0
        for i in range(6):  # T^T wrench: dual to the twist xi_e in {f}
            eta += wrench[i] * T[i, j]
        out[12 + j] = eta
    for j in range(6):
        tau = 0.0
        for i in range(6):  # J_eq^T eta_m
            tau += out[12 + i] * J_eq[i, j]
        out[6 + j] = tau
        out[j] = tau + g_m[j] if compensated else tau
    out[18] = 0.5 * energy  # 1/2 e^T K_p e


def pose_error_values(x_des: list[float], x_e: list[float]) -> list[float]:
    """:func:`pose_error` on lists of floats (the wrap is rotations.wrap_angle, inlined)."""
    e0, e1, e2, e3, e4, e5 = map(sub, x_des, x_e)
    return [e0, e1, e2, atan2(sin(e3), cos(e3)), atan2(sin(e4), cos(e4)), atan2(sin(e5), cos(e5))]


def pose_error(x_des: Array, x_e: Array) -> Array:
    """x_des - x_e with the RPY differences wrapped to (-pi, pi]."""
    return np.array(pose_error_values(_floats(x_des), _floats(x_e)))


def _floats(x: Array) -> list[float]:
    return x.tolist() if isinstance(x, np.ndarray) else [float(c) for c in x]
