"""The mission-item vocabulary both sides share: the raw MISSION_ITEM_INT fields and the MAV_FRAME and MAV_CMD values.

The vehicle (:mod:`firmware_sim.core.flight.mission`) accepts exactly these frames and
commands; the ground client's mission files (:mod:`gcs.mission_file`) produce only
these. Values are common.xml's and the UAV-M dialect's (uavm.xml);
tests/unit/protocol/test_enums.py checks them against the generated dialect.

Interface
---------
- :class:`ItemFields` -- frozen: the 13 fields of one MISSION_ITEM_INT (without target
  ids), in the message's order, as plain ``int`` / ``float`` (whatever came in: IntEnum,
  numpy, pymavlink, MAVSDK). ``raw`` is the tuple ``mission_item_int_send(target_system,
  target_component, *raw)`` takes; :meth:`ItemFields.from_message` reads any object with
  these attributes. The vehicle's ``MissionItem`` extends it with what it derives.
- Two equalities, chosen explicitly: ``==`` (and ``hash``) compare the values, as any
  dataclass (NaN is unequal to NaN, -0.0 equals 0.0); :func:`same_on_the_wire` compares
  what MISSION_ITEM_INT carries (float32 bit patterns: NaN equals NaN, 1.0 equals
  1.0 + 1e-12), and :meth:`ItemFields.wire_key` is the key of that equality (for lists,
  sets, dicts).
- :class:`MavFrame`, :class:`MavCmd`; :data:`LOCAL_XY_SCALE`, :data:`GLOBAL_XY_SCALE`;
  :data:`MISSION_TYPE_MISSION`.
- The rules both sides apply: :data:`MAX_ITEMS`, :data:`FRAMES_OF` (the frames each
  command's item may use, from :data:`GLOBAL_FRAMES`, :data:`AMSL_FRAMES`,
  :data:`POSITION_FRAMES`, :data:`ANY_FRAME`), and "here": :func:`is_here` (the x/y
  that mean "where the vehicle is") and :func:`here_xy` (what a plan writes for it).
"""

from __future__ import annotations

import numbers
import operator
import struct
from dataclasses import dataclass
from enum import IntEnum
from typing import ClassVar, Final, Self, SupportsIndex

from uavm_sitl.contracts.protocol.enums import MavMissionType

#: MISSION_ITEM_INT's x/y scale for local frames and the end-effector item (m * 1e4) and for global ones (degE7).
LOCAL_XY_SCALE = 1e4
GLOBAL_XY_SCALE = 1e7
#: The only mission type that holds items on this vehicle.
MISSION_TYPE_MISSION: Final = MavMissionType.MISSION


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


#: Items a mission may hold (MAV_MISSION_NO_SPACE beyond).
MAX_ITEMS = 1000
INT32_MAX = 2**31 - 1
INT32_MIN = -(2**31)
GLOBAL_FRAMES = frozenset({MavFrame.GLOBAL, MavFrame.GLOBAL_INT, MavFrame.GLOBAL_RELATIVE_ALT, MavFrame.GLOBAL_RELATIVE_ALT_INT})
#: Global frames whose z is altitude above mean sea level (the others: above home).
AMSL_FRAMES = frozenset({MavFrame.GLOBAL, MavFrame.GLOBAL_INT})
POSITION_FRAMES = GLOBAL_FRAMES | {MavFrame.LOCAL_NED}
ANY_FRAME = POSITION_FRAMES | {MavFrame.MISSION}
#: The frames each command's item may use (the vehicle refuses the others with MAV_MISSION_UNSUPPORTED_FRAME).
FRAMES_OF: dict[MavCmd, frozenset[MavFrame]] = {
    MavCmd.NAV_WAYPOINT: POSITION_FRAMES,
    MavCmd.NAV_LOITER_TIME: POSITION_FRAMES,
    MavCmd.NAV_LAND: POSITION_FRAMES,
    MavCmd.NAV_TAKEOFF: POSITION_FRAMES,
    MavCmd.NAV_RETURN_TO_LAUNCH: ANY_FRAME,
    MavCmd.DO_CHANGE_SPEED: ANY_FRAME,
    MavCmd.UAVM_EE_SETPOINT: frozenset({MavFrame.MISSION}),
}


def is_here(x: int, y: int, frame: int) -> bool:
    """x/y that say "where the vehicle is": INT32_MAX in both, or 0/0 in a global frame (PX4's rule)."""
    if x == INT32_MAX and y == INT32_MAX:
        return True
    return frame in GLOBAL_FRAMES and x == 0 and y == 0


def here_xy(frame: int) -> tuple[int, int]:
    """The x/y a plan writes for "where the vehicle is" in ``frame`` (:func:`is_here` of it holds)."""
    return (0, 0) if frame in GLOBAL_FRAMES else (INT32_MAX, INT32_MAX)


_FLOAT_FIELDS = frozenset({"param1", "param2", "param3", "param4", "z"})
#: The fields' MAVLink types in declaration order (uint16 seq, uint8 frame, uint16 command, uint8 current,
#: uint8 autocontinue, float param1..4, int32 x, y, float z, uint8 mission_type); floats pack as float32.
_WIRE = struct.Struct("<HBHBBffffiifB")


@dataclass(frozen=True)
class ItemFields:
    """The fields of one MISSION_ITEM_INT (common.xml), in the message's order, without target ids.

    x/y use MISSION_ITEM_INT's integer encoding: degE7 in global frames, m * 1e4 in
    LOCAL_NED and for the end-effector item, the plain integer otherwise; z is m
    (frame-dependent datum). Integer fields take anything with ``__index__`` and float
    fields any real number; anything else is a TypeError naming the field.

    ``==`` compares values; :func:`same_on_the_wire` compares the float32 wire encoding.
    """

    seq: int
    frame: int
    command: int
    current: int = 0
    autocontinue: int = 1
    param1: float = 0.0
    param2: float = 0.0
    param3: float = 0.0
    param4: float = 0.0
    x: int = 0
    y: int = 0
    z: float = 0.0
    mission_type: int = MISSION_TYPE_MISSION

    FIELDS: ClassVar[tuple[str, ...]] = (
        "seq", "frame", "command", "current", "autocontinue",
        "param1", "param2", "param3", "param4", "x", "y", "z", "mission_type",
    )  # fmt: skip

    def __post_init__(self) -> None:
        for name in self.FIELDS:  # plain int / float, so equality, hashing and struct see no IntEnum or numpy
            object.__setattr__(self, name, _plain(name, getattr(self, name)))

    @property
    def raw(self) -> tuple[int, int, int, int, int, float, float, float, float, int, int, float, int]:
        """The field values in order, as ``mission_item_int_send(target_system, target_component, *raw)`` takes them."""
        return (
            self.seq, self.frame, self.command, self.current, self.autocontinue,
            self.param1, self.param2, self.param3, self.param4, self.x, self.y, self.z, self.mission_type,
        )  # fmt: skip

    @classmethod
    def from_message(cls, message: object) -> Self:
        """The fields of a decoded MISSION_ITEM_INT (any object with these attributes: pymavlink's, MAVSDK's MissionItem)."""
        return cls(**{name: getattr(message, name) for name in ItemFields.FIELDS})

    def wire_key(self) -> bytes | tuple[int | float, ...]:
        """The fields as MISSION_ITEM_INT carries them (floats as float32 bits); :attr:`raw` if they do not fit its types."""
        try:
            return _WIRE.pack(*self.raw)
        except (struct.error, OverflowError):  # not encodable (e.g. seq > 65535): only equal values match
            return self.raw


def same_on_the_wire(a: ItemFields, b: ItemFields) -> bool:
    """Whether ``a`` and ``b`` encode to the same MISSION_ITEM_INT (float32 bit patterns: NaN == NaN, -0.0 != 0.0)."""
    return a.wire_key() == b.wire_key()


def _plain(name: str, value: object) -> int | float:
    """``value`` of field ``name`` as a plain int or float; TypeError for anything else."""
    if name in _FLOAT_FIELDS:
        if not isinstance(value, numbers.Real):
            raise TypeError(f"MISSION_ITEM_INT {name} must be a real number, got {value!r}")
        return float(value)
    if not isinstance(value, SupportsIndex):  # int, bool, IntEnum, numpy integers; never a float that would be truncated
        raise TypeError(f"MISSION_ITEM_INT {name} must be an integer, got {value!r}")
    return operator.index(value)
