"""The keys of ``metrics.json`` from the columnar series of :mod:`uavm_sitl.orchestration.simulate`.

Interface: :func:`compute_metrics` (scenario, series, wall time -> the metrics, SI units) and
:func:`ee_step_index` (the row of the scenario's x_e^des step). No I/O.

Convergence criterion (``converged``): over the last 2 s of the run the UAV's
speed stays below 0.02 m/s, its body rates below 0.01 rad/s and the
end-effector's rate |xdot_e| below 0.01, the UAV ends within 0.05 m of its
set-point, and in free space the end-effector ends within 0.01 m of its set-point.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray

from uavm_sitl.orchestration.scenarios import Scenario

Array = NDArray[np.float64]

CONVERGENCE_WINDOW_S = 2.0


def _xyz(series: dict[str, Array], prefix: str, suffix: str) -> Array:
    return np.column_stack([series[f"{prefix}{a}{suffix}"] for a in "xyz"])


def _rpy(series: dict[str, Array], prefix: str) -> Array:
    return np.column_stack([series[f"{prefix}{a}_rad"] for a in ("roll", "pitch", "yaw")])


def ee_step_index(scenario: Scenario, t: Array) -> int:
    """Row of the x_e^des step (the last row if the run ended before it)."""
    return min(int(np.searchsorted(t, scenario.ee_step_time_s - 1e-9)), t.size - 1)


def compute_metrics(scenario: Scenario, series: dict[str, Array], wall_time_s: float) -> dict[str, Any]:
    """The keys of metrics.json (SI units); see the module docstring for ``converged``."""
    t = series["t_s"]
    dt = float(t[1] - t[0]) if t.size > 1 else 0.0  # a run stopped after its first step has no dt
    sim_time = float(t[-1] + dt)
    uav = _xyz(series, "uav_", "_m")
    uav_sp = _xyz(series, "uav_sp_", "_m")
    deviation = np.linalg.norm(uav - uav_sp, axis=1)
    ee = _xyz(series, "ee_", "_m")
    ee_sp = _xyz(series, "ee_sp_", "_m")
    force = np.linalg.norm(_xyz(series, "force_", "_N"), axis=1)
    contact = force > 0.0

    if scenario.environment == "none":
        arrived = np.flatnonzero(np.linalg.norm(uav - uav_sp[-1], axis=1) <= 0.1)
        window = deviation[arrived[0]:] if arrived.size else deviation
    else:
        window = deviation

    step_index = ee_step_index(scenario, t)
    port_sd = series["port_energy_m_sd_J"]
    port_all = series["port_energy_m_J"]
    port_before = port_sd[step_index - 1] if step_index > 0 else 0.0
    port_all_before = port_all[step_index - 1] if step_index > 0 else 0.0

    last = t >= t[-1] - CONVERGENCE_WINDOW_S
    speed = np.linalg.norm(_xyz(series, "uav_v", "_body_mps")[last], axis=1)
    rates = np.linalg.norm(_xyz(series, "uav_w", "_body_radps")[last], axis=1)
    ee_rate = np.abs(np.gradient(np.column_stack([ee, _rpy(series, "ee_")]), dt, axis=0)[last]).max() if dt else 0.0
    final_ee_error = float(np.linalg.norm(ee[-1] - ee_sp[-1]))
    converged = bool(
        speed.max() < 0.02
        and rates.max() < 0.01
        and ee_rate < 0.01
        and deviation[-1] < 0.05
        and (scenario.environment != "none" or final_ee_error < 0.01)
    )
    onsets = np.flatnonzero(contact[1:] & ~contact[:-1]) + 1
    first_contact = float(t[np.argmax(contact)]) if contact.any() else None
    return {
        "scenario": scenario.name,
        "sim_time_s": sim_time,
        "wall_time_s": wall_time_s,
        "real_time_factor": sim_time / wall_time_s if wall_time_s > 0 else None,
        "first_contact_time_s": first_contact,
        "contact_onsets": int(onsets.size + (1 if contact[0] else 0)),
        "max_uav_position_deviation_m": float(window.max()),
        "final_uav_position_error_m": float(deviation[-1]),
        "final_ee_position_error_m": final_ee_error if scenario.environment == "none" else None,
        "final_roll_rad": float(series["uav_roll_rad"][-1]),
        "final_pitch_rad": float(series["uav_pitch_rad"][-1]),
        "pc_z_active_steps": int(series["pc_z_active"].sum()),
        "pc_w_active_steps": int(series["pc_w_active"].sum()),
        "min_E_obs_z_J": float(series["E_obs_z_J"].min()),
        "min_E_obs_w_J": float(series["E_obs_w_J"].min()),
        "E_z0_J": float(series["E_z_budget_J"][0]),
        "E_w0_J": float(series["E_w_budget_J"][0]),
        "min_E_obs_z_margin_J": float((series["E_obs_z_J"] + series["E_z_budget_J"]).min()),
        "min_E_obs_w_margin_J": float((series["E_obs_w_J"] + series["E_w_budget_J"]).min()),
        "initial_port_energy_J": float(series["spring_energy_J"][step_index]),
        "max_port_energy_J": float((port_sd[step_index:] - port_before).max()),
        "max_port_energy_with_gm_J": float((port_all[step_index:] - port_all_before).max()),
        "max_contact_force_N": float(force.max()),
        "min_sigma_J_eq": float(series["sigma_min_J_eq"].min()),
        "ee_x_range_m": [float(ee[:, 0].min()), float(ee[:, 0].max())],
        "converged": converged,
    }
