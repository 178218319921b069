"""The dialect's message ids, enum values and names collide with nothing pymavlink ships."""

from __future__ import annotations

import xml.etree.ElementTree as ET
from types import ModuleType

import pytest

from uavm_sitl.contracts.protocol.dialect import dialect_xml_text, pymavlink_xml_dir

UAVM_RANGE = range(56000, 56010)
#: Our entries of enums that other dialects define too, and the range reserved for them.
UAVM_ENUM_RANGES = {"MAV_CMD": range(56000, 56010)}


def _messages(root: ET.Element) -> dict[int, str]:
    return {int(m.get("id", "-1")): m.get("name", "") for m in root.iter("message")}


def _ours() -> dict[int, str]:
    return _messages(ET.fromstring(dialect_xml_text()))


def _bundled() -> dict[str, dict[int, str]]:
    files = sorted(pymavlink_xml_dir().glob("*.xml"))
    return {f.name: _messages(ET.parse(f).getroot()) for f in files}


def test_the_bundled_definitions_are_found() -> None:
    bundled = _bundled()
    for name in ("common.xml", "ardupilotmega.xml", "development.xml", "all.xml"):
        assert name in bundled
    assert len(bundled["common.xml"]) > 150


def test_our_ids_are_in_our_range_and_unique() -> None:
    ours = _ours()
    assert len(ours) == 3
    assert all(i in UAVM_RANGE for i in ours)
    assert all(name.startswith("UAVM_") for name in ours.values())


@pytest.mark.parametrize("xml_name", sorted(p.name for p in pymavlink_xml_dir().glob("*.xml")))
def test_no_id_or_name_collides_with_a_bundled_dialect(xml_name: str) -> None:
    theirs = _bundled()[xml_name]
    ours = _ours()
    assert not set(ours) & set(theirs), f"id collision with {xml_name}"
    assert not set(ours.values()) & set(theirs.values()), f"name collision with {xml_name}"


def test_our_whole_range_is_free() -> None:
    used = {i for msgs in _bundled().values() for i in msgs}
    assert not used & set(UAVM_RANGE)


def test_the_xml_includes_common_and_names_its_frames() -> None:
    root = ET.fromstring(dialect_xml_text())
    assert [n.text for n in root.findall("include")] == ["common.xml"]
    for message in root.iter("message"):
        assert message.findtext("description")
    setpoint = next(m for m in root.iter("message") if m.get("name") == "UAVM_EE_SETPOINT")
    assert "FLU" in (setpoint.findtext("description") or "")
    state = next(m for m in root.iter("message") if m.get("name") == "UAVM_EE_STATE")
    force = next(f for f in state.iter("field") if f.get("name") == "force_x")
    assert "NED" in (force.text or "")


# --- enums ---------------------------------------------------------------------------------
def _enums(root: ET.Element) -> dict[str, dict[int, str]]:
    """enum name -> {value: entry name} (entries without a value are skipped)."""
    out: dict[str, dict[int, str]] = {}
    for enum in root.iter("enum"):
        entries = out.setdefault(enum.get("name", ""), {})
        for entry in enum.iter("entry"):
            if entry.get("value") is not None:
                entries[int(entry.get("value", "0"), 0)] = entry.get("name", "")
    return out


def _our_enums() -> dict[str, dict[int, str]]:
    return _enums(ET.fromstring(dialect_xml_text()))


def test_our_enum_entries_are_in_our_ranges() -> None:
    ours = _our_enums()
    assert set(ours) == set(UAVM_ENUM_RANGES), "a new enum needs its range here"
    for name, entries in ours.items():
        assert entries, f"{name} has no entries"
        for value, entry in entries.items():
            assert value in UAVM_ENUM_RANGES[name] and value < 2**16  # MAV_CMD travels as a uint16
            assert entry.startswith(f"{name}_UAVM_")


@pytest.mark.parametrize("xml_name", sorted(p.name for p in pymavlink_xml_dir().glob("*.xml")))
def test_no_enum_value_or_name_collides_with_a_bundled_dialect(xml_name: str) -> None:
    theirs = _enums(ET.parse(pymavlink_xml_dir() / xml_name).getroot())
    for enum, entries in _our_enums().items():
        other = theirs.get(enum, {})
        assert not set(entries) & set(other), f"{enum} value collision with {xml_name}"
        assert not set(entries.values()) & set(other.values()), f"{enum} name collision with {xml_name}"


def test_our_enum_ranges_are_free_in_every_bundled_dialect() -> None:
    for xml_file in pymavlink_xml_dir().glob("*.xml"):
        theirs = _enums(ET.parse(xml_file).getroot())
        for enum, reserved in UAVM_ENUM_RANGES.items():
            assert not set(theirs.get(enum, {})) & set(reserved), f"{enum} range used in {xml_file.name}"


def test_the_ee_command_documents_its_params() -> None:
    root = ET.fromstring(dialect_xml_text())
    entry = next(e for e in root.iter("entry") if e.get("name") == "MAV_CMD_UAVM_EE_SETPOINT")
    assert "FLU" in (entry.findtext("description") or "") and entry.get("hasLocation") == "false"
    params = {int(p.get("index", "0")): p for p in entry.iter("param")}
    assert sorted(params) == [1, 2, 3, 4, 5, 6, 7]
    units = {i: p.get("units") for i, p in params.items()}
    assert units == {1: "s", 2: "rad", 3: "rad", 4: "rad", 5: "m", 6: "m", 7: "m"}
    assert all(p.get("label") and (p.text or "").strip() for p in params.values())


def test_mavgen_merges_our_mav_cmd_into_commons(dialect: ModuleType) -> None:
    entry = dialect.enums["MAV_CMD"][dialect.MAV_CMD_UAVM_EE_SETPOINT]
    assert dialect.MAV_CMD_UAVM_EE_SETPOINT == 56000 and entry.name == "MAV_CMD_UAVM_EE_SETPOINT"
    assert entry.has_location is False and sorted(entry.param) == [1, 2, 3, 4, 5, 6, 7]
    assert dialect.enums["MAV_CMD"][16].name == "MAV_CMD_NAV_WAYPOINT"  # common.xml's entries stay
