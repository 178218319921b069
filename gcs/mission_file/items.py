"""The mission items: one frozen dataclass per kind, validated field by field when constructed.

Interface
---------
- :class:`Takeoff`, :class:`Waypoint`, :class:`EndEffector`, :class:`Hold`, :class:`Speed`,
  :class:`Land`, :class:`ReturnToLaunch` -- each with its file ``kind``; numbers are checked
  against the schema's ranges (:mod:`gcs.mission_file.schema`) and stored as floats (no
  negative zero, yaws wrapped to (-180, 180]); a bad one raises
  :class:`~gcs.mission_file.errors.MissionValueError` naming the field.
- :data:`Item` (their union), :data:`ITEM_TYPES` (kind -> class), :data:`KINDS` (the kinds a
  file may use: "goto" is another name for "waypoint"), :data:`SpeedValue`.
- ``_set(obj, name, value)`` -- normalising a frozen dataclass in ``__post_init__``;
  ``_FLYING_KINDS`` -- the items that need the vehicle in the air.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any, ClassVar, Literal

from gcs.mission_file.errors import MissionValueError
from gcs.mission_file.schema import _RANGES, _SPEED_RANGE
from uavm_sitl.contracts.rotations import wrap_180
from uavm_sitl.contracts.yaml_values import describe, show

SpeedValue = float | Literal["default", "keep"]


def _number(kind: str, name: str, value: object, *, optional: bool = False) -> float | None:
    """``value`` as a finite float within the schema's range of (kind, name); MissionValueError otherwise."""
    if value is None and optional:
        return None
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise MissionValueError((name,), f"expected a number, got {describe(value)}")
    number = float(value)
    if not math.isfinite(number):
        raise MissionValueError((name,), f"{show(value)} is not a finite number")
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
        raise MissionValueError(("autocontinue",), f"expected true or false, got {describe(obj.autocontinue)}")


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
                raise MissionValueError(("m_s",), f"expected a speed in m/s, 'default' or 'keep', got {describe(self.m_s)}")
            value = float(self.m_s)
            if not math.isfinite(value):
                raise MissionValueError(("m_s",), f"{show(value)} is not a finite number")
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
