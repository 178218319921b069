"""SET_POSITION_TARGET_LOCAL_NED, decoded as PX4 reads it, into an :class:`OffboardSetpoint`.

type_mask (POSITION_TARGET_TYPEMASK) says which fields are *ignored*:

- position x, y, z all present: a position set-point (velocity and acceleration,
  if also present, are feed-forward PX4 would use; this vehicle's position
  controller has no feed-forward input, so they are ignored);
- else velocity vx, vy, vz all present: a velocity set-point (the position
  set-point moves at that velocity);
- anything else (a partial position, acceleration or force only) is refused.

Yaw is used unless YAW_IGNORE is set; yaw rate is not supported and ignored.
Frames: MAV_FRAME_LOCAL_NED (1, origin at home) and MAV_FRAME_LOCAL_OFFSET_NED
(7, position relative to the current UAV position). Values are converted from
NED to the simulator's ENU here.
"""

from __future__ import annotations

import math
from typing import Any

from firmware_sim.flight.commander import OffboardSetpoint
from firmware_sim.flight.setpoint import Target, checked_setpoint
from uavm_sitl.errors import ProtocolError
from uavm_sitl.protocol import frames
from uavm_sitl.protocol.dialect import load_dialect

_d = load_dialect()
_POSITION_IGNORED = (
    _d.POSITION_TARGET_TYPEMASK_X_IGNORE | _d.POSITION_TARGET_TYPEMASK_Y_IGNORE | _d.POSITION_TARGET_TYPEMASK_Z_IGNORE
)
_VELOCITY_IGNORED = (
    _d.POSITION_TARGET_TYPEMASK_VX_IGNORE | _d.POSITION_TARGET_TYPEMASK_VY_IGNORE | _d.POSITION_TARGET_TYPEMASK_VZ_IGNORE
)
_YAW_IGNORED = _d.POSITION_TARGET_TYPEMASK_YAW_IGNORE
_FRAMES = {_d.MAV_FRAME_LOCAL_NED: "LOCAL_NED", _d.MAV_FRAME_LOCAL_OFFSET_NED: "LOCAL_OFFSET_NED"}


def parse_local_ned(msg: Any, current: Target) -> OffboardSetpoint:
    """The set-point of a SET_POSITION_TARGET_LOCAL_NED ``msg``; ``current`` is the UAV's position (ENU).

    Raises ProtocolError saying why the message is refused.
    """
    frame = int(msg.coordinate_frame)
    if frame not in _FRAMES:
        raise ProtocolError(f"offboard: frame {frame} not supported (use LOCAL_NED or LOCAL_OFFSET_NED)")
    mask = int(msg.type_mask)
    yaw = _yaw(msg, mask)
    if mask & _POSITION_IGNORED == 0:
        east, north, up = _finite("position", frames.enu_from_ned((msg.x, msg.y, msg.z)))
        if frame == _d.MAV_FRAME_LOCAL_OFFSET_NED:
            east, north, up = east + current.east, north + current.north, up + current.up
        target = checked_setpoint(east, north, up, current.yaw if yaw is None else yaw)
        return OffboardSetpoint(target, None, yaw)
    if mask & _VELOCITY_IGNORED == 0:
        velocity = _finite("velocity", frames.enu_from_ned((msg.vx, msg.vy, msg.vz)))
        return OffboardSetpoint(None, velocity, yaw)
    raise ProtocolError("offboard: type_mask must enable position x, y, z or velocity vx, vy, vz")


def _yaw(msg: Any, mask: int) -> float | None:
    if mask & _YAW_IGNORED:
        return None
    if not math.isfinite(msg.yaw):
        raise ProtocolError("offboard: yaw is not finite (set YAW_IGNORE to keep the current yaw)")
    return frames.yaw_enu_from_ned(msg.yaw)


def _finite(what: str, values: tuple[float, float, float] | list[float]) -> tuple[float, float, float]:
    a, b, c = (float(v) for v in values)
    if not (math.isfinite(a) and math.isfinite(b) and math.isfinite(c)):
        raise ProtocolError(f"offboard: {what} is not finite")
    return (a, b, c)
