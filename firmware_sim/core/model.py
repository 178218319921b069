"""The UAV-M model: the shipped URDF (uavm_sitl/contracts/models/uavm.urdf) loaded by Pinocchio with a free-flyer root.

The root joint sits at the UAV's centre of mass, so Pinocchio's generalized
velocity is the paper's xi_q = (V_f, qdot_m) (eq. 1) with V_f the body twist of
the fuselage frame {f} (FLU, thrust along +z). The world {g} is ENU with gravity
along -z. The model is built once; every simulator makes its own ``pin.Data``.

Configuration layout: q = (g r_f [3], quaternion xyzw of gR_f [4], q_m [6]).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path

import numpy as np
import pinocchio as pin
from numpy.typing import NDArray

from firmware_sim.core.arm_poses import NOMINAL_ARM_Q
from uavm_sitl.contracts.errors import ModelError
from uavm_sitl.contracts.models import URDF_PATH
from uavm_sitl.contracts.rotations import matrix_from_rpy, quaternion_from_rows, rpy_from_matrix

Array = NDArray[np.float64]

DEFAULT_URDF = URDF_PATH  # in the contracts: the ground client draws the same file

EE_FRAME = "tool"
ARM_JOINTS = ("a1", "a2", "a3", "a4", "a5", "a6")
# The arm's outline for ground clearance: capsules of radius ARM_LINK_RADIUS (the links'
# LINK_RADIUS in tools/make_urdf.py) between these frames' origins, which lie on the link axes
# (base mount-a2, upper arm a2-a4, forearm a4-a6, hand a6-tool). A capsule's lowest point is its
# lowest end minus the radius, so the frames' heights bound the arm from below.
ARM_OUTLINE_FRAMES = ("mount", "a2", "a4", "a6", EE_FRAME)
ARM_LINK_RADIUS = 0.06


@dataclass(frozen=True)
class UavmModel:
    """Everything static about the UAV-M: Pinocchio model, frame ids, limits, mass."""

    model: pin.Model
    urdf_path: Path
    ee_frame_id: int
    total_mass: float
    arm_lower: Array
    arm_upper: Array
    arm_joint_names: tuple[str, ...]

    @property
    def nq(self) -> int:
        return int(self.model.nq)

    @property
    def nv(self) -> int:
        return int(self.model.nv)

    def create_data(self) -> pin.Data:
        return self.model.createData()

    def com_in_fuselage(self, q_m: Array) -> Array:
        """^f r_CoM/f (m): centre of mass of the whole UAV-M from {f}, in {f}."""
        q = configuration(np.zeros(3), np.zeros(3), q_m)
        data = self.create_data()
        return np.array(pin.centerOfMass(self.model, data, q))


@lru_cache(maxsize=4)
def load_model(urdf_path: Path = DEFAULT_URDF) -> UavmModel:
    """Load ``urdf_path`` with a free-flyer root; cached, the model is read-only afterwards."""
    path = Path(urdf_path)
    if not path.is_file():
        raise ModelError(f"URDF not found: {path}")
    try:
        model = pin.buildModelFromUrdf(str(path), pin.JointModelFreeFlyer())
    except Exception as exc:  # Pinocchio raises plain RuntimeError/ValueError on bad URDFs
        raise ModelError(f"cannot load {path}: {exc}") from None
    names = tuple(model.names[1:])
    if names[0] != "root_joint" or names[1:] != ARM_JOINTS:
        raise ModelError(f"{path}: expected joints root_joint + {ARM_JOINTS}, found {names}")
    if not model.existFrame(EE_FRAME):
        raise ModelError(f"{path}: no end-effector frame {EE_FRAME!r}")
    lower = np.array(model.lowerPositionLimit[7:])
    upper = np.array(model.upperPositionLimit[7:])
    mass = model_mass(model)
    return UavmModel(
        model=model,
        urdf_path=path,
        ee_frame_id=int(model.getFrameId(EE_FRAME)),
        total_mass=mass,
        arm_lower=lower,
        arm_upper=upper,
        arm_joint_names=ARM_JOINTS,
    )


@dataclass(frozen=True)
class Payload:
    """A point mass (kg) held at ``position`` (m) in the tool frame {e}: what the arm carries."""

    mass: float
    position: tuple[float, float, float] = (0.0, 0.0, 0.0)

    @classmethod
    def from_params(cls, params: Mapping[str, float], mass: float | None = None) -> Payload:
        """The plant's payload (SIM_PAYLOAD_*), or ``mass`` at the plant's payload position."""
        where = (float(params["SIM_PAYLOAD_X"]), float(params["SIM_PAYLOAD_Y"]), float(params["SIM_PAYLOAD_Z"]))
        return cls(float(params["SIM_PAYLOAD_M"]) if mass is None else float(mass), where)


def with_payload(model: pin.Model, ee_frame_id: int, payload: Payload) -> pin.Model:
    """A copy of ``model`` whose tool body (the tool frame's parent joint) also carries ``payload``.

    A point mass has no rotational inertia about itself; Pinocchio adds it to the body's
    spatial inertia (mass, CoM and inertia about the joint all change).
    """
    out = model.copy()
    if payload.mass <= 0.0:
        return out
    frame = model.frames[ee_frame_id]
    joint = int(frame.parentJoint)
    point = frame.placement.act(np.asarray(payload.position, dtype=float))  # {e} -> the joint's frame
    out.inertias[joint] = out.inertias[joint] + pin.Inertia(float(payload.mass), point, np.zeros((3, 3)))
    return out


def model_mass(model: pin.Model) -> float:
    """kg: the sum of the bodies' masses."""
    return float(sum(inertia.mass for inertia in model.inertias))


def configuration(position: Array, rpy: Array, q_m: Array) -> Array:
    """Pack the UAV position (m, {g}), its RPY (rad) and the joint angles into Pinocchio's q."""
    quat = quaternion_from_rows(matrix_from_rpy(np.asarray(rpy, dtype=float)).tolist())  # not pin.Quaternion(R): it leaks
    return np.concatenate((np.asarray(position, dtype=float), quat, np.asarray(q_m, dtype=float)))


def uav_pose(q: Array) -> tuple[Array, Array]:
    """(g r_f, g R_f) from Pinocchio's q."""
    rotation = pin.Quaternion(q[6], q[3], q[4], q[5]).toRotationMatrix()
    return q[:3].copy(), rotation


def uav_rpy(q: Array) -> Array:
    return rpy_from_matrix(uav_pose(q)[1])


def ee_pose_in_fuselage(uavm: UavmModel, data: pin.Data, q_m: Array) -> pin.SE3:
    """^fT_e: pose of {e} in {f} for joint angles ``q_m`` (the fuselage pose does not matter)."""
    q = configuration(np.zeros(3), np.zeros(3), q_m)
    pin.framesForwardKinematics(uavm.model, data, q)
    return data.oMf[uavm.ee_frame_id].copy()


def solve_arm_ik(
    uavm: UavmModel,
    x_e: Array,
    seed: Array = NOMINAL_ARM_Q,
    tolerance: float = 1e-10,
    max_iterations: int = 200,
) -> Array:
    """Joint angles q_m (rad) with x_e(q_m) = ``x_e`` (m, rad in {f}), by damped Newton from ``seed``.

    Raises :class:`ModelError` if the pose is unreachable or needs a joint beyond its limits.
    """
    data = uavm.create_data()
    target = pin.SE3(matrix_from_rpy(np.asarray(x_e[3:], dtype=float)), np.asarray(x_e[:3], dtype=float))
    q_m = np.array(seed, dtype=float)
    for _ in range(max_iterations):
        current = ee_pose_in_fuselage(uavm, data, q_m)
        error = pin.log6(current.actInv(target)).vector
        if np.linalg.norm(error) < tolerance:
            break
        q = configuration(np.zeros(3), np.zeros(3), q_m)
        jac = pin.computeFrameJacobian(uavm.model, data, q, uavm.ee_frame_id, pin.LOCAL)[:, 6:]
        step = np.linalg.solve(jac.T @ jac + 1e-9 * np.eye(6), jac.T @ error)
        q_m = q_m + step * min(1.0, 0.3 / max(np.linalg.norm(step), 1e-12))
    else:
        raise ModelError(f"x_e = {np.round(x_e, 3).tolist()} is not reachable from the seed configuration")
    if np.any(q_m < uavm.arm_lower) or np.any(q_m > uavm.arm_upper):
        raise ModelError(f"x_e = {np.round(x_e, 3).tolist()} needs joint angles beyond their limits")
    return q_m


def arm_outline_world(uavm: UavmModel, data: pin.Data, q: Array) -> Array:
    """Positions (m, {g}) of the :data:`ARM_OUTLINE_FRAMES` origins for configuration ``q`` (5 x 3)."""
    pin.framesForwardKinematics(uavm.model, data, q)
    return np.array([data.oMf[uavm.model.getFrameId(name)].translation for name in ARM_OUTLINE_FRAMES])


def arm_lowest_point(uavm: UavmModel, data: pin.Data, q: Array) -> float:
    """Height (m, {g} z) of the lowest point of the arm's capsules (:data:`ARM_OUTLINE_FRAMES`) at ``q``."""
    return float(arm_outline_world(uavm, data, q)[:, 2].min()) - ARM_LINK_RADIUS
