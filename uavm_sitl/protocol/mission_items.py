"""The mission-item vocabulary both sides share: the MAV_FRAME and MAV_CMD values of the vehicle's missions.

The vehicle (:mod:`firmware_sim.flight.mission`) accepts exactly these; the ground
client's mission files (:mod:`gcs.mission_file`) produce only these. Values are
common.xml's and the UAV-M dialect's (uavm.xml); tests check them against the
generated dialect.
"""

from __future__ import annotations

from enum import IntEnum

#: MISSION_ITEM_INT's x/y scale for local frames and the end-effector item (m * 1e4) and for global ones (degE7).
LOCAL_XY_SCALE = 1e4
GLOBAL_XY_SCALE = 1e7


class MavFrame(IntEnum):
    """The MAV_FRAME values mission items may use (common.xml)."""

    GLOBAL = 0
    LOCAL_NED = 1
    MISSION = 2
    GLOBAL_RELATIVE_ALT = 3
    GLOBAL_INT = 5
    GLOBAL_RELATIVE_ALT_INT = 6


class MavCmd(IntEnum):
    """The supported MAV_CMD values of mission items (common.xml, and the UAV-M dialect's uavm.xml)."""

    NAV_WAYPOINT = 16
    NAV_LOITER_TIME = 19
    NAV_RETURN_TO_LAUNCH = 20
    NAV_LAND = 21
    NAV_TAKEOFF = 22
    DO_CHANGE_SPEED = 178
    UAVM_EE_SETPOINT = 56000
