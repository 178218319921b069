"""A YAML file a user writes, as plain data with the line of every key and entry: one reader for every kind.

Plain data as PyYAML's safe loader reads it, composed by :class:`~uavm_sitl.contracts.files.LimitedLoader`
(alias bombs, nesting), refusing what YAML allows but a file of the project must not: duplicate
keys, merge keys, keys that are not text, values an explicit tag cannot read (``!!float abc``),
more than :data:`~uavm_sitl.contracts.files.MAX_YAML_VALUES` values or deeper than
:data:`~uavm_sitl.contracts.files.MAX_NESTING` as built (a recursive alias). PyYAML's syntax errors
become one-line reasons. Every fault is raised as the reader's own error, ``error(file, line, reason)``.

Interface
---------
- :data:`PathPart`, :data:`DocPath`: a place in the document, as ``("items", 3, "ee", "pitch_deg")``;
  :func:`format_path` writes it ``items[3].ee.pitch_deg``.
- :class:`YamlDocument`: ``data`` and ``line(path)`` (1-based; the nearest ancestor's line for a
  path without one).
- :data:`ErrorFactory`: ``(file, line or None, reason) -> UavmError``.
- :func:`compose_document` ``(text, file, *, error, kind, empty) -> YamlDocument``: ``kind`` names the
  file in messages (``"a mission file"``), ``empty`` is the reason for a file with no document.
- :func:`first_violation` ``(errors, explain, rank) -> (line, reason) | None``: of a JSON Schema
  validator's errors over a document, the first in file order.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Mapping
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import yaml

from uavm_sitl.contracts.errors import UavmError
from uavm_sitl.contracts.files import MAX_NESTING, MAX_YAML_VALUES, FileLimitError, LimitedLoader
from uavm_sitl.contracts.yaml_faults import yaml_fault
from uavm_sitl.contracts.yaml_values import kind_of

if TYPE_CHECKING:
    import jsonschema

PathPart = str | int
DocPath = tuple[PathPart, ...]
ErrorFactory = Callable[[str, int | None, str], UavmError]

_MAX_NODES = MAX_YAML_VALUES  # after alias expansion: LimitedLoader stops a bomb first, this a recursive alias
_MAX_DEPTH = MAX_NESTING


def format_path(path: Iterable[PathPart]) -> str:
    """``("items", 3, "ee", "x")`` as ``items[3].ee.x``."""
    out = ""
    for part in path:
        out += f"[{part}]" if isinstance(part, int) else (f".{part}" if out else str(part))
    return out


@dataclass
class YamlDocument:
    """Plain data of a YAML file and the line (1-based) of every key and list entry, by path."""

    data: object
    lines: dict[DocPath, int] = field(default_factory=dict)

    def line(self, path: DocPath) -> int:
        """The line of ``path``, or of its nearest ancestor that has one."""
        while path not in self.lines and path:
            path = path[:-1]
        return self.lines.get(path, 1)


class _Composer:
    """Builds plain data from PyYAML's node graph, recording lines and refusing what YAML allows but a file must not."""

    def __init__(self, file: str, loader: yaml.SafeLoader, error: ErrorFactory) -> None:
        self.file = file
        self.loader = loader
        self.make_error = error
        self.lines: dict[DocPath, int] = {}
        self.nodes = 0

    def error(self, node: yaml.Node, reason: str) -> UavmError:
        return self.make_error(self.file, node.start_mark.line + 1, reason)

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
                raise self.error(key_node, f"{prefix}key {shown!r} is not text (YAML reads it as {kind_of(key)}): quote it")
            line = key_node.start_mark.line + 1
            if key in out:
                raise self.error(key_node, f"{format_path(path + (key,))}: duplicate key (first at line {self.lines[path + (key,)]})")
            self.lines[path + (key,)] = line
            out[key] = self.build(value_node, path + (key,))
        return out


def compose_document(text: str, file: str, *, error: ErrorFactory, kind: str, empty: str) -> YamlDocument:
    """``text`` as a :class:`YamlDocument`; any fault is ``error(file, line, reason)`` (``kind``: "a mission file")."""
    try:
        loader = LimitedLoader(text)
    except yaml.YAMLError as exc:  # a control character: the reader checks the whole text first
        raise _fault(exc, file, text, error) from None
    try:
        node = loader.get_single_node()
        if node is None:
            raise error(file, None, empty)
        composer = _Composer(file, loader, error)
        composer.lines[()] = node.start_mark.line + 1
        data = composer.build(node, ())
        return YamlDocument(data, composer.lines)
    except yaml.MarkedYAMLError as exc:
        raise _syntax_error(exc, file, text, error, kind) from None
    except yaml.YAMLError as exc:
        raise _fault(exc, file, text, error) from None
    except FileLimitError as exc:
        raise error(file, exc.line, exc.reason) from None
    finally:
        loader.dispose()


def _fault(exc: yaml.YAMLError, file: str, text: str, error: ErrorFactory) -> UavmError:
    line, reason = yaml_fault(exc, text)
    return error(file, int(line[1:]) if line else None, reason)


def _syntax_error(exc: yaml.MarkedYAMLError, file: str, text: str, error: ErrorFactory, kind: str) -> UavmError:
    mark = exc.problem_mark or exc.context_mark
    last_line = text.rstrip().count("\n") + 1  # a mark at the end of the file: its last written line
    line = min(mark.line + 1, last_line) if mark is not None else None
    problem = exc.problem or "invalid YAML"
    if "'\\t'" in problem:
        return error(file, line, "tab character: YAML indents with spaces, never tabs")
    if "another document" in problem:
        return error(file, line, f"a second YAML document ('---'): {kind} holds one")
    if "<stream end>" in problem or "end of stream" in problem:
        context = f" {exc.context}" if exc.context else ""
        return error(file, line, f"the file ends in the middle of something ({problem}{context}): is it complete?")
    if isinstance(exc, yaml.constructor.ConstructorError):
        return error(file, line, f"{problem} (only plain YAML values: numbers, text, true/false, lists, mappings)")
    context = f" ({exc.context})" if exc.context else ""
    return error(file, line, f"YAML syntax: {problem}{context}")


def first_violation(
    errors: Iterable[jsonschema.ValidationError],
    explain: Callable[[jsonschema.ValidationError, DocPath], tuple[int, str, str]],
    rank: Mapping[str, int],
) -> tuple[int, str] | None:
    """The first schema violation in file order as ``(line, reason)``; None if there is none.

    ``explain(error, path) -> (line, where, reason)``; the reason returned is ``"where: reason"``
    (``reason`` alone where ``where`` is empty). On one line the lower ``rank`` of the validator
    keyword wins (an unknown key, a typo, says more than what follows from it; 2 for a keyword not
    ranked), and a key missing where an unknown key stands is not reported at all.
    """
    errors = list(errors)
    unknown_at = {tuple(e.absolute_path) for e in errors if e.validator == "additionalProperties"}
    candidates = []
    for e in errors:
        path: DocPath = tuple(e.absolute_path)
        if e.validator == "required" and path in unknown_at:
            continue
        line, where, reason = explain(e, path)
        candidates.append((line, rank.get(str(e.validator), 2), where, reason))
    if not candidates:
        return None
    line, _, where, reason = min(candidates)
    return line, f"{where}: {reason}" if where else reason
