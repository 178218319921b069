"""A SITL case: ``firmware-sim`` on its own free ports, flown through the case's mission by ``uavm-gcs``, then the report.

As ``uavm-sitl demo`` does, in a temporary folder of the worker (removed afterwards):

1. ``firmware-sim --env ENV --speed SPEED --zenoh-delivery block`` with the case's parameters
   (fixed at start: ``--set``) on free ports (:func:`~uavm_sitl.orchestration.testing.running_vehicle`);
2. ``uavm-gcs record`` on its GCS link and Zenoh streams;
3. ``uavm-gcs mission run MISSION`` on its API link;
4. the recorder stopped (SIGTERM, which it handles as Ctrl-C), the vehicle stopped;
5. :func:`~uavm_sitl.orchestration.recording_report.make.make_report` for the case's scenario
   and duration: the same metrics as an in-process case.

A step that fails raises UavmError with the tail of its output: the case is a "failed" row.
A Ray worker runs its task with SIGINT blocked, which a child process inherits: the
processes are started with it unblocked, so they stop as they do from a terminal.

Interface: :func:`fly_sitl` ``(case) -> metrics``.
"""

from __future__ import annotations

import signal
import tempfile
from collections.abc import Iterator
from contextlib import ExitStack, contextmanager
from pathlib import Path
from typing import Any

from uavm_sitl.contracts.errors import UavmError
from uavm_sitl.orchestration.campaign.cases import Case
from uavm_sitl.orchestration.processes import (
    RECORDER_STOP_S,
    gcs_command,
    log_tail,
    run_logged,
    start_recorder,
    stop_process,
    wait_receiving,
)

STEP_TIMEOUT_S = 900.0  # wall seconds a mission may take
RECORDER_START_S = 30.0  # wall seconds until the recorder receives the Zenoh streams


def fly_sitl(case: Case) -> dict[str, Any]:
    """Fly the SITL ``case``; its metrics (the keys of metrics.json)."""
    from uavm_sitl.orchestration.recording_report.make import make_report
    from uavm_sitl.orchestration.scenarios import get_scenario
    from uavm_sitl.orchestration.testing import running_vehicle

    scenario = get_scenario(case.flight.scenario)
    params = dict(case.params)
    with _signals_unblocked(), tempfile.TemporaryDirectory(prefix="uavm-sitl-case-") as folder:
        run = Path(folder)
        recording = run / "flight.mcap"
        with ExitStack() as stack:
            vehicle = stack.enter_context(running_vehicle(env=scenario.environment, speed=case.flight.speed, params=params,
                                                          log_dir=run / "vehicle", zenoh_delivery="block"))  # fmt: skip
            log = run / "record.log"
            recorder = start_recorder(vehicle, recording, log)
            stack.callback(stop_process, recorder, signal.SIGTERM, RECORDER_STOP_S)
            wait_receiving(recorder, log, "SITL case", RECORDER_START_S)
            mission_log = run / "mission.log"
            code = run_logged(gcs_command("mission", "run", str(case.flight.mission), "--connect", vehicle.api_url),
                              mission_log, STEP_TIMEOUT_S)  # fmt: skip
            if code != 0:
                raise UavmError(f"uavm-gcs mission run exited {code}: {log_tail(mission_log)}")
            if stop_process(recorder, signal.SIGTERM, RECORDER_STOP_S) != 0:
                raise UavmError(f"uavm-gcs record exited {recorder.returncode}: {log_tail(log)}")
        overrides = {name: str(value) for name, value in params.items()}
        metrics, _, _ = make_report(recording, run / "report", scenario.name, None, overrides, case.duration_s)
    metrics["parameters_changed"] = {k: v for k, v in params.items() if v != _default(k)}
    metrics["stopped_early"] = None
    return metrics


@contextmanager
def _signals_unblocked() -> Iterator[None]:
    """SIGINT and SIGTERM unblocked in this thread (and so in the processes it starts) meanwhile."""
    before = signal.pthread_sigmask(signal.SIG_UNBLOCK, {signal.SIGINT, signal.SIGTERM})
    try:
        yield
    finally:
        signal.pthread_sigmask(signal.SIG_SETMASK, before)


def _default(name: str) -> float:
    from uavm_sitl.contracts.params import PARAMETERS

    return PARAMETERS[name].default
