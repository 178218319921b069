"""The hand-written MAVLink enum values (uavm_sitl.contracts.protocol: enums, mission_items, param_codec) are pymavlink's.

The one place they are checked against the generated dialect: every entry by its
pymavlink name, and the enums written out for their names completely.
"""

from __future__ import annotations

from enum import IntEnum
from types import ModuleType

import pytest

from uavm_sitl.contracts.protocol import enums
from uavm_sitl.contracts.protocol.enums import (
    MavAutopilot,
    MavBatteryChargeState,
    MavLandedState,
    MavMissionResult,
    MavMissionType,
    MavModeFlag,
    MavSeverity,
    MavState,
    MavType,
    MissionMode,
    MissionState,
)
from uavm_sitl.contracts.protocol.mission_items import MavCmd, MavFrame
from uavm_sitl.contracts.protocol.param_codec import MavParamType

#: Each hand-written enum, the prefix of its entries' pymavlink names, and whether it lists every entry.
PREFIXES: dict[type[IntEnum], tuple[str, bool]] = {
    MavSeverity: ("MAV_SEVERITY_", True),
    MavState: ("MAV_STATE_", True),
    MavLandedState: ("MAV_LANDED_STATE_", True),
    MavBatteryChargeState: ("MAV_BATTERY_CHARGE_STATE_", True),
    MavType: ("MAV_TYPE_", False),
    MavAutopilot: ("MAV_AUTOPILOT_", False),
    MavModeFlag: ("MAV_MODE_FLAG_", False),
    MavMissionResult: ("MAV_MISSION_", True),
    MavMissionType: ("MAV_MISSION_TYPE_", True),
    MissionState: ("MISSION_STATE_", True),
    MavFrame: ("MAV_FRAME_", False),
    MavCmd: ("MAV_CMD_", False),
    MavParamType: ("MAV_PARAM_TYPE_", False),
}
#: The enums the dialect names (for the complete ones).
ENUM_NAMES = {MavSeverity: "MAV_SEVERITY", MavState: "MAV_STATE", MavLandedState: "MAV_LANDED_STATE",
              MavBatteryChargeState: "MAV_BATTERY_CHARGE_STATE", MavMissionResult: "MAV_MISSION_RESULT",
              MavMissionType: "MAV_MISSION_TYPE", MissionState: "MISSION_STATE"}  # fmt: skip


def test_every_enum_of_the_module_is_checked_here() -> None:
    declared = {v for v in vars(enums).values() if isinstance(v, type) and issubclass(v, IntEnum) and v.__module__ == enums.__name__}
    assert declared - {MissionMode} <= set(PREFIXES)


@pytest.mark.parametrize("kind", list(PREFIXES), ids=lambda k: k.__name__)
def test_every_entry_is_the_dialects(dialect: ModuleType, kind: type[IntEnum]) -> None:
    prefix, complete = PREFIXES[kind]
    for entry in kind:
        assert getattr(dialect, prefix + entry.name) == entry.value, entry
    if complete:
        listed = {value for value, e in dialect.enums[ENUM_NAMES[kind]].items() if not e.name.endswith("_ENUM_END")}
        assert {int(e) for e in kind} == listed


def test_the_commands_and_the_mission_mode_field(dialect: ModuleType) -> None:
    assert enums.MAV_CMD_SET_MESSAGE_INTERVAL == dialect.MAV_CMD_SET_MESSAGE_INTERVAL
    assert "mission_mode" in dialect.MAVLink_mission_current_message.fieldnames  # MissionMode: the field's values
