"""The time series beside the 3D scene, on the same simulation-time timeline ("sim_time").

Interface:

- :func:`log_series` -- one value per name at simulation time ``t`` (s) (the live view);
- :func:`log_series_columns` -- whole columns at once (the offline ``.rrd`` writers: a scenario's
  60,000-90,000 steps at 1 kHz are kept whole, sent as columns);
- :data:`SERIES_VIEWS` -- the plot panels and the entity root each one shows (:func:`gcs.view.scene.blueprint`);
  :func:`views_for` those of some series.

A name is the entity path under ``plots/``: ``"energy/E_obs_z"`` is plotted in the panel of
``plots/energy``. The names the writers use (units in the panel titles):

- ``energy/E_obs_z``, ``energy/E_obs_w`` and their lines ``energy/-E_z0``, ``energy/-E_w0`` (J, -E(0); eqs. 24-25:
  the PC acts when the observed energy would fall below -E(0));
- ``pc/z_active``, ``pc/w_active`` (0/1), ``pc/D_z``, ``pc/D_w`` (the PC's damping);
- ``contact/fx``, ``contact/fy``, ``contact/fz``, ``contact/norm`` (N, {g});
- ``port/spring_energy`` and ``port/spring_energy(0)`` (J: the compliance port's energy against its
  initially stored energy);
- ``uav_error/x``, ``uav_error/y``, ``uav_error/z``, ``uav_error/norm`` (m, {g}: r_f - r_f^des);
- with the sensed chain ``estimate/<axis>/truth`` and ``estimate/<axis>/estimate`` (m, {g}) and
  ``estimate/error`` (m, |r_f estimate - r_f truth|).
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import ArrayLike

from gcs.view.scene import TIMELINE, import_rerun

if TYPE_CHECKING:
    import rerun as rr

ROOT = "plots"
SERIES_VIEWS: tuple[tuple[str, str], ...] = (
    ("observed energy E_obs and -E(0) (J)", f"{ROOT}/energy"),
    ("passivity controller: active (0/1), damping", f"{ROOT}/pc"),
    ("contact force (N, {g})", f"{ROOT}/contact"),
    ("compliance port energy and its initial value (J)", f"{ROOT}/port"),
    ("UAV position error r_f - r_f^des (m)", f"{ROOT}/uav_error"),
    ("estimate against truth (m)", f"{ROOT}/estimate"),
)


def views_for(names: Iterable[str]) -> tuple[tuple[str, str], ...]:
    """The :data:`SERIES_VIEWS` that have one of the series ``names`` (an ideal run has no estimate panel)."""
    roots = {f"{ROOT}/{name.split('/', 1)[0]}" for name in names}
    return tuple(view for view in SERIES_VIEWS if view[1] in roots)


def log_series(rec: rr.RecordingStream, t: float, values: Mapping[str, float]) -> None:
    """One scalar per name (``"energy/E_obs_z"``) at simulation time ``t`` (s)."""
    rr = import_rerun()
    rec.set_time(TIMELINE, duration=float(t))
    for name, value in values.items():
        rec.log(f"{ROOT}/{name}", rr.Scalars(float(value)))


def log_series_columns(rec: rr.RecordingStream, t: ArrayLike, columns: Mapping[str, ArrayLike]) -> None:
    """Each column (N values, one per time of ``t`` (N,), s) as one batch; NaN rows are left out."""
    rr = import_rerun()
    times = np.asarray(t, dtype=float).reshape(-1)
    for name, column in columns.items():
        values = np.asarray(column, dtype=float).reshape(-1)
        if values.size != times.size:
            raise ValueError(f"series {name}: {values.size} values for {times.size} times")
        finite = np.isfinite(values)
        if not finite.any():
            continue
        rec.send_columns(f"{ROOT}/{name}", [rr.TimeColumn(TIMELINE, duration=times[finite])],
                         rr.Scalars.columns(scalars=values[finite]))
