"""Passivity observer / passivity controller, eqs. (22)-(25) (Hannaford & Ryu's PO/PC).

One :class:`PassivityPort` watches one power port (effort, flow) of the UAV
controller: the body-z port (f_th, v_f,z) or the rotational port (tau_uav, w_f).

    E_obs(k) = E_obs(k-1) - effort(k)^T flow(k) dT                 (22)-(23)
    D^pc(k)  = -(E_obs + E(0)) / (dT flow^T flow)  if E_obs < -E(0), else 0   (24)-(25)

The PC's own dissipation D^pc |flow|^2 dT is added back to E_obs, so after an
active step the observer sits exactly at -E(0) (unless D^pc hit its bound).

Set-point changes (PO_SP_CREDIT): a step of the UAV position set-point changes
the energy stored in the controller's virtual spring (f = -D_z D_r,p e_z is a
spring of stiffness D_z D_r,p), energy that comes from whoever moved the
set-point, not from a non-passive controller. :meth:`PassivityPort.credit`
adds that change to the budget, so the bound becomes -(E(0) + sum of the
spring-energy jumps), which is exact for the spring part. This is the same
accounting the paper uses for the compliance port, whose "initially stored
energy" (12.125 J) is the spring energy at the set-point step.

Which effort is observed is the PO_OBS_GRAV choice (docs/paper-claims.md, "Reading the paper"):
the caller passes the effort with or without the gravity compensation g_t,z / g_r;
the damping is always applied to the command actually sent.

D^pc is bounded by ``damping_max``: the explicit one-step dissipation is stable
only while D^pc dT / inertia < 2, and a flow close to zero would ask for an
unbounded gain to remove an energy deficit that is itself close to zero.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from firmware_sim.core.jit import kernel

Array = NDArray[np.float64]

_FLOW_EPS = 1e-12


@dataclass(slots=True)
class PortOutput:
    """Result of one PO/PC step (read-only by convention; not frozen, it is built every step)."""

    damping: float  # D^pc for this step (N*s/m or N*m*s/rad)
    observed_energy: float  # E_obs after this step (J)
    active: bool  # the PC applied damping in this step


# Layout of a port's packed state (PassivityPort.state), which the compiled step reads and advances.
INITIAL_ENERGY, DT, ENABLED, DAMPING_MAX, OBSERVED_ENERGY, BUDGET_CREDIT = range(6)


def _field(index: int, doc: str, kind: type = float) -> property:
    def get(self: PassivityPort) -> float:
        return kind(self.state[index])

    def set_(self: PassivityPort, value: float) -> None:
        self.state[index] = float(value)

    return property(get, set_, doc=doc)


class PassivityPort:
    """Observer state and controller law of one port (the law is :func:`observe_port`).

    Every field lives in ``state`` (six floats) so that the compiled step and this
    object share it; the attributes read and write it.
    """

    initial_energy = _field(INITIAL_ENERGY, "E(0) (J)")
    dt = _field(DT, "dT of the observer (s)")
    enabled = _field(ENABLED, "the PC may act", bool)
    damping_max = _field(DAMPING_MAX, "bound of D^pc (N s/m or N m s/rad)")
    observed_energy = _field(OBSERVED_ENERGY, "E_obs (J)")
    budget_credit = _field(BUDGET_CREDIT, "sum of the set-point credits (J)")

    def __init__(self, initial_energy: float, dt: float, enabled: bool, damping_max: float) -> None:
        self.state = np.array((initial_energy, dt, float(bool(enabled)), damping_max, 0.0, 0.0), dtype=float)

    @property
    def threshold(self) -> float:
        """Current budget E(0) + credits (J); the PC keeps E_obs >= -threshold."""
        return max(self.initial_energy + self.budget_credit, 0.0)

    def credit(self, energy: float) -> None:
        """Add ``energy`` (J, may be negative) stored into the port by a set-point change."""
        self.state[BUDGET_CREDIT] += float(energy)

    def update(self, effort: float | Array, flow: float | Array) -> PortOutput:
        """Observe one step of power ``-effort . flow`` and return the PC damping to apply to ``flow``."""
        if isinstance(effort, float) and isinstance(flow, float):
            return self.observe(float(effort * flow), float(flow * flow))
        return self.observe(float(np.dot(effort, flow)), float(np.dot(flow, flow)))

    def observe(self, power: float, flow_sq: float) -> PortOutput:
        """:meth:`update` for a caller that has computed ``effort . flow`` (W) and ``flow . flow`` itself."""
        damping = observe_port(self.state, power, flow_sq)
        return PortOutput(damping, float(self.state[OBSERVED_ENERGY]), damping > 0.0)


@kernel
def observe_port(state: Array, power: float, flow_sq: float) -> float:
    """Eqs. (22)-(25) for one step of ``power`` = effort . flow (W): advance E_obs in ``state``, return D^pc.

    ``flow_sq`` = flow . flow; the PC's own dissipation D^pc |flow|^2 dT is booked back into E_obs.
    """
    dt = state[DT]
    energy = state[OBSERVED_ENERGY] - power * dt
    damping = 0.0
    threshold = max(state[INITIAL_ENERGY] + state[BUDGET_CREDIT], 0.0)
    if state[ENABLED] != 0.0 and energy < -threshold and flow_sq > _FLOW_EPS:
        damping = min(-(energy + threshold) / (dt * flow_sq), state[DAMPING_MAX])
        energy += damping * flow_sq * dt
    state[OBSERVED_ENERGY] = energy
    return damping
