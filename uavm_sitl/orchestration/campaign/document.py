"""A campaign file's YAML as plain data, with the line of every key and list entry.

Interface
---------
- :class:`CampaignFileError` ``(file, line, reason)``: ``str()`` is ``"file:line: reason"``
  (``"file: reason"`` for the whole file); a :class:`~uavm_sitl.contracts.errors.UavmError`,
  so the command prints it on one line and exits 2.
- :class:`Document`: ``data`` and ``line(path)`` (1-based; the nearest ancestor's line for a path
  without one), ``path`` as ``("grid", "ENV_WALL_K", 2)``; :func:`format_path` writes it ``grid.ENV_WALL_K[2]``.
- :func:`read_document` ``(path) -> Document``: the file read under its size cap, composed by
  :mod:`uavm_sitl.contracts.yaml_document`, the reader mission files share (duplicate keys, merge
  keys, keys that are not text, bad explicit tags, alias bombs, nesting refused); :func:`parse_document`
  ``(text, file)`` composes text.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from uavm_sitl.contracts.errors import UavmError
from uavm_sitl.contracts.files import MISSION_FILE_BYTES, FileLimitError, read_text_capped
from uavm_sitl.contracts.yaml_document import DocPath, YamlDocument, compose_document, format_path

__all__ = ["CampaignFileError", "DocPath", "Document", "format_path", "parse_document", "read_document"]

#: A campaign file is as large as a mission file may be (a real one: ~1-2 KiB).
CAMPAIGN_FILE_BYTES = MISSION_FILE_BYTES
_EMPTY = "the file is empty (a campaign needs version: 1 and what to fly)"


class CampaignFileError(UavmError, ValueError):
    """A campaign file that cannot be used: ``file``, ``line`` (1-based, None for the whole file), ``reason``."""

    def __init__(self, file: str, line: int | None, reason: str) -> None:
        super().__init__(f"{file}:{line}: {reason}" if line is not None else f"{file}: {reason}")
        self.file, self.line, self.reason = file, line, reason


@dataclass
class Document(YamlDocument):
    """Plain data of a YAML file, the line of every key and list entry, and the file's name."""

    file: str = ""

    def error(self, path: DocPath, reason: str) -> CampaignFileError:
        """A CampaignFileError at the line of ``path``, the reason prefixed with the path."""
        where = format_path(path)
        return CampaignFileError(self.file, self.line(path), f"{where}: {reason}" if where else reason)


def read_document(path: Path) -> Document:
    """The campaign file at ``path`` as a :class:`Document`; CampaignFileError for any fault."""
    file = str(path)
    try:
        text = read_text_capped(path, CAMPAIGN_FILE_BYTES, "a campaign file")
    except OSError as exc:
        raise CampaignFileError(file, None, f"cannot read the file: {exc.strerror or exc}") from None
    except FileLimitError as exc:
        raise CampaignFileError(file, exc.line, exc.reason) from None
    return parse_document(text, file)


def parse_document(text: str, file: str) -> Document:
    """``text`` as a :class:`Document`; errors name ``file``."""
    doc = compose_document(text, file, error=CampaignFileError, kind="a campaign file", empty=_EMPTY)
    return Document(doc.data, doc.lines, file)
