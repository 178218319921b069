"""``uavm-sitl soak --shards K``: the soak's simulated time split over K Ray tasks, one vehicle each.

Shard k flies ``--sim-s / K`` seconds with seed ``--seed + k`` (its own mission loops), on
its own vehicle on free ports, into ``OUT/shard-k``; each shard must be a valid soak on its
own (at least :data:`~uavm_sitl.orchestration.soak.MIN_SIM_S`, ``--window-s`` at most half
of it). The merged verdict passes when every shard does; a failing shard is printed with the
``uavm-sitl soak`` command that flies it alone. ``--json FILE`` gets :func:`merged` (every
shard's own report under ``results``).

Interface: :func:`soak_plan` (pure) -> :func:`run_sharded_soak` (the exit code: 0 all passed, 1 not).
"""

from __future__ import annotations

import dataclasses
import functools
import json
import sys
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from uavm_sitl.contracts.errors import UavmError
from uavm_sitl.orchestration.fleet.shards import (
    Outcome,
    Shard,
    check_cluster_options,
    plan,
    render_outcomes,
    run_shards,
)
from uavm_sitl.orchestration.soak.config import SoakOptions, default_out


def soak_plan(options: SoakOptions, shards: int) -> list[Shard]:
    """The shards of ``options`` (each a valid soak of ``sim_s / shards``); UavmError naming the shard limit."""

    def rerun(seed: int, sim_s: float) -> str:
        return f"uavm-sitl soak --sim-s {sim_s:g} --seed {seed} --env {options.env} --window-s {options.window_s:g}"

    planned = plan(options.sim_s, shards, options.seed, integral=False, rerun=rerun)
    try:
        for shard in planned:
            dataclasses.replace(options, sim_s=shard.size, seed=shard.seed).validate()
    except UavmError as exc:
        raise UavmError(f"each of the {shards} shards flies --sim-s / --shards = {planned[0].size:g} s: {exc}") from None
    return planned


def soak_shard(settings: dict[str, Any], shard: Shard) -> tuple[bool, dict[str, Any]]:
    """One shard's soak (runs in a Ray task): its verdict and report."""
    from uavm_sitl.orchestration.soak.run import run_soak

    out = Path(settings["out"]) / f"shard-{shard.index}"
    options = SoakOptions(sim_s=shard.size, seed=shard.seed, env=settings["env"], out=out, window_s=settings["window_s"])
    report = run_soak(options)
    return report.passed, report.to_dict()


def merged(outcomes: Sequence[Outcome], wall_s: float) -> dict[str, Any]:
    """The shards' reports in one: passed when all did, simulated time summed, the failing seeds."""
    sim_s = sum(float(o.value.get("sim_s", 0.0)) for o in outcomes if isinstance(o.value, dict))
    return {"passed": all(o.passed for o in outcomes), "shards": len(outcomes), "sim_s": round(sim_s, 3),
            "wall_s": round(wall_s, 2), "real_time_factor": round(sim_s / wall_s, 2) if wall_s > 0 else 0.0,
            "failing_seeds": [o.shard.seed for o in outcomes if not o.passed],
            "results": [{"index": o.shard.index, "seed": o.shard.seed, "sim_s_asked": o.shard.size, "passed": o.passed,
                         "wall_s": round(o.wall_s, 2), "error": o.error, "rerun": o.shard.rerun, "report": o.value}
                        for o in outcomes]}  # fmt: skip


def run_sharded_soak(options: SoakOptions, shards: int, address: str | None, temp_dir: Path | None,
                     json_path: Path | None) -> int:  # fmt: skip
    """Plan, run the shards on Ray, print each shard's line and the merged verdict; 0 when every shard passed."""
    from uavm_sitl.orchestration.soak.report import check_json_path

    planned = soak_plan(options, shards)
    check_cluster_options(address, temp_dir)
    if json_path is not None:
        check_json_path(json_path)
    out = options.out if options.out is not None else default_out(Path.cwd())
    settings = {"out": str(out.resolve()), "env": options.env, "window_s": options.window_s}
    print(f"uavm-sitl soak: {shards} shards of {planned[0].size:g} s, seeds {planned[0].seed}..{planned[-1].seed}, "
          f"into {out}", file=sys.stderr, flush=True)  # fmt: skip
    started = time.monotonic()
    outcomes = run_shards(functools.partial(soak_shard, settings), planned, address=address, temp_dir=temp_dir,
                          on_done=lambda o: print(f"uavm-sitl soak: {_line(o)}", file=sys.stderr, flush=True))  # fmt: skip
    result = merged(outcomes, time.monotonic() - started)
    print(render_outcomes(outcomes, "s"))
    print(f"uavm-sitl soak: {'PASS' if result['passed'] else 'FAIL'} ({shards} shards, {result['sim_s']:.1f} s simulated "
          f"in {result['wall_s']:.1f} s of wall time, real-time factor {result['real_time_factor']:.2f})")  # fmt: skip
    if json_path is not None:
        try:
            json_path.parent.mkdir(parents=True, exist_ok=True)
            json_path.write_text(json.dumps(result, indent=2) + "\n")
        except OSError as exc:
            raise UavmError(f"cannot write {json_path}: {exc.strerror}") from None
    return 0 if result["passed"] else 1


def _line(outcome: Outcome) -> str:
    return render_outcomes([outcome], "s").splitlines()[0]
