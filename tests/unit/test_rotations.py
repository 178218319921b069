from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from uavm_sitl.contracts.rotations import (
    matrix_from_rpy,
    rate_map,
    rate_map_derivative,
    rate_map_inverse,
    rpy_from_matrix,
    skew,
)

angle = st.floats(-3.1, 3.1)
pitch = st.floats(-1.4, 1.4)
rate = st.floats(-2.0, 2.0)


@given(angle, pitch, angle)
def test_rpy_round_trip(a: float, b: float, g: float) -> None:
    rpy = np.array((a, b, g))
    R = matrix_from_rpy(rpy)
    assert np.allclose(R @ R.T, np.eye(3), atol=1e-12)
    assert np.allclose(rpy_from_matrix(R), rpy, atol=1e-9)


@given(angle, pitch, angle, rate, rate, rate)
@settings(max_examples=60)
def test_rate_map_is_the_body_angular_velocity(a: float, b: float, g: float, da: float, db: float, dg: float) -> None:
    rpy, rpy_rate, h = np.array((a, b, g)), np.array((da, db, dg)), 1e-6
    R0, R1 = matrix_from_rpy(rpy - h * rpy_rate), matrix_from_rpy(rpy + h * rpy_rate)
    R = matrix_from_rpy(rpy)
    w_hat = R.T @ (R1 - R0) / (2 * h)
    w = np.array((w_hat[2, 1], w_hat[0, 2], w_hat[1, 0]))
    assert np.allclose(rate_map(rpy) @ rpy_rate, w, atol=1e-6)
    assert np.allclose(rate_map_inverse(rpy) @ rate_map(rpy), np.eye(3), atol=1e-9)
    dQ = (rate_map(rpy + h * rpy_rate) - rate_map(rpy - h * rpy_rate)) / (2 * h)
    assert np.allclose(rate_map_derivative(rpy, rpy_rate), dQ, atol=1e-6)


def test_skew_is_the_cross_product() -> None:
    rng = np.random.default_rng(1)
    a, b = rng.normal(size=3), rng.normal(size=3)
    assert np.allclose(skew(a) @ b, np.cross(a, b))
