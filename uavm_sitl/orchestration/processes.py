"""The child processes of a run (demo, campaign SITL case, soak): the ground client's command line, its recorder, stopping.

Interface
---------
- :func:`gcs_command` ``(*args) -> argv``: ``uavm-gcs ARGS`` with this interpreter.
- :func:`run_logged` ``(cmd, log, timeout_s) -> exit code``: one step run to completion, its output in ``log``.
- :func:`log_tail` ``(log) -> str``: the last lines of a log on one line, for an error message.
- :func:`start_recorder` ``(vehicle, out, log, *options, connect=None)``: ``uavm-gcs record`` on a
  running vehicle's GCS link (or ``connect``) and its Zenoh streams, writing ``out``.
- :func:`wait_receiving` ``(recorder, log, what, timeout_s=30, wait=...)``: until the recorder says it
  receives the Zenoh streams; UavmError ``"WHAT: the recorder ..."`` if it stops or does not in time.
- :func:`stop_process` ``(process, sig, timeout_s=60) -> exit code``: a signal, then a kill after the timeout
  (:data:`RECORDER_STOP_S` for a recorder that closes its files).
- :func:`kill_process`, :func:`own_pid`.
"""

from __future__ import annotations

import subprocess
import sys
import time
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

from uavm_sitl.contracts.errors import UavmError

RECEIVING = "zenoh: receiving"  # what uavm-gcs record prints once the vehicle's Zenoh streams arrive
RECORDER_STOP_S = 30.0  # wall seconds the recorder may take to close its files after a signal


def gcs_command(*args: str) -> list[str]:
    return [sys.executable, "-m", "gcs.cli", *args]


def run_logged(cmd: Sequence[str], log: Path, timeout_s: float) -> int:
    """Run ``cmd`` to completion, stdout and stderr to ``log``; its exit code."""
    with log.open("w") as out:
        return subprocess.run(cmd, stdout=out, stderr=subprocess.STDOUT, timeout=timeout_s, check=False).returncode


def log_tail(log: Path, lines: int = 4) -> str:
    """The last ``lines`` lines of ``log``, joined by `` | ``."""
    return " | ".join(log.read_text(errors="replace").strip().splitlines()[-lines:])


def start_recorder(vehicle: Any, out: Path, log: Path, *options: str, connect: str | None = None) -> subprocess.Popen[bytes]:
    """``uavm-gcs record`` on ``vehicle`` (a :class:`~uavm_sitl.orchestration.testing.RunningVehicle`) into ``out``."""
    cmd = gcs_command("record", "--connect", connect or vehicle.gcs_connect_url, "--zenoh", vehicle.zenoh_endpoint,
                      "--out", str(out), *options)  # fmt: skip
    with log.open("w") as handle:
        return subprocess.Popen(cmd, stdout=handle, stderr=subprocess.STDOUT)


def _pause() -> None:
    time.sleep(0.05)  # polling a log the recorder writes; the flight itself is timed in simulation time


def wait_receiving(recorder: subprocess.Popen[bytes], log: Path, what: str, timeout_s: float = 30.0,
                   wait: Callable[[], object] = _pause) -> None:  # fmt: skip
    """Until ``log`` says the recorder receives the Zenoh streams (so a report sees the whole flight), ``wait()`` between looks."""
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if RECEIVING in log.read_text(errors="replace"):
            return
        if recorder.poll() is not None:
            raise UavmError(f"{what}: the recorder stopped (exit {recorder.returncode}): {log_tail(log)}")
        wait()
    raise UavmError(f"{what}: the recorder did not start receiving the vehicle's Zenoh streams within {timeout_s:g} s")


def stop_process(process: subprocess.Popen[bytes], sig: int, timeout_s: float = 60.0) -> int:
    if process.poll() is None:
        process.send_signal(sig)
        try:
            process.wait(timeout=timeout_s)
        except subprocess.TimeoutExpired:
            process.kill()
            process.wait()
    return int(process.returncode)


def kill_process(process: subprocess.Popen[bytes]) -> None:
    if process.poll() is None:
        process.kill()
        process.wait()


def own_pid() -> int:
    import os

    return os.getpid()
