"""UAV (fuselage) controller, eqs. (15)-(21) of the paper, before passivation.

    f_th    = -D_z v~_f,z + g_t,z                                    (15)
    tau_uav = -D_w (w_f - w_f^ref) + g_r                              (16)
    w_f^ref_dot = -D (D_w w~_f - M_tr^T v~_f) + s d/dt(fQ_g D_phi phi~_f)   (17)
    w~_f = w_f + fQ_g D_phi (phi_f - phi_f^des)                       (18)
    v~_f = v_f + ^fR_g D_r,p (r_f - r_f^des) + ^fR_g D_r,i int(r_f - r_f^des)  (19)
    M_tr = -m (^f r_CoM/f)^vee

The PC terms of eqs. (15)-(16) are added by :mod:`firmware_sim.core.control.passivity`.

Choices the paper leaves open (docs/paper-claims.md, "Reading the paper"):

- ``s`` (UAV_DQ_SIGN) defaults to -1. Only then is eq. (17) consistent with eq. (18):
  with w_f = w_f^ref, d/dt(w~_f) = -D (D_w w~_f - M_tr^T v~_f), a stable filter, so
  w~_f -> 0 means dphi/dt = -D_phi phi~ (eq. 21). With the literal +1 the d/dt term
  is counted twice and the attitude loop is not the one the paper analyses.
- The d/dt term is evaluated analytically, d/dt(Q) D_phi phi~ + Q D_phi Q^-1 w_f,
  so a set-point change causes no impulse.
- w_f^ref(0) = w_f(0): the first torque is the gravity compensation alone (bumpless start).
- The integral of eq. (19) accumulates only within UAV_INT_RADIUS of the set-point and
  is bounded by UAV_INT_MAX per axis (anti-windup): a 10 m set-point step would
  otherwise wind it up during the transit and overshoot.

Inputs are the measured state (perfect sensing) and the only model data the paper
allows: total mass, CoM and the gravity vector. Frames: {g} ENU, {f} FLU.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from uavm_sitl.contracts.rotations import Vec3, wrap_angle

Array = NDArray[np.float64]


@dataclass(frozen=True)
class UavGains:
    """Gains of eqs. (15)-(19); diagonal matrices as 3-vectors (x, y, z)."""

    D_z: float  # N*s/m
    D_w: Array  # N*m*s/rad
    D: Array  # 1/(kg*m^2)
    D_phi: Array  # 1/s
    D_rp: Array  # 1/s
    velocity_max: Array  # m/s, bound on each component of D_rp e
    D_ri: Array  # 1/s^2
    integral_max: float  # m*s
    integral_radius: float  # m
    dq_sign: float  # s of eq. (17)

    @classmethod
    def from_params(cls, p: Mapping[str, float]) -> UavGains:
        return cls(
            D_z=p["UAV_DZ"],
            D_w=np.array((p["UAV_DW_X"], p["UAV_DW_Y"], p["UAV_DW_Z"])),
            D=np.array((p["UAV_D_X"], p["UAV_D_Y"], p["UAV_D_Z"])),
            D_phi=np.array((p["UAV_DPHI_RP"], p["UAV_DPHI_RP"], p["UAV_DPHI_YAW"])),
            D_rp=np.array((p["UAV_DRP_XY"], p["UAV_DRP_XY"], p["UAV_DRP_Z"])),
            velocity_max=np.array((p["UAV_VEL_MAX_XY"], p["UAV_VEL_MAX_XY"], p["UAV_VEL_MAX_Z"])),
            D_ri=np.array((p["UAV_DRI_XY"], p["UAV_DRI_XY"], p["UAV_DRI_Z"])),
            integral_max=p["UAV_INT_MAX"],
            integral_radius=p["UAV_INT_RADIUS"],
            dq_sign=float(p["UAV_DQ_SIGN"]) or -1.0,
        )


@dataclass(slots=True)
class UavState:
    """What the UAV controller senses (perfect state) plus its allowed model data (read-only by convention)."""

    r_f: Array  # m, {g}
    R_f: Array  # gR_f
    phi_f: Array  # rad, RPY of gR_f
    v_f: Array  # m/s, body
    w_f: Array  # rad/s, body
    mass: float  # kg, whole UAV-M
    com_f: Array  # m, ^f r_CoM/f
    g_tz: float  # N, third entry of g(q)
    g_r: Array  # N*m, entries 4-6 of g(q)


@dataclass(frozen=True)
class UavSetpoint:
    """Desired UAV position (m, {g} ENU) and yaw (rad); roll and pitch set-points are zero."""

    position: Array
    yaw: float = 0.0


@dataclass(slots=True)
class UavCommand:
    """Nominal (un-passivated) thrust and torque, with the internal errors for telemetry (read-only by convention)."""

    f_th: float  # N, body z
    tau_uav: Array  # N*m, body
    v_tilde: Array  # m/s, eq. (19)
    w_tilde: Array  # rad/s, eq. (18)
    w_ref: Array  # rad/s, integral of eq. (17) used in this step


def z_spring_energy(gains: UavGains, position_error: Array) -> float:
    """Energy (J) in the virtual z spring of eqs. (15), (19) for the world-z position error (m).

    f = -D_z sat(D_r,p,z e_z) is a spring whose force saturates at D_z v_max: its
    potential is D_z D_r,p e^2 / 2 inside the bound and grows linearly outside.
    Exact in level flight (body z = world z), which is where set-points change.
    """
    k, v_max, e = gains.D_rp[2], gains.velocity_max[2], abs(float(position_error[2]))
    if k <= 0.0:
        return 0.0
    knee = v_max / k
    potential = 0.5 * k * e * e if e <= knee else v_max * e - 0.5 * v_max * knee
    return gains.D_z * potential


def _bound(x: float, limit: float) -> float:
    return -limit if x < -limit else (limit if x > limit else x)


@dataclass(frozen=True)
class _FloatGains:
    """:class:`UavGains` as Python floats (3-vectors as tuples), for :meth:`UavController.update`."""

    D_z: float
    minus_D_w: Vec3  # -D_w
    D_w: Vec3
    minus_D: Vec3  # -D
    D_phi: Vec3
    D_rp: Vec3
    velocity_max: Vec3
    D_ri: Vec3
    integral_max: float
    integral_radius: float
    dq_sign: float

    @classmethod
    def of(cls, g: UavGains) -> _FloatGains:
        def vec(x: Array) -> Vec3:
            return tuple(float(c) for c in x)

        return cls(
            D_z=float(g.D_z),
            minus_D_w=vec(-g.D_w),
            D_w=vec(g.D_w),
            minus_D=vec(-g.D),
            D_phi=vec(g.D_phi),
            D_rp=vec(g.D_rp),
            velocity_max=vec(g.velocity_max),
            D_ri=vec(g.D_ri),
            integral_max=float(g.integral_max),
            integral_radius=float(g.integral_radius),
            dq_sign=float(g.dq_sign),
        )


class UavController:
    """Stateful controller: w_f^ref and the position-error integral.

    :meth:`update` computes on Python floats (see :mod:`uavm_sitl.contracts.rotations`):
    numpy's per-call overhead on 3-vectors is larger than the arithmetic.
    """

    def __init__(self, gains: UavGains) -> None:
        self.gains = gains
        self.w_ref = np.zeros(3)
        self.position_integral = np.zeros(3)
        self._float_gains = _FloatGains.of(gains)
        self._float_gains_of = gains

    def reset(self, state: UavState) -> None:
        """Start bumpless: w_f^ref = w_f, empty integral."""
        self.w_ref = state.w_f.copy()
        self.position_integral = np.zeros(3)

    def _gains(self) -> _FloatGains:
        if self._float_gains_of is not self.gains:  # the gains were replaced
            self._float_gains = _FloatGains.of(self.gains)
            self._float_gains_of = self.gains
        return self._float_gains

    def update(self, state: UavState, setpoint: UavSetpoint, dt: float) -> UavCommand:
        """Compute f_th and tau_uav for this step, then advance w_f^ref and the integral by ``dt``."""
        g = self._gains()
        w_ref = self.w_ref
        r0, r1, r2 = state.r_f.tolist()
        position = setpoint.position
        p0, p1, p2 = position.tolist() if isinstance(position, np.ndarray) else position
        e0, e1, e2 = r0 - p0, r1 - p1, r2 - p2  # position error r_f - r_f^des
        i0, i1, i2 = self.position_integral.tolist()

        # eq. (19): v~_f = v_f + ^fR_g D_r,p e + ^fR_g D_r,i int e, with ^fR_g x = R_f^T x
        (R00, R01, R02), (R10, R11, R12), (R20, R21, R22) = state.R_f.tolist()
        (kp0, kp1, kp2), (ki0, ki1, ki2) = g.D_rp, g.D_ri
        u0, u1, u2 = g.velocity_max
        a0, a1, a2 = _bound(kp0 * e0, u0), _bound(kp1 * e1, u1), _bound(kp2 * e2, u2)
        b0, b1, b2 = ki0 * i0, ki1 * i1, ki2 * i2
        v0, v1, v2 = state.v_f.tolist()
        v_tilde = (
            v0 + (R00 * a0 + R10 * a1 + R20 * a2) + (R00 * b0 + R10 * b1 + R20 * b2),
            v1 + (R01 * a0 + R11 * a1 + R21 * a2) + (R01 * b0 + R11 * b1 + R21 * b2),
            v2 + (R02 * a0 + R12 * a1 + R22 * a2) + (R02 * b0 + R12 * b1 + R22 * b2),
        )

        # eq. (18): w~_f = w_f + fQ_g D_phi phi~_f
        alpha, beta, gamma = state.phi_f.tolist()
        dphi0, dphi1, dphi2 = g.D_phi
        D_phi_error = (dphi0 * alpha, dphi1 * beta, dphi2 * wrap_angle(gamma - setpoint.yaw))
        w_f = state.w_f.tolist()
        Q_D_phi_error, d_Q_D_phi_error = _attitude_terms(alpha, beta, w_f, D_phi_error, g.D_phi)
        (w0, w1, w2), (qk0, qk1, qk2) = w_f, Q_D_phi_error
        w_tilde = (w0 + qk0, w1 + qk1, w2 + qk2)

        # eqs. (15), (16)
        f_th = -g.D_z * v_tilde[2] + state.g_tz
        (nw0, nw1, nw2), (wr0, wr1, wr2) = g.minus_D_w, w_ref.tolist()
        gr0, gr1, gr2 = state.g_r.tolist()
        tau_uav = (nw0 * (w0 - wr0) + gr0, nw1 * (w1 - wr1) + gr1, nw2 * (w2 - wr2) + gr2)

        # eq. (17): -D (D_w w~_f - M_tr^T v~_f) + s d/dt(fQ_g D_phi phi~_f), M_tr^T v~ = m (com x v~)
        m = state.mass
        (c0, c1, c2), (vt0, vt1, vt2) = state.com_f.tolist(), v_tilde
        m0, m1, m2 = m * (c1 * vt2 - c2 * vt1), m * (c2 * vt0 - c0 * vt2), m * (c0 * vt1 - c1 * vt0)
        (nd0, nd1, nd2), (dw0, dw1, dw2), (wt0, wt1, wt2) = g.minus_D, g.D_w, w_tilde
        s = g.dq_sign
        q0, q1, q2 = d_Q_D_phi_error
        wd0 = nd0 * (dw0 * wt0 - m0) + s * q0
        wd1 = nd1 * (dw1 * wt1 - m1) + s * q1
        wd2 = nd2 * (dw2 * wt2 - m2) + s * q2

        if e0 * e0 + e1 * e1 + e2 * e2 <= g.integral_radius * g.integral_radius:
            bound = g.integral_max
            i0, i1, i2 = i0 + dt * e0, i1 + dt * e1, i2 + dt * e2
            # np.clip(integral, -bound, bound), NaN passing through
            i0 = -bound if i0 < -bound else (bound if i0 > bound else i0)
            i1 = -bound if i1 < -bound else (bound if i1 > bound else i1)
            i2 = -bound if i2 < -bound else (bound if i2 > bound else i2)
            self.position_integral = np.array((i0, i1, i2))
        # one allocation for the command's three vectors and the next w_f^ref = w_f^ref + w_ref_dot dT
        packed = np.fromiter((*tau_uav, *v_tilde, *w_tilde, wr0 + dt * wd0, wr1 + dt * wd1, wr2 + dt * wd2), float, 12)
        self.w_ref = packed[9:12]
        return UavCommand(f_th, packed[0:3], packed[3:6], packed[6:9], w_ref)  # f_th, tau_uav, v_tilde, w_tilde, w_ref


def _attitude_terms(alpha: float, beta: float, w_f: Vec3, D_phi_error: Vec3, D_phi: Vec3) -> tuple[Vec3, Vec3]:
    """(Q D_phi phi~, d/dt(Q D_phi phi~)) for Q = fQ_g(phi_f), the terms of eqs. (17), (18).

    The derivative is analytic: d/dt(Q) D_phi phi~ + Q D_phi Q^-1 w_f, with the Q, Q^-1 and
    d/dt(Q) of :mod:`uavm_sitl.contracts.rotations` written out (their zero entries dropped) and the
    trigonometry shared.
    """
    ca, sa = math.cos(alpha), math.sin(alpha)
    cb, sb = math.cos(beta), math.sin(beta)
    k0, k1, k2 = D_phi_error
    Q_k = (k0 - sb * k2, ca * k1 + sa * cb * k2, -sa * k1 + ca * cb * k2)  # Q D_phi phi~
    w0, w1, w2 = w_f
    tb = sb / cb
    da, db = w0 + sa * tb * w1 + ca * tb * w2, ca * w1 - sa * w2  # Q^-1 w_f = d/dt phi_f
    dg = sa / cb * w1 + ca / cb * w2
    dQ_k = (
        -cb * db * k2,
        -sa * da * k1 + (ca * cb * da - sa * sb * db) * k2,
        -ca * da * k1 + (-sa * cb * da - ca * sb * db) * k2,
    )  # d/dt(Q) D_phi phi~
    d0, d1, d2 = D_phi
    h0, h1, h2 = d0 * da, d1 * db, d2 * dg
    return Q_k, (
        dQ_k[0] + (h0 - sb * h2),
        dQ_k[1] + (ca * h1 + sa * cb * h2),
        dQ_k[2] + (-sa * h1 + ca * cb * h2),
    )

