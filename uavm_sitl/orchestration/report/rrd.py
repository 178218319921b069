"""A run's columns as a Rerun recording (``<scenario>.rrd``): the 3D scene and the plots on simulation time.

Interface: :func:`write_rrd` (``uavm-sitl scenario`` and ``uavm-sitl report`` write it through
:func:`uavm_sitl.orchestration.report.write_outputs`), :func:`rrd_series` (the plotted columns, no Rerun).

The columns are those of :mod:`uavm_sitl.orchestration.simulate` (``uav_*`` in {g}, ``ee_sp_*`` = x_e^des in {f},
``force_*`` in {g}). The poses are drawn every :data:`gcs.view.scene.POSE_PERIOD_S` of simulation time (and at
the last row); the plots keep every row. The scene and the plots: :mod:`gcs.view.scene`, :mod:`gcs.view.series`.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from gcs.view.robot import quaternion_xyzw
from uavm_sitl.contracts.rotations import matrices_from_rpy
from uavm_sitl.orchestration.report.metrics import ee_step_index
from uavm_sitl.orchestration.scenarios import Scenario

Array = NDArray[np.float64]
_XYZ = ("x", "y", "z")


def _xyz(series: dict[str, Array], prefix: str, suffix: str = "_m") -> Array | None:
    names = [f"{prefix}{a}{suffix}" for a in _XYZ]
    return np.column_stack([series[n] for n in names]) if all(n in series for n in names) else None


def wall_position(series: dict[str, Array], default: float) -> float:
    """The wall's x in the series' {g} (a recording's report has its own origin): between the tool's x in the
    last step before the first contact and in that step (to within one step's travel), else ``default``."""
    force_x, ee_x = series.get("force_x_N"), series.get("ee_world_x_m")
    if force_x is None or ee_x is None:
        return default
    touching = np.flatnonzero(force_x < 0.0)
    if not touching.size or touching[0] == 0:
        return default
    k = int(touching[0])
    return float(0.5 * (ee_x[k - 1] + ee_x[k]))


def rrd_series(scenario: Scenario, series: dict[str, Array]) -> dict[str, Array]:
    """The plotted columns by their :mod:`gcs.view.series` names (the ones the run has)."""
    out: dict[str, Array] = {}
    pairs = {"energy/E_obs_z": "E_obs_z_J", "energy/E_obs_w": "E_obs_w_J", "pc/z_active": "pc_z_active",
             "pc/w_active": "pc_w_active", "pc/D_z": "D_z_pc_Nspm", "pc/D_w": "D_w_pc_Nmsprad",
             "contact/fx": "force_x_N", "contact/fy": "force_y_N", "contact/fz": "force_z_N",
             "port/spring_energy": "spring_energy_J"}
    out |= {name: series[column] for name, column in pairs.items() if column in series}
    for axis, column in (("z", "E_z_budget_J"), ("w", "E_w_budget_J")):
        if column in series:
            out[f"energy/-E_{axis}0"] = -series[column]
    force = _xyz(series, "force_", "_N")
    if force is not None:
        out["contact/norm"] = np.linalg.norm(force, axis=1)
    t = series["t_s"]
    if "port_energy_m_sd_J" in series and "spring_energy_J" in series and t.size:
        k = ee_step_index(scenario, t)  # the port's energy since the x_e^des step, against what the spring held then
        before = series["port_energy_m_sd_J"][k - 1] if k > 0 else 0.0
        out["port/energy_since_step"] = np.where(np.arange(t.size) >= k, series["port_energy_m_sd_J"] - before, np.nan)
        out["port/stored_at_step"] = np.where(np.arange(t.size) >= k, series["spring_energy_J"][k], np.nan)
    uav, uav_sp = _xyz(series, "uav_"), _xyz(series, "uav_sp_")
    if uav is not None and uav_sp is not None:
        error = uav - uav_sp
        out |= {f"uav_error/{a}": error[:, i] for i, a in enumerate(_XYZ)}
        out["uav_error/norm"] = np.linalg.norm(error, axis=1)
    estimate = _xyz(series, "est_uav_")
    if uav is not None and estimate is not None:
        for i, a in enumerate(_XYZ):
            out[f"estimate/{a}/truth"] = uav[:, i]
            out[f"estimate/{a}/estimate"] = estimate[:, i]
        out["estimate/error"] = np.linalg.norm(estimate - uav, axis=1)
    return out


def write_rrd(path: Path, scenario: Scenario, series: dict[str, Array], wall_x: float | None = None) -> Path:
    """Write the run's ``.rrd`` at ``path``; ViewUnavailable (with the install line) without the Rerun SDK.

    ``wall_x``: the wall's x (m, {g}) the run flew with; None: told by the first contact (a recording's report).
    """
    from gcs.view.scene import Scene, blueprint, import_rerun, pose_rows
    from gcs.view.series import log_series_columns, views_for

    rr = import_rerun()
    t = series["t_s"]
    rows = pose_rows(t)
    scene = Scene.from_description(scenario.environment, ground=False)  # free space: a scenario, a report's own origin
    if scenario.environment == "wall":
        scene.wall_x = wall_position(series, scene.wall_x) if wall_x is None else float(wall_x)
    rec = rr.RecordingStream("uavm-sitl")
    start = (float(series["uav_x_m"][0]), float(series["uav_y_m"][0]), float(series["uav_z_m"][0])) if t.size else None
    plotted = rrd_series(scenario, series)
    rec.save(path, default_blueprint=blueprint(views_for(plotted), look_at=start))
    try:
        scene.log_static(rec)
        r_f = _xyz(series, "uav_")[rows]
        rpy = np.column_stack([series[f"uav_{a}_rad"] for a in ("roll", "pitch", "yaw")])[rows]
        quat = quaternion_xyzw(matrices_from_rpy(rpy))[:, (3, 0, 1, 2)]  # (w, x, y, z), the scene's order
        q_m = np.column_stack([series[f"q{i}_rad"] for i in range(1, 7)])[rows]
        ee_sp = [f"ee_sp_{a}_m" for a in _XYZ] + [f"ee_sp_{a}_rad" for a in ("roll", "pitch", "yaw")]
        force, uav_sp, estimate = _xyz(series, "force_", "_N"), _xyz(series, "uav_sp_"), _xyz(series, "est_uav_")
        scene.log_poses(
            rec, t[rows], r_f, quat, q_m,
            contact_force_g=None if force is None else force[rows],
            ee_setpoint_f=np.column_stack([series[c] for c in ee_sp])[rows] if all(c in series for c in ee_sp) else None,
            uav_setpoint_g=None if uav_sp is None else uav_sp[rows],
            r_f_estimate=None if estimate is None else estimate[rows],
        )  # fmt: skip
        log_series_columns(rec, t, plotted)
    finally:
        rec.flush()
        rec.disconnect()
    return path
