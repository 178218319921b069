"""The battery model: power scaling, drain, the SITL floor, voltage."""

from __future__ import annotations

import pytest

from firmware_sim.core.battery import Battery
from uavm_sitl.contracts.params import ParamSet

HOVER_N = 500.0


def test_hover_drain_matches_power_over_voltage() -> None:
    params = ParamSet({"SIM_BAT_MIN_PCT": 0})
    battery = Battery(params, HOVER_N)
    assert battery.voltage_v == pytest.approx(12 * 4.2)
    assert battery.power_w(True, HOVER_N) == pytest.approx(6050.0)
    assert battery.power_w(True, 2 * HOVER_N) == pytest.approx(50.0 + 6000.0 * 2**1.5)
    assert battery.power_w(False, HOVER_N) == pytest.approx(50.0)
    for _ in range(1000):
        battery.update(True, HOVER_N, 1e-3)
    expected_mah = 6050.0 / battery.voltage_v / 3.6  # 1 s at ~ 120 A
    assert battery.consumed_mah == pytest.approx(expected_mah, rel=1e-3)
    assert battery.state().energy_j == pytest.approx(6050.0)


def test_the_sitl_floor_stops_the_drain() -> None:
    params = ParamSet({"SIM_BAT_MIN_PCT": 90, "BAT1_CAPACITY": 100})
    battery = Battery(params, HOVER_N)
    for _ in range(20_000):
        battery.update(True, HOVER_N, 1e-3)
    assert battery.remaining == pytest.approx(0.9)
    assert battery.voltage_v == pytest.approx(12 * (3.5 + 0.7 * 0.9))


def test_an_empty_battery_reads_empty_cells() -> None:
    params = ParamSet({"SIM_BAT_MIN_PCT": 0, "BAT1_CAPACITY": 100})
    battery = Battery(params, HOVER_N)
    for _ in range(10_000):
        battery.update(True, HOVER_N, 1e-3)
    assert battery.remaining == 0.0 and battery.voltage_v == pytest.approx(12 * 3.5)
