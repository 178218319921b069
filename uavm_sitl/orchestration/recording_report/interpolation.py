"""MAVLink samples onto the 1 kHz step grid, in simulation time: linear, cubic Hermite with the rates, held.

Interface: :func:`interpolate` (linear), :func:`hermite` (through the samples and their time derivatives),
:func:`hold` (sample-and-hold), :func:`interpolate_angles` (RPY unwrapped first, wrapped back) and
:func:`interpolate_pose` (x_e: position and RPY). All hold outside the samples; no I/O.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from uavm_sitl.contracts.rotations import wrap_pi_array

Array = NDArray[np.float64]


def interpolate(t: Array, values: Array, grid_t: Array) -> Array:
    """Columns of ``values`` (rows at times ``t``) linearly interpolated at ``grid_t``, held outside."""
    values = values.reshape(values.shape[0], -1)
    out = np.column_stack([np.interp(grid_t, t, values[:, i]) for i in range(values.shape[1])])
    return out


def hermite(t: Array, values: Array, rates: Array, grid_t: Array) -> Array:
    """Cubic Hermite interpolation through the samples ``values`` with their time derivatives ``rates``, held outside.

    The telemetry carries each state's rate (velocity, xdot_e, body rates, joint
    rates), so the interpolant has the right slope at every sample: it follows a
    start from rest or a turn-around far better than straight lines.
    """
    values = values.reshape(values.shape[0], -1)
    rates = rates.reshape(rates.shape[0], -1)
    if t.size < 2:
        return np.repeat(values[:1], grid_t.size, axis=0)
    i = np.clip(np.searchsorted(t, grid_t, side="right") - 1, 0, t.size - 2)
    h = (t[i + 1] - t[i])[:, None]
    s = np.clip((grid_t - t[i])[:, None] / h, 0.0, 1.0)
    s2, s3 = s * s, s * s * s
    return (
        (2 * s3 - 3 * s2 + 1) * values[i] + (s3 - 2 * s2 + s) * h * rates[i]
        + (3 * s2 - 2 * s3) * values[i + 1] + (s3 - s2) * h * rates[i + 1]
    )  # fmt: skip


def hold(t: Array, values: Array, grid_t: Array) -> Array:
    """Rows of ``values`` sample-and-held at ``grid_t`` (the first row before the first sample)."""
    index = np.clip(np.searchsorted(t, grid_t + 1e-9, side="right") - 1, 0, t.size - 1)
    return values.reshape(values.shape[0], -1)[index]


def interpolate_angles(t: Array, rpy: Array, rates: Array, grid_t: Array) -> Array:
    """RPY interpolated (Hermite, with their rates) with each angle unwrapped first, wrapped back after."""
    return wrap_pi_array(hermite(t, np.unwrap(rpy, axis=0), rates, grid_t))


def interpolate_pose(t: Array, pose: Array, rate: Array, grid_t: Array) -> Array:
    """x_e samples (position, RPY) and their rates on ``grid_t`` (Hermite; RPY unwrapped)."""
    position = hermite(t, pose[:, :3], rate[:, :3], grid_t)
    return np.column_stack([position, interpolate_angles(t, pose[:, 3:], rate[:, 3:], grid_t)])
