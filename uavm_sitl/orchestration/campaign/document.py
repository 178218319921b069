"""A campaign file's YAML as plain data, with the line of every key and list entry.

Interface
---------
- :class:`CampaignFileError` ``(file, line, reason)``: ``str()`` is ``"file:line: reason"``
  (``"file: reason"`` for the whole file); a :class:`~uavm_sitl.contracts.errors.UavmError`,
  so the command prints it on one line and exits 2.
- :class:`Document`: ``data`` and ``line(path)`` (1-based; the nearest ancestor's line for a path
  without one), ``path`` as ``("grid", "ENV_WALL_K", 2)``; :func:`format_path` writes it ``grid.ENV_WALL_K[2]``.
- :func:`read_document` ``(path) -> Document``: the file read under its size cap, composed by the
  limited safe loader of :mod:`uavm_sitl.contracts.files` (nesting, alias bombs); duplicate keys,
  merge keys and keys that are not text refused, as in mission files.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass, field
from pathlib import Path

import yaml

from uavm_sitl.contracts.errors import UavmError
from uavm_sitl.contracts.files import MISSION_FILE_BYTES, FileLimitError, LimitedLoader, read_text_capped
from uavm_sitl.contracts.yaml_faults import yaml_fault

#: A campaign file is as large as a mission file may be (a real one: ~1-2 KiB).
CAMPAIGN_FILE_BYTES = MISSION_FILE_BYTES

PathPart = str | int
DocPath = tuple[PathPart, ...]


class CampaignFileError(UavmError, ValueError):
    """A campaign file that cannot be used: ``file``, ``line`` (1-based, None for the whole file), ``reason``."""

    def __init__(self, file: str, line: int | None, reason: str) -> None:
        super().__init__(f"{file}:{line}: {reason}" if line is not None else f"{file}: {reason}")
        self.file, self.line, self.reason = file, line, reason


def format_path(path: Iterable[PathPart]) -> str:
    """``("grid", "ENV_WALL_K", 2)`` as ``grid.ENV_WALL_K[2]``."""
    out = ""
    for part in path:
        out += f"[{part}]" if isinstance(part, int) else (f".{part}" if out else str(part))
    return out


@dataclass
class Document:
    """Plain data of a YAML file, the file's name and the line of every key and list entry."""

    file: str
    data: object
    lines: dict[DocPath, int] = field(default_factory=dict)

    def line(self, path: DocPath) -> int:
        """The line of ``path``, or of its nearest ancestor that has one."""
        while path not in self.lines and path:
            path = path[:-1]
        return self.lines.get(path, 1)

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
    try:
        loader = LimitedLoader(text)
    except yaml.YAMLError as exc:
        line, reason = yaml_fault(exc, text)
        raise CampaignFileError(file, int(line[1:]) if line else None, reason) from None
    try:
        node = loader.get_single_node()
        if node is None:
            raise CampaignFileError(file, None, "the file is empty (a campaign needs version: 1 and what to fly)")
        builder = _Builder(file, loader)
        builder.lines[()] = node.start_mark.line + 1
        return Document(file, builder.build(node, ()), builder.lines)
    except yaml.YAMLError as exc:
        line, reason = yaml_fault(exc, text)
        raise CampaignFileError(file, int(line[1:]) if line else None, f"not valid YAML: {reason}") from None
    except FileLimitError as exc:
        raise CampaignFileError(file, exc.line, exc.reason) from None
    finally:
        loader.dispose()


class _Builder:
    """Plain data from PyYAML's nodes, recording lines; refuses what YAML allows but a campaign must not."""

    def __init__(self, file: str, loader: yaml.SafeLoader) -> None:
        self.file, self.loader = file, loader
        self.lines: dict[DocPath, int] = {}

    def _error(self, node: yaml.Node, reason: str) -> CampaignFileError:
        return CampaignFileError(self.file, node.start_mark.line + 1, reason)

    def build(self, node: yaml.Node, path: DocPath) -> object:
        if isinstance(node, yaml.MappingNode):
            return self._mapping(node, path)
        if isinstance(node, yaml.SequenceNode):
            out = []
            for index, child in enumerate(node.value):
                self.lines[path + (index,)] = child.start_mark.line + 1
                out.append(self.build(child, path + (index,)))
            return out
        try:
            return self.loader.construct_object(node, deep=True)
        except (ValueError, TypeError, OverflowError) as exc:  # "!!float abc"; a ConstructorError passes on
            where = format_path(path)
            raise self._error(node, f"{where + ': ' if where else ''}{node.value!r} cannot be read ({exc})") from None

    def _mapping(self, node: yaml.MappingNode, path: DocPath) -> dict[str, object]:
        out: dict[str, object] = {}
        prefix = f"{format_path(path)}: " if path else ""
        for key_node, value_node in node.value:
            if key_node.tag == "tag:yaml.org,2002:merge":
                raise self._error(key_node, f"{prefix}YAML merge keys (<<) are not supported: write the keys out")
            key = self.loader.construct_object(key_node) if isinstance(key_node, yaml.ScalarNode) else None
            if not isinstance(key, str):
                raise self._error(key_node, f"{prefix}key {getattr(key_node, 'value', '...')!r} is not text: quote it")
            if key in out:
                first = self.lines[path + (key,)]
                raise self._error(key_node, f"{format_path(path + (key,))}: duplicate key (first at line {first})")
            self.lines[path + (key,)] = key_node.start_mark.line + 1
            out[key] = self.build(value_node, path + (key,))
        return out
