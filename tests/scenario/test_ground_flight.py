"""A whole flight from the ground, in process: parked, arm, take off, unfold, fold, land, disarm.

The autopilot here is the test's own few lines, with the registry's PX4 numbers: a
take-off ramp at MPC_TKO_SPEED to MIS_TAKEOFF_ALT, the arm unfolded (x_e ramped from
X_E_STOWED to X_E_INITIAL) once clear of the ground and folded again before the
descent, a descent at MPC_LAND_SPEED until the land detector reports landed, and the
disarm COM_DISARM_LAND later. About 18 s of simulation.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pytest

from firmware_sim.core.arm_poses import X_E_INITIAL, X_E_STOWED
from firmware_sim.core.control.compliance import pose_error
from firmware_sim.core.control.uav import UavSetpoint
from firmware_sim.core.land_detector import LandDetector, LandDetectorParams, LandState
from firmware_sim.core.model import UavmModel, load_model
from firmware_sim.core.vehicle import Vehicle, VehicleSetpoint
from uavm_sitl.contracts.params import ParamSet

ARM_AT = 0.5  # s, parked before
UNFOLD_ABOVE = 1.5  # m, {f} high enough for the unfolded arm (0.81 m below {f})
FOLD_AT = 7.0  # s
FOLD_TIME = 2.0  # s, each ramp of x_e
DESCEND_AT = FOLD_AT + FOLD_TIME


@dataclass
class Flight:
    t: np.ndarray
    z: np.ndarray  # m, {f} in {g}
    xy: np.ndarray  # m
    vz: np.ndarray  # m/s, {g}
    f_th: np.ndarray
    gear: np.ndarray  # N
    contact: np.ndarray
    clearance: np.ndarray  # m, the arm above the ground
    x_e_error: np.ndarray  # m, |x_e - X_E_INITIAL| (position)
    q_m: np.ndarray
    state: np.ndarray
    rest: np.ndarray  # m, the start pose
    took_off_at: float | None
    landed_at: float | None
    disarmed_at: float | None
    vehicle: Vehicle
    uavm: UavmModel


def _ramp(start: np.ndarray, end: np.ndarray, since: float, t: float) -> np.ndarray:
    s = min(max((t - since) / FOLD_TIME, 0.0), 1.0)
    return start + s * pose_error(end, start)


def _fly() -> Flight:
    uavm, params = load_model(), ParamSet()
    vehicle = Vehicle(uavm, params, ground=True, start="ground")
    detector = LandDetector(LandDetectorParams.from_params(params), LandState.LANDED)
    weight = uavm.total_mass * params["SIM_GRAVITY"]
    rest = vehicle.q[:3].copy()
    dt = vehicle.dt
    z_sp, armed = rest[2], False
    unfold_at = landed_at = disarmed_at = None
    rows, q_m, states = [], [], []
    while disarmed_at is None or vehicle.time < disarmed_at + 1.0:
        t = vehicle.time
        assert t < 30.0, "the flight did not end"
        if t >= ARM_AT and landed_at is None:
            armed = True
        if t < DESCEND_AT:
            z_sp = min(params["MIS_TAKEOFF_ALT"], z_sp + params["MPC_TKO_SPEED"] * dt) if armed else z_sp
        elif landed_at is None:
            z_sp -= params["MPC_LAND_SPEED"] * dt
        if unfold_at is None and vehicle.q[2] >= UNFOLD_ABOVE:
            unfold_at = t
        x_e = X_E_STOWED if unfold_at is None else _ramp(X_E_STOWED, X_E_INITIAL, unfold_at, t)
        if t >= FOLD_AT:
            x_e = _ramp(X_E_INITIAL, X_E_STOWED, FOLD_AT, t)
        if landed_at is not None and t >= landed_at + params["COM_DISARM_LAND"] and armed:
            armed, disarmed_at = False, t
        record = vehicle.step(VehicleSetpoint(UavSetpoint(np.array((rest[0], rest[1], z_sp))), x_e, armed))
        state = detector.update_from_record(record, weight)
        if detector.just_landed and t > DESCEND_AT:
            landed_at = t
        s = record.sensed
        rows.append((t, s.r_f[2], *s.r_f[:2], s.R_f.dot(s.v_f)[2], record.f_th, record.gear_force,
                     record.gear_contact, record.arm_clearance, np.linalg.norm(s.x_e[:3] - X_E_INITIAL[:3])))
        q_m.append(s.q_m.copy())
        states.append(int(state))
    a = np.array(rows)
    return Flight(a[:, 0], a[:, 1], a[:, 2:4], a[:, 4], a[:, 5], a[:, 6], a[:, 7] > 0.5, a[:, 8], a[:, 9],
                  np.array(q_m), np.array(states), rest, detector.took_off_at, landed_at, disarmed_at, vehicle, uavm)


@pytest.fixture(scope="module")
def flight() -> Flight:
    return _fly()


def _touchdown(f: Flight) -> int:
    """Index of the first step with the gear on the ground after the descent began."""
    return int(np.argmax(f.contact & (f.t > DESCEND_AT)))


def test_parked_vehicle_stays_put_and_landed(flight: Flight) -> None:
    parked = flight.t < ARM_AT
    assert np.all(flight.contact[parked]) and np.all(flight.state[parked] == LandState.LANDED)
    assert np.abs(flight.z[parked] - flight.rest[2]).max() < 1e-6


def test_takes_off_and_the_detector_reports_in_air(flight: Flight) -> None:
    assert flight.took_off_at is not None and ARM_AT < flight.took_off_at < ARM_AT + 0.5
    airborne = (flight.t > flight.took_off_at) & (flight.t < DESCEND_AT)
    assert np.all(flight.state[airborne] == LandState.IN_AIR) and not np.any(flight.contact[airborne])
    reached = flight.t[np.argmax(flight.z > 2.45)]
    assert reached - ARM_AT < 6.5  # measured 5.3 s: the 1 m/s ramp (1.9 s) and the controller's lag
    assert np.abs(flight.z[(flight.t > reached) & (flight.t < DESCEND_AT)] - 2.5).max() < 0.2  # measured 0.16


def test_the_arm_unfolds_in_the_air_and_folds_before_landing(flight: Flight) -> None:
    assert flight.x_e_error[np.argmin(np.abs(flight.t - FOLD_AT))] < 0.02  # reached the mission pose
    uavm = flight.uavm
    assert np.all(flight.q_m > uavm.arm_lower) and np.all(flight.q_m < uavm.arm_upper)
    stowed = flight.vehicle.sense().x_e
    assert np.abs(pose_error(X_E_STOWED, stowed)).max() < 0.01  # stowed again at the end


def test_the_arm_clears_the_ground_throughout(flight: Flight) -> None:
    assert flight.clearance.min() > 0.1  # m; measured 0.13 m, on the touchdown


def test_touchdown_is_soft_and_does_not_bounce(flight: Flight) -> None:
    i = _touchdown(flight)
    assert -0.7 < flight.vz[i] < -0.3  # m/s: the descent speed, with the controller's lag
    weight = flight.uavm.total_mass * 9.81
    assert flight.gear[i:].max() < 4.0 * weight  # measured 3.1 m g
    assert np.all(flight.contact[i:])  # never out of contact again, landed or not


def test_landing_is_detected_within_two_seconds(flight: Flight) -> None:
    assert flight.landed_at is not None
    delay = flight.landed_at - flight.t[_touchdown(flight)]
    assert 0.8 < delay < 2.0  # measured 1.0 s (LNDMC_TRIG_TIME)
    assert np.all(flight.state[flight.t >= flight.landed_at] == LandState.LANDED)


def test_disarmed_it_rests_near_where_it_started(flight: Flight) -> None:
    assert flight.disarmed_at is not None
    after = flight.t >= flight.disarmed_at
    assert np.all(flight.f_th[after] == 0.0)
    assert flight.z[-1] == pytest.approx(flight.rest[2], abs=1e-3)
    assert np.linalg.norm(flight.xy[-1] - flight.rest[:2]) < 0.15  # where it landed: 7 cm off, the UAV's xy error
    assert np.linalg.norm(flight.xy[-1] - flight.xy[_touchdown(flight)]) < 5e-3  # no slide on the ground (1 mm)
    assert np.all(flight.vehicle.uav_controller.position_integral == 0.0)
