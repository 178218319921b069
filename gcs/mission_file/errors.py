"""A mission file's faults: where in the file (line) and where in the document (path).

Interface
---------
- :class:`MissionFileError` ``(file, line, reason)`` -- a file that cannot be used; ``str()`` is
  ``"file:line: reason"`` (``"file: reason"`` for the whole file).
- :class:`MissionValueError` ``(path, reason)`` -- an invalid plan value; ``path`` in the
  document, as ``("items", 3, "ee", "pitch_deg")``.
- :func:`format_path` ``(path) -> str``: ``items[3].ee.pitch_deg``; :data:`PathPart`, :data:`DocPath`.
"""

from __future__ import annotations

from collections.abc import Iterable

from uavm_sitl.contracts.errors import UavmError

PathPart = str | int
DocPath = tuple[PathPart, ...]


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


def format_path(path: Iterable[PathPart]) -> str:
    """``("items", 3, "ee", "x")`` as ``items[3].ee.x``."""
    out = ""
    for part in path:
        out += f"[{part}]" if isinstance(part, int) else (f".{part}" if out else part)
    return out
