"""The UAV-M in Rerun: the links drawn from the robot description, the environment, set-points, trail, contact.

Interface (the live view ``uavm-gcs view`` and the offline ``.rrd`` writers use the same calls):

- :meth:`Scene.from_description` -- the scene of the shipped URDF in an environment ("none", "wall",
  "springs"); :meth:`Scene.log_static` logs the geometry (static), :meth:`Scene.log_pose` one pose,
  :meth:`Scene.log_poses` many at once (columns: what the offline writers use).
- :func:`pose_rows` -- the rows of a 1 kHz series drawn in 3D (:data:`POSE_PERIOD_S`);
- :func:`blueprint` -- the layout: the 3D scene beside the plots of :mod:`gcs.view.series`.

Frames and units: {g} ENU world (Rerun's root frame ``tf#/``, z up), {f} the fuselage FLU; the
quaternion of {f} in {g} is given (w, x, y, z); r_f m in {g}; q_m rad; forces N in {g}; the end-effector
set-point x_e^des in {f} (m, and roll-pitch-yaw rad). Timeline :data:`TIMELINE` ("sim_time"): seconds
of simulation time.

Entities: ``uavm/<link>/visual_<i>`` (each URDF ``<visual>``, in the link's frame), ``transforms/<frame>``
(one Transform3D per pose for ``fuselage`` in ``tf#/`` and each arm link in its parent; the fixed
joints once, static), ``world/ground``, ``world/wall`` or ``world/springs/*``, ``world/ee_setpoint``
(axes in the frame ``ee_setpoint``), ``world/uav_setpoint``, ``world/trail``, ``world/contact_force``
(an arrow at the tool, :attr:`Scene.force_scale` m per N, labelled in N), ``world/estimate`` (the
estimated position of {f}, with the sensed chain).

Rerun is imported only inside these functions (``rerun`` costs ~0.7 s to import); without the ``view``
extra they raise :class:`ViewUnavailable` with the one line to install it.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from gcs.view.robot import ROOT_LINK, TOOL_LINK, Robot, Visual, as_rows, quaternion_xyzw
from uavm_sitl.contracts.models import URDF_PATH
from uavm_sitl.contracts.params import PARAMETERS
from uavm_sitl.contracts.rotations import matrices_from_rpy

if TYPE_CHECKING:
    import rerun as rr
    import rerun.blueprint as rrb

Array = NDArray[np.float64]
TIMELINE = "sim_time"
WORLD_FRAME = "tf#/"  # the implicit frame of the root entity: what the 3D view shows
EE_SETPOINT_FRAME = "ee_setpoint"
INSTALL_HINT = "pip install 'uavm-sitl[view]'"
FORCE_SCALE_M_PER_N = 0.01  # the contact arrow: 1 cm per newton (the wall task's ~10-30 N read as 10-30 cm)
POSE_PERIOD_S = 0.02  # the offline files draw a pose every 20 ms of simulation time (50 Hz; the plots keep every row)
TRAIL_PERIOD_S = 0.1  # one trail point per 0.1 s of simulation time
TRAIL_MAX_POINTS = 300  # the last 30 s of the path
WALL_HALF_SPAN_M = (1.5, 1.5)  # the drawn wall: y and z half extents about the vehicle's start
COLOURS = {"ground": (120, 130, 120, 90), "wall": (170, 110, 70, 110), "spring": (60, 160, 220, 255),
           "anchor": (60, 160, 220, 255), "trail": (230, 60, 60, 255), "force": (220, 30, 200, 255),
           "uav_setpoint": (40, 200, 90, 255), "estimate": (250, 200, 20, 255)}


class ViewUnavailable(RuntimeError):
    """The Rerun SDK is not installed (the ``view`` extra): the message says what to install."""


def import_rerun() -> Any:
    """``rerun``, imported on first use; ViewUnavailable with the install line when it is missing."""
    try:
        import rerun
    except ImportError:
        raise ViewUnavailable(f"the 3D view needs the Rerun SDK: {INSTALL_HINT}") from None
    return rerun


def pose_rows(t: Array, period: float = POSE_PERIOD_S) -> Array:
    """The rows drawn in 3D: the first row of every ``period`` of simulation time (``t``, s), and the last row."""
    t = np.asarray(t, dtype=float)
    if t.size == 0:
        return np.zeros(0, dtype=int)
    bins = np.floor((t - t[0]) / period + 1e-9).astype(np.int64)
    rows = np.flatnonzero(np.diff(bins, prepend=bins[0] - 1))
    return rows if rows[-1] == t.size - 1 else np.append(rows, t.size - 1)


def quat_wxyz_to_xyzw(quat_wxyz: Array) -> Array:
    """(N, 4) (w, x, y, z) -> (x, y, z, w)."""
    q = as_rows(quat_wxyz, 4)
    return q[:, (1, 2, 3, 0)]


@dataclass
class Scene:
    """The scene of one vehicle: the robot, its environment and the state the trail needs between poses."""

    robot: Robot
    environment: str = "wall"  # "none", "wall" or "springs"
    wall_x: float = float(PARAMETERS["ENV_WALL_X"].default)  # m, the plane x = wall_x of {g}
    spring_anchor_g: tuple[float, float, float] | None = None  # m; None: the tool's first logged position
    force_scale: float = FORCE_SCALE_M_PER_N
    trail_period: float = TRAIL_PERIOD_S
    trail_max_points: int = TRAIL_MAX_POINTS
    ground: bool = True  # draw the ground plane z = 0 (the in-process scenarios fly without one)
    _trail: list[tuple[float, float, float]] = field(default_factory=list, repr=False)
    _next_trail_t: float = field(default=-math.inf, repr=False)
    _centre: tuple[float, float, float] | None = field(default=None, repr=False)
    _logged: set[str] = field(default_factory=set, repr=False)  # the static parts drawn once their place is known

    @classmethod
    def from_description(cls, environment: str = "wall", wall_x: float | None = None,
                         spring_anchor_g: Sequence[float] | None = None, urdf: Path = URDF_PATH,
                         force_scale: float = FORCE_SCALE_M_PER_N, ground: bool = True) -> Scene:
        """The scene of the URDF ``urdf`` (the shipped one) in ``environment``; ``wall_x`` default ENV_WALL_X;
        ``ground``: the vehicle flies above the ground plane z = 0 (firmware-sim), not in free space (scenarios)."""
        if environment not in ("none", "wall", "springs"):
            raise ValueError(f"unknown environment {environment!r} (none, wall, springs)")
        anchor = None if spring_anchor_g is None else tuple(float(c) for c in spring_anchor_g)
        scene = cls(Robot.load(urdf), environment, force_scale=float(force_scale),
                    spring_anchor_g=anchor, ground=ground)  # type: ignore[arg-type]
        if wall_x is not None:
            scene.wall_x = float(wall_x)
        return scene

    # --- static --------------------------------------------------------------------------
    def log_static(self, rec: rr.RecordingStream) -> None:
        """The links' geometry, the fixed joints, the ground (if drawn), all static; the environment once its
        place is known (the wall about the first pose; the springs' anchor here if given, else the tool's first position)."""
        rr = import_rerun()
        for link in self.robot.links:
            rec.log(f"uavm/{link}", rr.CoordinateFrame(link), static=True)
        counts: dict[str, int] = {}
        for visual in self.robot.visuals:
            i = counts[visual.link] = counts.get(visual.link, -1) + 1
            rec.log(f"uavm/{visual.link}/visual_{i}", rr.CoordinateFrame(visual.link), _primitive(rr, visual), static=True)
        rec.log(f"uavm/{TOOL_LINK}/axes", rr.CoordinateFrame(TOOL_LINK), rr.TransformAxes3D(0.12), static=True)
        for joint, rotation, translation in self.robot.joint_transforms(np.zeros((1, 6))):
            if joint.kind == "fixed":
                rec.log(f"transforms/{joint.child}", rr.Transform3D(
                    translation=translation[0], quaternion=quaternion_xyzw(rotation[0]),
                    parent_frame=joint.parent, child_frame=joint.child), static=True)
        if self.ground:
            rec.log("world/ground", rr.Boxes3D(centers=[(0.0, 0.0, -0.005)], half_sizes=[(5.0, 5.0, 0.005)],
                                               colors=[COLOURS["ground"]], fill_mode="solid"), static=True)
        self._log_environment(rec)

    def _log_environment(self, rec: rr.RecordingStream) -> None:
        rr = import_rerun()
        if self.environment == "wall" and self._centre is not None and "wall" not in self._logged:
            _, cy, cz = self._centre  # the plane drawn about the vehicle's first position
            rec.log("world/wall", rr.Boxes3D(centers=[(self.wall_x + 0.01, cy, cz)],
                                             half_sizes=[(0.01, *WALL_HALF_SPAN_M)],
                                             colors=[COLOURS["wall"]], fill_mode="solid", labels=["wall"]), static=True)
            self._logged.add("wall")
        if self.environment == "springs" and self.spring_anchor_g is not None and "anchor" not in self._logged:
            rec.log("world/springs/anchor", rr.Points3D([self.spring_anchor_g], radii=0.025,
                                                        colors=[COLOURS["anchor"]], labels=["spring anchor"]), static=True)
            self._logged.add("anchor")

    # --- poses ---------------------------------------------------------------------------
    def log_pose(self, rec: rr.RecordingStream, t: float, r_f: Sequence[float], quat_wxyz: Sequence[float],
                 q_m: Sequence[float], *, contact_force_g: Sequence[float] | None = None,
                 ee_setpoint_f: Sequence[float] | None = None, uav_setpoint_g: Sequence[float] | None = None,
                 r_f_estimate: Sequence[float] | None = None) -> None:
        """One pose at simulation time ``t`` (s); the optional parts are drawn when given."""
        self.log_poses(rec, [t], r_f, quat_wxyz, q_m, contact_force_g=contact_force_g,
                       ee_setpoint_f=ee_setpoint_f, uav_setpoint_g=uav_setpoint_g, r_f_estimate=r_f_estimate)

    def log_poses(self, rec: rr.RecordingStream, t: Sequence[float] | Array, r_f: Any, quat_wxyz: Any, q_m: Any, *,
                  contact_force_g: Any = None, ee_setpoint_f: Any = None, uav_setpoint_g: Any = None,
                  r_f_estimate: Any = None) -> None:
        """N poses at once (rows: t (N,), r_f (N, 3), quat_wxyz (N, 4), q_m (N, 6), the optional ones
        (N, 3), ee_setpoint_f (N, 3) or (N, 6)), sent as columns on the timeline."""
        rr = import_rerun()
        times = np.asarray(t, dtype=float).reshape(-1)
        n = times.size
        if n == 0:
            return
        r = as_rows(r_f, 3)
        quat = quat_wxyz_to_xyzw(quat_wxyz)
        q = as_rows(q_m, 6)
        if not (r.shape[0] == quat.shape[0] == q.shape[0] == n):
            raise ValueError(f"poses: {n} times, {r.shape[0]} positions, {quat.shape[0]} attitudes, {q.shape[0]} arms")
        index = [rr.TimeColumn(TIMELINE, duration=times)]
        rec.send_columns(f"transforms/{ROOT_LINK}", index, rr.Transform3D.columns(
            translation=r, quaternion=quat, parent_frame=[WORLD_FRAME] * n, child_frame=[ROOT_LINK] * n))
        for joint, rotation, translation in self.robot.joint_transforms(q):
            if joint.kind != "fixed":
                rec.send_columns(f"transforms/{joint.child}", index, rr.Transform3D.columns(
                    translation=translation, quaternion=quaternion_xyzw(rotation),
                    parent_frame=[joint.parent] * n, child_frame=[joint.child] * n))
        tool = self.robot.tool_in_world(r, quat, q)
        if self._centre is None:
            self._centre = (float(r[0, 0]), float(r[0, 1]), float(r[0, 2]))
            if self.spring_anchor_g is None and self.environment == "springs":
                self.spring_anchor_g = (float(tool[0, 0]), float(tool[0, 1]), float(tool[0, 2]))
            self._log_environment(rec)
        if self.environment == "springs" and self.spring_anchor_g is not None:
            self._log_springs(rec, index, tool)
        self._log_trail(rec, times, tool)
        if contact_force_g is not None:
            self._log_force(rec, index, tool, as_rows(contact_force_g, 3))
        if ee_setpoint_f is not None:
            if "ee_setpoint" not in self._logged:  # the axes once the frame has a transform (a view warns otherwise)
                rec.log("world/ee_setpoint", rr.CoordinateFrame(EE_SETPOINT_FRAME), rr.TransformAxes3D(0.08), static=True)
                self._logged.add("ee_setpoint")
            self._log_ee_setpoint(rec, index, np.asarray(ee_setpoint_f, dtype=float).reshape(n, -1))
        if uav_setpoint_g is not None:
            sp = as_rows(uav_setpoint_g, 3)
            rec.send_columns("world/uav_setpoint", index, rr.Points3D.columns(
                positions=sp, radii=np.full(n, 0.03), colors=np.tile(COLOURS["uav_setpoint"], (n, 1))))
        if r_f_estimate is not None:
            rec.send_columns("world/estimate", index, rr.Points3D.columns(
                positions=as_rows(r_f_estimate, 3), radii=np.full(n, 0.03), colors=np.tile(COLOURS["estimate"], (n, 1))))

    def _log_force(self, rec: rr.RecordingStream, index: list[Any], tool: Array, force: Array) -> None:
        rr = import_rerun()
        n = tool.shape[0]
        magnitude = np.linalg.norm(force, axis=1)
        labels = [f"{m:.1f} N" if m >= 0.05 else "" for m in magnitude]
        rec.send_columns("world/contact_force", index, rr.Arrows3D.columns(
            origins=tool, vectors=force * self.force_scale, labels=labels,
            colors=np.tile(COLOURS["force"], (n, 1)), radii=np.full(n, 0.008)))

    def _log_ee_setpoint(self, rec: rr.RecordingStream, index: list[Any], x_e: Array) -> None:
        rr = import_rerun()
        n = x_e.shape[0]
        rpy = x_e[:, 3:6] if x_e.shape[1] >= 6 else np.zeros((n, 3))
        rec.send_columns(f"transforms/{EE_SETPOINT_FRAME}", index, rr.Transform3D.columns(
            translation=x_e[:, :3], quaternion=quaternion_xyzw(matrices_from_rpy(rpy)),
            parent_frame=[ROOT_LINK] * n, child_frame=[EE_SETPOINT_FRAME] * n))

    def _log_springs(self, rec: rr.RecordingStream, index: list[Any], tool: Array) -> None:
        """The three springs along x, y, z of {g}: each one's extension, a staircase from the anchor to {e}."""
        rr = import_rerun()
        a = np.asarray(self.spring_anchor_g, dtype=float)
        d = tool - a
        corners = np.stack((np.broadcast_to(a, d.shape), a + d * (1, 0, 0), a + d * (1, 1, 0), tool), axis=1)
        rec.send_columns("world/springs/extension", index, rr.LineStrips3D.columns(
            strips=list(corners), colors=np.tile(COLOURS["spring"], (tool.shape[0], 1)),
            radii=np.full(tool.shape[0], 0.006)))

    def _log_trail(self, rec: rr.RecordingStream, times: Array, tool: Array) -> None:
        """The tool's path: one point per :attr:`trail_period`, the strip so far at each of them."""
        rr = import_rerun()
        keep: list[int] = []
        strips: list[Array] = []
        for i, t in enumerate(times):
            if t < self._next_trail_t:
                continue
            self._trail.append((float(tool[i, 0]), float(tool[i, 1]), float(tool[i, 2])))
            del self._trail[:-self.trail_max_points]
            self._next_trail_t = t + self.trail_period - 1e-9
            keep.append(i)
            strips.append(np.array(self._trail))
        if keep:
            m = len(keep)
            rec.send_columns("world/trail", [rr.TimeColumn(TIMELINE, duration=times[keep])], rr.LineStrips3D.columns(
                strips=strips, colors=np.tile(COLOURS["trail"], (m, 1)), radii=np.full(m, 0.004)))


def _primitive(rr: Any, visual: Visual) -> Any:
    """The Rerun archetype of one URDF primitive at its pose in the link frame."""
    colour = [tuple(round(255 * c) for c in visual.rgba)]
    centre = [tuple(visual.translation)]
    rotation = [rr.Quaternion(xyzw=quaternion_xyzw(visual.rotation))]
    if visual.shape == "box":
        return rr.Boxes3D(centers=centre, half_sizes=[tuple(0.5 * s for s in visual.size)], quaternions=rotation,
                          colors=colour, fill_mode="solid")
    if visual.shape == "cylinder":
        return rr.Cylinders3D(centers=centre, radii=[visual.size[0]], lengths=[visual.size[2]], quaternions=rotation,
                              colors=colour, fill_mode="solid")
    return rr.Ellipsoids3D(centers=centre, half_sizes=[visual.size], colors=colour, fill_mode="solid")


def blueprint(series_views: Sequence[tuple[str, str]] = (), look_at: Sequence[float] | None = None) -> rrb.Blueprint:
    """The 3D scene on the left, one time-series view per (title, entity root) of ``series_views`` on the right.

    ``look_at`` (m, {g}): where the camera looks first (the vehicle's start), from 2.5 m behind-left and 1.2 m
    above; None: Rerun's own choice (the whole scene).
    """
    rr = import_rerun()
    rrb = rr.blueprint
    eye = None
    if look_at is not None:
        x, y, z = (float(c) for c in look_at)
        eye = rrb.EyeControls3D(position=(x - 2.0, y - 1.5, z + 1.2), look_target=(x + 0.3, y, z - 0.3), eye_up=(0.0, 0.0, 1.0))
    space = rrb.Spatial3DView(name="UAV-M", origin="/", contents=["+ /uavm/**", "+ /world/**", "+ /transforms/**"],
                              eye_controls=eye)
    if not series_views:
        return rrb.Blueprint(space, collapse_panels=True)
    plots = rrb.Vertical(*(rrb.TimeSeriesView(name=title, origin=root) for title, root in series_views))
    return rrb.Blueprint(rrb.Horizontal(space, plots, column_shares=[3, 2]), collapse_panels=True)
