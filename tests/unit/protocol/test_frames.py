"""ENU/FLU <-> NED/FRD at the MAVLink edge: hand-checked cases and round trips."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from uavm_sitl.contracts import rotations as sim_rotations
from uavm_sitl.contracts.protocol import frames as fr

# Explicit permutation matrices, written out independently of frames.py.
T_NED_ENU = np.array([[0, 1, 0], [1, 0, 0], [0, 0, -1]], dtype=float)
T_FLU_FRD = np.diag([1.0, -1.0, -1.0])

coord = st.floats(-1e4, 1e4, allow_nan=False)
vec3 = st.tuples(coord, coord, coord)
angle = st.floats(-math.pi, math.pi, allow_nan=False)
# keep away from the RPY singularity (pitch = +-pi/2) where roll and yaw are not unique
pitch = st.floats(-1.5, 1.5, allow_nan=False)
rpy = st.tuples(angle, pitch, angle)


def _rot(r: float, p: float, y: float) -> np.ndarray:
    return sim_rotations.matrix_from_rpy(np.array([r, p, y]))


def _rpy(m: np.ndarray) -> tuple[float, float, float]:
    return sim_rotations.rpy_angles(m.tolist())


def _angle_close(a: float, b: float, tol: float = 1e-9) -> bool:
    return abs(math.remainder(a - b, 2 * math.pi)) < tol


# --- vectors ---------------------------------------------------------------------
def test_world_vectors_hand_checked() -> None:
    assert fr.ned_from_enu((1.0, 2.0, 3.0)) == (2.0, 1.0, -3.0)  # east 1, north 2, up 3
    assert fr.enu_from_ned((2.0, 1.0, -3.0)) == (1.0, 2.0, 3.0)


def test_body_vectors_hand_checked() -> None:
    assert fr.frd_from_flu((1.0, 2.0, 3.0)) == (1.0, -2.0, -3.0)  # left 2 = right -2, up 3 = down -3
    assert fr.flu_from_frd((1.0, -2.0, -3.0)) == (1.0, 2.0, 3.0)


def test_fixed_matrices_are_proper_rotations_and_their_own_inverse() -> None:
    for t in (fr.T_NED_ENU, fr.T_FLU_FRD):
        assert np.allclose(t @ t, np.eye(3))
        assert np.isclose(np.linalg.det(t), 1.0)
    assert np.array_equal(fr.T_NED_ENU, T_NED_ENU) and np.array_equal(fr.T_FLU_FRD, T_FLU_FRD)


@settings(deadline=None, derandomize=True)
@given(vec3)
def test_vector_maps_agree_with_the_matrices_and_round_trip(v: tuple[float, float, float]) -> None:
    assert np.array_equal(fr.ned_from_enu(v), T_NED_ENU @ np.array(v))
    assert np.array_equal(fr.frd_from_flu(v), T_FLU_FRD @ np.array(v))
    assert fr.enu_from_ned(fr.ned_from_enu(v)) == v
    assert fr.flu_from_frd(fr.frd_from_flu(v)) == v


# --- attitude: hand-checked ------------------------------------------------------------
def test_level_facing_east_is_ned_yaw_plus_90_deg() -> None:
    r_ned_frd = fr.ned_frd_from_enu_flu(np.eye(3))
    expected = np.array([[0, -1, 0], [1, 0, 0], [0, 0, 1]], dtype=float)  # Rz(+90 deg)
    assert np.allclose(r_ned_frd, expected)
    roll, p, yaw = _rpy(r_ned_frd)
    assert roll == pytest.approx(0.0) and p == pytest.approx(0.0) and yaw == pytest.approx(math.pi / 2)


def test_facing_north_is_ned_yaw_zero() -> None:
    roll, p, yaw = _rpy(fr.ned_frd_from_enu_flu(_rot(0, 0, math.pi / 2)))
    assert (roll, p, yaw) == pytest.approx((0.0, 0.0, 0.0), abs=1e-12)


def test_ned_yaw_turns_clockwise_seen_from_above() -> None:
    # ENU yaw +30 deg turns left (towards north) from east: NED yaw 60 deg
    *_, yaw = _rpy(fr.ned_frd_from_enu_flu(_rot(0, 0, math.radians(30))))
    assert yaw == pytest.approx(math.radians(60))


def test_nose_down_is_negative_mavlink_pitch() -> None:
    beta = 0.3  # positive FLU pitch: about +y (left), which tilts the nose (+x) down
    r_enu_flu = _rot(0, beta, 0)
    nose_enu = r_enu_flu @ np.array([1.0, 0.0, 0.0])
    assert nose_enu[2] < 0  # the nose points below the horizon
    r_ned_frd = fr.ned_frd_from_enu_flu(r_enu_flu)
    assert (r_ned_frd @ np.array([1.0, 0.0, 0.0]))[2] > 0  # nose points down in NED (+z)
    roll, p, yaw = _rpy(r_ned_frd)
    assert p == pytest.approx(-beta) and roll == pytest.approx(0.0) and yaw == pytest.approx(math.pi / 2)


def test_right_wing_down_is_positive_roll_in_both() -> None:
    alpha = 0.2  # FLU roll about +x (forward): the left wing (+y) goes up, the right wing down
    r_enu_flu = _rot(alpha, 0, 0)
    assert (r_enu_flu @ np.array([0.0, 1.0, 0.0]))[2] > 0
    roll, p, _ = _rpy(fr.ned_frd_from_enu_flu(r_enu_flu))
    assert roll == pytest.approx(alpha) and p == pytest.approx(0.0)


@settings(max_examples=200, deadline=None, derandomize=True)
@given(rpy)
def test_rpy_rule_roll_same_pitch_negated_yaw_mirrored(a: tuple[float, float, float]) -> None:
    r_ned_frd = T_NED_ENU @ _rot(*a) @ T_FLU_FRD
    assert np.allclose(fr.ned_frd_from_enu_flu(_rot(*a)), r_ned_frd, atol=1e-12)
    roll, p, yaw = _rpy(r_ned_frd)
    assert _angle_close(roll, a[0], 1e-7)
    assert p == pytest.approx(-a[1], abs=1e-9)
    assert _angle_close(yaw, fr.yaw_ned_from_enu(a[2]), 1e-7)


@settings(max_examples=200, deadline=None, derandomize=True)
@given(rpy)
def test_attitude_round_trip(a: tuple[float, float, float]) -> None:
    r = _rot(*a)
    assert np.allclose(fr.enu_flu_from_ned_frd(fr.ned_frd_from_enu_flu(r)), r, atol=1e-12)


# --- yaw -------------------------------------------------------------------------------
@pytest.mark.parametrize(
    ("enu_deg", "ned_deg"), [(0, 90), (90, 0), (180, -90), (-90, 180), (45, 45), (-135, -135), (135, -45)]
)
def test_yaw_table(enu_deg: float, ned_deg: float) -> None:
    assert _angle_close(fr.yaw_ned_from_enu(math.radians(enu_deg)), math.radians(ned_deg))
    assert _angle_close(fr.yaw_enu_from_ned(math.radians(ned_deg)), math.radians(enu_deg))


@settings(deadline=None, derandomize=True)
@given(st.floats(-100.0, 100.0, allow_nan=False))
def test_yaw_round_trip_and_range(y: float) -> None:
    ned = fr.yaw_ned_from_enu(y)
    assert -math.pi < ned <= math.pi
    assert _angle_close(fr.yaw_enu_from_ned(ned), y, 1e-9)


# --- quaternions -------------------------------------------------------------------------
def test_quaternion_hand_checked() -> None:
    assert fr.quaternion_from_matrix(np.eye(3)) == (1.0, 0.0, 0.0, 0.0)
    # level, facing east: R_ned_frd = Rz(90 deg) -> (cos 45, 0, 0, sin 45)
    q = fr.attitude_quaternion_fields(np.eye(3), (0.0, 0.0, 0.0))
    assert (q.q1, q.q2, q.q3, q.q4) == pytest.approx((math.sqrt(0.5), 0.0, 0.0, math.sqrt(0.5)))
    # half turns pick the other branches of Shepperd's method
    for axis, expected in ((0, (0.0, 1.0, 0.0, 0.0)), (1, (0.0, 0.0, 1.0, 0.0)), (2, (0.0, 0.0, 0.0, 1.0))):
        m = -np.eye(3)
        m[axis, axis] = 1.0
        assert fr.quaternion_from_matrix(m) == pytest.approx(expected)


@settings(max_examples=300, deadline=None, derandomize=True)
@given(rpy)
def test_quaternion_round_trip(a: tuple[float, float, float]) -> None:
    m = _rot(*a)
    q = fr.quaternion_from_matrix(m)
    assert q[0] >= 0.0 and math.isclose(sum(c * c for c in q), 1.0, rel_tol=1e-12)
    assert np.allclose(fr.matrix_from_quaternion(q), m, atol=1e-12)
    # agrees with the simulator's (x, y, z, w) convention
    w, x, y, z = q
    assert np.allclose(np.array(sim_rotations.quaternion_rows((x, y, z, w))), m, atol=1e-12)


@settings(deadline=None, derandomize=True)
@given(st.tuples(*[st.floats(-1, 1, allow_nan=False)] * 4).filter(lambda q: sum(c * c for c in q) > 1e-3))
def test_quaternion_from_any_direction(q: tuple[float, float, float, float]) -> None:
    m = fr.matrix_from_quaternion(q)
    assert np.allclose(m @ m.T, np.eye(3), atol=1e-12)
    back = fr.quaternion_from_matrix(m)
    assert np.allclose(fr.matrix_from_quaternion(back), m, atol=1e-12)


# --- ATTITUDE / ATTITUDE_QUATERNION payloads -----------------------------------------------
def test_attitude_fields_hand_checked() -> None:
    att = fr.attitude_fields(_rot(0.1, 0.2, 0.0), (0.5, 0.6, 0.7))
    assert (att.roll, att.pitch, att.yaw) == pytest.approx((0.1, -0.2, math.pi / 2))
    assert (att.rollspeed, att.pitchspeed, att.yawspeed) == (0.5, -0.6, -0.7)


@settings(max_examples=100, deadline=None, derandomize=True)
@given(rpy, vec3)
def test_attitude_and_quaternion_payloads_agree(a: tuple[float, float, float], w: tuple[float, float, float]) -> None:
    att = fr.attitude_fields(_rot(*a), w)
    quat = fr.attitude_quaternion_fields(_rot(*a), w)
    m_euler = _rot(att.roll, att.pitch, att.yaw)
    m_quat = fr.matrix_from_quaternion((quat.q1, quat.q2, quat.q3, quat.q4))
    assert np.allclose(m_euler, m_quat, atol=1e-9)
    assert (att.rollspeed, att.pitchspeed, att.yawspeed) == (quat.rollspeed, quat.pitchspeed, quat.yawspeed)
    assert (att.rollspeed, att.pitchspeed, att.yawspeed) == fr.frd_from_flu(w)


@settings(max_examples=100, deadline=None, derandomize=True)
@given(rpy, vec3)
def test_body_rates_transform_with_the_attitude(a: tuple[float, float, float], w: tuple[float, float, float]) -> None:
    # the same physical angular velocity in the world: R_enu_flu w_flu, seen in NED, equals R_ned_frd w_frd
    r = _rot(*a)
    world_enu = r @ np.array(w)
    world_ned = fr.ned_frd_from_enu_flu(r) @ np.array(fr.frd_from_flu(w))
    assert np.allclose(fr.ned_from_enu(world_enu), world_ned, atol=1e-8)


def test_rejects_non_3x3() -> None:
    with pytest.raises(ValueError, match="3x3"):
        fr.ned_frd_from_enu_flu(np.eye(4))
