"""Which scenario a run flew and which span of it is the series: the origin (time 0) and the end.

Interface: :func:`infer_scenario` (from the contact force), :func:`origin_row` (the row where the
scenario's x_e^des step acted, less its ``ee_step_time_s``) and :func:`window_end`; see
:mod:`uavm_sitl.orchestration.recording_report` for the rules. No I/O.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from numpy.typing import NDArray

from uavm_sitl.contracts.rotations import wrap_pi_array
from uavm_sitl.orchestration.recording_report.setpoint import SetpointChange
from uavm_sitl.orchestration.scenarios import Scenario

Array = NDArray[np.float64]

#: A detected set-point change matches the scenario's x_e^des within these (m, rad).
MATCH_POSITION_M, MATCH_ANGLE_RAD = 0.01, 0.01


def infer_scenario(force: Array) -> str:
    """free-flight without contact force, wall if it is along x of {g} only, else springs."""
    magnitude = np.abs(force)
    if not magnitude.any():
        return "free-flight"
    return "wall" if magnitude[:, 1:].max() <= 1e-9 * magnitude[:, 0].max() else "springs"


def _matches(change: SetpointChange, target: Sequence[float]) -> bool:
    d = np.abs(np.array(change.x_e) - np.array(target))
    d[3:] = np.abs(wrap_pi_array(d[3:]))
    return bool(d[:3].max() <= MATCH_POSITION_M and d[3:].max() <= MATCH_ANGLE_RAD)


def origin_row(scenario: Scenario, changes: list[SetpointChange], dt: float) -> tuple[int, SetpointChange | None]:
    """Grid row of the scenario's time 0 (see the package docstring) and the change it was placed by."""
    target = next((c.x_e for c in scenario.changes if c.x_e is not None and c.t == scenario.ee_step_time_s), None)
    chosen = next((c for c in changes if target is not None and _matches(c, target)), changes[0] if changes else None)
    if chosen is None:
        return 0, None
    return max(0, chosen.row - round(scenario.ee_step_time_s / dt)), chosen


def window_end(
    start: int, placed_by: SetpointChange | None, changes: list[SetpointChange], rows: int, dt: float, duration_s: float
) -> int:
    """End row (exclusive) of the series: ``duration_s`` after the origin, the next x_e^des change, or the run's end."""
    end = min(rows, start + max(1, round(duration_s / dt)))
    if placed_by is not None:
        later = [c.row for c in changes if c.row > placed_by.row]
        if later:
            end = min(end, later[0])  # e.g. the arm stowed for landing: the scenario is over
    return end
