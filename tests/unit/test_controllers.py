from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from firmware_sim.core.control.compliance import ComplianceController, ComplianceGains, pose_error
from firmware_sim.core.control.passivity import PassivityPort
from firmware_sim.core.control.uav import UavController, UavGains, UavSetpoint, UavState
from firmware_sim.core.environment import FreeSpace, Springs, Wall, make_environment
from uavm_sitl.contracts.errors import ScenarioError
from uavm_sitl.contracts.params import ParamSet

DT = 1e-3


def test_po_stays_silent_while_passive() -> None:
    port = PassivityPort(initial_energy=1.0, dt=DT, enabled=True, damping_max=1e6)
    out = port.update(effort=-5.0, flow=2.0)  # -effort*flow > 0: energy flows into the controller
    assert out.damping == 0.0 and out.observed_energy == pytest.approx(10.0 * DT)


def test_pc_removes_exactly_the_deficit() -> None:
    port = PassivityPort(initial_energy=0.5, dt=DT, enabled=True, damping_max=1e9)
    port.observed_energy = -0.5
    out = port.update(effort=100.0, flow=1.0)  # would drop to -0.6 J
    assert out.active and out.observed_energy == pytest.approx(-0.5)
    assert out.damping == pytest.approx(0.1 / DT)


def test_pc_can_be_disabled_and_is_bounded() -> None:
    off = PassivityPort(0.0, DT, enabled=False, damping_max=1e9)
    assert off.update(100.0, 1.0).damping == 0.0
    capped = PassivityPort(0.0, DT, enabled=True, damping_max=10.0)
    assert capped.update(1e6, 1.0).damping == 10.0


def test_credit_raises_the_budget() -> None:
    port = PassivityPort(1.0, DT, enabled=True, damping_max=1e9)
    port.credit(99.0)
    assert port.threshold == 100.0
    port.credit(-1000.0)
    assert port.threshold == 0.0


@given(st.lists(st.tuples(st.floats(-1e3, 1e3), st.floats(-10, 10)), min_size=1, max_size=200))
@settings(max_examples=100)
def test_enabled_pc_keeps_the_observer_above_the_budget(steps: list[tuple[float, float]]) -> None:
    port = PassivityPort(initial_energy=2.0, dt=DT, enabled=True, damping_max=1e12)
    for effort, flow in steps:
        out = port.update(effort, flow)
        if flow * flow > 1e-12:
            assert out.observed_energy >= -2.0 - 1e-9


def test_compliance_torque_is_the_mapped_spring_damper(q_m0: np.ndarray) -> None:
    gains = ComplianceGains(K_p=np.full(6, 100.0), K_d=np.full(6, 10.0), gravity_compensation=True)
    rng = np.random.default_rng(3)
    J, T = rng.normal(size=(6, 6)), rng.normal(size=(6, 6))
    x, xd, x_des, g_m = rng.normal(size=6), rng.normal(size=6), rng.normal(size=6), rng.normal(size=6)
    cmd = ComplianceController(gains).update(x, xd, x_des, J, T, g_m)
    wrench = 100.0 * pose_error(x_des, x) - 10.0 * xd
    assert np.allclose(cmd.tau_spring_damper, J.T @ T.T @ wrench)
    assert np.allclose(cmd.tau_m, cmd.tau_spring_damper + g_m)


def test_task2_initial_spring_energy_is_the_papers() -> None:
    gains = ComplianceGains.from_params(ParamSet())
    cmd = ComplianceController(gains).update(
        np.array((0.3, 0, -0.75, 0, 0, 0)), np.zeros(6), np.array((0.6, 0.3, -1.0, 0, 0, 0)), np.eye(6), np.eye(6), np.zeros(6)
    )
    assert cmd.spring_energy == pytest.approx(12.125)


def _hover_state(mass: float = 51.4) -> UavState:
    return UavState(
        r_f=np.zeros(3), R_f=np.eye(3), phi_f=np.zeros(3), v_f=np.zeros(3), w_f=np.zeros(3),
        mass=mass, com_f=np.array((0.0, 0.0, -0.13)), g_tz=mass * 9.81, g_r=np.array((0.1, -0.2, 0.0)),
    )


def test_uav_controller_at_equilibrium_only_compensates_gravity() -> None:
    ctrl = UavController(UavGains.from_params(ParamSet()))
    state = _hover_state()
    ctrl.reset(state)
    cmd = ctrl.update(state, UavSetpoint(np.zeros(3)), DT)
    assert cmd.f_th == pytest.approx(state.g_tz)
    assert np.allclose(cmd.tau_uav, state.g_r)
    assert np.allclose(ctrl.w_ref, 0.0)


def test_position_error_tilts_the_reference_towards_the_target() -> None:
    # A UAV behind its set-point in +x must pitch nose-down (positive beta in FLU) to move forward.
    ctrl = UavController(UavGains.from_params(ParamSet()))
    state = _hover_state()
    ctrl.reset(state)
    for _ in range(50):
        ctrl.update(state, UavSetpoint(np.array((1.0, 0.0, 0.0))), DT)
    assert ctrl.w_ref[1] > 0.0
    cmd = ctrl.update(state, UavSetpoint(np.array((0.0, 0.0, 1.0))), DT)
    assert cmd.f_th > state.g_tz  # below the set-point: more thrust


def test_integral_is_bounded_and_only_near_the_set_point() -> None:
    params = ParamSet({"UAV_INT_MAX": 0.5})
    ctrl = UavController(UavGains.from_params(params))
    state = _hover_state()
    ctrl.reset(state)
    for _ in range(2000):
        ctrl.update(state, UavSetpoint(np.array((0.0, 0.0, 0.5))), DT)
    assert np.all(np.abs(ctrl.position_integral) <= 0.5)
    far = UavController(UavGains.from_params(params))
    far.reset(state)
    far.update(state, UavSetpoint(np.array((0.0, 0.0, 5.0))), DT)
    assert np.allclose(far.position_integral, 0.0)


def test_wall_is_unilateral_and_never_pulls() -> None:
    wall = Wall(x_wall=0.4, stiffness=1000.0, damping=50.0)
    assert np.allclose(wall.force(np.array((0.39, 0, 0)), np.zeros(3)), 0.0)
    assert wall.force(np.array((0.41, 0, 0)), np.zeros(3))[0] == pytest.approx(-10.0)
    assert wall.force(np.array((0.401, 0, 0)), np.array((-10.0, 0, 0)))[0] == 0.0


def test_springs_pull_back_to_the_anchor() -> None:
    springs = Springs(anchor=np.array((1.0, 2.0, 3.0)), stiffness=1000.0)
    assert np.allclose(springs.force(np.array((1.1, 2.0, 2.9)), np.zeros(3)), (-100.0, 0.0, 100.0))
    assert np.allclose(FreeSpace().force(np.ones(3), np.ones(3)), 0.0)


def test_unknown_environment_is_refused() -> None:
    with pytest.raises(ScenarioError, match="unknown environment"):
        make_environment("lava", ParamSet(), np.zeros(3))


def _reference_update(g: UavGains, s: UavState, sp: UavSetpoint, w_ref: np.ndarray, integral: np.ndarray):
    """Eqs. (15)-(19) written with matrices, to check the float implementation against."""
    from uavm_sitl.contracts.rotations import rate_map, rate_map_derivative, rate_map_inverse, skew, wrap_angle

    e = s.r_f - sp.position
    v_tilde = s.v_f + s.R_f.T @ np.clip(g.D_rp * e, -g.velocity_max, g.velocity_max) + s.R_f.T @ (g.D_ri * integral)
    phi_err = s.phi_f.copy()
    phi_err[2] = wrap_angle(phi_err[2] - sp.yaw)
    Q = rate_map(s.phi_f)
    w_tilde = s.w_f + Q @ (g.D_phi * phi_err)
    f_th = -g.D_z * v_tilde[2] + s.g_tz
    tau = -g.D_w * (s.w_f - w_ref) + s.g_r
    M_tr = -s.mass * skew(s.com_f)
    phi_rate = rate_map_inverse(s.phi_f) @ s.w_f
    d_term = rate_map_derivative(s.phi_f, phi_rate) @ (g.D_phi * phi_err) + Q @ (g.D_phi * phi_rate)
    w_ref_dot = -g.D * (g.D_w * w_tilde - M_tr.T @ v_tilde) + g.dq_sign * d_term
    return f_th, tau, v_tilde, w_tilde, w_ref + w_ref_dot * DT


@given(st.integers(0, 2**32 - 1))
@settings(max_examples=100, deadline=None)
def test_uav_controller_matches_the_matrix_form_of_the_paper(seed: int) -> None:
    from uavm_sitl.contracts.rotations import matrix_from_rpy

    rng = np.random.default_rng(seed)
    phi = rng.uniform(-0.6, 0.6, 3)
    state = UavState(
        r_f=rng.normal(size=3) * 3, R_f=matrix_from_rpy(phi), phi_f=phi, v_f=rng.normal(size=3), w_f=rng.normal(size=3),
        mass=51.4, com_f=rng.normal(size=3) * 0.1, g_tz=500.0, g_r=rng.normal(size=3),
    )
    setpoint = UavSetpoint(rng.normal(size=3) * 3, float(rng.uniform(-3, 3)))
    gains = UavGains.from_params(ParamSet())
    ctrl = UavController(gains)
    ctrl.reset(state)
    ctrl.w_ref = rng.normal(size=3)
    ctrl.position_integral = rng.normal(size=3)
    expected = _reference_update(gains, state, setpoint, ctrl.w_ref.copy(), ctrl.position_integral.copy())
    cmd = ctrl.update(state, setpoint, DT)
    assert cmd.f_th == pytest.approx(expected[0], rel=1e-12, abs=1e-9)
    for got, want in zip((cmd.tau_uav, cmd.v_tilde, cmd.w_tilde, ctrl.w_ref), expected[1:], strict=False):
        assert np.allclose(got, want, rtol=1e-12, atol=1e-9)
