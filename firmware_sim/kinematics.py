"""UAV-M kinematics in the paper's coordinates (Section II, Lemma 2, eq. 8).

One call to :func:`sense` runs the Pinocchio passes a control step needs and
returns every quantity the controllers use:

- x_e = (^f r_e/f, ^f phi_e) (Section II, label eq:x_e_def): position (m) of {e} from {f} in {f} and RPY (rad) of ^fR_e;
- J_e = [[I, 0], [J_ef, J_eq]] (Section II) with V_e = J_ef V_f + J_eq qdot_m, V_e the body twist of {e};
- T = diag(^fR_e, ^eQ_f^-1) and xdot_e = T [-J_ef I] xi_e = T J_eq qdot_m (Lemma 2);
- the gravity vector g(q) (eq. 2) in xi_q coordinates and the CoM of the whole UAV-M.

Pure computation: no I/O, no clock.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin
from numpy.typing import NDArray

from firmware_sim.rotations import rate_map, rate_map_inverse, rpy_from_matrix

Array = NDArray[np.float64]


@dataclass(frozen=True)
class Sensed:
    """Full state of the UAV-M at one instant, in the paper's frames and SI units."""

    r_f: Array  # g r_f (m), UAV position in {g} (ENU)
    R_f: Array  # gR_f, rotation {g} <- {f}
    phi_f: Array  # g phi_f (rad), RPY of gR_f
    v_f: Array  # body linear velocity of {f} (m/s, in {f})
    w_f: Array  # body angular velocity of {f} (rad/s, in {f})
    q_m: Array  # joint angles (rad)
    qdot_m: Array  # joint rates (rad/s)
    xi_q: Array  # (V_f, qdot_m)
    gravity: Array  # g(q) of eq. (2), 12 entries: (g_t, g_r, g_m)
    com_f: Array  # ^f r_CoM/f (m)
    x_e: Array  # (^f r_e/f, ^f phi_e), Section II
    xdot_e: Array  # Lemma 2
    R_fe: Array  # ^fR_e
    J_ef: Array  # 6x6
    J_eq: Array  # 6x6
    T: Array  # 6x6
    r_e: Array  # g r_e (m), end-effector position in {g}
    R_e: Array  # gR_e
    v_e_world: Array  # velocity of the origin of {e} in {g} (m/s)


def sense(model: pin.Model, ee_frame_id: int, data: pin.Data, q: Array, v: Array) -> Sensed:
    """Run kinematics, the end-effector Jacobian, gravity and CoM for (q, v).

    ``model`` carries the gravity used for g(q) (the dynamics' copy of the UAV-M model).
    """
    pin.computeJointJacobians(model, data, q)
    pin.updateFramePlacement(model, data, ee_frame_id)
    jac = pin.getFrameJacobian(model, data, ee_frame_id, pin.LOCAL)
    gravity = np.array(pin.computeGeneralizedGravity(model, data, q))
    com_world = np.array(pin.centerOfMass(model, data, q, False))

    base = data.oMi[1]
    R_f = np.array(base.rotation)
    r_f = np.array(base.translation)
    ee = data.oMf[ee_frame_id]
    R_e = np.array(ee.rotation)
    r_e = np.array(ee.translation)
    R_fe = R_f.T @ R_e
    r_ef = R_f.T @ (r_e - r_f)
    phi_e = rpy_from_matrix(R_fe)

    J_ef = jac[:, :6]
    J_eq = jac[:, 6:]
    T = transform_T(R_fe, phi_e)
    qdot_m = v[6:]
    xdot_e = T @ (J_eq @ qdot_m)
    V_e = jac @ v
    return Sensed(
        r_f=r_f,
        R_f=R_f,
        phi_f=rpy_from_matrix(R_f),
        v_f=v[:3].copy(),
        w_f=v[3:6].copy(),
        q_m=q[7:].copy(),
        qdot_m=qdot_m.copy(),
        xi_q=v.copy(),
        gravity=gravity,
        com_f=R_f.T @ (com_world - r_f),
        x_e=np.concatenate((r_ef, phi_e)),
        xdot_e=xdot_e,
        R_fe=R_fe,
        J_ef=J_ef,
        J_eq=J_eq,
        T=T,
        r_e=r_e,
        R_e=R_e,
        v_e_world=R_e @ V_e[:3],
    )


def transform_T(R_fe: Array, phi_e: Array) -> Array:
    """T = diag(^fR_e, ^eQ_f^-1) of Lemma 2."""
    T = np.zeros((6, 6))
    T[:3, :3] = R_fe
    T[3:, 3:] = rate_map_inverse(phi_e)
    return T


def transform_T_inverse(R_fe: Array, phi_e: Array) -> Array:
    """T^-1 = diag(^eR_f, ^eQ_f) (proof of Lemma 2)."""
    T_inv = np.zeros((6, 6))
    T_inv[:3, :3] = R_fe.T
    T_inv[3:, 3:] = rate_map(phi_e)
    return T_inv


def jacobian_e(J_ef: Array, J_eq: Array) -> Array:
    """J_e (12x12) of Section II: xi_e = J_e xi_q."""
    J = np.eye(12)
    J[6:, :6] = J_ef
    J[6:, 6:] = J_eq
    J[:6, 6:] = 0.0
    return J


def jacobian_e_inverse_transpose(J_ef: Array, J_eq: Array) -> Array:
    """J_e^-T (12x12) in the closed form of eq. (8); valid away from singularities of J_eq."""
    J_eq_inv_T = np.linalg.inv(J_eq).T
    out = np.zeros((12, 12))
    out[:6, :6] = np.eye(6)
    out[:6, 6:] = -J_ef.T @ J_eq_inv_T
    out[6:, 6:] = J_eq_inv_T
    return out


def xdot_e_from_xi_e(T: Array, J_ef: Array, xi_e: Array) -> Array:
    """Lemma 2: xdot_e = T [-J_ef  I] xi_e."""
    return T @ (xi_e[6:] - J_ef @ xi_e[:6])


def eta_m(J_ef: Array, J_eq: Array, tau_m: Array) -> Array:
    """^e eta_m (12) of Section II (label eq:e_eta_m): the joint torques as a wrench in xi_e coordinates."""
    J_eq_inv_T = np.linalg.inv(J_eq).T
    return np.concatenate((-J_ef.T @ (J_eq_inv_T @ tau_m), J_eq_inv_T @ tau_m))
