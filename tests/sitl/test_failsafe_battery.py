"""The battery failsafe in simulation time, and which failsafes clear when their cause ends, against a real ``firmware-sim``.

The battery is made to drain in under two seconds of simulation time and
independently of the flight: a 100 mAh pack (BAT1_CAPACITY, the registry's
minimum) powering a constant SIM_BAT_IDLE_W with SIM_BAT_HOVER_W = 0 (so the
thrust, and with it the dynamics, play no part) and no SITL floor
(SIM_BAT_MIN_PCT = 0). The steps at which the warning (BAT_LOW_THR) and the
action (BAT_CRIT_THR, COM_LOW_BAT_ACT) fire are read from the vehicle's
``--log`` events and compared with :class:`firmware_sim.core.battery.Battery` run
in-process, which must itself agree with the closed form of its model (below),
at ``--speed 1``, ``10`` and ``max``.

Closed form: the pack of N cells at open-circuit voltage N u, u = 3.5 + 0.7 r
(r the remaining fraction), delivers power P, so the charge q (mAh) drawn obeys
u dq = P / (3.6 N) dt, with dq = -(C / 0.7) du; integrated from full (u0 = 4.2 V),
t(r) = 3.6 N C (u0^2 - u^2) / (1.4 P).

What clears: the GCS-loss failsafe when heartbeats come back (tests/sitl/test_flight_modes.py),
offboard loss when set-points come back (here). The battery failsafe is latched, as
PX4's battery warning, which "propagates only if the state is higher": once
critical, it stays critical until the vehicle restarts, even if the remaining charge
reads full again (here: BAT1_CAPACITY raised in flight); the operator can still take
over with a mode change, and the action does not fire a second time.
"""

from __future__ import annotations

import signal
from pathlib import Path
from typing import Any

import pytest
from pymavlink import mavutil

from firmware_sim.core.battery import CELL_EMPTY_V, CELL_FULL_V, Battery
from uavm_sitl.contracts.params import ParamSet
from uavm_sitl.contracts.protocol.px4_modes import Px4Mode

from .conftest import Sim, start_sim, stop_sim

M = mavutil.mavlink
DT_S = 0.001  # SIM_DT's default: the step of the logged event times
FAST_DRAIN = {
    "BAT1_CAPACITY": 100.0,  # mAh
    "SIM_BAT_MIN_PCT": 0.0,
    "SIM_BAT_HOVER_W": 0.0,  # power independent of thrust: the drain does not depend on the flight
    "SIM_BAT_IDLE_W": 6000.0,  # W
    "BAT_LOW_THR": 0.5,
    "BAT_CRIT_THR": 0.4,
    "COM_LOW_BAT_ACT": 2,  # land
}
POSITION_ONLY = 0b0000_1101_1111_1000  # SET_POSITION_TARGET_LOCAL_NED: position and yaw used


def _sets(values: dict[str, float]) -> list[str]:
    return [arg for name, value in values.items() for arg in ("--set", f"{name}={value:g}")]


def _predicted_steps(values: dict[str, float]) -> tuple[int, int]:
    """(low, critical): the first steps whose remaining charge is at or below BAT_LOW_THR / BAT_CRIT_THR (in-process)."""
    params = ParamSet(values)
    battery = Battery(params, hover_thrust_n=1.0)
    low: int | None = None
    for step in range(100_000):
        battery.update(True, 1.0, DT_S)  # as the node: update, then the commander's check, in the same step
        if low is None and battery.remaining <= params["BAT_LOW_THR"]:
            low = step
        if battery.remaining <= params["BAT_CRIT_THR"]:
            assert low is not None
            return low, step
    raise AssertionError("the battery never reached BAT_CRIT_THR")


def _closed_form_s(values: dict[str, float], remaining: float) -> float:
    """Simulation time (s) at which the model's remaining charge reaches ``remaining`` (module docstring)."""
    params = ParamSet(values)
    cells, capacity, power = params["BAT1_N_CELLS"], params["BAT1_CAPACITY"], params["SIM_BAT_IDLE_W"]
    u = CELL_EMPTY_V + (CELL_FULL_V - CELL_EMPTY_V) * remaining
    return 3.6 * cells * capacity * (CELL_FULL_V**2 - u**2) / (2 * (CELL_FULL_V - CELL_EMPTY_V) * power)


def _event_times(log: Path, text: str) -> list[float]:
    """Simulation times (s) of the logged events containing ``text``."""
    return [float(line.split()[0]) for line in (log / "events.log").read_text().splitlines() if text in line]


def _heartbeat(sim: Sim, sim_seconds: float = 3.0, cond: Any = lambda m: True) -> Any:
    return sim.wait_for("HEARTBEAT", sim_seconds, lambda m: m.get_srcSystem() == sim.sysid and cond(m))


def test_the_prediction_agrees_with_the_closed_form_of_the_model() -> None:
    low, critical = _predicted_steps(FAST_DRAIN)
    # forward Euler on 1 ms steps against the exact integral: within two steps
    assert low * DT_S == pytest.approx(_closed_form_s(FAST_DRAIN, 0.5), abs=2 * DT_S)
    assert critical * DT_S == pytest.approx(_closed_form_s(FAST_DRAIN, 0.4), abs=2 * DT_S)
    assert 1.0 < low * DT_S < critical * DT_S < 2.0  # fast enough for --speed 1, after the client is connected


@pytest.mark.parametrize("speed", ["1", "10", "max"])
def test_battery_failsafe_fires_at_the_predicted_step_at_every_speed(tmp_path: Path, speed: str) -> None:
    log = tmp_path / "log"
    sim = start_sim(*_sets(FAST_DRAIN), "--log", str(log), speed=speed)
    try:
        _heartbeat(sim, 5.0, lambda m: m.custom_mode == Px4Mode.AUTO_LAND)
        sim.proc.send_signal(signal.SIGTERM)
        assert sim.proc.wait(timeout=30) == 0
    finally:
        stop_sim(sim)
    low, critical = _predicted_steps(FAST_DRAIN)
    warned = _event_times(log, "Low battery: 50% remaining")
    acted = _event_times(log, "Failsafe: battery critical (40%), AUTO.LAND")
    assert warned == [pytest.approx(low * DT_S, abs=1e-9)]
    assert acted == [pytest.approx(critical * DT_S, abs=1e-9)]
    assert _event_times(log, "Critical battery") == []  # the action, not the warning-only text, since airborne


def test_the_battery_failsafe_is_latched_but_the_operator_can_take_over() -> None:
    sim = start_sim(*_sets(FAST_DRAIN))
    try:
        _heartbeat(sim, 5.0, lambda m: m.custom_mode == Px4Mode.AUTO_LAND)
        assert sim.command_long(M.MAV_CMD_DO_SET_MODE, 1, 4, 3).result == M.MAV_RESULT_ACCEPTED  # AUTO.LOITER
        # the charge keeps falling (to 0 %), yet the action does not fire again: the vehicle stays in hold
        beats = sim.collect(2.0, lambda m: m.get_type() == "HEARTBEAT" and m.get_srcSystem() == sim.sysid)
        assert beats and all(b.custom_mode == Px4Mode.AUTO_LOITER and b.system_status == M.MAV_STATE_CRITICAL for b in beats)
        # the cause "ends": a far larger pack in flight makes the remaining charge read full again
        sim.mav.mav.param_set_send(sim.sysid, 1, b"BAT1_CAPACITY", 1e6, M.MAV_PARAM_TYPE_REAL32)
        sim.wait_for("PARAM_VALUE", 2.0, lambda m: m.param_id == "BAT1_CAPACITY" and m.param_value == 1e6)
        status = sim.wait_for("SYS_STATUS", 2.0, lambda m: m.get_srcSystem() == sim.sysid)
        assert status.battery_remaining >= 99
        assert not status.onboard_control_sensors_health & M.MAV_SYS_STATUS_SENSOR_BATTERY  # still unhealthy
        assert _heartbeat(sim).system_status == M.MAV_STATE_CRITICAL  # latched until restart
        texts = sim.texts()
        assert sum("Failsafe: battery critical" in t for t in texts) == 1 and sum("Low battery" in t for t in texts) <= 1
    finally:
        stop_sim(sim)


def _stream(sim: Sim, ned: tuple[float, float, float], sim_seconds: float) -> None:
    """A position set-point every 50 ms of simulation time for ``sim_seconds``."""
    next_ms, end_ms = sim.sim_ms, sim.sim_ms + sim_seconds * 1000
    while sim.sim_ms < end_ms:
        if sim.sim_ms >= next_ms:
            sim.mav.mav.set_position_target_local_ned_send(
                sim.sim_ms, sim.sysid, 1, M.MAV_FRAME_LOCAL_NED, POSITION_ONLY, *ned, 0, 0, 0, 0, 0, 0, 0.0, 0.0
            )
            next_ms += 50
        sim.recv()


def test_offboard_loss_clears_when_setpoints_come_back() -> None:
    sim = start_sim("--set", "COM_OF_LOSS_T=0.5", "--set", "COM_OBL_ACT=1", speed="2")  # set-points streamed from this process: 0.5 s is 0.25 s of wall time
    try:
        _stream(sim, (0.0, 0.0, -3.0), 0.2)
        assert sim.command_long(M.MAV_CMD_DO_SET_MODE, 1, 6).result == M.MAV_RESULT_ACCEPTED
        _stream(sim, (0.0, 0.0, -3.0), 0.3)
        sim.wait_for("STATUSTEXT", 3.0, lambda m: "Failsafe: offboard set-points lost" in m.text)
        assert _heartbeat(sim).system_status == M.MAV_STATE_CRITICAL
        assert _heartbeat(sim).custom_mode == Px4Mode.AUTO_LOITER
        _stream(sim, (0.0, 0.0, -3.0), 0.2)  # the cause ends
        assert any("Offboard set-points received again" in t for t in sim.texts())
        beat = _heartbeat(sim, 2.0, lambda m: m.system_status != M.MAV_STATE_CRITICAL)
        assert beat.system_status == M.MAV_STATE_ACTIVE and beat.custom_mode == Px4Mode.AUTO_LOITER  # no switch back by itself
        _stream(sim, (0.0, 0.0, -3.0), 0.2)  # the stream goes on (the waits above outlast COM_OF_LOSS_T)
        assert sim.command_long(M.MAV_CMD_DO_SET_MODE, 1, 6).result == M.MAV_RESULT_ACCEPTED  # offboard again
    finally:
        stop_sim(sim)
