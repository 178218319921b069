"""The plant's true state, beside what the controllers believe. No I/O, no clock.

With the sensed chain (``SIM_SENSED = 1``) the controllers read the estimator's state
(:mod:`firmware_sim.core.sensing`), while the environment, the ground and the port-energy
meters act on the truth. :func:`true_state` computes the truth a step needs on Python floats
from (q, v) and one forward-kinematics pass on its own ``pin.Data`` (about 3 us, against
about 25 us for a full :func:`~firmware_sim.core.kinematics.sense`); :func:`sensor_truth`
is what the sensors measure. Frames: {g} ENU, {f} FLU, {e} the tool; SI units.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin
from numpy.typing import NDArray

from firmware_sim.core.sensors.readings import Truth, Vec3
from uavm_sitl.contracts.rotations import Rows3, mat3_T_mat3, mat3_T_vec, mat3_vec, quaternion_rows, rpy_angles

Array = NDArray[np.float64]


@dataclass(slots=True)
class TruthState:
    """The true pose and twist of the UAV-M at the start of a step (recorded and streamed beside the estimate).

    ``phi_f`` and ``x_e`` are computed when read (the step itself needs neither). Read-only by
    convention, not frozen: it is built every step, and a frozen dataclass costs ~2.5 us more to build.
    """

    r_f: Vec3  # m, g r_f
    R_f: Rows3  # rows of gR_f
    v_f: Vec3  # m/s, body linear velocity of {f}, in {f}
    w_f: Vec3  # rad/s, body angular velocity of {f}, in {f}
    q_m: tuple[float, ...]  # rad
    qdot_m: tuple[float, ...]  # rad/s
    r_e: Vec3  # m, g r_e
    R_e: Rows3  # rows of gR_e
    v_e_world: Vec3  # m/s, velocity of the origin of {e} in {g}

    @property
    def phi_f(self) -> Vec3:
        """rad: RPY of gR_f."""
        return rpy_angles(self.R_f)

    @property
    def x_e(self) -> tuple[float, float, float, float, float, float]:
        """(^f r_e/f (m), ^f phi_e (rad)) of Section II."""
        (x, y, z), (e0, e1, e2) = self.r_f, self.r_e
        r_ef = mat3_T_vec(self.R_f, (e0 - x, e1 - y, e2 - z))
        return (*r_ef, *rpy_angles(mat3_T_mat3(self.R_f, self.R_e)))

    def v_g(self) -> Vec3:
        """m/s: the velocity of the origin of {f} in {g}."""
        return mat3_vec(self.R_f, self.v_f)


def true_state(model: pin.Model, data: pin.Data, ee_frame_id: int, q: Array, v: Array) -> TruthState:
    """The truth of (q, v): one forward-kinematics pass (placements and velocities) into ``data``.

    ``data`` is the truth's own (the controllers' sense() fills another with the estimate);
    its ``oMi`` afterwards hold the true joint placements (the ground clearance reads them).
    """
    return true_kinematics(model, data, ee_frame_id, q, v)[0]


def true_kinematics(
    model: pin.Model, data: pin.Data, ee_frame_id: int, q: Array, v: Array
) -> tuple[TruthState, Array, Array]:
    """:func:`true_state`, with the arrays it is made of: gT_e (4x4) and the velocity of the origin of {e} in {g}."""
    pin.forwardKinematics(model, data, q, v)
    T_e = pin.updateFramePlacement(model, data, ee_frame_id).homogeneous
    v_e_array = pin.getFrameVelocity(model, data, ee_frame_id, pin.LOCAL_WORLD_ALIGNED).linear
    v_e = v_e_array.tolist()
    q_values, v_values = q.tolist(), v.tolist()
    x, y, z = q_values[:3]
    R_f = quaternion_rows(q_values[3:7])
    (e00, e01, e02, e03), (e10, e11, e12, e13), (e20, e21, e22, e23), _ = T_e.tolist()
    state = TruthState(
        (x, y, z),
        R_f,
        (v_values[0], v_values[1], v_values[2]),
        (v_values[3], v_values[4], v_values[5]),
        tuple(q_values[7:]),
        tuple(v_values[6:]),
        (e03, e13, e23),
        ((e00, e01, e02), (e10, e11, e12), (e20, e21, e22)),
        (v_e[0], v_e[1], v_e[2]),
    )
    return state, T_e, v_e_array


def specific_force(ddq: Array, v: Array, R_f: Rows3, gravity: float) -> Vec3:
    """m/s^2, in {f}: what an ideal accelerometer at the origin of {f} reads.

    ``ddq`` is the free-flyer's acceleration from ABA (its linear part the spatial body
    acceleration); the classical acceleration of the origin adds w_f x v_f, and the
    accelerometer reads it less gravity: f = a + R_f^T (0, 0, g).
    """
    a0, a1, a2 = ddq[:3].tolist()
    v0, v1, v2, w0, w1, w2 = v[:6].tolist()
    _, _, (g0, g1, g2) = R_f  # R_f^T (0, 0, g) is g times the third row of R_f
    return (
        a0 + w1 * v2 - w2 * v1 + gravity * g0,
        a1 + w2 * v0 - w0 * v2 + gravity * g1,
        a2 + w0 * v1 - w1 * v0 + gravity * g2,
    )


def sensor_truth(t: float, state: TruthState, specific_force_f: Vec3) -> Truth:
    """What the sensors measure at ``t`` (s)."""
    return Truth(t, state.r_f, state.R_f, state.v_g(), state.w_f, specific_force_f, state.q_m, state.qdot_m)
