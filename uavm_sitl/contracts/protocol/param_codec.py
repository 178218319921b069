"""Parameter-protocol value codec, PX4 style.

PARAM_VALUE and PARAM_SET carry every value in one float32 field ``param_value``
and its meaning in ``param_type``. Like PX4 (and as MAVSDK expects), a
``float`` registry parameter travels as ``MAV_PARAM_TYPE_REAL32`` and an ``int``
parameter as ``MAV_PARAM_TYPE_INT32`` *byte-wise*: the int32's four
little-endian bytes are the float field's bytes (7 travels as the float 1e-44,
not as 7.0).

The four bytes are the lossless representation. A Python float is not: CPython
(< 3.14) quiets signalling-NaN bit patterns when it converts float32 to double
and back, so the int32 values 2139095041..2143289343 (0x7F800001..0x7FBFFFFF)
and -8388607..-4194305 (0xFF800001..0xFFBFFFFF) do not survive a round trip
through a float. Use :attr:`WireValue.raw` (and
:mod:`uavm_sitl.contracts.protocol.param_wire` with pymavlink) wherever such values can
occur; :func:`float_from_raw` / :func:`raw_from_float` are for the rest.

Interface:

- :class:`MavParamType` (the MAV_PARAM_TYPE values), :class:`WireValue`;
- :func:`encode_param` -- registry ``Param`` and value -> ``WireValue``
  (param_id bytes, raw value bytes, float value, type);
- :func:`decode_param` -- ``Param`` and received (raw bytes or float, type) ->
  the validated value; refuses a type that is not the parameter's, and lets
  :meth:`Param.coerce` refuse NaN/Inf, fractions and out-of-range values
  (the float32 image of a float parameter's min, max or default decodes to
  that exact float64 value, so in-range values stay in range);
- :func:`param_id_bytes`, :func:`param_name` -- the 16-char param_id field;
- :func:`raw_from_int32`, :func:`int32_from_raw`, :func:`raw_from_real32`,
  :func:`real32_from_raw`, :func:`float_from_raw`, :func:`raw_from_float`.

Every validation error is the registry's :class:`~uavm_sitl.contracts.errors.ParameterError`.
"""

from __future__ import annotations

import struct
from dataclasses import dataclass
from enum import IntEnum

from uavm_sitl.contracts.errors import ParameterError
from uavm_sitl.contracts.params import Param

PARAM_ID_LEN = 16
_INT32 = struct.Struct("<i")
_REAL32 = struct.Struct("<f")


class MavParamType(IntEnum):
    """MAV_PARAM_TYPE of common.xml (the two the vehicle uses are INT32 and REAL32)."""

    UINT8 = 1
    INT8 = 2
    UINT16 = 3
    INT16 = 4
    UINT32 = 5
    INT32 = 6
    UINT64 = 7
    INT64 = 8
    REAL32 = 9
    REAL64 = 10


_TYPE_OF = {"float": MavParamType.REAL32, "int": MavParamType.INT32}


@dataclass(frozen=True, slots=True)
class WireValue:
    """One parameter as PARAM_VALUE / PARAM_SET carry it."""

    param_id: bytes  # ASCII, at most 16 bytes (no terminator when exactly 16)
    raw: bytes  # the 4 bytes of param_value, little-endian
    type: MavParamType

    @property
    def value(self) -> float:
        """``raw`` as the float field's value (lossy for signalling-NaN patterns, see module doc)."""
        return float_from_raw(self.raw)


# --- the 4 value bytes ------------------------------------------------------------
def raw_from_int32(value: int) -> bytes:
    """The int32's little-endian bytes; ParameterError outside the int32 range."""
    try:
        return _INT32.pack(value)
    except struct.error:
        raise ParameterError(f"{value} does not fit an int32") from None


def int32_from_raw(raw: bytes) -> int:
    """The int32 whose bytes are ``raw``."""
    return int(_INT32.unpack(_four(raw))[0])


def raw_from_real32(value: float) -> bytes:
    """The float32 bytes of ``value``; ParameterError if it overflows float32."""
    try:
        return _REAL32.pack(value)
    except OverflowError:
        raise ParameterError(f"{value} does not fit a float32") from None


def real32_from_raw(raw: bytes) -> float:
    """The float32 whose bytes are ``raw``, as a Python float (NaN/Inf included)."""
    return float(_REAL32.unpack(_four(raw))[0])


def float_from_raw(raw: bytes) -> float:
    """The param_value field's float for ``raw`` (what pymavlink's encoders take)."""
    return real32_from_raw(raw)


def raw_from_float(value: float) -> bytes:
    """The bytes of a received param_value float (what pymavlink's decoders give)."""
    return raw_from_real32(value)


def _four(raw: bytes) -> bytes:
    if len(raw) != 4:
        raise ParameterError(f"a parameter value has 4 bytes, got {len(raw)}")
    return bytes(raw)


# --- param_id -----------------------------------------------------------------------
def param_id_bytes(name: str) -> bytes:
    """The param_id field of ``name``: ASCII, at most 16 characters."""
    try:
        encoded = name.encode("ascii")
    except UnicodeEncodeError:
        raise ParameterError(f"parameter name {name!r} is not ASCII") from None
    if not 0 < len(encoded) <= PARAM_ID_LEN:
        raise ParameterError(f"parameter name {name!r} must have 1..{PARAM_ID_LEN} characters")
    return encoded


def param_name(param_id: bytes | str) -> str:
    """The name in a received param_id (NUL-terminated unless it has 16 characters)."""
    text = param_id.decode("ascii", errors="replace") if isinstance(param_id, bytes) else param_id
    return text.split("\0", 1)[0]


# --- Param <-> wire -------------------------------------------------------------------
def mav_type_of(param: Param) -> MavParamType:
    """REAL32 for float parameters, INT32 for int parameters."""
    return _TYPE_OF[param.type]


def encode_param(param: Param, value: object) -> WireValue:
    """``param`` with ``value`` (validated by :meth:`Param.coerce`) as the parameter protocol sends it."""
    coerced = param.coerce(value)
    kind = mav_type_of(param)
    raw = raw_from_int32(int(coerced)) if kind is MavParamType.INT32 else raw_from_real32(float(coerced))
    return WireValue(param_id_bytes(param.name), raw, kind)


def decode_param(param: Param, value: bytes | float, mav_type: int) -> float | int:
    """The validated value of a received ``(param_value, param_type)`` for ``param``.

    ``value`` is the 4 raw bytes (exact) or the float field as pymavlink decoded
    it. Raises ParameterError when ``mav_type`` is not the parameter's type, and
    whatever :meth:`Param.coerce` raises (NaN, Inf, out of bounds).
    """
    expected = mav_type_of(param)
    if mav_type != expected:
        raise ParameterError(f"{param.name}: is {expected.name}, got param_type {_type_name(mav_type)}")
    raw = bytes(value) if isinstance(value, (bytes, bytearray)) else raw_from_float(value)
    number = int32_from_raw(raw) if expected is MavParamType.INT32 else _real32_value(param, raw)
    return param.coerce(number)


def _real32_value(param: Param, raw: bytes) -> float:
    """The float of ``raw``, or the registry's own min/max/default when ``raw`` is its float32 image.

    The registry holds float64 while the wire holds float32: 1e-4 is sent as
    9.99999974e-05, below a minimum of 1e-4. Reading the image of a bound as the
    bound keeps every in-range value in range (float32 rounding is monotonic)
    and lets a value read from the vehicle be written back unchanged.
    """
    for exact in (param.min, param.max, param.default):
        if raw == _float32_image(exact):
            return float(exact)
    return real32_from_raw(raw)


def _float32_image(value: float) -> bytes | None:
    try:
        return _REAL32.pack(value)
    except OverflowError:
        return None


def _type_name(mav_type: int) -> str:
    try:
        return MavParamType(mav_type).name
    except ValueError:
        return str(mav_type)
