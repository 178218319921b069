"""The validated plan: :class:`MissionPlan`, its frame conversions and the rules between items.

Interface
---------
- :class:`MissionPlan` ``(items, frame="enu", name=None, description=None, params=(), requires=())``
  -- frozen; constructing one validates it (:class:`~gcs.mission_file.errors.MissionValueError`
  names the item and field): the vehicle parameters (known, settable in flight for ``params``),
  positions within MAX_HORIZONTAL_M of home and (0, MAX_UP_M] m above it, nothing flying after
  a landing, speeds within UAV_VEL_MAX_XY, holds with an altitude. :meth:`MissionPlan.enu`,
  :meth:`MissionPlan.ned`, :meth:`MissionPlan.up`, :meth:`MissionPlan.z_of_up`,
  :meth:`MissionPlan.yaw_ned_deg` convert; :meth:`MissionPlan.resolved_z` gives each hold's z as flown.
- :data:`Frame` ("enu" | "ned"), :data:`ParamValues`.
"""

from __future__ import annotations

import difflib
import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Literal

from gcs.mission_file.errors import DocPath, MissionValueError
from gcs.mission_file.items import (
    _FLYING_KINDS,
    ITEM_TYPES,
    Hold,
    Item,
    Land,
    ReturnToLaunch,
    Speed,
    Takeoff,
    Waypoint,
    _set,
)
from uavm_sitl.contracts.errors import ParameterError
from uavm_sitl.contracts.limits import MAX_HORIZONTAL_M, MAX_UP_M
from uavm_sitl.contracts.params import PARAMETERS, settable_in_flight
from uavm_sitl.contracts.protocol.mission_items import MAX_ITEMS
from uavm_sitl.contracts.rotations import wrap_180
from uavm_sitl.contracts.yaml_values import describe, show

Frame = Literal["enu", "ned"]
ParamValues = tuple[tuple[str, float], ...]


@dataclass(frozen=True)
class MissionPlan:
    """A validated mission: items in order (``items[i]`` is mission item seq i) and what the file says around them.

    ``frame`` is the frame of UAV positions and UAV yaw: "enu" (x east, y north, z up; yaw 0 =
    east, counter-clockwise) or "ned" (x north, y east, z down; yaw 0 = north, clockwise).
    ``params`` are set before the upload (parameters the vehicle accepts in flight); ``requires``
    are compared with the vehicle's values. A :class:`Hold` whose z equals the altitude it
    would take anyway is stored with z None, so equal missions compare equal.
    """

    items: tuple[Item, ...]
    frame: Frame = "enu"
    name: str | None = None
    description: str | None = None
    params: ParamValues = ()
    requires: ParamValues = ()

    def __post_init__(self) -> None:
        if self.frame not in ("enu", "ned"):
            raise MissionValueError(("frame",), f"{self.frame!r} is not one of enu, ned")
        _set(self, "items", tuple(self.items))
        _set(self, "params", _checked_params(self.params, "params", in_flight=True))
        _set(self, "requires", _checked_params(self.requires, "requires", in_flight=False))
        _check_items(self)

    def enu(self, x: float, y: float, z: float) -> tuple[float, float, float]:
        """(east, north, up) m of a UAV position written in this plan's frame."""
        return (x, y, z) if self.frame == "enu" else (y, x, -z)

    def ned(self, x: float, y: float, z: float) -> tuple[float, float, float]:
        """(north, east, down) m of a UAV position written in this plan's frame."""
        return (y, x, -z) if self.frame == "enu" else (x, y, z)

    def up(self, z: float) -> float:
        """Altitude above home (m) of a z written in this plan's frame."""
        return z if self.frame == "enu" else -z

    def z_of_up(self, up: float) -> float:
        """z in this plan's frame of an altitude above home (m)."""
        return up if self.frame == "enu" else -up

    def yaw_ned_deg(self, yaw_deg: float) -> float:
        """MAVLink (NED) yaw in deg, wrapped to (-180, 180], of a UAV yaw written in this plan's frame."""
        return wrap_180(90.0 - yaw_deg) if self.frame == "enu" else wrap_180(yaw_deg)

    def resolved_z(self) -> list[float | None]:
        """For each item, the z (plan's frame) of a :class:`Hold` as flown (its own or the implied one); None for others."""
        out: list[float | None] = []
        implied: float | None = None
        for item in self.items:
            z = None
            if isinstance(item, Hold):
                z = item.z if item.z is not None else implied
            out.append(z)
            implied = _altitude_after(self, item, implied if z is None else z)
        return out


def _altitude_after(plan: MissionPlan, item: Item, implied: float | None) -> float | None:
    """The z (plan's frame) a hold without z takes after ``item``."""
    if isinstance(item, Takeoff):
        return plan.z_of_up(item.alt)
    if isinstance(item, Waypoint):
        return item.z
    if isinstance(item, (Land, ReturnToLaunch)):
        return None  # on the ground: a hold after a landing must say where
    return implied


def _checked_params(values: object, section: str, *, in_flight: bool) -> ParamValues:
    pairs = list(values.items()) if isinstance(values, Mapping) else list(values)  # type: ignore[call-overload]
    out: list[tuple[str, float]] = []
    for name, value in pairs:
        path: DocPath = ("vehicle", section, name)
        spec = PARAMETERS.get(name)
        if spec is None:
            close = difflib.get_close_matches(str(name).upper(), PARAMETERS, n=1)
            hint = f" (did you mean {close[0]}?)" if close else ""
            raise MissionValueError(path, f"unknown parameter{hint}")
        if in_flight and not settable_in_flight(name):
            raise MissionValueError(
                path, f"fixed at the vehicle's start (firmware-sim --set {name}=...): list it under vehicle.requires"
            )
        if isinstance(value, bool):
            raise MissionValueError(path, f"expected a number, got {describe(value)}")
        try:
            out.append((name, spec.coerce(value)))
        except ParameterError as exc:
            raise MissionValueError(path, str(exc).removeprefix(f"{name}: ")) from None
    return tuple(out)


def _check_items(plan: MissionPlan) -> None:
    """Rules between items and those that need the plan's frame; MissionValueError naming the item."""
    items = plan.items
    if not items:
        raise MissionValueError(("items",), "the mission has no items")
    if len(items) > MAX_ITEMS:
        raise MissionValueError(("items",), f"{len(items)} items, at most {MAX_ITEMS} (the vehicle's limit)")
    speed_limit = dict(plan.params).get("UAV_VEL_MAX_XY", PARAMETERS["UAV_VEL_MAX_XY"].default)
    landed_at: int | None = None  # index of the land/rtl the vehicle is on the ground after
    implied: float | None = None
    normalised: list[Item] = []
    for index, item in enumerate(items):
        if not isinstance(item, tuple(ITEM_TYPES.values())):
            raise MissionValueError(("items", index), f"{item!r} is not a mission item")
        where: DocPath = ("items", index, item.kind)
        try:
            _check_position(plan, item)
        except MissionValueError as exc:
            raise MissionValueError(where + exc.path, exc.reason) from None
        if landed_at is not None and isinstance(item, _FLYING_KINDS):
            landed = items[landed_at].kind
            raise MissionValueError(where, f"the vehicle is on the ground after items[{landed_at}] ({landed}): take off first")
        if isinstance(item, Speed) and isinstance(item.m_s, float) and item.m_s > speed_limit:
            raise MissionValueError(
                where + ("m_s",),
                f"{show(item.m_s)} m/s is above UAV_VEL_MAX_XY ({show(speed_limit)} m/s; set it in vehicle.params to fly faster)",
            )
        if isinstance(item, Hold):
            if item.z is None and implied is None:
                raise MissionValueError(where, "hold needs z: no takeoff, waypoint or hold before it gives the altitude")
            if item.z is not None and item.z == implied:
                item = Hold(item.s, item.x, item.y, None, item.yaw_deg, item.autocontinue)  # noqa: PLW2901 - normalised in place
        normalised.append(item)
        landed_at = index if isinstance(item, (Land, ReturnToLaunch)) else (None if isinstance(item, Takeoff) else landed_at)
        implied = _altitude_after(plan, item, implied if not isinstance(item, Hold) or item.z is None else item.z)
    if isinstance(items[-1], Speed):
        raise MissionValueError(("items", len(items) - 1, "speed"), "a speed change as the last item changes nothing")
    _set(plan, "items", tuple(normalised))


def _check_position(plan: MissionPlan, item: Item) -> None:
    """UAV positions: within MAX_HORIZONTAL_M of home and (0, MAX_UP_M] m above it (the ground is at 0)."""
    if isinstance(item, (Waypoint, Hold, Land)) and item.x is not None and item.y is not None:
        distance = math.hypot(item.x, item.y)
        if distance > MAX_HORIZONTAL_M:
            raise MissionValueError(("x",), f"({show(item.x)}, {show(item.y)}) is {distance:.0f} m from home (max {MAX_HORIZONTAL_M:g} m)")
    if isinstance(item, (Waypoint, Hold)) and item.z is not None:
        up = plan.up(item.z)
        if not 0.0 < up <= MAX_UP_M:
            sign = "up" if plan.frame == "enu" else "down: negative is up"
            raise MissionValueError(
                ("z",), f"{show(item.z)} puts the UAV {up:g} m above home, outside (0, {MAX_UP_M:g}] m (frame {plan.frame}: z {sign})"
            )
