"""Exact value bytes through pymavlink's PARAM_VALUE / PARAM_SET."""

from __future__ import annotations

from types import ModuleType
from typing import Any

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from uavm_sitl.contracts.errors import ProtocolError
from uavm_sitl.contracts.params import PARAMETERS
from uavm_sitl.contracts.protocol import param_codec as pc
from uavm_sitl.contracts.protocol.param_wire import received_raw_value, with_raw_value

INT32 = st.integers(-(2**31), 2**31 - 1)


def _param_value(mav: Any, wire: pc.WireValue, count: int = 47, index: int = 3) -> Any:
    return mav.param_value_encode(wire.param_id, wire.value, wire.type, count, index)


def _through(tx: Any, rx: Any, msg: Any) -> Any:
    (decoded,) = rx.parse_buffer(msg.pack(tx))
    return decoded


@settings(max_examples=200, deadline=None, derandomize=True)
@given(INT32)
def test_param_value_carries_every_int32_exactly(dialect: ModuleType, value: int) -> None:
    tx, rx = dialect.MAVLink(None, 1, 1), dialect.MAVLink(None, 245, 190)
    raw = pc.raw_from_int32(value)
    wire = pc.WireValue(b"SIM_SEED", raw, pc.MavParamType.INT32)
    back = _through(tx, rx, with_raw_value(_param_value(tx, wire), raw))
    assert back.get_type() == "PARAM_VALUE"
    assert received_raw_value(back) == raw
    assert (back.param_id, back.param_type, back.param_count, back.param_index) == ("SIM_SEED", 6, 47, 3)


@settings(max_examples=100, deadline=None, derandomize=True)
@given(INT32)
def test_param_set_carries_every_int32_exactly(dialect: ModuleType, value: int) -> None:
    gcs, vehicle = dialect.MAVLink(None, 245, 190), dialect.MAVLink(None, 1, 1)
    raw = pc.raw_from_int32(value)
    msg = with_raw_value(gcs.param_set_encode(1, 1, b"SIM_SEED", pc.float_from_raw(raw), 6), raw)
    back = _through(gcs, vehicle, msg)
    assert back.get_type() == "PARAM_SET" and received_raw_value(back) == raw
    assert (back.target_system, back.target_component, back.param_id) == (1, 1, "SIM_SEED")


def test_signalling_nan_seed_end_to_end(dialect: ModuleType) -> None:
    param = PARAMETERS["SIM_SEED"]
    wire = pc.encode_param(param, 0x7F800001)
    tx, rx = dialect.MAVLink(None, 1, 1), dialect.MAVLink(None, 245, 190)
    back = _through(tx, rx, with_raw_value(_param_value(tx, wire), wire.raw))
    assert pc.decode_param(param, received_raw_value(back), back.param_type) == 0x7F800001


def test_zero_value_survives_payload_truncation(dialect: ModuleType) -> None:
    # PARAM_SET's param_type is last: a zero tail is stripped by MAVLink 2
    tx, rx = dialect.MAVLink(None, 245, 190), dialect.MAVLink(None, 1, 1)
    back = _through(tx, rx, tx.param_set_encode(0, 0, b"", 0.0, 0))
    assert received_raw_value(back) == b"\0\0\0\0"


def test_mavlink1_frames(dialect: ModuleType) -> None:
    tx, rx = dialect.MAVLink(None, 1, 1), dialect.MAVLink(None, 245, 190)
    raw = pc.raw_from_int32(0x7F800002)
    msg = with_raw_value(tx.param_value_encode(b"SIM_SEED", 0.0, 6, 1, 0), raw)
    frame = msg.pack(tx, force_mavlink1=True)
    assert frame[0] == 0xFE
    (back,) = rx.parse_buffer(frame)
    assert received_raw_value(back) == raw


def test_float_params_need_no_raw_path(dialect: ModuleType) -> None:
    param = PARAMETERS["UAV_DZ"]
    wire = pc.encode_param(param, 123.25)
    tx, rx = dialect.MAVLink(None, 1, 1), dialect.MAVLink(None, 245, 190)
    back = _through(tx, rx, _param_value(tx, wire))
    assert pc.decode_param(param, back.param_value, back.param_type) == 123.25
    assert received_raw_value(back) == wire.raw


def test_rewrapping_and_signing_keep_working(dialect: ModuleType) -> None:
    tx, rx = dialect.MAVLink(None, 1, 1), dialect.MAVLink(None, 245, 190)
    key = bytes(range(32))
    for mav in (tx, rx):
        mav.signing.secret_key = key
        mav.signing.link_id = 0
    tx.signing.sign_outgoing = True
    msg = with_raw_value(tx.param_value_encode(b"SIM_SEED", 0.0, 6, 1, 0), pc.raw_from_int32(1))
    msg = with_raw_value(msg, pc.raw_from_int32(0x7F800003))
    tx.signing.timestamp = 1
    back = _through(tx, rx, msg)
    assert back.get_signed() and received_raw_value(back) == pc.raw_from_int32(0x7F800003)


def test_only_param_messages(dialect: ModuleType, mav: Any) -> None:
    with pytest.raises(ProtocolError, match="param_value"):
        with_raw_value(mav.heartbeat_encode(4, 12, 0, 0, 4), b"\0\0\0\0")
    with pytest.raises(ProtocolError, match="4 bytes"):
        with_raw_value(mav.param_value_encode(b"X", 0.0, 6, 1, 0), b"\0")
    with pytest.raises(ProtocolError, match="decoded"):
        received_raw_value(mav.param_value_encode(b"X", 0.0, 6, 1, 0))


# int32 values at the edges of the float32 classes: NaN patterns (signalling and quiet), infinities, zero
EDGES = [
    -(2**31), -8388609, -8388608, -8388607, -4194305, -4194304, -1, 0, 1,
    0x7F7FFFFF, 0x7F800000, 0x7F800001, 0x7FBFFFFF, 0x7FC00000, 2**31 - 1,
]
SNAN_INT32 = st.one_of(st.integers(0x7F800001, 0x7FBFFFFF), st.integers(-0x7FFFFF, -0x400001))


@pytest.mark.parametrize("value", EDGES)
def test_edge_int32_values(dialect: ModuleType, value: int) -> None:
    tx, rx = dialect.MAVLink(None, 1, 1), dialect.MAVLink(None, 245, 190)
    raw = pc.raw_from_int32(value)
    back = _through(tx, rx, with_raw_value(tx.param_value_encode(b"SIM_SEED", 0.0, 6, 1, 0), raw))
    assert pc.int32_from_raw(received_raw_value(back)) == value


@settings(max_examples=100, deadline=None, derandomize=True)
@given(SNAN_INT32)
def test_signalling_nan_int32_range(dialect: ModuleType, value: int) -> None:
    tx, rx = dialect.MAVLink(None, 245, 190), dialect.MAVLink(None, 1, 1)
    raw = pc.raw_from_int32(value)
    back = _through(tx, rx, with_raw_value(tx.param_set_encode(1, 1, b"SIM_SEED", 0.0, 6), raw))
    assert pc.int32_from_raw(received_raw_value(back)) == value
