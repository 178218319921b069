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

import math

import numpy as np
import pinocchio as pin
from numpy.typing import NDArray

from firmware_sim.core.jit import kernel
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


# Layout of the packed vector :func:`sense_terms` fills (offsets into ``Sensed.packed``).
R_F, R_F_MAT, PHI_F, COM_F, X_E, V_E_WORLD, Q_M = 0, 3, 12, 15, 18, 24, 27
T_MAT, XDOT_E, J_EQ, XI_Q, R_E, R_E_MAT = 33, 69, 75, 111, 123, 126
SENSED_SIZE = 135


class Sensed:
    """Full state of the UAV-M at one instant, in the paper's frames and SI units.

    Built once per control step and only read afterwards. Every field is a view of one
    packed vector (:data:`SENSED_SIZE` floats, filled by the compiled :func:`sense_terms`)
    made when it is read, plus the frame Jacobian and g(q): building it costs one object.
    """

    __slots__ = ("gravity", "jacobian", "packed")

    def __init__(self, packed: Array, jacobian: Array, gravity: Array) -> None:
        self.packed = packed  # see the offsets above
        self.jacobian = jacobian  # 6x12 body Jacobian of {e} (LOCAL): (J_ef, J_eq)
        self.gravity = gravity  # g(q) of eq. (2), 12 entries: (g_t, g_r, g_m)

    r_f = property(lambda self: self.packed[0:3], doc="g r_f (m), UAV position in {g} (ENU)")
    R_f = property(lambda self: self.packed[3:12].reshape(3, 3), doc="gR_f, rotation {g} <- {f}")
    phi_f = property(lambda self: self.packed[12:15], doc="g phi_f (rad), RPY of gR_f")
    com_f = property(lambda self: self.packed[15:18], doc="^f r_CoM/f (m)")
    x_e = property(lambda self: self.packed[18:24], doc="(^f r_e/f, ^f phi_e), Section II")
    v_e_world = property(lambda self: self.packed[24:27], doc="velocity of the origin of {e} in {g} (m/s)")
    q_m = property(lambda self: self.packed[27:33], doc="joint angles (rad)")
    T = property(lambda self: self.packed[33:69].reshape(6, 6), doc="T = diag(^fR_e, ^eQ_f^-1), Lemma 2")
    R_fe = property(lambda self: self.packed[33:69].reshape(6, 6)[:3, :3], doc="^fR_e")
    xdot_e = property(lambda self: self.packed[69:75], doc="T J_eq qdot_m, Lemma 2")
    J_eq = property(lambda self: self.packed[75:111].reshape(6, 6), doc="6x6, V_e = J_ef V_f + J_eq qdot_m")
    J_ef = property(lambda self: self.jacobian[:, :6], doc="6x6")
    xi_q = property(lambda self: self.packed[111:123], doc="(V_f, qdot_m)")
    v_f = property(lambda self: self.packed[111:114], doc="body linear velocity of {f} (m/s, in {f})")
    w_f = property(lambda self: self.packed[114:117], doc="body angular velocity of {f} (rad/s, in {f})")
    qdot_m = property(lambda self: self.packed[117:123], doc="joint rates (rad/s)")
    r_e = property(lambda self: self.packed[123:126], doc="g r_e (m), end-effector position in {g}")
    R_e = property(lambda self: self.packed[126:135].reshape(3, 3), doc="gR_e")


_quaternion_rows = kernel(quaternion_rows)
_mat3_T_mat3 = kernel(mat3_T_mat3)
_mat3_T_vec = kernel(mat3_T_vec)
_mat3_vec = kernel(mat3_vec)
_rpy_angles = kernel(rpy_angles)
_rate_map_inverse_rows = kernel(rate_map_inverse_rows)


@kernel
def sense_terms(q: Array, v: Array, T_e: Array, jacobian: Array, com_world: Array, out: Array) -> None:
    """Fill ``out`` (:data:`SENSED_SIZE`) from (q, v) and the Pinocchio results for them.

    ``T_e``: gT_e (4x4) of {e}; ``jacobian``: its LOCAL frame Jacobian (6x12);
    ``com_world``: the CoM (m, {g}). gT_f comes straight from q (the free-flyer root).
    """
    x, y, z = q[0], q[1], q[2]
    R_f = _quaternion_rows((q[3], q[4], q[5], q[6]))
    R_e = (
        (T_e[0, 0], T_e[0, 1], T_e[0, 2]),
        (T_e[1, 0], T_e[1, 1], T_e[1, 2]),
        (T_e[2, 0], T_e[2, 1], T_e[2, 2]),
    )
    R_fe = _mat3_T_mat3(R_f, R_e)  # ^fR_e = R_f^T R_e
    r_ef = _mat3_T_vec(R_f, (T_e[0, 3] - x, T_e[1, 3] - y, T_e[2, 3] - z))  # ^f r_e/f = R_f^T (r_e - r_f)
    phi_e = _rpy_angles(R_fe)
    Q_inv = _rate_map_inverse_rows(phi_e[0], phi_e[1])
    l0 = l1 = l2 = 0.0
    for k in range(12):  # the linear part of V_e = J xi_q
        l0 += jacobian[0, k] * v[k]
        l1 += jacobian[1, k] * v[k]
        l2 += jacobian[2, k] * v[k]
    linear = (l0, l1, l2)
    v_e_world = _mat3_vec(R_e, linear)  # gR_e times the linear part of V_e
    com_f = _mat3_T_vec(R_f, (com_world[0] - x, com_world[1] - y, com_world[2] - z))  # R_f^T (com - r_f)
    phi_f = _rpy_angles(R_f)
    out[0], out[1], out[2] = x, y, z
    for i in range(3):
        for j in range(3):
            out[3 + 3 * i + j] = R_f[i][j]
            out[126 + 3 * i + j] = R_e[i][j]
        out[12 + i] = phi_f[i]
        out[15 + i] = com_f[i]
        out[18 + i] = r_ef[i]
        out[21 + i] = phi_e[i]
        out[24 + i] = v_e_world[i]
        out[123 + i] = T_e[i, 3]
    for i in range(6):
        out[27 + i] = q[7 + i]
    T = out[33:69].reshape(6, 6)  # T = diag(^fR_e, ^eQ_f^-1), Lemma 2
    T[:, :] = 0.0
    for i in range(3):
        for j in range(3):
            T[i, j] = R_fe[i][j]
            T[3 + i, 3 + j] = Q_inv[i][j]
    J_eq = out[75:111].reshape(6, 6)
    J_eq[:, :] = jacobian[:, 6:]
    for k in range(12):
        out[111 + k] = v[k]
    qdot_m = v[6:]
    for i in range(6):  # xdot_e = T J_eq qdot_m (Lemma 2)
        acc = 0.0
        for j in range(6):
            inner = 0.0
            for k in range(6):
                inner += J_eq[j, k] * qdot_m[k]
            acc += T[i, j] * inner
        out[69 + i] = acc


def sense(model: pin.Model, ee_frame_id: int, data: pin.Data, q: Array, v: Array) -> Sensed:
    """Run kinematics, the end-effector Jacobian, gravity and CoM for (q, v).

    ``model`` carries the gravity used for g(q) (the dynamics' copy of the UAV-M model).
    """
    jacobian, T_e, gravity, com_world = pinocchio_terms(model, ee_frame_id, data, q)
    packed = np.empty(SENSED_SIZE)
    sense_terms(q, v, T_e, jacobian, com_world, packed)
    return Sensed(packed, jacobian, gravity)


def pinocchio_terms(model: pin.Model, ee_frame_id: int, data: pin.Data, q: Array) -> tuple[Array, Array, Array, Array]:
    """(frame Jacobian of {e} (LOCAL), gT_e, g(q), CoM in {g}): the Pinocchio passes a step needs for q, once each."""
    pin.computeJointJacobians(model, data, q)
    T_e = pin.updateFramePlacement(model, data, ee_frame_id).homogeneous
    jacobian = pin.getFrameJacobian(model, data, ee_frame_id, pin.LOCAL)
    gravity = pin.computeGeneralizedGravity(model, data, q)
    if not gravity.flags.owndata:  # a view of data.g would change with the next step
        gravity = gravity.copy()
    # CoM from the placements data.oMi the two calls above computed for q (no third kinematics pass)
    com_world = pin.centerOfMass(model, data, pin.KinematicLevel.POSITION, False)
    return jacobian, T_e, gravity, com_world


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


@kernel
def smallest_singular_value(A: Array) -> float:
    """sigma_min of a square matrix (here J_eq: how close the arm is to a singularity), by one-sided Jacobi.

    Hestenes' method: plane rotations orthogonalise the columns of a copy of A until every
    pair is orthogonal to machine precision; the singular values are then the column norms.
    It is accurate for small singular values too (relative precision), with no LAPACK.
    """
    U = A.copy()
    n = U.shape[1]
    for _ in range(60):  # sweeps; a 6x6 converges in well under ten
        rotated = False
        for i in range(n - 1):
            for j in range(i + 1, n):
                alpha = beta = gamma = 0.0
                for k in range(U.shape[0]):
                    alpha += U[k, i] * U[k, i]
                    beta += U[k, j] * U[k, j]
                    gamma += U[k, i] * U[k, j]
                if gamma == 0.0 or abs(gamma) <= 1e-15 * math.sqrt(alpha * beta):
                    continue
                rotated = True
                zeta = (beta - alpha) / (2.0 * gamma)
                t = math.copysign(1.0, zeta) / (abs(zeta) + math.sqrt(1.0 + zeta * zeta))
                c = 1.0 / math.sqrt(1.0 + t * t)
                s = c * t
                for k in range(U.shape[0]):
                    u_ki, u_kj = U[k, i], U[k, j]
                    U[k, i] = c * u_ki - s * u_kj
                    U[k, j] = s * u_ki + c * u_kj
        if not rotated:
            break
    smallest = math.inf
    for j in range(n):
        norm = 0.0
        for k in range(U.shape[0]):
            norm += U[k, j] * U[k, j]
        smallest = min(smallest, math.sqrt(norm))
    return smallest
