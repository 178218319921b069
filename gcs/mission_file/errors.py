"""A mission file's faults: where in the file (line) and where in the document (path).

Interface
---------
- :class:`MissionFileError` ``(file, line, reason)`` -- a file that cannot be used; ``str()`` is
  ``"file:line: reason"`` (``"file: reason"`` for the whole file).
- :class:`MissionValueError` ``(path, reason)`` -- an invalid plan value; ``path`` in the
  document, as ``("items", 3, "ee", "pitch_deg")``.
- :func:`format_path` ``(path) -> str``: ``items[3].ee.pitch_deg``; :data:`PathPart`, :data:`DocPath`
  (those of :mod:`uavm_sitl.contracts.yaml_document`, the reader every YAML file of the project shares).
"""

from __future__ import annotations

from uavm_sitl.contracts.errors import UavmError
from uavm_sitl.contracts.yaml_document import DocPath, PathPart, format_path

__all__ = ["DocPath", "MissionFileError", "MissionValueError", "PathPart", "format_path"]


class MissionFileError(UavmError, ValueError):
    """A mission file that cannot be used: ``file``, ``line`` (1-based, None for the whole file), ``reason``."""

    def __init__(self, file: str, line: int | None, reason: str) -> None:
        super().__init__(f"{file}:{line}: {reason}" if line is not None else f"{file}: {reason}")
        self.file = file
        self.line = line
        self.reason = reason


class MissionValueError(UavmError, ValueError):
    """An invalid plan value: ``path`` in the document (``("items", 3, "ee", "pitch_deg")``) and ``reason``."""

    def __init__(self, path: DocPath, reason: str) -> None:
        super().__init__(f"{format_path(path)}: {reason}" if path else reason)
        self.path = path
        self.reason = reason

