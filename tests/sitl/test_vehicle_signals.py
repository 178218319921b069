"""SIGTERM and SIGINT of ``firmware-sim --log DIR`` mid-flight flush everything it was asked to log.

The vehicle runs at 10x with its log; the test's pymavlink client on the GCS link
is the separate listener. Just before the signal the client has a command
answered (so its input was handled) and a refusal told by STATUSTEXT (so an event
was logged). After the exit (code 0) every file parses to its end:

- ``state.bin``: whole records only, the last one within one state stride
  (STATE_EVERY_STEPS) of the vehicle's own "stopped at t = ..." and not before the
  last telemetry the listener saw (the log lags the links by nothing);
- ``inputs.jsonl``: every line a logged input (read_inputs refuses a cut last line),
  the answered command among them;
- ``events.log``: every line ``<time> <text>`` with a newline, the refusal among them;
- ``params.yaml`` loads with ``--params``, ``run.json`` with ``--replay``.

FLUSH_EVERY_STEPS is 1 s of simulation time, so a vehicle that only flushed
periodically would lose up to 10 wall seconds' worth here and fail.
"""

from __future__ import annotations

import re
import signal
from pathlib import Path

import pytest
from pymavlink import mavutil

from firmware_sim.io.flight_log import STATE_EVERY_STEPS, read_inputs, read_run, read_state
from uavm_sitl.contracts.params import ParamSet
from uavm_sitl.contracts.protocol.dialect import load_dialect

from .conftest import Sim, start_sim, stop_sim

M = mavutil.mavlink
DT_MS = 1.0  # SIM_DT's default


def _drain(sim: Sim) -> None:
    """Everything the vehicle sent until the socket is quiet (it has exited): the listener's last telemetry."""
    while sim.recv(wall_timeout=0.3) is not None:
        pass


@pytest.mark.parametrize("signum", [signal.SIGTERM, signal.SIGINT], ids=["SIGTERM", "SIGINT"])
def test_a_signal_mid_flight_leaves_complete_logs(tmp_path: Path, signum: int) -> None:
    log = tmp_path / "log"
    sim = start_sim("--log", str(log))
    try:
        sim.collect(1.5)  # past the first periodic flush
        sim.mav.mav.heartbeat_send(M.MAV_TYPE_GCS, M.MAV_AUTOPILOT_INVALID, 0, 0, 0)
        # an accepted command (handled, so logged as an input) and a refused one (a STATUSTEXT, so an event)
        assert sim.command_long(M.MAV_CMD_DO_CHANGE_SPEED, 1, 0.75, -1).result == M.MAV_RESULT_ACCEPTED
        assert sim.command_long(M.MAV_CMD_DO_CHANGE_SPEED, 1, 80.0, -1).result == M.MAV_RESULT_DENIED
        sim.collect(0.05)
        refusal = next(t for t in sim.texts() if "UAV_VEL_MAX_XY" in t)  # told with the ACK
        sim.proc.send_signal(signum)
        assert sim.proc.wait(timeout=30) == 0, sim.stderr()[-2000:]
        _drain(sim)
        last_seen_ms = sim.sim_ms
        stderr = sim.stderr()
    finally:
        stop_sim(sim)
    stopped = re.search(r"stopped at t = ([0-9.]+) s", stderr)
    assert stopped is not None, stderr[-2000:]
    stopped_ms = float(stopped.group(1)) * 1000.0

    raw = (log / "state.bin").read_bytes()
    header, records = read_state(log)
    body = len(raw) - raw.index(b"\n") - 1
    assert body == len(records) * 8 * len(header["fields"])  # whole records only: nothing cut
    last_state_ms = records[-1][0] * 1000.0
    assert stopped_ms - STATE_EVERY_STEPS * DT_MS - 1e-6 <= last_state_ms <= stopped_ms
    assert last_state_ms >= last_seen_ms - STATE_EVERY_STEPS * DT_MS  # the log is not behind the links

    decoder = load_dialect().MAVLink(None)
    inputs = [decoder.decode(bytearray(e.frame)) for e in read_inputs(log)]  # strict: a cut line is an error
    speeds = [m.param2 for m in inputs if m.get_type() == "COMMAND_LONG" and m.command == M.MAV_CMD_DO_CHANGE_SPEED]
    assert speeds == [0.75, 80.0]  # both exact in float32
    assert any(m.get_type() == "HEARTBEAT" for m in inputs)

    events = (log / "events.log").read_text()
    assert events.endswith("\n")
    parsed = [line.split(" ", 1) for line in events.splitlines()]
    assert all(len(p) == 2 and float(p[0]) * 1000.0 <= stopped_ms for p in parsed)
    assert refusal in [text for _, text in parsed]

    ParamSet().load(log / "params.yaml")
    assert read_run(log)["start"] == "hover"
