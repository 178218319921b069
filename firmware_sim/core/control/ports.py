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
        self.port_energy_th += f_th * v_fz * dt
        self.port_energy_uav += float(tau_uav.dot(w_f)) * dt
        self.port_energy_m += float(tau_m.dot(qdot_m)) * dt
        self.port_energy_m_spring_damper += float(tau_m_spring_damper.dot(qdot_m)) * dt

    def snapshot(self) -> PortEnergies:
        """A copy of the current energies."""
        return PortEnergies(
            self.port_energy_th, self.port_energy_uav, self.port_energy_m, self.port_energy_m_spring_damper
        )
