"""The nominal state and its strapdown propagation at the IMU rate, on Python floats.

Nominal state (Solà, "Quaternion kinematics for the error-state Kalman filter", 2017, Sec. 5):
position r_f and velocity v_g of the origin of {f} in {g} (ENU), attitude gR_f as the unit
quaternion q = (x, y, z, w) (Hamilton, as Pinocchio's free-flyer), accelerometer bias b_a and gyro
bias b_g in {f}. One IMU sample (specific force f_m, rate w_m, in {f}) held over dt (zero-order
hold, the sample at the start of the interval; the discrete nominal kinematics of Solà Sec. 5):

    a_g   = R (f_m - b_a) + (0, 0, -g)                       (m/s^2, {g})
    r    <- r + v dt + a_g dt^2 / 2
    v    <- v + a_g dt
    q    <- q (x) Exp((w_m - b_g) dt)                          (body rate: right product)

It also accumulates what the covariance prediction needs over its longer period T (PX4's
delta velocity): dv_g = sum R (f_m - b_a) dt, the specific-force velocity increment in {g}.
The propagation runs every 1 ms step, compiled (:func:`propagate_state`, on the state's array:
numpy's per-call overhead on 3-vectors would be larger than the arithmetic); the corrections, at
the aiding sensors' rates, stay on Python floats.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from firmware_sim.core.jit import kernel
from firmware_sim.core.sensors.readings import Vec3

Array = NDArray[np.float64]

Quat = tuple[float, float, float, float]


def quat_multiply(p: Quat, q: Quat) -> Quat:
    """Hamilton product p (x) q of (x, y, z, w) quaternions."""
    px, py, pz, pw = p
    qx, qy, qz, qw = q
    return (
        pw * qx + px * qw + py * qz - pz * qy,
        pw * qy - px * qz + py * qw + pz * qx,
        pw * qz + px * qy - py * qx + pz * qw,
        pw * qw - px * qx - py * qy - pz * qz,
    )


def quat_exp(theta: Vec3) -> Quat:
    """Exp of a rotation vector theta (rad) as a unit quaternion (the exponential map, Solà Sec. 2)."""
    tx, ty, tz = theta
    angle = math.sqrt(tx * tx + ty * ty + tz * tz)
    if angle < 1e-9:
        return (0.5 * tx, 0.5 * ty, 0.5 * tz, 1.0)
    s = math.sin(0.5 * angle) / angle
    return (s * tx, s * ty, s * tz, math.cos(0.5 * angle))


def quat_normalized(q: Quat) -> Quat:
    """q / |q|; the identity for a degenerate q."""
    x, y, z, w = float(q[0]), float(q[1]), float(q[2]), float(q[3])
    n = math.sqrt(x * x + y * y + z * z + w * w)
    if not n > 1e-6 or not math.isfinite(n):
        return (0.0, 0.0, 0.0, 1.0)
    return (x / n, y / n, z / n, w / n)


def _clamp(x: float, limit: float) -> float:
    return limit if x > limit else -limit if x < -limit else x


# Layout of the nominal state's array (Strapdown.x), which the compiled propagation advances.
R, V, Q, BA, BG, DV, T_ACC, STEPS = 0, 3, 6, 10, 13, 16, 19, 20
STATE_SIZE = 21


class Strapdown:
    """The nominal state, propagated sample by sample; corrections are injected by :meth:`inject`.

    The state lives in one array ``x`` (:data:`STATE_SIZE`: r, v, q, b_a, b_g, dv_g, the time and
    the samples accumulated in dv_g) that :func:`propagate_state` advances; the attributes read it.
    """

    __slots__ = ("g", "x")

    def __init__(self, r: Vec3, v: Vec3, q: Quat, gravity: float) -> None:
        self.x = np.zeros(STATE_SIZE)
        self.x[R : R + 3] = (float(r[0]), float(r[1]), float(r[2]))
        self.x[V : V + 3] = (float(v[0]), float(v[1]), float(v[2]))
        self.q = quat_normalized(q)
        self.g = float(gravity)

    r = property(lambda self: self.x[R : R + 3].tolist(), doc="m, r_f in {g}")
    v = property(lambda self: self.x[V : V + 3].tolist(), doc="m/s, v_g")
    ba = property(lambda self: self.x[BA : BA + 3].tolist(), doc="m/s^2, accelerometer bias in {f}")
    bg = property(lambda self: self.x[BG : BG + 3].tolist(), doc="rad/s, gyro bias in {f}")
    dv = property(lambda self: self.x[DV : DV + 3].tolist(), doc="m/s, sum R (f - b_a) dt since the last prediction")
    t_acc = property(lambda self: self.x.item(T_ACC), doc="s, the time accumulated in dv")

    @property
    def q(self) -> Quat:
        """gR_f as the unit quaternion (x, y, z, w)."""
        x, y, z, w = self.x[Q : Q + 4].tolist()
        return (x, y, z, w)

    @q.setter
    def q(self, value: Quat) -> None:
        self.x[Q : Q + 4] = value

    @property
    def steps(self) -> int:
        """IMU samples integrated since the last covariance prediction."""
        return int(self.x.item(STEPS))

    @steps.setter
    def steps(self, value: int) -> None:
        self.x[STEPS] = float(value)

    def values(self) -> tuple[Vec3, Vec3, Quat, Vec3, Vec3]:
        """(r, v, q, b_a, b_g) as tuples of floats, read at once."""
        r0, r1, r2, v0, v1, v2, qx, qy, qz, qw, a0, a1, a2, b0, b1, b2 = self.x[:DV].tolist()
        return (r0, r1, r2), (v0, v1, v2), (qx, qy, qz, qw), (a0, a1, a2), (b0, b1, b2)

    def propagate(self, f: Vec3, w: Vec3, dt: float) -> None:
        """Integrate one IMU sample (f: m/s^2, w: rad/s, both in {f}) over dt (s)."""
        propagate_state(self.x, f[0], f[1], f[2], w[0], w[1], w[2], dt, self.g)

    def take_increment(self) -> tuple[Vec3, float]:
        """(dv_g, T) accumulated since the last call, and restart the accumulation; renormalises q."""
        x = self.x
        d0, d1, d2, t_acc = x[DV : T_ACC + 1].tolist()
        x[DV : T_ACC + 1] = 0.0
        self.q = quat_normalized(self.q)
        return (d0, d1, d2), t_acc

    def inject(self, dx: list[float], acc_bias_limit: float, gyr_bias_limit: float) -> None:
        """Apply an error-state correction dx (15 floats: dr, dv, dtheta in {g}, db_a, db_g; the injection of Solà Sec. 6, global error).

        q <- Exp(dtheta) (x) q; the biases are kept within their limits (PX4's EKF2_ABL_LIM).
        """
        d0, d1, d2, d3, d4, d5, t0, t1, t2, a0, a1, a2, g0, g1, g2 = dx
        (r0, r1, r2), (v0, v1, v2), ba, bg = self.r, self.v, self.ba, self.bg
        x = self.x
        x[R : V + 3] = (r0 + d0, r1 + d1, r2 + d2, v0 + d3, v1 + d4, v2 + d5)
        al, gl = acc_bias_limit, gyr_bias_limit
        x[BA : BA + 3] = (_clamp(ba[0] + a0, al), _clamp(ba[1] + a1, al), _clamp(ba[2] + a2, al))
        x[BG : BG + 3] = (_clamp(bg[0] + g0, gl), _clamp(bg[1] + g1, gl), _clamp(bg[2] + g2, gl))
        self.q = quat_normalized(quat_multiply(quat_exp((t0, t1, t2)), self.q))

    def rows(self) -> tuple[Vec3, Vec3, Vec3]:
        """Rows of gR_f."""
        x, y, z, w = self.q
        return (
            (1.0 - 2.0 * (y * y + z * z), 2.0 * (x * y - z * w), 2.0 * (x * z + y * w)),
            (2.0 * (x * y + z * w), 1.0 - 2.0 * (x * x + z * z), 2.0 * (y * z - x * w)),
            (2.0 * (x * z - y * w), 2.0 * (y * z + x * w), 1.0 - 2.0 * (x * x + y * y)),
        )


@kernel
def propagate_state(
    x: Array, f0: float, f1: float, f2: float, w0: float, w1: float, w2: float, dt: float, g: float
) -> None:
    """The strapdown step of the module docstring on the state array ``x`` (:class:`Strapdown`): one IMU sample over dt (s)."""
    fx, fy, fz = f0 - x[BA], f1 - x[BA + 1], f2 - x[BA + 2]
    qx, qy, qz, qw = x[Q], x[Q + 1], x[Q + 2], x[Q + 3]
    tx, ty, tz = 2.0 * qx, 2.0 * qy, 2.0 * qz
    twx, twy, twz = tx * qw, ty * qw, tz * qw
    txx, txy, txz = tx * qx, ty * qx, tz * qx
    tyy, tyz, tzz = ty * qy, tz * qy, tz * qz
    sx = (1.0 - (tyy + tzz)) * fx + (txy - twz) * fy + (txz + twy) * fz
    sy = (txy + twz) * fx + (1.0 - (txx + tzz)) * fy + (tyz - twx) * fz
    sz = (txz - twy) * fx + (tyz + twx) * fy + (1.0 - (txx + tyy)) * fz
    az = sz - g
    hdt2 = 0.5 * dt * dt
    x[R] += x[V] * dt + sx * hdt2
    x[R + 1] += x[V + 1] * dt + sy * hdt2
    x[R + 2] += x[V + 2] * dt + az * hdt2
    x[V] += sx * dt
    x[V + 1] += sy * dt
    x[V + 2] += az * dt
    x[DV] += sx * dt
    x[DV + 1] += sy * dt
    x[DV + 2] += sz * dt
    x[T_ACC] += dt
    x[STEPS] += 1.0
    # q (x) Exp(h) with h = (w - b_g) dt, to second order in |h| (renormalised at each prediction)
    hx, hy, hz = 0.5 * (w0 - x[BG]) * dt, 0.5 * (w1 - x[BG + 1]) * dt, 0.5 * (w2 - x[BG + 2]) * dt
    hw = 1.0 - 0.5 * (hx * hx + hy * hy + hz * hz)
    x[Q] = qw * hx + qx * hw + qy * hz - qz * hy
    x[Q + 1] = qw * hy - qx * hz + qy * hw + qz * hx
    x[Q + 2] = qw * hz + qx * hy - qy * hx + qz * hw
    x[Q + 3] = qw * hw - qx * hx - qy * hy - qz * hz
