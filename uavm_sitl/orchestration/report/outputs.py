"""The files of a run in one folder: ``metrics.json``, ``timeseries.npz`` (one array per column) and the figure.

Interface: :func:`write_outputs` (creates ``out_dir``; returns the paths written).
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from uavm_sitl.orchestration.report.figures import plot_scenario
from uavm_sitl.orchestration.scenarios import Scenario

Array = NDArray[np.float64]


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
