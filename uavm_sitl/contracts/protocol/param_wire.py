"""Exact parameter-value bytes through pymavlink's PARAM_VALUE / PARAM_SET objects.

pymavlink keeps ``param_value`` as a Python float, and CPython (< 3.14) quiets
signalling-NaN bit patterns on every float32 <-> double conversion (see
:mod:`uavm_sitl.contracts.protocol.param_codec`): an INT32 parameter such as
``SIM_SEED = 2139095041`` (0x7F800001) would arrive as 0x7FC00001. Both messages
put ``param_value`` first on the wire (payload bytes 0..3), so:

- :func:`received_raw_value` reads those 4 bytes from a decoded message's frame
  (``get_msgbuf()``; not ``get_payload()``, which pymavlink 2.4.x slices with the
  MAVLink 1 header length, 4 bytes early for MAVLink 2 frames);
- :func:`with_raw_value` makes a message pack exactly the given 4 bytes
  (``mav.send(with_raw_value(msg, raw))``), signing and MAVLink 2 payload
  truncation unchanged.

Interface: ``received_raw_value(msg) -> bytes``, ``with_raw_value(msg, raw) -> msg``.
Works for any pymavlink message whose first wire field is ``param_value``
(PARAM_VALUE, PARAM_SET); anything else raises :class:`ProtocolError`.
"""

from __future__ import annotations

import functools
from typing import Any

from uavm_sitl.contracts.errors import ProtocolError
from uavm_sitl.contracts.protocol.param_codec import float_from_raw

_MAVLINK2_MAGIC = 0xFD
_MAVLINK2_HEADER_LEN = 10
_MAVLINK1_HEADER_LEN = 6


def _check(msg: Any) -> None:
    fields = getattr(msg, "ordered_fieldnames", None)
    if not fields or fields[0] != "param_value":
        raise ProtocolError(f"{type(msg).__name__} does not start with param_value")


def received_raw_value(msg: Any) -> bytes:
    """The 4 bytes of ``param_value`` in a decoded PARAM_VALUE / PARAM_SET frame."""
    _check(msg)
    frame = msg.get_msgbuf()
    if not frame:
        raise ProtocolError("message has no frame (it was built, not decoded)")
    header = _MAVLINK2_HEADER_LEN if frame[0] == _MAVLINK2_MAGIC else _MAVLINK1_HEADER_LEN
    payload = bytes(frame[header : header + frame[1]])
    return (payload[:4] + b"\0" * 4)[:4]  # MAVLink 2 strips trailing zero bytes


@functools.cache
def _raw_class(cls: type) -> type:
    """A subclass of the message class ``cls`` that substitutes payload bytes 0..3."""

    def _pack(self: Any, mav: Any, crc_extra: int, payload: bytes, force_mavlink1: bool = False) -> bytes:
        patched = self._uavm_raw_value + bytes(payload[4:])
        return cls._pack(self, mav, crc_extra, patched, force_mavlink1=force_mavlink1)

    return type(cls.__name__, (cls,), {"_pack": _pack, "_uavm_base": cls, "__module__": cls.__module__})


def with_raw_value(msg: Any, raw: bytes) -> Any:
    """``msg`` (changed in place and returned) packing ``raw`` as its param_value bytes."""
    _check(msg)
    if len(raw) != 4:
        raise ProtocolError(f"param_value has 4 bytes, got {len(raw)}")
    msg.__class__ = _raw_class(getattr(type(msg), "_uavm_base", type(msg)))
    msg._uavm_raw_value = bytes(raw)
    msg.param_value = float_from_raw(raw)
    return msg
