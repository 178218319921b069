"""One control step of the UAV-M: sense -> control -> environment -> dynamics. No I/O, no clock.

The vehicle owns the plant state (q, v), the three controllers, the PO/PC ports,
the port-energy meters and the environment. :meth:`Vehicle.step` applies one
set-point for one dT and returns everything the step computed, for telemetry
and recording. The node (a later process) and the scenario runner wrap this
class; neither the controllers nor the dynamics know about them.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from uavm_sitl.errors import SimulationError

from firmware_sim.control.compliance import ComplianceController, ComplianceGains
from firmware_sim.control.passivity import PassivityPort
from firmware_sim.control.ports import PortEnergies
from firmware_sim.control.uav import UavCommand, UavController, UavGains, UavSetpoint, UavState, z_spring_energy
from firmware_sim.dynamics import DragCoefficients, Dynamics
from firmware_sim.environment import Environment, make_environment
from firmware_sim.kinematics import Sensed, sense
from firmware_sim.model import X_E_INITIAL, UavmModel, configuration, solve_arm_ik
from firmware_sim.rotations import mat3_T_vec

Array = NDArray[np.float64]


@dataclass(frozen=True)
class VehicleSetpoint:
    """UAV position/yaw in {g} and end-effector pose x_e^des in {f} (m, rad)."""

    uav: UavSetpoint
    x_e: Array


@dataclass(slots=True)
class StepRecord:
    """Everything one step computed; the state is the one at the start of the step (time ``t``).

    Read-only by convention (not frozen: a frozen dataclass costs microseconds per step to build).
    """

    t: float
    sensed: Sensed
    uav: UavCommand
    f_th: float  # N, thrust sent (after the PC)
    tau_uav: Array  # N*m, torque sent (after the PC)
    tau_m: Array  # N*m, joint torques sent
    spring_energy: float  # J, energy in the compliance spring
    D_z_pc: float
    D_w_pc: float
    E_obs_z: float  # J
    E_obs_w: float  # J
    pc_z_active: bool
    pc_w_active: bool
    contact_force: Array  # N, {g}, the environment's force on {e}
    ports: PortEnergies  # J, after this step (a snapshot)
    eta_m: Array  # (N x3, N*m x3) compliance wrench on {e} in {f} (eq. 26, without g_m)


class Vehicle:
    """The simulated UAV-M with its onboard controllers."""

    def __init__(
        self,
        uavm: UavmModel,
        params: Mapping[str, float],
        environment: str = "none",
        position: Array | None = None,
        rpy: Array | None = None,
        x_e: Array = X_E_INITIAL,
    ) -> None:
        self.uavm = uavm
        self.dt = float(params["SIM_DT"])
        drag = DragCoefficients(params["SIM_DRAG_XY"], params["SIM_DRAG_Z"], params["SIM_DRAG_ROT"])
        rotor = np.array([params["SIM_ROTOR_J_SH"]] * 4 + [params["SIM_ROTOR_J_WR"]] * 2)
        self.dynamics = Dynamics(
            uavm, drag, gravity=params["SIM_GRAVITY"], rotor_inertia=rotor, joint_damping=params["SIM_JOINT_DAMP"]
        )
        self.data = self.dynamics.model.createData()
        self._model, self._ee_frame_id, self._mass = self.dynamics.model, uavm.ee_frame_id, uavm.total_mass
        self.q = configuration(
            np.zeros(3) if position is None else position,
            np.zeros(3) if rpy is None else rpy,
            solve_arm_ik(uavm, np.asarray(x_e, dtype=float)),
        )
        self.v = np.zeros(uavm.nv)
        self.time = 0.0
        self.step_count = 0
        self.observe_gravity = bool(params["PO_OBS_GRAV"])
        self.credit_setpoints = bool(params["PO_SP_CREDIT"])

        self.uav_controller = UavController(UavGains.from_params(params))
        self.compliance = ComplianceController(ComplianceGains.from_params(params))
        pc_dt = params["PO_DT"] or self.dt
        self.port_z = PassivityPort(params["PO_EZ0"], pc_dt, bool(params["PC_Z_EN"]), params["PC_Z_DMAX"])
        self.port_w = PassivityPort(params["PO_EW0"], pc_dt, bool(params["PC_W_EN"]), params["PC_W_DMAX"])
        self.ports = PortEnergies()

        sensed = self.sense()
        self.environment: Environment = make_environment(environment, params, sensed.r_e)
        self.uav_controller.reset(self._uav_state(sensed))
        self._uav_setpoint = sensed.r_f.copy()  # before any set-point, the vehicle holds where it is
        self._uav_setpoint_values = self._uav_setpoint.tolist()

    def sense(self) -> Sensed:
        return sense(self._model, self._ee_frame_id, self.data, self.q, self.v)

    def _uav_state(self, s: Sensed) -> UavState:
        # positional, in field order: r_f, R_f, phi_f, v_f, w_f, mass, com_f, g_tz, g_r
        gravity = s.gravity
        return UavState(s.r_f, s.R_f, s.phi_f, s.v_f, s.w_f, self._mass, s.com_f, gravity.item(2), gravity[3:6])

    def _credit_setpoint_change(self, s: Sensed, position: Array) -> None:
        # fast path of np.array_equal(position, self._uav_setpoint) (the nesting of tolist() encodes the shape)
        if isinstance(position, np.ndarray) and position.tolist() == self._uav_setpoint_values:
            return
        if np.array_equal(position, self._uav_setpoint):
            return
        if self.credit_setpoints:
            gains = self.uav_controller.gains
            before = z_spring_energy(gains, s.r_f - self._uav_setpoint)
            after = z_spring_energy(gains, s.r_f - position)
            self.port_z.credit(after - before)
        self._uav_setpoint = np.array(position, dtype=float)
        self._uav_setpoint_values = self._uav_setpoint.tolist()

    def step(self, setpoint: VehicleSetpoint) -> StepRecord:
        """Advance the vehicle by one control period dT under ``setpoint``."""
        dt = self.dt
        s = sense(self._model, self._ee_frame_id, self.data, self.q, self.v)
        self._credit_setpoint_change(s, setpoint.uav.position)
        uav = self.uav_controller.update(self._uav_state(s), setpoint.uav, dt)
        gravity = s.gravity.tolist()
        _, _, v_fz, w0, w1, w2 = s.xi_q[:6].tolist()  # V_f = (v_f, w_f)

        # body-z port (f_th, v_f,z), eq. (24)
        g_tz = 0.0 if self.observe_gravity else gravity[2]
        z = self.port_z.observe((uav.f_th - g_tz) * v_fz, v_fz * v_fz)
        f_th = uav.f_th - z.damping * v_fz

        # rotational port (tau_uav, w_f), eq. (25)
        g0, g1, g2 = (0.0, 0.0, 0.0) if self.observe_gravity else gravity[3:6]
        t0, t1, t2 = uav.tau_uav.tolist()
        w = self.port_w.observe((t0 - g0) * w0 + (t1 - g1) * w1 + (t2 - g2) * w2, w0 * w0 + w1 * w1 + w2 * w2)
        D_w_pc = w.damping
        tau_uav_values = (t0 - D_w_pc * w0, t1 - D_w_pc * w1, t2 - D_w_pc * w2)

        arm = self.compliance.update(s.x_e, s.xdot_e, setpoint.x_e, s.J_eq, s.T, s.gravity[6:])
        tau_b = np.array((0.0, 0.0, f_th, *tau_uav_values, *arm.tau_m.tolist()))  # (0, 0, f_th, tau_uav, tau_m)
        tau_uav = tau_b[3:6]
        self.ports.update(f_th, v_fz, tau_uav, s.w_f, arm.tau_m, arm.tau_spring_damper, s.qdot_m, dt)

        contact = self.environment.force(s.r_e, s.v_e_world)
        ee_wrench = np.array((*mat3_T_vec(s.R_e.tolist(), contact.tolist()), 0.0, 0.0, 0.0))  # (eR_g f, 0)
        q, v = self.dynamics.step(self.q, self.v, tau_b, ee_wrench, dt)
        if not _all_finite(q.tolist() + v.tolist()):
            raise SimulationError(f"non-finite state at t = {self.time:.3f} s; the run diverged")

        # positional, in field order (keyword matching costs ~0.5 us for 15 fields)
        record = StepRecord(
            self.time,  # t
            s,  # sensed
            uav,
            f_th,
            tau_uav,
            arm.tau_m,
            arm.spring_energy,
            z.damping,  # D_z_pc
            w.damping,  # D_w_pc
            z.observed_energy,  # E_obs_z
            w.observed_energy,  # E_obs_w
            z.active,  # pc_z_active
            w.active,  # pc_w_active
            contact,  # contact_force
            self.ports.snapshot(),  # ports
            arm.eta_m,
        )
        self.q, self.v = q, v
        self.step_count += 1
        self.time = self.step_count * dt
        return record


def _all_finite(values: list[float]) -> bool:
    """np.all(np.isfinite(values)), without numpy's reduction overhead on short vectors."""
    return all(map(math.isfinite, values))
