"""The ground plane z = 0 of {g} and the landing gear's contact with it. No I/O, no clock.

The gear is N contact points fixed on the fuselage, ^f p_i in {f} (FLU): the four skid
ends (+-GEAR_X, +-GEAR_Y, -GEAR_H). Each point below the plane (z_i < 0) gets a force in {g}

    normal      f_n,i = max(0, k_n d_i + c_n d_i_dot),  d_i = -z_i > 0   (never pulls)
    tangential  f_t,i = -k_t (p_i,xy - a_i) - c_t v_i,xy,  cut to |f_t,i| <= mu f_n,i

a_i is the point's stick anchor on the ground (a regularised Coulomb friction, the
elasto-plastic "bristle" model): it is set where the point touches down, dragged along
when the force reaches the Coulomb bound mu f_n,i (the point slips, and the friction
dissipates), and dropped when the point lifts off. The anchor holds a steady sideways
load without creep; a purely viscous friction would let the vehicle slide at F / c_t.
The forces sum to one body wrench on the fuselage, (F, tau) in {f} about the origin of
{f}: the ``fuselage_wrench`` of :meth:`firmware_sim.core.dynamics.Dynamics.step`.

Interface (one :class:`Ground` per simulator; it owns the anchors):

- :meth:`Ground.contact` ``(r_f, R_f, v_f, w_f) -> GearContact``: call once per step with
  the state at the start of the step; it advances the anchors.
- :meth:`Ground.energy`: the energy stored in the contact springs (J), for energy checks.
- :func:`rest_pose`: the height and tilt at which the vehicle rests in static equilibrium.

Numbers (GEAR_* / GND_* in the registry) and why. Geometry: the fuselage's inertia
diag{1.46, 0.36, 1.46} kg m^2 is that of a uniform 0.24 x 0.64 x 0.24 m box (x, y, z), so
the skids run at y = +-0.32 m (its sides) and reach x = +-0.30 m, past its ends, as
helicopter skids do: with the stowed arm's CoM at (0.042, 0.026, -0.072) m in {f} the
vehicle tips only beyond 24 deg. The height GEAR_H = 0.65 m comes from the arm: nothing
of the stowed arm is lower than 0.443 m below {f} (its capsules, 6 cm radius), and on a
0.58 m/s touchdown the compliant arm (K_p = 100 N/m) dips another 7 cm, so 0.65 m leaves
0.20 m of clearance at rest and 0.13 m at the worst of a landing. Contact law:
k_n = 3e4 N/m gives a static penetration of m g / (4 k_n) = 4.2 mm for the 51.4 kg
UAV-M; c_n = 700 N s/m damps the vertical bounce at zeta = 4 c_n / (2 sqrt(4 k_n m)) =
0.56, enough that a 0.5 m/s touchdown does not bounce (zeta = 0.31 does), and it keeps
the touchdown's peak gear force near 3 m g. At dT = 1 ms semi-implicit
Euler is stable while omega dT < 2 and the damping's eigenvalues times dT stay < 2: for
the four-point contact linearised at rest (full mass matrix, arm included) the stiffest
mode has omega dT = 0.19 and M^-1 C dT peaks at 0.59 (effective masses at a skid end:
6-7 kg vertically, 2-5 kg sideways). The registry's bounds on GND_* and GEAR_* keep the
linearised contact stable at dT = 1 ms over the whole box (its corners checked: a wider
gear or a larger damping makes the pitch and the sideways rocking modes too stiff for
the step), and :class:`~firmware_sim.core.vehicle.Vehicle` refuses a ground with a larger dT.
tests/unit/test_ground.py checks the resting equilibrium, the energy and the drop.

The arm has no contact force: :func:`firmware_sim.core.model.arm_lowest_point` (and the
vehicle's ``arm_clearance`` in every step record) says when a pose would reach into the
ground, which the stowed pose (:data:`firmware_sim.core.arm_poses.X_E_STOWED`) never does.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from uavm_sitl.contracts.rotations import Vec3, matrix_from_rpy

Array = NDArray[np.float64]

_SLIP = 1.0 + 1e-9  # an anchor moved to the bound stays at it despite rounding: not a new slip


@dataclass(frozen=True)
class GearParams:
    """Landing-gear geometry and the contact law's constants (SI; per contact point)."""

    points: tuple[Vec3, ...]  # m, ^f p_i in {f}
    stiffness: float  # k_n, N/m
    damping: float  # c_n, N*s/m
    friction: float  # mu, Coulomb coefficient (-)
    tangential_stiffness: float  # k_t, N/m, the stick spring
    tangential_damping: float  # c_t, N*s/m

    def __post_init__(self) -> None:
        if not self.points:
            raise ValueError("the landing gear needs at least one contact point")
        if any(len(p) != 3 or not all(math.isfinite(c) for c in p) for p in self.points):
            raise ValueError(f"gear contact points must be finite 3-vectors, got {self.points}")
        constants = (self.stiffness, self.damping, self.friction, self.tangential_stiffness, self.tangential_damping)
        if not all(math.isfinite(c) and c >= 0.0 for c in constants) or self.stiffness <= 0.0:
            raise ValueError("gear constants must be finite and >= 0, with a positive normal stiffness")

    @classmethod
    def from_params(cls, p: Mapping[str, float]) -> GearParams:
        """Four skid ends at (+-GEAR_X, +-GEAR_Y, -GEAR_H) in {f} and the GND_* constants."""
        x, y, h = float(p["GEAR_X"]), float(p["GEAR_Y"]), float(p["GEAR_H"])
        return cls(
            points=((x, y, -h), (x, -y, -h), (-x, y, -h), (-x, -y, -h)),
            stiffness=float(p["GND_K_N"]),
            damping=float(p["GND_D_N"]),
            friction=float(p["GND_MU"]),
            tangential_stiffness=float(p["GND_K_T"]),
            tangential_damping=float(p["GND_D_T"]),
        )

    @property
    def reach(self) -> float:
        """m: the largest distance of a contact point from the origin of {f}."""
        return max(math.sqrt(x * x + y * y + z * z) for x, y, z in self.points)


@dataclass(slots=True)
class GearContact:
    """The ground's action in one step (read-only by convention; built every step)."""

    wrench: Array  # (N x3, N*m x3): body wrench on the fuselage, in {f} about the origin of {f}
    normal_force: float  # N, sum of the normal forces f_n,i
    points_in_contact: int  # contact points below the plane
    penetration: float  # m, depth of the deepest point (0 with no contact)
    slipping: int  # contact points at the Coulomb bound in this step

    @property
    def in_contact(self) -> bool:
        """Some gear point touches the ground (a weight-on-gear switch)."""
        return self.points_in_contact > 0


def _no_contact() -> GearContact:
    return GearContact(np.zeros(6), 0.0, 0, 0.0, 0)


class Ground:
    """The plane z = 0 of {g} under the gear points of ``gear``; owns the stick anchors."""

    def __init__(self, gear: GearParams) -> None:
        self.gear = gear
        self._anchors: list[tuple[float, float] | None] = [None] * len(gear.points)
        self._anchored = False  # some anchor is set
        self._reach = gear.reach

    def reset(self) -> None:
        """Forget the stick anchors (as if every point had just lifted off)."""
        self._anchors = [None] * len(self.gear.points)
        self._anchored = False

    def heights(self, r_f: Sequence[float] | Array, R_f: Array) -> list[float]:
        """Height above the ground (m, {g} z) of each contact point for the pose (r_f, gR_f)."""
        z = float(r_f[2])
        r20, r21, r22 = (float(c) for c in R_f[2])
        return [z + r20 * px + r21 * py + r22 * pz for px, py, pz in self.gear.points]

    def contact(self, r_f: Array, R_f: Array, v_f: Array, w_f: Array) -> GearContact:
        """The ground's wrench on the fuselage for the state (r_f, gR_f, v_f, w_f); advances the anchors.

        r_f in {g} (m); v_f, w_f the body twist of {f} (m/s, rad/s, in {f}). Call once per
        step: the anchors move with every call.
        """
        z_f = float(r_f[2])
        if z_f > self._reach:  # no point can touch: the fast path of every airborne step
            if self._anchored:
                self.reset()
            return _no_contact()
        g = self.gear
        x_f, y_f = float(r_f[0]), float(r_f[1])
        (R00, R01, R02), (R10, R11, R12), (R20, R21, R22) = R_f.tolist()
        v0, v1, v2 = v_f.tolist()
        w0, w1, w2 = w_f.tolist()
        k_n, c_n, mu, k_t, c_t = g.stiffness, g.damping, g.friction, g.tangential_stiffness, g.tangential_damping
        F0 = F1 = F2 = T0 = T1 = T2 = 0.0  # body wrench accumulators
        normal_total, touching, deepest, slipping = 0.0, 0, 0.0, 0
        anchors = self._anchors
        for i, (px, py, pz) in enumerate(g.points):
            z = z_f + R20 * px + R21 * py + R22 * pz
            if z >= 0.0:
                anchors[i] = None
                continue
            touching += 1
            depth = -z
            deepest = max(deepest, depth)
            # velocity of the point: body u = v_f + w_f x p, world V = R_f u
            u0, u1, u2 = v0 + w1 * pz - w2 * py, v1 + w2 * px - w0 * pz, v2 + w0 * py - w1 * px
            V0 = R00 * u0 + R01 * u1 + R02 * u2
            V1 = R10 * u0 + R11 * u1 + R12 * u2
            V2 = R20 * u0 + R21 * u1 + R22 * u2
            f_n = max(k_n * depth - c_n * V2, 0.0)  # unilateral: never pulls
            X = x_f + R00 * px + R01 * py + R02 * pz
            Y = y_f + R10 * px + R11 * py + R12 * pz
            anchor = anchors[i]
            ax, ay = (X, Y) if anchor is None else anchor
            f0 = -k_t * (X - ax) - c_t * V0
            f1 = -k_t * (Y - ay) - c_t * V1
            bound = mu * f_n
            size_sq = f0 * f0 + f1 * f1
            if size_sq > bound * bound * _SLIP:  # slip: cut to the Coulomb bound, move the anchor with the point
                scale = bound / math.sqrt(size_sq)
                f0, f1 = f0 * scale, f1 * scale
                ax, ay = (X + f0 / k_t, Y + f1 / k_t) if k_t > 0.0 else (X, Y)
                slipping += 1
            anchors[i] = (ax, ay)
            normal_total += f_n
            # body force R_f^T f and its moment p x F about the origin of {f}
            b0 = R00 * f0 + R10 * f1 + R20 * f_n
            b1 = R01 * f0 + R11 * f1 + R21 * f_n
            b2 = R02 * f0 + R12 * f1 + R22 * f_n
            F0, F1, F2 = F0 + b0, F1 + b1, F2 + b2
            T0, T1, T2 = T0 + py * b2 - pz * b1, T1 + pz * b0 - px * b2, T2 + px * b1 - py * b0
        self._anchored = touching > 0
        if not touching:
            return _no_contact()
        wrench = np.array((F0, F1, F2, T0, T1, T2))
        return GearContact(wrench, normal_total, touching, deepest, slipping)

    def energy(self, r_f: Array, R_f: Array) -> float:
        """J stored in the contact springs at the pose (r_f, gR_f) with the current anchors.

        sum of k_n d_i^2 / 2 + k_t |p_i,xy - a_i|^2 / 2 over the points in contact.
        """
        g = self.gear
        total = 0.0
        R = np.asarray(R_f, dtype=float)
        for i, p in enumerate(g.points):
            P = np.asarray(r_f, dtype=float) + R @ np.asarray(p)
            if P[2] >= 0.0:
                continue
            total += 0.5 * g.stiffness * P[2] ** 2
            anchor = self._anchors[i]
            if anchor is not None:
                total += 0.5 * g.tangential_stiffness * ((P[0] - anchor[0]) ** 2 + (P[1] - anchor[1]) ** 2)
        return float(total)


def rest_pose(gear: GearParams, weight: float, com_f: Array, yaw: float = 0.0) -> tuple[float, float, float]:
    """(z_f m, roll rad, pitch rad) at which the vehicle rests on ``gear`` in static equilibrium.

    ``weight`` (N) acts at the centre of mass ``com_f`` (m, in {f}); the gear's normal
    springs carry it with no friction load (the anchors are set where the points rest).
    Newton's method on the vertical force and the two tilting moments about the CoM.
    Raises ValueError if the CoM is not over the gear (the vehicle would tip over).
    """
    points = np.array(gear.points, dtype=float)
    com = np.asarray(com_f, dtype=float)
    k = gear.stiffness
    if not _inside_hull(com[:2], points[:, :2]):
        raise ValueError(f"the centre of mass {np.round(com, 3).tolist()} (m, in {{f}}) is not over the gear")
    if weight <= 0.0:  # nothing to carry: the points just touch
        return float(-points[:, 2].max()), 0.0, 0.0

    def residual(x: Array) -> Array:
        z, roll, pitch = x
        R = matrix_from_rpy(np.array((roll, pitch, yaw)))
        world = points @ R.T + np.array((0.0, 0.0, z))
        forces = k * np.maximum(-world[:, 2], 0.0)
        lever = world[:, :2] - (R @ com + np.array((0.0, 0.0, z)))[:2]
        return np.array((forces.sum() - weight, forces @ lever[:, 0], forces @ lever[:, 1]))

    # start from the uniform compression, level
    x = np.array((-points[:, 2].mean() - weight / (k * len(points)), 0.0, 0.0))
    for _ in range(50):
        r = residual(x)
        if np.all(np.abs(r) < 1e-9 * max(weight, 1.0)):
            break
        jac = np.empty((3, 3))
        for j in range(3):
            dx = np.zeros(3)
            dx[j] = 1e-7
            jac[:, j] = (residual(x + dx) - r) / 1e-7
        try:
            x = x - np.linalg.solve(jac, r)
        except np.linalg.LinAlgError:
            break
    else:
        raise ValueError("no static rest pose on the gear (Newton did not converge)")
    depths = -(points @ matrix_from_rpy(np.array((x[1], x[2], yaw))).T)[:, 2] - x[0]
    if not np.all(np.abs(residual(x)) < 1e-6 * weight) or np.any(depths <= 0.0):
        raise ValueError("the vehicle does not rest on all its gear points: the centre of mass is too far off-centre")
    return float(x[0]), float(x[1]), float(x[2])


def _inside_hull(point: Array, corners: Array) -> bool:
    """Whether ``point`` (2) lies strictly inside the convex hull of ``corners`` (n x 2)."""
    centre = corners.mean(axis=0)
    ring = corners[np.argsort(np.arctan2(corners[:, 1] - centre[1], corners[:, 0] - centre[0]))]
    edges = np.roll(ring, -1, axis=0) - ring
    to_point = point - ring
    cross = edges[:, 0] * to_point[:, 1] - edges[:, 1] * to_point[:, 0]
    return bool(len(corners) >= 3 and np.all(cross > 0.0))
