"""The metric columns of a campaign's table: every key of ``metrics.json``, flattened, with its type.

``metrics.json`` is :func:`~uavm_sitl.orchestration.report.compute_metrics` plus what ``uavm-sitl
scenario`` adds (``parameters_changed``, ``stopped_early``); a list value is one column per element
(``ee_x_range_m[0]``, ``ee_x_range_m[1]``) and a mapping is its JSON text. A test checks that this
table names every key compute_metrics returns.

Interface: :data:`METRIC_COLUMNS` (name -> "float" | "int" | "bool" | "str"), :func:`flatten` (metrics
-> column values), :data:`WALL_CLOCK_METRICS` (the metrics that measure the machine, not the flight).
"""

from __future__ import annotations

import json
from collections.abc import Mapping

METRIC_COLUMNS: dict[str, str] = {
    "scenario": "str",
    "sim_time_s": "float",
    "wall_time_s": "float",
    "real_time_factor": "float",
    "first_contact_time_s": "float",
    "contact_onsets": "int",
    "max_uav_position_deviation_m": "float",
    "final_uav_position_error_m": "float",
    "final_ee_position_error_m": "float",
    "final_roll_rad": "float",
    "final_pitch_rad": "float",
    "pc_z_active_steps": "int",
    "pc_w_active_steps": "int",
    "min_E_obs_z_J": "float",
    "min_E_obs_w_J": "float",
    "E_z0_J": "float",
    "E_w0_J": "float",
    "min_E_obs_z_margin_J": "float",
    "min_E_obs_w_margin_J": "float",
    "initial_port_energy_J": "float",
    "max_port_energy_J": "float",
    "max_port_energy_with_gm_J": "float",
    "max_contact_force_N": "float",
    "min_sigma_J_eq": "float",
    "ee_x_range_m[0]": "float",
    "ee_x_range_m[1]": "float",
    "converged": "bool",
    "parameters_changed": "str",
    "stopped_early": "str",
}

#: Metrics of the machine that ran the case (they differ run to run); the flight's metrics are the others.
WALL_CLOCK_METRICS = frozenset({"wall_time_s", "real_time_factor"})


def flatten(metrics: Mapping[str, object]) -> dict[str, object]:
    """``metrics.json`` as column values: lists one column per element, mappings as JSON text."""
    out: dict[str, object] = {}
    for key, value in metrics.items():
        if isinstance(value, (list, tuple)):
            out.update({f"{key}[{i}]": v for i, v in enumerate(value)})
        elif isinstance(value, Mapping):
            out[key] = json.dumps(dict(value), sort_keys=True)
        else:
            out[key] = value
    return out
