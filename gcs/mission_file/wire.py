"""What the MISSION_ITEM_INT encoding and decoding share: float32 rounding and the vehicle's home.

Interface
---------
- ``_f32(value) -> float``: ``value`` rounded to float32 (what a MAVLink float field carries).
- ``_f32_within(value, bound) -> float``: the same, one step towards zero if rounding passed ``bound``.
- :class:`HomeLike` -- the geodetic home only global frames need
  (:class:`uavm_sitl.contracts.geodesy.Home` satisfies it).
"""

from __future__ import annotations

import struct
from typing import Any, Protocol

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
