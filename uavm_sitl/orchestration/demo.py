"""``uavm-sitl demo``: the paper's wall task flown end to end, vehicle process to report.

1. starts ``firmware-sim --env wall --zenoh-delivery block`` (hover start, faster than real
   time; lossless Zenoh, so the recording has every step) on free ports, with ideal sensing
   (``SIM_SENSED=0``: the paper's assumption, so the figures are the paper's) unless
   ``sensed`` (the vehicle's own default, the sensed chain: see docs/sensors.md);
2. starts ``uavm-gcs record`` on the vehicle's GCS link and its Zenoh streams;
3. flies ``gcs/missions/wall.yaml`` with ``uavm-gcs mission run`` on the API link
   (the UAV holds its hover point, the end-effector set-point steps 0.3 m into the
   wall at global x = 0.4 m and is held, as the paper's Task 1);
4. stops the recorder (SIGINT: it closes both files) and the vehicle;
5. ``uavm-sitl report`` writes the paper-style figures and ``metrics.json``.

Everything goes to a new folder ``runs/demo-<date>-<time>/`` under the current
directory, whose path is printed at the end. Every process started is stopped,
also on Ctrl-C or when a step fails (the step's output is then printed).
"""

from __future__ import annotations

import signal
import sys
from collections.abc import Sequence
from contextlib import ExitStack
from datetime import datetime
from importlib import resources
from pathlib import Path

from uavm_sitl.contracts.errors import UavmError
from uavm_sitl.orchestration.processes import (
    RECORDER_STOP_S,
    gcs_command,
    log_tail,
    run_logged,
    start_recorder,
    stop_process,
    wait_receiving,
)
from uavm_sitl.orchestration.testing import running_vehicle

#: The mission the demo flies (shipped with the ground client's package).
MISSION = Path(str(resources.files("gcs") / "missions" / "wall.yaml"))
STEP_TIMEOUT_S = 600.0  # wall seconds any step may take


def new_run_dir(base: Path) -> Path:
    """``base/runs/demo-YYYYmmdd-HHMMSS`` (a suffix if it exists), created."""
    stamp = datetime.now().strftime("%Y%m%d-%H%M%S")
    for n in range(100):
        path = base / "runs" / (f"demo-{stamp}" if n == 0 else f"demo-{stamp}-{n}")
        try:
            path.mkdir(parents=True)
            return path
        except FileExistsError:
            continue
    raise UavmError(f"cannot create a run folder under {base / 'runs'}")


def _run_step(name: str, cmd: Sequence[str], log: Path) -> None:
    """Run one step to completion; UavmError with its output's tail when it fails."""
    code = run_logged(cmd, log, STEP_TIMEOUT_S)
    if code != 0:
        raise UavmError(f"demo: {name} failed (exit {code}): {log_tail(log, 5)}")


def run_demo(base: Path, speed: str = "max", sensed: bool = False) -> Path:
    """Fly the demo; returns the run folder."""
    run = new_run_dir(base)
    recording = run / "flight.mcap"
    with ExitStack() as stack:
        vehicle = stack.enter_context(running_vehicle(env="wall", speed=speed, log_dir=run / "vehicle",
                                                          zenoh_delivery="block",  # the recording: every step
                                                          params={"SIM_SENSED": int(sensed)}))
        print(f"uavm-sitl demo: vehicle up ({vehicle.ready_line.removeprefix('firmware-sim ready: ')})", flush=True)
        recorder_log = run / "record.log"
        recorder = start_recorder(vehicle, recording, recorder_log)
        stack.callback(stop_process, recorder, signal.SIGINT, RECORDER_STOP_S)
        wait_receiving(recorder, recorder_log, "demo")  # so the report sees the set-point step act
        print(f"uavm-sitl demo: recording to {recording}; flying {MISSION.name}", flush=True)
        _run_step("mission run", gcs_command("mission", "run", str(MISSION), "--connect", vehicle.api_url), run / "mission.log")
        code = stop_process(recorder, signal.SIGINT, RECORDER_STOP_S)
        if code != 0:
            raise UavmError(f"demo: the recorder exited {code}: {log_tail(recorder_log)}")
    print("uavm-sitl demo: writing the report", flush=True)
    report = [sys.executable, "-m", "uavm_sitl.orchestration.cli", "report", str(recording), "--out", str(run / "report"), "--scenario", "wall"]
    _run_step("report", report, run / "report.log")
    return run
