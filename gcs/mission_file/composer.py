"""A mission file's YAML with line numbers: the project's one YAML reader, its faults MissionFileErrors.

What it refuses (duplicate keys, merge keys, keys that are not text, values an explicit tag cannot
read, alias bombs, deep nesting) and how it words PyYAML's syntax errors is
:mod:`uavm_sitl.contracts.yaml_document`'s, shared with every other YAML file a user writes.

Interface
---------
- ``_compose(text, file) -> _Document``: ``data`` and ``line(path)`` (1-based; the nearest
  ancestor's line for a path without one); every fault a
  :class:`~gcs.mission_file.errors.MissionFileError`.
"""

from __future__ import annotations

from gcs.mission_file.errors import MissionFileError
from uavm_sitl.contracts.yaml_document import YamlDocument as _Document
from uavm_sitl.contracts.yaml_document import compose_document

__all__ = ["_Document", "_compose"]

_EMPTY = "the file is empty (a mission needs version: 1 and items)"


def _compose(text: str, file: str) -> _Document:
    """``text`` as a composed document; MissionFileError (file, line, reason) for any fault."""
    return compose_document(text, file, error=MissionFileError, kind="a mission file", empty=_EMPTY)
