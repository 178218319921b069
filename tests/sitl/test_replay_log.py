"""``firmware-sim --replay DIR`` ends where the log does, and is the logged system under any ``--instance``.

One live flight is logged (``--log``, ``--duration 3`` at ``--speed max``, a test client on
the GCS link sending a climb and a parameter change, both addressed to the vehicle's
system id). Each replay is a real ``firmware-sim`` process at ``--speed max`` with
``--zenoh-mode off`` whose exit is awaited (a replay that did not stop by itself would
run into the timeout: before, a 4 s log ran 75 s until stopped). Shown:

- without ``--duration`` the replay stops after the log's last step, by itself, and its
  ``state.bin`` is the live one byte for byte; with a longer ``--duration`` it runs on;
- under another ``--instance`` the replay is still the logged system (``run.json``
  records ``system_id``), so the logged inputs act and the state is the live one;
- a log written before ``run.json`` recorded the system id replays as before (as
  ``--instance`` + 1) with a one-line warning naming the system its inputs address.
"""

from __future__ import annotations

import json
import math
import shutil
import subprocess
import sys
from collections.abc import Iterator
from pathlib import Path

import pytest
from pymavlink import mavutil

from firmware_sim.io.flight_log import STATE_EVERY_STEPS, read_run, read_state
from uavm_sitl.transport import ports

from .conftest import start_sim, stop_sim

M = mavutil.mavlink
LIVE_S = 3.0
REPLAY_TIMEOUT_S = 180.0  # wall: a safety net on a loaded machine; the replays take seconds


class Live:
    def __init__(self, log: Path, instance: int) -> None:
        self.log, self.instance = log, instance
        self.state = (log / "state.bin").read_bytes()
        self.inputs = (log / "inputs.jsonl").read_text().splitlines()


@pytest.fixture(scope="module")
def live(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Live]:
    log = tmp_path_factory.mktemp("live") / "log"
    sim = start_sim("--log", str(log), "--duration", str(LIVE_S), speed="max")
    try:
        sim.collect(0.3)
        sim.mav.mav.command_long_send(sim.sysid, 1, M.MAV_CMD_DO_REPOSITION, 0, -1, 0, 0, math.nan, math.nan, math.nan, 594.0)
        sim.mav.mav.param_set_send(sim.sysid, 1, b"EE_KD_T", 12.0, M.MAV_PARAM_TYPE_REAL32)
        assert sim.proc.wait(timeout=120) == 0
    finally:
        stop_sim(sim)
    result = Live(log, sim.instance)
    assert len(result.inputs) >= 2 and read_run(log)["system_id"] == sim.sysid
    yield result


def _replay(log: Path, out: Path, instance: int, *extra: str) -> subprocess.CompletedProcess[str]:
    port = ports.free_layout().gcs_port  # where its telemetry goes: nobody listens
    cmd = [sys.executable, "-m", "firmware_sim.io.node", "--replay", str(log), "--log", str(out), "--speed", "max",
           "--zenoh-mode", "off", "--instance", str(instance), "--gcs-port", str(port), "--api-port", str(port), *extra]
    done = subprocess.run(cmd, capture_output=True, text=True, timeout=REPLAY_TIMEOUT_S)
    assert done.returncode == 0, done.stderr[-2000:]
    return done


def _other_instance(live: Live) -> int:
    while (instance := ports.free_layout().instance) == live.instance:
        pass
    return instance


def _stopped_at_s(stderr: str) -> float:
    line = next(line for line in stderr.splitlines() if "stopped at t = " in line)
    return float(line.split("stopped at t = ")[1].split()[0])


def test_a_replay_stops_after_the_logs_last_step(live: Live, tmp_path: Path) -> None:
    done = _replay(live.log, tmp_path / "replay", live.instance)
    assert (tmp_path / "replay" / "state.bin").read_bytes() == live.state
    assert (tmp_path / "replay" / "inputs.jsonl").read_text().splitlines() == live.inputs
    header, states = read_state(live.log)
    last_step = (len(states) - 1) * STATE_EVERY_STEPS
    assert _stopped_at_s(done.stderr) == pytest.approx((last_step + 1) * header["dt"], abs=1e-9)
    assert "warning" not in done.stderr and "records no system id" not in done.stderr


def test_a_longer_duration_replays_on_past_the_log(live: Live, tmp_path: Path) -> None:
    done = _replay(live.log, tmp_path / "replay", live.instance, "--duration", str(LIVE_S + 1.0))
    replayed = (tmp_path / "replay" / "state.bin").read_bytes()
    assert len(replayed) > len(live.state) and replayed.startswith(live.state)
    assert _stopped_at_s(done.stderr) == pytest.approx(LIVE_S + 1.0, abs=1e-9)


def test_a_replay_under_another_instance_is_the_logged_system(live: Live, tmp_path: Path) -> None:
    other = _other_instance(live)
    done = _replay(live.log, tmp_path / "replay", other)
    assert f"sysid {live.instance + 1} " in done.stdout  # the logged system, on --instance's ports
    assert f"listen udp:0.0.0.0:{18570 + other} " in done.stdout
    assert (tmp_path / "replay" / "state.bin").read_bytes() == live.state  # the logged climb acted
    assert read_run(tmp_path / "replay")["system_id"] == live.instance + 1


def _old_log(live: Live, tmp_path: Path) -> Path:
    """The live log as a vehicle before this change wrote it: run.json without system_id."""
    old = tmp_path / "old"
    shutil.copytree(live.log, old)
    run = json.loads((old / "run.json").read_text())
    del run["system_id"]
    (old / "run.json").write_text(json.dumps(run, indent=2, sort_keys=True) + "\n")
    return old


def test_an_old_log_replays_as_before_with_a_warning(live: Live, tmp_path: Path) -> None:
    old = _old_log(live, tmp_path)
    same = _replay(old, tmp_path / "same", live.instance)
    assert (tmp_path / "same" / "state.bin").read_bytes() == live.state
    warnings = [line for line in same.stderr.splitlines() if "records no system id" in line]
    assert len(warnings) == 1 and warnings[0].endswith("the system its inputs address"), same.stderr

    other = _other_instance(live)
    moved = _replay(old, tmp_path / "moved", other)
    warnings = [line for line in moved.stderr.splitlines() if "records no system id" in line]
    assert len(warnings) == 1, moved.stderr
    assert warnings[0].endswith(f"its inputs address system {live.instance + 1}: replay with --instance {live.instance} "
                                "to reproduce them")  # fmt: skip
    assert (tmp_path / "moved" / "state.bin").read_bytes() != live.state  # as before: the climb addressed another system
