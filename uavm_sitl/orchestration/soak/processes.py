"""The soak's child processes: the ground client's command line, stopping and killing a process, this process's pid.

Interface: :func:`gcs_command`, :func:`stop_process` (a signal, then a kill after 60 s; the exit code),
:func:`kill_process` and :func:`own_pid`.
"""

from __future__ import annotations

import subprocess
import sys


def gcs_command(*args: str) -> list[str]:
    return [sys.executable, "-m", "gcs.cli", *args]


def stop_process(process: subprocess.Popen[bytes], sig: int) -> int:
    if process.poll() is None:
        process.send_signal(sig)
        try:
            process.wait(timeout=60)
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
