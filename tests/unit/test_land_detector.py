"""The land detector's states, hysteresis and takeoff (firmware_sim/core/land_detector.py), on synthetic inputs."""

from __future__ import annotations

import math

import pytest

from firmware_sim.core.land_detector import LandDetector, LandDetectorParams, LandState
from uavm_sitl.contracts.params import ParamSet

DT = 1e-3
HOVER = 504.5  # N
PARAMS = LandDetectorParams.from_params(ParamSet())
STAGE = PARAMS.trigger_time / 3


class Feed:
    """Drives a detector one 1 ms step at a time with the inputs held in its attributes."""

    def __init__(self, state: LandState = LandState.IN_AIR) -> None:
        self.detector = LandDetector(PARAMS, state)
        self.t = 0.0
        self.armed, self.contact = True, False
        self.velocity, self.rates, self.thrust = (0.0, 0.0, 0.0), (0.0, 0.0, 0.0), HOVER

    def run(self, seconds: float) -> list[LandState]:
        states = []
        for _ in range(round(seconds / DT)):
            self.t += DT
            states.append(
                self.detector.update(
                    self.t, self.armed, self.contact, self.velocity, self.rates, self.thrust, HOVER
                )
            )
        return states

    def touch_down(self) -> None:
        self.contact, self.velocity, self.thrust = True, (0.0, 0.0, 0.0), 0.7 * HOVER


def _first(states: list[LandState], state: LandState) -> float:
    return (states.index(state) + 1) * DT


def test_params_come_from_the_registry_in_si_units() -> None:
    assert PARAMS.rot_max == pytest.approx(math.radians(20.0))
    assert (PARAMS.z_vel_max, PARAMS.xy_vel_max, PARAMS.trigger_time) == (0.25, 1.5, 1.0)
    with pytest.raises(ValueError):
        LandDetectorParams(0.25, 1.5, 0.3, 0.0, 0.9)


def test_landing_goes_through_the_three_stages_in_the_trigger_time() -> None:
    feed = Feed()
    assert set(feed.run(1.0)) == {LandState.IN_AIR}  # hovering at the hover thrust, gear off the ground
    feed.touch_down()
    states = feed.run(1.5)
    assert _first(states, LandState.GROUND_CONTACT) == pytest.approx(STAGE, abs=5 * DT)
    assert _first(states, LandState.MAYBE_LANDED) == pytest.approx(2 * STAGE, abs=5 * DT)
    assert _first(states, LandState.LANDED) == pytest.approx(3 * STAGE, abs=5 * DT)
    assert states == sorted(states)  # monotone: no stage skipped or undone
    assert feed.detector.landed and feed.detector.maybe_landed and feed.detector.ground_contact
    assert feed.detector.landed_at == pytest.approx(1.0 + PARAMS.trigger_time, abs=5 * DT)


@pytest.mark.parametrize(
    "spoil",
    [
        {"velocity": (0.0, 0.0, -0.3)},  # still sinking
        {"velocity": (1.2, 1.2, 0.0)},  # sliding
        {"contact": False},  # no weight on the gear
    ],
)
def test_no_ground_contact_while_moving_or_off_the_gear(spoil: dict[str, object]) -> None:
    feed = Feed()
    feed.touch_down()
    for name, value in spoil.items():
        setattr(feed, name, value)
    assert set(feed.run(2.0)) == {LandState.IN_AIR}


@pytest.mark.parametrize("spoil", [{"thrust": 0.95 * HOVER}, {"rates": (0.5, 0.0, 0.0)}])
def test_maybe_landed_needs_low_thrust_and_no_rotation(spoil: dict[str, object]) -> None:
    feed = Feed()
    feed.touch_down()
    for name, value in spoil.items():
        setattr(feed, name, value)
    assert set(feed.run(2.0)) == {LandState.IN_AIR, LandState.GROUND_CONTACT}


def test_a_failing_condition_drops_the_state_at_once_before_landed() -> None:
    feed = Feed()
    feed.touch_down()
    assert feed.run(2 * STAGE + 0.05)[-1] is LandState.MAYBE_LANDED
    feed.thrust = HOVER  # throttle up again
    assert feed.run(DT)[-1] is LandState.GROUND_CONTACT
    feed.thrust = 0.7 * HOVER
    assert feed.run(STAGE - 0.05)[-1] is LandState.GROUND_CONTACT  # the maybe-landed timer restarted
    feed.contact = False  # a bounce
    assert feed.run(DT)[-1] is LandState.IN_AIR


def test_landed_survives_spool_up_and_a_contact_flicker_then_detects_the_takeoff() -> None:
    feed = Feed(LandState.LANDED)
    feed.touch_down()
    feed.thrust = 1.3 * HOVER  # spooling up on the ground: still landed
    assert set(feed.run(0.5)) == {LandState.LANDED}
    feed.contact = False
    assert set(feed.run(0.05)) == {LandState.LANDED}  # 50 ms off the ground: a flicker
    feed.contact = True
    assert set(feed.run(0.2)) == {LandState.LANDED}
    feed.contact, feed.velocity = False, (0.0, 0.0, 0.6)  # lift-off
    states = feed.run(0.5)
    assert _first(states, LandState.IN_AIR) == pytest.approx(PARAMS.trigger_time / 10, abs=2 * DT)
    assert feed.detector.took_off_at == pytest.approx(feed.t - 0.5 + PARAMS.trigger_time / 10, abs=2 * DT)
    assert set(states[round(0.1 / DT) :]) == {LandState.IN_AIR}


def test_events_fire_once_per_transition() -> None:
    feed = Feed()
    feed.touch_down()
    landed_events = took_off_events = 0
    for phase in ("land", "fly"):
        if phase == "fly":
            feed.contact, feed.velocity, feed.thrust = False, (0.0, 0.0, 1.0), 1.2 * HOVER
        for _ in range(1500):
            feed.run(DT)
            landed_events += feed.detector.just_landed
            took_off_events += feed.detector.just_took_off
    assert (landed_events, took_off_events) == (1, 1)


def test_disarmed_is_landed_on_the_gear_and_in_air_off_it() -> None:
    feed = Feed()
    feed.armed, feed.contact = False, True
    assert feed.run(DT) == [LandState.LANDED]  # at once: a parked vehicle
    feed.armed = True
    assert set(feed.run(0.5)) == {LandState.LANDED}  # arming does not unland it
    feed.armed, feed.contact = False, False
    assert feed.run(DT) == [LandState.IN_AIR]  # disarmed and falling


def test_bad_input_is_refused_and_changes_nothing() -> None:
    feed = Feed()
    feed.touch_down()
    feed.run(0.5)
    before = (feed.detector.state, feed.t)
    with pytest.raises(ValueError, match="backwards"):
        feed.detector.update(feed.t - 0.1, True, True, (0.0, 0.0, 0.0), (0.0, 0.0, 0.0), 0.0, HOVER)
    with pytest.raises(ValueError, match="finite"):
        feed.detector.update(feed.t + DT, True, True, (math.nan, 0.0, 0.0), (0.0, 0.0, 0.0), 0.0, HOVER)
    with pytest.raises(ValueError, match="hover thrust"):
        feed.detector.update(feed.t + DT, True, True, (0.0, 0.0, 0.0), (0.0, 0.0, 0.0), 0.0, 0.0)
    assert (feed.detector.state, feed.t) == before
    states = feed.run(1.0)  # and it carries on as if nothing happened
    assert states[-1] is LandState.LANDED
