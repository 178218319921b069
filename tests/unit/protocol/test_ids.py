"""The dialect's message ids and names collide with nothing pymavlink ships."""

from __future__ import annotations

import xml.etree.ElementTree as ET

import pytest

from uavm_sitl.protocol.dialect import dialect_xml_text, pymavlink_xml_dir

UAVM_RANGE = range(56000, 56010)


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
