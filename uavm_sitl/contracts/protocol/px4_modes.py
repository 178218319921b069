"""PX4 flight modes as MAVLink carries them.

PX4 packs its mode into HEARTBEAT.custom_mode as
``custom_mode = (sub_mode << 24) | (main_mode << 16)`` (the low 16 bits are
reserved, zero) and announces that with ``MAV_MODE_FLAG_CUSTOM_MODE_ENABLED`` in
base_mode and ``MAV_AUTOPILOT_PX4``. MAV_CMD_DO_SET_MODE (176) requests a mode
with param1 = base_mode (the custom-mode flag set), param2 = main mode,
param3 = sub mode; MAVSDK leaves unused parameters NaN.

Interface:

- :class:`Px4Mode` -- the supported modes; ``int(mode)`` is the custom_mode,
  ``mode.main`` / ``mode.sub`` its parts, ``mode.label`` PX4's name ("AUTO.LOITER");
- :func:`custom_mode` -- ``(main, sub)`` -> custom_mode;
- :func:`mode_from_custom_mode`, :func:`mode_from_main_sub`,
  :func:`mode_from_do_set_mode`, :func:`mode_from_label` -- decoding, raising
  :class:`~uavm_sitl.contracts.errors.UnknownModeError` for anything else.

The MAVLink values named here (MAV_MODE_FLAG, MAV_AUTOPILOT) are :mod:`.enums`'.
"""

from __future__ import annotations

import math
from enum import IntEnum

from uavm_sitl.contracts.errors import UnknownModeError
from uavm_sitl.contracts.protocol.enums import MavModeFlag

# PX4 px4_custom_mode.h
MAIN_POSCTL = 3
MAIN_AUTO = 4
MAIN_OFFBOARD = 6
SUB_NONE = 0
SUB_AUTO_TAKEOFF = 2
SUB_AUTO_LOITER = 3
SUB_AUTO_MISSION = 4
SUB_AUTO_RTL = 5
SUB_AUTO_LAND = 6

_MAIN_NAMES = {MAIN_POSCTL: "POSCTL", MAIN_AUTO: "AUTO", MAIN_OFFBOARD: "OFFBOARD"}


def custom_mode(main: int, sub: int = SUB_NONE) -> int:
    """PX4's ``custom_mode`` of a main and sub mode (each 0..255)."""
    if not (0 <= main <= 255 and 0 <= sub <= 255):
        raise UnknownModeError(f"PX4 main/sub mode {main}/{sub} out of range 0..255")
    return (sub << 24) | (main << 16)


class Px4Mode(IntEnum):
    """The PX4 modes the vehicle supports; the value is HEARTBEAT.custom_mode."""

    POSCTL = custom_mode(MAIN_POSCTL)
    OFFBOARD = custom_mode(MAIN_OFFBOARD)
    AUTO_TAKEOFF = custom_mode(MAIN_AUTO, SUB_AUTO_TAKEOFF)
    AUTO_LOITER = custom_mode(MAIN_AUTO, SUB_AUTO_LOITER)
    AUTO_MISSION = custom_mode(MAIN_AUTO, SUB_AUTO_MISSION)
    AUTO_RTL = custom_mode(MAIN_AUTO, SUB_AUTO_RTL)
    AUTO_LAND = custom_mode(MAIN_AUTO, SUB_AUTO_LAND)

    @property
    def main(self) -> int:
        """PX4 main mode (bits 16..23)."""
        return (self.value >> 16) & 0xFF

    @property
    def sub(self) -> int:
        """PX4 sub mode (bits 24..31); 0 for modes without one."""
        return (self.value >> 24) & 0xFF

    @property
    def label(self) -> str:
        """PX4's spelling: "POSCTL", "OFFBOARD", "AUTO.LOITER", ..."""
        return self.name.replace("_", ".", 1)


_BY_MAIN_SUB = {(m.main, m.sub): m for m in Px4Mode}
_BY_LABEL = {m.label: m for m in Px4Mode}


def _supported() -> str:
    return ", ".join(m.label for m in Px4Mode)


def mode_from_main_sub(main: int, sub: int = SUB_NONE) -> Px4Mode:
    """The mode of a PX4 main/sub pair; AUTO needs a sub mode, the others take none."""
    try:
        return _BY_MAIN_SUB[(main, sub)]
    except KeyError:
        pass
    main_name = _MAIN_NAMES.get(main, f"main mode {main}")
    if main == MAIN_AUTO and sub == SUB_NONE:
        raise UnknownModeError(f"PX4 AUTO needs a sub mode; supported: {_supported()}")
    raise UnknownModeError(f"unsupported PX4 mode {main_name} (sub mode {sub}); supported: {_supported()}")


def mode_from_custom_mode(value: int) -> Px4Mode:
    """Decode HEARTBEAT.custom_mode; its reserved low 16 bits must be zero."""
    if not 0 <= value <= 0xFFFFFFFF:
        raise UnknownModeError(f"custom_mode {value} is not a uint32")
    if value & 0xFFFF:
        raise UnknownModeError(f"custom_mode {value:#010x} has reserved bits 0..15 set; not a PX4 mode")
    return mode_from_main_sub((value >> 16) & 0xFF, (value >> 24) & 0xFF)


def mode_from_label(label: str) -> Px4Mode:
    """The mode named ``label`` ("AUTO.LOITER", case-insensitive; "AUTO_LOITER" too)."""
    key = label.strip().upper().replace("_", ".", 1)
    try:
        return _BY_LABEL[key]
    except KeyError:
        raise UnknownModeError(f"unknown PX4 mode {label!r}; supported: {_supported()}") from None


def mode_from_do_set_mode(param1: float, param2: float, param3: float = math.nan) -> Px4Mode:
    """Decode MAV_CMD_DO_SET_MODE: param1 base_mode, param2 main mode, param3 sub mode (NaN = none).

    param1 must carry MAV_MODE_FLAG_CUSTOM_MODE_ENABLED (other base-mode bits,
    such as the armed flag MAVSDK copies in, are ignored as PX4 does).
    """
    base = _integral("param1 (base mode)", param1)
    if not base & MavModeFlag.CUSTOM_MODE_ENABLED:
        raise UnknownModeError(
            f"DO_SET_MODE base mode {base} lacks MAV_MODE_FLAG_CUSTOM_MODE_ENABLED; only PX4 custom modes are supported"
        )
    main = _integral("param2 (main mode)", param2)
    sub = SUB_NONE if math.isnan(param3) else _integral("param3 (sub mode)", param3)
    return mode_from_main_sub(main, sub)


def _integral(what: str, value: float) -> int:
    """``value`` as an int in 0..255, or UnknownModeError (NaN, Inf, fractions, out of range)."""
    if not math.isfinite(value) or value != int(value) or not 0 <= value <= 255:
        raise UnknownModeError(f"DO_SET_MODE {what} must be an integer 0..255, got {value!r}")
    return int(value)
