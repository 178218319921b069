"""Rigid-body dynamics of the UAV-M, eq. (2), and its fixed-step integrator.

    M(q_m) xi_q_dot + C xi_q + g = tau_b + J_e^T eta_ext - drag

M, C and g come from Pinocchio (articulated-body algorithm, so M is never
inverted explicitly). Two properties of a real geared arm that eq. (2) leaves
out are modelled, both passive and both parameters: the rotor inertia of each
joint's motor reflected through its gear (Pinocchio's ``armature``, added to the
diagonal of M), and viscous joint friction -b qdot_m. Without the rotor inertia
the LWR's wrist link (0.005 kg m^2 about a6) cannot be damped by the paper's
K_d = 10 N m s/rad at a 1 kHz control rate (D dT / I = 2, the stability limit
of any sampled damper). tau_b = [0, 0, f_th, tau_uav, tau_m] acts in the body
frame {f} (the vehicle has no body x/y force). The environment's wrench is a
body wrench of {e} (eq. 4); an optional second external wrench acts on the
fuselage, a body wrench of {f} about its origin (the ground's on the landing
gear, :mod:`firmware_sim.core.ground`). The drag of Assumption 3 is linear in the fuselage
body twist: -diag(c_xy, c_xy, c_z, c_rot, c_rot, c_rot) V_f.

Integrator: semi-implicit (symplectic) Euler on the Lie group,
``v+ = v + a dT``, ``q+ = integrate(q, v+ dT)`` (never ``q + v dT``). One ABA per
step; it keeps the energy of the free system bounded instead of drifting, which
tests/unit/test_dynamics.py checks over 10 s (see the tolerances there).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin
from numpy.typing import NDArray

from firmware_sim.core.model import Payload, UavmModel, with_payload

Array = NDArray[np.float64]


@dataclass(frozen=True)
class DragCoefficients:
    """Linear drag of the fuselage (Assumption 3): N*s/m for translation, N*m*s/rad for rotation."""

    xy: float
    z: float
    rotation: float

    def wrench(self, body_twist: Array) -> Array:
        """Body wrench (N, N*m in {f}) that drag applies for the body twist V_f."""
        c = self
        return -np.array((c.xy, c.xy, c.z, c.rotation, c.rotation, c.rotation)) * body_twist


class Dynamics:
    """Forward dynamics and integration; owns its ``pin.Data``. No I/O, no clock."""

    def __init__(
        self,
        uavm: UavmModel,
        drag: DragCoefficients,
        gravity: float = 9.81,
        rotor_inertia: Array | None = None,
        joint_damping: float = 0.0,
        payload: Payload | None = None,
    ) -> None:
        """``rotor_inertia``: reflected rotor inertia of a1..a6 (kg m^2); ``joint_damping`` in N m s/rad.

        ``payload``: a point mass the tool carries (:func:`~firmware_sim.core.model.with_payload`); None: none.
        """
        self.uavm = uavm
        self.model = uavm.model.copy() if payload is None else with_payload(uavm.model, uavm.ee_frame_id, payload)
        self.model.gravity = pin.Motion(np.array((0.0, 0.0, -gravity)), np.zeros(3))
        armature = np.zeros(uavm.nv)
        if rotor_inertia is not None:
            armature[6:] = rotor_inertia
        self.model.armature = armature
        self.joint_damping = float(joint_damping)
        self.data = self.model.createData()
        self.drag = drag
        frame = self.model.frames[uavm.ee_frame_id]
        self._ee_joint = int(frame.parentJoint)
        self._ee_in_joint = frame.placement
        self._fext = pin.StdVec_Force()
        for _ in range(self.model.njoints):
            self._fext.append(pin.Force.Zero())
        self._ee_force = pin.Force.Zero()  # the environment's wrench at {e}, refilled every step
        self._fuselage_joint = 1  # the free-flyer root: its local frame is {f}
        self._fuselage_loaded = False  # a fuselage wrench is in _fext
        self._damping_of: tuple[DragCoefficients, float] | None = None
        self._damping = np.zeros(self.model.nv)
        self._dt, self._dt_array = 0.0, np.array(0.0)  # dT as a 0-d array: array * array is cheaper than array * float

    def _update_passive_damping(self) -> None:
        """diag(c_xy, c_xy, c_z, c_rot, c_rot, c_rot, b, ..., b): the fuselage drag and the joint friction."""
        c, b = self.drag, self.joint_damping
        drag = (c.xy, c.xy, c.z, c.rotation, c.rotation, c.rotation)
        self._damping = np.array(drag + (b,) * (self.model.nv - 6))
        self._damping_of = (c, b)

    def acceleration(
        self, q: Array, v: Array, tau_b: Array, ee_body_wrench: Array, fuselage_wrench: Array | None = None
    ) -> Array:
        """xi_q_dot (eq. 2) for body input tau_b (12) and the environment's body wrench at {e} (6).

        ``fuselage_wrench``: an external body wrench on the fuselage (N x3, N*m x3, in {f} about
        the origin of {f}), e.g. the ground's; None (the default) applies none.
        """
        # tau_b + drag.wrench(V_f) on the fuselage, tau_b - b qdot_m on the joints
        return self.acceleration_under(q, v, tau_b - self.passive_damping() * v, ee_body_wrench, fuselage_wrench)

    def passive_damping(self) -> Array:
        """diag of the plant's passive damping per velocity: fuselage drag (c_xy, c_xy, c_z, c_rot x3), joint b."""
        if self._damping_of != (self.drag, self.joint_damping):  # first call, or drag / b replaced
            self._update_passive_damping()
        return self._damping

    def acceleration_under(
        self, q: Array, v: Array, tau: Array, ee_body_wrench: Array, fuselage_wrench: Array | None = None
    ) -> Array:
        """ABA for the total generalised effort ``tau`` (12, passive damping included) and the external wrenches."""
        force = self._ee_force
        force.vector = ee_body_wrench
        self._fext[self._ee_joint] = self._ee_in_joint.act(force)
        if fuselage_wrench is not None:
            self._fext[self._fuselage_joint] = pin.Force(fuselage_wrench)
            self._fuselage_loaded = True
        elif self._fuselage_loaded:  # the last call had one: clear it
            self._fext[self._fuselage_joint] = pin.Force.Zero()
            self._fuselage_loaded = False
        return pin.aba(self.model, self.data, q, v, tau, self._fext)

    def step(
        self,
        q: Array,
        v: Array,
        tau_b: Array,
        ee_body_wrench: Array,
        dt: float,
        fuselage_wrench: Array | None = None,
    ) -> tuple[Array, Array]:
        """Advance (q, v) by ``dt`` seconds with inputs held constant (zero-order hold).

        ``fuselage_wrench`` as in :meth:`acceleration` (body wrench on {f}, or None).
        """
        a = self.acceleration(q, v, tau_b, ee_body_wrench, fuselage_wrench)
        if dt != self._dt:
            self._dt, self._dt_array = dt, np.array(float(dt))
        dt = self._dt_array
        v_next = v + a * dt
        q_next = pin.integrate(self.model, q, v_next * dt)
        return q_next, v_next

    def integrate(self, q: Array, dq: Array) -> Array:
        """q (+) dq on the configuration manifold (the free-flyer's SE(3) exponential)."""
        return pin.integrate(self.model, q, dq)

    # --- quantities the tests and energy checks use ---------------------------------
    def kinetic_energy(self, q: Array, v: Array) -> float:
        return float(pin.computeKineticEnergy(self.model, self.data, q, v))

    def momentum_world(self, q: Array, v: Array) -> Array:
        """Spatial momentum (linear N*s, angular N*m*s about the world origin) in {g}."""
        pin.computeCentroidalMomentum(self.model, self.data, q, v)
        h_com = self.data.hg
        com = self.data.com[0]
        linear = np.array(h_com.linear)
        angular = np.array(h_com.angular) + np.cross(com, linear)
        return np.concatenate((linear, angular))
