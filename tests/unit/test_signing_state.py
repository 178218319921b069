"""The shared stream table (SignatureCheck: floor, observe, room) and its state file (firmware_sim.io.mavlink.signing_state)."""

from __future__ import annotations

import hashlib
import logging
from pathlib import Path

import pytest

from firmware_sim.io.mavlink.signing_state import (
    MAX_FILE_BYTES,
    RESERVE,
    SigningState,
    StateFormatError,
    default_path,
    read_state,
)
from uavm_sitl.contracts.protocol.dialect import load_dialect
from uavm_sitl.contracts.protocol.signing import MAX_STREAMS, SignatureCheck, signing_timestamp

KEY = hashlib.sha256(b"state").digest()


def _frame(key: bytes | None, timestamp: int, link_id: int = 0, system: int = 245) -> bytes:
    mav = load_dialect().MAVLink(None, srcSystem=system, srcComponent=190)
    if key is not None:
        mav.signing.secret_key, mav.signing.sign_outgoing = key, True
        mav.signing.timestamp, mav.signing.link_id = timestamp, link_id
    return bytes(mav.heartbeat_encode(6, 8, 0, 0, 0).pack(mav))


def test_the_floor_holds_new_streams_only() -> None:
    check = SignatureCheck(KEY, newest=5000, streams={(0, 245, 190): 100}, floor=4000)
    assert check.accept(_frame(KEY, 101))  # a known stream goes on from its own timestamp
    assert not check.accept(_frame(KEY, 3999, link_id=1))  # a new one must be newer than the floor
    assert check.accept(_frame(KEY, 4001, link_id=1))


def test_observe_counts_genuine_signed_frames_and_ignores_the_rest() -> None:
    check = SignatureCheck(KEY, newest=1000)
    check.observe(_frame(None, 0))
    check.observe(_frame(hashlib.sha256(b"other").digest(), 2000))
    assert check.streams == {} and check.rejected == 0
    check.observe(_frame(KEY, 2000))
    assert check.streams == {(0, 245, 190): 2000}
    assert not check.accept(_frame(KEY, 2000))  # what was observed is a replay where signing is required


def test_a_full_table_forgets_its_oldest_stream_and_raises_the_floor() -> None:
    check = SignatureCheck(KEY, newest=10_000)
    for system in range(MAX_STREAMS):
        assert check.accept(_frame(KEY, 10_000 + system, system=system))
    assert check.accept(_frame(KEY, 20_000, link_id=9))
    assert len(check.streams) == MAX_STREAMS and (0, 0, 190) not in check.streams and check.floor == 10_000
    assert not check.accept(_frame(KEY, 10_000, system=0))  # the forgotten stream's last frame, again


def test_the_file_is_written_ahead_of_what_is_accepted(tmp_path: Path, caplog: pytest.LogCaptureFixture) -> None:
    path = default_path(tmp_path / "key.txt", 3)
    assert path == tmp_path / "key.txt.sysid3.timestamps"
    with caplog.at_level(logging.WARNING):
        check = SigningState(path).open(KEY)
    assert len(caplog.records) == 1 and "not found (first start" in caplog.text
    floor, streams = read_state(path)  # written at once
    assert streams == {} and floor == check.floor and abs(floor - signing_timestamp()) < 10 * 100_000
    now = signing_timestamp()
    assert check.accept(_frame(KEY, now))
    assert read_state(path)[1] == {(0, 245, 190): now + RESERVE}
    before = path.stat().st_mtime_ns, path.read_text()
    assert check.accept(_frame(KEY, now + RESERVE))  # covered: no write
    assert (path.stat().st_mtime_ns, path.read_text()) == before
    assert check.accept(_frame(KEY, now + RESERVE + 1))
    assert read_state(path)[1] == {(0, 245, 190): now + 2 * RESERVE + 1}
    again = SigningState(path).open(KEY)  # a restart
    assert not again.accept(_frame(KEY, now + RESERVE + 1)) and not again.accept(_frame(KEY, now + 2 * RESERVE + 1))
    assert again.accept(_frame(KEY, now + 2 * RESERVE + 2))


@pytest.mark.parametrize(
    ("content", "reason"),
    [
        (b"", "no 'floor T' line"),
        (b"floor 1\nfloor 2\n", "line 2"),
        (b"floor 1\nstream 0 245 190\n", "line 2"),
        (b"floor 1\nstream 256 245 190 7\n", "'256' is not an integer 0..255"),
        (b"floor 1\nstream 0 245 190 " + b"9" * 5000 + b"\n", "is not an integer"),
        (b"floor \xd9\xa1\n", "not ASCII"),
        (b"floor 1\n" + b"#" * MAX_FILE_BYTES, "larger than"),
        (b"floor 1\n" + b"".join(b"stream 0 %d 1 5\n" % (i % 256) for i in range(MAX_STREAMS + 1)), "line"),
    ],
)
def test_a_corrupt_file_says_where(tmp_path: Path, content: bytes, reason: str) -> None:
    path = tmp_path / "state"
    path.write_bytes(content)
    with pytest.raises(StateFormatError, match=reason):
        read_state(path)


def test_a_corrupt_or_unwritable_file_is_one_warning_and_the_clock_floor(tmp_path: Path, caplog: pytest.LogCaptureFixture) -> None:
    path = tmp_path / "state"
    path.write_text("floor 1\nstream x\n")
    with caplog.at_level(logging.WARNING):
        check = SigningState(path).open(KEY)
    assert len(caplog.records) == 1 and "corrupt (line 2" in caplog.text
    assert check.floor >= signing_timestamp() - 10 * 100_000 and read_state(path)[0] == check.floor  # rewritten
    caplog.clear()
    nowhere = SigningState(tmp_path / "missing-dir" / "state")
    with caplog.at_level(logging.WARNING):
        check = nowhere.open(KEY)
        assert check.accept(_frame(KEY, signing_timestamp()))  # signed input is still accepted
        assert check.accept(_frame(KEY, signing_timestamp() + 2 * RESERVE))
    said = [r.getMessage().split(": ", 1)[1].split(";")[0] for r in caplog.records]  # once each, not per frame
    assert said == ["not found (first start with this key?)", "cannot write it (No such file or directory)"]
