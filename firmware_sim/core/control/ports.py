"""Energy of the three control ports of eq. (8): (-xi_e, eta_th), (-xi_e, eta_uav), (-xi_e, eta_m).

``port_energy_X`` is the work the input eta_X has done on the UAV-M,
int eta_X^T xi_e dt (J). A port is passive when that work never exceeds the
energy initially stored in it (Section III; 12.125 J for Task 2's compliance
spring). By eq. (8), eta^T xi_e = tau_b^T xi_q, so the powers are computed from
the body inputs without inverting J_eq:

    eta_th^T xi_e  = f_th v_f,z
    eta_uav^T xi_e = tau_uav^T w_f
    eta_m^T xi_e   = tau_m^T qdot_m

The compliance port is reported twice: with the gravity compensation g_m
(what the arm's torque actually does) and with the spring-damper part alone,
which is what Theorem 1 bounds; counting g_m mixes in the gravitational work
of moving the arm's CoM.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from firmware_sim.core.jit import kernel

Array = NDArray[np.float64]


@dataclass
class PortEnergies:
    """Running port energies (J), advanced once per control step with the step's powers."""

    port_energy_th: float = 0.0
    port_energy_uav: float = 0.0
    port_energy_m: float = 0.0
    port_energy_m_spring_damper: float = 0.0

    def update(
        self,
        f_th: float,
        v_fz: float,
        tau_uav: Array,
        w_f: Array,
        tau_m: Array,
        tau_m_spring_damper: Array,
        qdot_m: Array,
        dt: float,
    ) -> None:
        th, uav, m, m_spring_damper = port_powers(f_th, v_fz, tau_uav, w_f, tau_m, tau_m_spring_damper, qdot_m)
        self.port_energy_th += th * dt
        self.port_energy_uav += uav * dt
        self.port_energy_m += m * dt
        self.port_energy_m_spring_damper += m_spring_damper * dt

    def snapshot(self) -> PortEnergies:
        """A copy of the current energies."""
        return PortEnergies(
            self.port_energy_th, self.port_energy_uav, self.port_energy_m, self.port_energy_m_spring_damper
        )


@kernel
def port_powers(
    f_th: float, v_fz: float, tau_uav: Array, w_f: Array, tau_m: Array, tau_m_spring_damper: Array, qdot_m: Array
) -> tuple[float, float, float, float]:
    """The powers (W) eta^T xi_e = tau_b^T xi_q of the three ports (eq. 8): th, uav, m and m's spring-damper part."""
    uav = tau_uav[0] * w_f[0] + tau_uav[1] * w_f[1] + tau_uav[2] * w_f[2]
    m = 0.0
    m_spring_damper = 0.0
    for i in range(6):
        m += tau_m[i] * qdot_m[i]
        m_spring_damper += tau_m_spring_damper[i] * qdot_m[i]
    return f_th * v_fz, uav, m, m_spring_damper
