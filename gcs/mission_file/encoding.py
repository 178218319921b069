"""A plan as MISSION_ITEM_INT fields (upload).

UAV positions go out in MAV_FRAME_LOCAL_NED (origin home, x north / y east in m * 1e4, z down
in m), exact to 0.1 mm and without geodesy; ``position_frame="global_relative_alt_int"`` sends
latitude/longitude (degE7) through ``home`` instead. End-effector poses travel in {f} (FLU) as
MAV_CMD_UAVM_EE_SETPOINT defines: x/y m * 1e4, z m, roll/pitch/yaw in rad.

Interface
---------
- :func:`to_mission_items` ``(plan, home=None, *, position_frame="local_ned") -> list[ItemFields]``:
  seq 0..n-1, floats already float32, NaN where MAVLink says "unset".
- :data:`PositionFrame` ("local_ned" | "global_relative_alt_int").
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal

from gcs.mission_file.items import EndEffector, Hold, Item, Land, ReturnToLaunch, Speed, Takeoff, Waypoint
from gcs.mission_file.plan import MissionPlan
from gcs.mission_file.wire import HomeLike, _f32, _f32_within
from uavm_sitl.contracts.limits import EE_MAX_PITCH, EE_MAX_ROLL_YAW
from uavm_sitl.contracts.protocol.mission_items import (
    GLOBAL_XY_SCALE,
    LOCAL_XY_SCALE,
    ItemFields,
    MavCmd,
    MavFrame,
    here_xy,
)

PositionFrame = Literal["local_ned", "global_relative_alt_int"]


_NAN = math.nan


@dataclass(frozen=True)
class _Positions:
    """How UAV positions go on the wire: LOCAL_NED (m * 1e4, z down) or GLOBAL_RELATIVE_ALT_INT (degE7, z up)."""

    frame: MavFrame
    home: HomeLike | None

    def xy(self, north: float, east: float) -> tuple[int, int]:
        if self.frame == MavFrame.LOCAL_NED:
            return (round(north * LOCAL_XY_SCALE), round(east * LOCAL_XY_SCALE))
        assert self.home is not None
        g = self.home.geodetic_from_enu(east, north, 0.0)
        return (round(g.lat_deg * GLOBAL_XY_SCALE), round(g.lon_deg * GLOBAL_XY_SCALE))

    def z(self, up: float) -> float:
        return _f32(-up) if self.frame == MavFrame.LOCAL_NED else _f32(up)

    @property
    def here(self) -> tuple[int, int]:
        """x/y that say "where the vehicle is" in the plan's frame."""
        return here_xy(self.frame)


def to_mission_items(plan: MissionPlan, home: HomeLike | None = None, *, position_frame: PositionFrame = "local_ned") -> list[ItemFields]:
    """The MISSION_ITEM_INT fields of ``plan``, seq 0..n-1, mission type MISSION, no item marked current.

    ``position_frame="local_ned"`` (default) needs no ``home``; "global_relative_alt_int" does.
    Floats are float32 values and NaN where MAVLink says "unset" (yaw: keep the heading).
    """
    if position_frame == "local_ned":
        positions = _Positions(MavFrame.LOCAL_NED, None)
    elif position_frame == "global_relative_alt_int":
        if home is None:
            raise ValueError("global_relative_alt_int needs the vehicle's home")
        positions = _Positions(MavFrame.GLOBAL_RELATIVE_ALT_INT, home)
    else:
        raise ValueError(f"position_frame {position_frame!r} is not local_ned or global_relative_alt_int")
    hold_z = plan.resolved_z()
    return [_encode(plan, item, seq, positions, hold_z[seq]) for seq, item in enumerate(plan.items)]


def _yaw_param(plan: MissionPlan, yaw_deg: float | None) -> float:
    return _NAN if yaw_deg is None else _f32(plan.yaw_ned_deg(yaw_deg))


def _encode(plan: MissionPlan, item: Item, seq: int, positions: _Positions, hold_z: float | None) -> ItemFields:
    base = {"seq": seq, "autocontinue": int(item.autocontinue)}
    pf = int(positions.frame)
    if isinstance(item, Takeoff):
        x, y = positions.here  # the vehicle climbs where it is
        return ItemFields(frame=pf, command=MavCmd.NAV_TAKEOFF, param4=_NAN, x=x, y=y, z=positions.z(item.alt), **base)
    if isinstance(item, Waypoint):
        north, east, down = plan.ned(item.x, item.y, item.z)
        x, y = positions.xy(north, east)
        radius = 0.0 if item.radius_m is None else _f32(item.radius_m)
        return ItemFields(
            frame=pf, command=MavCmd.NAV_WAYPOINT, param1=_f32(item.hold_s), param2=radius,
            param4=_yaw_param(plan, item.yaw_deg), x=x, y=y, z=positions.z(-down), **base,
        )  # fmt: skip
    if isinstance(item, Hold):
        assert hold_z is not None  # the plan resolved it
        if item.x is None or item.y is None:
            x, y = positions.here
        else:
            north, east, _ = plan.ned(item.x, item.y, 0.0)
            x, y = positions.xy(north, east)
        return ItemFields(
            frame=pf, command=MavCmd.NAV_LOITER_TIME, param1=_f32(item.s), param4=_yaw_param(plan, item.yaw_deg),
            x=x, y=y, z=positions.z(plan.up(hold_z)), **base,
        )  # fmt: skip
    if isinstance(item, Land):
        if item.x is None or item.y is None:
            x, y = positions.here
        else:
            north, east, _ = plan.ned(item.x, item.y, 0.0)
            x, y = positions.xy(north, east)
        return ItemFields(frame=pf, command=MavCmd.NAV_LAND, param4=_NAN, x=x, y=y, z=0.0, **base)
    if isinstance(item, ReturnToLaunch):
        return ItemFields(frame=MavFrame.MISSION, command=MavCmd.NAV_RETURN_TO_LAUNCH, **base)
    if isinstance(item, Speed):
        value = {"default": -2.0, "keep": -1.0}.get(item.m_s) if isinstance(item.m_s, str) else _f32(item.m_s)
        # p1 1: ground speed (the vehicle treats 0 and 1 alike, horizontal); p3 -1: throttle unchanged
        return ItemFields(frame=MavFrame.MISSION, command=MavCmd.DO_CHANGE_SPEED, param1=1.0, param2=value, param3=-1.0, **base)
    assert isinstance(item, EndEffector)
    roll, pitch, yaw = (math.radians(a) for a in (item.roll_deg, item.pitch_deg, item.yaw_deg))
    return ItemFields(
        frame=MavFrame.MISSION, command=MavCmd.UAVM_EE_SETPOINT, param1=_f32(item.hold_s),
        param2=_f32_within(roll, EE_MAX_ROLL_YAW), param3=_f32_within(pitch, EE_MAX_PITCH),
        param4=_f32_within(yaw, EE_MAX_ROLL_YAW), x=round(item.x * LOCAL_XY_SCALE), y=round(item.y * LOCAL_XY_SCALE),
        z=_f32(item.z), **base,
    )  # fmt: skip
