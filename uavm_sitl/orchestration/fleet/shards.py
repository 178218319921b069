"""A seeded run split over Ray tasks: shard k takes seed ``seed + k`` and its share of the work.

A campaign that is a sum of independent seeded runs (the fuzz campaign's frames, the
soak's simulated seconds) is cut into K shards: shard k runs seed ``seed + k`` on its
share (:func:`split`, the first shards one unit more when it does not divide), each in
its own Ray task, on its own vehicle (started on free ports by the task). The shards'
results come back as :class:`Outcome` (passed or not, the task's value, its wall time,
or the exception that ended it) and each failing one is reported with the command that
re-runs it alone (:attr:`Shard.rerun`).

Ray is imported only here, and only when a command is given ``--shards``
(:func:`import_ray`: without it, one line ``pip install 'uavm-sitl[campaign]'``, exit 2).
Without ``--address`` a local cluster is started for the run (dashboard off, a small
object store, ``--temp-dir`` as its temporary folder) and shut down after it; with
``--address`` the tasks go to that cluster, whose nodes need the same code installed.
Ctrl-C (or SIGTERM) cancels the tasks still running, which stop their vehicles, before
the cluster is shut down.

Interface: :func:`plan` (pure) -> :func:`run_shards` -> :func:`render_outcomes` (pure).
"""

from __future__ import annotations

import signal
import time
from collections.abc import Callable, Iterator, Sequence
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from uavm_sitl.contracts.errors import UavmError

INSTALL_HINT = "pip install 'uavm-sitl[campaign]'"
#: Characters a local cluster's --temp-dir may have: Ray's Unix sockets live below it (AF_UNIX paths are <= 107).
MAX_TEMP_DIR_CHARS = 48
#: Bytes of object store of a local cluster: shards return small reports.
OBJECT_STORE_BYTES = 100 * 2**20
#: Wall seconds cancelled tasks get to stop their vehicles before the cluster is shut down.
CANCEL_WAIT_S = 30.0
MAX_SHARDS = 256


@dataclass(frozen=True)
class Shard:
    """One task of a sharded run: its seed, its share and how to run it alone."""

    index: int
    seed: int
    size: float  # frames, simulated seconds, ...: the shard's share of the run
    rerun: str  # the command line that runs this shard alone


@dataclass
class Outcome:
    """What a shard's task came back with."""

    shard: Shard
    passed: bool
    wall_s: float
    value: Any = None  # the task's result (its report)
    error: str = ""  # the exception that ended the task, one line


def split(total: float, shards: int, integral: bool) -> list[float]:
    """``total`` in ``shards`` shares; integral: whole units, the first shares one more when it does not divide."""
    if integral:
        whole, rest = divmod(int(total), shards)
        return [float(whole + (1 if k < rest else 0)) for k in range(shards)]
    return [total / shards] * shards


def plan(total: float, shards: int, seed: int, *, integral: bool, rerun: Callable[[int, float], str]) -> list[Shard]:
    """The shards of a run of ``total`` from ``seed``; ``rerun(seed, size)`` is the command of one alone."""
    if not 1 <= shards <= MAX_SHARDS:
        raise UavmError(f"--shards must be 1..{MAX_SHARDS}, got {shards}")
    if seed + shards - 1 >= 2**63:
        raise UavmError(f"--seed {seed} + {shards} shards leaves the seeds' range 0..2**63-1")
    sizes = split(total, shards, integral)
    return [Shard(k, seed + k, size, rerun(seed + k, size)) for k, size in enumerate(sizes)]


def check_cluster_options(address: str | None, temp_dir: Path | None) -> None:
    """UavmError for options a cluster cannot take (before Ray is imported)."""
    if address is not None and temp_dir is not None:
        raise UavmError("--temp-dir is for the local cluster; a cluster at --address has its own")
    if temp_dir is not None and len(str(temp_dir.resolve())) > MAX_TEMP_DIR_CHARS:
        raise UavmError(f"--temp-dir {temp_dir}: Ray's sockets need a path of at most {MAX_TEMP_DIR_CHARS} characters "
                        f"(e.g. /tmp/ray-run)")  # fmt: skip


def import_ray() -> Any:
    """The ``ray`` module; UavmError with the install line when it is missing."""
    try:
        import ray
    except ImportError:
        raise UavmError(f"--shards needs Ray: {INSTALL_HINT}") from None
    return ray


@contextmanager
def cluster(address: str | None, temp_dir: Path | None) -> Iterator[Any]:
    """Ray connected to ``address``, or a local cluster of this machine's CPUs; shut down on exit."""
    check_cluster_options(address, temp_dir)
    ray = import_ray()
    settings: dict[str, Any] = {"log_to_driver": False}
    if address is None:
        settings |= {"include_dashboard": False, "object_store_memory": OBJECT_STORE_BYTES}
        if temp_dir is not None:
            temp_dir.mkdir(parents=True, exist_ok=True)
            settings["_temp_dir"] = str(temp_dir.resolve())
    else:
        settings["address"] = address
    try:
        ray.init(**settings)
    except Exception as exc:  # a bad address, a cluster that does not answer
        raise UavmError(f"cannot start Ray{f' at {address}' if address else ''}: {_one_line(exc)}") from None
    try:
        yield ray
    finally:
        ray.shutdown()


def _timed(task: Callable[[Shard], tuple[bool, Any]], shard: Shard) -> tuple[bool, Any, float]:
    """Runs in the Ray task: the task's (passed, value) and its wall time."""
    started = time.monotonic()
    with _sigint_unblocked():
        passed, value = task(shard)
    return passed, value, time.monotonic() - started


@contextmanager
def _sigint_unblocked() -> Iterator[None]:
    """SIGINT deliverable while the task runs.

    Ray's workers block SIGINT, and a blocked signal stays blocked in every process they start:
    the soak's recorder (``uavm-gcs record``, stopped with SIGINT) would never hear it.
    """
    previous = signal.pthread_sigmask(signal.SIG_UNBLOCK, {signal.SIGINT})
    try:
        yield
    finally:
        signal.pthread_sigmask(signal.SIG_SETMASK, previous)


def run_shards(task: Callable[[Shard], tuple[bool, Any]], shards: Sequence[Shard], *, address: str | None = None,
               temp_dir: Path | None = None, on_done: Callable[[Outcome], None] | None = None) -> list[Outcome]:  # fmt: skip
    """Run ``task(shard)`` for every shard as a Ray task (one CPU each); the outcomes in shard order.

    ``task`` is a module-level function (the workers import it) returning (passed, value).
    ``on_done`` hears of each outcome as it arrives.
    """
    outcomes: dict[int, Outcome] = {}
    with cluster(address, temp_dir) as ray:
        remote = ray.remote(num_cpus=1, max_retries=0)(_timed)
        started = time.monotonic()
        pending = {remote.remote(task, shard): shard for shard in shards}
        try:
            while pending:
                done, _ = ray.wait(list(pending), num_returns=1)
                for ref in done:
                    shard = pending.pop(ref)
                    outcomes[shard.index] = _outcome(ray, ref, shard, time.monotonic() - started)
                    if on_done is not None:
                        on_done(outcomes[shard.index])
        except KeyboardInterrupt:
            for ref in pending:  # not forced: KeyboardInterrupt in the task, which stops its vehicle
                ray.cancel(ref)
            ray.wait(list(pending), num_returns=len(pending), timeout=CANCEL_WAIT_S)
            raise
    return [outcomes[s.index] for s in shards]


def _outcome(ray: Any, ref: Any, shard: Shard, elapsed_s: float) -> Outcome:
    try:
        passed, value, wall_s = ray.get(ref)
    except Exception as exc:  # the task raised, or its worker died
        return Outcome(shard, False, elapsed_s, error=_one_line(exc))
    return Outcome(shard, bool(passed), wall_s, value)


def _one_line(exc: BaseException) -> str:
    """The last non-empty line of an exception's text (a RayTaskError carries the task's whole traceback)."""
    cause = getattr(exc, "cause", None)
    if isinstance(cause, BaseException):
        exc = cause
    lines = [x.strip() for x in str(exc).splitlines() if x.strip()]
    return f"{type(exc).__name__}: {lines[-1] if lines else ''}".rstrip(": ")


def render_outcome(outcome: Outcome, unit: str) -> str:
    """One line: the shard, its seed and share, its verdict and wall time; how to re-run it if it failed."""
    s = outcome.shard
    head = f"shard {s.index} (seed {s.seed}, {s.size:g} {unit}): {'PASS' if outcome.passed else 'FAIL'} in {outcome.wall_s:.1f} s"
    if outcome.passed:
        return head
    why = f" ({outcome.error})" if outcome.error else ""
    return f"{head}{why}; re-run it alone: {s.rerun}"


def render_outcomes(outcomes: Sequence[Outcome], unit: str) -> str:
    """Every shard's line, then the failing shards' seeds."""
    lines = [render_outcome(o, unit) for o in outcomes]
    failed = [o.shard.seed for o in outcomes if not o.passed]
    if failed:
        lines.append(f"failing shards' seeds: {', '.join(map(str, failed))}")
    return "\n".join(lines)
