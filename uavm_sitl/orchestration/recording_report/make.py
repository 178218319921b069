"""The report of a recording end to end: read it, choose the run and the parameters, build, write the files.

Interface: :func:`make_report` (recording path, output folder, optional scenario, run, ``--set``
overrides, duration -> (metrics, provenance, paths written): ``metrics.json``, ``timeseries.npz`` and
the figure by :func:`uavm_sitl.orchestration.report.write_outputs`, plus ``recording.json``; UavmError
for a recording that lacks what the report needs), :func:`report_params` and :func:`sigma_min_J_eq`
(the vehicle's model, Pinocchio).
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from gcs.recording import read_recording
from uavm_sitl.contracts.errors import UavmError
from uavm_sitl.contracts.params import ParamSet
from uavm_sitl.orchestration.recording_report.reading import RunData, choose_run, run_data
from uavm_sitl.orchestration.recording_report.series import build_series
from uavm_sitl.orchestration.recording_report.window import infer_scenario
from uavm_sitl.orchestration.scenarios import get_scenario

Array = NDArray[np.float64]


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
