"""YAML with line numbers: plain data from PyYAML's safe loader, and the line of every key and entry.

Refuses what YAML allows but a mission must not (duplicate keys, merge keys, keys that are not
text, values an explicit tag cannot read, alias bombs, deep nesting), and turns PyYAML's syntax
errors into one-line :class:`~gcs.mission_file.errors.MissionFileError` s.

Interface
---------
- ``_compose(text, file) -> _Document``: ``data`` and ``line(path)`` (1-based; the nearest
  ancestor's line for a path without one).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import yaml

from gcs.mission_file.errors import DocPath, MissionFileError, format_path
from gcs.mission_file.prose import _kind_of
from uavm_sitl.contracts.files import MAX_NESTING, MAX_YAML_VALUES, FileLimitError, LimitedLoader

_MAX_NODES = MAX_YAML_VALUES  # after alias expansion: LimitedLoader stops a bomb first, this a recursive alias
_MAX_DEPTH = MAX_NESTING


@dataclass
class _Document:
    """Plain data of a YAML file and the line (1-based) of every key and list entry, by path."""

    data: object
    lines: dict[DocPath, int] = field(default_factory=dict)

    def line(self, path: DocPath) -> int:
        """The line of ``path``, or of its nearest ancestor that has one."""
        while path not in self.lines and path:
            path = path[:-1]
        return self.lines.get(path, 1)


class _Composer:
    """Builds plain data from PyYAML's node graph, recording lines and refusing what YAML allows but a mission must not."""

    def __init__(self, file: str, loader: yaml.SafeLoader) -> None:
        self.file = file
        self.loader = loader
        self.lines: dict[DocPath, int] = {}
        self.nodes = 0

    def error(self, node: yaml.Node, reason: str) -> MissionFileError:
        return MissionFileError(self.file, node.start_mark.line + 1, reason)

    def build(self, node: yaml.Node, path: DocPath) -> object:
        self.nodes += 1
        if self.nodes > _MAX_NODES:
            raise self.error(node, f"more than {_MAX_NODES} YAML values (aliases expanding?)")
        if len(path) > _MAX_DEPTH:
            raise self.error(node, f"nested more than {_MAX_DEPTH} levels deep")
        if isinstance(node, yaml.MappingNode):
            return self._mapping(node, path)
        if isinstance(node, yaml.SequenceNode):
            out = []
            for index, child in enumerate(node.value):
                self.lines[path + (index,)] = child.start_mark.line + 1
                out.append(self.build(child, path + (index,)))
            return out
        return self.scalar(node, path)

    def scalar(self, node: yaml.Node, path: DocPath) -> object:
        """A scalar as the safe loader reads it; a value its explicit tag cannot read ("!!float abc") is refused."""
        try:
            return self.loader.construct_object(node, deep=True)
        except (ValueError, TypeError, OverflowError) as exc:  # ConstructorError (a MarkedYAMLError) passes on
            where = format_path(path)
            tag = str(node.tag).rsplit(":", 1)[-1]
            raise self.error(node, f"{where + ': ' if where else ''}{node.value!r} is not a valid !!{tag} ({exc})") from None

    def _mapping(self, node: yaml.MappingNode, path: DocPath) -> dict[str, object]:
        out: dict[str, object] = {}
        for key_node, value_node in node.value:
            where = format_path(path)
            prefix = f"{where}: " if where else ""
            if key_node.tag == "tag:yaml.org,2002:merge":
                raise self.error(key_node, f"{prefix}YAML merge keys (<<) are not supported: write the keys out")
            key = self.scalar(key_node, path) if isinstance(key_node, yaml.ScalarNode) else None
            if not isinstance(key, str):
                shown = key_node.value if isinstance(key_node, yaml.ScalarNode) else "a collection"
                raise self.error(key_node, f"{prefix}key {shown!r} is not text (YAML reads it as {_kind_of(key)}): quote it")
            line = key_node.start_mark.line + 1
            if key in out:
                raise self.error(key_node, f"{format_path(path + (key,))}: duplicate key (first at line {self.lines[path + (key,)]})")
            self.lines[path + (key,)] = line
            out[key] = self.build(value_node, path + (key,))
        return out


def _compose(text: str, file: str) -> _Document:
    try:
        loader = LimitedLoader(text)
    except yaml.reader.ReaderError as exc:
        line = text.count("\n", 0, exc.position) + 1
        raise MissionFileError(file, line, f"character {exc.character:#06x} is not allowed in a YAML file") from None
    try:
        node = loader.get_single_node()
        if node is None:
            raise MissionFileError(file, None, "the file is empty (a mission needs version: 1 and items)")
        composer = _Composer(file, loader)
        composer.lines[()] = node.start_mark.line + 1
        data = composer.build(node, ())
        return _Document(data, composer.lines)
    except yaml.MarkedYAMLError as exc:
        raise _syntax_error(exc, file, text) from None
    except FileLimitError as exc:
        raise MissionFileError(file, exc.line, exc.reason) from None
    finally:
        loader.dispose()


def _syntax_error(exc: yaml.MarkedYAMLError, file: str, text: str) -> MissionFileError:
    mark = exc.problem_mark or exc.context_mark
    last_line = text.rstrip().count("\n") + 1  # a mark at the end of the file: its last written line
    line = min(mark.line + 1, last_line) if mark is not None else None
    problem = exc.problem or "invalid YAML"
    if "'\\t'" in problem:
        return MissionFileError(file, line, "tab character: YAML indents with spaces, never tabs")
    if "another document" in problem:
        return MissionFileError(file, line, "a second YAML document ('---'): a mission file holds one")
    if "<stream end>" in problem or "end of stream" in problem:
        context = f" {exc.context}" if exc.context else ""
        return MissionFileError(file, line, f"the file ends in the middle of something ({problem}{context}): is it complete?")
    if isinstance(exc, yaml.constructor.ConstructorError):
        return MissionFileError(file, line, f"{problem} (only plain YAML values: numbers, text, true/false, lists, mappings)")
    context = f" ({exc.context})" if exc.context else ""
    return MissionFileError(file, line, f"YAML syntax: {problem}{context}")
