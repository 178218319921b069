"""Metrics and paper-style figures from a recorded run (Figs. 5-7 of the paper).

:func:`compute_metrics` turns the columnar series of :mod:`uavm_sitl.orchestration.simulate`
into ``metrics.json``; :func:`write_outputs` writes that file, the series
(``timeseries.npz``: one array per column, units in the names) and the figure.

Convergence criterion (``converged``): over the last 2 s of the run the UAV's
speed stays below 0.02 m/s, its body rates below 0.01 rad/s and the
end-effector's rate |xdot_e| below 0.01, the UAV ends within 0.05 m of its
set-point, and in free space the end-effector ends within 0.01 m of its set-point.
"""

from __future__ import annotations

import json
from pathlib import Path
from collections.abc import Callable
from typing import Any

import numpy as np
from numpy.typing import NDArray

from uavm_sitl.orchestration.scenarios import Scenario

Array = NDArray[np.float64]

CONVERGENCE_WINDOW_S = 2.0

Row = Callable[[Any, NDArray[np.float64], dict[str, NDArray[np.float64]], Scenario], None]


def _xyz(series: dict[str, Array], prefix: str, suffix: str) -> Array:
    return np.column_stack([series[f"{prefix}{a}{suffix}"] for a in "xyz"])


def _rpy(series: dict[str, Array], prefix: str) -> Array:
    return np.column_stack([series[f"{prefix}{a}_rad"] for a in ("roll", "pitch", "yaw")])


def _ee_step_index(scenario: Scenario, t: Array) -> int:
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

    step_index = _ee_step_index(scenario, t)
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


def write_outputs(out_dir: Path, scenario: Scenario, series: dict[str, Array], metrics: dict[str, Any]) -> list[Path]:
    """Write metrics.json, timeseries.npz and the figure into ``out_dir``; returns the paths."""
    out_dir.mkdir(parents=True, exist_ok=True)
    metrics_path = out_dir / "metrics.json"
    metrics_path.write_text(json.dumps(metrics, indent=2) + "\n")
    series_path = out_dir / "timeseries.npz"
    np.savez_compressed(series_path, **series)
    figure_path = out_dir / f"{scenario.name}.png"
    plot_scenario(scenario, series, figure_path)
    return [metrics_path, series_path, figure_path]


def plot_scenario(scenario: Scenario, series: dict[str, Array], path: Path) -> None:
    """A multi-row figure laid out like the paper's Fig. 5 (free flight), 6 (wall) or 7 (springs)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    rows = _ROWS[scenario.environment]
    fig, axes = plt.subplots(len(rows), 1, figsize=(8, 2.1 * len(rows)), sharex=True)
    t = series["t_s"]
    for ax, row in zip(axes, rows):
        row(ax, t, series, scenario)
        ax.grid(True, alpha=0.3)
        ax.legend(loc="upper right", fontsize=7, ncol=3)
    axes[-1].set_xlabel("time [s]")
    fig.suptitle(f"{scenario.title} ({scenario.paper_figure} of the paper)", fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def _position_row(prefix: str, symbol: str, frame: str, ylabel: str) -> Row:
    """A row plotting ``{prefix}{x,y,z}_m`` (legend ``symbol_{frame,axis}``) with its dashed set-point."""

    def row(ax: Any, t: Array, s: dict[str, Array], sc: Scenario) -> None:
        for a in "xyz":
            ax.plot(t, s[f"{prefix}{a}_m"], label=f"${symbol}_{{{frame},{a}}}$")
            ax.plot(t, s[f"{prefix}sp_{a}_m"], "--", lw=0.8, color="gray")
        ax.set_ylabel(ylabel)

    return row


def _orientation_row(prefix: str, frame: str, ylabel: str) -> Row:
    """A row plotting ``{prefix}{roll,pitch,yaw}_rad`` (legend alpha, beta, gamma with subscript ``frame``)."""

    def row(ax: Any, t: Array, s: dict[str, Array], sc: Scenario) -> None:
        for a, g in (("roll", "alpha"), ("pitch", "beta"), ("yaw", "gamma")):
            ax.plot(t, s[f"{prefix}{a}_rad"], label=f"$\\{g}_{frame}$")
        ax.set_ylabel(ylabel)

    return row


_uav_position = _position_row("uav_", "r", "f", "UAV pos. [m]")
_uav_orientation = _orientation_row("uav_", "f", "UAV RPY [rad]")
_ee_position = _position_row("ee_", "x", "e", "$x_e$ pos. [m]")
_ee_orientation = _orientation_row("ee_", "e", "$x_e$ RPY [rad]")


def _force(ax: Any, t: Array, s: dict[str, Array], sc: Scenario) -> None:
    for a in "xyz":
        ax.plot(t, s[f"force_{a}_N"], label=f"$F_{a}$")
    ax.set_ylabel("contact force [N]")


def _ee_world_x(ax: Any, t: Array, s: dict[str, Array], sc: Scenario) -> None:
    ax.plot(t, s["ee_world_x_m"], label="$r_{e,x}$")
    ax.axhline(0.4, ls="--", color="k", lw=0.8, label="wall")
    ax.set_ylabel("EE global x [m]")


def _observers(ax: Any, t: Array, s: dict[str, Array], sc: Scenario) -> None:
    ax.plot(t, s["E_obs_z_J"], label="$E_{obs,z}$")
    ax.plot(t, s["E_obs_w_J"], label=r"$E_{obs,\omega}$")
    ax.plot(t, -s["E_z_budget_J"], ":", lw=0.8, label="$-E_z(0)$")
    ax.plot(t, -s["E_w_budget_J"], ":", lw=0.8, label=r"$-E_\omega(0)$")
    active = s["pc_z_active"] > 0
    if active.any():
        ax.plot(t[active], s["E_obs_z_J"][active], ".", ms=2, color="red", label="PC$_z$ active")
    ax.set_ylabel("PO [J]")


def _port_energy(ax: Any, t: Array, s: dict[str, Array], sc: Scenario) -> None:
    ax.plot(t, s["port_energy_m_sd_J"], label=r"$\int \eta_m^T\xi_e$ (spring-damper)")
    ax.plot(t, s["port_energy_m_J"], lw=0.8, label="with $g_m$")
    ax.axhline(s["spring_energy_J"][_ee_step_index(sc, t)], ls="--", color="k", lw=0.8, label="initially stored")
    ax.set_ylabel("port energy [J]")


_ROWS = {
    "none": (_uav_position, _uav_orientation, _ee_position, _ee_orientation),
    "wall": (_uav_position, _uav_orientation, _force, _ee_world_x, _observers),
    "springs": (_uav_position, _uav_orientation, _force, _observers, _port_energy),
}
