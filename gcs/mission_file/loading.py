"""Reading a mission file: bytes -> text -> composed YAML -> schema check -> :class:`~gcs.mission_file.plan.MissionPlan`.

Interface
---------
- :func:`load_mission` ``(path) -> MissionPlan`` (the only I/O of the package: one file read).
- :func:`parse_mission` ``(text, filename="<string>") -> MissionPlan``.
  Every fault raises :class:`~gcs.mission_file.errors.MissionFileError` (file, line, reason).
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

from gcs.mission_file.composer import _compose, _Document
from gcs.mission_file.errors import MissionFileError, MissionValueError, format_path
from gcs.mission_file.items import KINDS, Item, Waypoint
from gcs.mission_file.plan import MissionPlan
from gcs.mission_file.schema_errors import _schema_error
from uavm_sitl.contracts.files import MISSION_FILE_BYTES, FileLimitError, read_capped
from uavm_sitl.contracts.yaml_values import describe


def load_mission(path: str | Path) -> MissionPlan:
    """The validated plan of the mission file at ``path``; MissionFileError (file, line, reason) for any fault."""
    file = str(path)
    try:
        raw = read_capped(path, MISSION_FILE_BYTES, "a mission file")
    except OSError as exc:
        raise MissionFileError(file, None, f"cannot read the file: {exc.strerror or exc}") from None
    except FileLimitError as exc:
        raise MissionFileError(file, None, exc.reason) from None
    try:
        text = raw.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        raise MissionFileError(file, raw.count(b"\n", 0, exc.start) + 1, "not UTF-8 text") from None
    return parse_mission(text, file)


def parse_mission(text: str, filename: str = "<string>") -> MissionPlan:
    """The validated plan of mission-file ``text``; errors name ``filename``."""
    doc = _compose(text, filename)
    if not isinstance(doc.data, dict):
        raise MissionFileError(filename, doc.line(()), f"expected a mapping with version and items at the top, got {describe(doc.data)}")
    error = _schema_error(doc, filename)
    if error is not None:
        raise error
    return _build_plan(doc, filename)


def _build_plan(doc: _Document, file: str) -> MissionPlan:
    data = doc.data
    assert isinstance(data, dict)
    defaults: dict[str, object] = data.get("defaults") or {}
    written_kinds: list[str] = []
    items: list[Item] = []
    for index, entry in enumerate(data["items"]):
        (key, body), = entry.items()
        written_kinds.append(key)
        try:
            items.append(_item(key, body or {}, defaults))
        except MissionValueError as exc:
            path = ("items", index, key) + exc.path
            raise MissionFileError(file, doc.line(path), f"{format_path(path)}: {exc.reason}") from None
    vehicle: dict[str, dict[str, object]] = data.get("vehicle") or {}
    try:
        return MissionPlan(
            tuple(items),
            data.get("frame", "enu"),
            data.get("name"),
            data.get("description"),
            tuple((vehicle.get("params") or {}).items()),
            tuple((vehicle.get("requires") or {}).items()),
        )
    except MissionValueError as exc:
        path = exc.path
        if len(path) >= 3 and path[0] == "items" and isinstance(path[1], int):
            path = ("items", path[1], written_kinds[path[1]]) + path[3:]  # "goto" as written
        raise MissionFileError(file, doc.line(path), f"{format_path(path)}: {exc.reason}") from None


def _item(key: str, body: Mapping[str, Any], defaults: Mapping[str, object]) -> Item:
    cls = KINDS[key]
    values = dict(body)
    if cls is Waypoint:
        for name in ("radius_m", "hold_s"):
            if name in defaults and name not in values:
                values[name] = defaults[name]
    return cls(**values)
