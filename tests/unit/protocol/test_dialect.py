"""The generated dialect encodes and decodes our messages and common.xml's."""

from __future__ import annotations

import os
import sys
import tempfile
from pathlib import Path
from types import ModuleType
from typing import Any

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from uavm_sitl.contracts.errors import ProtocolError
from uavm_sitl.contracts.protocol import dialect as dialect_mod

f32 = st.floats(width=32, allow_nan=False, allow_infinity=False)
u8 = st.integers(0, 255)
u32 = st.integers(0, 2**32 - 1)


def _round_trip(mav: Any, msg: Any) -> Any:
    frame = msg.pack(mav)
    assert frame[0] == 0xFD  # MAVLink 2
    decoded = mav.parse_buffer(frame)
    assert decoded is not None and len(decoded) == 1
    return decoded[0]


def _fields(msg: Any) -> dict[str, object]:
    return {name: getattr(msg, name) for name in msg.get_fieldnames()}


def test_ids_and_names(dialect: ModuleType) -> None:
    assert dialect.MAVLINK_MSG_ID_UAVM_EE_SETPOINT == 56000
    assert dialect.MAVLINK_MSG_ID_UAVM_EE_STATE == 56001
    assert dialect.MAVLINK_MSG_ID_UAVM_ARM_JOINT_STATE == 56002
    assert dialect.WIRE_PROTOCOL_VERSION == "2.0"


@settings(max_examples=50, deadline=None, derandomize=True)
@given(u8, u8, u32, st.lists(f32, min_size=6, max_size=6))
def test_ee_setpoint_round_trip(dialect: ModuleType, ts: int, tc: int, t: int, pose: list[float]) -> None:
    mav = dialect.MAVLink(None, 245, 190)
    msg = mav.uavm_ee_setpoint_encode(ts, tc, t, *pose)
    back = _round_trip(mav, msg)
    assert back.get_type() == "UAVM_EE_SETPOINT"
    assert _fields(back) == _fields(msg)
    assert (back.x, back.y, back.z, back.roll, back.pitch, back.yaw) == tuple(pose)


@settings(max_examples=50, deadline=None, derandomize=True)
@given(u32, st.lists(f32, min_size=15, max_size=15), st.integers(0, 1))
def test_ee_state_round_trip(dialect: ModuleType, t: int, values: list[float], contact: int) -> None:
    mav = dialect.MAVLink(None, 1, 1)
    msg = mav.uavm_ee_state_encode(t, *values, contact)
    back = _round_trip(mav, msg)
    assert back.get_type() == "UAVM_EE_STATE"
    assert _fields(back) == _fields(msg)


@settings(max_examples=50, deadline=None, derandomize=True)
@given(u32, st.lists(f32, min_size=18, max_size=18))
def test_arm_joint_state_round_trip(dialect: ModuleType, t: int, values: list[float]) -> None:
    mav = dialect.MAVLink(None, 1, 1)
    msg = mav.uavm_arm_joint_state_encode(t, values[0:6], values[6:12], values[12:18])
    back = _round_trip(mav, msg)
    assert back.get_type() == "UAVM_ARM_JOINT_STATE"
    assert back.position == values[0:6] and back.velocity == values[6:12] and back.torque == values[12:18]


def test_all_zero_message_survives_mavlink2_truncation(mav: Any) -> None:
    back = _round_trip(mav, mav.uavm_ee_state_encode(0, *([0.0] * 15), 0))
    assert back.contact == 0 and back.force_z == 0.0


def test_a_common_message_still_works(dialect: ModuleType, mav: Any) -> None:
    msg = mav.heartbeat_encode(
        dialect.MAV_TYPE_HELICOPTER, dialect.MAV_AUTOPILOT_PX4, 1 | 128, 393216, dialect.MAV_STATE_ACTIVE
    )
    back = _round_trip(mav, msg)
    assert back.get_type() == "HEARTBEAT"
    assert (back.type, back.autopilot, back.base_mode, back.custom_mode) == (4, 12, 129, 393216)
    assert back.get_srcSystem() == 1 and back.get_srcComponent() == 1


def test_a_stream_of_mixed_messages_decodes_in_order(dialect: ModuleType) -> None:
    tx = dialect.MAVLink(None, 1, 1)
    msgs = [
        tx.heartbeat_encode(4, 12, 1, 0, 4),
        tx.uavm_ee_setpoint_encode(1, 1, 10, 0.3, 0.0, -0.75, 0.0, 0.0, 0.0),
        tx.attitude_encode(10, 0.1, -0.2, 1.5, 0.0, 0.0, 0.0),
        tx.uavm_arm_joint_state_encode(10, [0.5] * 6, [0.0] * 6, [1.0] * 6),
    ]
    stream = b"".join(m.pack(tx) for m in msgs)
    rx = dialect.MAVLink(None, 255, 0)
    decoded = rx.parse_buffer(stream)
    assert [m.get_type() for m in decoded] == ["HEARTBEAT", "UAVM_EE_SETPOINT", "ATTITUDE", "UAVM_ARM_JOINT_STATE"]


def test_dialect_xml_text_is_the_packaged_file() -> None:
    text = dialect_mod.dialect_xml_text()
    assert "<include>common.xml</include>" in text
    assert dialect_mod.xml_path().name == "uavm.xml"


def test_load_dialect_is_cached(dialect: ModuleType) -> None:
    assert dialect_mod.load_dialect() is dialect
    assert Path(dialect.__file__).parent.parent == Path(os.environ["UAVM_MAVLINK_CACHE"])


def test_the_module_loads_from_bytecode_compiled_once(dialect: ModuleType) -> None:
    """Its bytecode sits in the cache, so no process compiles the 1.8 MB source again."""
    source = dialect_mod.module_path()
    compiled = source.with_name(f"uavm.{sys.implementation.cache_tag}.pyc")
    assert Path(dialect.__file__) == compiled and compiled.is_file()
    stamp = compiled.stat().st_mtime_ns
    again = dialect_mod._import_file(source, "uavm_dialect_again")
    assert compiled.stat().st_mtime_ns == stamp  # reused, not rewritten
    assert again.MAVLINK_MSG_ID_UAVM_EE_SETPOINT == dialect.MAVLINK_MSG_ID_UAVM_EE_SETPOINT == 56000


def test_a_cache_without_bytecode_still_imports_the_source(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    source = tmp_path / "uavm.py"
    source.write_text("ANSWER = 42\n")
    monkeypatch.setattr(sys.implementation, "cache_tag", None)  # an interpreter without bytecode
    module = dialect_mod._import_file(source, "uavm_no_bytecode")
    assert module.ANSWER == 42 and Path(module.__file__) == source


def test_cache_key_follows_the_xml(tmp_path: Path) -> None:
    files = dialect_mod.included_files(dialect_mod.xml_path())
    assert [f.name for f in files][:2] == ["uavm.xml", "common.xml"]
    assert {"standard.xml", "minimal.xml"} <= {f.name for f in files}
    changed = tmp_path / "uavm.xml"
    changed.write_text(dialect_mod.dialect_xml_text().replace("56002", "56003"))
    assert dialect_mod.cache_key([changed, *files[1:]]) != dialect_mod.cache_key(files)
    assert dialect_mod.cache_key(files) == dialect_mod.cache_key(list(files))


def test_an_unwritable_cache_falls_back_to_the_temp_dir(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    blocker = tmp_path / "not-a-dir"
    blocker.write_text("")
    monkeypatch.setenv("UAVM_MAVLINK_CACHE", str(blocker / "cache"))
    monkeypatch.setattr(tempfile, "tempdir", str(tmp_path / "tmp"))
    (tmp_path / "tmp").mkdir()
    path = dialect_mod.module_path()
    assert path.is_file() and path.is_relative_to(tmp_path / "tmp")
    assert dialect_mod.module_path() == path  # found again, not regenerated


def test_an_invalid_dialect_is_a_protocol_error(tmp_path: Path) -> None:
    bad = tmp_path / "bad.xml"
    bad.write_text(
        dialect_mod.dialect_xml_text().replace('name="UAVM_EE_STATE"', 'name="HEARTBEAT"')
    )
    with pytest.raises(ProtocolError, match="mavgen failed"):
        dialect_mod.generate(dialect_mod.included_files(bad), tmp_path / "out" / "bad.py")
    assert not (tmp_path / "out" / "bad.py").exists()


def test_mavutil_can_use_the_dialect(dialect: ModuleType, monkeypatch: pytest.MonkeyPatch) -> None:
    from pymavlink import mavutil

    monkeypatch.setattr(mavutil, "mavlink", mavutil.mavlink)  # set_dialect is process-global
    monkeypatch.setattr(mavutil, "current_dialect", mavutil.current_dialect)
    monkeypatch.setenv("MAVLINK20", os.environ.get("MAVLINK20", ""))
    name = dialect_mod.install_for_mavutil()
    assert os.environ["MAVLINK20"] == "1"
    mavutil.set_dialect(name)
    assert mavutil.mavlink is dialect
    assert mavutil.mavlink.MAVLINK_MSG_ID_UAVM_EE_STATE == 56001
