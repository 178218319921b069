"""Lemma 2, eq. (8) and the x_e definitions against numerical references."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
from hypothesis import given, settings
from hypothesis import strategies as st

from firmware_sim.core.kinematics import (
    eta_m,
    jacobian_e,
    jacobian_e_inverse_transpose,
    sense,
    transform_T,
    transform_T_inverse,
    xdot_e_from_xi_e,
)
from firmware_sim.core.model import UavmModel, configuration

seeds = st.integers(0, 2**32 - 1)


def _random_state(uavm: UavmModel, q_m0: np.ndarray, seed: int) -> tuple[np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    q = configuration(rng.normal(size=3), rng.uniform(-0.5, 0.5, 3), q_m0 + rng.uniform(-0.3, 0.3, 6))
    return q, rng.normal(size=uavm.nv)


def _x_e(uavm: UavmModel, q: np.ndarray) -> np.ndarray:
    data = uavm.create_data()
    return sense(uavm.model, uavm.ee_frame_id, data, q, np.zeros(uavm.nv)).x_e


@given(seeds)
@settings(max_examples=40, deadline=None)
def test_lemma2_matches_finite_differences(uavm: UavmModel, q_m0: np.ndarray, seed: int) -> None:
    q, v = _random_state(uavm, q_m0, seed)
    s = sense(uavm.model, uavm.ee_frame_id, uavm.create_data(), q, v)
    h = 1e-6
    x_plus = _x_e(uavm, pin.integrate(uavm.model, q, v * h))
    x_minus = _x_e(uavm, pin.integrate(uavm.model, q, -v * h))
    numeric = (x_plus - x_minus) / (2 * h)
    xi_e = jacobian_e(s.J_ef, s.J_eq) @ v
    assert np.allclose(xdot_e_from_xi_e(s.T, s.J_ef, xi_e), numeric, atol=1e-5)
    assert np.allclose(s.xdot_e, numeric, atol=1e-5)


@given(seeds)
@settings(max_examples=40, deadline=None)
def test_eq8_inverse_transpose_matches_numpy(uavm: UavmModel, q_m0: np.ndarray, seed: int) -> None:
    q, v = _random_state(uavm, q_m0, seed)
    s = sense(uavm.model, uavm.ee_frame_id, uavm.create_data(), q, v)
    closed_form = jacobian_e_inverse_transpose(s.J_ef, s.J_eq)
    assert np.allclose(closed_form, np.linalg.inv(jacobian_e(s.J_ef, s.J_eq)).T, atol=1e-9)
    assert np.allclose(transform_T(s.R_fe, s.x_e[3:]) @ transform_T_inverse(s.R_fe, s.x_e[3:]), np.eye(6), atol=1e-9)


@given(seeds)
@settings(max_examples=30, deadline=None)
def test_power_is_invariant_under_the_coordinate_change(uavm: UavmModel, q_m0: np.ndarray, seed: int) -> None:
    # eta_m^T xi_e = tau_m^T qdot_m: what the port-energy meter relies on.
    q, v = _random_state(uavm, q_m0, seed)
    s = sense(uavm.model, uavm.ee_frame_id, uavm.create_data(), q, v)
    tau_m = np.random.default_rng(seed).normal(size=6)
    xi_e = jacobian_e(s.J_ef, s.J_eq) @ v
    assert np.isclose(eta_m(s.J_ef, s.J_eq, tau_m) @ xi_e, tau_m @ v[6:], rtol=1e-9, atol=1e-9)


def test_x_e_is_the_pose_of_e_in_f(uavm: UavmModel, q_m0: np.ndarray) -> None:
    q = configuration(np.array((1.0, -2.0, 3.0)), np.array((0.2, -0.1, 0.7)), q_m0)
    s = sense(uavm.model, uavm.ee_frame_id, uavm.create_data(), q, np.zeros(uavm.nv))
    # At the start configuration x_e = [0.3, 0, -0.75, 0, 0, 0], whatever the fuselage pose.
    assert np.allclose(s.x_e, [0.3, 0.0, -0.75, 0.0, 0.0, 0.0], atol=1e-9)
    assert np.allclose(s.r_e, s.r_f + s.R_f @ s.x_e[:3], atol=1e-12)
