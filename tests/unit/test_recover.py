"""gcs.recover on recordings written by the recorder's own writer and cut at every kind of place.

The real recorder killed with SIGKILL is tests/sitl/test_gcs_recover.py; here the cut is
made by hand (a prefix of a file flushed chunk by chunk), so that a cut inside a chunk,
just after one, and no cut at all are each shown: the recovered file opens with the
indexed reader and holds exactly what the streaming reader reads in the cut one.
"""

from __future__ import annotations

from pathlib import Path

import pytest
from mcap.reader import make_reader

from gcs.recording import read_recording
from gcs.recover import recover

from .test_recording import _write


def _streamed(path: Path) -> list[tuple[str, int, int, bytes]]:
    recording = read_recording(path)
    return sorted((topic, *entry) for topic, entries in recording.raw.items() for entry in entries)


def _indexed(path: Path) -> list[tuple[str, int, int, bytes]]:
    with open(path, "rb") as f:
        return sorted((c.topic, m.log_time, m.publish_time, m.data) for _, c, m in make_reader(f).iter_messages(log_time_order=False))


@pytest.fixture(scope="module")
def whole(tmp_path_factory: pytest.TempPathFactory) -> bytes:
    path = tmp_path_factory.mktemp("rec") / "whole.mcap"
    _write(path, range(600), flush_every=100).close({"done": True})
    return path.read_bytes()


@pytest.mark.parametrize("keep", [0.5, 0.8, 0.999, 1.0])
def test_a_cut_recording_recovers_what_the_stream_holds(tmp_path: Path, whole: bytes, keep: float) -> None:
    cut, fixed = tmp_path / "cut.mcap", tmp_path / "fixed.mcap"
    cut.write_bytes(whole[: int(len(whole) * keep)])
    done = recover(cut, fixed)
    assert done.complete == (done.stopped is None) == (keep == 1.0)
    assert _indexed(fixed) == _streamed(cut) and done.messages == len(_streamed(cut)) > 0
    assert read_recording(fixed).summary() == read_recording(cut).summary()  # the recorder's summary only if it was there
    assert [p.name for p in tmp_path.iterdir() if p.suffix == ".part"] == []


def test_a_cut_file_cannot_be_read_with_the_index_and_can_after(tmp_path: Path, whole: bytes) -> None:
    cut, fixed = tmp_path / "cut.mcap", tmp_path / "fixed.mcap"
    cut.write_bytes(whole[: len(whole) // 2])
    with open(cut, "rb") as f, pytest.raises(Exception):  # noqa: B017 - mcap raises its own errors, no common base
        list(make_reader(f).iter_messages())
    recover(cut, fixed)
    with open(fixed, "rb") as f:
        summary = make_reader(f).get_summary()
    assert summary is not None and summary.statistics is not None
    assert summary.statistics.message_count == len(_streamed(cut)) and summary.chunk_indexes
