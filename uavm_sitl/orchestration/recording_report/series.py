"""The columns of :mod:`uavm_sitl.orchestration.simulate` built from one run's arrays, with their provenance.

Interface: :func:`build_series` (:class:`~uavm_sitl.orchestration.recording_report.reading.RunData`,
scenario, parameters, ``sigma_of`` -> :class:`ReportSeries`: the series, what ``recording.json`` says
about each column, the wall-clock span). I/O-free: the model comes in as ``sigma_of``.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from uavm_sitl.contracts.errors import UavmError
from uavm_sitl.contracts.rotations import matrices_from_rpy, rpy_rates
from uavm_sitl.orchestration.recording_report.angles import attitude_enu_flu, pose_error
from uavm_sitl.orchestration.recording_report.interpolation import (
    hermite,
    hold,
    interpolate,
    interpolate_angles,
    interpolate_pose,
)
from uavm_sitl.orchestration.recording_report.reading import RunData, Stream
from uavm_sitl.orchestration.recording_report.setpoint import Gains, ee_setpoint_on_grid, solve_ee_setpoint
from uavm_sitl.orchestration.recording_report.window import origin_row, window_end
from uavm_sitl.orchestration.scenarios import Scenario

Array = NDArray[np.float64]

#: sigma_min(J_eq) is evaluated on every this many grid rows (and interpolated): Pinocchio at 100 Hz.
SIGMA_EVERY_ROWS = 10
NOT_IN_TELEMETRY = ("f_th_N", "tau_uav_x_Nm", "tau_uav_y_Nm", "tau_uav_z_Nm")
INTERPOLATION = (
    "MAVLink poses (UAV position and attitude, x_e, joint angles): cubic Hermite in simulation time through the "
    "samples and their rates (angles unwrapped), held outside; velocities and body rates: linear; joint torques: "
    "held; Zenoh columns: exact per step"
)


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
    """The columns of :mod:`uavm_sitl.orchestration.simulate` from ``data`` (see the package docstring).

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

    ee_x = interpolate_pose(ee.t, ee_pose, ee_rate, t)
    uav_rpy_samples = attitude_enu_flu(att.fields["roll"], att.fields["pitch"], att.fields["yaw"])
    rates = np.column_stack((att.fields["rollspeed"], -att.fields["pitchspeed"], -att.fields["yawspeed"]))  # FRD -> FLU
    uav_rpy = interpolate_angles(att.t, uav_rpy_samples, rpy_rates(uav_rpy_samples, rates), t)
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
