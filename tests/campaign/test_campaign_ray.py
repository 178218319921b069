"""``uavm-sitl campaign`` on Ray, for real: determinism across workers and nodes, a lost node, SIGINT and --resume.

One two-node cluster on this machine for the module (``ray start --head`` and a second node,
one CPU each, no dashboard, free ports, a private temp folder; every process of both
sessions killed at the end). The campaigns are tiny (0.5-2 s of simulation a case). The
tests run in file order: the last one kills the second node.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest

from uavm_sitl.orchestration.campaign.metrics_columns import METRIC_COLUMNS, WALL_CLOCK_METRICS

from .ray_cluster import RayCluster, read_until

pytest.importorskip("ray")
pytest.importorskip("pyarrow")

RUN_TIMEOUT_S = 300.0
ROOT = Path(__file__).resolve().parents[2]

# 8 cases: ideal sensing and the sensed chain (its noise seeded by SIM_SEED); EE_KD_R = 1000 on ideal sensing
# diverges at t = 0.013 s (on the sensed chain the actuator limits hold it)
DETERMINISM = """\
version: 1
name: determinism
scenarios: [wall]
duration_s: 0.5
seeds: [3, 4]
grid:
  SIM_SENSED: [0, 1]
  EE_KD_R: [10, 1000]
"""
SEEDS = """\
version: 1
name: seeds
scenarios: [wall]
duration_s: {duration}
params: {{SIM_SENSED: 1}}
seeds: {n}
"""


def _env() -> dict[str, str]:
    env = {k: v for k, v in os.environ.items() if k != "RAY_ADDRESS"}
    env["PYTHONPATH"] = os.pathsep.join(filter(None, [str(ROOT), env.get("PYTHONPATH")]))
    env["RAY_USAGE_STATS_ENABLED"] = "0"
    return env


@pytest.fixture(scope="module")
def cluster() -> Iterator[RayCluster]:
    running = RayCluster.start(_env())
    try:
        yield running
    finally:
        running.stop()


def _command(file: Path, out: Path, *options: str) -> list[str]:
    return [sys.executable, "-m", "uavm_sitl.orchestration.cli", "campaign", str(file), "--out", str(out), "--no-progress", *options]


def _campaign(file: Path, out: Path, *options: str) -> subprocess.CompletedProcess[str]:
    done = subprocess.run(_command(file, out, *options), env=_env(), capture_output=True, text=True, timeout=RUN_TIMEOUT_S, check=False)
    assert done.returncode == 0, done.stderr[-3000:]
    return done


def _rows(out: Path) -> dict[str, dict[str, Any]]:
    import pyarrow.parquet as pq

    rows = pq.read_table(out / "results.parquet").to_pylist()
    by_case = {r["case_id"]: r for r in rows}
    assert len(by_case) == len(rows), "a case has two rows"
    return by_case


def _finished(text: str) -> int:
    return sum(line.startswith("  [") for line in text.splitlines())


def _read_until_cases(process: subprocess.Popen[bytes], n: int) -> str:
    """The campaign's stderr until it has reported ``n`` finished cases."""
    assert process.stderr is not None
    text = read_until(process, process.stderr.fileno(), lambda seen: _finished(seen) >= n, RUN_TIMEOUT_S)
    assert _finished(text) >= n, text[-3000:]
    return text


def _reap(process: subprocess.Popen[bytes]) -> None:
    if process.poll() is None:
        process.kill()
        process.wait()


def _flight(row: dict[str, Any]) -> dict[str, Any]:
    """What a case's flight gave: its status, error and every metric but the wall-clock ones."""
    return {k: row[k] for k in ("status", "error", *METRIC_COLUMNS) if k not in WALL_CLOCK_METRICS}


def test_one_worker_two_workers_and_two_nodes_give_the_same_metrics(tmp_path: Path, cluster: RayCluster) -> None:
    file = tmp_path / "determinism.yaml"
    file.write_text(DETERMINISM)
    one = _rows(_campaign(file, tmp_path / "one", "--workers", "1") and tmp_path / "one")
    two = _rows(_campaign(file, tmp_path / "two", "--workers", "2") and tmp_path / "two")
    nodes = _rows(_campaign(file, tmp_path / "nodes", "--address", cluster.address) and tmp_path / "nodes")
    assert len(one) == 8
    assert sorted(r["status"] for r in one.values()) == ["diverged"] * 2 + ["ok"] * 6
    assert {r["error"] for r in one.values() if r["status"] == "diverged"} == {"non-finite state at t = 0.013 s; the run diverged"}
    for case_id, row in one.items():
        assert _flight(two[case_id]) == _flight(row), case_id  # exact: floats compared bit for bit
        assert _flight(nodes[case_id]) == _flight(row), case_id
    assert len({r["worker"].split("/")[0] for r in nodes.values()}) == 2  # both nodes flew cases
    assert len({r["worker"] for r in two.values()}) == 2


def test_sigint_keeps_what_finished_and_resume_runs_only_the_rest(tmp_path: Path, cluster: RayCluster) -> None:
    file = tmp_path / "seeds.yaml"
    file.write_text(SEEDS.format(duration=1.0, n=8))
    out = tmp_path / "out"
    process = subprocess.Popen(_command(file, out, "--address", cluster.address), env=_env(), stderr=subprocess.PIPE)
    try:
        seen = _read_until_cases(process, 2)
        process.send_signal(signal.SIGINT)
        rest = seen + process.communicate(timeout=RUN_TIMEOUT_S)[1].decode()
    finally:
        _reap(process)
    assert process.returncode == 130, rest
    assert "--resume" in rest
    first = _rows(out)
    assert 2 <= len(first) < 8
    resumed = _campaign(file, out, "--address", cluster.address, "--resume")
    assert f"{len(first)} done before, skipped" in resumed.stderr
    assert _finished(resumed.stderr) == 8 - len(first)
    after = _rows(out)
    assert len(after) == 8
    assert all(after[k] == row for k, row in first.items())  # the finished rows kept as they were


def test_a_lost_node_has_its_cases_run_again_elsewhere(tmp_path: Path, cluster: RayCluster) -> None:
    file = tmp_path / "long.yaml"
    file.write_text(SEEDS.format(duration=2.0, n=6))
    out = tmp_path / "out"
    process = subprocess.Popen(_command(file, out, "--address", cluster.address), env=_env(), stderr=subprocess.PIPE)
    try:
        seen = _read_until_cases(process, 1)  # the first case done: both nodes busy with the next ones
        cluster.kill_node(1)
        rest = seen + process.communicate(timeout=RUN_TIMEOUT_S)[1].decode()
    finally:
        _reap(process)
    assert process.returncode == 0, rest
    rows = _rows(out)
    assert len(rows) == 6  # every case once
    assert {r["status"] for r in rows.values()} == {"ok"}, [r["error"] for r in rows.values()]
