"""A recording of ``uavm-gcs record`` as a Rerun file: the scene and the plots of whatever streams it has.

Interface: :func:`recording_rrd` ``(mcap, rrd) -> ReplayReport`` (``uavm-gcs rrd``), :class:`ReplayReport`
(what was drawn, and one line per part that is missing), :func:`read_replay` (the arrays, no Rerun).

Where each part comes from (the timeline is the MCAP's log time: simulation time, each vehicle run
1 s after the previous one):

- the poses: the Zenoh ``state`` key's truth (every step; drawn every :data:`gcs.view.scene.POSE_PERIOD_S`),
  else MAVLink: LOCAL_POSITION_NED (NED -> ENU) and ATTITUDE (NED/FRD -> ENU/FLU) at ATTITUDE's samples,
  the arm's UAVM_ARM_JOINT_STATE held between its samples;
- the contact force: the Zenoh ``arm/wrench`` key, else UAVM_EE_STATE's force (NED -> ENU);
- E_obs, the PC, the compliance port's work: the Zenoh ``passivity`` key (no MAVLink message carries them);
  the -E(0) lines: PO_EZ0 / PO_EW0 from the recorded PARAM_VALUEs, else the registry's defaults;
- the UAV set-point: POSITION_TARGET_LOCAL_NED (held); the estimate: the ``state`` key's estimate half;
- the end-effector set-point x_e^des: no message carries it (``uavm-sitl report`` solves it from eq. (26)),
  so the scene has no x_e^des frame here;
- the environment: from the contact force (none; along x only: the wall at the tool's x at first contact;
  else the springs anchored at the tool's first position).

A stream that is absent, or a file cut short (``kill -9``: no footer), gives a partial view and a line
in :attr:`ReplayReport.missing`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from gcs.recording import MAVLINK_TOPIC_PREFIX, Recording, read_recording
from gcs.view.robot import quaternion_xyzw
from uavm_sitl.contracts.params import PARAMETERS
from uavm_sitl.contracts.protocol.frames import T_FLU_FRD, T_NED_ENU
from uavm_sitl.contracts.rotations import matrices_from_rpy

Array = NDArray[np.float64]


@dataclass
class Replay:
    """The arrays of one recording, on the log-time timeline (s); absent parts are None."""

    t_pose: Array | None = None  # (N,)
    r_f: Array | None = None  # (N, 3) m, {g}
    quat_wxyz: Array | None = None  # (N, 4), {f} in {g}
    q_m: Array | None = None  # (N, 6) rad
    r_f_estimate: Array | None = None  # (N, 3) m, {g}
    force: Array | None = None  # (N, 3) N, {g}, at the pose times
    uav_setpoint: Array | None = None  # (N, 3) m, {g}, at the pose times
    series_t: dict[str, Array] = field(default_factory=dict)  # name -> times (s)
    series: dict[str, Array] = field(default_factory=dict)  # name -> values
    environment: str = "none"
    wall_x: float | None = None
    spring_anchor: tuple[float, float, float] | None = None
    missing: list[str] = field(default_factory=list)

    def add(self, name: str, t: Array, values: Array) -> None:
        self.series_t[name], self.series[name] = t, values


@dataclass(frozen=True)
class ReplayReport:
    """What :func:`recording_rrd` wrote: the file, the poses drawn, the plotted series, what is missing."""

    path: Path
    poses: int
    series: tuple[str, ...]
    missing: tuple[str, ...]


def _vec(d: dict[str, Any], key: str) -> list[float]:
    v = d[key]
    return [_num(v["x"]), _num(v["y"]), _num(v["z"])]


def _num(value: Any) -> float:
    return math.nan if value is None else float(value)


def _zenoh_topic(recording: Recording, suffix: str) -> str | None:
    names = [t for t in recording.topics() if t.startswith("uavm/") and t.endswith(suffix) and recording.count(t)]
    return names[0] if names else None


def _mav(recording: Recording, name: str) -> list[Any]:
    return recording.topic(MAVLINK_TOPIC_PREFIX + name)


def _held(t_from: Array, values: Array, t_to: Array) -> Array:
    """``values`` sampled at ``t_from`` held onto ``t_to`` (the first value before the first sample)."""
    index = np.clip(np.searchsorted(t_from, t_to, side="right") - 1, 0, len(t_from) - 1)
    return values[index]


def _poses_from_state(recording: Recording, topic: str, replay: Replay) -> None:
    messages = recording.topic(topic)
    replay.t_pose = np.array([m.log_time_ns * 1e-9 for m in messages])
    truth = [m.data["truth"] for m in messages]
    replay.r_f = np.array([_vec(s, "r_f") for s in truth])
    q = np.array([[_num(s["quaternion"][a]) for a in "wxyz"] for s in truth])
    replay.quat_wxyz = q
    replay.q_m = np.array([[_num(v) for v in s["q_m"]] for s in truth])
    estimate = np.array([_vec(m.data["estimate"], "r_f") for m in messages])
    if np.array_equal(estimate, replay.r_f, equal_nan=True):
        return  # ideal sensing: the estimate is the truth
    replay.r_f_estimate = estimate
    replay.add("estimate/error", replay.t_pose, np.linalg.norm(estimate - replay.r_f, axis=1))
    for i, a in enumerate("xyz"):
        replay.add(f"estimate/{a}/truth", replay.t_pose, replay.r_f[:, i])
        replay.add(f"estimate/{a}/estimate", replay.t_pose, estimate[:, i])


def _poses_from_mavlink(recording: Recording, replay: Replay) -> None:
    attitude, position, joints = _mav(recording, "ATTITUDE"), _mav(recording, "LOCAL_POSITION_NED"), _mav(recording, "UAVM_ARM_JOINT_STATE")
    if not attitude or not position:
        replay.missing.append("no pose: neither the Zenoh state key nor MAVLink ATTITUDE and LOCAL_POSITION_NED")
        return
    t = np.array([m.log_time_ns * 1e-9 for m in attitude])
    rpy = np.array([[_num(m.data[k]) for k in ("roll", "pitch", "yaw")] for m in attitude])
    rotation = T_NED_ENU @ matrices_from_rpy(rpy) @ T_FLU_FRD  # R_enu_flu = T R_ned_frd T
    t_p = np.array([m.log_time_ns * 1e-9 for m in position])
    ned = np.array([[_num(m.data[k]) for k in ("x", "y", "z")] for m in position])
    replay.t_pose = t
    replay.r_f = _held(t_p, ned[:, (1, 0, 2)] * (1.0, 1.0, -1.0), t)
    replay.quat_wxyz = quaternion_xyzw(rotation)[:, (3, 0, 1, 2)]
    if joints:
        t_j = np.array([m.log_time_ns * 1e-9 for m in joints])
        replay.q_m = _held(t_j, np.array([[_num(v) for v in m.data["position"]] for m in joints]), t)
    else:
        replay.q_m = np.zeros((t.size, 6))
        replay.missing.append("no arm joint angles (UAVM_ARM_JOINT_STATE): the arm is drawn at q_m = 0")
    replay.missing.append("no Zenoh state key: poses from MAVLink (ATTITUDE, LOCAL_POSITION_NED, UAVM_ARM_JOINT_STATE)")


def _force(recording: Recording, replay: Replay) -> tuple[Array, Array] | None:
    topic = _zenoh_topic(recording, "/arm/wrench")
    if topic is not None:
        messages = recording.topic(topic)
        t = np.array([m.log_time_ns * 1e-9 for m in messages])
        return t, np.array([_vec(m.data, "force") for m in messages])
    ee = _mav(recording, "UAVM_EE_STATE")
    if not ee:
        replay.missing.append("no contact force: neither the Zenoh arm/wrench key nor UAVM_EE_STATE")
        return None
    replay.missing.append("no Zenoh arm/wrench key: the contact force from UAVM_EE_STATE (50 Hz)")
    t = np.array([m.log_time_ns * 1e-9 for m in ee])
    ned = np.array([[_num(m.data[k]) for k in ("force_x", "force_y", "force_z")] for m in ee])
    return t, ned[:, (1, 0, 2)] * (1.0, 1.0, -1.0)


def _recorded_param(recording: Recording, name: str) -> float | None:
    value = None
    for m in _mav(recording, "PARAM_VALUE"):
        if str(m.data.get("param_id", "")).rstrip("\x00") == name and m.data.get("param_value") is not None:
            value = float(m.data["param_value"])
    return value


def _passivity(recording: Recording, replay: Replay) -> None:
    topic = _zenoh_topic(recording, "/passivity")
    if topic is None:
        replay.missing.append("no Zenoh passivity key: no E_obs, PC activity or compliance port energy")
        return
    messages = recording.topic(topic)
    t = np.array([m.log_time_ns * 1e-9 for m in messages])
    for name, key in (("energy/E_obs_z", "E_obs_z"), ("energy/E_obs_w", "E_obs_w"), ("pc/D_z", "D_z_pc"),
                      ("pc/D_w", "D_w_pc"), ("port/energy", "port_energy_m_spring_damper")):
        replay.add(name, t, np.array([_num(m.data[key]) for m in messages]))
    for name, key in (("pc/z_active", "pc_z_active"), ("pc/w_active", "pc_w_active")):
        replay.add(name, t, np.array([float(bool(m.data[key])) for m in messages]))
    for axis, param in (("z", "PO_EZ0"), ("w", "PO_EW0")):
        value = _recorded_param(recording, param)
        if value is None:
            value = float(PARAMETERS[param].default)
        replay.add(f"energy/-E_{axis}0", t, np.full(t.size, -value))


def _environment(replay: Replay, tool: Array, force: Array) -> None:
    """The environment the contact force tells (see the module docstring)."""
    touching = np.linalg.norm(force, axis=1) > 1e-6
    if not touching.any():
        return
    pushing = force[touching]
    along_x = bool(np.all(np.abs(pushing[:, 1:]) <= 1e-6 * np.maximum(np.abs(pushing[:, :1]), 1.0)))
    if along_x:
        first = int(np.flatnonzero(touching)[0])  # the wall lies between the tool's x before and at the first contact
        replay.environment, replay.wall_x = "wall", float(0.5 * (tool[max(first - 1, 0), 0] + tool[first, 0]))
    else:
        replay.environment, replay.spring_anchor = "springs", (float(tool[0, 0]), float(tool[0, 1]), float(tool[0, 2]))


def read_replay(recording: Recording) -> Replay:
    """The arrays of ``recording`` (see the module docstring); the parts it lacks are listed in ``missing``."""
    from gcs.view.robot import Robot

    replay = Replay()
    if recording.truncated:
        why = f" ({recording.problem})" if recording.problem else ""
        replay.missing.append(f"the file is cut short (no footer){why}: read up to its last complete chunk")
    state = _zenoh_topic(recording, "/state")
    if state is not None:
        _poses_from_state(recording, state, replay)
    else:
        _poses_from_mavlink(recording, replay)
    _passivity(recording, replay)
    forces = _force(recording, replay)
    if forces is not None:
        t_f, f = forces
        for i, a in enumerate("xyz"):
            replay.add(f"contact/f{a}", t_f, f[:, i])
        replay.add("contact/norm", t_f, np.linalg.norm(f, axis=1))
    if replay.t_pose is None:
        return replay
    if forces is not None:
        replay.force = _held(forces[0], forces[1], replay.t_pose)
        tool = Robot.load().tool_in_world(replay.r_f, replay.quat_wxyz[:, (1, 2, 3, 0)], replay.q_m)
        _environment(replay, tool, replay.force)
    targets = _mav(recording, "POSITION_TARGET_LOCAL_NED")
    if targets:
        t_sp = np.array([m.log_time_ns * 1e-9 for m in targets])
        ned = np.array([[_num(m.data[k]) for k in ("x", "y", "z")] for m in targets])
        replay.uav_setpoint = _held(t_sp, ned[:, (1, 0, 2)] * (1.0, 1.0, -1.0), replay.t_pose)
        error = replay.r_f - replay.uav_setpoint
        for i, a in enumerate("xyz"):
            replay.add(f"uav_error/{a}", replay.t_pose, error[:, i])
        replay.add("uav_error/norm", replay.t_pose, np.linalg.norm(error, axis=1))
    else:
        replay.missing.append("no UAV set-point (POSITION_TARGET_LOCAL_NED): no UAV position error")
    replay.missing.append("no end-effector set-point x_e^des (no message carries it; `uavm-sitl report` solves it)")
    return replay


def recording_rrd(mcap: Path, rrd: Path) -> ReplayReport:
    """Write ``rrd`` from the recording ``mcap``; UavmError if it is no MCAP file, ViewUnavailable without Rerun."""
    from gcs.view.scene import Scene, blueprint, import_rerun, pose_rows
    from gcs.view.series import ROOT, log_series_columns, views_for

    rr = import_rerun()
    replay = read_replay(read_recording(mcap))
    rec = rr.RecordingStream("uavm-gcs")
    start = None if replay.r_f is None or not len(replay.r_f) else tuple(float(c) for c in replay.r_f[0])
    rec.save(rrd, default_blueprint=blueprint(views_for(replay.series), look_at=start))
    poses = 0
    try:
        scene = Scene.from_description(replay.environment, wall_x=replay.wall_x, spring_anchor_g=replay.spring_anchor)
        scene.log_static(rec)
        if replay.t_pose is not None and replay.t_pose.size:
            rows = pose_rows(replay.t_pose)
            poses = int(rows.size)
            pick = (lambda a: None if a is None else a[rows])  # noqa: E731 - one row selection for each part
            scene.log_poses(rec, replay.t_pose[rows], replay.r_f[rows], replay.quat_wxyz[rows], replay.q_m[rows],
                            contact_force_g=pick(replay.force), uav_setpoint_g=pick(replay.uav_setpoint),
                            r_f_estimate=pick(replay.r_f_estimate))
        for name, values in replay.series.items():
            log_series_columns(rec, replay.series_t[name], {name: values})
        if replay.missing:
            rec.log(f"{ROOT}/missing", rr.TextDocument("\n".join(f"- {line}" for line in replay.missing),
                                                       media_type="text/markdown"), static=True)
    finally:
        rec.flush()
        rec.disconnect()
    return ReplayReport(rrd, poses, tuple(sorted(replay.series)), tuple(replay.missing))
