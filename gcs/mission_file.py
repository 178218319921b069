"""Mission files: YAML missions for the UAV-M, validated, and converted to and from MISSION_ITEM_INT.

The format is described in ``gcs/missions/README.md`` and its JSON Schema (draft 2020-12)
ships as ``gcs/schemas/mission.schema.json``. I/O-free apart from :func:`load_mission`
reading one file: no sockets, no clock, no MAVLink codec.

Interface
---------
- :func:`load_mission` ``(path) -> MissionPlan``; :func:`parse_mission` ``(text, filename)``
  does the same for text. Every fault raises :class:`MissionFileError` (file, line,
  reason; ``str()`` is ``"wall.yaml:12: items[3].ee.pitch_deg: 95 is beyond ±80 deg (RPY
  singular)"``): YAML syntax, tabs, duplicate keys, wrong types, unknown keys and item
  kinds (with a "did you mean"), out-of-range or non-finite numbers, rules between items.
- :class:`MissionPlan` -- frozen: ``items``, ``frame`` ("enu" | "ned"), ``name``,
  ``description``, ``params``, ``requires``; the items are :class:`Takeoff`,
  :class:`Waypoint`, :class:`EndEffector`, :class:`Hold`, :class:`Speed`, :class:`Land`,
  :class:`ReturnToLaunch`. UAV positions are stored as written, in metres relative to
  home in the plan's frame; :meth:`MissionPlan.enu` / :meth:`MissionPlan.ned` convert.
  Constructing one validates it (:class:`MissionValueError` names the item and field).
- :func:`to_mission_items` ``(plan, home=None, *, position_frame="local_ned") -> list[ItemFields]``:
  the exact MISSION_ITEM_INT field values (floats already float32, as on the wire).
- :func:`from_mission_items` ``(items, home=None, *, frame="enu") -> MissionPlan`` (download);
  values come back as the shortest decimals that encode to the same wire values, so
  ``from_mission_items(to_mission_items(plan)) == plan`` for values within the wire's
  precision (x/y 0.1 mm, other fields float32: about 7 significant digits).
- :func:`dump_mission` ``(plan) -> str``: YAML that :func:`parse_mission` reads back to ``plan``.
- :class:`ItemFields` (the MISSION_ITEM_INT fields both sides share, from
  :mod:`uavm_sitl.contracts.protocol.mission_items`: ``==`` compares values, its ``same_on_the_wire``
  the float32 wire encoding), :class:`MavCmd`, :class:`MavFrame`.

Frames (DESIGN.md): the simulator is ENU/FLU inside, MAVLink NED/FRD. UAV positions go
out in MAV_FRAME_LOCAL_NED (origin home, x north / y east in m * 1e4, z down in m), as
the vehicle's ``firmware_sim/core/flight/mission.py`` documents: exact to 0.1 mm, no geodesy,
and the GCS needs not know the vehicle's ``--home``. ``position_frame="global_relative_alt_int"``
sends latitude/longitude (degE7, about 1 cm) through ``home`` instead, for autopilots that
refuse local frames in missions (PX4). End-effector poses travel in {f} (FLU) as the
dialect's MAV_CMD_UAVM_EE_SETPOINT defines: x/y m * 1e4, z m, roll/pitch/yaw in rad.
"""

from __future__ import annotations

import difflib
import json
import math
import re
import struct
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from typing import Any, ClassVar, Literal, Protocol

import jsonschema
import yaml

from uavm_sitl.contracts import limits
from uavm_sitl.contracts.errors import ParameterError, UavmError
from uavm_sitl.contracts.files import MAX_NESTING, MAX_YAML_VALUES, MISSION_FILE_BYTES, FileLimitError, LimitedLoader, read_capped
from uavm_sitl.contracts.limits import EE_MAX_PITCH, EE_MAX_ROLL_YAW, MAX_HORIZONTAL_M, MAX_UP_M
from uavm_sitl.contracts.params import PARAMETERS, settable_in_flight
from uavm_sitl.contracts.protocol.mission_items import (
    AMSL_FRAMES,
    FRAMES_OF,
    GLOBAL_FRAMES,
    GLOBAL_XY_SCALE,
    LOCAL_XY_SCALE,
    MAX_ITEMS,
    ItemFields,
    MavCmd,
    MavFrame,
    here_xy,
    is_here,
)
from uavm_sitl.contracts.rotations import wrap_180

FORMAT_VERSION = 1
Frame = Literal["enu", "ned"]
PositionFrame = Literal["local_ned", "global_relative_alt_int"]
SpeedValue = float | Literal["default", "keep"]
PathPart = str | int
DocPath = tuple[PathPart, ...]

_MAX_NODES = MAX_YAML_VALUES  # after alias expansion: LimitedLoader stops a bomb first, this a recursive alias
_MAX_DEPTH = MAX_NESTING


# --- errors --------------------------------------------------------------------------------
class MissionFileError(UavmError, ValueError):
    """A mission file that cannot be used: ``file``, ``line`` (1-based, None for the whole file), ``reason``."""

    def __init__(self, file: str, line: int | None, reason: str) -> None:
        super().__init__(f"{file}:{line}: {reason}" if line is not None else f"{file}: {reason}")
        self.file = file
        self.line = line
        self.reason = reason


class MissionValueError(UavmError, ValueError):
    """An invalid plan value: ``path`` in the document (``("items", 3, "ee", "pitch_deg")``) and ``reason``."""

    def __init__(self, path: DocPath, reason: str) -> None:
        super().__init__(f"{format_path(path)}: {reason}" if path else reason)
        self.path = path
        self.reason = reason


def format_path(path: Iterable[PathPart]) -> str:
    """``("items", 3, "ee", "x")`` as ``items[3].ee.x``."""
    out = ""
    for part in path:
        out += f"[{part}]" if isinstance(part, int) else (f".{part}" if out else part)
    return out


# --- the schema ------------------------------------------------------------------------------
#: The shared limits the schema file names rather than writes down ("x-contract", "${NAME}" in a description).
_CONTRACT_VALUES: Mapping[str, float] = {
    "MAX_HORIZONTAL_M": limits.MAX_HORIZONTAL_M,
    "MAX_UP_M": limits.MAX_UP_M,
    "EE_MAX_OFFSET_M": limits.EE_MAX_OFFSET_M,
    "EE_MAX_PITCH_DEG": limits.EE_MAX_PITCH_DEG,
    "EE_MAX_ROLL_YAW_DEG": limits.EE_MAX_ROLL_YAW_DEG,
    "MAX_ITEMS": MAX_ITEMS,
    "UAV_VEL_MAX_XY.max": PARAMETERS["UAV_VEL_MAX_XY"].max,
}
_PLACEHOLDER = re.compile(r"\$\{([A-Za-z0-9_.]+)\}")


def _contract_value(name: str) -> float:
    """The value of ``name`` (``-NAME``: its negative) in :data:`_CONTRACT_VALUES`."""
    value = _CONTRACT_VALUES[name.removeprefix("-")]
    return -value if name.startswith("-") else value


def _fill_contract(node: object) -> None:
    """Set every keyword an ``x-contract`` names, and every ``${NAME}`` of a description, from the contract."""
    if isinstance(node, dict):
        for keyword, name in node.get("x-contract", {}).items():
            node[keyword] = _contract_value(name)
        if isinstance(node.get("description"), str):
            node["description"] = _PLACEHOLDER.sub(lambda m: f"{_contract_value(m[1]):g}", node["description"])
        children: Iterable[object] = node.values()
    elif isinstance(node, list):
        children = node
    else:
        return
    for child in children:
        _fill_contract(child)


def _load_schema() -> dict[str, Any]:
    text = resources.files("gcs").joinpath("schemas", "mission.schema.json").read_text(encoding="utf-8")
    schema: dict[str, Any] = json.loads(text)
    _fill_contract(schema)
    return schema


SCHEMA: Mapping[str, Any] = _load_schema()
_VALIDATOR = jsonschema.Draft202012Validator(SCHEMA)


@dataclass(frozen=True)
class _Range:
    """A numeric field's bounds from the schema, with its unit and the reason of the limit."""

    lo: float
    hi: float
    lo_open: bool
    hi_open: bool
    unit: str
    reason: str

    def problem(self, value: float) -> str | None:
        """Why ``value`` is out of range, or None."""
        below = value <= self.lo if self.lo_open else value < self.lo
        above = value >= self.hi if self.hi_open else value > self.hi
        return _range_message(value, self) if below or above else None


def _range_of(sub: Mapping[str, Any]) -> _Range:
    lo_open = "exclusiveMinimum" in sub
    hi_open = "exclusiveMaximum" in sub
    lo = float(sub.get("exclusiveMinimum", sub.get("minimum", -math.inf)))
    hi = float(sub.get("exclusiveMaximum", sub.get("maximum", math.inf)))
    return _Range(lo, hi, lo_open, hi_open, str(sub.get("x-unit", "")), str(sub.get("x-reason", "")))


def _resolve(sub: Mapping[str, Any]) -> Mapping[str, Any]:
    while "$ref" in sub:
        sub = SCHEMA["$defs"][sub["$ref"].rsplit("/", 1)[1]]
    return sub


def _item_ranges() -> dict[tuple[str, str], _Range]:
    """(kind, field) -> range of every numeric item field, read from the schema (one source of truth)."""
    out: dict[tuple[str, str], _Range] = {}
    for kind, ref in SCHEMA["$defs"]["item"]["properties"].items():
        for name, sub in _resolve(ref).get("properties", {}).items():
            sub = _resolve(sub)
            if sub.get("type") == "number":
                out[(kind, name)] = _range_of(sub)
    return out


_RANGES = _item_ranges()
_SPEED_RANGE = _range_of(_resolve(SCHEMA["$defs"]["speed"])["properties"]["m_s"]["oneOf"][0])


# --- the plan ----------------------------------------------------------------------------------
def _number(kind: str, name: str, value: object, *, optional: bool = False) -> float | None:
    """``value`` as a finite float within the schema's range of (kind, name); MissionValueError otherwise."""
    if value is None and optional:
        return None
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise MissionValueError((name,), f"expected a number, got {_describe(value)}")
    number = float(value)
    if not math.isfinite(number):
        raise MissionValueError((name,), f"{_show(value)} is not a finite number")
    problem = _RANGES[(kind, name)].problem(number)
    if problem:
        raise MissionValueError((name,), problem)
    return number + 0.0  # no negative zero


def _set(obj: object, name: str, value: object) -> None:
    object.__setattr__(obj, name, value)  # normalising a frozen dataclass in __post_init__


def _normalise(obj: Any, required: Sequence[str], optional: Sequence[str] = ()) -> None:
    for name in required:
        _set(obj, name, _number(obj.kind, name, getattr(obj, name)))
    for name in optional:
        _set(obj, name, _number(obj.kind, name, getattr(obj, name), optional=True))
    if not isinstance(obj.autocontinue, bool):
        raise MissionValueError(("autocontinue",), f"expected true or false, got {_describe(obj.autocontinue)}")


@dataclass(frozen=True)
class Takeoff:
    """NAV_TAKEOFF: climb where the vehicle is to ``alt`` m above home (up, whatever the plan's frame)."""

    kind: ClassVar[str] = "takeoff"
    alt: float
    autocontinue: bool = True

    def __post_init__(self) -> None:
        _normalise(self, ("alt",))


@dataclass(frozen=True)
class Waypoint:
    """NAV_WAYPOINT to (x, y, z) m rel. home in the plan's frame; yaw in that frame (deg, None keeps).

    ``hold_s`` counts from arrival within ``radius_m`` (3-D; None: the vehicle's NAV_ACC_RAD).
    ``yaw_deg`` is stored wrapped to (-180, 180].
    """

    kind: ClassVar[str] = "waypoint"
    x: float
    y: float
    z: float
    yaw_deg: float | None = None
    hold_s: float = 0.0
    radius_m: float | None = None
    autocontinue: bool = True

    def __post_init__(self) -> None:
        _normalise(self, ("x", "y", "z", "hold_s"), ("yaw_deg", "radius_m"))
        if self.yaw_deg is not None:
            _set(self, "yaw_deg", wrap_180(self.yaw_deg))


@dataclass(frozen=True)
class EndEffector:
    """MAV_CMD_UAVM_EE_SETPOINT: x_e^des in {f} (FLU: x forward, y left, z up, m; RPY of fR_e in deg).

    Held ``hold_s`` seconds of simulation time after it is applied; the UAV keeps its set-point.
    """

    kind: ClassVar[str] = "ee"
    x: float
    y: float
    z: float
    roll_deg: float = 0.0
    pitch_deg: float = 0.0
    yaw_deg: float = 0.0
    hold_s: float = 0.0
    autocontinue: bool = True

    def __post_init__(self) -> None:
        _normalise(self, ("x", "y", "z", "roll_deg", "pitch_deg", "yaw_deg", "hold_s"))

    @property
    def x_e(self) -> tuple[float, float, float, float, float, float]:
        """The pose as the vehicle uses it: (x, y, z) m and (roll, pitch, yaw) rad, in {f}."""
        return (self.x, self.y, self.z, math.radians(self.roll_deg), math.radians(self.pitch_deg), math.radians(self.yaw_deg))


@dataclass(frozen=True)
class Hold:
    """NAV_LOITER_TIME: hold ``s`` seconds here (x, y None) or at (x, y); z None: the altitude of the
    latest takeoff, waypoint or hold before it (the plan resolves it); yaw as :class:`Waypoint`."""

    kind: ClassVar[str] = "hold"
    s: float
    x: float | None = None
    y: float | None = None
    z: float | None = None
    yaw_deg: float | None = None
    autocontinue: bool = True

    def __post_init__(self) -> None:
        _normalise(self, ("s",), ("x", "y", "z", "yaw_deg"))
        _pair(self.x, self.y)
        if self.yaw_deg is not None:
            _set(self, "yaw_deg", wrap_180(self.yaw_deg))


@dataclass(frozen=True)
class Speed:
    """DO_CHANGE_SPEED: horizontal speed ``m_s`` (m/s), "default" (the vehicle's) or "keep"."""

    kind: ClassVar[str] = "speed"
    m_s: SpeedValue
    autocontinue: bool = True

    def __post_init__(self) -> None:
        if self.m_s not in ("default", "keep"):
            if isinstance(self.m_s, bool) or not isinstance(self.m_s, (int, float)):
                raise MissionValueError(("m_s",), f"expected a speed in m/s, 'default' or 'keep', got {_describe(self.m_s)}")
            value = float(self.m_s)
            if not math.isfinite(value):
                raise MissionValueError(("m_s",), f"{_show(value)} is not a finite number")
            problem = _SPEED_RANGE.problem(value)
            if problem:
                raise MissionValueError(("m_s",), problem)
            _set(self, "m_s", value)
        _normalise(self, ())


@dataclass(frozen=True)
class Land:
    """NAV_LAND here (x, y None) or at (x, y) m rel. home in the plan's frame."""

    kind: ClassVar[str] = "land"
    x: float | None = None
    y: float | None = None
    autocontinue: bool = True

    def __post_init__(self) -> None:
        _normalise(self, (), ("x", "y"))
        _pair(self.x, self.y)


@dataclass(frozen=True)
class ReturnToLaunch:
    """NAV_RETURN_TO_LAUNCH: climb to RTL_RETURN_ALT, fly home, land."""

    kind: ClassVar[str] = "rtl"
    autocontinue: bool = True

    def __post_init__(self) -> None:
        _normalise(self, ())


def _pair(x: float | None, y: float | None) -> None:
    if (x is None) != (y is None):
        raise MissionValueError(("x" if x is None else "y",), "x and y go together (both, or neither for here)")


Item = Takeoff | Waypoint | EndEffector | Hold | Speed | Land | ReturnToLaunch
ITEM_TYPES: Mapping[str, type[Item]] = {t.kind: t for t in (Takeoff, Waypoint, EndEffector, Hold, Speed, Land, ReturnToLaunch)}
#: Item kinds a file may use ("goto" is another name for "waypoint").
KINDS: Mapping[str, type[Item]] = {**ITEM_TYPES, "goto": Waypoint}
_FLYING_KINDS = (Waypoint, EndEffector, Hold, Land, ReturnToLaunch)  # need the vehicle in the air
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
            raise MissionValueError(path, f"expected a number, got {_describe(value)}")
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
                f"{_show(item.m_s)} m/s is above UAV_VEL_MAX_XY ({_show(speed_limit)} m/s; set it in vehicle.params to fly faster)",
            )
        if isinstance(item, Hold):
            if item.z is None and implied is None:
                raise MissionValueError(where, "hold needs z: no takeoff, waypoint or hold before it gives the altitude")
            if item.z is not None and item.z == implied:
                item = Hold(item.s, item.x, item.y, None, item.yaw_deg, item.autocontinue)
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
            raise MissionValueError(("x",), f"({_show(item.x)}, {_show(item.y)}) is {distance:.0f} m from home (max {MAX_HORIZONTAL_M:g} m)")
    if isinstance(item, (Waypoint, Hold)) and item.z is not None:
        up = plan.up(item.z)
        if not 0.0 < up <= MAX_UP_M:
            sign = "up" if plan.frame == "enu" else "down: negative is up"
            raise MissionValueError(
                ("z",), f"{_show(item.z)} puts the UAV {up:g} m above home, outside (0, {MAX_UP_M:g}] m (frame {plan.frame}: z {sign})"
            )


# --- MISSION_ITEM_INT -------------------------------------------------------------------------
_F32 = struct.Struct("<f")


def _f32(value: float) -> float:
    """``value`` rounded to float32 (what a MAVLink float field carries)."""
    return float(_F32.unpack(_F32.pack(value))[0])


def _f32_within(value: float, bound: float) -> float:
    """float32 of ``value``, one float32 step towards zero if rounding pushed it beyond ``bound``.

    The vehicle compares the float32 it receives with a double bound (pi, 80 deg): the
    float32 nearest to pi is above math.pi and would be refused.
    """
    f = _f32(value)
    if abs(f) > bound:
        bits = struct.unpack("<I", _F32.pack(f))[0] - 1  # the magnitude's bit pattern is monotonic
        f = float(_F32.unpack(struct.pack("<I", bits))[0])
    return f


class HomeLike(Protocol):
    """The vehicle's geodetic home (uavm_sitl.contracts.geodesy.Home satisfies it); only global frames need it."""

    @property
    def alt_amsl_m(self) -> float: ...

    def geodetic_from_enu(self, east: float, north: float, up: float) -> Any: ...

    def enu_from_geodetic(self, lat_deg: float, lon_deg: float, alt_amsl_m: float) -> tuple[float, float, float]: ...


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


# --- download -------------------------------------------------------------------------------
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


# --- YAML with line numbers ------------------------------------------------------------------
@dataclass
class _Document:
    """Plain data of a YAML file and the line (1-based) of every key and list entry, by path."""

    data: object
    lines: dict[DocPath, int] = field(default_factory=dict)

    def line(self, path: DocPath) -> int:
        """The line of ``path``, or of its nearest ancestor that has one."""
        while path not in self.lines and path:
            path = path[:-1]
        return self.lines.get(path, 1)


class _Composer:
    """Builds plain data from PyYAML's node graph, recording lines and refusing what YAML allows but a mission must not."""

    def __init__(self, file: str, loader: yaml.SafeLoader) -> None:
        self.file = file
        self.loader = loader
        self.lines: dict[DocPath, int] = {}
        self.nodes = 0

    def error(self, node: yaml.Node, reason: str) -> MissionFileError:
        return MissionFileError(self.file, node.start_mark.line + 1, reason)

    def build(self, node: yaml.Node, path: DocPath) -> object:
        self.nodes += 1
        if self.nodes > _MAX_NODES:
            raise self.error(node, f"more than {_MAX_NODES} YAML values (aliases expanding?)")
        if len(path) > _MAX_DEPTH:
            raise self.error(node, f"nested more than {_MAX_DEPTH} levels deep")
        if isinstance(node, yaml.MappingNode):
            return self._mapping(node, path)
        if isinstance(node, yaml.SequenceNode):
            out = []
            for index, child in enumerate(node.value):
                self.lines[path + (index,)] = child.start_mark.line + 1
                out.append(self.build(child, path + (index,)))
            return out
        return self.scalar(node, path)

    def scalar(self, node: yaml.Node, path: DocPath) -> object:
        """A scalar as the safe loader reads it; a value its explicit tag cannot read ("!!float abc") is refused."""
        try:
            return self.loader.construct_object(node, deep=True)
        except (ValueError, TypeError, OverflowError) as exc:  # ConstructorError (a MarkedYAMLError) passes on
            where = format_path(path)
            tag = str(node.tag).rsplit(":", 1)[-1]
            raise self.error(node, f"{where + ': ' if where else ''}{node.value!r} is not a valid !!{tag} ({exc})") from None

    def _mapping(self, node: yaml.MappingNode, path: DocPath) -> dict[str, object]:
        out: dict[str, object] = {}
        for key_node, value_node in node.value:
            where = format_path(path)
            prefix = f"{where}: " if where else ""
            if key_node.tag == "tag:yaml.org,2002:merge":
                raise self.error(key_node, f"{prefix}YAML merge keys (<<) are not supported: write the keys out")
            key = self.scalar(key_node, path) if isinstance(key_node, yaml.ScalarNode) else None
            if not isinstance(key, str):
                shown = key_node.value if isinstance(key_node, yaml.ScalarNode) else "a collection"
                raise self.error(key_node, f"{prefix}key {shown!r} is not text (YAML reads it as {_kind_of(key)}): quote it")
            line = key_node.start_mark.line + 1
            if key in out:
                raise self.error(key_node, f"{format_path(path + (key,))}: duplicate key (first at line {self.lines[path + (key,)]})")
            self.lines[path + (key,)] = line
            out[key] = self.build(value_node, path + (key,))
        return out


def _compose(text: str, file: str) -> _Document:
    try:
        loader = LimitedLoader(text)
    except yaml.reader.ReaderError as exc:
        line = text.count("\n", 0, exc.position) + 1
        raise MissionFileError(file, line, f"character {exc.character:#06x} is not allowed in a YAML file") from None
    try:
        node = loader.get_single_node()
        if node is None:
            raise MissionFileError(file, None, "the file is empty (a mission needs version: 1 and items)")
        composer = _Composer(file, loader)
        composer.lines[()] = node.start_mark.line + 1
        data = composer.build(node, ())
        return _Document(data, composer.lines)
    except yaml.MarkedYAMLError as exc:
        raise _syntax_error(exc, file, text) from None
    except FileLimitError as exc:
        raise MissionFileError(file, exc.line, exc.reason) from None
    finally:
        loader.dispose()


def _syntax_error(exc: yaml.MarkedYAMLError, file: str, text: str) -> MissionFileError:
    mark = exc.problem_mark or exc.context_mark
    last_line = text.rstrip().count("\n") + 1  # a mark at the end of the file: its last written line
    line = min(mark.line + 1, last_line) if mark is not None else None
    problem = exc.problem or "invalid YAML"
    if "'\\t'" in problem:
        return MissionFileError(file, line, "tab character: YAML indents with spaces, never tabs")
    if "another document" in problem:
        return MissionFileError(file, line, "a second YAML document ('---'): a mission file holds one")
    if "<stream end>" in problem or "end of stream" in problem:
        context = f" {exc.context}" if exc.context else ""
        return MissionFileError(file, line, f"the file ends in the middle of something ({problem}{context}): is it complete?")
    if isinstance(exc, yaml.constructor.ConstructorError):
        return MissionFileError(file, line, f"{problem} (only plain YAML values: numbers, text, true/false, lists, mappings)")
    context = f" ({exc.context})" if exc.context else ""
    return MissionFileError(file, line, f"YAML syntax: {problem}{context}")


# --- schema errors as one line -----------------------------------------------------------------
_VALIDATOR_RANK = {"additionalProperties": 0, "maxProperties": 0, "type": 1}


def _schema_error(doc: _Document, file: str) -> MissionFileError | None:
    """The first schema violation in file order, as a MissionFileError; None if the document is valid."""
    errors = list(_VALIDATOR.iter_errors(doc.data))
    if not errors:
        return None
    unknown_at = {tuple(e.absolute_path) for e in errors if e.validator == "additionalProperties"}
    candidates = []
    for e in errors:
        path: DocPath = tuple(e.absolute_path)
        if e.validator == "required" and path in unknown_at:
            continue  # the unknown key (a typo) says more than the missing one
        line, reason = _explain(e, path, doc)
        candidates.append((line, _VALIDATOR_RANK.get(str(e.validator), 2), reason))
    line, _, reason = min(candidates)
    return MissionFileError(file, line, reason)


def _explain(e: jsonschema.ValidationError, path: DocPath, doc: _Document) -> tuple[int, str]:
    """(line, reason) of one schema error."""
    where = format_path(path)
    prefix = f"{where}: " if where else ""
    value, schema, kind = e.instance, e.schema, e.validator
    is_item = len(path) == 2 and path[0] == "items"
    if kind == "additionalProperties":
        allowed = list(schema.get("properties", {}))
        extra = [k for k in value if k not in allowed]
        key = extra[0]
        return doc.line(path + (key,)), prefix + _unknown(key, allowed, item=is_item)
    if kind == "maxProperties" and is_item:
        keys = list(value)
        return doc.line(path + (keys[1],)), f"{prefix}one item per list entry, got {' and '.join(map(repr, keys))} (start each item with '- ')"
    if kind == "minProperties" and is_item:
        return doc.line(path), f"{prefix}empty item: write one of {', '.join(SCHEMA['$defs']['item']['properties'])}"
    if kind == "type":
        return doc.line(path), prefix + _type_message(value, e.validator_value, path)
    if kind == "required":
        missing = [k for k in e.validator_value if k not in value]
        return doc.line(path), f"{prefix}missing {', '.join(map(repr, missing))}"
    if kind == "minItems" and path == ("items",):
        return doc.line(path), "items: the mission has no items"
    if kind == "maxItems" and path == ("items",):
        return doc.line(path), f"items: {len(value)} items, at most {MAX_ITEMS} (the vehicle's limit)"
    if kind == "const" and path == ("version",):
        return doc.line(path), f"version: {_show(value)} is not supported (this uavm-gcs reads version {FORMAT_VERSION})"
    if kind == "enum":
        return doc.line(path), f"{prefix}{_show(value)} is not one of {', '.join(map(str, e.validator_value))}"
    if kind in ("minimum", "maximum", "exclusiveMinimum", "exclusiveMaximum"):
        if isinstance(value, float) and not math.isfinite(value):
            return doc.line(path), f"{prefix}{_show(value)} is not a finite number"
        return doc.line(path), prefix + _range_message(value, _range_of(schema))
    if kind == "oneOf":
        return doc.line(path), f"{prefix}{_describe(value)} is not {schema.get('description', 'allowed here')}"
    if kind == "dependentRequired":
        present = [k for k in e.validator_value if k in value and any(d not in value for d in e.validator_value[k])]
        need = [d for d in e.validator_value[present[0]] if d not in value] if present else []
        key = present[0] if present else ""
        return doc.line(path + (key,)), f"{format_path(path + (key,))}: needs {', '.join(map(repr, need))} too (both, or neither for here)"
    if kind == "pattern" and len(path) == 2 and path[0] == "vehicle":
        return doc.line(path + (value,)), f"{prefix}{value!r} is not a parameter name (upper case, as EE_KP_T)"
    return doc.line(path), f"{prefix}{e.message}"


def _unknown(key: str, allowed: Sequence[str], *, item: bool) -> str:
    close = difflib.get_close_matches(key, allowed, n=1, cutoff=0.6)
    if not close and f"{key}_deg" in allowed:
        close = [f"{key}_deg"]
    hint = f" (did you mean {close[0]!r}?)" if close else ""
    if close and close[0] == f"{key}_deg":
        hint = f" (did you mean {close[0]!r}? angles are in degrees)"
    if item:
        return f"unknown item kind {key!r}{hint}; kinds: {', '.join(allowed)}"
    return f"unknown key {key!r}{hint}; allowed: {', '.join(allowed)}"


_TYPE_NAMES = {"number": "a number", "object": "a mapping", "array": "a list", "string": "text", "boolean": "true or false", "null": "nothing"}


def _type_message(value: object, expected: object, path: DocPath) -> str:
    if len(path) == 2 and path[0] == "items":
        hint = f": write `- {value}: {{}}`" if isinstance(value, str) and value in KINDS else ""
        return f"expected an item, a mapping such as `- waypoint: {{x: 1, y: 0, z: 2}}`, got {_describe(value)}{hint}"
    if path == ("items",):
        return f"expected a list of items (each line starting with '- '), got {_describe(value)}"
    names = [expected] if isinstance(expected, str) else list(expected)  # type: ignore[call-overload]
    wanted = " or ".join(_TYPE_NAMES.get(str(n), str(n)) for n in names)
    hint = ""
    if isinstance(value, str) and "number" in names and _looks_numeric(value):
        exponent = "e" in value.lower() and "inf" not in value.lower()
        hint = " (YAML 1.1 reads a number with an exponent as text unless it has a dot and a sign: 1.0e+3)" if exponent else " (remove the quotes)"
    return f"expected {wanted}, got {_describe(value)}{hint}"


def _looks_numeric(text: str) -> bool:
    try:
        float(text)
    except ValueError:
        return False
    return True


def _range_message(value: object, r: _Range) -> str:
    unit = f" {r.unit}" if r.unit else ""
    reason = f" ({r.reason})" if r.reason else ""
    if not r.lo_open and not r.hi_open and r.lo == -r.hi:
        return f"{_show(value)} is beyond ±{_show(r.hi)}{unit}{reason}"
    interval = f"{'(' if r.lo_open else '['}{_show(r.lo)}, {_show(r.hi)}{')' if r.hi_open else ']'}"
    return f"{_show(value)} is outside {interval}{unit}{reason}"


def _show(value: object) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        if math.isnan(value):
            return ".nan"
        if math.isinf(value):
            return ".inf" if value > 0 else "-.inf"
        return str(int(value)) if value.is_integer() and abs(value) < 1e15 else repr(value)
    if isinstance(value, str):
        return repr(value)
    return str(value)


def _kind_of(value: object) -> str:
    if value is None:
        return "null"
    if isinstance(value, bool):
        return "a boolean"
    if isinstance(value, (int, float)):
        return "a number"
    return "a collection" if isinstance(value, (list, dict)) else f"a {type(value).__name__}"


def _describe(value: object) -> str:
    if value is None:
        return "nothing (null)"
    if isinstance(value, bool):
        return f"{_show(value)} (a boolean)"
    if isinstance(value, (int, float)):
        return _show(value)
    if isinstance(value, str):
        return f"the text {value!r}"
    if isinstance(value, list):
        return "a list"
    if isinstance(value, dict):
        return "a mapping"
    return f"a {type(value).__name__}"


# --- loading ------------------------------------------------------------------------------------
def load_mission(path: str | Path) -> MissionPlan:
    """The validated plan of the mission file at ``path``; MissionFileError (file, line, reason) for any fault."""
    file = str(path)
    try:
        raw = read_capped(path, MISSION_FILE_BYTES, "a mission file")
    except OSError as exc:
        raise MissionFileError(file, None, f"cannot read the file: {exc.strerror or exc}") from None
    except FileLimitError as exc:
        raise MissionFileError(file, None, exc.reason) from None
    try:
        text = raw.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        raise MissionFileError(file, raw.count(b"\n", 0, exc.start) + 1, "not UTF-8 text") from None
    return parse_mission(text, file)


def parse_mission(text: str, filename: str = "<string>") -> MissionPlan:
    """The validated plan of mission-file ``text``; errors name ``filename``."""
    doc = _compose(text, filename)
    if not isinstance(doc.data, dict):
        raise MissionFileError(filename, doc.line(()), f"expected a mapping with version and items at the top, got {_describe(doc.data)}")
    error = _schema_error(doc, filename)
    if error is not None:
        raise error
    return _build_plan(doc, filename)


def _build_plan(doc: _Document, file: str) -> MissionPlan:
    data = doc.data
    assert isinstance(data, dict)
    defaults: dict[str, object] = data.get("defaults") or {}
    written_kinds: list[str] = []
    items: list[Item] = []
    for index, entry in enumerate(data["items"]):
        (key, body), = entry.items()
        written_kinds.append(key)
        try:
            items.append(_item(key, body or {}, defaults))
        except MissionValueError as exc:
            path = ("items", index, key) + exc.path
            raise MissionFileError(file, doc.line(path), f"{format_path(path)}: {exc.reason}") from None
    vehicle: dict[str, dict[str, object]] = data.get("vehicle") or {}
    try:
        return MissionPlan(
            tuple(items),
            data.get("frame", "enu"),
            data.get("name"),
            data.get("description"),
            tuple((vehicle.get("params") or {}).items()),
            tuple((vehicle.get("requires") or {}).items()),
        )
    except MissionValueError as exc:
        path = exc.path
        if len(path) >= 3 and path[0] == "items" and isinstance(path[1], int):
            path = ("items", path[1], written_kinds[path[1]]) + path[3:]  # "goto" as written
        raise MissionFileError(file, doc.line(path), f"{format_path(path)}: {exc.reason}") from None


def _item(key: str, body: Mapping[str, Any], defaults: Mapping[str, object]) -> Item:
    cls = KINDS[key]
    values = dict(body)
    if cls is Waypoint:
        for name in ("radius_m", "hold_s"):
            if name in defaults and name not in values:
                values[name] = defaults[name]
    return cls(**values)


# --- writing ------------------------------------------------------------------------------------
_DUMP_FIELDS: Mapping[type[Item], tuple[str, ...]] = {
    Takeoff: ("alt",),
    Waypoint: ("x", "y", "z", "yaw_deg", "hold_s", "radius_m"),
    EndEffector: ("x", "y", "z", "roll_deg", "pitch_deg", "yaw_deg", "hold_s"),
    Hold: ("s", "x", "y", "z", "yaw_deg"),
    Speed: ("m_s",),
    Land: ("x", "y"),
    ReturnToLaunch: (),
}
_OMIT_ZERO = {"hold_s"}


def _num(value: float | str) -> str:
    """A number as YAML that PyYAML reads back to the same float (YAML 1.1 floats need a dot)."""
    if isinstance(value, str):
        return value
    if isinstance(value, int) or (value.is_integer() and abs(value) < 1e15):
        return str(int(value))
    text = repr(float(value))
    mantissa, e, exponent = text.partition("e")
    if e and "." not in mantissa:
        text = f"{mantissa}.0e{exponent}"
    return text


def _text(value: str) -> str:
    """``value`` as a double-quoted YAML scalar on one line (PyYAML's own escaping)."""
    return yaml.safe_dump(value, default_style='"', allow_unicode=True, width=math.inf).rstrip("\n")


def _flow(pairs: Iterable[tuple[str, str]]) -> str:
    return "{" + ", ".join(f"{k}: {v}" for k, v in pairs) + "}"


def _item_yaml(item: Item) -> str:
    pairs = []
    for name in _DUMP_FIELDS[type(item)]:
        value = getattr(item, name)
        if value is None or (name in _OMIT_ZERO and value == 0.0):
            continue
        pairs.append((name, _num(value)))
    if not item.autocontinue:
        pairs.append(("autocontinue", "false"))
    return f"  - {item.kind}: {_flow(pairs)}"


def dump_mission(plan: MissionPlan, header: str | None = None) -> str:
    """``plan`` as a mission file (YAML, version 1): explicit values, one flow mapping per item.

    ``header`` (text) is written as comment lines at the top.
    """
    out = [f"# {line}".rstrip() for line in header.splitlines()] if header else []
    out.append(f"version: {FORMAT_VERSION}")
    if plan.name is not None:
        out.append(f"name: {_text(plan.name)}")
    if plan.description is not None:
        out.append(f"description: {_text(plan.description)}")
    out.append(f"frame: {plan.frame}")
    if plan.params or plan.requires:
        out.append("vehicle:")
        for section, values in (("params", plan.params), ("requires", plan.requires)):
            if values:
                out.append(f"  {section}: {_flow((name, _num(v)) for name, v in values)}")
    out.append("items:")
    out.extend(_item_yaml(item) for item in plan.items)
    return "\n".join(out) + "\n"

