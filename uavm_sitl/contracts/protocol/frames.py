"""Frame conversions at the MAVLink edge, and nowhere else.

Inside the simulator the world {g} is ENU and the fuselage {f} is FLU; on
MAVLink the world is NED and the body FRD. Two fixed, proper
rotations connect them::

    T_NED_ENU = [[0, 1, 0], [1, 0, 0], [0, 0, -1]]   # v_ned = T_NED_ENU @ v_enu (swap x, y; negate z)
    T_FLU_FRD = diag(1, -1, -1)                      # v_flu = T_FLU_FRD @ v_frd (negate y, z)

Both are their own inverse. An attitude converts as
``R_ned_frd = T_NED_ENU @ R_enu_flu @ T_FLU_FRD``; with RPY R = Rz(yaw) Ry(pitch) Rx(roll)
on both sides this is exactly ``roll_frd = roll_flu``, ``pitch_frd = -pitch_flu``,
``yaw_ned = pi/2 - yaw_enu`` (wrapped to (-pi, pi]): ENU heading 0 (facing east)
is NED yaw +90 deg, and the FLU pitch that tilts the nose down (positive, about +y
left) is a negative MAVLink pitch.

Interface (vectors as 3-tuples of floats, matrices as 3x3 ``numpy`` arrays,
quaternions as ``(w, x, y, z)`` tuples, radians):

- :func:`ned_from_enu`, :func:`enu_from_ned` -- world positions, velocities, forces;
- :func:`frd_from_flu`, :func:`flu_from_frd` -- body vectors, including angular velocity;
- :func:`ned_frd_from_enu_flu`, :func:`enu_flu_from_ned_frd` -- rotation matrices;
- :func:`quaternion_from_matrix`, :func:`matrix_from_quaternion` -- unit quaternions, w >= 0;
- :func:`yaw_ned_from_enu`, :func:`yaw_enu_from_ned`;
- :func:`attitude_fields`, :func:`attitude_quaternion_fields` -- ATTITUDE and
  ATTITUDE_QUATERNION payloads from ``R_enu_flu`` and the FLU body rates.

RPY angles and matrices, and angle wrapping, are :mod:`uavm_sitl.contracts.rotations`' (the
same convention on both sides). Telemetry-rate code (tens to hundreds of Hz), so clarity wins
over micro-speed.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from uavm_sitl.contracts.rotations import rpy_angles, wrap_pi

Array = NDArray[np.float64]
Vec3 = tuple[float, float, float]
Quat = tuple[float, float, float, float]

T_NED_ENU: Array = np.array(((0.0, 1.0, 0.0), (1.0, 0.0, 0.0), (0.0, 0.0, -1.0)))
T_FLU_FRD: Array = np.diag((1.0, -1.0, -1.0))
T_NED_ENU.setflags(write=False)
T_FLU_FRD.setflags(write=False)


# --- vectors --------------------------------------------------------------------
def ned_from_enu(v: Sequence[float]) -> Vec3:
    """A world vector (position, velocity, force) from ENU to NED: (y, x, -z)."""
    x, y, z = v
    return (float(y), float(x), -float(z))


def enu_from_ned(v: Sequence[float]) -> Vec3:
    """A world vector from NED to ENU (the same swap: the map is its own inverse)."""
    return ned_from_enu(v)


def frd_from_flu(v: Sequence[float]) -> Vec3:
    """A body vector (velocity, angular velocity, force) from FLU to FRD: (x, -y, -z)."""
    x, y, z = v
    return (float(x), -float(y), -float(z))


def flu_from_frd(v: Sequence[float]) -> Vec3:
    """A body vector from FRD to FLU (its own inverse)."""
    return frd_from_flu(v)


# --- rotations ------------------------------------------------------------------
def _matrix(rotation: ArrayLike) -> Array:
    m = np.asarray(rotation, dtype=float)
    if m.shape != (3, 3):
        raise ValueError(f"expected a 3x3 rotation matrix, got shape {m.shape}")
    return m


def ned_frd_from_enu_flu(r_enu_flu: ArrayLike) -> Array:
    """``R_ned_frd = T_NED_ENU @ R_enu_flu @ T_FLU_FRD`` (maps FRD body vectors to NED)."""
    return T_NED_ENU @ _matrix(r_enu_flu) @ T_FLU_FRD


def enu_flu_from_ned_frd(r_ned_frd: ArrayLike) -> Array:
    """``R_enu_flu = T_NED_ENU @ R_ned_frd @ T_FLU_FRD`` (both T are their own inverse)."""
    return T_NED_ENU @ _matrix(r_ned_frd) @ T_FLU_FRD


def yaw_ned_from_enu(yaw_enu: float) -> float:
    """MAVLink (NED) yaw of a heading given as ENU yaw: ``pi/2 - yaw_enu``, wrapped."""
    return wrap_pi(math.pi / 2.0 - yaw_enu)


def yaw_enu_from_ned(yaw_ned: float) -> float:
    """ENU yaw of a MAVLink (NED) yaw: ``pi/2 - yaw_ned``, wrapped (the map is its own inverse)."""
    return yaw_ned_from_enu(yaw_ned)


# --- quaternions ----------------------------------------------------------------
def quaternion_from_matrix(rotation: ArrayLike) -> Quat:
    """Unit quaternion (w, x, y, z), w >= 0, of a rotation matrix (Shepperd's method)."""
    return _quaternion_of_rows(_matrix(rotation).tolist())


def _quaternion_of_rows(m: Sequence[Sequence[float]]) -> Quat:
    """:func:`quaternion_from_matrix` of a matrix given by its rows (floats: no numpy per telemetry message)."""
    trace = m[0][0] + m[1][1] + m[2][2]
    candidates = (trace, m[0][0], m[1][1], m[2][2])
    k = candidates.index(max(candidates))  # the first of equal largest, as numpy's argmax
    if k == 0:
        s = 2.0 * math.sqrt(1.0 + trace)
        q = (0.25 * s, (m[2][1] - m[1][2]) / s, (m[0][2] - m[2][0]) / s, (m[1][0] - m[0][1]) / s)
    else:
        i, j, n = (k - 1, k % 3, (k + 1) % 3)
        s = 2.0 * math.sqrt(1.0 + m[i][i] - m[j][j] - m[n][n])
        v = [0.0, 0.0, 0.0]
        v[i] = 0.25 * s
        v[j] = (m[j][i] + m[i][j]) / s
        v[n] = (m[n][i] + m[i][n]) / s
        q = ((m[n][j] - m[j][n]) / s, v[0], v[1], v[2])
    return _canonical(q)


def _canonical(q: Sequence[float]) -> Quat:
    norm = math.sqrt(sum(c * c for c in q))
    sign = -1.0 if q[0] < 0.0 else 1.0
    w, x, y, z = (sign * float(c) / norm for c in q)
    return (w, x, y, z)


def matrix_from_quaternion(q: Sequence[float]) -> Array:
    """Rotation matrix of the quaternion (w, x, y, z) (normalised first)."""
    w, x, y, z = _canonical(q)
    return np.array(
        (
            (1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)),
            (2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)),
            (2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)),
        )
    )


# --- MAVLink attitude payloads ----------------------------------------------------
@dataclass(frozen=True, slots=True)
class AttitudeFields:
    """ATTITUDE's angles (rad, NED/FRD, ZYX) and body rates (rad/s, FRD)."""

    roll: float
    pitch: float
    yaw: float
    rollspeed: float
    pitchspeed: float
    yawspeed: float


@dataclass(frozen=True, slots=True)
class AttitudeQuaternionFields:
    """ATTITUDE_QUATERNION's q1..q4 = (w, x, y, z) of R_ned_frd and body rates (rad/s, FRD)."""

    q1: float
    q2: float
    q3: float
    q4: float
    rollspeed: float
    pitchspeed: float
    yawspeed: float


def attitude_fields(r_enu_flu: ArrayLike, omega_flu: Sequence[float]) -> AttitudeFields:
    """ATTITUDE payload from the simulator's attitude ``gR_f`` and body angular velocity ``w_f`` (FLU)."""
    roll, pitch, yaw = rpy_angles(_ned_frd_rows(r_enu_flu))
    p, q, r = frd_from_flu(omega_flu)
    return AttitudeFields(roll, pitch, yaw, p, q, r)


def attitude_quaternion_fields(r_enu_flu: ArrayLike, omega_flu: Sequence[float]) -> AttitudeQuaternionFields:
    """ATTITUDE_QUATERNION payload from ``gR_f`` and ``w_f`` (FLU)."""
    w, x, y, z = _quaternion_of_rows(_ned_frd_rows(r_enu_flu))
    p, q, r = frd_from_flu(omega_flu)
    return AttitudeQuaternionFields(w, x, y, z, p, q, r)


def _ned_frd_rows(r_enu_flu: ArrayLike) -> tuple[Vec3, Vec3, Vec3]:
    """The rows of :func:`ned_frd_from_enu_flu`: swap the first two rows, negate the last row and the last two columns.

    The same values as the two matrix products (each element is one signed element of
    ``r_enu_flu``), computed on floats since telemetry builds it at 50 Hz per link; ``+ 0.0``
    makes an exact zero +0.0, as the products' sums of zero terms give it.
    """
    (a, b, c), (d, e, f), (g, h, i) = _matrix(r_enu_flu).tolist()
    return (d + 0.0, -e + 0.0, -f + 0.0), (a + 0.0, -b + 0.0, -c + 0.0), (-g + 0.0, h + 0.0, i + 0.0)
