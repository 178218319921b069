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

Each piece is the readable law of its own module; this file only wires them, so the
compiled step and the laws called one by one from Python are the same code.
Everything it computes lands in one packed vector (:data:`OUT_SIZE`, offsets below),
which the step record views.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from firmware_sim.core.control.compliance import compliance_law
from firmware_sim.core.control.passivity import OBSERVED_ENERGY, observe_port
from firmware_sim.core.control.ports import port_powers
from firmware_sim.core.control.uav import uav_law, uav_reset
from firmware_sim.core.environment import environment_force
from firmware_sim.core.jit import kernel
from firmware_sim.core.kinematics import sense_terms

Array = NDArray[np.float64]

# Offsets into the packed output of ideal_step.
UAV_COMMAND = 0  # 13: f_th, tau_uav (3), v~_f (3), w~_f (3), w_f^ref used (3)  (uav.COMMAND_SIZE)
ARM_COMMAND = 13  # 19: tau_m (6), tau_spring_damper (6), eta_m (6), spring energy  (compliance.COMMAND_SIZE)
TAU_B = 32  # 12: (0, 0, f_th, tau_uav, tau_m) after the PC: what the plant gets
PC = 44  # 6: D^pc_z, D^pc_w, E_obs_z, E_obs_w, PC z active, PC w active
CONTACT = 50  # 3: the environment's force on {e} (N, {g})
PORTS = 53  # 4: the port energies after the step (J), ports.PortEnergies order
EE_WRENCH = 57  # 6: the environment's body wrench at {e}, (eR_g f, 0)
TAU = 63  # 12: tau_b minus the plant's passive damping: the effort ABA integrates
OUT_SIZE = 75

# Offsets into the flags of ideal_step.
ARMED, GEAR_CONTACT, OBSERVE_GRAVITY, OWN_MODEL = range(4)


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
    dt, mass = scalars[0], scalars[1]
    armed = flags[ARMED] != 0.0
    r_f, R_f, phi_f = sensed[0:3], sensed[3:12].reshape(3, 3), sensed[12:15]
    v_f, w_f, qdot_m = sensed[111:114], sensed[114:117], sensed[117:123]
    if flags[OWN_MODEL] != 0.0:
        g_q, com_f = model_terms[0:12], model_terms[12:15]
    else:
        g_q, com_f = gravity, sensed[15:18]

    # 2. the UAV controller
    held = uav_memory.copy()
    command = out[UAV_COMMAND : UAV_COMMAND + 13]
    uav_law(r_f, R_f, phi_f, v_f, w_f, mass, com_f, g_q[2], g_q[3:6], setpoint[0:3], setpoint[3],
            uav_gains, uav_memory, dt, command)  # fmt: skip
    if not armed:
        uav_reset(w_f, uav_memory)  # nothing to integrate with the rotor stopped; arming is bumpless
    elif flags[GEAR_CONTACT] != 0.0:
        uav_memory[:] = held  # no wind-up against the ground

    # 3. the compliance controller
    arm = out[ARM_COMMAND : ARM_COMMAND + 19]
    compliance_law(sensed[18:24], sensed[69:75], setpoint[4:10], sensed[75:111].reshape(6, 6),
                   sensed[33:69].reshape(6, 6), g_q[6:12], arm_gains, arm)  # fmt: skip

    # 4. PO/PC, then the body input
    v_fz, w0, w1, w2 = v_f[2], w_f[0], w_f[1], w_f[2]
    tau_b = out[TAU_B : TAU_B + 12]
    tau_b[0] = tau_b[1] = 0.0
    D_z = D_w = 0.0
    if armed:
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
    tau_b[6:12] = arm[0:6]
    pc = out[PC : PC + 6]
    pc[0], pc[1] = D_z, D_w
    pc[2], pc[3] = port_z[OBSERVED_ENERGY], port_w[OBSERVED_ENERGY]
    pc[4], pc[5] = 1.0 if D_z > 0.0 else 0.0, 1.0 if D_w > 0.0 else 0.0

    # 5. the port energies, with the commands as applied
    th, uav, m, m_spring_damper = port_powers(tau_b[2], v_fz, tau_b[3:6], w_f, arm[0:6], arm[6:12], qdot_m)
    energies[0] += th * dt
    energies[1] += uav * dt
    energies[2] += m * dt
    energies[3] += m_spring_damper * dt
    out[PORTS : PORTS + 4] = energies

    # 6. the environment, and the effort the dynamics integrate
    contact = out[CONTACT : CONTACT + 3]
    environment_force(environment_kind, environment, sensed[123:126], sensed[24:27], contact)
    R_e = sensed[126:135].reshape(3, 3)
    for i in range(3):  # (eR_g f, 0): the force in {e}, no torque
        out[EE_WRENCH + i] = R_e[0, i] * contact[0] + R_e[1, i] * contact[1] + R_e[2, i] * contact[2]
        out[EE_WRENCH + 3 + i] = 0.0
    for i in range(12):
        out[TAU + i] = tau_b[i] - damping[i] * v[i]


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
