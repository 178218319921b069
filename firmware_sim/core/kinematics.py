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

from uavm_sitl.contracts.rotations import (
    Rows,
    mat3_T_mat3,
    mat3_T_vec,
    mat3_vec,
    quaternion_rows,
    rate_map,
    rate_map_inverse_rows,
    rpy_angles,
)

Array = NDArray[np.float64]


@dataclass(slots=True)
class Sensed:
    """Full state of the UAV-M at one instant, in the paper's frames and SI units.

    Built once per control step and only read afterwards (not frozen: a frozen
    dataclass costs microseconds per step to build). To save allocations most
    fields are views of a few arrays: v_f, w_f, qdot_m of xi_q; J_ef of the frame
    Jacobian; R_fe of T; r_e, R_e of the 4x4 pose gT_e; r_f, R_f, phi_f, q_m, com_f,
    x_e, v_e_world and T of one packed vector.
    """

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
    ee = pin.updateFramePlacement(model, data, ee_frame_id)
    jac = pin.getFrameJacobian(model, data, ee_frame_id, pin.LOCAL)
    gravity = pin.computeGeneralizedGravity(model, data, q)
    if not gravity.flags.owndata:  # a view of data.g would change with the next step
        gravity = gravity.copy()
    # CoM from the placements data.oMi the two calls above computed for q (no third kinematics pass)
    com_world = pin.centerOfMass(model, data, pin.KinematicLevel.POSITION, False).tolist()

    # Poses on Python floats. gT_f comes straight from q (the free-flyer root, model.uav_pose).
    q_values = q.tolist()
    x, y, z = r_f = q_values[:3]
    R_f = quaternion_rows(q_values[3:7])
    T_e = ee.homogeneous  # gT_e (a copy)
    (e00, e01, e02, e03), (e10, e11, e12, e13), (e20, e21, e22, e23), _ = T_e.tolist()
    R_e = ((e00, e01, e02), (e10, e11, e12), (e20, e21, e22))
    R_fe = mat3_T_mat3(R_f, R_e)  # ^fR_e = R_f^T R_e
    r_ef = mat3_T_vec(R_f, (e03 - x, e13 - y, e23 - z))  # ^f r_e/f = R_f^T (r_e - r_f)
    phi_e = rpy_angles(R_fe)
    Q_inv = rate_map_inverse_rows(phi_e[0], phi_e[1])

    xi_q = v.copy()
    v_e_world = mat3_vec(R_e, jac[:3].dot(xi_q).tolist())  # gR_e times the linear part of V_e
    c0, c1, c2 = com_world
    com_f = mat3_T_vec(R_f, (c0 - x, c1 - y, c2 - z))  # R_f^T (com - r_f)

    # The small results and T are views of one array: one allocation instead of ten.
    packed = np.fromiter(
        (*r_f, *R_f[0], *R_f[1], *R_f[2], *rpy_angles(R_f), *com_f, *r_ef, *phi_e, *v_e_world, *q_values[7:])
        + _block_diagonal_entries(R_fe, Q_inv),  # T = diag(^fR_e, ^eQ_f^-1), Lemma 2
        float,
        69,
    )
    T = packed[33:69].reshape(6, 6)
    J_eq = jac[:, 6:].copy()  # contiguous: the products with it are cheaper
    qdot_m = xi_q[6:]
    # positional: keyword matching costs ~1 us for 19 fields
    return Sensed(
        packed[0:3],  # r_f
        packed[3:12].reshape(3, 3),  # R_f
        packed[12:15],  # phi_f
        xi_q[:3],  # v_f
        xi_q[3:6],  # w_f
        packed[27:33],  # q_m
        qdot_m,
        xi_q,
        gravity,
        packed[15:18],  # com_f
        packed[18:24],  # x_e
        T.dot(J_eq.dot(qdot_m)),  # xdot_e = T J_eq qdot_m (Lemma 2)
        T[:3, :3],  # R_fe
        jac[:, :6],  # J_ef
        J_eq,
        T,
        T_e[:3, 3],  # r_e
        T_e[:3, :3],  # R_e
        packed[24:27],  # v_e_world
    )


def _block_diagonal_entries(A: Rows, B: Rows) -> tuple[float, ...]:
    """The 36 entries (row-major) of diag(A, B) for two 3x3 matrices given by their rows."""
    (a00, a01, a02), (a10, a11, a12), (a20, a21, a22) = A
    (b00, b01, b02), (b10, b11, b12), (b20, b21, b22) = B
    return (
        (a00, a01, a02, 0.0, 0.0, 0.0, a10, a11, a12, 0.0, 0.0, 0.0, a20, a21, a22, 0.0, 0.0, 0.0)
        + (0.0, 0.0, 0.0, b00, b01, b02, 0.0, 0.0, 0.0, b10, b11, b12, 0.0, 0.0, 0.0, b20, b21, b22)
    )


def transform_T(R_fe: Array, phi_e: Array) -> Array:
    """T = diag(^fR_e, ^eQ_f^-1) of Lemma 2."""
    rows = R_fe.tolist() if isinstance(R_fe, np.ndarray) else R_fe
    entries = _block_diagonal_entries(rows, rate_map_inverse_rows(phi_e[0], phi_e[1]))
    return np.fromiter(entries, float, 36).reshape(6, 6)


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
