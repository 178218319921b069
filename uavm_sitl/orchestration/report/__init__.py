"""Metrics and paper-style figures from a recorded run (Figs. 5-7 of the paper).

:func:`compute_metrics` turns the columnar series of :mod:`uavm_sitl.orchestration.simulate`
into ``metrics.json``; :func:`write_outputs` writes that file, the series
(``timeseries.npz``: one array per column, units in the names) and the figure.

- :mod:`.metrics`  :func:`compute_metrics`, with the convergence criterion
- :mod:`.figures`  :func:`plot_scenario`, the rows of Figs. 5 (free flight), 6 (wall) and 7 (springs)
- :mod:`.outputs`  :func:`write_outputs`: metrics.json, timeseries.npz and the figure in one folder
"""

from uavm_sitl.orchestration.report.figures import plot_scenario
from uavm_sitl.orchestration.report.metrics import CONVERGENCE_WINDOW_S, compute_metrics
from uavm_sitl.orchestration.report.outputs import write_outputs

__all__ = ["CONVERGENCE_WINDOW_S", "compute_metrics", "plot_scenario", "write_outputs"]
