"""The files of a run in one folder: ``metrics.json``, ``timeseries.npz`` (one array per column), the figure
and the 3D view ``<scenario>.rrd`` (:mod:`.rrd`; left out, with one line on stderr saying what to install,
without the Rerun SDK).

Interface: :func:`write_outputs` (creates ``out_dir``; returns the paths written).
"""

from __future__ import annotations

import json
import sys
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from uavm_sitl.orchestration.report.figures import plot_scenario
from uavm_sitl.orchestration.scenarios import Scenario

Array = NDArray[np.float64]


def write_outputs(out_dir: Path, scenario: Scenario, series: dict[str, Array], metrics: dict[str, Any],
                  wall_x: float | None = None) -> list[Path]:
    """Write metrics.json, timeseries.npz, the figure and the .rrd into ``out_dir``; returns the paths.

    ``wall_x``: the wall's x (m, {g}) the run flew with (ENV_WALL_X), for the 3D view of a wall run.
    """
    out_dir.mkdir(parents=True, exist_ok=True)
    metrics_path = out_dir / "metrics.json"
    metrics_path.write_text(json.dumps(metrics, indent=2) + "\n")
    series_path = out_dir / "timeseries.npz"
    np.savez_compressed(series_path, **series)
    figure_path = out_dir / f"{scenario.name}.png"
    plot_scenario(scenario, series, figure_path)
    paths = [metrics_path, series_path, figure_path]
    from gcs.view.scene import ViewUnavailable
    from uavm_sitl.orchestration.report.rrd import write_rrd

    try:
        paths.append(write_rrd(out_dir / f"{scenario.name}.rrd", scenario, series, wall_x))
    except ViewUnavailable as exc:
        print(f"uavm-sitl: no {scenario.name}.rrd: {exc}", file=sys.stderr)
    return paths
