"""Land detector in the style of PX4's MulticopterLandDetector. No I/O, no clock.

States, each implying the ones before it (PX4's ground_contact, maybe_landed, landed):

    IN_AIR -> GROUND_CONTACT -> MAYBE_LANDED -> LANDED

- GROUND_CONTACT: the gear touches the ground (the weight-on-gear signal of
  :class:`firmware_sim.core.ground.GearContact`), the vertical speed is below
  LNDMC_Z_VEL_MAX and the horizontal speed below LNDMC_XY_VEL_MAX, all held for
  LNDMC_TRIG_TIME / 3.
- MAYBE_LANDED: ground contact, and the thrust below LNDMC_THR_RATIO times the hover
  thrust (the gear carries the rest of the weight) with the roll/pitch rate below
  LNDMC_ROT_MAX, held for another LNDMC_TRIG_TIME / 3.
- LANDED: maybe landed for another LNDMC_TRIG_TIME / 3; so LNDMC_TRIG_TIME in all.

A stage's condition failing drops the state back at once (no hysteresis on the way up),
as in PX4, with one exception that makes the landed state robust: once LANDED, only a
takeoff leaves it: the gear off the ground, or a climb faster than LNDMC_Z_VEL_MAX,
for LNDMC_TRIG_TIME / 10. Spooling the rotor up on the ground therefore keeps the
vehicle landed until it lifts off. Disarmed, the vehicle is LANDED while its gear
touches (PX4 calls every disarmed vehicle landed; this one knows) and IN_AIR otherwise.

Times are simulation times (s) passed in by the caller; :meth:`LandDetector.update`
is called once per control step and returns the state. ``just_landed`` and
``just_took_off`` report the transitions of the last update (for the autopilot's
COM_DISARM_LAND timer and its takeoff logic). Typical use, from a vehicle step::

    state = detector.update_from_record(record, hover_thrust=vehicle_mass * gravity)

Differences from PX4: the thrust test is relative to the hover thrust m g (the rotor
has no minimum throttle), and there is no free-fall or ground-effect logic.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from enum import IntEnum
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from firmware_sim.core.vehicle import StepRecord


class LandState(IntEnum):
    """Detector states; a larger value implies the smaller ones (but IN_AIR)."""

    IN_AIR = 0
    GROUND_CONTACT = 1
    MAYBE_LANDED = 2
    LANDED = 3


@dataclass(frozen=True)
class LandDetectorParams:
    """Thresholds of the detector (SI; rates in rad/s)."""

    z_vel_max: float  # m/s
    xy_vel_max: float  # m/s
    rot_max: float  # rad/s, roll/pitch rate
    trigger_time: float  # s, through all three stages
    thrust_ratio: float  # maybe landed below thrust_ratio * hover thrust

    def __post_init__(self) -> None:
        values = (self.z_vel_max, self.xy_vel_max, self.rot_max, self.trigger_time, self.thrust_ratio)
        if not all(math.isfinite(v) and v > 0.0 for v in values):
            raise ValueError(f"land detector thresholds must be finite and positive, got {values}")

    @classmethod
    def from_params(cls, p: Mapping[str, float]) -> LandDetectorParams:
        return cls(
            z_vel_max=float(p["LNDMC_Z_VEL_MAX"]),
            xy_vel_max=float(p["LNDMC_XY_VEL_MAX"]),
            rot_max=math.radians(float(p["LNDMC_ROT_MAX"])),
            trigger_time=float(p["LNDMC_TRIG_TIME"]),
            thrust_ratio=float(p["LNDMC_THR_RATIO"]),
        )


class _Hysteresis:
    """True once its input has been true for ``delay`` seconds without a break; false at once."""

    __slots__ = ("delay", "since", "state")

    def __init__(self, delay: float) -> None:
        self.delay = delay
        self.since: float | None = None  # time the input turned true
        self.state = False

    def update(self, value: bool, t: float) -> bool:
        if not value:
            self.since, self.state = None, False
        else:
            if self.since is None:
                self.since = t
            self.state = t - self.since >= self.delay - 1e-9
        return self.state

    def reset(self) -> None:
        """As :meth:`update` with a false input."""
        self.since, self.state = None, False

    def force(self, value: bool, t: float) -> None:
        self.since, self.state = (t - self.delay if value else None), value


class LandDetector:
    """Tracks :class:`LandState` from the vehicle's state, one :meth:`update` per step."""

    def __init__(self, params: LandDetectorParams, state: LandState = LandState.IN_AIR, t: float = 0.0) -> None:
        """Start in ``state`` at time ``t`` (s); LANDED for a ground start, IN_AIR for a hover start."""
        self.params = params
        stage = params.trigger_time / 3.0
        self._contact = _Hysteresis(stage)
        self._maybe = _Hysteresis(stage)
        self._landed = _Hysteresis(stage)
        self._takeoff = _Hysteresis(params.trigger_time / 10.0)
        self.state = LandState(state)
        self._t: float | None = None
        self._force_all(self.state, t)
        self.just_landed = False
        self.just_took_off = False
        self.landed_at: float | None = t if self.state is LandState.LANDED else None  # s, last landing detected
        self.took_off_at: float | None = None  # s, last takeoff detected

    # --- convenience views (PX4's vehicle_land_detected fields) ---------------------
    @property
    def landed(self) -> bool:
        return self.state is LandState.LANDED

    @property
    def maybe_landed(self) -> bool:
        return self.state >= LandState.MAYBE_LANDED

    @property
    def ground_contact(self) -> bool:
        return self.state >= LandState.GROUND_CONTACT

    @property
    def in_air(self) -> bool:
        return self.state is LandState.IN_AIR

    def _force_all(self, state: LandState, t: float) -> None:
        self._contact.force(state >= LandState.GROUND_CONTACT, t)
        self._maybe.force(state >= LandState.MAYBE_LANDED, t)
        self._landed.force(state >= LandState.LANDED, t)
        self._takeoff.force(False, t)

    def update(
        self,
        t: float,
        armed: bool,
        gear_contact: bool,
        velocity: Sequence[float],
        body_rates: Sequence[float],
        thrust: float,
        hover_thrust: float,
    ) -> LandState:
        """Advance to time ``t`` (s, simulation time, non-decreasing) and return the state.

        ``velocity``: of the UAV in {g} (m/s, ENU); ``body_rates``: w_f (rad/s, {f});
        ``thrust``: f_th sent (N); ``hover_thrust``: m g (N, > 0). ValueError for a time
        going backwards or a non-finite input, and nothing changes.
        """
        vx, vy, vz = (float(c) for c in velocity)
        wx, wy, _ = (float(c) for c in body_rates)
        return self._advance(float(t), armed, gear_contact, vx, vy, vz, wx, wy, float(thrust), float(hover_thrust))

    def _advance(
        self,
        t: float,
        armed: bool,
        gear_contact: bool,
        vx: float,
        vy: float,
        vz: float,
        wx: float,
        wy: float,
        thrust: float,
        hover_thrust: float,
    ) -> LandState:
        """:meth:`update` on floats: validate, step the state machine, note the transitions."""
        self._check(t, (t, vx, vy, vz, wx, wy, thrust, hover_thrust), hover_thrust)
        self._t = t
        before = self.state
        self.state = self._next_state(t, armed, gear_contact, vx, vy, vz, wx, wy, thrust, hover_thrust)
        self.just_landed = self.state is LandState.LANDED and before is not LandState.LANDED
        self.just_took_off = self.state is LandState.IN_AIR and before is LandState.LANDED
        if self.just_landed:
            self.landed_at = t
        if self.just_took_off:
            self.took_off_at = t
        return self.state

    def _check(self, t: float, values: tuple[float, ...], hover_thrust: float) -> None:
        """ValueError (before anything changes) for a non-finite input or a time going backwards."""
        if not all(map(math.isfinite, values)) or hover_thrust <= 0.0:
            raise ValueError("land detector inputs must be finite, with a positive hover thrust")
        if self._t is not None and t < self._t:
            raise ValueError(f"land detector time went backwards: {t} s after {self._t} s")

    def _next_state(
        self,
        t: float,
        armed: bool,
        gear_contact: bool,
        vx: float,
        vy: float,
        vz: float,
        wx: float,
        wy: float,
        thrust: float,
        hover_thrust: float,
    ) -> LandState:
        p = self.params
        if not armed:
            state = LandState.LANDED if gear_contact else LandState.IN_AIR
            self._force_all(state, t)
            return state
        if self.state is LandState.LANDED:
            if not self._takeoff.update(not gear_contact or vz > p.z_vel_max, t):
                return LandState.LANDED
            self._force_all(LandState.IN_AIR, t)  # took off: start over
            return LandState.IN_AIR
        still = abs(vz) <= p.z_vel_max and vx * vx + vy * vy <= p.xy_vel_max * p.xy_vel_max
        contact = self._contact.update(gear_contact and still, t)
        low_thrust = thrust <= p.thrust_ratio * hover_thrust
        steady = wx * wx + wy * wy <= p.rot_max * p.rot_max
        maybe = self._maybe.update(contact and low_thrust and steady, t)
        landed = self._landed.update(maybe, t)
        if landed:
            self._takeoff.force(False, t)
            return LandState.LANDED
        if maybe:
            return LandState.MAYBE_LANDED
        return LandState.GROUND_CONTACT if contact else LandState.IN_AIR

    def update_from_record(self, record: StepRecord, hover_thrust: float) -> LandState:
        """:meth:`update` from a :class:`firmware_sim.core.vehicle.StepRecord` (the state at its start)."""
        s = record.sensed
        wx, wy, _ = s.w_f.tolist()
        t, thrust, hover_thrust = float(record.t), float(record.f_th), float(hover_thrust)
        if record.armed and not record.gear_contact and self.state is LandState.IN_AIR:
            return self._stay_in_air(t, s.v_f.tolist(), wx, wy, thrust, hover_thrust)
        vx, vy, vz = s.R_f.dot(s.v_f).tolist()  # gR_f v_f: the body velocity in {g}
        return self._advance(t, record.armed, record.gear_contact, vx, vy, vz, wx, wy, thrust, hover_thrust)

    def _stay_in_air(
        self, t: float, v_f: list[float], wx: float, wy: float, thrust: float, hover_thrust: float
    ) -> LandState:
        """:meth:`_advance` for an armed vehicle IN_AIR with no weight on its gear: it stays IN_AIR.

        Without ground contact no stage can start, whatever the speeds and the thrust,
        so the stages only reset (as their update with a false input does) and the
        velocity in {g} is not needed: its finiteness is that of the body velocity
        ``v_f`` (a rotation keeps a finite vector finite).
        """
        self._check(t, (t, *v_f, wx, wy, thrust, hover_thrust), hover_thrust)
        self._t = t
        self._contact.reset()
        self._maybe.reset()
        self._landed.reset()
        self.just_landed = self.just_took_off = False
        return LandState.IN_AIR
