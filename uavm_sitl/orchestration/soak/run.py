"""One soak run (I/O): start the vehicle, the meters and the recorder, fly the mission loops, stop, check.

Interface: :func:`run_soak` (:class:`~uavm_sitl.orchestration.soak.config.SoakOptions` ->
:class:`~uavm_sitl.orchestration.soak.report.SoakReport`): validates the options, creates the output
folder (``OUT/missions``, ``record.log``, ``flight.mcap``/``.tlog``, ``rss.csv``, ``vehicle.stderr.log``)
and flies until ``--sim-s`` of simulation time have been measured and the last loop is done.
"""

from __future__ import annotations

import math
import random
import signal
import subprocess
import sys
import time
from collections.abc import Mapping
from contextlib import ExitStack
from pathlib import Path
from typing import Any

from uavm_sitl.contracts.errors import UavmError
from uavm_sitl.orchestration.processes import kill_process, own_pid, start_recorder, stop_process, wait_receiving
from uavm_sitl.orchestration.soak.checks import check_exceptions, check_mavlink, check_memory, check_zenoh
from uavm_sitl.orchestration.soak.config import REQUESTED_HZ, STALL_WALL_S, SoakOptions, default_out
from uavm_sitl.orchestration.soak.meters import MavlinkMeter, ZenohMeter, read_cpu_s, read_rss_kib, zenoh_settle
from uavm_sitl.orchestration.soak.missions import MissionLoops
from uavm_sitl.orchestration.soak.report import SoakReport


class _Soak:
    """One soak run: starts everything, loops missions until the simulation time is reached, stops and checks."""

    def __init__(self, options: SoakOptions, out: Path) -> None:
        self.o = options
        self.out = out
        self.report = SoakReport(options={"sim_s": options.sim_s, "seed": options.seed, "env": options.env,
                                          "window_s": options.window_s, "requested_hz": REQUESTED_HZ})  # fmt: skip
        self.report.out = str(out)
        self.rss: dict[str, list[tuple[float, float]]] = {"vehicle": [], "recorder": [], "soak": []}
        self.cpu: dict[str, tuple[float, float]] = {}  # name -> (simulation time, CPU s) at the latest sample
        self.missions = MissionLoops(out, random.Random(options.seed))

    def run(self) -> SoakReport:
        from uavm_sitl.contracts.params import ParamSet
        from uavm_sitl.orchestration.testing import running_vehicle

        dt_s = float(ParamSet()["SIM_DT"])
        wall0 = time.monotonic()
        with ExitStack() as stack:
            vehicle = stack.enter_context(running_vehicle(env=self.o.env, speed="max", start="hover",
                                                          zenoh_delivery="block"))  # it checks every sample
            zenoh = ZenohMeter(vehicle.zenoh_endpoint, vehicle.system_id, dt_s)
            stack.callback(zenoh.close)
            meter = MavlinkMeter(vehicle.gcs_url, vehicle.system_id, self.o.window_s)
            stack.callback(meter.close)
            self._wait_heartbeat(meter)
            requested = meter.request_rates(REQUESTED_HZ)
            recorder_log = self.out / "record.log"
            recorder = self._start_recorder(vehicle, recorder_log)
            stack.callback(kill_process, recorder)
            stack.callback(self.missions.kill)  # a loop still flying when something fails or Ctrl-C
            self._wait_recorder(meter, recorder, recorder_log)
            # measure from the next whole second: every request has taken effect by then
            meter.measuring_from_s = math.floor(meter.clock_s) + 1.0
            end_s = meter.measuring_from_s + self.o.sim_s
            flight_wall0 = time.monotonic()
            alive = self._fly(meter, vehicle, recorder, end_s)
            self.report.flight_wall_s = time.monotonic() - flight_wall0
            sim_end = meter.clock_s
            recorder_code = stop_process(recorder, signal.SIGINT)
            vehicle_alive_at_end = vehicle.process.poll() is None
            vehicle_code = vehicle.stop()
            zenoh_settle(zenoh)
            self.report.wall_s = time.monotonic() - wall0
            self.report.sim_s = sim_end - meter.measuring_from_s
            self._check(meter, zenoh, requested, vehicle.stderr(), recorder_log, alive,
                        {"vehicle": (vehicle_alive_at_end, vehicle_code), "recorder": (alive["recorder"], recorder_code)})
        return self.report

    # --- start-up ---------------------------------------------------------------------------
    def _wait_heartbeat(self, meter: MavlinkMeter) -> None:
        deadline = time.monotonic() + STALL_WALL_S
        while time.monotonic() < deadline:
            msg = meter.recv()
            if msg is not None and msg.get_type() == "HEARTBEAT":
                return
        raise UavmError("soak: no heartbeat from the vehicle on its GCS link")

    def _start_recorder(self, vehicle: Any, log: Path) -> subprocess.Popen[bytes]:
        return start_recorder(vehicle, self.out / "flight.mcap", log, "--force", "--json",
                              connect=f"udpin://127.0.0.1:{vehicle.api_port}")  # fmt: skip

    def _wait_recorder(self, meter: MavlinkMeter, recorder: subprocess.Popen[bytes], log: Path) -> None:
        """Until the recorder says it receives the Zenoh streams (the simulation runs on meanwhile)."""
        wait_receiving(recorder, log, "soak", 60.0, wait=lambda: meter.recv(0.1))  # the link read: its buffer never fills

    # --- the flight -----------------------------------------------------------------------
    def _fly(self, meter: MavlinkMeter, vehicle: Any, recorder: subprocess.Popen[bytes], end_s: float) -> dict[str, bool]:
        """Mission loops until ``end_s`` (simulation time) and the last loop are done; RSS sampled meanwhile."""
        alive = {"vehicle": True, "recorder": True}
        next_rss = meter.clock_s
        start_s, wall0 = meter.clock_s, time.monotonic()
        next_progress = start_s + self.o.sim_s / 10
        pids = {"vehicle": vehicle.process.pid, "recorder": recorder.pid, "soak": own_pid()}
        while True:
            meter.recv()
            now = meter.clock_s
            if now >= next_rss:
                for name, pid in pids.items():
                    kib, cpu = read_rss_kib(pid), read_cpu_s(pid)
                    if kib is not None:
                        self.rss[name].append((now, kib))
                    if cpu is not None:
                        self.cpu[name] = (now, cpu)
                next_rss = now + self.o.rss_interval_s
            if now >= next_progress:
                done = now - start_s
                print(f"uavm-sitl soak: {done:.0f}/{self.o.sim_s:g} s simulated, real-time factor "
                      f"{done / max(time.monotonic() - wall0, 1e-9):.2f}, {len(self.missions.loops)} mission loops",
                      file=sys.stderr, flush=True)  # fmt: skip
                next_progress += self.o.sim_s / 10
            if vehicle.process.poll() is not None:
                alive["vehicle"] = False
                self.report.problems.append(f"the vehicle exited early (code {vehicle.process.returncode})")
                break
            if recorder.poll() is not None:
                alive["recorder"] = False
                self.report.problems.append(f"the recorder exited early (code {recorder.returncode})")
                break
            if time.monotonic() - meter.last_wall > STALL_WALL_S:
                self.report.problems.append(f"no MAVLink from the vehicle for {STALL_WALL_S:g} s of wall time at {now:.3f} s")
                alive["vehicle"] = False
                break
            self.missions.tend(vehicle, now, end_s)
            if now >= end_s and self.missions.current is None:
                break
        if self.missions.current is not None:  # the flight was cut short: the loop's outcome is that failure
            kill_process(self.missions.current.process)
            self.missions.finish(self.missions.current, meter.clock_s)
        return alive

    # --- checks ---------------------------------------------------------------------------------
    def _check(self, meter: MavlinkMeter, zenoh: ZenohMeter, requested: Mapping[int, float], vehicle_err: str,
               recorder_log: Path, alive: Mapping[str, bool], exits: Mapping[str, tuple[bool, int]]) -> None:  # fmt: skip
        r = self.report
        check_exceptions(r, self.out, self.missions.loops, self.missions.outputs, vehicle_err, recorder_log, alive,
                         exits)  # fmt: skip
        check_zenoh(r, zenoh)
        check_mavlink(r, meter, requested, self.o.window_s, self.out)
        check_memory(r, self.out, self.rss)
        r.mavlink["statustexts_sample"] = meter.statustexts[-20:]
        r.processes["cpu_s"] = {name: round(cpu, 2) for name, (_, cpu) in self.cpu.items()}
        (self.out / "vehicle.stderr.log").write_text(vehicle_err)


def run_soak(options: SoakOptions) -> SoakReport:
    """Validate, create the output folder, fly the soak and return its report."""
    options.validate()
    out = options.out if options.out is not None else default_out(Path.cwd())
    try:
        (out / "missions").mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise UavmError(f"cannot create output folder {out}: {exc.strerror}") from None
    return _Soak(options, out).run()
