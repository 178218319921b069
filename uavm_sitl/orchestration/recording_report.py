"""``uavm-sitl report RECORDING --out DIR``: the paper-style figure and metrics.json from a recorded flight.

``uavm-sitl report flight.mcap --out runs/flight [--scenario wall|free-flight|springs]
[--duration S] [--run N] [--set KEY=VALUE ...] [--json]`` reads a recording of ``uavm-gcs record``
(complete or cut by a crash, :func:`gcs.recording.read_recording`), rebuilds the
columns of :mod:`uavm_sitl.orchestration.simulate` on the vehicle's 1 kHz step grid and writes
what ``uavm-sitl scenario`` writes, through the same code
(:func:`uavm_sitl.orchestration.report.compute_metrics`, :func:`uavm_sitl.orchestration.report.write_outputs`):
``metrics.json`` (the same keys), ``timeseries.npz`` and ``<scenario>.png``; plus
``recording.json``, which says where every column came from.

Where the columns come from (one vehicle run; ``--run``, default the run with the
most Zenoh samples):

- **the step grid**: the control steps present on all three Zenoh keys, from the
  scenario's origin (below) to the last one; a step missing on a key (a dropped
  sample) takes the previous step's value and is counted in ``recording.json``.
- **exact, every step, from Zenoh**: ``force_*`` (arm/wrench, {g} ENU), the PO/PC
  columns and the port energies (passivity).
- **from MAVLink, interpolated in simulation time** between the samples'
  ``time_boot_ms`` (each sample is the vehicle's state at the start of that step;
  held before the first and after the last): the poses by cubic Hermite
  interpolation through the samples *and their rates*, which the telemetry carries
  (angles unwrapped first): ``uav_{x,y,z}_m`` with the velocity (LOCAL_POSITION_NED
  at 30 Hz, NED -> ENU), the attitude with its RPY rates from the body rates
  (ATTITUDE at 50 Hz, NED/FRD -> ENU/FLU by :mod:`uavm_sitl.contracts.protocol.frames`' rules:
  roll kept, pitch negated, yaw = pi/2 - yaw), ``ee_*`` = x_e with xdot_e
  (UAVM_EE_STATE at 50 Hz, {f} FLU), ``q*_rad`` with the joint rates
  (UAVM_ARM_JOINT_STATE at 10 Hz); the velocities and body rates linearly
  (``uav_v*_body_mps`` = gR_f^T v); the commanded joint torques held. Then
  ``ee_world_*`` = r_f + gR_f x_e.
- **the end-effector set-point x_e^des**, which no message carries, is solved
  from eq. (26): at every UAVM_EE_STATE sample (50 Hz) the Zenoh command wrench of
  the same step gives eta_m = T^T (K_p (x_e^des - x_e) - K_d xdot_e), so x_e^des =
  x_e + K_p^-1 (T^-T eta_m + K_d xdot_e) (float32 telemetry: ~1e-6 m). A change
  between two samples is placed at the step where eta_m jumps (the set-point acts
  from that step on), and x_e^des is piecewise constant in between (the median of
  its samples). ``spring_energy_J`` = 1/2 e^T K_p e follows.
- **the UAV set-point**: POSITION_TARGET_LOCAL_NED where the recording has it
  (held), else the scenario's schedule, which for the paper's scenarios is "hold
  the hover point" (wall, springs) or the step to +(10, 10, 10) m (free flight).
- ``E_z_budget_J``, ``E_w_budget_J``: PO_EZ0 and PO_EW0; ``sigma_min_J_eq``: the
  smallest singular value of J_eq (Pinocchio, the vehicle's model) of the
  interpolated joint angles every 10 steps, linear in between. Parameters (these, K_p, K_d, SIM_DT): ``--set``,
  else the PARAM_VALUEs in the recording (if a client read them), else the defaults.
- not in the telemetry, so absent from ``timeseries.npz``: ``f_th_N``,
  ``tau_uav_*_Nm``; the PO budgets do not include the set-point credit of a UAV
  set-point change (PO_SP_CREDIT), so ``E_z0_J`` of a free flight differs.

``wall_time_s`` in metrics.json is the wall-clock span of the series (the
recorder's reception times), so ``real_time_factor`` is the speed it was flown at.

The scenario's origin, time 0 of the series, is the step where the scenario's
end-effector set-point step acted (the first detected change to within 1 cm and
0.01 rad of the scenario's x_e^des, else the first change), less the scenario's
``ee_step_time_s`` (15 s for free flight, 0 otherwise); positions are relative to
the UAV's position there (its hover point), so the metrics compare with
``uavm-sitl scenario``. Without any detected change the series starts at the
first recorded step. The series ends ``--duration`` after the origin (default the
scenario's own duration, 60 s for the wall), at the next change of x_e^des after
that step (a mission that goes on to land stows the arm first), or at the end of
the run, whichever comes first. The scenario, if not given, is inferred from the
contact force: none -> free-flight, along x of {g} only -> wall, else springs.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from gcs.recording import MAVLINK_TOPIC_PREFIX, Recording, read_recording
from uavm_sitl.contracts.errors import ParameterError, UavmError
from uavm_sitl.contracts.params import ParamSet, parse_assignments
from uavm_sitl.contracts.rotations import matrices_from_rpy, rpy_rates, wrap_pi_array
from uavm_sitl.orchestration.scenarios import SCENARIOS, Scenario, get_scenario

Array = NDArray[np.float64]

#: Two x_e^des solutions farther apart than this (m, rad) are different set-points.
SETPOINT_CHANGE_TOL = 1e-4
#: sigma_min(J_eq) is evaluated on every this many grid rows (and interpolated): Pinocchio at 100 Hz.
SIGMA_EVERY_ROWS = 10
#: A detected set-point change matches the scenario's x_e^des within these (m, rad).
MATCH_POSITION_M, MATCH_ANGLE_RAD = 0.01, 0.01
NOT_IN_TELEMETRY = ("f_th_N", "tau_uav_x_Nm", "tau_uav_y_Nm", "tau_uav_z_Nm")
INTERPOLATION = (
    "MAVLink poses (UAV position and attitude, x_e, joint angles): cubic Hermite in simulation time through the "
    "samples and their rates (angles unwrapped), held outside; velocities and body rates: linear; joint torques: "
    "held; Zenoh columns: exact per step"
)


def register(subparsers: Any) -> None:
    """Add ``report`` to ``uavm-sitl``."""
    p = subparsers.add_parser(
        "report", help="figures and metrics.json from a recording",
        description="The paper-style figure, metrics.json (the keys of `uavm-sitl scenario`) and timeseries.npz "
        "from a recording of `uavm-gcs record`.",
    )  # fmt: skip
    p.add_argument("recording", type=Path, metavar="RECORDING", help="the .mcap file of `uavm-gcs record`")
    p.add_argument("--out", required=True, type=Path, metavar="DIR", help="output directory (created)")
    p.add_argument("--scenario", choices=tuple(SCENARIOS), help="the scenario flown (default: from the contact force)")
    p.add_argument("--duration", type=float, metavar="S",
                   help="seconds of the series after the scenario's origin (default the scenario's duration)")  # fmt: skip
    p.add_argument("--run", type=int, dest="run_index", metavar="N", help="vehicle run (0 = first; default the one with most Zenoh samples)")
    p.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                   help="a parameter the vehicle flew with (K_p, K_d, PO budgets), if not in the recording")  # fmt: skip
    p.add_argument("--json", action="store_true", help="print metrics.json to stdout")
    p.set_defaults(run=run_report)


# --- the recording as arrays -----------------------------------------------------------------
@dataclass
class Stream:
    """One MAVLink message type of the vehicle in one run: its sample times and fields."""

    t: Array  # s, time_boot_ms
    fields: dict[str, Array]

    def __len__(self) -> int:
        return int(self.t.size)


@dataclass
class RunData:
    """One vehicle run of a recording as arrays (I/O-free input of :func:`build_series`)."""

    run: int
    sysid: int | None
    steps: Array  # int, the grid: consecutive control steps
    dt: float  # s
    force: Array  # (n, 3) N, {g}
    eta_m: Array  # (n, 6) {f}
    passivity: dict[str, Array]  # (n,) each
    publish_s: Array  # (n,) s, wall clock at reception (of the passivity samples)
    missing_steps: dict[str, int]  # per key, steps filled by holding the previous one
    mavlink: dict[str, Stream]
    params: dict[str, float] = field(default_factory=dict)  # from PARAM_VALUE messages


_PASSIVITY_FIELDS = (
    "E_obs_z", "E_obs_w", "D_z_pc", "D_w_pc", "port_energy_th", "port_energy_uav", "port_energy_m",
    "port_energy_m_spring_damper", "pc_z_active", "pc_w_active",
)  # fmt: skip
_MAVLINK_TYPES = (
    "LOCAL_POSITION_NED", "ATTITUDE", "UAVM_EE_STATE", "UAVM_ARM_JOINT_STATE", "POSITION_TARGET_LOCAL_NED",
)  # fmt: skip


def choose_run(recording: Recording) -> int:
    """The run with the most passivity samples (0 if there is none)."""
    counts: dict[int, int] = {}
    for topic in recording.topics():
        if topic.startswith("uavm/") and topic.endswith("/passivity"):
            for log_time, _, _ in recording.raw[topic]:
                run = recording.run_of(log_time).run
                counts[run] = counts.get(run, 0) + 1
    return max(counts, key=lambda r: (counts[r], -r)) if counts else 0


def _zenoh_topics(recording: Recording, run: int) -> tuple[int, dict[str, str]]:
    """(sysid, {kind suffix: topic}) of the run's Zenoh samples."""
    by_sysid: dict[int, dict[str, str]] = {}
    for topic in recording.topics():
        parts = topic.split("/", 2)
        if len(parts) == 3 and parts[0] == "uavm" and parts[1].isdigit() and recording.count(topic, run):
            by_sysid.setdefault(int(parts[1]), {})[parts[2]] = topic
    for sysid, topics in sorted(by_sysid.items()):
        if {"arm/wrench", "arm/command_wrench", "passivity"} <= topics.keys():
            return sysid, topics
    raise UavmError(
        f"{recording.path}: run {run} has no complete Zenoh part (arm/wrench, arm/command_wrench and passivity "
        "of one vehicle); the report needs them: was the vehicle's Zenoh reachable while recording?"
    )


def _grid_values(steps: Array, values: Array, grid: Array) -> tuple[Array, int]:
    """``values`` (rows by ``steps``) on ``grid``: a missing step holds the previous row. (values, missing)."""
    order = np.argsort(steps, kind="stable")
    steps, values = steps[order], values[order]
    index = np.searchsorted(steps, grid, side="right") - 1
    index = np.clip(index, 0, steps.size - 1)
    missing = int(np.count_nonzero(steps[index] != grid))
    return values[index], missing


def run_data(recording: Recording, run: int) -> RunData:
    """The arrays of ``run``; UavmError if it lacks the Zenoh or MAVLink part the report needs."""
    sysid, topics = _zenoh_topics(recording, run)
    rows = {
        "arm/wrench": _zenoh_rows(recording, topics["arm/wrench"], run, lambda d: _xyz(d["force"])),
        "arm/command_wrench": _zenoh_rows(
            recording, topics["arm/command_wrench"], run, lambda d: _xyz(d["force"]) + _xyz(d["torque"])
        ),
        "passivity": _zenoh_rows(
            recording, topics["passivity"], run, lambda d: [_num(d[f]) for f in _PASSIVITY_FIELDS] + [d["t"]]
        ),
    }
    first = max(int(steps.min()) for steps, _, _ in rows.values())
    last = min(int(steps.max()) for steps, _, _ in rows.values())
    if last <= first:
        raise UavmError(f"{recording.path}: run {run}: the three Zenoh keys share fewer than two steps")
    grid = np.arange(first, last + 1, dtype=np.int64)
    missing: dict[str, int] = {}
    on_grid: dict[str, Array] = {}
    for kind, (steps, values, publish) in rows.items():
        table = np.column_stack((values, publish)) if kind == "passivity" else values
        on_grid[kind], missing[topics[kind]] = _grid_values(steps, table, grid)
    force, eta_m, table = on_grid["arm/wrench"], on_grid["arm/command_wrench"], on_grid["passivity"]
    passivity = {f: table[:, i] for i, f in enumerate(_PASSIVITY_FIELDS)}  # then t (s), then publish time (s)
    t, publish_s = table[:, -2], table[:, -1]
    steps_nonzero = grid != 0
    dt = float(np.median(t[steps_nonzero] / grid[steps_nonzero])) if steps_nonzero.any() else 1e-3
    return RunData(
        run=run,
        sysid=sysid,
        steps=grid.astype(float),
        dt=dt,
        force=force,
        eta_m=eta_m,
        passivity=passivity,
        publish_s=publish_s,
        missing_steps=missing,
        mavlink={name: _stream(recording, run, sysid, name) for name in _MAVLINK_TYPES},
        params=_recorded_params(recording, sysid),
    )


def _zenoh_rows(
    recording: Recording, topic: str, run: int, row: Any
) -> tuple[NDArray[np.int64], Array, Array]:
    """(steps, rows, publish times in s) of one Zenoh topic, decoded one message at a time."""
    steps: list[int] = []
    values: list[list[float]] = []
    publish: list[float] = []
    for m in recording.iter_topic(topic, run):
        steps.append(int(m.data["step"]))
        values.append(row(m.data))
        publish.append(m.publish_time_ns * 1e-9)
    return np.array(steps, dtype=np.int64), np.array(values, dtype=float), np.array(publish)


def _xyz(v: dict[str, Any]) -> list[float]:
    return [_num(v["x"]), _num(v["y"]), _num(v["z"])]


def _num(value: Any) -> float:
    return math.nan if value is None else float(value)


def _stream(recording: Recording, run: int, sysid: int, name: str) -> Stream:
    """The vehicle's ``name`` messages of ``run`` as arrays (times strictly increasing)."""
    rows: dict[str, list[Any]] = {}
    times: list[float] = []
    for m in recording.iter_topic(MAVLINK_TOPIC_PREFIX + name, run):
        data = m.data
        if data["mavlink_header"]["system_id"] != sysid or "time_boot_ms" not in data:
            continue
        t = data["time_boot_ms"] * 1e-3
        if times and t <= times[-1]:
            continue  # a repeat (REQUEST_MESSAGE) or out of order: the first of a time wins
        times.append(t)
        for key, value in data.items():
            if key not in ("mavlink_header", "time_boot_ms"):
                rows.setdefault(key, []).append(value)
    fields = {}
    for key, values in rows.items():
        try:
            fields[key] = np.array([[_num(x) for x in v] if isinstance(v, list) else _num(v) for v in values])
        except (TypeError, ValueError):
            continue  # a text field
    return Stream(np.array(times), fields)


def _recorded_params(recording: Recording, sysid: int) -> dict[str, float]:
    """The parameter values the vehicle sent (PARAM_VALUE), the last of each name."""
    from uavm_sitl.contracts.protocol.param_codec import decode_param, param_name

    out: dict[str, float] = {}
    for m in recording.iter_topic(MAVLINK_TOPIC_PREFIX + "PARAM_VALUE"):
        data = m.data
        if data["mavlink_header"]["system_id"] != sysid or data.get("param_value") is None:
            continue
        name = param_name(data["param_id"])
        try:
            out[name] = float(decode_param(ParamSet.spec(name), float(data["param_value"]), int(data["param_type"])))
        except ParameterError:
            continue
    return out


# --- pure helpers --------------------------------------------------------------------------------
def interpolate(t: Array, values: Array, grid_t: Array) -> Array:
    """Columns of ``values`` (rows at times ``t``) linearly interpolated at ``grid_t``, held outside."""
    values = values.reshape(values.shape[0], -1)
    out = np.column_stack([np.interp(grid_t, t, values[:, i]) for i in range(values.shape[1])])
    return out


def hermite(t: Array, values: Array, rates: Array, grid_t: Array) -> Array:
    """Cubic Hermite interpolation through the samples ``values`` with their time derivatives ``rates``, held outside.

    The telemetry carries each state's rate (velocity, xdot_e, body rates, joint
    rates), so the interpolant has the right slope at every sample: it follows a
    start from rest or a turn-around far better than straight lines.
    """
    values = values.reshape(values.shape[0], -1)
    rates = rates.reshape(rates.shape[0], -1)
    if t.size < 2:
        return np.repeat(values[:1], grid_t.size, axis=0)
    i = np.clip(np.searchsorted(t, grid_t, side="right") - 1, 0, t.size - 2)
    h = (t[i + 1] - t[i])[:, None]
    s = np.clip((grid_t - t[i])[:, None] / h, 0.0, 1.0)
    s2, s3 = s * s, s * s * s
    return (
        (2 * s3 - 3 * s2 + 1) * values[i] + (s3 - 2 * s2 + s) * h * rates[i]
        + (3 * s2 - 2 * s3) * values[i + 1] + (s3 - s2) * h * rates[i + 1]
    )  # fmt: skip


def hold(t: Array, values: Array, grid_t: Array) -> Array:
    """Rows of ``values`` sample-and-held at ``grid_t`` (the first row before the first sample)."""
    index = np.clip(np.searchsorted(t, grid_t + 1e-9, side="right") - 1, 0, t.size - 1)
    return values.reshape(values.shape[0], -1)[index]


def pose_error(x_des: Array, x_e: Array) -> Array:
    """x_des - x_e per row, the RPY differences wrapped (eq. 26's error)."""
    e = x_des - x_e
    e[:, 3:] = wrap_pi_array(e[:, 3:])
    return e


def attitude_enu_flu(roll: Array, pitch: Array, yaw: Array) -> Array:
    """(n, 3) RPY of gR_f (ENU/FLU) from ATTITUDE's NED/FRD angles (:mod:`uavm_sitl.contracts.protocol.frames`)."""
    return np.column_stack((roll, -pitch, wrap_pi_array(np.pi / 2.0 - yaw)))


@dataclass(frozen=True)
class Gains:
    """K_p and K_d of eq. (26), 6 entries each (translation x3, rotation x3)."""

    K_p: Array
    K_d: Array

    @classmethod
    def from_params(cls, p: dict[str, float]) -> Gains:
        return cls(
            np.array([p["EE_KP_T"]] * 3 + [p["EE_KP_R"]] * 3), np.array([p["EE_KD_T"]] * 3 + [p["EE_KD_R"]] * 3)
        )


def solve_ee_setpoint(x_e: Array, xdot_e: Array, eta_m: Array, gains: Gains) -> Array:
    """x_e^des per row from eq. (26): eta_m = T^T (K_p (x_des - x_e) - K_d xdot_e), T = diag(fR_e, eQ_f^-1)."""
    from firmware_sim.core.kinematics import transform_T

    out = np.empty_like(x_e)
    for i in range(x_e.shape[0]):
        rpy = x_e[i, 3:]
        T = transform_T(matrices_from_rpy(rpy[None, :])[0], rpy)
        wrench = np.linalg.solve(T.T, eta_m[i])
        out[i] = x_e[i] + (wrench + gains.K_d * xdot_e[i]) / gains.K_p
    out[:, 3:] = wrap_pi_array(out[:, 3:])
    return out


@dataclass(frozen=True)
class SetpointChange:
    """A detected change of x_e^des: from grid row ``row`` (the step it acted from) on, ``x_e``."""

    row: int
    x_e: tuple[float, ...]


def ee_setpoint_on_grid(
    sample_rows: Array, solutions: Array, eta_m: Array, tol: float = SETPOINT_CHANGE_TOL
) -> tuple[Array, list[SetpointChange]]:
    """x_e^des on every grid row, piecewise constant, from its solutions at ``sample_rows`` (increasing).

    A change between two samples is placed at the row in between (exclusive of
    the first, inclusive of the second) where eta_m jumps most; each constant
    piece is the median of its samples. Returns (x_des (n, 6), the changes after the first piece).
    """
    n = eta_m.shape[0]
    jumps = np.flatnonzero(np.abs(solutions[1:] - solutions[:-1]).max(axis=1) > tol) + 1  # sample index after a change
    step_change = np.linalg.norm(np.diff(eta_m, axis=0), axis=1)  # [k-1]: between rows k-1 and k
    starts_row, starts_sample = [0], [0]
    for j in jumps:
        a, b = int(sample_rows[j - 1]), int(sample_rows[j])
        row = a + 1 + int(np.argmax(step_change[a:b])) if b > a else b
        starts_row.append(row)
        starts_sample.append(int(j))
    ends_sample = starts_sample[1:] + [solutions.shape[0]]
    x_des = np.empty((n, 6))
    changes: list[SetpointChange] = []
    for i, (row, s0, s1) in enumerate(zip(starts_row, starts_sample, ends_sample, strict=True)):
        value = np.median(solutions[s0:s1], axis=0)
        end = starts_row[i + 1] if i + 1 < len(starts_row) else n
        x_des[row:end] = value
        if i > 0:
            changes.append(SetpointChange(row, tuple(float(v) for v in value)))
    return x_des, changes


def infer_scenario(force: Array) -> str:
    """free-flight without contact force, wall if it is along x of {g} only, else springs."""
    magnitude = np.abs(force)
    if not magnitude.any():
        return "free-flight"
    return "wall" if magnitude[:, 1:].max() <= 1e-9 * magnitude[:, 0].max() else "springs"


def _matches(change: SetpointChange, target: Sequence[float]) -> bool:
    d = np.abs(np.array(change.x_e) - np.array(target))
    d[3:] = np.abs(wrap_pi_array(d[3:]))
    return bool(d[:3].max() <= MATCH_POSITION_M and d[3:].max() <= MATCH_ANGLE_RAD)


def origin_row(scenario: Scenario, changes: list[SetpointChange], dt: float) -> tuple[int, SetpointChange | None]:
    """Grid row of the scenario's time 0 (see the module docstring) and the change it was placed by."""
    target = next((c.x_e for c in scenario.changes if c.x_e is not None and c.t == scenario.ee_step_time_s), None)
    chosen = next((c for c in changes if target is not None and _matches(c, target)), changes[0] if changes else None)
    if chosen is None:
        return 0, None
    return max(0, chosen.row - round(scenario.ee_step_time_s / dt)), chosen


def window_end(
    start: int, placed_by: SetpointChange | None, changes: list[SetpointChange], rows: int, dt: float, duration_s: float
) -> int:
    """End row (exclusive) of the series: ``duration_s`` after the origin, the next x_e^des change, or the run's end."""
    end = min(rows, start + max(1, round(duration_s / dt)))
    if placed_by is not None:
        later = [c.row for c in changes if c.row > placed_by.row]
        if later:
            end = min(end, later[0])  # e.g. the arm stowed for landing: the scenario is over
    return end


# --- the series ----------------------------------------------------------------------------------
@dataclass
class ReportSeries:
    series: dict[str, Array]
    provenance: dict[str, Any]
    wall_time_s: float


def _need(data: RunData, name: str) -> Stream:
    stream = data.mavlink[name]
    if len(stream) < 2:
        raise UavmError(f"run {data.run} has {len(stream)} {name} messages from vehicle {data.sysid}; the report needs them")
    return stream


def build_series(
    data: RunData, scenario: Scenario, params: dict[str, float], sigma_of: Any, duration_s: float | None = None
) -> ReportSeries:
    """The columns of :mod:`uavm_sitl.orchestration.simulate` from ``data`` (see the module docstring).

    ``sigma_of(q_m (n, 6)) -> (n,)`` gives the smallest singular value of J_eq
    (the model stays outside this function, which does no I/O).
    """
    dt = data.dt
    grid_t = data.steps * dt  # s, simulation time of each row
    lpn, att, ee, joints = (_need(data, n) for n in ("LOCAL_POSITION_NED", "ATTITUDE", "UAVM_EE_STATE", "UAVM_ARM_JOINT_STATE"))

    # end-effector state and its set-point (eq. 26 solved at the 50 Hz samples)
    f = ee.fields
    ee_pose = np.column_stack([f[k] for k in ("x", "y", "z", "roll", "pitch", "yaw")])
    ee_rate = np.column_stack([f[k] for k in ("vx", "vy", "vz", "roll_rate", "pitch_rate", "yaw_rate")])
    sample_steps = np.round(ee.t / dt)
    inside = (sample_steps >= data.steps[0]) & (sample_steps <= data.steps[-1])
    if np.count_nonzero(inside) < 2:
        raise UavmError(f"run {data.run}: fewer than two UAVM_EE_STATE samples fall inside the Zenoh steps")
    rows = (sample_steps[inside] - data.steps[0]).astype(int)
    gains = Gains.from_params(params)
    solutions = solve_ee_setpoint(ee_pose[inside], ee_rate[inside], data.eta_m[rows], gains)
    x_des, changes = ee_setpoint_on_grid(rows, solutions, data.eta_m)
    start, placed_by = origin_row(scenario, changes, dt)
    end = window_end(start, placed_by, changes, grid_t.size, dt, scenario.duration_s if duration_s is None else duration_s)
    keep = slice(start, end)
    t = grid_t[keep]
    n = t.size
    t0 = float(grid_t[start])

    ee_x = _pose(ee.t, ee_pose, ee_rate, t)
    uav_rpy_samples = attitude_enu_flu(att.fields["roll"], att.fields["pitch"], att.fields["yaw"])
    rates = np.column_stack((att.fields["rollspeed"], -att.fields["pitchspeed"], -att.fields["yawspeed"]))  # FRD -> FLU
    uav_rpy = _angles(att.t, uav_rpy_samples, rpy_rates(uav_rpy_samples, rates), t)
    R_f = matrices_from_rpy(uav_rpy)
    pos_enu = np.column_stack((lpn.fields["y"], lpn.fields["x"], -lpn.fields["z"]))
    vel_enu = np.column_stack((lpn.fields["vy"], lpn.fields["vx"], -lpn.fields["vz"]))
    r_f = hermite(lpn.t, pos_enu, vel_enu, t)
    v_body = np.einsum("nji,nj->ni", R_f, interpolate(lpn.t, vel_enu, t))  # gR_f^T v
    sp_source, uav_sp = _uav_setpoint(data, scenario, t, t0)
    origin = uav_sp[0] if sp_source == "POSITION_TARGET_LOCAL_NED" else r_f[0].copy()
    r_f -= origin
    if sp_source == "POSITION_TARGET_LOCAL_NED":
        uav_sp = uav_sp - origin
    ee_world = r_f + np.einsum("nij,nj->ni", R_f, ee_x[:, :3])
    q_m = hermite(joints.t, joints.fields["position"], joints.fields["velocity"], t)
    tau_m = hold(joints.t, joints.fields["torque"], t)
    every = np.unique(np.append(np.arange(0, n, SIGMA_EVERY_ROWS), n - 1))  # J_eq's SVD at 100 Hz, not 1 kHz
    sigma = np.interp(t, t[every], sigma_of(q_m[every]))
    x_des = x_des[keep]
    error = pose_error(x_des, ee_x)
    spring = 0.5 * np.sum(gains.K_p * error * error, axis=1)
    pas = {k: v[keep] for k, v in data.passivity.items()}

    series: dict[str, Array] = {"t_s": t - t0}
    _put(series, "uav_{}_m", "xyz", r_f)
    _put(series, "uav_{}_rad", ("roll", "pitch", "yaw"), uav_rpy)
    _put(series, "uav_v{}_body_mps", "xyz", v_body)
    _put(series, "uav_w{}_body_radps", "xyz", interpolate(att.t, rates, t))
    _put(series, "uav_sp_{}_m", "xyz", uav_sp)
    _put(series, "ee_{}_m", "xyz", ee_x[:, :3])
    _put(series, "ee_{}_rad", ("roll", "pitch", "yaw"), ee_x[:, 3:])
    _put(series, "ee_sp_{}_m", "xyz", x_des[:, :3])
    _put(series, "ee_sp_{}_rad", ("roll", "pitch", "yaw"), x_des[:, 3:])
    _put(series, "ee_world_{}_m", "xyz", ee_world)
    _put(series, "q{}_rad", [str(i) for i in range(1, 7)], q_m)
    _put(series, "force_{}_N", "xyz", data.force[keep])
    _put(series, "tau_m{}_Nm", [str(i) for i in range(1, 7)], tau_m)
    series["E_obs_z_J"], series["E_obs_w_J"] = pas["E_obs_z"], pas["E_obs_w"]
    series["E_z_budget_J"] = np.full(n, float(params["PO_EZ0"]))
    series["E_w_budget_J"] = np.full(n, float(params["PO_EW0"]))
    series["D_z_pc_Nspm"], series["D_w_pc_Nmsprad"] = pas["D_z_pc"], pas["D_w_pc"]
    series["pc_z_active"], series["pc_w_active"] = pas["pc_z_active"], pas["pc_w_active"]
    series["spring_energy_J"] = spring
    series["port_energy_th_J"], series["port_energy_uav_J"] = pas["port_energy_th"], pas["port_energy_uav"]
    series["port_energy_m_J"], series["port_energy_m_sd_J"] = pas["port_energy_m"], pas["port_energy_m_spring_damper"]
    series["sigma_min_J_eq"] = sigma

    publish = data.publish_s[keep]
    provenance = {
        "window_s": [0.0, float(t[-1] - t0)],
        "run": data.run,
        "sysid": data.sysid,
        "scenario": scenario.name,
        "dt_s": dt,
        "steps": [int(data.steps[start]), int(data.steps[end - 1])],
        "origin_sim_time_s": t0,
        "origin_placed_by": None if placed_by is None else {"step": int(data.steps[placed_by.row]), "x_e_des": list(placed_by.x_e)},
        "ee_setpoint_changes": [
            {"step": int(data.steps[c.row]), "sim_time_s": float(grid_t[c.row]), "x_e_des": list(c.x_e)} for c in changes
        ],
        "origin_enu_m": [float(v) for v in origin],
        "uav_setpoint_source": sp_source,
        "zenoh_missing_steps": data.missing_steps,
        "interpolation": INTERPOLATION,
        "not_in_telemetry": list(NOT_IN_TELEMETRY),
        "params": {k: params[k] for k in ("SIM_DT", "EE_KP_T", "EE_KP_R", "EE_KD_T", "EE_KD_R", "PO_EZ0", "PO_EW0")},
    }
    return ReportSeries(series, provenance, float(publish[-1] - publish[0]) if n > 1 else 0.0)


def _angles(t: Array, rpy: Array, rates: Array, grid_t: Array) -> Array:
    """RPY interpolated (Hermite, with their rates) with each angle unwrapped first, wrapped back after."""
    return wrap_pi_array(hermite(t, np.unwrap(rpy, axis=0), rates, grid_t))


def _pose(t: Array, pose: Array, rate: Array, grid_t: Array) -> Array:
    """x_e samples (position, RPY) and their rates on ``grid_t`` (Hermite; RPY unwrapped)."""
    return np.column_stack([hermite(t, pose[:, :3], rate[:, :3], grid_t), _angles(t, pose[:, 3:], rate[:, 3:], grid_t)])


def _put(series: dict[str, Array], pattern: str, names: Sequence[str], values: Array) -> None:
    for i, name in enumerate(names):
        series[pattern.format(name)] = np.ascontiguousarray(values[:, i], dtype=float)


def _uav_setpoint(data: RunData, scenario: Scenario, t: Array, t0: float) -> tuple[str, Array]:
    """(source, (n, 3) UAV set-point): POSITION_TARGET_LOCAL_NED (ENU, absolute) or the scenario's (relative)."""
    target = data.mavlink["POSITION_TARGET_LOCAL_NED"]
    if len(target) > 0:
        f = target.fields
        enu = np.column_stack((f["y"], f["x"], -f["z"]))
        return "POSITION_TARGET_LOCAL_NED", hold(target.t, enu, t)
    initial = np.array(scenario.initial_position, dtype=float)
    setpoint = np.tile(initial, (t.size, 1))
    for change in sorted(scenario.changes, key=lambda c: c.t):
        if change.uav_position is not None:
            setpoint[t - t0 >= change.t - 1e-9] = change.uav_position
    return "scenario", setpoint - initial


# --- entry point ---------------------------------------------------------------------------------
def report_params(data: RunData, overrides: dict[str, str]) -> dict[str, float]:
    """Defaults, then the recorded PARAM_VALUEs, then ``--set``; ParameterError names a bad one."""
    params = ParamSet()
    params.update({k: v for k, v in data.params.items() if k in params})
    params.update(overrides)
    return dict(params)


def sigma_min_J_eq(q_m: Array) -> Array:
    """Smallest singular value of J_eq at each row of joint angles (the vehicle's model, Pinocchio)."""
    from firmware_sim.core.kinematics import sense
    from firmware_sim.core.model import configuration, load_model

    uavm = load_model()
    data = uavm.create_data()
    v = np.zeros(uavm.nv)
    out = np.empty(q_m.shape[0])
    for i, q in enumerate(q_m):
        s = sense(uavm.model, uavm.ee_frame_id, data, configuration(np.zeros(3), np.zeros(3), q), v)
        out[i] = np.linalg.svd(s.J_eq, compute_uv=False)[-1]
    return out


def make_report(recording_path: Path, out_dir: Path, scenario_name: str | None = None, run: int | None = None,
                overrides: dict[str, str] | None = None, duration_s: float | None = None,
                ) -> tuple[dict[str, Any], dict[str, Any], list[Path]]:  # fmt: skip
    """Read the recording, write the report; returns (metrics, provenance, paths written)."""
    if duration_s is not None and not (math.isfinite(duration_s) and duration_s > 0):
        raise UavmError(f"--duration must be a positive number of seconds, got {duration_s:g}")
    from uavm_sitl.orchestration.report import compute_metrics, write_outputs

    recording = read_recording(recording_path)
    if not recording.raw and not recording.metadata:
        why = f" ({recording.problem})" if recording.problem else ""
        raise UavmError(f"{recording_path}: not a recording of uavm-gcs record: no MCAP channel or metadata{why}")
    chosen_run = choose_run(recording) if run is None else run
    if chosen_run not in {r.run for r in recording.runs}:
        raise UavmError(f"--run {run}: the recording has runs {', '.join(str(r.run) for r in recording.runs)}")
    try:
        data = run_data(recording, chosen_run)
    except UavmError as exc:
        if recording.problem is None:
            raise
        raise UavmError(f"{exc} (the file is damaged or cut short: reading stopped early, {recording.problem})") from None
    except (ValueError, KeyError, TypeError, IndexError, AttributeError) as exc:  # a message that is not what record writes
        raise UavmError(f"{recording_path}: a message is not what uavm-gcs record writes ({type(exc).__name__}: {exc})") from None
    params = report_params(data, overrides or {})
    name = scenario_name or infer_scenario(data.force)
    scenario = get_scenario(name)
    built = build_series(data, scenario, params, sigma_min_J_eq, duration_s)
    metrics = compute_metrics(scenario, built.series, built.wall_time_s)
    provenance = {
        "recording": str(recording_path),
        "truncated": recording.truncated,
        "problem": recording.problem,
        "scenario_inferred": scenario_name is None,
        **built.provenance,
    }
    paths = write_outputs(out_dir, scenario, built.series, metrics)
    provenance_path = out_dir / "recording.json"
    provenance_path.write_text(json.dumps(provenance, indent=2) + "\n")
    return metrics, provenance, [*paths, provenance_path]


def run_report(args: argparse.Namespace) -> int:
    """``uavm-sitl report``: exit 0 with the files written; 2 for a recording that lacks what it needs."""
    if not args.recording.is_file():
        raise UavmError(f"{args.recording}: no such recording")
    if args.recording.suffix.lower() == ".tlog" and args.recording.with_suffix(".mcap").is_file():
        args.recording = args.recording.with_suffix(".mcap")  # the tlog has no Zenoh part: use its MCAP sibling
    metrics, provenance, paths = make_report(
        args.recording, args.out, args.scenario, args.run_index, parse_assignments(args.set), args.duration
    )
    if provenance["truncated"]:
        problem = provenance["problem"]
        print(
            f"uavm-sitl report: warning: {args.recording} is cut short (no MCAP footer{f'; {problem}' if problem else ''}): "
            f"the report covers what was written, up to step {provenance['steps'][1]}",
            file=sys.stderr,
        )
    if provenance["origin_placed_by"] is None:
        print(
            f"uavm-sitl report: warning: no end-effector set-point change of the {provenance['scenario']} scenario found; "
            "the series starts at the first recorded step",
            file=sys.stderr,
        )
    if args.json:
        print(json.dumps(metrics, indent=2))
        return 0
    contact = metrics["first_contact_time_s"]
    print(
        f"uavm-sitl report: {provenance['scenario']} from {args.recording} (run {provenance['run']}, steps "
        f"{provenance['steps'][0]}..{provenance['steps'][1]}, origin at t = {provenance['origin_sim_time_s']:.3f} s): "
        f"first contact {'none' if contact is None else f'{contact:.3f} s'}, "
        f"max UAV deviation {metrics['max_uav_position_deviation_m']:.3f} m, "
        f"final pitch {metrics['final_pitch_rad']:.4f} rad, PC steps z/w "
        f"{metrics['pc_z_active_steps']}/{metrics['pc_w_active_steps']}"
    )
    print(f"uavm-sitl report: wrote {', '.join(str(p) for p in paths)}")
    return 0
