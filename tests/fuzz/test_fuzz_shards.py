"""The fuzz campaign in two shards on a local Ray cluster (dashboard off, its own temporary folder, shut down after).

Each shard is a tiny campaign (:data:`FRAMES` / 2 frames) on its own vehicle; the merged report
counts both, and the shards' lines name their seeds. The plan, the merge and the report of a
failing shard are checked without Ray in tests/unit/test_shards.py. A long test (``make test-long``):
a Ray start costs most of a minute on the 2-core machine, and the campaign tests already run Ray in ``make test``.
"""

from __future__ import annotations

import shutil
import tempfile
from pathlib import Path

import pytest

from tests.fuzz.mavlink_fuzz import main

pytestmark = pytest.mark.long

FRAMES, SEED = 300, 20261218


def test_two_shards_each_fuzz_their_own_vehicle_and_the_reports_merge(capsys: pytest.CaptureFixture[str]) -> None:
    temp_dir = Path(tempfile.mkdtemp(prefix="ray-", dir="/tmp"))  # short: Ray's Unix sockets live below it
    try:
        code = main(["--frames", str(FRAMES), "--seed", str(SEED), "--shards", "2", "--temp-dir", str(temp_dir)])
        out = capsys.readouterr().out
        assert code == 0, out
        assert f"seed {SEED}: {FRAMES} frames" in out
        assert f"shard 0 (seed {SEED}, {FRAMES // 2} frames): PASS" in out
        assert f"shard 1 (seed {SEED + 1}, {FRAMES // 2} frames): PASS" in out
        assert "failures: none" in out
    finally:
        shutil.rmtree(temp_dir, ignore_errors=True)
