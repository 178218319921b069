"""The ground, the landing gear, the stowed arm and the motors gate (firmware_sim/core/ground.py, vehicle.py)."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pinocchio as pin
import pytest

from firmware_sim.core.arm_poses import STOWED_ARM_Q, X_E_INITIAL, X_E_STOWED
from firmware_sim.core.control.compliance import pose_error
from firmware_sim.core.control.uav import UavSetpoint
from firmware_sim.core.dynamics import DragCoefficients, Dynamics
from firmware_sim.core.ground import GearParams, Ground, rest_pose
from firmware_sim.core.model import (
    ARM_LINK_RADIUS,
    ARM_OUTLINE_FRAMES,
    UavmModel,
    arm_lowest_point,
    configuration,
    solve_arm_ik,
    uav_pose,
)
from firmware_sim.core.vehicle import Vehicle, VehicleSetpoint
from uavm_sitl.contracts.errors import ScenarioError
from uavm_sitl.contracts.params import ParamSet
from uavm_sitl.contracts.rotations import matrix_from_rpy

PARAMS = ParamSet()
GEAR = GearParams.from_params(PARAMS)
WEIGHT = 51.425 * 9.81
SIGMA_MIN = 0.15  # smallest singular value of J_eq allowed at and on the way to the stowed pose
LIMIT_MARGIN = math.radians(10.0)


def _sigma_min(uavm: UavmModel, q_m: np.ndarray) -> float:
    q = configuration(np.zeros(3), np.zeros(3), q_m)
    jac = pin.computeFrameJacobian(uavm.model, uavm.create_data(), q, uavm.ee_frame_id, pin.LOCAL)[:, 6:]
    return float(np.linalg.svd(jac, compute_uv=False)[-1])


def _energy(vehicle: Vehicle) -> float:
    """J: kinetic + gravitational + the contact springs' energy."""
    dyn = vehicle.dynamics
    com = pin.centerOfMass(dyn.model, dyn.data, vehicle.q)
    r_f, R_f = uav_pose(vehicle.q)
    assert vehicle.ground is not None
    gravity = vehicle.uavm.total_mass * PARAMS["SIM_GRAVITY"] * float(com[2])
    return dyn.kinetic_energy(vehicle.q, vehicle.v) + gravity + vehicle.ground.energy(r_f, R_f)


def _parked(vehicle: Vehicle) -> VehicleSetpoint:
    return VehicleSetpoint(UavSetpoint(vehicle.q[:3].copy()), X_E_STOWED, armed=False)


# --- the contact law -------------------------------------------------------------------
def test_gear_is_four_skid_ends_below_the_fuselage() -> None:
    assert sorted(GEAR.points) == sorted((x, y, -0.65) for x in (0.3, -0.3) for y in (0.32, -0.32))
    with pytest.raises(ValueError):
        GearParams(points=(), stiffness=1.0, damping=0.0, friction=0.0, tangential_stiffness=0.0, tangential_damping=0.0)
    with pytest.raises(ValueError):
        GearParams(((0.0, 0.0, -1.0),), stiffness=-1.0, damping=0.0, friction=0.0, tangential_stiffness=0, tangential_damping=0)


def _level(z: float) -> tuple[np.ndarray, np.ndarray]:
    return np.array((0.0, 0.0, z)), np.eye(3)


def test_no_force_above_the_ground_and_the_normal_force_never_pulls() -> None:
    ground = Ground(GEAR)
    r_f, R_f = _level(0.66)
    assert not ground.contact(r_f, R_f, np.zeros(3), np.zeros(3)).in_contact
    r_f, R_f = _level(0.649)  # 1 mm deep, leaving at 1 m/s: the damper would pull, the contact does not
    out = ground.contact(r_f, R_f, np.array((0.0, 0.0, 1.0)), np.zeros(3))
    assert out.points_in_contact == 4 and out.normal_force == 0.0 and np.all(out.wrench == 0.0)
    out = ground.contact(r_f, R_f, np.array((0.0, 0.0, -0.1)), np.zeros(3))  # arriving: spring + damper
    assert out.normal_force == pytest.approx(4 * (GEAR.stiffness * 0.001 + GEAR.damping * 0.1))


def test_wrench_is_the_sum_of_the_point_forces_about_f() -> None:
    rng = np.random.default_rng(5)
    R_f = matrix_from_rpy(np.array((0.05, -0.08, 0.7)))
    r_f = np.array((1.0, -2.0, 0.62))
    v_f, w_f = rng.normal(0, 0.1, 3), rng.normal(0, 0.2, 3)
    out = Ground(GEAR).contact(r_f, R_f, v_f, w_f)
    force, torque = np.zeros(3), np.zeros(3)
    for p in np.array(GEAR.points):
        world = r_f + R_f @ p
        if world[2] >= 0.0:
            continue
        velocity = R_f @ (v_f + np.cross(w_f, p))
        f_n = max(GEAR.stiffness * -world[2] - GEAR.damping * velocity[2], 0.0)
        f_t = -GEAR.tangential_damping * velocity[:2]  # the anchor is where the point is: no stretch yet
        if np.linalg.norm(f_t) > GEAR.friction * f_n:
            f_t *= GEAR.friction * f_n / np.linalg.norm(f_t)
        body = R_f.T @ np.array((*f_t, f_n))
        force, torque = force + body, torque + np.cross(p, body)
    assert out.points_in_contact >= 2
    assert np.allclose(out.wrench, np.concatenate((force, torque)), rtol=1e-12, atol=1e-9)


def test_friction_sticks_then_slips_at_the_coulomb_bound() -> None:
    ground = Ground(GEAR)
    z = 0.65 - WEIGHT / (4 * GEAR.stiffness)  # resting depth
    still = np.zeros(3)
    r_f = np.array((0.0, 0.0, z))
    ground.contact(r_f, np.eye(3), still, still)  # touch down: anchors set here
    pushed = ground.contact(r_f + (1e-3, 0.0, 0.0), np.eye(3), still, still)  # 1 mm sideways: the stick spring
    assert pushed.wrench[0] == pytest.approx(-4 * GEAR.tangential_stiffness * 1e-3)
    assert pushed.slipping == 0
    far = ground.contact(r_f + (0.1, 0.0, 0.0), np.eye(3), still, still)  # 10 cm: slips at mu N
    assert far.slipping == 4
    assert -far.wrench[0] == pytest.approx(GEAR.friction * far.normal_force)
    back = ground.contact(r_f + (0.1, 0.0, 0.0), np.eye(3), still, still)  # the anchor moved with it
    assert back.slipping == 0 and -back.wrench[0] == pytest.approx(GEAR.friction * back.normal_force)


def test_rest_pose_carries_the_weight_without_tilting_moment() -> None:
    com = np.array((0.04, 0.03, -0.07))
    z, roll, pitch = rest_pose(GEAR, WEIGHT, com)
    R = matrix_from_rpy(np.array((roll, pitch, 0.0)))
    depths = -np.array([z + (R @ p)[2] for p in np.array(GEAR.points)])
    forces = GEAR.stiffness * depths
    assert forces.sum() == pytest.approx(WEIGHT, rel=1e-9)
    lever = np.array([(R @ p)[:2] - (R @ com)[:2] for p in np.array(GEAR.points)])
    assert np.allclose(forces @ lever, 0.0, atol=1e-6)
    assert 3e-3 < depths.mean() < 6e-3 and abs(roll) < 5e-3 and abs(pitch) < 5e-3
    with pytest.raises(ValueError, match="centre of mass"):
        rest_pose(GEAR, WEIGHT, np.array((0.5, 0.0, -0.1)))  # beyond the skid ends: it would tip over


def _contact_step_spectral_radius(M_inv: np.ndarray, gear: GearParams, dt: float) -> float:
    """Spectral radius of one semi-implicit Euler step of the contact linearised at rest."""
    K, C = np.zeros((12, 12)), np.zeros((12, 12))
    for p in np.array(gear.points):
        J = np.zeros((3, 12))  # velocity of the point in {f}: v + w x p
        J[:, :3] = np.eye(3)
        J[:, 3:6] = np.array(((0.0, p[2], -p[1]), (-p[2], 0.0, p[0]), (p[1], -p[0], 0.0)))
        K += J.T @ np.diag((gear.tangential_stiffness, gear.tangential_stiffness, gear.stiffness)) @ J
        C += J.T @ np.diag((gear.tangential_damping, gear.tangential_damping, gear.damping)) @ J
    n = 12
    velocity = np.hstack((-dt * M_inv @ K, np.eye(n) - dt * M_inv @ C))  # v+ = v + dT a
    position = np.hstack((np.eye(n), np.zeros((n, n)))) + dt * velocity  # x+ = x + dT v+
    return float(np.abs(np.linalg.eigvals(np.vstack((position, velocity)))).max())


def test_the_registry_bounds_keep_the_contact_stable_at_1_ms(uavm: UavmModel) -> None:
    vehicle = Vehicle(uavm, PARAMS, ground=True, start="ground")
    dyn = vehicle.dynamics
    M = pin.crba(dyn.model, dyn.data, vehicle.q)
    M_inv = np.linalg.inv(np.triu(M) + np.triu(M, 1).T)
    names = ("GEAR_X", "GEAR_Y", "GEAR_H", "GND_K_N", "GND_D_N", "GND_K_T", "GND_D_T")
    specs = [PARAMS.spec(name) for name in names]
    worst = 0.0
    for corner in itertools.product(*[(spec.min, spec.max) for spec in specs]):
        gear = GearParams.from_params(ParamSet(dict(zip(names, corner, strict=True))))
        worst = max(worst, _contact_step_spectral_radius(M_inv, gear, 1e-3))
    assert worst <= 1.0 + 1e-9
    # and the check can fail: a step of 5 ms is unstable with the defaults
    assert _contact_step_spectral_radius(M_inv, GEAR, 5e-3) > 1.5
    with pytest.raises(ScenarioError, match="SIM_DT"):
        Vehicle(uavm, ParamSet({"SIM_DT": 0.002}), ground=True, start="ground")


# --- the fuselage wrench in the dynamics ------------------------------------------------
def test_fuselage_wrench_is_a_body_wrench_on_f(uavm: UavmModel, q_m0: np.ndarray) -> None:
    dyn = Dynamics(uavm, DragCoefficients(0.0, 0.0, 0.0), gravity=9.81)
    q = configuration(np.zeros(3), np.array((0.3, -0.2, 0.5)), q_m0)
    v, tau, ee = np.zeros(12), np.zeros(12), np.zeros(6)
    a_none = dyn.acceleration(q, v, tau, ee)
    _, R_f = uav_pose(q)
    weight_up = R_f.T @ np.array((0.0, 0.0, uavm.total_mass * 9.81))  # the weight, up, in {f}
    a = dyn.acceleration(q, v, tau, ee, np.concatenate((weight_up, np.zeros(3))))
    pin.centerOfMass(dyn.model, dyn.data, q, v, a)
    assert np.allclose(dyn.data.acom[0], 0.0, atol=1e-9)  # it carries the whole vehicle's weight
    # a zero wrench, and None after a wrench, give exactly the free acceleration
    assert np.array_equal(dyn.acceleration(q, v, tau, ee, np.zeros(6)), a_none)
    assert np.array_equal(dyn.acceleration(q, v, tau, ee), a_none)


# --- the stowed arm ----------------------------------------------------------------------
def test_stowed_pose_is_inside_the_limits_and_regular(uavm: UavmModel) -> None:
    q_m = solve_arm_ik(uavm, X_E_STOWED, seed=STOWED_ARM_Q)
    assert np.allclose(q_m, STOWED_ARM_Q, atol=math.radians(0.1))
    assert np.all(q_m > uavm.arm_lower + LIMIT_MARGIN) and np.all(q_m < uavm.arm_upper - LIMIT_MARGIN)
    assert _sigma_min(uavm, q_m) > SIGMA_MIN


def test_unfolding_along_a_straight_line_stays_regular_and_ends_at_the_mission_pose(uavm: UavmModel) -> None:
    # The autopilot ramps x_e from X_E_STOWED to X_E_INITIAL after takeoff (and back before landing).
    q_m = solve_arm_ik(uavm, X_E_STOWED, seed=STOWED_ARM_Q)
    step = pose_error(X_E_INITIAL, X_E_STOWED)
    worst = math.inf
    for s in np.linspace(0.0, 1.0, 41)[1:]:
        q_m = solve_arm_ik(uavm, X_E_STOWED + s * step, seed=q_m)
        assert np.all(q_m > uavm.arm_lower + LIMIT_MARGIN) and np.all(q_m < uavm.arm_upper - LIMIT_MARGIN)
        worst = min(worst, _sigma_min(uavm, q_m))
    assert worst > SIGMA_MIN
    assert np.allclose(q_m, solve_arm_ik(uavm, X_E_INITIAL), atol=1e-6)  # the scenarios' IK branch


def test_stowed_arm_clears_the_ground_with_the_vehicle_resting(uavm: UavmModel) -> None:
    vehicle = Vehicle(uavm, PARAMS, ground=True, start="ground")
    data = uavm.create_data()
    pin.framesForwardKinematics(uavm.model, data, vehicle.q)
    arm_frames = [f for f in range(uavm.model.nframes) if uavm.model.frames[f].parentJoint >= 2]
    arm_frames.append(uavm.model.getFrameId("mount"))
    lowest = min(data.oMf[f].translation[2] for f in arm_frames) - ARM_LINK_RADIUS
    assert lowest > 0.15  # every arm frame, with the links' radius, 15 cm above the ground
    assert arm_lowest_point(uavm, data, vehicle.q) == pytest.approx(lowest)  # the outline finds the lowest
    record = vehicle.step(_parked(vehicle))
    assert record.arm_clearance == pytest.approx(lowest, abs=1e-6)
    # and the outline is what bounds the arm: the mission pose of the paper reaches far lower
    assert set(ARM_OUTLINE_FRAMES) <= {uavm.model.frames[f].name for f in arm_frames}


# --- the vehicle on the ground -------------------------------------------------------------
def test_resting_vehicle_stays_put_for_5_s(uavm: UavmModel) -> None:
    vehicle = Vehicle(uavm, PARAMS, ground=True, start="ground")
    start, e0 = vehicle.q.copy(), _energy(vehicle)
    setpoint = _parked(vehicle)
    depth, energy = [], []
    for _ in range(5000):
        record = vehicle.step(setpoint)
        depth.append(-min(vehicle.ground.heights(*uav_pose(vehicle.q))))  # type: ignore[union-attr]
        energy.append(_energy(vehicle))
        assert record.gear_contact and record.f_th == 0.0
    assert min(depth) > 3e-3 and max(depth) < 6e-3  # static penetration m g / (4 k_n) = 4.2 mm
    assert np.abs(vehicle.q[:3] - start[:3]).max() < 1e-6  # no drift, no slide
    assert np.abs(vehicle.q[3:7] - start[3:7]).max() < 1e-6
    assert max(energy) - e0 < 1e-6  # the energy never grows
    assert record.gear_force == pytest.approx(uavm.total_mass * 9.81, rel=1e-6)


def test_drop_from_30_cm_settles_on_the_gear(uavm: UavmModel) -> None:
    resting = Vehicle(uavm, PARAMS, ground=True, start="ground")
    vehicle = Vehicle(uavm, PARAMS, ground=True, position=resting.q[:3] + (0.0, 0.0, 0.3), x_e=X_E_STOWED)
    e0 = _energy(vehicle)
    setpoint = _parked(vehicle)
    balance, peak = [], 0.0
    for _ in range(3000):
        record = vehicle.step(setpoint)
        peak = max(peak, record.gear_force)
        balance.append(_energy(vehicle) - e0 - record.ports.port_energy_m)  # minus the arm drive's work
    assert np.abs(vehicle.v).max() < 0.01  # settled after 3 s
    assert vehicle.q[2] == pytest.approx(resting.q[2], abs=5e-4)  # on the gear at the resting height
    assert np.abs(uav_pose(vehicle.q)[1][2] - uav_pose(resting.q)[1][2]).max() < 5e-4  # tilted as at rest
    assert max(balance) < 0.01  # energy leaves (damping, friction), it is never made
    assert balance[-1] < -0.9 * uavm.total_mass * 9.81 * 0.3
    assert 2 * uavm.total_mass * 9.81 < peak < 10 * uavm.total_mass * 9.81


def test_disarmed_rotor_is_off_and_the_ports_hold(uavm: UavmModel) -> None:
    vehicle = Vehicle(uavm, PARAMS, ground=True, start="ground")
    z_below = vehicle.q[:3] - (0.0, 0.0, 1.0)  # a set-point that would push down hard if armed
    setpoint = VehicleSetpoint(UavSetpoint(z_below), X_E_STOWED, armed=False)
    for _ in range(500):
        record = vehicle.step(setpoint)
        assert record.f_th == 0.0 and np.all(record.tau_uav == 0.0) and not record.armed
        assert record.E_obs_z == 0.0 and record.E_obs_w == 0.0 and record.D_z_pc == 0.0
    assert np.all(vehicle.uav_controller.position_integral == 0.0)
    assert record.ports.port_energy_th == 0.0 and record.ports.port_energy_uav == 0.0
    assert record.uav.f_th < 0.9 * uavm.total_mass * 9.81  # the controller would have pushed down


def test_armed_on_the_ground_the_integrators_hold(uavm: UavmModel) -> None:
    params = ParamSet({"UAV_INT_RADIUS": 5.0})
    vehicle = Vehicle(uavm, params, ground=True, start="ground")
    below = vehicle.q[:3] - (0.0, 0.0, 2.0)  # inside UAV_INT_RADIUS: the integral would accumulate
    vehicle.step(VehicleSetpoint(UavSetpoint(below), X_E_STOWED, armed=False))
    w_ref = vehicle.uav_controller.w_ref.copy()
    for _ in range(2000):
        record = vehicle.step(VehicleSetpoint(UavSetpoint(below), X_E_STOWED))
        assert record.gear_contact and record.armed
    assert np.linalg.norm(record.sensed.r_f - below) < params["UAV_INT_RADIUS"]
    assert np.all(vehicle.uav_controller.position_integral == 0.0)
    assert np.array_equal(vehicle.uav_controller.w_ref, w_ref)
    assert 0.0 < record.f_th < 0.9 * uavm.total_mass * 9.81  # the gear carries what the thrust does not


def test_a_disarmed_fall_leaves_the_controller_reset_for_a_bumpless_arming(uavm: UavmModel) -> None:
    vehicle = Vehicle(uavm, PARAMS, ground=True)
    assert vehicle.q[2] == PARAMS["SIM_HOVER_ALT"]  # the hover start over the ground
    hold = UavSetpoint(vehicle.q[:3].copy())
    for _ in range(300):  # 0.3 s of free fall, 0.44 m: inside UAV_INT_RADIUS, the integral would grow
        record = vehicle.step(VehicleSetpoint(hold, X_E_INITIAL, armed=False))
    assert 0.3 < hold.position[2] - record.sensed.r_f[2] < PARAMS["UAV_INT_RADIUS"]
    assert np.all(vehicle.uav_controller.position_integral == 0.0)
    assert np.array_equal(vehicle.uav_controller.w_ref, record.sensed.w_f)  # w_f^ref = w_f
    armed = vehicle.step(VehicleSetpoint(hold, X_E_INITIAL))
    assert armed.armed and armed.f_th > record.sensed.gravity[2]  # it brakes the fall at once
    assert np.any(vehicle.uav_controller.position_integral != 0.0)  # and integrates again


# --- construction ------------------------------------------------------------------------------
def test_without_a_ground_nothing_touches_the_vehicle(uavm: UavmModel) -> None:
    vehicle = Vehicle(uavm, PARAMS, position=np.array((0.0, 0.0, -5.0)))  # below z = 0: no ground there
    assert vehicle.ground is None
    record = vehicle.step(VehicleSetpoint(UavSetpoint(np.array((0.0, 0.0, -5.0))), X_E_INITIAL))
    assert not record.gear_contact and record.gear_force == 0.0 and record.arm_clearance == math.inf
    assert np.all(record.ground_wrench == 0.0) and record.armed


@pytest.mark.parametrize(
    "kwargs, message",
    [
        ({"start": "sideways"}, "unknown start"),
        ({"start": "ground"}, "needs the ground"),
        ({"ground": True, "start": "ground", "position": np.array((0.0, 0.0, 1.0))}, "z = 0"),
        ({"ground": True, "start": "ground", "rpy": np.array((0.1, 0.0, 0.0))}, "yaw only"),
        ({"ground": True, "start": "ground", "x_e": X_E_INITIAL}, "stows the arm"),
        ({"ground": True, "position": np.array((0.0, 0.0, 0.7))}, "arm below the ground"),
    ],
)
def test_inconsistent_starts_are_refused(uavm: UavmModel, kwargs: dict[str, object], message: str) -> None:
    with pytest.raises(ScenarioError, match=message):
        Vehicle(uavm, PARAMS, **kwargs)  # type: ignore[arg-type]


def test_ground_start_takes_position_and_yaw(uavm: UavmModel) -> None:
    vehicle = Vehicle(uavm, PARAMS, ground=True, start="ground", position=np.array((2.0, -1.0, 0.0)),
                      rpy=np.array((0.0, 0.0, 1.2)))
    r_f, R_f = uav_pose(vehicle.q)
    assert r_f[:2] == pytest.approx((2.0, -1.0)) and math.atan2(R_f[1, 0], R_f[0, 0]) == pytest.approx(1.2, abs=1e-3)
    heights = vehicle.ground.heights(r_f, R_f)  # type: ignore[union-attr]
    assert all(-6e-3 < h < -3e-3 for h in heights)  # resting on all four skid ends
