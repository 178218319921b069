"""The files the project reads: a size cap for each kind and one nesting limit, declared once.

Every reader of a file a user hands the project reads it through :func:`read_capped`
(bytes) or :func:`read_text_capped` (UTF-8 text), parses YAML with :func:`compose_yaml`
(or :class:`LimitedLoader`) and JSON with :func:`load_json`. A file over its kind's cap,
or nested deeper than :data:`MAX_NESTING`, is refused with one line before any work
that grows with it: PyYAML's composer and ``json``'s decoder recurse once per level (a
file of 1,000 ``[`` was a RecursionError of ~3,000 lines), and PyYAML's pure-Python
parser reads about 0.1-0.8 MB/s (a 10 MB parameter file failed at its line 1 after 85 s).

The caps (bytes), far above what a real file of each kind holds:

=========================  =========  ===============================================
kind                       cap        a real one
=========================  =========  ===============================================
parameter file             64 KiB     every parameter at its default: 1.4 KiB
mission file               1 MiB      1,000 items (the vehicle's limit): ~40 KiB
Zenoh access/credentials   64 KiB     a user and password per subscriber: ~60 B each
signing key file           4 KiB      one line: 64 hex digits or a passphrase
log ``run.json``           64 KiB     ~100 B
log ``inputs.jsonl``       256 MiB,   one line per MAVLink frame handled (<= 280 B,
                           4 KiB a    ~620 B as a line); a MAVSDK client streaming
                           line       set-points at 50 Hz logs ~20 MiB an hour
recording (MCAP)           none       an hour at ``--speed max`` is ~1 GiB; every JSON
                                      payload and metadata value nesting-limited
=========================  =========  ===============================================

YAML files are also limited to :data:`MAX_YAML_VALUES` values with every alias counted
as what it expands to (a "billion laughs" stops there, while composing, before any
reader walks the document).

Interface:

- :class:`FileLimitError` (``reason``, ``line``): a file over a limit; the message has no
  file name, each reader puts its own ``FILE[:LINE]:`` in front;
- :func:`read_capped` ``(path, limit, what) -> bytes``; :func:`read_text_capped` (UTF-8);
- :class:`LimitedLoader` (PyYAML's safe loader, limited), :func:`compose_yaml`
  ``(text, on_entry=None) -> Node | None``;
- :func:`check_json_nesting`, :func:`load_json` ``(text, **json_kwargs)``.
"""

from __future__ import annotations

import codecs
import json
import os
import re
from collections.abc import Callable
from pathlib import Path
from typing import Any, BinaryIO

import yaml

from uavm_sitl.contracts.errors import UavmError

KIB, MIB = 1 << 10, 1 << 20
PARAM_FILE_BYTES = 64 * KIB
MISSION_FILE_BYTES = 1 * MIB
ACCESS_FILE_BYTES = 64 * KIB  # a vehicle's access file and a subscriber's credentials file
KEY_FILE_BYTES = 4 * KIB
RUN_FILE_BYTES = 64 * KIB
INPUTS_FILE_BYTES = 256 * MIB
INPUT_LINE_BYTES = 4 * KIB
#: Collections inside collections, in any YAML or JSON file read (the deepest the project writes: 4).
READ_BLOCK_BYTES = 1 * MIB  # what a FIFO or a device is read in, up to its cap
MAX_NESTING = 32
#: YAML values of one file, aliases counted as what they expand to.
MAX_YAML_VALUES = 200_000


class FileLimitError(UavmError, ValueError):
    """A file over one of the limits: ``reason`` (no file name) and ``line`` (1-based) where that is known."""

    def __init__(self, reason: str, line: int | None = None) -> None:
        super().__init__(reason)
        self.reason = reason
        self.line = line


def read_capped(path: Path | str, limit: int, what: str) -> bytes:
    """The bytes of the file at ``path``; FileLimitError "N bytes: WHAT has at most LIMIT bytes" past ``limit``.

    A file whose size says so is refused before anything is read; at most ``limit + 1``
    bytes are read of any other, so a FIFO, ``/dev/zero`` or a file that grows is
    refused as quickly. OSError as ``open`` and ``read`` raise it.
    """
    with open(path, "rb") as stream:
        size = os.fstat(stream.fileno()).st_size  # 0 for a FIFO or a device
        data = b"" if size > limit else _read_at_most(stream, size, limit + 1)
        if size > limit or len(data) > limit:
            shown = str(size) if size > limit else f"more than {limit}"
            raise FileLimitError(f"{shown} bytes: {what} has at most {limit} bytes")
    return data


def _read_at_most(stream: BinaryIO, size: int, count: int) -> bytes:
    """Up to ``count`` bytes of ``stream``, whose size says ``size``.

    ``read(count)`` would allocate ``count`` bytes at once (256 MiB for a log's cap, to read a
    file of a few kB): read the size and one byte more, and only a FIFO, a device or a file
    that grew goes on, in blocks.
    """
    data = stream.read(min(size + 1, count))
    if len(data) <= size:
        return data
    parts, total = [data], len(data)
    while total < count:
        block = stream.read(min(READ_BLOCK_BYTES, count - total))
        if not block:
            break
        parts.append(block)
        total += len(block)
    return b"".join(parts)


def read_text_capped(path: Path | str, limit: int, what: str) -> str:
    """:func:`read_capped` decoded as UTF-8 (a byte-order mark dropped); FileLimitError
    "not UTF-8 text (byte 0xNN)" with the line of the first byte that is not."""
    raw = read_capped(path, limit, what)
    try:
        return raw.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        at = exc.start + (3 if raw.startswith(codecs.BOM_UTF8) else 0)  # the codec counts after the mark
        raise FileLimitError(f"not UTF-8 text (byte 0x{raw[at]:02x})", raw.count(b"\n", 0, at) + 1) from None


# --- YAML ---------------------------------------------------------------------------------
_COLLECTION_STARTS = (yaml.SequenceStartEvent, yaml.MappingStartEvent)


class LimitedLoader(yaml.SafeLoader):
    """PyYAML's safe loader that stops composing past :data:`MAX_NESTING` or :data:`MAX_YAML_VALUES`.

    ``on_entry(key_node, value_node)``, if set, is called for each entry of a top-level
    mapping once the parser has accepted what follows its value (the next key, or the
    end of the mapping): a reader that refuses an entry stops the parse there, without
    composing the rest of the file, and a syntax error just after a value (which may
    have run on into the next line) is still reported as the syntax error it is.
    """

    def __init__(self, stream: str, on_entry: Callable[[yaml.Node, yaml.Node], None] | None = None) -> None:
        super().__init__(stream)
        self.on_entry = on_entry
        self._depth = 0  # collections open
        self._values = 0  # values composed so far, an alias counted as what it expands to
        self._expanded: dict[int, int] = {}  # id(anchored node) -> values it expands to
        self._pending: tuple[yaml.Node, yaml.Node] | None = None  # the top-level entry not yet handed over

    def fetch_flow_collection_start(self, TokenClass: Any) -> None:
        # the scanner looks ahead over every open flow level for each token: 1,000 '[' cost it ~1 s
        if self.flow_level >= MAX_NESTING:
            raise FileLimitError(f"nested more than {MAX_NESTING} levels deep", self.get_mark().line + 1)
        super().fetch_flow_collection_start(TokenClass)

    def compose_node(self, parent: yaml.Node | None, index: Any) -> yaml.Node:
        event = self.peek_event()  # a syntax error up to here raises first
        top_level = self._depth == 1 and isinstance(parent, yaml.MappingNode)
        if top_level and index is None:  # the next key: the entry before it is complete
            self._hand_over()
        node = self._compose_counted(parent, index, event)
        if top_level and isinstance(index, yaml.Node) and self.on_entry is not None:
            self._pending = (index, node)  # a value of the top-level mapping (index is its key)
        if self._depth == 0:  # the document's root: every entry is complete
            self._hand_over()
        return node

    def _compose_counted(self, parent: yaml.Node | None, index: Any, event: yaml.Event) -> yaml.Node:
        if isinstance(event, yaml.AliasEvent):
            node: yaml.Node = super().compose_node(parent, index)
            self._count(self._expanded.get(id(node), 1), event)
            return node
        collection = isinstance(event, _COLLECTION_STARTS)
        if collection and self._depth >= MAX_NESTING:
            raise FileLimitError(f"nested more than {MAX_NESTING} levels deep", event.start_mark.line + 1)
        before = self._values
        self._depth += collection
        try:
            node = super().compose_node(parent, index)
        finally:
            self._depth -= collection
        self._count(1, event)
        if event.anchor is not None:
            self._expanded[id(node)] = self._values - before
        return node

    def _hand_over(self) -> None:
        if self._pending is not None and self.on_entry is not None:
            entry, self._pending = self._pending, None
            self.on_entry(*entry)

    def _count(self, values: int, event: yaml.Event) -> None:
        self._values += values
        if self._values > MAX_YAML_VALUES:
            raise FileLimitError(f"more than {MAX_YAML_VALUES} YAML values (aliases expanding?)", event.start_mark.line + 1)


def compose_yaml(text: str, on_entry: Callable[[yaml.Node, yaml.Node], None] | None = None) -> yaml.Node | None:
    """The node graph of the single YAML document ``text`` (None if empty), composed by :class:`LimitedLoader`.

    Raises what PyYAML raises (``yaml.YAMLError``; see :mod:`uavm_sitl.contracts.yaml_faults`),
    FileLimitError past a limit, and whatever ``on_entry`` raises.
    """
    loader = LimitedLoader(text, on_entry)
    try:
        node: yaml.Node | None = loader.get_single_node()
        return node
    finally:
        loader.dispose()


# --- JSON ---------------------------------------------------------------------------------
_JSON_TOKENS = re.compile(r'"(?:[^"\\]|\\.)*"?|[\[\]{}]', re.DOTALL)


def check_json_nesting(text: str | bytes) -> None:
    """FileLimitError (with its line) if ``text`` opens more than :data:`MAX_NESTING` arrays/objects inside each other.

    Counts brackets outside strings, valid JSON or not (the decoder reports the rest);
    text with fewer brackets than the limit (a recorder's payload) is not scanned at all.
    """
    if isinstance(text, bytes):
        if text.count(b"[") + text.count(b"{") <= MAX_NESTING:
            return
        text = text.decode("utf-8", "replace")
    if text.count("[") + text.count("{") <= MAX_NESTING:
        return
    depth = 0
    for match in _JSON_TOKENS.finditer(text):
        token = match.group()
        if token in ("[", "{"):
            depth += 1
            if depth > MAX_NESTING:
                line = text.count("\n", 0, match.start()) + 1
                raise FileLimitError(f"nested more than {MAX_NESTING} levels deep", line)
        elif token in ("]", "}"):
            depth = max(0, depth - 1)


def load_json(text: str | bytes, **kwargs: Any) -> Any:
    """``json.loads(text, **kwargs)`` after :func:`check_json_nesting`; a FileLimitError is a ValueError."""
    check_json_nesting(text)
    return json.loads(text, **kwargs)
