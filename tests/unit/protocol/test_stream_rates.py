"""The default streams (uavm_sitl.contracts.stream_rates): messages of the dialect that the vehicle builds."""

from __future__ import annotations

from types import ModuleType

from firmware_sim.io.mavlink.messages import BUILDERS, DEFAULT_INTERVALS_US
from uavm_sitl.contracts.stream_rates import DEFAULT_RATES_HZ, interval_us, intervals_us_by_id


def test_every_default_stream_is_a_message_the_vehicle_builds(dialect: ModuleType) -> None:
    by_id = intervals_us_by_id(dialect)
    assert [dialect.mavlink_map[i].msgname for i in by_id] == list(DEFAULT_RATES_HZ)
    assert set(by_id) <= set(BUILDERS)
    assert by_id == DEFAULT_INTERVALS_US


def test_an_interval_is_the_rounded_period() -> None:
    assert (interval_us(50.0), interval_us(30.0), interval_us(0.5)) == (20_000, 33_333, 2_000_000)
