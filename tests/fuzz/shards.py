"""The fuzz campaign split over Ray: ``python -m tests.fuzz.mavlink_fuzz --frames N --seed S --shards K``.

Shard k sends its share of the frames (:func:`uavm_sitl.orchestration.fleet.shards.split`) with seed
``S + k`` to a vehicle of its own on free ports (:func:`~tests.fuzz.mavlink_fuzz.run_campaign`);
:func:`merge_reports` sums what they sent and received and keeps the worst gaps, every shard's
problems prefixed with its seed. A failing shard is printed with the command that runs it alone.
Ray's workers import this module: run from the repository's root (a local cluster's workers
start in the driver's folder) or put the repository on the cluster's ``PYTHONPATH``.
"""

from __future__ import annotations

import sys
import time
from collections.abc import Sequence
from pathlib import Path

from tests.fuzz.mavlink_fuzz import Report, run_campaign
from uavm_sitl.orchestration.fleet.shards import Outcome, Shard, plan, render_outcomes, run_shards


def fuzz_plan(frames: int, shards: int, seed: int) -> list[Shard]:
    """The shards of a campaign of ``frames`` from ``seed``."""
    return plan(frames, shards, seed, integral=True,
                rerun=lambda s, n: f"python -m tests.fuzz.mavlink_fuzz --frames {n:.0f} --seed {s}")  # fmt: skip


def fuzz_shard(shard: Shard) -> tuple[bool, Report]:
    """One shard's campaign (runs in a Ray task): passed when it has no failure, and its report."""
    report = run_campaign(int(shard.size), shard.seed)
    return not report.failures(), report


def merge_reports(reports: Sequence[Report], seed: int) -> Report:
    """The shards' reports as one: counts summed, the longest gaps, every problem prefixed by its shard's seed."""
    out = Report(seed)
    for r in reports:
        out.frames_sent += r.frames_sent
        out.sent_by_kind.update(r.sent_by_kind)
        out.replies_by_type.update(r.replies_by_type)
        out.acks_by_result.update(r.acks_by_result)
        out.statustexts.update(r.statustexts)
        out.max_heartbeat_gap_ms = max(out.max_heartbeat_gap_ms, r.max_heartbeat_gap_ms)
        out.max_attitude_gap_ms = max(out.max_attitude_gap_ms, r.max_attitude_gap_ms)
        out.sim_ms += r.sim_ms
        out.states_checked += r.states_checked
        out.params_checked += r.params_checked
        out.mode_changes += r.mode_changes
        out.handler_errors += [f"seed {r.seed}: {e}" for e in r.handler_errors]
        out.stderr_warnings = sorted(set(out.stderr_warnings) | set(r.stderr_warnings))
        out.problems += [f"seed {r.seed}: {p}" for p in r.problems]
    return out


def run_sharded(frames: int, seed: int, shards: int, address: str | None, temp_dir: Path | None) -> tuple[Report, list[Outcome]]:
    """The campaign over ``shards`` Ray tasks: the merged report (wall time: the whole run's) and each shard's outcome."""
    planned = fuzz_plan(frames, shards, seed)
    started = time.monotonic()
    outcomes = run_shards(fuzz_shard, planned, address=address, temp_dir=temp_dir,
                          on_done=lambda o: print(render_outcomes([o], "frames").splitlines()[0], file=sys.stderr,
                                                  flush=True))  # fmt: skip
    merged = merge_reports([o.value for o in outcomes if isinstance(o.value, Report)], seed)
    merged.problems += [f"seed {o.shard.seed}: the shard did not finish: {o.error}" for o in outcomes if o.error]
    merged.wall_s = time.monotonic() - started
    return merged, outcomes
