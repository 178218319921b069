"""MISSION_ITEM_INT fields as a plan (download).

Values come back as the shortest decimals that encode to the same wire values, so
``from_mission_items(to_mission_items(plan)) == plan`` for values within the wire's precision.

Interface
---------
- :func:`from_mission_items` ``(items, home=None, *, frame="enu", name=None, description=None) -> MissionPlan``;
  ``home`` is needed only for items in global frames. A
  :class:`~gcs.mission_file.errors.MissionValueError` names an item the format cannot hold.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass

from gcs.mission_file.errors import MissionValueError
from gcs.mission_file.items import EndEffector, Hold, Item, Land, ReturnToLaunch, Speed, Takeoff, Waypoint
from gcs.mission_file.plan import Frame, MissionPlan
from gcs.mission_file.wire import HomeLike, _f32, _f32_within
from uavm_sitl.contracts.limits import EE_MAX_PITCH, EE_MAX_ROLL_YAW
from uavm_sitl.contracts.protocol.mission_items import (
    AMSL_FRAMES,
    FRAMES_OF,
    GLOBAL_FRAMES,
    GLOBAL_XY_SCALE,
    LOCAL_XY_SCALE,
    ItemFields,
    MavCmd,
    MavFrame,
    is_here,
)
from uavm_sitl.contracts.rotations import wrap_180


def _nicest(approx: float, encode: Callable[[float], object], wire: object) -> float:
    """The shortest decimal rounding of ``approx`` that encodes to ``wire`` (else ``approx``)."""
    for digits in range(13):
        candidate = round(approx, digits)
        if encode(candidate) == wire:
            return candidate + 0.0
    return approx + 0.0


def _nice_f32(value: float) -> float:
    return _nicest(value, _f32, value)


def from_mission_items(
    items: Sequence[ItemFields],
    home: HomeLike | None = None,
    *,
    frame: Frame = "enu",
    name: str | None = None,
    description: str | None = None,
) -> MissionPlan:
    """The plan of a vehicle's mission (download). ``home`` is needed only for items in global frames.

    Fields the vehicle ignores are not kept (takeoff x/y and yaw, land yaw, the speed type,
    the waypoint's pass radius, ``current``). MissionValueError names an item the format
    cannot hold (another command, frame or mission type, or a value outside the format's rules).
    """
    plan_items: list[Item] = []
    decoder = _Decoder(frame, home)
    for index, fields_ in enumerate(items):
        if fields_.seq != index:
            raise MissionValueError(("items", index), f"sequence number {fields_.seq} where {index} was expected")
        try:
            plan_items.append(decoder.item(fields_))
        except MissionValueError as exc:
            raise MissionValueError(("items", index) + exc.path, exc.reason) from None
    return MissionPlan(tuple(plan_items), frame, name, description)


@dataclass(frozen=True)
class _Decoder:
    frame: Frame
    home: HomeLike | None

    def item(self, f: ItemFields) -> Item:
        if f.mission_type != 0:
            raise MissionValueError((), f"mission_type {f.mission_type} is not MISSION (0)")
        try:
            command = MavCmd(f.command)
        except ValueError:
            raise MissionValueError((), f"command {f.command} has no mission-file form") from None
        try:
            mav_frame = MavFrame(f.frame)
        except ValueError:
            raise MissionValueError((), f"frame {f.frame} not supported") from None
        if mav_frame not in FRAMES_OF[command]:
            raise MissionValueError((), f"{command.name} in frame {mav_frame.name} not supported")
        if mav_frame in GLOBAL_FRAMES and self.home is None:
            raise MissionValueError((), f"{command.name} in the global frame {mav_frame.name}: the vehicle's home is needed")
        autocontinue = bool(f.autocontinue)
        kind = _COMMAND_KIND[command]
        try:
            return self._decode(command, mav_frame, f, autocontinue)
        except MissionValueError as exc:
            raise MissionValueError((kind,) + exc.path, exc.reason) from None

    def _decode(self, command: MavCmd, mav_frame: MavFrame, f: ItemFields, autocontinue: bool) -> Item:
        if command == MavCmd.NAV_TAKEOFF:
            return Takeoff(self._up(mav_frame, f.z), autocontinue)
        if command == MavCmd.NAV_WAYPOINT:
            x, y, z = self._position(mav_frame, f)
            radius = None if math.isnan(f.param2) or f.param2 == 0.0 else _nice_f32(f.param2)
            return Waypoint(x, y, z, self._yaw(f.param4), self._time(f.param1), radius, autocontinue)
        if command == MavCmd.NAV_LOITER_TIME:
            if is_here(f.x, f.y, mav_frame):
                z = self._z_of_up(self._up(mav_frame, f.z))
                return Hold(self._time(f.param1), None, None, z, self._yaw(f.param4), autocontinue)
            x, y, z = self._position(mav_frame, f)
            return Hold(self._time(f.param1), x, y, z, self._yaw(f.param4), autocontinue)
        if command == MavCmd.NAV_LAND:
            if is_here(f.x, f.y, mav_frame):
                return Land(None, None, autocontinue)
            x, y, _ = self._position(mav_frame, f, altitude=False)
            return Land(x, y, autocontinue)
        if command == MavCmd.NAV_RETURN_TO_LAUNCH:
            return ReturnToLaunch(autocontinue)
        if command == MavCmd.DO_CHANGE_SPEED:
            special = {-1.0: "keep", -2.0: "default"}.get(f.param2)
            return Speed(special if special is not None else _nice_f32(f.param2), autocontinue)
        return EndEffector(
            f.x / LOCAL_XY_SCALE, f.y / LOCAL_XY_SCALE, _nice_f32(f.z),
            self._ee_angle(f.param2, EE_MAX_ROLL_YAW), self._ee_angle(f.param3, EE_MAX_PITCH),
            self._ee_angle(f.param4, EE_MAX_ROLL_YAW), self._time(f.param1), autocontinue,
        )  # fmt: skip

    # --- fields ---
    @staticmethod
    def _time(p: float) -> float:
        return 0.0 if math.isnan(p) else _nice_f32(p)

    @staticmethod
    def _ee_angle(p: float, bound: float) -> float:
        if not math.isfinite(p):
            return p  # refused by EndEffector with the field's name
        return _nicest(math.degrees(p), lambda deg: _f32_within(math.radians(deg), bound), p)

    def _yaw(self, p4: float) -> float | None:
        if math.isnan(p4):
            return None
        if not math.isfinite(p4):
            return p4  # refused with the field's name
        if self.frame == "ned":
            return wrap_180(_nice_f32(p4))
        return _nicest(wrap_180(90.0 - p4), lambda c: _f32(wrap_180(90.0 - c)), p4)

    def _up(self, mav_frame: MavFrame, z: float) -> float:
        """Altitude above home (m) of a z field."""
        if not math.isfinite(z):
            return z
        if mav_frame == MavFrame.LOCAL_NED:
            return _nicest(-z, lambda c: _f32(-c), z)
        if mav_frame in AMSL_FRAMES:
            assert self.home is not None
            alt = self.home.alt_amsl_m
            return _nicest(z - alt, lambda c: _f32(c + alt), z)
        return _nice_f32(z)

    def _z_of_up(self, up: float) -> float:
        return up if self.frame == "enu" else -up

    def _position(self, mav_frame: MavFrame, f: ItemFields, *, altitude: bool = True) -> tuple[float, float, float]:
        """(x, y, z) in the plan's frame of an item's x/y/z."""
        if mav_frame == MavFrame.LOCAL_NED:
            north, east = f.x / LOCAL_XY_SCALE, f.y / LOCAL_XY_SCALE
        else:
            north, east = self._north_east(f)
        up = self._up(mav_frame, f.z) if altitude else 0.0
        return (east, north, up) if self.frame == "enu" else (north, east, -up + 0.0)

    def _north_east(self, f: ItemFields) -> tuple[float, float]:
        home = self.home
        assert home is not None
        lat, lon = f.x / GLOBAL_XY_SCALE, f.y / GLOBAL_XY_SCALE
        if not (-90.0 <= lat <= 90.0 and -180.0 <= lon <= 180.0):
            raise MissionValueError(("x",), f"latitude/longitude {lat:.7f}, {lon:.7f} deg out of range")
        east, north, _ = home.enu_from_geodetic(lat, lon, home.alt_amsl_m)
        north = _nicest(north, lambda c: round(home.geodetic_from_enu(0.0, c, 0.0).lat_deg * GLOBAL_XY_SCALE), f.x)
        east = _nicest(east, lambda c: round(home.geodetic_from_enu(c, 0.0, 0.0).lon_deg * GLOBAL_XY_SCALE), f.y)
        return (north, east)


_COMMAND_KIND = {
    MavCmd.NAV_TAKEOFF: "takeoff",
    MavCmd.NAV_WAYPOINT: "waypoint",
    MavCmd.NAV_LOITER_TIME: "hold",
    MavCmd.NAV_LAND: "land",
    MavCmd.NAV_RETURN_TO_LAUNCH: "rtl",
    MavCmd.DO_CHANGE_SPEED: "speed",
    MavCmd.UAVM_EE_SETPOINT: "ee",
}
