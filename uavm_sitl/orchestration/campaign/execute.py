"""One case flown where it runs (a Ray worker, or this process): its row of the table, never an exception.

The row: ``case_id``, ``status`` ("ok"; "diverged": the simulation left its valid domain,
:class:`~uavm_sitl.contracts.errors.SimulationError`, with the metrics of what was recorded;
"failed": the case raised, with the error; "interrupted": Ctrl-C, not a result), ``error``,
``case_wall_s``, ``worker`` (node and process), ``code_version`` of the worker, and the metric
columns (:mod:`.metrics_columns`). The case's metrics depend on the case only: the vehicle is
built from its parameters, its noise seeded by its ``SIM_SEED``.

Interface: :func:`run_case` ``(case, code_version) -> dict``; :func:`worker_name`.
"""

from __future__ import annotations

import os
import socket
import sys
import time
from typing import Any

from uavm_sitl.orchestration.campaign.cases import Case, code_version
from uavm_sitl.orchestration.campaign.metrics_columns import flatten

_ERROR_CHARS = 500


def worker_name() -> str:
    """``NODE/PID``: the Ray node's id (8 hex digits) when running in a Ray worker, else the host name."""
    node = socket.gethostname()
    ray = sys.modules.get("ray")
    if ray is not None and ray.is_initialized():
        node = ray.get_runtime_context().get_node_id()[:8]
    return f"{node}/{os.getpid()}"


def run_case(case: Case, driver_code_version: str) -> dict[str, Any]:
    """Fly ``case``; its row (see the module docstring)."""
    started = time.perf_counter()
    row: dict[str, Any] = {"case_id": case.case_id, "worker": worker_name(), "code_version": code_version()}
    if row["code_version"] != driver_code_version:
        return row | {"status": "failed", "case_wall_s": 0.0,
                      "error": f"this worker runs code version {row['code_version']}, the campaign {driver_code_version}: install the same uavm-sitl on every node"}  # fmt: skip
    try:
        status, error, metrics = _fly(case)
    except KeyboardInterrupt:
        status, error, metrics = "interrupted", None, {}
    except Exception as exc:  # a case that raises is a row with its error, never the end of the campaign
        status, error, metrics = "failed", _one_line(f"{type(exc).__name__}: {exc}"), {}
    return row | {"status": status, "error": error, "case_wall_s": time.perf_counter() - started} | flatten(metrics)


def _fly(case: Case) -> tuple[str, str | None, dict[str, Any]]:
    if case.flight.kind == "sitl":
        from uavm_sitl.orchestration.campaign.sitl import fly_sitl

        return "ok", None, fly_sitl(case)
    from uavm_sitl.contracts.params import ParamSet
    from uavm_sitl.orchestration.report import compute_metrics
    from uavm_sitl.orchestration.scenarios import get_scenario
    from uavm_sitl.orchestration.simulate import run_scenario

    scenario = get_scenario(case.flight.scenario)
    params = ParamSet(dict(case.params))
    result = run_scenario(scenario, params, duration_s=case.duration_s)
    if result.stopped is not None and result.stopped.startswith("interrupted"):
        raise KeyboardInterrupt
    if result.series["t_s"].size == 0:
        return "diverged" if result.stopped else "failed", _one_line(result.stopped or "nothing recorded"), {}
    metrics = compute_metrics(scenario, result.series, result.wall_time_s)
    metrics["parameters_changed"] = params.changed()
    metrics["stopped_early"] = result.stopped
    if result.stopped is not None:
        return "diverged", _one_line(result.stopped), metrics
    return "ok", None, metrics


def _one_line(text: str) -> str:
    line = " ".join(text.split())
    return line if len(line) <= _ERROR_CHARS else line[: _ERROR_CHARS - 3] + "..."
