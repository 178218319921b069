"""One vehicle run of a recording of ``uavm-gcs record`` as arrays: the Zenoh step grid and the MAVLink streams.

Interface: :func:`choose_run` (the run with the most Zenoh samples) and :func:`run_data`
(:class:`~gcs.recording.Recording`, run -> :class:`RunData`, the I/O-free input of
:func:`~uavm_sitl.orchestration.recording_report.series.build_series`; UavmError if the run lacks the
Zenoh part). On the grid, a step missing on a key holds the previous step's value and is counted.
:class:`Stream` is one MAVLink message type (times from ``time_boot_ms``, strictly increasing).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from gcs.recording import MAVLINK_TOPIC_PREFIX, Recording
from uavm_sitl.contracts.errors import ParameterError, UavmError
from uavm_sitl.contracts.params import ParamSet

Array = NDArray[np.float64]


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
