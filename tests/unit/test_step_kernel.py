"""The compiled steps (firmware_sim.core.step_kernel: ideal and sensed) are the laws called one by one, fused.

``Vehicle.fused = False`` runs the same step composed: each law (kinematics, UAV controller,
compliance, PO/PC, actuators, port energies, environment) called from Python. Both must fly the
same trajectory to rounding, with the same records.
"""

from __future__ import annotations

import numpy as np
import pytest
from numba.core.registry import CPUDispatcher

from firmware_sim.core import step_kernel
from firmware_sim.core.control.uav import UavSetpoint
from firmware_sim.core.kinematics import smallest_singular_value
from firmware_sim.core.model import UavmModel, load_model
from firmware_sim.core.vehicle import StepRecord, Vehicle, VehicleSetpoint
from uavm_sitl.contracts.errors import SimulationError
from uavm_sitl.contracts.params import ParamSet

X_E_PUSH = np.array((0.6, 0.0, -0.75, 0.0, 0.0, 0.0))  # reaches past the wall at ENV_WALL_X: contact within 0.5 s


@pytest.fixture(scope="module")
def uavm() -> UavmModel:
    return load_model()


def _fields(record: StepRecord) -> np.ndarray:
    s = record.sensed
    return np.concatenate((
        s.r_f, s.phi_f, s.xi_q, s.x_e, s.xdot_e, s.com_f, s.gravity, s.J_eq.ravel(), s.T.ravel(), s.r_e, s.v_e_world,
        record.uav.tau_uav, record.uav.v_tilde, record.uav.w_tilde, record.uav.w_ref, record.tau_uav, record.tau_m,
        record.contact_force, record.eta_m, record.ground_wrench,
        (record.uav.f_th, record.f_th, record.spring_energy, record.D_z_pc, record.D_w_pc, record.E_obs_z,
         record.E_obs_w, float(record.pc_z_active), float(record.pc_w_active), record.ports.port_energy_th,
         record.ports.port_energy_uav, record.ports.port_energy_m, record.ports.port_energy_m_spring_damper,
         record.f_th_applied, record.arm_clearance, float(record.gear_contact)),
    ))  # fmt: skip


# columns of _fly's rows: the record's scalars end _fields, then q (19) and v (12)
PC_Z_ACTIVE, PC_W_ACTIVE = -31 - 16 + 7, -31 - 16 + 8
CONTACT_X = -31 - 16 - 6 - 6 - 6  # contact_force, eta_m, ground_wrench come before the scalars


def _fly(vehicle: Vehicle, setpoints: list[VehicleSetpoint]) -> np.ndarray:
    rows = []
    for setpoint in setpoints:
        record = vehicle.step(setpoint)
        rows.append(np.concatenate((_fields(record), vehicle.q, vehicle.v)))
    return np.array(rows)


def _pair(uavm: UavmModel, overrides: dict[str, float], **options: object) -> tuple[Vehicle, Vehicle]:
    fused = Vehicle(uavm, ParamSet(overrides), **options)  # type: ignore[arg-type]
    composed = Vehicle(uavm, ParamSet(overrides), **options)  # type: ignore[arg-type]
    composed.fused = False
    return fused, composed


@pytest.mark.parametrize(
    ("environment", "overrides"),
    [
        ("wall", {"PO_EZ0": 0.0, "PO_EW0": 0.0, "PO_OBS_GRAV": 1}),  # Task 1, no budget, gravity observed: both PCs act
        ("springs", {"PC_Z_EN": 0}),  # Task 2 with one PC off
        ("none", {"CTRL_PAYLOAD_M": 0.4}),  # the controllers' own model
    ],
)
def test_the_fused_step_flies_the_composed_laws(uavm: UavmModel, environment: str, overrides: dict[str, float]) -> None:
    fused, composed = _pair(uavm, overrides, environment=environment)
    push = VehicleSetpoint(UavSetpoint(np.array((0.0, 0.0, 0.3)), yaw=0.3), X_E_PUSH)
    setpoints = [push] * 600 + [VehicleSetpoint(UavSetpoint(np.zeros(3)), X_E_PUSH, armed=False)] * 20 + [push] * 80
    a, b = _fly(fused, setpoints), _fly(composed, setpoints)
    np.testing.assert_allclose(a, b, rtol=1e-10, atol=1e-10)
    assert np.any(a[:, -24] != a[0, -24])  # it moved
    if environment == "wall":
        assert np.any(a[:, PC_Z_ACTIVE] > 0.0) and np.any(a[:, PC_W_ACTIVE] > 0.0)
        assert np.any(a[:, CONTACT_X] != 0.0)


def _sensed_fields(record: StepRecord) -> np.ndarray:
    assert record.truth is not None and record.tau_uav_applied is not None and record.tau_m_applied is not None
    t = record.truth
    return np.concatenate((
        _fields(record), record.tau_uav_applied, record.tau_m_applied, t.r_f, t.v_f, t.w_f, t.qdot_m, t.r_e, t.v_e_world,
    ))  # fmt: skip


# the sensed chain through slow, delayed, saturating actuators, with no PO budget: the PCs act
ACTUATED = {"SIM_SENSED": 1, "SIM_CTRL_DELAY": 3, "SIM_ROTOR_TC": 0.05, "SIM_THRUST_MAX": 540.0,
            "SIM_THRUST_MIN": 500.0, "SIM_TORQUE_RP": 8.0, "PO_EZ0": 0.0, "PO_EW0": 0.0}  # fmt: skip


def test_the_fused_sensed_step_flies_the_composed_laws(uavm: UavmModel) -> None:
    fused, composed = _pair(uavm, ACTUATED, environment="wall")
    push = VehicleSetpoint(UavSetpoint(np.array((0.0, 0.0, 0.2)), yaw=0.3), X_E_PUSH)
    setpoints = [push] * 500 + [VehicleSetpoint(UavSetpoint(np.zeros(3)), X_E_PUSH, armed=False)] * 20 + [push] * 80
    rows, applied, acting = [], [], []
    for setpoint in setpoints:
        a, b = fused.step(setpoint), composed.step(setpoint)
        assert a.packed is None and a.estimator is not None and a.readings is not None
        rows.append((_sensed_fields(a), _sensed_fields(b)))
        if setpoint.armed:
            applied.append((a.f_th, *a.tau_uav[:2].tolist(), a.f_th_applied, *a.tau_uav_applied[:2].tolist()))
        acting.append((a.pc_z_active, a.pc_w_active, a.contact_force.item(0) != 0.0))
    np.testing.assert_allclose([f for f, _ in rows], [c for _, c in rows], rtol=1e-10, atol=1e-10)
    np.testing.assert_allclose(np.concatenate((fused.q, fused.v)), np.concatenate((composed.q, composed.v)),
                               rtol=1e-10, atol=1e-10)  # fmt: skip
    assert all(np.any(acting, axis=0))  # both PCs acted, the true tool touched the wall
    commanded, acted = np.array(applied)[:, :3], np.array(applied)[:, 3:]
    assert np.any(commanded[:, 0] > 540.0) and np.any(commanded[:, 0] < 500.0)  # beyond the limits ...
    assert np.any(np.abs(commanded[:, 1:]) > 8.0)
    assert np.all(acted[:, 0] <= 540.0) and np.all(np.abs(acted[:, 1:]) <= 8.0)  # ... within
    assert np.all(acted[:500, 0] >= 500.0)  # (re-armed, the rotor spins up through its lag)


def test_the_fused_step_on_the_ground_holds_the_integrators(uavm: UavmModel) -> None:
    fused, composed = _pair(uavm, {}, ground=True, start="ground", sample_sensors=True)
    home = fused.q[:3].copy()
    climb = VehicleSetpoint(UavSetpoint(home + (0.0, 0.0, 1.0)), fused.sense().x_e.copy())
    setpoints = [VehicleSetpoint(climb.uav, climb.x_e, armed=False)] * 50 + [climb] * 400
    a, b = _fly(fused, setpoints), _fly(composed, setpoints)
    np.testing.assert_allclose(a, b, rtol=1e-10, atol=1e-10)
    assert np.any(a[:, -24 + 2] != a[0, -24 + 2])  # it climbed


def test_a_diverging_fused_step_stops_with_simulation_error(uavm: UavmModel) -> None:
    vehicle = Vehicle(uavm, ParamSet(), environment="wall")
    setpoint = VehicleSetpoint(UavSetpoint(np.zeros(3)), X_E_PUSH)
    vehicle.step(setpoint)
    vehicle.v = vehicle.v.copy()
    vehicle.v[7] = np.inf  # as a diverged integration would leave it
    q_before = vehicle.q.copy()
    with pytest.raises(SimulationError, match="non-finite state"):
        vehicle.step(setpoint)
    assert np.array_equal(vehicle.q, q_before)  # nothing non-finite was integrated


def test_the_kernels_are_compiled(uavm: UavmModel) -> None:
    vehicle = Vehicle(uavm, ParamSet(), environment="wall")
    vehicle.step(VehicleSetpoint(UavSetpoint(np.zeros(3)), X_E_PUSH))
    assert isinstance(step_kernel.ideal_step, CPUDispatcher) and step_kernel.ideal_step.signatures


def test_smallest_singular_value_matches_lapack() -> None:
    rng = np.random.default_rng(7)
    for k in range(300):
        A = rng.normal(size=(6, 6))
        if k % 4 == 0:
            A[:, 5] = A[:, 4] + 1e-3 * rng.normal(size=6)  # close to singular
        want = np.linalg.svd(A, compute_uv=False)[-1]
        assert smallest_singular_value(A) == pytest.approx(want, rel=1e-9, abs=1e-13)
    assert smallest_singular_value(np.diag([3.0, 2.0, 1.0, 0.5, 0.25, 0.0])) == 0.0


def test_a_recorded_row_of_the_fused_step_is_the_records_row(uavm: UavmModel) -> None:
    from uavm_sitl.orchestration import simulate

    vehicle = Vehicle(uavm, ParamSet({"PO_EW0": 0.0}), environment="wall")
    setpoint = VehicleSetpoint(UavSetpoint(np.array((0.0, 0.0, 0.1))), X_E_PUSH)
    row = np.empty(len(simulate.COLUMNS))
    for _ in range(400):
        record = vehicle.step(setpoint)
        assert record.packed is not None
        simulate.fill_row(row, record, setpoint, vehicle)
        assert row.tolist() == simulate._row(record, setpoint, vehicle)
    assert row[simulate.INDEX["force_x_N"]] != 0.0
