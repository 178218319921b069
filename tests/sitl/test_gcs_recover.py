"""``uavm-gcs recover``: a recording cut by ``kill -9`` of a real recorder becomes an indexed MCAP file.

A real ``uavm-gcs record`` process (the helpers of tests/sitl/test_gcs_record.py) records
a hovering vehicle at 1x and is killed with SIGKILL mid-recording. Its MCAP has no
footer: ``mcap``'s indexed reader raises on it, the streaming reader reads it. ``python
-m gcs.cli recover`` (a real process) writes a file the indexed reader opens, with a
summary whose statistics count exactly the messages the streaming reader finds in the
cut file, the same messages, and the ``uavm.recovered`` metadata record. ``uavm-sitl
report`` works on both files and gives the same metrics.
"""

from __future__ import annotations

import json
import signal
import subprocess
import sys
from pathlib import Path

import pytest
from mcap.exceptions import McapError
from mcap.reader import make_reader

from gcs.recording import read_recording
from uavm_sitl.orchestration.cli import main as sitl_main

from .conftest import start_sim, stop_sim
from .test_gcs_record import Recorder, recorders  # noqa: F401 - the fixture

SUBPROCESS_TIMEOUT_S = 120.0


def _recover(*argv: str) -> subprocess.CompletedProcess[str]:
    cmd = [sys.executable, "-m", "gcs.cli", "recover", *argv]
    return subprocess.run(cmd, capture_output=True, text=True, timeout=SUBPROCESS_TIMEOUT_S, check=False)


def _messages(recording_path: Path) -> list[tuple[str, int, int, bytes]]:
    """(topic, log time, publish time, JSON) of every message, as the streaming reader reads them."""
    recording = read_recording(recording_path)
    return sorted((topic, *entry) for topic, entries in recording.raw.items() for entry in entries)


def test_a_recording_cut_by_kill9_is_recovered_to_an_indexed_file(recorders: list[Recorder], tmp_path: Path) -> None:  # noqa: F811
    sim = start_sim(speed="1")
    cut = tmp_path / "cut.mcap"
    try:
        rec = Recorder(["--connect", sim.vehicle.api_url, "--zenoh", sim.vehicle.zenoh_endpoint], cut, "--flush", "0.2")
        recorders.append(rec)
        rec.wait_line("zenoh: receiving")
        sim.collect(2.0, keep=lambda m: False)  # mid-recording, at no particular moment
        rec.proc.kill()
        assert rec.wait() == -signal.SIGKILL
    finally:
        stop_sim(sim)

    with open(cut, "rb") as f, pytest.raises(McapError):  # before: indexed readers cannot open it
        list(make_reader(f).iter_messages())
    streamed = _messages(cut)
    assert read_recording(cut).truncated and len(streamed) > 1000

    done = _recover(str(cut))
    assert done.returncode == 0 and done.stderr == "", done.stderr
    fixed = tmp_path / "cut.recovered.mcap"
    assert f"{cut} was cut short" in done.stdout and f"wrote {fixed}: {len(streamed)} messages" in done.stdout
    with open(fixed, "rb") as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        assert summary is not None and summary.statistics is not None
        assert summary.statistics.message_count == len(streamed)
        indexed = sorted((c.topic, m.log_time, m.publish_time, m.data) for _, c, m in reader.iter_messages(log_time_order=False))
    assert indexed == streamed
    recovered = read_recording(fixed)
    assert not recovered.truncated and recovered.problem is None
    (note,) = recovered.metadata["uavm.recovered"]
    assert note["source"] == "cut.mcap" and note["complete"] == "false" and int(note["messages"]) == len(streamed)
    assert recovered.metadata["uavm.recording"] == read_recording(cut).metadata["uavm.recording"]

    again = _recover(str(cut))  # the output exists: refused, one line
    assert again.returncode == 2 and again.stderr.strip().splitlines() == [f"uavm-gcs: error: {fixed} exists (--force to overwrite it)"]

    metrics = {}
    for name, path in (("cut", cut), ("recovered", fixed)):
        out = tmp_path / f"report-{name}"
        assert sitl_main(["report", str(path), "--out", str(out)]) == 0
        metrics[name] = json.loads((out / "metrics.json").read_text())
    assert metrics["recovered"] == metrics["cut"]


def test_recover_refuses_what_is_not_a_recording(tmp_path: Path) -> None:
    path = tmp_path / "notes.mcap"
    path.write_bytes(b"[" * 1000)
    done = _recover(str(path), "--out", str(tmp_path / "out.mcap"))
    assert done.returncode == 2 and done.stderr.strip().splitlines() == [f"uavm-gcs: error: {path} is not an MCAP file"]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["notes.mcap"]  # no output, no temporary file left
