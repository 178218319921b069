"""One control step of the UAV-M: sense -> control -> environment -> dynamics. No I/O, no clock.

The vehicle owns the plant state (q, v), the three controllers, the PO/PC ports,
the port-energy meters and the environment. :meth:`Vehicle.step` applies one
set-point for one dT and returns everything the step computed, for telemetry
and recording. The node (firmware_sim.io.node) and the scenario runner wrap this
class; neither the controllers nor the dynamics know about them.

Ground and arming (the node's ``--start ground``; the paper's scenarios use neither):

- ``Vehicle(..., ground=True)`` adds the plane z = 0 of {g} under the landing gear
  (:mod:`firmware_sim.core.ground`); its wrench enters the dynamics as a fuselage wrench.
  ``start="ground"`` rests the vehicle on its gear at static equilibrium with the arm
  stowed (:data:`~firmware_sim.core.arm_poses.X_E_STOWED`); ``start="hover"`` places it in the air.
- ``VehicleSetpoint.armed = False`` stops the rotor: f_th = 0 and tau_uav = 0. The arm is
  powered separately and keeps holding x_e. While disarmed the UAV controller is reset
  every step (w_f^ref = w_f, empty integral: arming is bumpless) and the z and omega
  ports are not observed: no power crosses them (their effort is zero), so E_obs holds
  and D^pc = 0 (observing the gravity-free effort -g_t,z v_f,z of PO_OBS_GRAV = 0 on a
  parked vehicle would book energy that no controller exchanged).
- While armed and any gear point touches the ground, the controller's integrators (the
  position integral of eq. 19 and w_f^ref of eq. 17) are held: the gear closes the loop
  they integrate around, so they would wind up against it (PX4 freezes its integrators
  on maybe-landed likewise). The proportional paths act as usual.

Sensing (``SIM_SENSED``):

- 0, ideal (the paper's assumption, and the default of the registry): the controllers read
  the true state, one :func:`sense` per step. ``sample_sensors=True`` (the node's) still
  samples exact, noise-free sensor readings for telemetry.
- 1, the sensed chain (:mod:`firmware_sim.core.sensing`): the sensors measure the truth,
  the estimator fuses them, and the controllers and the passivity observers read the
  estimate (``StepRecord.sensed`` is their view); the environment, the ground and the
  port-energy meters act on the truth (``StepRecord.truth``).

Actuators and model knowledge (issue 12):

- ``SIM_SENSED = 0`` (the paper's assumption) builds no actuator model: the plant gets the
  commands (f_th, tau_uav after the PC, tau_m) exactly, the step costs what it always did and
  ``--replay`` stays byte-identical. ``SIM_SENSED = 1`` sends them through
  :class:`~firmware_sim.core.actuators.Actuators` (delay, rotor lag, limits at their
  defaults). StepRecord keeps both: ``f_th``, ``tau_uav``, ``tau_m`` are what was commanded,
  ``*_applied`` what acted. The PO then observes the applied effort and the port energies
  count the applied inputs (the work actually done on the UAV-M); see :meth:`Vehicle._actuate`.
- The controllers' mass, CoM and g(q) are the plant's unless ``CTRL_PAYLOAD_M`` /
  ``CTRL_GRAVITY`` differ from the plant's payload (``SIM_PAYLOAD_*``) and gravity; then
  :class:`~firmware_sim.core.knowledge.ControllerModel` supplies them (and only then costs a step).
  ``StepRecord.sensed`` is the controllers' view; the truth is ``StepRecord.truth`` with the sensed chain.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Literal

import numpy as np
from numpy.typing import NDArray

from firmware_sim.core.actuators import ActuatorParams, Actuators
from firmware_sim.core.arm_poses import NOMINAL_ARM_Q, STOWED_ARM_Q, X_E_INITIAL, X_E_STOWED
from firmware_sim.core.control.compliance import ComplianceController, ComplianceGains
from firmware_sim.core.control.passivity import PassivityPort, PortOutput
from firmware_sim.core.control.ports import PortEnergies, port_powers
from firmware_sim.core.control.uav import UavCommand, UavController, UavGains, UavSetpoint, UavState, z_spring_energy
from firmware_sim.core.control.uav import command_of as uav_command_of
from firmware_sim.core.dynamics import DragCoefficients, Dynamics
from firmware_sim.core.environment import KIND_CODES, Environment, make_environment
from firmware_sim.core.estimation.status import EstimatorStatus
from firmware_sim.core.ground import GearContact, GearParams, Ground, rest_pose
from firmware_sim.core.kinematics import SENSED_SIZE, Sensed, pinocchio_terms, sense
from firmware_sim.core.knowledge import ControllerModel, controller_model
from firmware_sim.core.model import (
    ARM_LINK_RADIUS,
    ARM_OUTLINE_FRAMES,
    Payload,
    UavmModel,
    arm_lowest_point,
    arm_outline_world,
    configuration,
    model_mass,
    solve_arm_ik,
    uav_pose,
)
from firmware_sim.core.sensing import SensedChain
from firmware_sim.core.sensors.readings import FailureMode, SensorKind, SensorReadings, Vec3
from firmware_sim.core.step_kernel import (
    ARM_COMMAND,
    COMMANDED,
    CONTACT,
    EE_WRENCH,
    IN_FLAGS,
    IN_MODEL_TERMS,
    IN_SCALARS,
    IN_SETPOINT,
    INPUTS_SIZE,
    OUT_SIZE,
    OWN_MODEL,
    PC,
    PORTS,
    SENSED_OUT_SIZE,
    TAU,
    TAU_B,
    UAV_COMMAND,
    advance,
    all_finite,
    ideal_step,
    sensed_step,
)
from firmware_sim.core.truth import TruthState, sensor_truth, specific_force, true_kinematics, true_state
from uavm_sitl.contracts.errors import ScenarioError, SimulationError
from uavm_sitl.contracts.geodesy import HOME_ALT_AMSL_M
from uavm_sitl.contracts.rotations import mat3_T_vec, quaternion_rows

Array = NDArray[np.float64]

StartKind = Literal["hover", "ground"]
START_KINDS: tuple[StartKind, ...] = ("hover", "ground")
GROUND_MAX_DT = 1e-3  # s: the GND_*/GEAR_* bounds keep the contact stable up to this step (firmware_sim/core/ground.py)


@dataclass(frozen=True)
class VehicleSetpoint:
    """UAV position/yaw in {g} and end-effector pose x_e^des in {f} (m, rad); ``armed``: the rotor runs."""

    uav: UavSetpoint
    x_e: Array
    armed: bool = True


@dataclass(slots=True)
class StepRecord:
    """Everything one step computed; the state is the one at the start of the step (time ``t``).

    Read-only by convention (not frozen: a frozen dataclass costs microseconds per step to build).
    """

    t: float
    sensed: Sensed
    uav: UavCommand
    f_th: float  # N, thrust commanded (after the PC)
    tau_uav: Array  # N*m, torque commanded (after the PC)
    tau_m: Array  # N*m, joint torques commanded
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
    ground_wrench: Array  # (N x3, N*m x3) the ground's body wrench on {f} about its origin, in {f}
    gear_contact: bool  # some gear point touches the ground (weight on gear)
    gear_force: float  # N, sum of the gear's normal forces
    arm_clearance: float  # m, the arm's lowest point above the ground; inf without a ground or when far above it
    armed: bool  # the rotor ran in this step
    truth: TruthState | None = None  # the true state with the sensed chain; None when ideal (``sensed`` is the truth)
    readings: SensorReadings | None = None  # this step's sensor samples; None when ideal without sample_sensors
    estimator: EstimatorStatus | None = None  # the estimator's health with the sensed chain; None when ideal
    # What the plant got (firmware_sim.core.actuators; SIM_SENSED = 1): the commanded f_th, tau_uav,
    # tau_m above after delay, lag and limits. The ideal path (SIM_SENSED = 0) passes the commands themselves.
    f_th_applied: float = math.nan  # N
    tau_uav_applied: Array | None = None  # N*m
    tau_m_applied: Array | None = None  # N*m
    packed: Array | None = None  # the compiled ideal step's output vector (step_kernel offsets); None otherwise


class Vehicle:
    """The simulated UAV-M with its onboard controllers."""

    def __init__(
        self,
        uavm: UavmModel,
        params: Mapping[str, float],
        environment: str = "none",
        position: Array | None = None,
        rpy: Array | None = None,
        x_e: Array | None = None,
        ground: bool = False,
        start: StartKind = "hover",
        home_alt_amsl_m: float = HOME_ALT_AMSL_M,
        sample_sensors: bool = False,
    ) -> None:
        """Build the vehicle at rest at its start pose.

        ``ground``: the plane z = 0 of {g} under the landing gear (GEAR_*, GND_* parameters);
        without it (the default) only the environment touches the vehicle.
        ``start="hover"``: {f} at ``position`` (m, {g}; default the origin, or SIM_HOVER_ALT above
        the ground with ``ground``) with attitude ``rpy`` and the arm at ``x_e`` (default
        X_E_INITIAL); with ``ground`` the gear and the arm must be above the ground.
        ``start="ground"`` (needs ``ground``): resting on the gear at static equilibrium, the arm
        stowed at X_E_STOWED; ``position`` is the point of the ground under {f} (its z must be 0),
        ``rpy`` may only give the yaw, and ``x_e`` must be None (or X_E_STOWED).
        ``home_alt_amsl_m``: the altitude of the origin of {g} above mean sea level (m), which
        the barometer measures from; ``sample_sensors``: sample exact sensor readings when ideal.
        Raises ScenarioError for an unknown or inconsistent start.
        """
        self.uavm = uavm
        self.dt = float(params["SIM_DT"])
        drag = DragCoefficients(params["SIM_DRAG_XY"], params["SIM_DRAG_Z"], params["SIM_DRAG_ROT"])
        rotor = np.array([params["SIM_ROTOR_J_SH"]] * 4 + [params["SIM_ROTOR_J_WR"]] * 2)
        payload = Payload.from_params(params)
        self.dynamics = Dynamics(
            uavm,
            drag,
            gravity=params["SIM_GRAVITY"],
            rotor_inertia=rotor,
            joint_damping=params["SIM_JOINT_DAMP"],
            payload=payload if payload.mass > 0.0 else None,
        )
        self.data = self.dynamics.model.createData()
        self._model, self._ee_frame_id = self.dynamics.model, uavm.ee_frame_id
        # the controllers' model data (firmware_sim.core.knowledge): the plant's unless they differ
        self.knowledge: ControllerModel | None = controller_model(uavm, params)
        self._mass = model_mass(self._model) if self.knowledge is None else self.knowledge.mass
        # SIM_SENSED = 0 is the paper's ideal actuation: no actuator model at all, the commands reach the plant as they are
        self.actuators: Actuators | None = (
            Actuators(ActuatorParams.from_params(params), self.dt) if params["SIM_SENSED"] else None
        )
        if start not in START_KINDS:
            raise ScenarioError(f"unknown start {start!r}; choose one of {', '.join(START_KINDS)}")
        if ground and self.dt > GROUND_MAX_DT:
            raise ScenarioError(f"the ground contact needs SIM_DT <= {GROUND_MAX_DT} s, got {self.dt}")
        self.ground: Ground | None = Ground(GearParams.from_params(params)) if ground else None
        if start == "ground":
            self.q = _ground_start(uavm, params, self.ground, position, rpy, x_e)
        else:
            if position is None and ground:
                position = np.array((0.0, 0.0, params["SIM_HOVER_ALT"]))
            x_e = X_E_INITIAL if x_e is None else np.asarray(x_e, dtype=float)
            seed = STOWED_ARM_Q if np.allclose(x_e, X_E_STOWED) else NOMINAL_ARM_Q
            self.q = configuration(
                np.zeros(3) if position is None else position,
                np.zeros(3) if rpy is None else rpy,
                solve_arm_ik(uavm, x_e, seed=seed),
            )
            if self.ground is not None:
                _check_above_ground(uavm, self.ground, self.q)
        self._arm_outline, self._arm_reach = _arm_outline_points(uavm)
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
        self._energies = np.zeros(4)  # J: the port energies (PortEnergies order), advanced by every step

        self.sensing = bool(params["SIM_SENSED"])
        self._truth_data = self._model.createData()
        self._gravity = float(params["SIM_GRAVITY"])
        start_truth = true_state(self._model, self._truth_data, self._ee_frame_id, self.q, self.v)
        self._specific_force: Vec3 = specific_force(np.zeros(uavm.nv), self.v, start_truth.R_f, self._gravity)
        self.chain: SensedChain | None = None
        if self.sensing or sample_sensors:
            truth = sensor_truth(0.0, start_truth, self._specific_force)
            quaternion = tuple(self.q[3:7].tolist())
            self.chain = SensedChain(params, self.dt, home_alt_amsl_m, truth, quaternion, estimate=self.sensing)  # type: ignore[arg-type]

        # The ideal step runs as one compiled call (step_kernel.ideal_step), the sensed one's control part too
        # (step_kernel.sensed_step); False runs the same laws one by one from Python (the tests compare the two).
        self.fused = True
        # buffers of the compiled ideal step
        # (views of one array: the compiled sensed step takes them packed, step_kernel.IN_*)
        self._inputs = inputs = np.zeros(INPUTS_SIZE)
        # armed, gear contact, PO_OBS_GRAV, the controllers' own model, actuated
        self._flags = inputs[IN_FLAGS:IN_SCALARS]
        self._flags[OWN_MODEL] = 0.0 if self.knowledge is None else 1.0
        self._scalars = inputs[IN_SCALARS:INPUTS_SIZE]
        self._scalars[:] = (self.dt, self._mass)
        self._targets = inputs[IN_SETPOINT:IN_FLAGS]  # r_f^des, yaw, x_e^des
        self._model_terms_buffer = inputs[IN_MODEL_TERMS:IN_SETPOINT]  # the controllers' own g(q), ^f r_CoM/f
        self._constants_of: tuple[object, ...] = ()  # the arrays packed in _constants (step_kernel.C_*)
        self._constants = np.zeros(0)
        self._environment_of: Environment | None = None
        self._environment_packed: tuple[int, Array] = (0, np.zeros(6))

        sensed = self.sense()
        self.environment: Environment = make_environment(environment, params, sensed.r_e)
        self.uav_controller.reset(self._uav_state(sensed, *self._model_terms(sensed, self.q)))
        self._uav_setpoint = sensed.r_f.copy()  # before any set-point, the vehicle holds where it is
        self._uav_setpoint_values = self._uav_setpoint.tolist()

    def sense(self) -> Sensed:
        """The controllers' view of the current state: the truth when ideal, the estimate with the sensed chain."""
        if self.sensing and self.chain is not None:
            q, v = self.chain.controller_state()
            return sense(self._model, self._ee_frame_id, self.data, q, v)
        return sense(self._model, self._ee_frame_id, self.data, self.q, self.v)

    def inject_failure(self, kind: SensorKind, mode: FailureMode) -> None:
        """Inject (or clear, with FailureMode.OK) a failure of one sensor; ValueError without sensors."""
        if self.chain is None:
            raise ValueError("this vehicle samples no sensors")
        self.chain.sensors.inject(kind, mode)

    def _arm_clearance(self, z_f: float, R_f_row_z: Vec3, z_e: float, data: object) -> float:
        """m: the arm's lowest point above the ground (capsules of ARM_LINK_RADIUS), inf when out of reach.

        From this step's true kinematics: the height of {f}, the third row of gR_f, the
        height of {e} and the joint placements ``data.oMi`` of the truth.
        """
        if z_f > self._arm_reach:
            return math.inf
        outline = self._arm_outline
        lowest = z_e if outline.tool else math.inf
        if outline.on_fuselage:
            R20, R21, R22 = R_f_row_z
            for x, y, z in outline.on_fuselage:
                lowest = min(lowest, z_f + R20 * x + R21 * y + R22 * z)
        oMi = data.oMi  # type: ignore[attr-defined]
        for joint in outline.joint_origins:
            lowest = min(lowest, oMi[joint].translation.item(2))
        for joint, point in outline.elsewhere:
            lowest = min(lowest, float(oMi[joint].act(point)[2]))
        return lowest - ARM_LINK_RADIUS

    def _clearance(self, s: Sensed, truth: TruthState | None) -> float:
        if truth is None:
            return self._arm_clearance(s.r_f.item(2), tuple(s.R_f[2].tolist()), s.r_e.item(2), self.data)
        return self._arm_clearance(truth.r_f[2], truth.R_f[2], truth.r_e[2], self._truth_data)

    def _meter(
        self, f_th: float, tau_uav: Array, tau_m: Array, tau_m_spring_damper: Array, s: Sensed, truth: TruthState | None
    ) -> None:
        """Book the ports' work (eq. 8) with the applied efforts and the true flows (the controllers' view when ideal)."""
        if truth is None:
            v_fz, w_f, qdot_m = s.v_f.item(2), s.w_f, s.qdot_m
        else:  # what really moves: the free-flyer's velocity is the body twist of {f}, then the joint rates
            v = self.v
            v_fz, w_f, qdot_m = v.item(2), v[3:6], v[6:]
        powers = port_powers(f_th, v_fz, tau_uav, w_f, tau_m, tau_m_spring_damper, qdot_m)
        energies, dt = self._energies, self.dt
        for i, power in enumerate(powers):
            energies[i] += power * dt

    @property
    def ports(self) -> PortEnergies:
        """The port energies of eq. (8) so far (J), a snapshot."""
        return PortEnergies(*self._energies.tolist())

    def _uav_state(self, s: Sensed, gravity: Array, com_f: Array) -> UavState:
        # positional, in field order: r_f, R_f, phi_f, v_f, w_f, mass, com_f, g_tz, g_r
        return UavState(s.r_f, s.R_f, s.phi_f, s.v_f, s.w_f, self._mass, com_f, gravity.item(2), gravity[3:6])

    def _model_terms(self, s: Sensed, q: Array) -> tuple[Array, Array]:
        """(g(q), ^f r_CoM/f) as the controllers know them: the plant's, or their own model's at ``q``.

        ``q`` is the configuration the controllers believe (the estimate's with the sensed chain).
        """
        if self.knowledge is None:
            return s.gravity, s.com_f
        return self.knowledge.terms(q, s.r_f, s.R_f)

    def _credit_setpoint_change(self, r_f: Array, position: Array) -> None:
        # fast path of np.array_equal(position, self._uav_setpoint) (the nesting of tolist() encodes the shape)
        if isinstance(position, np.ndarray) and position.tolist() == self._uav_setpoint_values:
            return
        if np.array_equal(position, self._uav_setpoint):
            return
        if self.credit_setpoints:
            gains = self.uav_controller.gains
            before = z_spring_energy(gains, r_f - self._uav_setpoint)
            after = z_spring_energy(gains, r_f - position)
            self.port_z.credit(after - before)
        self._uav_setpoint = np.array(position, dtype=float)
        self._uav_setpoint_values = self._uav_setpoint.tolist()

    def _actuate(
        self, uav: UavCommand, tau_m: Array, gravity: list[float], v_fz: float, w_f: Vec3, armed: bool
    ) -> tuple[float, Array, PortOutput, PortOutput, Array]:
        """PO/PC and the actuators (SIM_SENSED = 1): (f_th, tau_uav commanded, z port, w port, tau_b applied).

        The observers (eqs. 22-23) book the power the *applied* effort exchanges with the plant
        at the port: the controller knows its actuators (their delay, lag and limits are its own
        parameters; a real one would also measure rotor speed), so it knows what acts. Only then
        can the PO see the energy that a delay or a lag creates out of a passive law (a delayed
        damper pushes with the velocity of N steps ago). In a step, the PC decides on the power of
        what would act without this step's damping (:meth:`Actuators.preview_rotor`); afterwards the
        observer books what did act instead of the PC's assumed D^pc |flow|^2: a damping that is
        delayed or lagged is booked when it reaches the plant (the PC may meanwhile dissipate a
        little more than the deficit: conservative). Without delay, lag or saturation this is
        exactly the ideal path's bookkeeping.
        """
        actuators = self.actuators
        assert actuators is not None
        w0, w1, w2 = w_f
        t0, t1, t2 = uav.tau_uav.tolist()
        if armed:
            g_tz, g0, g1, g2 = (0.0, 0.0, 0.0, 0.0) if self.observe_gravity else gravity[2:6]
            p_f, p0, p1, p2 = actuators.preview_rotor((uav.f_th, t0, t1, t2))
            z_sq, w_sq = v_fz * v_fz, w0 * w0 + w1 * w1 + w2 * w2
            z = self.port_z.observe((p_f - g_tz) * v_fz, z_sq)
            w = self.port_w.observe((p0 - g0) * w0 + (p1 - g1) * w1 + (p2 - g2) * w2, w_sq)
            D_z, D_w = z.damping, w.damping
            command = (uav.f_th - D_z * v_fz, t0 - D_w * w0, t1 - D_w * w1, t2 - D_w * w2)
        else:  # rotor stopped: no power crosses either port, the observers hold
            z = PortOutput(0.0, self.port_z.observed_energy, False)
            w = PortOutput(0.0, self.port_w.observed_energy, False)
            command = (0.0, 0.0, 0.0, 0.0)
        (f, a0, a1, a2), joints = actuators.apply(command, tau_m.tolist(), armed)
        if armed:  # book what acted instead of the preview's power and the PC's assumed D^pc |flow|^2
            port_z, port_w = self.port_z, self.port_w
            port_z.observed_energy -= ((f - p_f) * v_fz + D_z * z_sq) * port_z.dt
            port_w.observed_energy -= ((a0 - p0) * w0 + (a1 - p1) * w1 + (a2 - p2) * w2 + D_w * w_sq) * port_w.dt
            z.observed_energy, w.observed_energy = port_z.observed_energy, port_w.observed_energy
        _, c0, c1, c2 = command
        packed = np.array((0.0, 0.0, f, a0, a1, a2, *joints, c0, c1, c2))  # one allocation: tau_b, then tau_uav
        return command[0], packed[12:15], z, w, packed[:12]

    def _environment_arrays(self) -> tuple[int, Array]:
        """(kind code, packed parameters) of the environment for the compiled step, repacked when replaced."""
        environment = self.environment
        if self._environment_of is not environment:
            self._environment_packed = (KIND_CODES[environment.kind], environment.array())
            self._environment_of = environment
        return self._environment_packed

    def _advance(self, a: Array) -> tuple[Array, Array]:
        """(q, v) after dT under the acceleration ``a`` (semi-implicit Euler, q on its manifold).

        SimulationError when the new state is not finite: nothing non-finite replaces the old one.
        """
        nv = self.uavm.nv
        v_next, dq = np.empty(nv), np.empty(nv)
        finite = advance(self.v, a, self.dt, v_next, dq)
        q_next = self.dynamics.integrate(self.q, dq) if finite else self.q
        if not (finite and all_finite(q_next)):
            raise SimulationError(f"non-finite state at t = {self.time:.3f} s; the run diverged")
        return q_next, v_next

    def _set_inputs(self, setpoint: VehicleSetpoint, gear: GearContact) -> Array:
        """The compiled step's flags (armed, gear contact, PO_OBS_GRAV) and targets for ``setpoint``; the targets."""
        flags, targets = self._flags, self._targets
        flags[0] = 1.0 if setpoint.armed else 0.0
        flags[1] = 1.0 if gear.points_in_contact else 0.0
        flags[2] = 1.0 if self.observe_gravity else 0.0
        targets[0:3], targets[3], targets[4:10] = setpoint.uav.position, setpoint.uav.yaw, setpoint.x_e
        return targets

    def _packed_record(
        self,
        s: Sensed,
        out: Array,
        setpoint: VehicleSetpoint,
        gear: GearContact,
        commanded: tuple[float, Array, Array],
        applied: tuple[float, Array, Array],
        truth: TruthState | None,
        readings: SensorReadings | None,
        estimator: EstimatorStatus | None,
        packed: Array | None,
    ) -> StepRecord:
        """The record of a compiled step, viewing its output ``out`` (:mod:`step_kernel` offsets).

        ``commanded``: (f_th, tau_uav, tau_m) after the PC; ``applied``: the same as the plant got them.
        """
        pc = out[PC : PC + 6].tolist()
        return StepRecord(
            self.time,  # t
            s,  # sensed
            uav_command_of(out[UAV_COMMAND : UAV_COMMAND + 13]),  # uav
            *commanded,  # f_th, tau_uav, tau_m
            out.item(ARM_COMMAND + 18),  # spring_energy
            pc[0],  # D_z_pc
            pc[1],  # D_w_pc
            pc[2],  # E_obs_z
            pc[3],  # E_obs_w
            pc[4] > 0.0,  # pc_z_active
            pc[5] > 0.0,  # pc_w_active
            out[CONTACT : CONTACT + 3],  # contact_force
            PortEnergies(*out[PORTS : PORTS + 4].tolist()),  # ports
            out[ARM_COMMAND + 12 : ARM_COMMAND + 18],  # eta_m
            gear.wrench,  # ground_wrench
            gear.points_in_contact > 0,  # gear_contact
            gear.normal_force,  # gear_force
            math.inf if self.ground is None else self._clearance(s, truth),  # arm_clearance
            setpoint.armed,
            truth,
            readings,
            estimator,
            *applied,  # f_th_applied, tau_uav_applied, tau_m_applied
            packed,
        )

    def _step_ideal(self, setpoint: VehicleSetpoint) -> StepRecord:
        """:meth:`step` with the paper's ideal sensing and actuation, as one compiled call (:mod:`step_kernel`)."""
        q, v, dt, chain, model = self.q, self.v, self.dt, self.chain, self._model
        readings = None
        if chain is not None:  # exact sensor samples for telemetry; the controllers read the truth
            truth = true_state(model, self._truth_data, self._ee_frame_id, q, v)
            readings = chain.update(self.step_count, sensor_truth(self.time, truth, self._specific_force))
        jacobian, T_e, gravity, com_world = pinocchio_terms(model, self._ee_frame_id, self.data, q)
        ground, knowledge, flags = self.ground, self.knowledge, self._flags
        R_f = np.array(quaternion_rows(q[3:7].tolist())) if ground is not None or knowledge is not None else None
        gear = _NO_GROUND if ground is None else ground.contact(q[:3], R_f, v[:3], v[3:6])
        position = setpoint.uav.position
        self._credit_setpoint_change(q[:3], position)
        if knowledge is not None:
            g_q, com_f = knowledge.terms(q, q[:3], R_f)
            self._model_terms_buffer[:12], self._model_terms_buffer[12:] = g_q, com_f
        targets = self._set_inputs(setpoint, gear)
        kind, environment = self._environment_arrays()
        sensed, out = np.empty(SENSED_SIZE), np.empty(OUT_SIZE)
        ideal_step(
            q, v, T_e, jacobian, gravity, com_world, self._model_terms_buffer, targets, flags, self._scalars,
            self.uav_controller.gains_array(), self.uav_controller.memory, self.compliance.gains_array(),
            self.port_z.state, self.port_w.state, kind, environment, self._energies,
            self.dynamics.passive_damping(), sensed, out,
        )  # fmt: skip
        s = Sensed(sensed, jacobian, gravity)
        a = self.dynamics.acceleration_under(q, v, out[TAU : TAU + 12], out[EE_WRENCH : EE_WRENCH + 6],
                                             None if ground is None else gear.wrench)  # fmt: skip
        q_next, v_next = self._advance(a)
        if chain is not None:  # what the accelerometer reads over this step (zero-order hold)
            self._specific_force = specific_force(self.dynamics.data.ddq, v, s.R_f.tolist(), self._gravity)
        tau_uav = out[TAU_B + 3 : TAU_B + 6]
        arm_tau_m = out[ARM_COMMAND : ARM_COMMAND + 6]
        ideal = (out.item(TAU_B + 2), tau_uav, arm_tau_m)  # what the plant got is what was commanded
        record = self._packed_record(s, out, setpoint, gear, ideal, ideal, None, readings, None, out)
        self.q, self.v = q_next, v_next
        self.step_count += 1
        self.time = self.step_count * dt
        return record

    def _step_sensed(self, setpoint: VehicleSetpoint) -> StepRecord:
        """:meth:`step` with the sensed chain: the chain in Python, then its control part as one compiled call.

        :func:`~firmware_sim.core.step_kernel.sensed_step` runs between Pinocchio's kinematics of
        the estimate and its ABA on the truth: the laws, the PO/PC against the actuators' preview,
        the actuators, the port energies with the true flows and the environment on the true tool.
        """
        q, v, dt, chain, model = self.q, self.v, self.dt, self.chain, self._model
        assert chain is not None
        truth, T_e_true, v_e_true = true_kinematics(model, self._truth_data, self._ee_frame_id, q, v)
        readings = chain.update(self.step_count, sensor_truth(self.time, truth, self._specific_force))
        q_hat, v_hat = chain.controller_state()
        estimator = chain.status()
        jacobian, T_e, gravity, com_world = pinocchio_terms(model, self._ee_frame_id, self.data, q_hat)
        ground, knowledge, flags, actuators = self.ground, self.knowledge, self._flags, self.actuators
        gear = _NO_GROUND if ground is None else ground.contact(q[:3], np.array(truth.R_f), v[:3], v[3:6])
        position = setpoint.uav.position
        self._credit_setpoint_change(q_hat[:3], position)
        if knowledge is not None:
            g_q, com_f = knowledge.terms(q_hat, q_hat[:3], np.array(quaternion_rows(q_hat[3:7].tolist())))
            self._model_terms_buffer[:12], self._model_terms_buffer[12:] = g_q, com_f
        self._set_inputs(setpoint, gear)
        flags[4] = 0.0 if actuators is None else 1.0
        kind, environment = self._environment_arrays()
        act = _NO_ACTUATORS if actuators is None else (actuators.params_array, actuators.state, actuators.line)
        sources = self._constants_of
        uav_gains, arm_gains = self.uav_controller.gains_array(), self.compliance.gains_array()
        damping = self.dynamics.passive_damping()
        if (  # a gain set, the environment, the damping or the actuators replaced: repack
            len(sources) == 0 or uav_gains is not sources[0] or arm_gains is not sources[1] or environment is not sources[2]
            or damping is not sources[3] or act[0] is not sources[4]
        ):  # fmt: skip
            self._constants_of = (uav_gains, arm_gains, environment, damping, act[0])
            self._constants = np.concatenate(self._constants_of)
        result = np.empty(SENSED_SIZE + SENSED_OUT_SIZE)
        sensed, out = result[:SENSED_SIZE], result[SENSED_SIZE:]
        sensed_step(
            q_hat, v_hat, T_e, jacobian, gravity, com_world, self._inputs, self._constants, self.uav_controller.memory,
            self.port_z.state, self.port_w.state, act[1], act[2], kind, self._energies, v, T_e_true, v_e_true, result,
        )  # fmt: skip
        s = Sensed(sensed, jacobian, gravity)
        a = self.dynamics.acceleration_under(q, v, out[TAU : TAU + 12], out[EE_WRENCH : EE_WRENCH + 6],
                                             None if ground is None else gear.wrench)  # fmt: skip
        q_next, v_next = self._advance(a)
        # what the accelerometer reads over this step (zero-order hold)
        self._specific_force = specific_force(self.dynamics.data.ddq, v, truth.R_f, self._gravity)
        commanded = (out.item(COMMANDED), out[COMMANDED + 1 : COMMANDED + 4], out[ARM_COMMAND : ARM_COMMAND + 6])
        applied = (out.item(TAU_B + 2), out[TAU_B + 3 : TAU_B + 6], out[TAU_B + 6 : TAU_B + 12])
        record = self._packed_record(s, out, setpoint, gear, commanded, applied, truth, readings, estimator, None)
        self.q, self.v = q_next, v_next
        self.step_count += 1
        self.time = self.step_count * dt
        return record

    def step(self, setpoint: VehicleSetpoint) -> StepRecord:
        """Advance the vehicle by one control period dT under ``setpoint``."""
        if self.fused and self.sensing:
            return self._step_sensed(setpoint)
        if self.fused and self.actuators is None:
            return self._step_ideal(setpoint)
        dt = self.dt
        chain = self.chain
        truth = None if chain is None else true_state(self._model, self._truth_data, self._ee_frame_id, self.q, self.v)
        readings = estimator = None
        if chain is not None:
            readings = chain.update(self.step_count, sensor_truth(self.time, truth, self._specific_force))
        if self.sensing:
            q_hat, v_hat = chain.controller_state()
            estimator = chain.status()
            s = sense(self._model, self._ee_frame_id, self.data, q_hat, v_hat)
        else:
            s = sense(self._model, self._ee_frame_id, self.data, self.q, self.v)
            truth = None  # the controllers' view is the truth
        armed = setpoint.armed
        ground = self.ground
        if ground is None:
            gear = _NO_GROUND
        elif truth is None:
            gear = ground.contact(s.r_f, s.R_f, s.v_f, s.w_f)
        else:
            v_true = self.v  # the body twist of {f} is the free-flyer's velocity
            gear = ground.contact(self.q[:3], np.array(truth.R_f), v_true[:3], v_true[3:6])
        self._credit_setpoint_change(s.r_f, setpoint.uav.position)
        controller = self.uav_controller
        g_q, com_f = self._model_terms(s, self.q if truth is None else q_hat)
        state = self._uav_state(s, g_q, com_f)
        held = (controller.w_ref, controller.position_integral) if gear.points_in_contact else None
        uav = controller.update(state, setpoint.uav, dt)
        if not armed:
            controller.reset(state)  # nothing to integrate with the rotor stopped; arming is bumpless
        elif held is not None:
            controller.w_ref, controller.position_integral = held  # no wind-up against the ground
        gravity = g_q.tolist()
        _, _, v_fz, w0, w1, w2 = s.xi_q[:6].tolist()  # V_f = (v_f, w_f)
        arm = self.compliance.update(s.x_e, s.xdot_e, setpoint.x_e, s.J_eq, s.T, g_q[6:])

        if self.actuators is not None:  # the sensed chain: the commands pass through the actuators
            f_th, tau_uav, z, w, tau_b = self._actuate(uav, arm.tau_m, gravity, v_fz, (w0, w1, w2), armed)
            tau_uav_applied, tau_m_applied = tau_b[3:6], tau_b[6:]
            f_th_applied = tau_b.item(2)
            compensated = self.compliance.gains.gravity_compensation
            spring_damper_applied = tau_m_applied - g_q[6:] if compensated else tau_m_applied  # without this step's g_m
            self._meter(f_th_applied, tau_uav_applied, tau_m_applied, spring_damper_applied, s, truth)
        else:  # the paper's ideal actuators: the plant gets exactly the commands
            if armed:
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
            else:  # rotor stopped: no power crosses either port, the observers hold
                z = PortOutput(0.0, self.port_z.observed_energy, False)
                w = PortOutput(0.0, self.port_w.observed_energy, False)
                f_th, tau_uav_values = 0.0, (0.0, 0.0, 0.0)
            tau_b = np.array((0.0, 0.0, f_th, *tau_uav_values, *arm.tau_m.tolist()))  # (0, 0, f_th, tau_uav, tau_m)
            tau_uav = tau_uav_applied = tau_b[3:6]
            f_th_applied, tau_m_applied = f_th, arm.tau_m
            self._meter(f_th, tau_uav, arm.tau_m, arm.tau_spring_damper, s, truth)

        if truth is None:
            contact = self.environment.force(s.r_e, s.v_e_world)
            R_e = s.R_e.tolist()
        else:  # the environment touches the true tool
            contact = self.environment.force(np.array(truth.r_e), np.array(truth.v_e_world))
            R_e = truth.R_e
        ee_wrench = np.array((*mat3_T_vec(R_e, contact.tolist()), 0.0, 0.0, 0.0))  # (eR_g f, 0)
        ground_wrench = None if ground is None else gear.wrench
        q, v = self._advance(self.dynamics.acceleration(self.q, self.v, tau_b, ee_wrench, ground_wrench))
        if chain is not None:  # what the accelerometer reads over this step (zero-order hold)
            R_f = s.R_f.tolist() if truth is None else truth.R_f
            self._specific_force = specific_force(self.dynamics.data.ddq, self.v, R_f, self._gravity)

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
            PortEnergies(*self._energies.tolist()),  # ports
            arm.eta_m,
            gear.wrench,  # ground_wrench
            gear.points_in_contact > 0,  # gear_contact
            gear.normal_force,  # gear_force
            math.inf if ground is None else self._clearance(s, truth),  # arm_clearance
            armed,
            truth,
            readings,
            estimator,
            f_th_applied,
            tau_uav_applied,
            tau_m_applied,
        )
        self.q, self.v = q, v
        self.step_count += 1
        self.time = self.step_count * dt
        return record


_NO_GROUND = GearContact(np.zeros(6), 0.0, 0, 0.0, 0)  # read-only: shared by every step without a ground
_NO_ACTUATORS = (np.zeros(13), np.zeros(6), np.zeros((1, 10)))  # sensed_step's actuator arrays, unread without actuators


def _ground_start(
    uavm: UavmModel,
    params: Mapping[str, float],
    ground: Ground | None,
    position: Array | None,
    rpy: Array | None,
    x_e: Array | None,
) -> Array:
    """q resting on the gear at static equilibrium with the arm stowed (see :class:`Vehicle`)."""
    if ground is None:
        raise ScenarioError("a ground start needs the ground (ground=True)")
    where = np.zeros(3) if position is None else np.asarray(position, dtype=float)
    attitude = np.zeros(3) if rpy is None else np.asarray(rpy, dtype=float)
    if where.shape != (3,) or not np.all(np.isfinite(where)) or where[2] != 0.0:
        raise ScenarioError(f"a ground start takes the point of the ground under the UAV (z = 0), got {position}")
    if attitude.shape != (3,) or not np.all(np.isfinite(attitude)) or attitude[0] != 0.0 or attitude[1] != 0.0:
        raise ScenarioError(f"a ground start takes a yaw only (roll = pitch = 0), got rpy = {rpy}")
    if x_e is not None and not np.allclose(x_e, X_E_STOWED):
        raise ScenarioError("a ground start stows the arm: leave x_e out")
    q_m = solve_arm_ik(uavm, X_E_STOWED, seed=STOWED_ARM_Q)
    weight = uavm.total_mass * float(params["SIM_GRAVITY"])
    try:
        z, roll, pitch = rest_pose(ground.gear, weight, uavm.com_in_fuselage(q_m), float(attitude[2]))
    except ValueError as exc:
        raise ScenarioError(f"cannot rest on the gear: {exc}") from None
    return configuration(np.array((where[0], where[1], z)), np.array((roll, pitch, attitude[2])), q_m)


def _check_above_ground(uavm: UavmModel, ground: Ground, q: Array) -> None:
    """ScenarioError unless the gear and the arm of a hover start are above the ground."""
    r_f, R_f = uav_pose(q)
    gear = min(ground.heights(r_f, R_f))
    arm = arm_lowest_point(uavm, uavm.create_data(), q)
    if gear <= 0.0 or arm <= 0.0:
        raise ScenarioError(
            f"the hover start at z = {q[2]:.3f} m puts the {'gear' if gear <= 0.0 else 'arm'} below the ground "
            f"(gear {gear:.3f} m, arm {arm:.3f} m): start higher, or use the ground start"
        )


@dataclass(frozen=True)
class _ArmOutline:
    """Where each :data:`ARM_OUTLINE_FRAMES` origin is found in a step, sorted for speed."""

    on_fuselage: tuple[tuple[float, float, float], ...]  # m, fixed in {f}
    joint_origins: tuple[int, ...]  # joint ids whose origin is the point
    elsewhere: tuple[tuple[int, Array], ...]  # (joint id, point in the joint's frame)
    tool: bool  # the origin of {e} is one of them


def _arm_outline_points(uavm: UavmModel) -> tuple[_ArmOutline, float]:
    """The arm's outline points and its reach (m): no outline point is farther from the origin of {f}.

    The reach is the mount's distance plus the (rigid) lengths between consecutive outline
    frames, plus the radius.
    """
    model = uavm.model
    on_fuselage, joint_origins, elsewhere, tool = [], [], [], False
    for name in ARM_OUTLINE_FRAMES:
        frame_id = model.getFrameId(name)
        frame = model.frames[frame_id]
        offset = np.array(frame.placement.translation)
        joint = int(frame.parentJoint)
        if frame_id == uavm.ee_frame_id:
            tool = True
        elif joint == 1:  # the free-flyer root: fixed on the fuselage
            x, y, z = offset.tolist()
            on_fuselage.append((x, y, z))
        elif not offset.any():
            joint_origins.append(joint)
        else:
            elsewhere.append((joint, offset))
    world = arm_outline_world(uavm, uavm.create_data(), configuration(np.zeros(3), np.zeros(3), np.zeros(6)))
    reach = float(np.linalg.norm(world[0]) + np.linalg.norm(np.diff(world, axis=0), axis=1).sum())
    outline = _ArmOutline(tuple(on_fuselage), tuple(joint_origins), tuple(elsewhere), tool)
    return outline, reach + ARM_LINK_RADIUS
