"""The campaign's scaling and Ray's overhead, measured: ``python -m uavm_sitl.orchestration.campaign.bench``.

    python -m uavm_sitl.orchestration.campaign.bench [--cases N] [--duration S] [--json]

Flies the same N cases of the wall scenario (S simulated seconds each, default 60; they
differ in SIM_SEED only, so they cost the same) three times: in this process one after
the other without Ray (the floor), then on a local Ray cluster with 1 worker and with 2.
Reports cases per minute of each (from the first submission to the last row, the cluster's
start apart), the 2-worker over 1-worker ratio, Ray's overhead per case (the 1-worker time
less the floor, over N: task submission, a worker process, its imports) and the cluster's
start time. A benchmark, not a test: the figures depend on the machine and its load.
"""

from __future__ import annotations

import argparse
import json
import time
from typing import Any

from uavm_sitl.orchestration.campaign.cases import Case, code_version
from uavm_sitl.orchestration.campaign.execute import run_case
from uavm_sitl.orchestration.campaign.runner import ClusterInfo, run_on_ray
from uavm_sitl.orchestration.campaign.spec import Flight


def bench_cases(n: int, duration_s: float) -> list[Case]:
    """``n`` wall cases of ``duration_s`` differing in SIM_SEED only."""
    return [Case(i, Flight("scenario", "wall"), duration_s, (("SIM_SEED", i), ("SIM_SENSED", 0))) for i in range(n)]


def _on_ray(cases: list[Case], workers: int) -> dict[str, float]:
    started = time.perf_counter()
    marks: dict[str, float] = {}

    def on_start(info: ClusterInfo) -> None:
        marks["up"] = time.perf_counter()

    def on_rows(batch: list[tuple[Case, dict[str, Any]]]) -> None:
        if batch:
            marks["last"] = time.perf_counter()
            assert all(row["status"] == "ok" for _, row in batch), batch

    run_on_ray(cases, code_version(), None, workers, on_rows, on_start)
    span = marks["last"] - marks["up"]
    return {"start_s": marks["up"] - started, "span_s": span, "cases_per_min": 60.0 * len(cases) / span}


def bench_campaign(n: int = 4, duration_s: float = 60.0) -> dict[str, Any]:
    """The figures of the module docstring, as a dict."""
    cases = bench_cases(n, duration_s)
    run_case(bench_cases(1, 0.1)[0], code_version())  # imports and compilation outside the floor
    started = time.perf_counter()
    walls = [run_case(case, code_version())["case_wall_s"] for case in cases]
    floor = time.perf_counter() - started
    one, two = _on_ray(cases, 1), _on_ray(cases, 2)
    return {
        "cases": n, "duration_s": duration_s,
        "floor_span_s": floor, "floor_cases_per_min": 60.0 * n / floor, "floor_case_wall_s": walls,
        "ray_1_worker": one, "ray_2_workers": two,
        "speedup_2_over_1": two["cases_per_min"] / one["cases_per_min"],
        "ray_overhead_per_case_s": (one["span_s"] - floor) / n,
    }  # fmt: skip


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m uavm_sitl.orchestration.campaign.bench", description=__doc__.split("\n\n")[0])
    parser.add_argument("--cases", type=int, default=4, help="cases per run (default 4)")
    parser.add_argument("--duration", type=float, default=60.0, help="simulated seconds per case (default 60)")
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args(argv)
    result = bench_campaign(args.cases, args.duration)
    if args.json:
        print(json.dumps(result, indent=2))
        return 0
    print(f"{args.cases} wall cases of {args.duration:g} s simulated each")
    print(f"in-process, no Ray : {result['floor_cases_per_min']:6.2f} cases/min")
    for key, label in (("ray_1_worker", "Ray, 1 worker      "), ("ray_2_workers", "Ray, 2 workers     ")):
        r = result[key]
        print(f"{label}: {r['cases_per_min']:6.2f} cases/min  (cluster start {r['start_s']:.1f} s)")
    print(f"2 workers / 1 worker: {result['speedup_2_over_1']:.2f}x")
    print(f"Ray's overhead per case: {result['ray_overhead_per_case_s']:+.2f} s")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
