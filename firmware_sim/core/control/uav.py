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

from firmware_sim.core.jit import float_array, kernel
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


# Layout of the packed gains :func:`uav_law` reads (UavController.gains_array).
GAINS_SIZE = 22  # D_z, D_w (3), D (3), D_phi (3), D_rp (3), velocity_max (3), D_ri (3), integral_max, integral_radius, s
COMMAND_SIZE = 13  # f_th, tau_uav (3), v_tilde (3), w_tilde (3), w_ref (3)


def gains_array(g: UavGains) -> Array:
    """:class:`UavGains` packed for :func:`uav_law` (layout :data:`GAINS_SIZE`)."""
    return np.array(
        (g.D_z, *g.D_w, *g.D, *g.D_phi, *g.D_rp, *g.velocity_max, *g.D_ri)
        + (g.integral_max, g.integral_radius, g.dq_sign),
        dtype=float,
    )


@kernel
def _bound(x: float, limit: float) -> float:
    return -limit if x < -limit else (limit if x > limit else x)


@kernel
def uav_law(
    r_f: Array,
    R_f: Array,
    phi_f: Array,
    v_f: Array,
    w_f: Array,
    mass: float,
    com_f: Array,
    g_tz: float,
    g_r: Array,
    position: Array,
    yaw: float,
    gains: Array,
    memory: Array,
    dt: float,
    command: Array,
) -> None:
    """Eqs. (15)-(19) for one step: fill ``command`` and advance ``memory`` by ``dt``.

    ``gains``: :func:`gains_array`; ``memory``: (w_f^ref (rad/s), int(r_f - r_f^des) (m s)),
    advanced in place; ``command`` (:data:`COMMAND_SIZE`): f_th (N), tau_uav (N m),
    v~_f (m/s), w~_f (rad/s) and the w_f^ref this step used. Frames as :class:`UavState`.
    """
    e0, e1, e2 = r_f[0] - position[0], r_f[1] - position[1], r_f[2] - position[2]  # r_f - r_f^des
    i0, i1, i2 = memory[3], memory[4], memory[5]

    # eq. (19): v~_f = v_f + ^fR_g D_r,p e + ^fR_g D_r,i int e, with ^fR_g x = R_f^T x
    a0 = _bound(gains[10] * e0, gains[13])
    a1 = _bound(gains[11] * e1, gains[14])
    a2 = _bound(gains[12] * e2, gains[15])
    b0, b1, b2 = gains[16] * i0, gains[17] * i1, gains[18] * i2
    vt0 = v_f[0] + (R_f[0, 0] * a0 + R_f[1, 0] * a1 + R_f[2, 0] * a2) + (R_f[0, 0] * b0 + R_f[1, 0] * b1 + R_f[2, 0] * b2)
    vt1 = v_f[1] + (R_f[0, 1] * a0 + R_f[1, 1] * a1 + R_f[2, 1] * a2) + (R_f[0, 1] * b0 + R_f[1, 1] * b1 + R_f[2, 1] * b2)
    vt2 = v_f[2] + (R_f[0, 2] * a0 + R_f[1, 2] * a1 + R_f[2, 2] * a2) + (R_f[0, 2] * b0 + R_f[1, 2] * b1 + R_f[2, 2] * b2)

    # eq. (18): w~_f = w_f + fQ_g D_phi phi~_f
    alpha, beta, gamma = phi_f[0], phi_f[1], phi_f[2]
    D_phi = (gains[7], gains[8], gains[9])
    D_phi_error = (D_phi[0] * alpha, D_phi[1] * beta, D_phi[2] * _wrap_angle(gamma - yaw))
    w0, w1, w2 = w_f[0], w_f[1], w_f[2]
    Q_D_phi_error, d_Q_D_phi_error = _attitude_terms(alpha, beta, (w0, w1, w2), D_phi_error, D_phi)
    wt0, wt1, wt2 = w0 + Q_D_phi_error[0], w1 + Q_D_phi_error[1], w2 + Q_D_phi_error[2]

    # eqs. (15), (16)
    command[0] = -gains[0] * vt2 + g_tz
    wr0, wr1, wr2 = memory[0], memory[1], memory[2]
    command[1] = -gains[1] * (w0 - wr0) + g_r[0]
    command[2] = -gains[2] * (w1 - wr1) + g_r[1]
    command[3] = -gains[3] * (w2 - wr2) + g_r[2]

    # eq. (17): -D (D_w w~_f - M_tr^T v~_f) + s d/dt(fQ_g D_phi phi~_f), M_tr^T v~ = m (com x v~)
    c0, c1, c2 = com_f[0], com_f[1], com_f[2]
    m0, m1, m2 = mass * (c1 * vt2 - c2 * vt1), mass * (c2 * vt0 - c0 * vt2), mass * (c0 * vt1 - c1 * vt0)
    s = gains[21]
    q0, q1, q2 = d_Q_D_phi_error
    wd0 = -gains[4] * (gains[1] * wt0 - m0) + s * q0
    wd1 = -gains[5] * (gains[2] * wt1 - m1) + s * q1
    wd2 = -gains[6] * (gains[3] * wt2 - m2) + s * q2

    if e0 * e0 + e1 * e1 + e2 * e2 <= gains[20] * gains[20]:
        bound = gains[19]
        i0, i1, i2 = i0 + dt * e0, i1 + dt * e1, i2 + dt * e2
        # np.clip(integral, -bound, bound), NaN passing through
        memory[3] = _bound(i0, bound)
        memory[4] = _bound(i1, bound)
        memory[5] = _bound(i2, bound)
    command[4], command[5], command[6] = vt0, vt1, vt2
    command[7], command[8], command[9] = wt0, wt1, wt2
    command[10], command[11], command[12] = wr0, wr1, wr2
    memory[0], memory[1], memory[2] = wr0 + dt * wd0, wr1 + dt * wd1, wr2 + dt * wd2


@kernel
def uav_reset(w_f: Array, memory: Array) -> None:
    """Bumpless start (eq. 17): w_f^ref = w_f and an empty integral, in ``memory`` (see :func:`uav_law`)."""
    for i in range(3):
        memory[i] = w_f[i]
        memory[3 + i] = 0.0


class UavController:
    """Stateful controller: w_f^ref and the position-error integral (``memory``, read by the compiled step).

    The law is :func:`uav_law`; ``gains`` may be replaced in flight (its packed copy follows).
    """

    def __init__(self, gains: UavGains) -> None:
        self.gains = gains
        self.memory = np.zeros(6)  # w_f^ref (rad/s), int(r_f - r_f^des) (m s)
        self._gains_array = gains_array(gains)
        self._gains_of = gains

    @property
    def w_ref(self) -> Array:
        """w_f^ref (rad/s, body), a copy."""
        return self.memory[0:3].copy()

    @w_ref.setter
    def w_ref(self, value: Array) -> None:
        self.memory[0:3] = value

    @property
    def position_integral(self) -> Array:
        """int(r_f - r_f^des) dt (m s, {g}), a copy."""
        return self.memory[3:6].copy()

    @position_integral.setter
    def position_integral(self, value: Array) -> None:
        self.memory[3:6] = value

    def reset(self, state: UavState) -> None:
        """Start bumpless: w_f^ref = w_f, empty integral."""
        uav_reset(np.asarray(state.w_f, dtype=float), self.memory)

    def gains_array(self) -> Array:
        """The gains as :func:`uav_law` reads them, repacked when ``gains`` was replaced."""
        if self._gains_of is not self.gains:
            self._gains_array = gains_array(self.gains)
            self._gains_of = self.gains
        return self._gains_array

    def update(self, state: UavState, setpoint: UavSetpoint, dt: float) -> UavCommand:
        """Compute f_th and tau_uav for this step, then advance w_f^ref and the integral by ``dt``."""
        command = np.empty(COMMAND_SIZE)
        f = float_array
        uav_law(
            f(state.r_f), f(state.R_f), f(state.phi_f), f(state.v_f), f(state.w_f), float(state.mass), f(state.com_f),
            float(state.g_tz), f(state.g_r), f(setpoint.position), float(setpoint.yaw),
            self.gains_array(), self.memory, float(dt), command,
        )  # fmt: skip
        return command_of(command)


def command_of(command: Array) -> UavCommand:
    """The :class:`UavCommand` viewing a packed command (:data:`COMMAND_SIZE`)."""
    return UavCommand(float(command[0]), command[1:4], command[4:7], command[7:10], command[10:13])


_wrap_angle = kernel(wrap_angle)


@kernel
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

