"""Missions: validated mission items and the mission executor (PX4's navigator, mission part).

I/O-free: no sockets, no clock, no MAVLink codec. Time is the simulation time the
autopilot passes in :class:`NavState` (``now_us``).

Interface
---------
- :class:`MissionItem` -- one MISSION_ITEM_INT exactly as uploaded (the shared
  :class:`~uavm_sitl.contracts.protocol.mission_items.ItemFields`: ``seq`` .. ``mission_type``, x/y in
  their integer encoding; ``==`` compares values, ``same_on_the_wire`` the float32
  encoding), plus what the executor needs, converted to the simulator's frames by
  :func:`parse_item`: a target in {g} (ENU, m, relative to home), an ENU yaw (rad; NaN
  keeps the yaw the vehicle has when the item starts), hold time, acceptance radius,
  speed, end-effector pose.
- :func:`validate_mission` ``(items, home) -> Mission``, raising :class:`MissionRejected`
  (``result`` a MAV_MISSION_RESULT, ``seq``, ``reason``); :func:`parse_item` checks one item.
- :class:`Mission` (``items``, ``count``, ``start_seq``), :data:`EMPTY_MISSION`.
- :class:`NavState` -- what the autopilot passes every control step.
- Directives (what the autopilot should do now): :class:`FlyTo`, :class:`Takeoff`,
  :class:`Land`, :class:`ReturnToLaunch`, :class:`EndEffector`, :class:`SetSpeed`, :class:`Hold`.
- :class:`MissionExecutor` -- ``update(nav) -> Directive`` once per control step in
  AUTO.MISSION, ``drain_reached()``, ``set_current(seq)``, ``resume()``.
- :func:`xy_scale` -- how x/y of an item are scaled in MISSION_ITEM_INT (for the float
  MISSION_ITEM at the MAVLink edge).

Supported items (frames: G = GLOBAL, GLOBAL_INT, GLOBAL_RELATIVE_ALT, GLOBAL_RELATIVE_ALT_INT,
x/y degE7; L = LOCAL_NED, origin home, x north / y east in m * 1e4, z down in m -- PX4
refuses local frames in missions (MAV_MISSION_UNSUPPORTED_FRAME), this vehicle accepts
them for missions in metres; M = MISSION, no position):

=========================  =======  ========================================================
command                    frames   parameters used
=========================  =======  ========================================================
16 NAV_WAYPOINT            G, L     p1 hold s (NaN: 0), p2 acceptance radius m (0/NaN: the
                                    executor's default, NAV_ACC_RAD), p4 yaw deg NED (NaN
                                    keeps the current yaw; PX4 would turn to the waypoint),
                                    x/y/z position
19 NAV_LOITER_TIME         G, L     p1 time s, p4 yaw deg NED (NaN keeps, as PX4 reads p4);
                                    x = y = 0 (G) or INT32_MAX: here; z altitude
20 NAV_RETURN_TO_LAUNCH    G, L, M  none (PX4: M only); complete when landed
21 NAV_LAND                G, L     x = y = 0 (G) or INT32_MAX: here, else there; z ignored
                                    (the ground); complete when landed
22 NAV_TAKEOFF             G, L     z altitude (required, as PX4); x/y and yaw ignored: it
                                    climbs where it is; complete when the takeoff is done or
                                    the vehicle is above the altitude minus the default radius
178 DO_CHANGE_SPEED        G, L, M  p1 speed type 0/1 (NaN: 1), p2 m/s (> 0; -1 no change;
                                    -2 default); complete at once (PX4: M only)
56000 UAVM_EE_SETPOINT     M        x_e^des in {f} (FLU): x, y (m * 1e4), z (m), p2-p4 roll,
                                    pitch, yaw (rad); p1 hold s from when it is applied
=========================  =======  ========================================================

Item completion: a waypoint (and loiter) is reached within its acceptance radius
(3-D distance; PX4 checks horizontal distance and NAV_MC_ALT_RAD separately) and
completes after its hold time of simulation time counted from first arrival; an
item with ``autocontinue == 0`` stops the mission there (:class:`Hold`, as PX4).
After the last item the executor is ``finished`` and answers :class:`Hold` (the
autopilot disarms if landed).

Directives: the autopilot applies a directive when it changes (``is not`` the previous
one: :meth:`MissionExecutor.update` returns the same object while the item asks for the
same thing). :class:`FlyTo`, :class:`Takeoff`, :class:`Land`, :class:`ReturnToLaunch` and
:class:`Hold` are motions; :class:`EndEffector` and :class:`SetSpeed` are actions that
leave the UAV's motion as it is. A refused directive (the autopilot's ProtocolError, e.g.
an end-effector pose the inverse kinematics cannot reach) is the autopilot's to report.

Missions live in memory only: they do not survive a restart of the process.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field, replace
from types import ModuleType
from typing import TYPE_CHECKING

from uavm_sitl.contracts.errors import ProtocolError
from uavm_sitl.contracts.geodesy import Home
from uavm_sitl.contracts.limits import EE_MAX_OFFSET_M, EE_MAX_PITCH, EE_MAX_ROLL_YAW
from uavm_sitl.contracts.params import PARAMETERS
from uavm_sitl.contracts.protocol import frames
from uavm_sitl.contracts.protocol.enums import MavMissionResult
from uavm_sitl.contracts.protocol.mission_items import (
    AMSL_FRAMES,
    ANY_FRAME,
    FRAMES_OF,
    GLOBAL_FRAMES,
    GLOBAL_XY_SCALE,
    LOCAL_XY_SCALE,
    MAX_ITEMS,
    MISSION_TYPE_MISSION,
    ItemFields,
    MavCmd,
    MavFrame,
    is_here,
)

if TYPE_CHECKING:
    from firmware_sim.core.flight.setpoint import Target


_R = MavMissionResult


class MissionRejected(ProtocolError):
    """A mission (item) that cannot be accepted: ``result`` is the MAV_MISSION_RESULT for the MISSION_ACK."""

    def __init__(self, result: int, seq: int, reason: str) -> None:
        super().__init__(f"mission item {seq}: {reason}")
        self.result = int(result)
        self.seq = seq
        self.reason = reason


# --- items -------------------------------------------------------------------------------
@dataclass(frozen=True)
class MissionItem(ItemFields):
    """A mission item: the MISSION_ITEM_INT fields as uploaded (:class:`ItemFields`), then the derived fields.

    Construct with the raw fields; :func:`parse_item` / :func:`validate_mission` fill the
    derived ones (whatever is passed for them is recomputed). x/y use MISSION_ITEM_INT's
    integer encoding: degE7 in global frames, m * 1e4 in LOCAL_NED and for the
    end-effector item, the plain integer otherwise (:func:`xy_scale`). ``==`` compares
    the raw fields' values, never the derived ones.
    """

    # --- derived (by parse_item) ---
    east: float = field(default=math.nan, compare=False)  #: target in {g}, m rel. home (NaN: unused / here)
    north: float = field(default=math.nan, compare=False)
    up: float = field(default=math.nan, compare=False)
    yaw: float = field(default=math.nan, compare=False)  #: ENU rad; NaN keeps the current yaw
    here: bool = field(default=False, compare=False)  #: at the position the vehicle has when the item starts
    hold_s: float = field(default=0.0, compare=False)  #: hold / loiter time (s of simulation time)
    acceptance_radius: float = field(default=0.0, compare=False)  #: m; 0 uses the executor's default
    speed: float = field(default=math.nan, compare=False)  #: DO_CHANGE_SPEED: m/s, -1 default, NaN no change
    x_e: tuple[float, ...] = field(default=(), compare=False)  #: end-effector x_e^des in {f} (FLU, m, rad)


def xy_scale(frame: int, command: int) -> float:
    """Factor between x/y of MISSION_ITEM (float) and MISSION_ITEM_INT (int32) for an item.

    1e7 (degrees -> degE7) in global frames, 1e4 (m -> m * 1e4) in LOCAL_NED and for the
    end-effector item (whose x/y are metres in {f}), 1 otherwise (PX4 rounds them).
    """
    if command == MavCmd.UAVM_EE_SETPOINT or frame == MavFrame.LOCAL_NED:
        return LOCAL_XY_SCALE
    if frame in GLOBAL_FRAMES:
        return GLOBAL_XY_SCALE
    return 1.0


def parse_item(item: MissionItem, home: Home) -> MissionItem:
    """``item`` with its derived fields, or :class:`MissionRejected` naming the first bad field."""
    seq = item.seq
    if item.frame not in ANY_FRAME:
        raise MissionRejected(_R.UNSUPPORTED_FRAME, seq, f"frame {item.frame} not supported")
    try:
        command = MavCmd(item.command)
    except ValueError:
        raise MissionRejected(_R.UNSUPPORTED, seq, f"command {item.command} not supported") from None
    frame = MavFrame(item.frame)
    if frame not in FRAMES_OF[command]:
        allowed = ", ".join(f.name for f in sorted(FRAMES_OF[command]))
        raise MissionRejected(_R.UNSUPPORTED_FRAME, seq, f"{command.name} needs frame {allowed}, got {frame.name}")
    if item.mission_type != MISSION_TYPE_MISSION:
        raise MissionRejected(_R.INVALID, seq, f"mission_type {item.mission_type} is not MISSION (0)")
    return _PARSERS[command](item, frame, home)


def _waypoint(item: MissionItem, frame: MavFrame, home: Home) -> MissionItem:
    hold = _optional_nonnegative(item, 1, "hold time")
    radius = _optional_nonnegative(item, 2, "acceptance radius")
    east, north, up = _position(item, frame, home)
    return replace(item, east=east, north=north, up=up, yaw=_yaw(item), hold_s=hold, acceptance_radius=radius)


def _loiter_time(item: MissionItem, frame: MavFrame, home: Home) -> MissionItem:
    hold = _optional_nonnegative(item, 1, "loiter time")
    if is_here(item.x, item.y, frame):
        up = _altitude(item, frame, home)
        _check_box(item, 0.0, 0.0, up)
        return replace(item, up=up, here=True, yaw=_yaw(item), hold_s=hold)
    east, north, up = _position(item, frame, home)
    return replace(item, east=east, north=north, up=up, yaw=_yaw(item), hold_s=hold)


def _land(item: MissionItem, frame: MavFrame, home: Home) -> MissionItem:
    yaw = _yaw(item)
    if is_here(item.x, item.y, frame):
        return replace(item, here=True, yaw=yaw)
    east, north = _horizontal(item, frame, home)
    _check_box(item, east, north, 0.0)
    return replace(item, east=east, north=north, yaw=yaw)


def _takeoff(item: MissionItem, frame: MavFrame, home: Home) -> MissionItem:
    up = _altitude(item, frame, home)
    _check_box(item, 0.0, 0.0, up)
    return replace(item, up=up, here=True)


def _return_to_launch(item: MissionItem, frame: MavFrame, home: Home) -> MissionItem:
    return replace(item)


def _change_speed(item: MissionItem, frame: MavFrame, home: Home) -> MissionItem:
    kind = item.param1
    if not (math.isnan(kind) or kind in (0.0, 1.0)):
        raise MissionRejected(
            _R.INVALID_PARAM1, item.seq, f"speed type {kind!r} not supported (0 airspeed or 1 ground speed: both horizontal)"
        )
    value = item.param2
    limit = PARAMETERS["UAV_VEL_MAX_XY"].max
    if value == -1.0:
        speed = math.nan  # no change
    elif value == -2.0:
        speed = -1.0  # back to the default
    elif math.isfinite(value) and 0.0 < value <= limit:
        speed = float(value)
    else:
        raise MissionRejected(_R.INVALID_PARAM2, item.seq, f"speed {value!r} m/s outside (0, {limit:g}] (-1 no change, -2 default)")
    return replace(item, speed=speed)


def _end_effector(item: MissionItem, frame: MavFrame, home: Home) -> MissionItem:
    hold = _optional_nonnegative(item, 1, "hold time")
    roll, pitch, yaw = item.param2, item.param3, item.param4
    bounds = ((2, "roll", roll, EE_MAX_ROLL_YAW), (3, "pitch", pitch, EE_MAX_PITCH), (4, "yaw", yaw, EE_MAX_ROLL_YAW))
    for index, name, value, bound in bounds:
        if not (math.isfinite(value) and abs(value) <= bound):
            raise MissionRejected(_R(_R.INVALID_PARAM1 + index - 1), item.seq, f"end-effector {name} {value!r} rad outside +-{bound:.3f}")
    position = (item.x / LOCAL_XY_SCALE, item.y / LOCAL_XY_SCALE, item.z)
    for result, name, value in zip((_R.INVALID_PARAM5_X, _R.INVALID_PARAM6_Y, _R.INVALID_PARAM7), "xyz", position, strict=True):
        if not (math.isfinite(value) and abs(value) <= EE_MAX_OFFSET_M):
            raise MissionRejected(result, item.seq, f"end-effector {name} {value!r} m outside +-{EE_MAX_OFFSET_M:g} m of the CoM")
    x_e = (float(position[0]), float(position[1]), float(position[2]), float(roll), float(pitch), float(yaw))
    return replace(item, hold_s=hold, x_e=x_e)


_PARSERS = {
    MavCmd.NAV_WAYPOINT: _waypoint,
    MavCmd.NAV_LOITER_TIME: _loiter_time,
    MavCmd.NAV_LAND: _land,
    MavCmd.NAV_TAKEOFF: _takeoff,
    MavCmd.NAV_RETURN_TO_LAUNCH: _return_to_launch,
    MavCmd.DO_CHANGE_SPEED: _change_speed,
    MavCmd.UAVM_EE_SETPOINT: _end_effector,
}


# --- field helpers -----------------------------------------------------------------------
def _param(item: MissionItem, index: int) -> float:
    return (item.param1, item.param2, item.param3, item.param4)[index - 1]


def _optional_nonnegative(item: MissionItem, index: int, name: str) -> float:
    """param ``index`` as a finite value >= 0 (NaN: 0, "unset")."""
    value = _param(item, index)
    if math.isnan(value):
        return 0.0
    if not (math.isfinite(value) and value >= 0.0):
        raise MissionRejected(_R(_R.INVALID_PARAM1 + index - 1), item.seq, f"{name} {value!r} must be finite and >= 0")
    return float(value)


def _yaw(item: MissionItem) -> float:
    """param4, a NED yaw in degrees (MAVLink), as ENU yaw in rad; NaN keeps the current yaw."""
    value = item.param4
    if math.isnan(value):
        return math.nan
    if not math.isfinite(value):
        raise MissionRejected(_R.INVALID_PARAM4, item.seq, f"yaw {value!r} deg is not finite")
    return frames.yaw_enu_from_ned(math.radians(value))


def _horizontal(item: MissionItem, frame: MavFrame, home: Home) -> tuple[float, float]:
    """(east, north) in m rel. home of x/y."""
    if frame == MavFrame.LOCAL_NED:
        return (item.y / LOCAL_XY_SCALE, item.x / LOCAL_XY_SCALE)
    lat, lon = item.x / GLOBAL_XY_SCALE, item.y / GLOBAL_XY_SCALE
    if not -90.0 <= lat <= 90.0:
        raise MissionRejected(_R.INVALID_PARAM5_X, item.seq, f"latitude {lat:.7f} deg out of range")
    if not -180.0 <= lon <= 180.0:
        raise MissionRejected(_R.INVALID_PARAM6_Y, item.seq, f"longitude {lon:.7f} deg out of range")
    east, north, _ = home.enu_from_geodetic(lat, lon, home.alt_amsl_m)
    return (east, north)


def _altitude(item: MissionItem, frame: MavFrame, home: Home) -> float:
    """z as m above home: AMSL, relative or NED down, by frame."""
    z = item.z
    if not math.isfinite(z):
        raise MissionRejected(_R.INVALID_PARAM7, item.seq, f"altitude {z!r} is not finite")
    if frame == MavFrame.LOCAL_NED:
        return -float(z)
    return float(z) - home.alt_amsl_m if frame in AMSL_FRAMES else float(z)


def _position(item: MissionItem, frame: MavFrame, home: Home) -> tuple[float, float, float]:
    east, north = _horizontal(item, frame, home)
    up = _altitude(item, frame, home)
    _check_box(item, east, north, up)
    return (east, north, up)


def _check_box(item: MissionItem, east: float, north: float, up: float) -> None:
    """The autopilot's reachable box (checked_setpoint): altitude -> PARAM7, horizontal -> PARAM5_X."""
    try:
        checked_target(0.0, 0.0, up, 0.0)
    except ProtocolError as exc:
        raise MissionRejected(_R.INVALID_PARAM7, item.seq, str(exc)) from None
    try:
        checked_target(east, north, up, 0.0)
    except ProtocolError as exc:
        raise MissionRejected(_R.INVALID_PARAM5_X, item.seq, str(exc)) from None


# --- the one dependency on the autopilot's set-point checks ------------------------------------
def _setpoint_module() -> ModuleType:
    """The module holding ``checked_setpoint`` and ``Target`` (imported lazily: no import cycle)."""
    from firmware_sim.core.flight import setpoint

    return setpoint


def checked_target(east: float, north: float, up: float, yaw: float) -> Target:
    """The autopilot's ``checked_setpoint``: a validated Target, or ProtocolError."""
    target: Target = _setpoint_module().checked_setpoint(east, north, up, yaw)
    return target


# --- missions ------------------------------------------------------------------------------
@dataclass(frozen=True)
class Mission:
    """A validated mission: its items in order (``items[i].seq == i``)."""

    items: tuple[MissionItem, ...] = ()

    @property
    def count(self) -> int:
        return len(self.items)

    @property
    def start_seq(self) -> int:
        """The first item uploaded with ``current == 1`` (PX4 starts there), else 0."""
        return next((item.seq for item in self.items if item.current), 0)


EMPTY_MISSION = Mission()


def validate_mission(items: Sequence[MissionItem], home: Home) -> Mission:
    """The mission of ``items`` (seq 0..n-1, each valid), or :class:`MissionRejected` for the first fault."""
    if len(items) > MAX_ITEMS:
        raise MissionRejected(_R.NO_SPACE, len(items) - 1, f"{len(items)} items, at most {MAX_ITEMS}")
    parsed = []
    for index, item in enumerate(items):
        if item.seq != index:
            raise MissionRejected(_R.INVALID_SEQUENCE, item.seq, f"sequence number {item.seq} where {index} was expected")
        parsed.append(parse_item(item, home))
    return Mission(tuple(parsed)) if parsed else EMPTY_MISSION


# --- executor contract -----------------------------------------------------------------------
@dataclass(frozen=True)
class NavState:
    """What the autopilot passes every control step."""

    now_us: int  #: simulation time (us)
    east: float  #: UAV position ENU rel. home (m)
    north: float
    up: float
    yaw: float  #: rad, ENU
    speed: float  #: m/s, ground speed magnitude (part of the contract; no item uses it yet)
    landed: bool  #: the land detector says landed
    takeoff_done: bool  #: the takeoff started by the latest Takeoff directive reached its altitude


@dataclass(frozen=True)
class FlyTo:
    """Fly to ``target`` (validated, ENU); the mission counts it reached within ``acceptance_radius`` (m, 3-D)."""

    target: Target
    acceptance_radius: float


@dataclass(frozen=True)
class Takeoff:
    """Climb at the current east/north to ``up`` m above home."""

    up: float


@dataclass(frozen=True)
class Land:
    """Descend and land at (east, north) m rel. home; None: here."""

    east: float | None
    north: float | None


@dataclass(frozen=True)
class ReturnToLaunch:
    """Return home and land (the autopilot's RTL)."""


@dataclass(frozen=True)
class EndEffector:
    """Set x_e^des = ``x_e`` (6 values in {f}, FLU: x, y, z in m, roll, pitch, yaw in rad); the UAV keeps its set-point."""

    x_e: tuple[float, ...]


@dataclass(frozen=True)
class SetSpeed:
    """Set the horizontal speed (m/s); -1 restores the default. An action: the motion in progress continues."""

    speed_m_s: float


@dataclass(frozen=True)
class Hold:
    """Mission finished or paused: hold position."""


Directive = FlyTo | Takeoff | Land | ReturnToLaunch | EndEffector | SetSpeed | Hold
HOLD = Hold()
RETURN_TO_LAUNCH = ReturnToLaunch()
_US = 1_000_000


@dataclass
class _Run:
    """Run-time state of the current item since it started."""

    directive: Directive | None
    started_us: int
    steps: int = 0
    inside_since_us: int | None = None
    already_done: bool = False


class MissionExecutor:
    """Steps through a :class:`Mission`, one :meth:`update` per control step in AUTO.MISSION.

    :meth:`update` returns the same directive object for as long as the current item
    asks for the same thing, so the autopilot can act on ``directive is not previous``.
    Call :meth:`resume` when AUTO.MISSION is entered again after another mode, so the
    current item starts afresh (its directive is issued again, its hold time restarts).
    """

    def __init__(self, mission: Mission, default_acceptance_radius: float, start_seq: int = 0) -> None:
        if not (math.isfinite(default_acceptance_radius) and default_acceptance_radius > 0.0):
            raise ValueError(f"default acceptance radius must be > 0 m, got {default_acceptance_radius!r}")
        self.mission = mission
        self.default_acceptance_radius = float(default_acceptance_radius)
        self.current_seq = 0
        self.finished = mission.count == 0
        self.paused = False  # stopped after an item with autocontinue == 0
        self.last_reached = -1  # latest seq reached, -1 none (PX4's seq_reached)
        self._reached: list[int] = []
        self._run: _Run | None = None
        if mission.count:
            self.set_current(start_seq)
        elif start_seq != 0:
            raise ProtocolError(f"start item {start_seq} not in the empty mission")

    def update(self, nav: NavState) -> Directive:
        """What the autopilot should do in this control step (simulation time ``nav.now_us``)."""
        for _ in range(self.mission.count + 1):  # instantaneous items complete within one step
            if self.finished or self.paused:
                return HOLD
            item = self.mission.items[self.current_seq]
            if self._run is None:
                self._run = self._start(item, nav)
            directive, done = self._progress(item, self._run, nav)
            self._run.steps += 1
            if not done:
                assert directive is not None
                return directive
            self._complete(item)
            if directive is not None:  # an action (SetSpeed) still to be delivered
                return directive
        return HOLD

    def drain_reached(self) -> list[int]:
        """Seqs reached since the last call, in order (for MISSION_ITEM_REACHED)."""
        reached, self._reached = self._reached, []
        return reached

    def set_current(self, seq: int) -> None:
        """Continue at item ``seq`` (MISSION_SET_CURRENT, DO_SET_MISSION_CURRENT); ProtocolError when not in the mission."""
        if not 0 <= seq < self.mission.count:
            raise ProtocolError(f"mission item {seq} not in the mission (0..{self.mission.count - 1})")
        self.current_seq = seq
        self.finished = False
        self.paused = False
        self._run = None

    def resume(self) -> None:
        """AUTO.MISSION entered again: restart the current item; after a stop (autocontinue 0) go on with the next."""
        if self.paused:
            self.paused = False
            if self.current_seq + 1 < self.mission.count:
                self.current_seq += 1
            else:
                self.finished = True
        self._run = None

    # --- items ------------------------------------------------------------------------------
    def _radius(self, item: MissionItem) -> float:
        return item.acceptance_radius if item.acceptance_radius > 0.0 else self.default_acceptance_radius

    def _start(self, item: MissionItem, nav: NavState) -> _Run:
        command = item.command
        directive: Directive | None
        already = False
        if command in (MavCmd.NAV_WAYPOINT, MavCmd.NAV_LOITER_TIME):
            east, north = (nav.east, nav.north) if item.here else (item.east, item.north)
            yaw = nav.yaw if math.isnan(item.yaw) else item.yaw
            directive = FlyTo(checked_target(east, north, item.up, yaw), self._radius(item))
        elif command == MavCmd.NAV_TAKEOFF:
            directive = Takeoff(item.up)
            already = nav.up >= item.up - self._radius(item)  # as PX4: in the air above it, done
        elif command == MavCmd.NAV_LAND:
            directive = Land(None, None) if item.here else Land(item.east, item.north)
        elif command == MavCmd.NAV_RETURN_TO_LAUNCH:
            directive = RETURN_TO_LAUNCH
        elif command == MavCmd.DO_CHANGE_SPEED:
            directive = None if math.isnan(item.speed) else SetSpeed(item.speed)
        else:  # UAVM_EE_SETPOINT
            directive = EndEffector(item.x_e)
        return _Run(directive, nav.now_us, already_done=already)

    def _progress(self, item: MissionItem, run: _Run, nav: NavState) -> tuple[Directive | None, bool]:
        """(directive to return, whether the item is complete)."""
        command = item.command
        directive = run.directive
        if isinstance(directive, FlyTo):
            t = directive.target
            if run.inside_since_us is None and math.dist((nav.east, nav.north, nav.up), (t.east, t.north, t.up)) <= directive.acceptance_radius:
                run.inside_since_us = nav.now_us
            done = run.inside_since_us is not None and nav.now_us - run.inside_since_us >= item.hold_s * _US
            return (None, True) if done else (directive, False)
        if command == MavCmd.DO_CHANGE_SPEED:
            return (directive, True)
        if command == MavCmd.NAV_TAKEOFF:
            if run.already_done:
                return (None, True)
            done = run.steps > 0 and (nav.takeoff_done or nav.up >= item.up - self._radius(item))
            return (None, True) if done else (directive, False)
        if command in (MavCmd.NAV_LAND, MavCmd.NAV_RETURN_TO_LAUNCH):
            return (None, True) if run.steps > 0 and nav.landed else (directive, False)
        # UAVM_EE_SETPOINT: applied at the first step; complete hold_s later
        done = run.steps > 0 and nav.now_us - run.started_us >= item.hold_s * _US
        return (None, True) if done else (directive, False)

    def _complete(self, item: MissionItem) -> None:
        self._reached.append(item.seq)
        self.last_reached = item.seq
        self._run = None
        if item.seq + 1 >= self.mission.count:
            self.finished = True
        elif not item.autocontinue:
            self.paused = True
        else:
            self.current_seq = item.seq + 1
