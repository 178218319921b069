"""Sharding a seeded run over Ray, without Ray: the plan, the merge, the report of a failing shard, the usage errors.

The run itself (two shards of the fuzz campaign on a local cluster) is tests/fuzz/test_fuzz_shards.py.
"""

from __future__ import annotations

import signal
import subprocess
import sys
from collections import Counter
from pathlib import Path

import pytest

from tests.fuzz.mavlink_fuzz import Report
from tests.fuzz.shards import fuzz_plan, merge_reports
from uavm_sitl.contracts.errors import UavmError
from uavm_sitl.orchestration.cli import main
from uavm_sitl.orchestration.fleet.shards import (
    INSTALL_HINT,
    Outcome,
    _sigint_unblocked,
    import_ray,
    render_outcomes,
    split,
)
from uavm_sitl.orchestration.fleet.soak_shards import merged, soak_plan
from uavm_sitl.orchestration.soak import SoakOptions


def test_frames_split_in_whole_shares_each_with_its_seed_and_command() -> None:
    assert split(1001, 2, integral=True) == [501.0, 500.0]
    shards = fuzz_plan(100_000, 3, seed=1)
    assert [(s.index, s.seed, s.size) for s in shards] == [(0, 1, 33334.0), (1, 2, 33333.0), (2, 3, 33333.0)]
    assert shards[2].rerun == "python -m tests.fuzz.mavlink_fuzz --frames 33333 --seed 3"


def test_a_soak_splits_its_simulated_time_and_each_shard_must_be_a_soak() -> None:
    shards = soak_plan(SoakOptions(sim_s=3600, seed=10, env="wall", window_s=60), 4)
    assert [(s.seed, s.size) for s in shards] == [(10, 900.0), (11, 900.0), (12, 900.0), (13, 900.0)]
    assert shards[1].rerun == "uavm-sitl soak --sim-s 900 --seed 11 --env wall --window-s 60"
    with pytest.raises(UavmError, match="--sim-s / --shards = 20 s"):
        soak_plan(SoakOptions(sim_s=40, window_s=10), 2)
    with pytest.raises(UavmError, match="--shards must be"):
        soak_plan(SoakOptions(sim_s=3600), 0)


def test_the_merged_fuzz_report_sums_the_shards_and_names_each_problem_by_seed() -> None:
    a, b = Report(5, frames_sent=10, max_attitude_gap_ms=20), Report(6, frames_sent=7, max_attitude_gap_ms=40)
    a.sent_by_kind, b.sent_by_kind = Counter(random=3), Counter(random=4)
    b.problems.append("vehicle exited with -9")
    out = merge_reports([a, b], seed=5)
    assert (out.frames_sent, out.sent_by_kind["random"], out.max_attitude_gap_ms) == (17, 7, 40)
    assert out.failures()[0] == "seed 6: vehicle exited with -9"


def test_a_failing_shard_is_reported_with_its_seed_and_how_to_rerun_it() -> None:
    shards = fuzz_plan(200, 2, seed=40)
    outcomes = [Outcome(shards[0], True, 3.0), Outcome(shards[1], False, 4.0, error="RuntimeError: boom")]
    text = render_outcomes(outcomes, "frames")
    assert "shard 0 (seed 40, 100 frames): PASS in 3.0 s" in text
    assert ("shard 1 (seed 41, 100 frames): FAIL in 4.0 s (RuntimeError: boom); re-run it alone: "
            "python -m tests.fuzz.mavlink_fuzz --frames 100 --seed 41") in text  # fmt: skip
    assert text.endswith("failing shards' seeds: 41")
    soak = merged([Outcome(s, s.index == 0, 1.0, {"sim_s": 30.0}) for s in shards], wall_s=2.0)
    assert (soak["passed"], soak["sim_s"], soak["failing_seeds"]) == (False, 60.0, [41])


def test_without_ray_one_line_says_how_to_install_it(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setitem(sys.modules, "ray", None)  # import ray raises ImportError
    with pytest.raises(UavmError) as raised:
        import_ray()
    assert str(raised.value).endswith(INSTALL_HINT) and "\n" not in str(raised.value)


@pytest.mark.parametrize(("args", "message"), [
    (["--address", "127.0.0.1:6379"], "go with --shards"),
    (["--shards", "2", "--sim-s", "40", "--window-s", "10"], "--sim-s / --shards"),
    (["--shards", "2", "--temp-dir", "/tmp/" + "x" * 60], "at most"),
    (["--shards", "2", "--address", "a:1", "--temp-dir", "/tmp/r"], "--temp-dir is for the local cluster"),
])  # fmt: skip
def test_bad_shard_options_are_one_line_and_exit_2(args: list[str], message: str, capsys: pytest.CaptureFixture[str],
                                                   tmp_path: Path) -> None:  # fmt: skip
    assert main(["soak", "--out", str(tmp_path / "never"), *args]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and message in err, err
    assert not (tmp_path / "never").exists()


def _child_blocks_sigint() -> bool:
    status = subprocess.run(["grep", "SigBlk", "/proc/self/status"], capture_output=True, text=True, check=True).stdout
    return bool(int(status.split()[1], 16) & (1 << (signal.SIGINT - 1)))


def test_a_shard_starts_its_processes_with_sigint_deliverable() -> None:
    """Ray's workers block SIGINT; the soak's recorder, started from one, must still stop on it."""
    previous = signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGINT})  # as in a Ray worker
    try:
        assert _child_blocks_sigint()
        with _sigint_unblocked():
            assert not _child_blocks_sigint()
        assert signal.SIGINT in signal.pthread_sigmask(signal.SIG_BLOCK, [])  # the worker's mask is restored
    finally:
        signal.pthread_sigmask(signal.SIG_SETMASK, previous)
