"""The MAVLink enum values the vehicle and the ground side use, named once.

The values are common.xml's. They are written here rather than read from pymavlink because the
vehicle's core imports no MAVLink code; tests/unit/protocol/test_enums.py checks every one
against pymavlink's generated dialect (and so do the hand-written enums of
:mod:`.mission_items` and :mod:`.param_codec`).

Each class is one common.xml enum with the entries this project uses, named without the
enum's prefix (``MavSeverity.INFO`` is MAV_SEVERITY_INFO); an ``int`` everywhere an int goes.

- :class:`MavSeverity` (MAV_SEVERITY, STATUSTEXT), :class:`MavState` (MAV_STATE, HEARTBEAT's
  system_status), :class:`MavLandedState` (MAV_LANDED_STATE), :class:`MavBatteryChargeState`
  (MAV_BATTERY_CHARGE_STATE): complete, for their names;
- :class:`MavType`, :class:`MavAutopilot`, :class:`MavModeFlag`: what HEARTBEATs carry here;
- :class:`MavMissionResult` (MAV_MISSION_RESULT, MISSION_ACK), :class:`MavMissionType`
  (MAV_MISSION_TYPE), :class:`MissionState`
  (MISSION_STATE, MISSION_CURRENT's mission_state), :class:`MissionMode` (MISSION_CURRENT's
  mission_mode: the field's documented values, common.xml has no enum for them);
- :data:`MAV_CMD_SET_MESSAGE_INTERVAL`: a command outside missions (a mission item's commands
  are :class:`~uavm_sitl.contracts.protocol.mission_items.MavCmd`).
"""

from __future__ import annotations

from enum import IntEnum
from typing import Final


class MavSeverity(IntEnum):
    """MAV_SEVERITY: 0 most severe .. 7 least."""

    EMERGENCY = 0
    ALERT = 1
    CRITICAL = 2
    ERROR = 3
    WARNING = 4
    NOTICE = 5
    INFO = 6
    DEBUG = 7


class MavState(IntEnum):
    """MAV_STATE (HEARTBEAT.system_status)."""

    UNINIT = 0
    BOOT = 1
    CALIBRATING = 2
    STANDBY = 3
    ACTIVE = 4
    CRITICAL = 5
    EMERGENCY = 6
    POWEROFF = 7
    FLIGHT_TERMINATION = 8


class MavLandedState(IntEnum):
    """MAV_LANDED_STATE (EXTENDED_SYS_STATE.landed_state)."""

    UNDEFINED = 0
    ON_GROUND = 1
    IN_AIR = 2
    TAKEOFF = 3
    LANDING = 4


class MavBatteryChargeState(IntEnum):
    """MAV_BATTERY_CHARGE_STATE (BATTERY_STATUS.charge_state)."""

    UNDEFINED = 0
    OK = 1
    LOW = 2
    CRITICAL = 3
    EMERGENCY = 4
    FAILED = 5
    UNHEALTHY = 6
    CHARGING = 7


class MavType(IntEnum):
    """MAV_TYPE entries of ground-side HEARTBEATs (the vehicle's own type is set at the MAVLink edge)."""

    GENERIC = 0
    GCS = 6


class MavAutopilot(IntEnum):
    """MAV_AUTOPILOT: the vehicle says PX4; a ground station INVALID (no autopilot)."""

    INVALID = 8
    PX4 = 12


class MavModeFlag(IntEnum):
    """MAV_MODE_FLAG bits of HEARTBEAT.base_mode (and DO_SET_MODE's param1)."""

    CUSTOM_MODE_ENABLED = 1
    SAFETY_ARMED = 128


class MavMissionResult(IntEnum):
    """MAV_MISSION_RESULT (MISSION_ACK.type); pymavlink names the entries MAV_MISSION_<name>."""

    ACCEPTED = 0
    ERROR = 1
    UNSUPPORTED_FRAME = 2
    UNSUPPORTED = 3
    NO_SPACE = 4
    INVALID = 5
    INVALID_PARAM1 = 6
    INVALID_PARAM2 = 7
    INVALID_PARAM3 = 8
    INVALID_PARAM4 = 9
    INVALID_PARAM5_X = 10
    INVALID_PARAM6_Y = 11
    INVALID_PARAM7 = 12
    INVALID_SEQUENCE = 13
    DENIED = 14
    OPERATION_CANCELLED = 15


class MavMissionType(IntEnum):
    """MAV_MISSION_TYPE (the mission protocol's messages' mission_type)."""

    MISSION = 0
    FENCE = 1
    RALLY = 2
    ALL = 255


class MissionState(IntEnum):
    """MISSION_STATE (MISSION_CURRENT.mission_state)."""

    UNKNOWN = 0
    NO_MISSION = 1
    NOT_STARTED = 2
    ACTIVE = 3
    PAUSED = 4
    COMPLETE = 5


class MissionMode(IntEnum):
    """MISSION_CURRENT.mission_mode: whether the vehicle is in its mission mode (no common.xml enum)."""

    UNKNOWN = 0
    ACTIVE = 1
    SUSPENDED = 2


MAV_CMD_SET_MESSAGE_INTERVAL: Final = 511
