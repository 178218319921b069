"""PX4 custom_mode encoding and DO_SET_MODE decoding."""

from __future__ import annotations

import math

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from uavm_sitl.contracts.errors import UavmError, UnknownModeError
from uavm_sitl.contracts.protocol.enums import MavModeFlag
from uavm_sitl.contracts.protocol.px4_modes import (
    Px4Mode,
    custom_mode,
    mode_from_custom_mode,
    mode_from_do_set_mode,
    mode_from_label,
    mode_from_main_sub,
)

# The values MAVSDK 4.1.0 decodes (measured against MAVSDK-Python 4.1.0, tests/sitl/test_mavsdk.py).
OBSERVED = {
    "POSCTL": 196608,
    "OFFBOARD": 393216,
    "AUTO.TAKEOFF": 33816576,
    "AUTO.LOITER": 50593792,
    "AUTO.MISSION": 67371008,
    "AUTO.RTL": 84148224,
    "AUTO.LAND": 100925440,
}


@pytest.mark.parametrize(("label", "value"), sorted(OBSERVED.items()))
def test_custom_mode_values(label: str, value: int) -> None:
    mode = mode_from_label(label)
    assert mode.label == label and int(mode) == value
    assert mode_from_custom_mode(value) is mode
    assert custom_mode(mode.main, mode.sub) == value


def test_every_mode_is_covered() -> None:
    assert {m.label for m in Px4Mode} == set(OBSERVED)


def test_main_and_sub() -> None:
    assert (Px4Mode.AUTO_LOITER.main, Px4Mode.AUTO_LOITER.sub) == (4, 3)
    assert (Px4Mode.OFFBOARD.main, Px4Mode.OFFBOARD.sub) == (6, 0)
    assert (Px4Mode.POSCTL.main, Px4Mode.POSCTL.sub) == (3, 0)


@pytest.mark.parametrize(
    ("p1", "p2", "p3", "mode"),
    [
        (1, 4, 3, Px4Mode.AUTO_LOITER),  # MAVSDK hold
        (129, 4, 5, Px4Mode.AUTO_RTL),  # armed flag copied into base mode
        (1, 4, 4, Px4Mode.AUTO_MISSION),
        (1, 6, math.nan, Px4Mode.OFFBOARD),  # MAVSDK offboard.start: p3 unset
        (1, 6, 0, Px4Mode.OFFBOARD),  # MAVProxy `long DO_SET_MODE 1 6 0`
        (1.0, 3.0, math.nan, Px4Mode.POSCTL),
        (1, 4, 2, Px4Mode.AUTO_TAKEOFF),
        (1, 4, 6, Px4Mode.AUTO_LAND),
    ],
)
def test_do_set_mode(p1: float, p2: float, p3: float, mode: Px4Mode) -> None:
    assert mode_from_do_set_mode(p1, p2, p3) is mode


def test_do_set_mode_default_p3_is_none() -> None:
    assert mode_from_do_set_mode(MavModeFlag.CUSTOM_MODE_ENABLED, 6) is Px4Mode.OFFBOARD


@pytest.mark.parametrize(
    ("p1", "p2", "p3", "message"),
    [
        (0, 4, 3, "CUSTOM_MODE_ENABLED"),
        (MavModeFlag.SAFETY_ARMED, 4, 3, "CUSTOM_MODE_ENABLED"),
        (math.nan, 4, 3, "param1"),
        (1, math.nan, 3, "param2"),
        (1, 4.5, 3, "param2"),
        (1, math.inf, 3, "param2"),
        (1, 300, 0, "param2"),
        (1, 4, math.nan, "AUTO needs a sub mode"),
        (1, 4, 0, "AUTO needs a sub mode"),
        (1, 4, 9, "unsupported PX4 mode AUTO"),
        (1, 1, 0, "main mode 1"),  # MANUAL: not supported
        (1, 7, 0, "main mode 7"),  # STABILIZED
        (1, 3, 1, "POSCTL"),  # POSCTL.ORBIT
        (1, 6, 2, "OFFBOARD"),
        (1, 4, -1, "param3"),
    ],
)
def test_do_set_mode_errors(p1: float, p2: float, p3: float, message: str) -> None:
    with pytest.raises(UnknownModeError, match=message) as info:
        mode_from_do_set_mode(p1, p2, p3)
    assert isinstance(info.value, UavmError) and isinstance(info.value, ValueError)


def test_unsupported_errors_list_the_supported_modes() -> None:
    with pytest.raises(UnknownModeError, match="AUTO.LOITER"):
        mode_from_main_sub(2, 0)


@pytest.mark.parametrize("value", [0, 1, 0x0003FFFF, 2**32, -1, 8 << 16])
def test_bad_custom_modes(value: int) -> None:
    with pytest.raises(UnknownModeError):
        mode_from_custom_mode(value)


@settings(deadline=None, derandomize=True)
@given(st.integers(0, 2**32 - 1))
def test_custom_mode_decodes_only_the_supported_values(value: int) -> None:
    supported = {int(m) for m in Px4Mode}
    if value in supported:
        assert int(mode_from_custom_mode(value)) == value
    else:
        with pytest.raises(UnknownModeError):
            mode_from_custom_mode(value)


@settings(deadline=None, derandomize=True)
@given(st.integers(0, 255), st.integers(0, 255))
def test_custom_mode_layout(main: int, sub: int) -> None:
    value = custom_mode(main, sub)
    assert value >> 24 == sub and (value >> 16) & 0xFF == main and value & 0xFFFF == 0


def test_custom_mode_range() -> None:
    with pytest.raises(UnknownModeError):
        custom_mode(256, 0)


def test_labels() -> None:
    assert mode_from_label("auto.loiter") is Px4Mode.AUTO_LOITER
    assert mode_from_label("AUTO_RTL") is Px4Mode.AUTO_RTL
    with pytest.raises(UnknownModeError, match="unknown PX4 mode 'ACRO'"):
        mode_from_label("ACRO")
