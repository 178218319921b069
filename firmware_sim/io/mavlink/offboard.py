"""SET_POSITION_TARGET_LOCAL_NED, decoded as PX4 reads it, into an :class:`OffboardSetpoint`.

type_mask (POSITION_TARGET_TYPEMASK) says which fields are *ignored*:

- position x, y, z all present: a position set-point (velocity and acceleration,
  if also present, are feed-forward PX4 would use; this vehicle's position
  controller has no feed-forward input, so they are ignored);
- else velocity vx, vy, vz all present: a velocity set-point (the position
  set-point moves at that velocity);
- anything else (a partial position, acceleration or force only) is refused.

Yaw is used unless YAW_IGNORE is set (|yaw| <= 2 pi rad: beyond, it is degrees).
Yaw rate is not supported: a yaw rate the mask uses must be 0. Every field the mask
uses must be finite, also the feed-forward ones the vehicle ignores. FORCE_SET
(force set-points) and the bits above YAW_RATE_IGNORE (no POSITION_TARGET_TYPEMASK
meaning; old PX4 used them for takeoff/land/loiter) are refused.
Frames: MAV_FRAME_LOCAL_NED (1, origin at home) and MAV_FRAME_LOCAL_OFFSET_NED
(7, position relative to the current UAV position). Values are converted from
NED to the simulator's ENU here. (The commander bounds a velocity set-point by
UAV_VEL_MAX_XY / UAV_VEL_MAX_Z.)
"""

from __future__ import annotations

import math
from typing import Any

from firmware_sim.core.flight.commander import OffboardSetpoint
from firmware_sim.core.flight.setpoint import Target, checked_setpoint
from uavm_sitl.contracts.errors import ProtocolError
from uavm_sitl.contracts.protocol import frames
from uavm_sitl.contracts.protocol.dialect import load_dialect

_d = load_dialect()
_POSITION_IGNORED = (
    _d.POSITION_TARGET_TYPEMASK_X_IGNORE | _d.POSITION_TARGET_TYPEMASK_Y_IGNORE | _d.POSITION_TARGET_TYPEMASK_Z_IGNORE
)
_VELOCITY_IGNORED = (
    _d.POSITION_TARGET_TYPEMASK_VX_IGNORE | _d.POSITION_TARGET_TYPEMASK_VY_IGNORE | _d.POSITION_TARGET_TYPEMASK_VZ_IGNORE
)
_YAW_IGNORED = _d.POSITION_TARGET_TYPEMASK_YAW_IGNORE
_YAW_RATE_IGNORED = _d.POSITION_TARGET_TYPEMASK_YAW_RATE_IGNORE
_FORCE_SET = _d.POSITION_TARGET_TYPEMASK_FORCE_SET
#: Every defined POSITION_TARGET_TYPEMASK bit (0..11).
_DEFINED_BITS = (_d.POSITION_TARGET_TYPEMASK_YAW_RATE_IGNORE << 1) - 1
#: Maximum |yaw| (rad): beyond, it is most likely degrees.
MAX_YAW_RAD = 2.0 * math.pi
#: (group, field, its IGNORE bit) in wire order, for the finiteness check of what the mask uses.
_FIELDS = tuple(
    (group, name, getattr(_d, f"POSITION_TARGET_TYPEMASK_{bit}_IGNORE"))
    for group, name, bit in (
        ("position", "x", "X"), ("position", "y", "Y"), ("position", "z", "Z"),
        ("velocity", "vx", "VX"), ("velocity", "vy", "VY"), ("velocity", "vz", "VZ"),
        ("acceleration", "afx", "AX"), ("acceleration", "afy", "AY"), ("acceleration", "afz", "AZ"),
        ("yaw", "yaw", "YAW"), ("yaw rate", "yaw_rate", "YAW_RATE"),
    )
)  # fmt: skip
_FRAMES = {_d.MAV_FRAME_LOCAL_NED: "LOCAL_NED", _d.MAV_FRAME_LOCAL_OFFSET_NED: "LOCAL_OFFSET_NED"}


def parse_local_ned(msg: Any, current: Target) -> OffboardSetpoint:
    """The set-point of a SET_POSITION_TARGET_LOCAL_NED ``msg``; ``current`` is the UAV's position (ENU).

    Raises ProtocolError saying why the message is refused.
    """
    frame = int(msg.coordinate_frame)
    if frame not in _FRAMES:
        raise ProtocolError(f"offboard: frame {frame} not supported (use LOCAL_NED or LOCAL_OFFSET_NED)")
    mask = int(msg.type_mask)
    _check_mask(msg, mask)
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


def _check_mask(msg: Any, mask: int) -> None:
    """Refuse undefined bits, force set-points, non-finite used fields and a yaw rate."""
    if mask & ~_DEFINED_BITS:
        raise ProtocolError(f"offboard: type_mask {mask:#06x} has undefined bits 12-15 set (not supported)")
    if mask & _FORCE_SET:
        raise ProtocolError("offboard: FORCE_SET (force set-points) not supported")
    for group, name, bit in _FIELDS:
        value = getattr(msg, name)
        if not mask & bit and not math.isfinite(value):
            raise ProtocolError(f"offboard: {group} is not finite ({name} = {value!r}, type_mask {mask})")
    if not mask & _YAW_RATE_IGNORED and msg.yaw_rate != 0.0:
        raise ProtocolError(f"offboard: yaw_rate {msg.yaw_rate:g} rad/s not supported (set YAW_RATE_IGNORE)")


def _yaw(msg: Any, mask: int) -> float | None:
    if mask & _YAW_IGNORED:
        return None
    if not math.isfinite(msg.yaw):
        raise ProtocolError("offboard: yaw is not finite (set YAW_IGNORE to keep the current yaw)")
    if abs(msg.yaw) > MAX_YAW_RAD:
        raise ProtocolError(f"offboard: yaw {msg.yaw:g} rad beyond +-2 pi (radians, not degrees)")
    return frames.yaw_enu_from_ned(msg.yaw)


def _finite(what: str, values: tuple[float, float, float] | list[float]) -> tuple[float, float, float]:
    a, b, c = (float(v) for v in values)
    if not (math.isfinite(a) and math.isfinite(b) and math.isfinite(c)):
        raise ProtocolError(f"offboard: {what} is not finite")
    return (a, b, c)
