"""``uavm-sitl demo``, the README's first command, end to end: vehicle, mission, recording, report."""

from __future__ import annotations

import importlib.util
import json
import subprocess
import sys
from pathlib import Path

from pymavlink import mavutil

from gcs.recording import read_recording


def test_demo_flies_the_wall_task_and_writes_the_report(tmp_path: Path) -> None:
    result = subprocess.run([sys.executable, "-m", "uavm_sitl.orchestration.cli", "demo"], cwd=tmp_path, capture_output=True,
                            text=True, timeout=600)  # fmt: skip
    assert result.returncode == 0, result.stderr[-3000:] + result.stdout[-2000:]
    run = Path(result.stdout.strip().splitlines()[-1])
    assert run.parent == tmp_path / "runs" and run.name.startswith("demo-")
    metrics = json.loads((run / "report" / "metrics.json").read_text())
    # the in-process wall scenario: first contact 0.316 s, pushed back 0.253 m, no PC (README, claims table)
    assert abs(metrics["first_contact_time_s"] - 0.316) <= 0.002
    assert abs(metrics["max_uav_position_deviation_m"] - 0.253) <= 0.01
    assert metrics["pc_z_active_steps"] == 0 and metrics["pc_w_active_steps"] == 0
    assert (run / "report" / "wall.png").stat().st_size > 10_000
    # the recording reopens with the tools' own readers
    tlog = mavutil.mavlink_connection(str(run / "flight.tlog"))
    assert tlog.recv_match(type="HEARTBEAT", blocking=False) is not None
    recording = read_recording(run / "flight.mcap")
    assert recording is not None
    assert recording.count("/tf") > 2500 and recording.count("/scene") >= 60  # the robot in 3D for Foxglove (50 Hz, 1 Hz)
    if importlib.util.find_spec("rerun") is not None:  # the view extra: the 3D view and how to open it
        assert (run / "report" / "wall.rrd").stat().st_size > 1_000_000
        assert f"rerun {run / 'report' / 'wall.rrd'}" in result.stdout
    assert "uavm-sitl demo: first contact at 0.31" in result.stdout
    assert _processes_mentioning(str(run)) == []  # the vehicle and the recorder it started are gone


def _processes_mentioning(text: str) -> list[str]:
    """Command lines of live processes that contain ``text`` (Linux /proc)."""
    found = []
    for cmdline in Path("/proc").glob("[0-9]*/cmdline"):
        try:
            args = cmdline.read_bytes().replace(b"\0", b" ").decode(errors="replace")
        except OSError:  # the process ended while we looked
            continue
        if text in args:
            found.append(args)
    return found
