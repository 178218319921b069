"""The cases on Ray: a local cluster on this machine's cores, or the cluster at ``--address`` / ``RAY_ADDRESS``.

Each case is one Ray task (one CPU) running :func:`~uavm_sitl.orchestration.campaign.execute.run_case`.
At most ``window`` tasks are in flight (``--workers``, default every CPU of the cluster); as
each finishes (``ray.wait``) its row goes to ``on_rows`` at once and the next case is
submitted. A task whose worker process dies, or whose node is lost, is run again elsewhere
by Ray (``max_retries``); only its one result comes back, so every case is one row. A case
whose retries are spent is a "failed" row saying so. Ctrl-C (or SIGTERM) cancels what is in
flight and shuts Ray down; the rows already handed over are kept.

A local cluster (no address) is private to the campaign: ``address="local"`` (never another
cluster on this machine), ``num_cpus`` = ``--workers`` (default the machine's cores), no
dashboard, its own temporary folder, removed afterwards; its workers run at the driver's
priority (Ray's default niceness 15 lets any other job on the machine starve the cases).

Interface: :func:`import_ray` (UavmError naming the extra when Ray is missing),
:func:`run_on_ray` ``(cases, code_version, address, workers, on_rows, on_start) -> ClusterInfo``.
"""

from __future__ import annotations

import logging
import os
import shutil
import tempfile
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from uavm_sitl.contracts.errors import UavmError
from uavm_sitl.orchestration.campaign.cases import Case

#: How many times Ray runs a task again whose worker or node died.
MAX_RETRIES = 4
#: A local cluster's object store: the rows are small (the default takes 30 % of the memory).
OBJECT_STORE_BYTES = 100 * 1024 * 1024
_WAIT_S = 0.5  # how long ray.wait blocks before the progress bar is refreshed


@dataclass(frozen=True)
class ClusterInfo:
    """Where the campaign ran: the address (None: a local cluster), the CPUs and nodes at the start, the window."""

    address: str | None
    cpus: int
    nodes: int
    window: int


def import_ray() -> Any:
    """The ``ray`` module; UavmError with the install line when it is missing."""
    try:
        import ray
    except ImportError:
        raise UavmError("the campaign command needs Ray and pyarrow: pip install 'uavm-sitl[campaign]'") from None
    return ray


def run_on_ray(
    cases: list[Case],
    code_version: str,
    address: str | None,
    workers: int | None,
    on_rows: Callable[[list[tuple[Case, dict[str, Any]]]], None],
    on_start: Callable[[ClusterInfo], None] | None = None,
) -> ClusterInfo:
    """Run ``cases`` on Ray, handing each finished batch of (case, row) to ``on_rows``; see the module docstring."""
    ray = import_ray()
    from uavm_sitl.orchestration.campaign.execute import run_case

    address = address or os.environ.get("RAY_ADDRESS") or None
    temp_dir = None if address else tempfile.mkdtemp(prefix="uavm-ray-")
    os.environ.setdefault("RAY_USAGE_STATS_ENABLED", "0")
    try:
        _init(ray, address, workers, temp_dir)
        try:
            resources = ray.cluster_resources()
            cpus = int(resources.get("CPU", 1))
            nodes = sum(1 for n in ray.nodes() if n.get("Alive"))
            info = ClusterInfo(address, cpus, nodes, max(1, workers or cpus))
            if on_start is not None:
                on_start(info)
            task = ray.remote(num_cpus=1, max_retries=MAX_RETRIES, retry_exceptions=False)(run_case)
            _drain(ray, task, cases, code_version, info.window, on_rows)
            return info
        finally:
            ray.shutdown()
    finally:
        if temp_dir is not None:
            shutil.rmtree(temp_dir, ignore_errors=True)


def _init(ray: Any, address: str | None, workers: int | None, temp_dir: str | None) -> None:
    options: dict[str, Any] = {"include_dashboard": False, "log_to_driver": False, "logging_level": logging.WARNING}
    try:
        if address:
            ray.init(address=address, **options)
        else:
            os.environ.setdefault("RAY_worker_niceness", "0")  # Ray's default 15 starves the cases on a busy machine
            ray.init(address="local", num_cpus=workers or os.cpu_count() or 1, object_store_memory=OBJECT_STORE_BYTES,
                     _temp_dir=temp_dir, **options)  # fmt: skip
    except (ConnectionError, ValueError, RuntimeError) as exc:
        where = f"the Ray cluster at {address}" if address else "a local Ray cluster"
        raise UavmError(f"cannot start or reach {where}: {' '.join(str(exc).split())[:300]}") from None


def _drain(ray: Any, task: Any, cases: list[Case], code_version: str, window: int,
           on_rows: Callable[[list[tuple[Case, dict[str, Any]]]], None]) -> None:  # fmt: skip
    waiting = list(reversed(cases))
    in_flight: dict[Any, Case] = {}
    try:
        while waiting or in_flight:
            while waiting and len(in_flight) < window:
                case = waiting.pop()
                in_flight[task.remote(case, code_version)] = case
            ready, _ = ray.wait(list(in_flight), num_returns=len(in_flight), timeout=_WAIT_S, fetch_local=True)
            if not ready:
                on_rows([])  # a heartbeat: the progress bar's rate and ETA move on
                continue
            on_rows([(in_flight.pop(ref), _result(ray, ref)) for ref in ready])
    except BaseException:
        for ref in in_flight:
            try:
                ray.cancel(ref, force=True)
            except Exception:  # Ctrl-C on a terminal may have stopped the local cluster's processes too
                pass
        raise


def _result(ray: Any, ref: Any) -> dict[str, Any]:
    try:
        row: dict[str, Any] = ray.get(ref)
        return row
    except ray.exceptions.RayError as exc:  # the retries spent (the node lost again and again), or a task error
        text = " ".join(str(exc).split())
        return {"status": "failed", "error": f"{type(exc).__name__}: {text[:400]}", "worker": None, "case_wall_s": None}
