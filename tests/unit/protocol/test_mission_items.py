"""The shared MISSION_ITEM_INT fields (uavm_sitl/contracts/protocol/mission_items.py): plain values, two equalities, the real wire."""

from __future__ import annotations

import math
import struct
from types import ModuleType
from typing import Any

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from uavm_sitl.contracts.protocol.mission_items import (
    FRAMES_OF,
    GLOBAL_FRAMES,
    INT32_MAX,
    ItemFields,
    MavCmd,
    MavFrame,
    here_xy,
    is_here,
    same_on_the_wire,
)

u8 = st.integers(0, 255)
u16 = st.integers(0, 65535)
i32 = st.integers(-(2**31), 2**31 - 1)
# doubles, most not exactly float32 (the wire rounds them), and the values MAVLink gives a meaning
wire_float = st.floats(-1e38, 1e38) | st.sampled_from([math.nan, math.inf, -math.inf, -0.0])
items = st.builds(ItemFields, u16, u8, u16, u8, u8, wire_float, wire_float, wire_float, wire_float, i32, i32, wire_float, u8)


def _through_pymavlink(dialect: ModuleType, item: ItemFields) -> Any:
    tx, rx = dialect.MAVLink(None, 255, 190), dialect.MAVLink(None, 1, 1)
    (decoded,) = rx.parse_buffer(tx.mission_item_int_encode(1, 1, *item.raw).pack(tx))
    return decoded


def _next_f32(value: float) -> float:
    """The float32 after ``value`` (> 0, finite)."""
    (bits,) = struct.unpack("<I", struct.pack("<f", value))
    return float(struct.unpack("<f", struct.pack("<I", bits + 1))[0])


def test_fields_are_plain_ints_and_floats_whatever_came_in() -> None:
    item = ItemFields(np.uint16(3), MavFrame.LOCAL_NED, MavCmd.NAV_WAYPOINT, True, 1, np.float32(1.5), 2, x=np.int32(-7), z=np.float64(2.5))
    assert item.raw == (3, 1, 16, 1, 1, 1.5, 2.0, 0.0, 0.0, -7, 0, 2.5, 0)
    assert [type(v) for v in item.raw] == [int] * 5 + [float] * 4 + [int] * 2 + [float, int]


@pytest.mark.parametrize(
    ("fields", "needle"),
    [
        ({"x": 1.5}, "x must be an integer, got 1.5"),  # never truncated
        ({"x": 3.0}, "x must be an integer, got 3.0"),
        ({"seq": "0"}, "seq must be an integer"),
        ({"z": "3"}, "z must be a real number, got '3'"),
        ({"param1": None}, "param1 must be a real number, got None"),
        ({"param4": 1j}, "param4 must be a real number"),
    ],
)
def test_a_field_of_the_wrong_type_is_refused_by_name(fields: dict[str, object], needle: str) -> None:
    values: dict[str, object] = {"seq": 0, "frame": 1, "command": 16, **fields}
    with pytest.raises(TypeError, match=needle):
        ItemFields(**values)  # type: ignore[arg-type]


def test_equality_compares_values_and_same_on_the_wire_the_float32_encoding() -> None:
    def wp(**kw: float) -> ItemFields:
        return ItemFields(0, MavFrame.LOCAL_NED, MavCmd.NAV_WAYPOINT, **kw)  # type: ignore[arg-type]

    nan_a, nan_b = wp(param4=float("nan")), wp(param4=float("nan"))  # two distinct NaN objects
    assert nan_a != nan_b and same_on_the_wire(nan_a, nan_b) and hash(nan_a.wire_key()) == hash(nan_b.wire_key())
    assert wp(z=-0.0) == wp(z=0.0) and not same_on_the_wire(wp(z=-0.0), wp(z=0.0))
    assert wp(z=1.0) != wp(z=1.0 + 1e-12) and same_on_the_wire(wp(z=1.0), wp(z=1.0 + 1e-12))  # float32 cannot tell them apart
    assert not same_on_the_wire(wp(z=1.0), wp(z=_next_f32(1.0)))
    assert wp(z=2.5) == wp(z=2.5) and hash(wp(z=2.5)) == hash(wp(z=2.5)) and same_on_the_wire(wp(z=2.5), wp(z=2.5))
    assert not same_on_the_wire(wp(), ItemFields(1, MavFrame.LOCAL_NED, MavCmd.NAV_WAYPOINT))


def test_fields_the_wire_cannot_carry_are_compared_by_value() -> None:
    big = ItemFields(70_000, 1, 16)  # seq beyond uint16
    assert big.wire_key() == big.raw
    assert same_on_the_wire(big, ItemFields(70_000, 1, 16)) and not same_on_the_wire(big, ItemFields(70_001, 1, 16))
    assert not same_on_the_wire(ItemFields(0, 1, 16, z=1e39), ItemFields(0, 1, 16, z=math.inf))  # beyond float32 is not inf


def test_from_message_reads_the_thirteen_fields_by_name() -> None:
    item = ItemFields(4, MavFrame.MISSION, MavCmd.UAVM_EE_SETPOINT, 0, 1, 2.0, 0.1, -0.2, 0.3, 4500, -500, -0.7, 0)
    msg = type("Msg", (), {**dict(zip(ItemFields.FIELDS, item.raw, strict=True)), "target_system": 1})()
    assert ItemFields.from_message(msg) == item


@settings(max_examples=150, deadline=None, derandomize=True)
@given(items)
def test_same_on_the_wire_is_what_pymavlink_sends(dialect: ModuleType, item: ItemFields) -> None:
    back = ItemFields.from_message(_through_pymavlink(dialect, item))
    assert same_on_the_wire(back, item) and back.wire_key() == item.wire_key()
    assert same_on_the_wire(ItemFields.from_message(_through_pymavlink(dialect, back)), back)
    float32_exact = all(struct.unpack("<f", struct.pack("<f", v))[0] == v for v in item.raw if isinstance(v, float))  # NaN: never
    assert (back == item) == float32_exact  # by value, only what the wire keeps exactly comes back equal


# --- the rules both sides apply -----------------------------------------------------------------
@pytest.mark.parametrize("frame", list(MavFrame))
def test_here_written_by_a_plan_reads_as_here_in_its_frame(frame: MavFrame) -> None:
    assert is_here(*here_xy(frame), frame)
    assert is_here(INT32_MAX, INT32_MAX, frame)  # PX4's "current position" in any frame
    assert not is_here(INT32_MAX, 0, frame) and not is_here(0, INT32_MAX, frame)


def test_zero_is_here_only_in_a_global_frame() -> None:
    # 0/0 degE7 is in the Gulf of Guinea (PX4 reads it as "here"); 0/0 in LOCAL_NED is home, a real position
    assert all(is_here(0, 0, frame) for frame in GLOBAL_FRAMES)
    assert not is_here(0, 0, MavFrame.LOCAL_NED) and not is_here(0, 0, MavFrame.MISSION)


def test_every_command_has_its_frames_and_only_the_end_effector_item_is_frameless() -> None:
    assert set(FRAMES_OF) == set(MavCmd)
    assert FRAMES_OF[MavCmd.UAVM_EE_SETPOINT] == {MavFrame.MISSION}
    assert all(MavFrame.LOCAL_NED in frames for cmd, frames in FRAMES_OF.items() if cmd != MavCmd.UAVM_EE_SETPOINT)
