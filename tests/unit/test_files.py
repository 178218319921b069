"""uavm_sitl.contracts.files: the size caps and the nesting limit every reader of a user's file goes through.

The readers' own messages for each hostile file are in tests/unit/test_bad_files.py; here the limits themselves:
where they stop, that they stop only there, and what they count.
"""

from __future__ import annotations

import contextlib
from pathlib import Path

import pytest
import yaml

from uavm_sitl.contracts.files import (
    MAX_NESTING,
    MAX_YAML_VALUES,
    FileLimitError,
    check_json_nesting,
    compose_yaml,
    load_json,
    read_capped,
    read_text_capped,
)


def test_a_file_at_its_cap_reads_and_one_byte_more_is_refused(tmp_path: Path) -> None:
    path = tmp_path / "f"
    path.write_bytes(b"x" * 100)
    assert read_capped(path, 100, "a test file") == b"x" * 100
    path.write_bytes(b"x" * 101)
    with pytest.raises(FileLimitError, match=r"^101 bytes: a test file has at most 100 bytes$"):
        read_capped(path, 100, "a test file")


def test_a_device_without_a_size_is_read_no_further_than_the_cap() -> None:
    with pytest.raises(FileLimitError, match=r"^more than 4096 bytes: a key has at most 4096 bytes$"):
        read_capped("/dev/zero", 4096, "a key")


@pytest.mark.parametrize(("cap", "refused"), [(4 << 20, False), (2 << 20, True)])
def test_a_fifo_is_read_in_blocks_up_to_its_cap(tmp_path: Path, cap: int, refused: bool) -> None:
    """A FIFO says size 0: what it carries (3 MiB here, several READ_BLOCK_BYTES) is read on, never past the cap."""
    import os
    import threading

    fifo, payload = tmp_path / "fifo", bytes(range(256)) * (12 << 10)

    def write() -> None:
        with open(fifo, "wb") as stream, contextlib.suppress(BrokenPipeError):
            stream.write(payload)

    os.mkfifo(fifo)
    writer = threading.Thread(target=write)
    writer.start()
    try:
        if refused:
            with pytest.raises(FileLimitError, match=rf"^more than {cap} bytes: a key has at most {cap} bytes$"):
                read_capped(fifo, cap, "a key")
        else:
            assert read_capped(fifo, cap, "a key") == payload
    finally:
        writer.join(timeout=10)


def test_text_that_is_not_utf8_names_its_line(tmp_path: Path) -> None:
    path = tmp_path / "f"
    path.write_bytes(b"\xef\xbb\xbfok\nok\n\xff\n")
    with pytest.raises(FileLimitError) as caught:
        read_text_capped(path, 100, "a test file")
    assert (caught.value.line, caught.value.reason) == (3, "not UTF-8 text (byte 0xff)")
    path.write_bytes(b"\xef\xbb\xbfok\n")
    assert read_text_capped(path, 100, "a test file") == "ok\n"  # the byte-order mark dropped


@pytest.mark.parametrize("style", ["flow", "block"])
def test_yaml_nests_up_to_the_limit_and_no_deeper(style: str) -> None:
    def nested(levels: int) -> str:
        if style == "flow":
            return "[" * levels + "]" * levels
        return "".join("  " * i + "- \n" for i in range(levels - 1)) + "  " * (levels - 1) + "- 1\n"

    assert compose_yaml(nested(MAX_NESTING)) is not None
    with pytest.raises(FileLimitError, match=f"nested more than {MAX_NESTING} levels deep"):
        compose_yaml(nested(MAX_NESTING + 1))


def test_an_alias_bomb_stops_while_composing() -> None:
    """Nine levels of ten aliases: 10^9 values once expanded, a few hundred nodes composed."""
    lines = ["a0: &a0 [1, 1, 1, 1, 1, 1, 1, 1, 1, 1]"]
    lines += [f"a{i}: &a{i} [{', '.join([f'*a{i - 1}'] * 10)}]" for i in range(1, 9)]
    with pytest.raises(FileLimitError, match=f"more than {MAX_YAML_VALUES} YAML values") as caught:
        compose_yaml("\n".join(lines) + "\n")
    assert caught.value.line == 6  # 10^6 values by a5's end


def test_aliases_below_the_limit_compose() -> None:
    node = compose_yaml("a: &a [1, 2]\nb: [*a, *a]\n")
    assert isinstance(node, yaml.MappingNode)


def test_entries_are_handed_over_as_they_are_composed() -> None:
    seen: list[str] = []

    def entry(key: yaml.Node, value: yaml.Node) -> None:
        seen.append(key.value)
        if key.value == "stop":
            raise KeyError("stop")

    with pytest.raises(KeyError):
        compose_yaml("a: 1\nb: {c: 2}\nstop: 3\nbroken: [\n", entry)  # the syntax error after it is never reached
    assert seen == ["a", "b", "stop"]


def test_json_nesting_counts_brackets_outside_strings_only() -> None:
    check_json_nesting('{"a": "' + "[" * 1000 + '"}')
    check_json_nesting("[" * MAX_NESTING + "]" * MAX_NESTING)
    with pytest.raises(FileLimitError) as caught:
        check_json_nesting('{"x": 1,\n "y": ' + "[" * (MAX_NESTING + 1))
    assert caught.value.line == 2
    assert load_json(b'{"a": [1, {"b": "]]]"}]}') == {"a": [1, {"b": "]]]"}]}
    with pytest.raises(ValueError, match="nested more than"):  # a FileLimitError is a ValueError, as a JSON error is
        load_json(b"[" * 1000)
