"""UAV (fuselage) controller, eqs. (15)-(21) of the paper, before passivation.

    f_th    = -D_z v~_f,z + g_t,z                                    (15)
    tau_uav = -D_w (w_f - w_f^ref) + g_r                              (16)
    w_f^ref_dot = -D (D_w w~_f - M_tr^T v~_f) + s d/dt(fQ_g D_phi phi~_f)   (17)
    w~_f = w_f + fQ_g D_phi (phi_f - phi_f^des)                       (18)
    v~_f = v_f + ^fR_g D_r,p (r_f - r_f^des) + ^fR_g D_r,i int(r_f - r_f^des)  (19)
    M_tr = -m (^f r_CoM/f)^vee

The PC terms of eqs. (15)-(16) are added by :mod:`firmware_sim.control.passivity`.

Choices the paper leaves open (README, "Reading the paper"):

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

from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from firmware_sim.rotations import rate_map, rate_map_derivative, rate_map_inverse, skew, wrap_angle

Array = NDArray[np.float64]


@dataclass(frozen=True)
class UavGains:
    """Gains of eqs. (15)-(19); diagonal matrices as 3-vectors (x, y, z)."""

    D_z: float  # N*s/m
    D_w: Array  # N*m*s/rad
    D: Array  # 1/(kg*m^2)
    D_phi: Array  # 1/s
    D_rp: Array  # 1/s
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
            D_ri=np.array((p["UAV_DRI_XY"], p["UAV_DRI_XY"], p["UAV_DRI_Z"])),
            integral_max=p["UAV_INT_MAX"],
            integral_radius=p["UAV_INT_RADIUS"],
            dq_sign=float(p["UAV_DQ_SIGN"]) or -1.0,
        )


@dataclass(frozen=True)
class UavState:
    """What the UAV controller senses (perfect state) plus its allowed model data."""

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


@dataclass(frozen=True)
class UavCommand:
    """Nominal (un-passivated) thrust and torque, with the internal errors for telemetry."""

    f_th: float  # N, body z
    tau_uav: Array  # N*m, body
    v_tilde: Array  # m/s, eq. (19)
    w_tilde: Array  # rad/s, eq. (18)
    w_ref: Array  # rad/s, integral of eq. (17) used in this step


def z_spring_energy(gains: UavGains, R_f: Array, position_error: Array) -> float:
    """Energy (J) in the virtual body-z spring of eqs. (15), (19): (D_z / D_r,p,z) (^fR_g D_r,p e)_z^2 / 2."""
    if gains.D_rp[2] <= 0.0:
        return 0.0
    spring = float(R_f[:, 2] @ (gains.D_rp * position_error))
    return 0.5 * gains.D_z / gains.D_rp[2] * spring * spring


class UavController:
    """Stateful controller: w_f^ref and the position-error integral."""

    def __init__(self, gains: UavGains) -> None:
        self.gains = gains
        self.w_ref = np.zeros(3)
        self.position_integral = np.zeros(3)

    def reset(self, state: UavState) -> None:
        """Start bumpless: w_f^ref = w_f, empty integral."""
        self.w_ref = state.w_f.copy()
        self.position_integral = np.zeros(3)

    def update(self, state: UavState, setpoint: UavSetpoint, dt: float) -> UavCommand:
        """Compute f_th and tau_uav for this step, then advance w_f^ref and the integral by ``dt``."""
        g = self.gains
        position_error = state.r_f - setpoint.position
        R_fg = state.R_f.T
        v_tilde = state.v_f + R_fg @ (g.D_rp * position_error) + R_fg @ (g.D_ri * self.position_integral)

        phi_error = state.phi_f.copy()
        phi_error[2] = wrap_angle(phi_error[2] - setpoint.yaw)
        Q = rate_map(state.phi_f)
        Q_dphi = Q @ (g.D_phi * phi_error)
        w_tilde = state.w_f + Q_dphi

        w_ref = self.w_ref
        f_th = -g.D_z * v_tilde[2] + state.g_tz
        tau_uav = -g.D_w * (state.w_f - w_ref) + state.g_r

        M_tr = -state.mass * skew(state.com_f)
        phi_rate = rate_map_inverse(state.phi_f) @ state.w_f
        d_Q_dphi = rate_map_derivative(state.phi_f, phi_rate) @ (g.D_phi * phi_error) + Q @ (g.D_phi * phi_rate)
        w_ref_dot = -g.D * (g.D_w * w_tilde - M_tr.T @ v_tilde) + g.dq_sign * d_Q_dphi

        self.w_ref = w_ref + w_ref_dot * dt
        if position_error @ position_error <= g.integral_radius * g.integral_radius:
            self.position_integral = np.clip(
                self.position_integral + position_error * dt, -g.integral_max, g.integral_max
            )
        return UavCommand(f_th=f_th, tau_uav=tau_uav, v_tilde=v_tilde, w_tilde=w_tilde, w_ref=w_ref)
