"""The ideal control step in one compiled call: everything between Pinocchio's kinematics and its ABA.

:func:`ideal_step` runs, for the paper's assumptions (the controllers read the true state,
the plant gets exactly the commands; ``SIM_SENSED = 0``), in the order of
:meth:`firmware_sim.core.vehicle.Vehicle.step`:

1. the sensed quantities (:func:`firmware_sim.core.kinematics.sense_terms`);
2. the UAV controller, eqs. (15)-(19) (:func:`firmware_sim.core.control.uav.uav_law`), with
   its bumpless reset while disarmed and its memory held while the gear touches the ground;
3. the compliance controller, eq. (26) (:func:`firmware_sim.core.control.compliance.compliance_law`);
4. the PO/PC of the body-z and rotational ports, eqs. (22)-(25)
   (:func:`firmware_sim.core.control.passivity.observe_port`) and the body input tau_b;
5. the port energies of eq. (8) (:func:`firmware_sim.core.control.ports.port_powers`);
6. the environment's force on {e} (:func:`firmware_sim.core.environment.environment_force`),
   as a body wrench at {e}, and the plant's passive damping.

:func:`sensed_step` is the same for the sensed chain (``SIM_SENSED = 1``): steps 1-3 on the
estimate, then the PO/PC against the actuators' preview and the actuators
(:func:`firmware_sim.core.actuators.actuators_apply`), the port energies with the true flows
and the environment on the true tool. The two share the wiring of every step they have in
common (the private kernels below).

Each piece is the readable law of its own module; this file only wires them, so the
compiled step and the laws called one by one from Python are the same code.
Everything it computes lands in one packed vector (:data:`OUT_SIZE`, offsets below),
which the step record views.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from firmware_sim.core.actuators import actuators_apply, actuators_preview
from firmware_sim.core.control.compliance import compliance_law
from firmware_sim.core.control.passivity import DT, OBSERVED_ENERGY, observe_port
from firmware_sim.core.control.ports import port_powers
from firmware_sim.core.control.uav import uav_law, uav_reset
from firmware_sim.core.environment import environment_force
from firmware_sim.core.jit import kernel
from firmware_sim.core.kinematics import SENSED_SIZE, sense_terms

Array = NDArray[np.float64]

# Offsets into the packed output of ideal_step (and sensed_step, which adds COMMANDED).
UAV_COMMAND = 0  # 13: f_th, tau_uav (3), v~_f (3), w~_f (3), w_f^ref used (3)  (uav.COMMAND_SIZE)
ARM_COMMAND = 13  # 19: tau_m (6), tau_spring_damper (6), eta_m (6), spring energy  (compliance.COMMAND_SIZE)
TAU_B = 32  # 12: (0, 0, f_th, tau_uav, tau_m) after the PC (and the actuators): what the plant gets
PC = 44  # 6: D^pc_z, D^pc_w, E_obs_z, E_obs_w, PC z active, PC w active
CONTACT = 50  # 3: the environment's force on {e} (N, {g})
PORTS = 53  # 4: the port energies after the step (J), ports.PortEnergies order
EE_WRENCH = 57  # 6: the environment's body wrench at {e}, (eR_g f, 0)
TAU = 63  # 12: tau_b minus the plant's passive damping: the effort ABA integrates
OUT_SIZE = 75
COMMANDED = 75  # 4: sensed_step only: f_th, tau_uav after the PC, as commanded (before the actuators)
SENSED_OUT_SIZE = 79

# Offsets into the flags of ideal_step and sensed_step (ACTUATED: sensed_step only).
ARMED, GEAR_CONTACT, OBSERVE_GRAVITY, OWN_MODEL, ACTUATED = range(5)
FLAGS_SIZE = 5

# sensed_step takes its small arrays packed (numba's dispatch costs ~0.3 us per argument):
# the per-step inputs (Vehicle's buffers are views of one array) ...
IN_MODEL_TERMS, IN_SETPOINT, IN_FLAGS, IN_SCALARS = 0, 15, 25, 25 + FLAGS_SIZE
INPUTS_SIZE = IN_SCALARS + 2
# ... the parameters, repacked when one is replaced: UAV gains (uav.GAINS_SIZE), compliance gains
# (13), environment (ENVIRONMENT_SIZE), passive damping (12), the actuators' parameters (the rest)
C_UAV_GAINS, C_ARM_GAINS, C_ENVIRONMENT, C_DAMPING, C_ACTUATORS = 0, 22, 35, 41, 53


@kernel
def ideal_step(
    q: Array,
    v: Array,
    T_e: Array,
    jacobian: Array,
    gravity: Array,
    com_world: Array,
    model_terms: Array,
    setpoint: Array,
    flags: Array,
    scalars: Array,
    uav_gains: Array,
    uav_memory: Array,
    arm_gains: Array,
    port_z: Array,
    port_w: Array,
    environment_kind: int,
    environment: Array,
    energies: Array,
    damping: Array,
    sensed: Array,
    out: Array,
) -> None:
    """One ideal control step for (q, v) into ``sensed`` and ``out``; advances the controller memories.

    ``T_e``, ``jacobian``, ``gravity``, ``com_world``: Pinocchio's results for q
    (:func:`firmware_sim.core.kinematics.pinocchio_terms`); ``model_terms``: (g(q) (12),
    ^f r_CoM/f (3)) of the controllers' own model, read when ``flags[OWN_MODEL]``;
    ``setpoint``: r_f^des (m, {g}), yaw (rad), x_e^des (m, rad in {f}); ``scalars``:
    (dT (s), mass the controllers know (kg)); ``port_z``, ``port_w``: the ports' states
    (:class:`~firmware_sim.core.control.passivity.PassivityPort`); ``energies``: the four
    port energies (J), advanced in place; ``damping``: the plant's passive damping per
    velocity (fuselage drag, joint friction).
    """
    sense_terms(q, v, T_e, jacobian, com_world, sensed)
    if flags[OWN_MODEL] != 0.0:
        g_q, com_f = model_terms[0:12], model_terms[12:15]
    else:
        g_q, com_f = gravity, sensed[15:18]
    _controllers(sensed, g_q, com_f, setpoint, flags, scalars, uav_gains, uav_memory, arm_gains, out)
    arm = out[ARM_COMMAND : ARM_COMMAND + 19]
    v_f, w_f, qdot_m = sensed[111:114], sensed[114:117], sensed[117:123]
    tau_b = out[TAU_B : TAU_B + 12]
    D_z, D_w = _ideal_ports(g_q, v_f[2], w_f, out[UAV_COMMAND : UAV_COMMAND + 4], flags, port_z, port_w, tau_b)
    tau_b[6:12] = arm[0:6]
    _pc_record(port_z, port_w, D_z, D_w, out)
    # 5. the port energies, with the commands as applied
    _book_energies(energies, scalars[0], tau_b, arm[6:12], v_f[2], w_f, qdot_m, out)
    # 6. the environment, and the effort the dynamics integrate
    _environment_wrench(environment_kind, environment, sensed[123:126], sensed[24:27], sensed[126:135].reshape(3, 3),
                        out)  # fmt: skip
    for i in range(12):
        out[TAU + i] = tau_b[i] - damping[i] * v[i]


@kernel
def sensed_step(
    q: Array,
    v: Array,
    T_e: Array,
    jacobian: Array,
    gravity: Array,
    com_world: Array,
    inputs: Array,
    constants: Array,
    uav_memory: Array,
    port_z: Array,
    port_w: Array,
    actuator_state: Array,
    actuator_line: Array,
    environment_kind: int,
    energies: Array,
    v_true: Array,
    T_e_true: Array,
    v_e_true: Array,
    result: Array,
) -> None:
    """One control step of the sensed chain (SIM_SENSED = 1) into ``sensed`` and ``out`` (:data:`SENSED_OUT_SIZE`).

    (q, v) and the Pinocchio terms are the controllers' belief (the estimate's fuselage, the
    encoders' arm): steps 1-3 as in :func:`ideal_step`. Then, with ``flags[ACTUATED]``, the PO/PC
    against the actuators' preview and the actuators themselves (:func:`_actuated_ports`, the
    semantics of :meth:`firmware_sim.core.vehicle.Vehicle._actuate`); without, the ideal
    actuators. The port energies count the applied inputs against the true flows ``v_true``
    (the plant's velocity), and the environment acts on the true tool (``T_e_true``: gT_e,
    ``v_e_true``: the velocity of its origin in {g}). ``actuator_*``: the arrays of
    :class:`~firmware_sim.core.actuators.Actuators`, advanced in place; the rest as :func:`ideal_step`.
    ``inputs`` packs model_terms, setpoint, flags, scalars (``IN_*``), ``constants`` the gains, the
    environment, the damping and the actuators' parameters (``C_*``); ``result`` is ``sensed``
    (SENSED_SIZE) followed by ``out``.
    """
    model_terms, setpoint = inputs[IN_MODEL_TERMS:IN_SETPOINT], inputs[IN_SETPOINT:IN_FLAGS]
    flags, scalars = inputs[IN_FLAGS:IN_SCALARS], inputs[IN_SCALARS:INPUTS_SIZE]
    uav_gains, arm_gains = constants[C_UAV_GAINS:C_ARM_GAINS], constants[C_ARM_GAINS:C_ENVIRONMENT]
    environment, damping = constants[C_ENVIRONMENT:C_DAMPING], constants[C_DAMPING:C_ACTUATORS]
    actuator_params = constants[C_ACTUATORS:]
    sensed, out = result[:SENSED_SIZE], result[SENSED_SIZE:]
    sense_terms(q, v, T_e, jacobian, com_world, sensed)
    if flags[OWN_MODEL] != 0.0:
        g_q, com_f = model_terms[0:12], model_terms[12:15]
    else:
        g_q, com_f = gravity, sensed[15:18]
    _controllers(sensed, g_q, com_f, setpoint, flags, scalars, uav_gains, uav_memory, arm_gains, out)
    arm = out[ARM_COMMAND : ARM_COMMAND + 19]
    v_f, w_f = sensed[111:114], sensed[114:117]
    tau_b = out[TAU_B : TAU_B + 12]
    commanded = out[COMMANDED : COMMANDED + 4]
    command = out[UAV_COMMAND : UAV_COMMAND + 4]
    spring_damper = np.empty(6)
    if flags[ACTUATED] != 0.0:
        D_z, D_w = _actuated_ports(g_q, v_f[2], w_f, command, arm[0:6], flags, port_z, port_w,
                                   actuator_params, actuator_state, actuator_line, commanded, tau_b)  # fmt: skip
        compensated = arm_gains[12] != 0.0
        for i in range(6):  # what acted, without this step's g_m
            spring_damper[i] = tau_b[6 + i] - g_q[6 + i] if compensated else tau_b[6 + i]
    else:
        D_z, D_w = _ideal_ports(g_q, v_f[2], w_f, command, flags, port_z, port_w, tau_b)
        tau_b[6:12] = arm[0:6]
        commanded[:] = tau_b[2:6]
        spring_damper[:] = arm[6:12]
    _pc_record(port_z, port_w, D_z, D_w, out)
    # 5. the port energies: the applied inputs, the true flows
    _book_energies(energies, scalars[0], tau_b, spring_damper, v_true[2], v_true[3:6], v_true[6:12], out)
    # 6. the environment on the true tool, and the effort the dynamics integrate on the true state
    _environment_wrench(environment_kind, environment, T_e_true[0:3, 3], v_e_true, T_e_true[0:3, 0:3], out)
    for i in range(12):
        out[TAU + i] = tau_b[i] - damping[i] * v_true[i]


@kernel
def _controllers(
    sensed: Array,
    g_q: Array,
    com_f: Array,
    setpoint: Array,
    flags: Array,
    scalars: Array,
    uav_gains: Array,
    uav_memory: Array,
    arm_gains: Array,
    out: Array,
) -> None:
    """Steps 2-3: the UAV controller (its reset while disarmed, its memory held on the gear), then the compliance law."""
    dt, mass = scalars[0], scalars[1]
    r_f, R_f, phi_f = sensed[0:3], sensed[3:12].reshape(3, 3), sensed[12:15]
    v_f, w_f = sensed[111:114], sensed[114:117]
    held = uav_memory.copy()
    uav_law(r_f, R_f, phi_f, v_f, w_f, mass, com_f, g_q[2], g_q[3:6], setpoint[0:3], setpoint[3],
            uav_gains, uav_memory, dt, out[UAV_COMMAND : UAV_COMMAND + 13])  # fmt: skip
    if flags[ARMED] == 0.0:
        uav_reset(w_f, uav_memory)  # nothing to integrate with the rotor stopped; arming is bumpless
    elif flags[GEAR_CONTACT] != 0.0:
        uav_memory[:] = held  # no wind-up against the ground
    compliance_law(sensed[18:24], sensed[69:75], setpoint[4:10], sensed[75:111].reshape(6, 6),
                   sensed[33:69].reshape(6, 6), g_q[6:12], arm_gains, out[ARM_COMMAND : ARM_COMMAND + 19])  # fmt: skip


@kernel
def _ideal_ports(
    g_q: Array, v_fz: float, w_f: Array, command: Array, flags: Array, port_z: Array, port_w: Array, tau_b: Array
) -> tuple[float, float]:
    """Step 4 with ideal actuators: PO/PC of the body-z and rotational ports, (f_th, tau_uav) into tau_b[2:6].

    ``command``: the UAV controller's (f_th, tau_uav); returns (D^pc_z, D^pc_w).
    """
    w0, w1, w2 = w_f[0], w_f[1], w_f[2]
    tau_b[0] = tau_b[1] = 0.0
    D_z = D_w = 0.0
    if flags[ARMED] != 0.0:
        # body-z port (f_th, v_f,z), eq. (24)
        g_tz = 0.0 if flags[OBSERVE_GRAVITY] != 0.0 else g_q[2]
        D_z = observe_port(port_z, (command[0] - g_tz) * v_fz, v_fz * v_fz)
        tau_b[2] = command[0] - D_z * v_fz
        # rotational port (tau_uav, w_f), eq. (25)
        if flags[OBSERVE_GRAVITY] != 0.0:
            g0 = g1 = g2 = 0.0
        else:
            g0, g1, g2 = g_q[3], g_q[4], g_q[5]
        t0, t1, t2 = command[1], command[2], command[3]
        D_w = observe_port(port_w, (t0 - g0) * w0 + (t1 - g1) * w1 + (t2 - g2) * w2, w0 * w0 + w1 * w1 + w2 * w2)
        tau_b[3], tau_b[4], tau_b[5] = t0 - D_w * w0, t1 - D_w * w1, t2 - D_w * w2
    else:  # rotor stopped: no power crosses either port, the observers hold
        tau_b[2] = tau_b[3] = tau_b[4] = tau_b[5] = 0.0
    return D_z, D_w


@kernel
def _actuated_ports(
    g_q: Array,
    v_fz: float,
    w_f: Array,
    command: Array,
    tau_m: Array,
    flags: Array,
    port_z: Array,
    port_w: Array,
    actuator_params: Array,
    actuator_state: Array,
    actuator_line: Array,
    commanded: Array,
    tau_b: Array,
) -> tuple[float, float]:
    """Step 4 through the actuators: :meth:`firmware_sim.core.vehicle.Vehicle._actuate` on arrays.

    The PC decides on the power of what would act without this step's damping (the actuators'
    preview); the observers then book what did act instead of the preview's power and the PC's
    assumed D^pc |flow|^2. ``command``: the UAV controller's (f_th, tau_uav); ``tau_m``: the arm's;
    fills ``commanded`` (after the PC) and ``tau_b`` (applied); returns (D^pc_z, D^pc_w).
    """
    armed = flags[ARMED] != 0.0
    w0, w1, w2 = w_f[0], w_f[1], w_f[2]
    D_z = D_w = p_f = p0 = p1 = p2 = z_sq = w_sq = 0.0
    if armed:
        if flags[OBSERVE_GRAVITY] != 0.0:
            g_tz = g0 = g1 = g2 = 0.0
        else:
            g_tz, g0, g1, g2 = g_q[2], g_q[3], g_q[4], g_q[5]
        preview = np.empty(4)
        actuators_preview(actuator_params, actuator_state, actuator_line, command, preview)
        p_f, p0, p1, p2 = preview[0], preview[1], preview[2], preview[3]
        z_sq, w_sq = v_fz * v_fz, w0 * w0 + w1 * w1 + w2 * w2
        D_z = observe_port(port_z, (p_f - g_tz) * v_fz, z_sq)
        D_w = observe_port(port_w, (p0 - g0) * w0 + (p1 - g1) * w1 + (p2 - g2) * w2, w_sq)
        commanded[0] = command[0] - D_z * v_fz
        commanded[1], commanded[2], commanded[3] = command[1] - D_w * w0, command[2] - D_w * w1, command[3] - D_w * w2
    else:  # rotor stopped: no power crosses either port, the observers hold
        commanded[:] = 0.0
    applied = np.empty(actuator_line.shape[1])
    actuators_apply(actuator_params, actuator_state, actuator_line, commanded, tau_m, armed, applied)
    if armed:  # book what acted instead of the preview's power and the PC's assumed D^pc |flow|^2
        f, a0, a1, a2 = applied[0], applied[1], applied[2], applied[3]
        port_z[OBSERVED_ENERGY] = port_z[OBSERVED_ENERGY] - ((f - p_f) * v_fz + D_z * z_sq) * port_z[DT]
        port_w[OBSERVED_ENERGY] = (
            port_w[OBSERVED_ENERGY] - ((a0 - p0) * w0 + (a1 - p1) * w1 + (a2 - p2) * w2 + D_w * w_sq) * port_w[DT]
        )
    tau_b[0] = tau_b[1] = 0.0
    tau_b[2:12] = applied[0:10]
    return D_z, D_w


@kernel
def _pc_record(port_z: Array, port_w: Array, D_z: float, D_w: float, out: Array) -> None:
    """The PO/PC outputs of the step into out[PC:]: D^pc, E_obs after the step, the PCs acting."""
    pc = out[PC : PC + 6]
    pc[0], pc[1] = D_z, D_w
    pc[2], pc[3] = port_z[OBSERVED_ENERGY], port_w[OBSERVED_ENERGY]
    pc[4], pc[5] = 1.0 if D_z > 0.0 else 0.0, 1.0 if D_w > 0.0 else 0.0


@kernel
def _book_energies(
    energies: Array, dt: float, tau_b: Array, spring_damper: Array, v_fz: float, w_f: Array, qdot_m: Array, out: Array
) -> None:
    """Step 5: advance the port energies of eq. (8) by the powers of ``tau_b`` on the flows; a copy into out[PORTS:]."""
    th, uav, m, m_spring_damper = port_powers(tau_b[2], v_fz, tau_b[3:6], w_f, tau_b[6:12], spring_damper, qdot_m)
    energies[0] += th * dt
    energies[1] += uav * dt
    energies[2] += m * dt
    energies[3] += m_spring_damper * dt
    out[PORTS : PORTS + 4] = energies


@kernel
def _environment_wrench(kind: int, environment: Array, r_e: Array, v_e: Array, R_e: Array, out: Array) -> None:
    """Step 6: the environment's force on {e} into out[CONTACT:], and its body wrench (eR_g f, 0) into out[EE_WRENCH:]."""
    contact = out[CONTACT : CONTACT + 3]
    environment_force(kind, environment, r_e, v_e, contact)
    for i in range(3):  # (eR_g f, 0): the force in {e}, no torque
        out[EE_WRENCH + i] = R_e[0, i] * contact[0] + R_e[1, i] * contact[1] + R_e[2, i] * contact[2]
        out[EE_WRENCH + 3 + i] = 0.0


@kernel
def advance(v: Array, a: Array, dt: float, v_next: Array, dq: Array) -> bool:
    """Semi-implicit Euler: v_next = v + a dT and the tangent step dq = v_next dT; False if either is not finite."""
    finite = True
    for i in range(v.shape[0]):
        v_next[i] = v[i] + a[i] * dt
        dq[i] = v_next[i] * dt
        finite = finite and np.isfinite(v_next[i]) and np.isfinite(dq[i])
    return finite


@kernel
def all_finite(x: Array) -> bool:
    """Every entry of ``x`` is finite (the integrated q: a huge finite twist can still give a NaN quaternion)."""
    for value in x:  # noqa: SIM110 (a loop compiles; a generator inside all() does not in numba)
        if not np.isfinite(value):
            return False
    return True
