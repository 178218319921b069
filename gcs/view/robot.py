"""The robot description as the ground client reads it: the shipped URDF's joints and visuals, in numpy.

The ground client never imports the vehicle (firmware_sim, Pinocchio), so the 3D view computes the
links' poses itself from the one URDF both sides read (:data:`uavm_sitl.contracts.models.URDF_PATH`):

- :class:`Robot` -- the joint chain from ``fuselage`` ({f}) to ``tool`` ({e}) and each link's visuals;
  :meth:`Robot.joint_transforms` gives every joint's transform for rows of joint angles q_m (rad),
  :meth:`Robot.link_poses` each link's pose in {f}, :meth:`Robot.tool_in_world` the position of {e} in {g}.
- :func:`quaternion_xyzw` / :func:`matrices_of` -- rotation matrices <-> quaternions (x, y, z, w), per row.

A transform (R, p) of child in parent maps child coordinates to parent ones: x_parent = R x_child + p.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from collections.abc import Sequence
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from uavm_sitl.contracts.models import URDF_PATH
from uavm_sitl.contracts.rotations import matrix_from_rpy

Array = NDArray[np.float64]
ROOT_LINK = "fuselage"
TOOL_LINK = "tool"
ARM_JOINTS = ("a1", "a2", "a3", "a4", "a5", "a6")


@dataclass(frozen=True)
class Joint:
    """One URDF joint: ``child`` in ``parent`` at ``origin`` (R, p), turning about ``axis`` when revolute."""

    name: str
    kind: str  # "fixed" or "revolute"
    parent: str
    child: str
    rotation: Array  # 3x3, the origin's rotation (URDF rpy: R = Rz(y) Ry(p) Rx(r))
    translation: Array  # m
    axis: Array  # unit vector in the child frame


@dataclass(frozen=True)
class Visual:
    """One ``<visual>`` primitive of a link, at (R, p) in the link's frame; sizes in m, colour RGBA 0-1."""

    link: str
    shape: str  # "box", "cylinder" (along its z) or "sphere"
    size: tuple[float, float, float]  # box: edges; cylinder: (radius, radius, length); sphere: (r, r, r)
    rotation: Array
    translation: Array
    rgba: tuple[float, float, float, float]


def axis_angle_matrices(axis: Array, angles: Array) -> Array:
    """Rodrigues: the rotations by ``angles`` (rad, N) about the unit ``axis``, shape (N, 3, 3)."""
    x, y, z = axis
    k = np.array(((0.0, -z, y), (z, 0.0, -x), (-y, x, 0.0)))
    s = np.sin(angles)[:, None, None]
    c = np.cos(angles)[:, None, None]
    return np.eye(3) + s * k + (1.0 - c) * (k @ k)


def quaternion_xyzw(rotations: Array) -> Array:
    """Unit quaternions (x, y, z, w), w >= 0, of rotation matrices (..., 3, 3) (Shepperd's method, per row)."""
    m = np.asarray(rotations, dtype=float)
    r = m.reshape(-1, 3, 3)
    diag = np.stack((r[:, 0, 0], r[:, 1, 1], r[:, 2, 2]), axis=1)
    trace = diag.sum(axis=1)
    # the four candidate forms; each row uses the one with the largest (best-conditioned) divisor
    big = np.column_stack((diag, trace))
    pick = np.argmax(big, axis=1)
    s = 2.0 * np.sqrt(np.maximum(1.0 + 2.0 * big[np.arange(r.shape[0]), pick] - trace, 1e-300))
    d21, d02, d10 = r[:, 2, 1] - r[:, 1, 2], r[:, 0, 2] - r[:, 2, 0], r[:, 1, 0] - r[:, 0, 1]
    s01, s02, s12 = r[:, 0, 1] + r[:, 1, 0], r[:, 0, 2] + r[:, 2, 0], r[:, 1, 2] + r[:, 2, 1]
    forms = np.stack((
        np.column_stack((0.25 * s, s01 / s, s02 / s, d21 / s)),  # x largest
        np.column_stack((s01 / s, 0.25 * s, s12 / s, d02 / s)),  # y largest
        np.column_stack((s02 / s, s12 / s, 0.25 * s, d10 / s)),  # z largest
        np.column_stack((d21 / s, d02 / s, d10 / s, 0.25 * s)),  # w largest
    ))  # fmt: skip
    q = forms[pick, np.arange(r.shape[0])]
    q *= np.where(q[:, 3:4] < 0.0, -1.0, 1.0)
    return q.reshape((*m.shape[:-2], 4))


def matrices_of(quaternions_xyzw: Array) -> Array:
    """Rotation matrices (N, 3, 3) of quaternions (N, 4) (x, y, z, w), normalised first."""
    q = np.asarray(quaternions_xyzw, dtype=float).reshape(-1, 4)
    q = q / np.linalg.norm(q, axis=1, keepdims=True)
    x, y, z, w = q.T
    return np.stack((
        np.stack((1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)), axis=-1),
        np.stack((2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)), axis=-1),
        np.stack((2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)), axis=-1),
    ), axis=1)  # fmt: skip


def _floats(text: str | None, n: int = 3) -> tuple[float, ...]:
    values = tuple(float(v) for v in (text or " ".join(["0"] * n)).split())
    if len(values) != n:
        raise ValueError(f"expected {n} numbers, got {text!r}")
    return values


def _origin(element: ET.Element) -> tuple[Array, Array]:
    origin = element.find("origin")
    xyz = _floats(origin.get("xyz") if origin is not None else None)
    rpy = _floats(origin.get("rpy") if origin is not None else None)
    return matrix_from_rpy(np.array(rpy)), np.array(xyz)  # URDF's rpy: Rz(y) Ry(p) Rx(r), as the contracts'


def _visual(link: str, element: ET.Element) -> Visual | None:
    geometry = element.find("geometry")
    if geometry is None or len(geometry) == 0:
        return None
    shape = geometry[0]
    if shape.tag == "box":
        size = _floats(shape.get("size"))
    elif shape.tag == "cylinder":
        r = float(shape.get("radius", "0"))
        size = (r, r, float(shape.get("length", "0")))
    elif shape.tag == "sphere":
        r = float(shape.get("radius", "0"))
        size = (r, r, r)
    else:
        return None  # meshes: the shipped model has none
    colour = element.find("material/color")
    rgba = _floats(colour.get("rgba"), 4) if colour is not None else (0.7, 0.7, 0.7, 1.0)
    rotation, translation = _origin(element)
    return Visual(link, shape.tag, (float(size[0]), float(size[1]), float(size[2])), rotation, translation,
                  (rgba[0], rgba[1], rgba[2], rgba[3]))


@dataclass(frozen=True)
class Robot:
    """The UAV-M's kinematic chain and visuals read from a URDF (the shipped one by default)."""

    path: Path
    name: str
    joints: tuple[Joint, ...]  # parent before child, from ``fuselage`` to ``tool``
    visuals: tuple[Visual, ...]

    @classmethod
    def load(cls, path: Path = URDF_PATH) -> Robot:
        """Read ``path``; ValueError with the reason if it is not the UAV-M's chain."""
        return _load(Path(path))

    @property
    def links(self) -> tuple[str, ...]:
        """Every link, the root first."""
        return (ROOT_LINK, *(j.child for j in self.joints))

    def joint_transforms(self, q_m: Array) -> list[tuple[Joint, Array, Array]]:
        """Each joint's (joint, R (N, 3, 3), p (N, 3)): child in parent for the rows of ``q_m`` (N, 6) rad."""
        q = np.atleast_2d(np.asarray(q_m, dtype=float))
        n = q.shape[0]
        out = []
        for joint in self.joints:
            rotation = np.broadcast_to(joint.rotation, (n, 3, 3))
            if joint.kind == "revolute":
                rotation = rotation @ axis_angle_matrices(joint.axis, q[:, ARM_JOINTS.index(joint.name)])
            out.append((joint, np.array(rotation), np.broadcast_to(joint.translation, (n, 3)).copy()))
        return out

    def link_poses(self, q_m: Array) -> dict[str, tuple[Array, Array]]:
        """Each link's pose in {f}: (R (N, 3, 3), p (N, 3)) for the rows of ``q_m``."""
        n = np.atleast_2d(q_m).shape[0]
        poses = {ROOT_LINK: (np.broadcast_to(np.eye(3), (n, 3, 3)).copy(), np.zeros((n, 3)))}
        for joint, rotation, translation in self.joint_transforms(q_m):
            r_parent, p_parent = poses[joint.parent]
            poses[joint.child] = (r_parent @ rotation, p_parent + np.einsum("nij,nj->ni", r_parent, translation))
        return poses

    def tool_in_world(self, r_f: Array, quat_xyzw: Array, q_m: Array) -> Array:
        """Position (m, {g}) of {e} for rows of r_f (N, 3), the quaternion of {f} in {g} (N, 4), q_m (N, 6)."""
        _, p_tool = self.link_poses(q_m)[TOOL_LINK]
        rotation = matrices_of(quat_xyzw)
        return np.asarray(r_f, dtype=float).reshape(-1, 3) + np.einsum("nij,nj->ni", rotation, p_tool)


@lru_cache(maxsize=4)
def _load(path: Path) -> Robot:
    try:
        root = ET.parse(path).getroot()
    except (OSError, ET.ParseError) as exc:
        raise ValueError(f"cannot read the robot description {path}: {exc}") from None
    by_parent: dict[str, list[Joint]] = {}
    for element in root.findall("joint"):
        rotation, translation = _origin(element)
        axis_element = element.find("axis")
        axis = np.array(_floats(axis_element.get("xyz") if axis_element is not None else "1 0 0"))
        joint = Joint(element.get("name", ""), element.get("type", "fixed"), element.find("parent").get("link"),
                      element.find("child").get("link"), rotation, translation, axis / np.linalg.norm(axis))
        by_parent.setdefault(joint.parent, []).append(joint)
    chain: list[Joint] = []
    link = ROOT_LINK
    while link in by_parent:
        (joint,) = by_parent[link]  # a chain: one child per link
        chain.append(joint)
        link = joint.child
    revolute = tuple(j.name for j in chain if j.kind == "revolute")
    if link != TOOL_LINK or revolute != ARM_JOINTS:
        raise ValueError(f"{path}: expected a chain {ROOT_LINK} -> {TOOL_LINK} through {ARM_JOINTS}, found {revolute}")
    visuals = tuple(v for element in root.findall("link") for ve in element.findall("visual")
                    if (v := _visual(element.get("name", ""), ve)) is not None)
    return Robot(path, root.get("name", "robot"), tuple(chain), visuals)


def as_rows(values: Sequence[float] | Array, width: int) -> Array:
    """``values`` as an (N, width) float array (one row given flat is N = 1)."""
    return np.asarray(values, dtype=float).reshape(-1, width)
