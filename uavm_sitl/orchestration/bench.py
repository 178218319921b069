"""``uavm-sitl bench``: the full control step against its Pinocchio floor, in one run.

The floor is the bare Pinocchio work one step needs, called directly on the
same model and state: joint Jacobians (with forward kinematics), the
end-effector frame placement and Jacobian, the gravity vector, the centre of
mass, ABA with an external force, and integrate. The step is
:meth:`firmware_sim.core.vehicle.Vehicle.step` in the wall scenario (kinematics, UAV
controller, both PO/PC ports, compliance controller, port energies,
environment, dynamics). The sensed step is the same with ``SIM_SENSED = 1``: the
sensors, the estimator and the actuator model added. The three are timed alternately,
``repeats`` times each, and the medians are reported, so machine noise hits all alike.
"""

from __future__ import annotations

import statistics
import time
from collections.abc import Sequence
from typing import Any

import numpy as np
import pinocchio as pin

from firmware_sim.core.control.uav import UavSetpoint
from firmware_sim.core.model import load_model
from firmware_sim.core.vehicle import Vehicle, VehicleSetpoint
from uavm_sitl.contracts.params import ParamSet

WARMUP_STEPS = 300


def _time_steps(vehicle: Vehicle, setpoint: VehicleSetpoint, steps: int) -> float:
    step = vehicle.step
    started = time.perf_counter()
    for _ in range(steps):
        step(setpoint)
    return (time.perf_counter() - started) / steps


def _time_floor(vehicle: Vehicle, steps: int) -> float:
    model = vehicle.dynamics.model
    data = model.createData()
    frame = vehicle.uavm.ee_frame_id
    joint = model.frames[frame].parentJoint
    q, v = vehicle.q.copy(), vehicle.v.copy()
    tau = np.zeros(model.nv)
    fext = pin.StdVec_Force()
    for _ in range(model.njoints):
        fext.append(pin.Force.Zero())
    fext[joint] = pin.Force(np.array((1.0, 0.0, 0.0, 0.0, 0.0, 0.0)))
    dv = v * vehicle.dt
    started = time.perf_counter()
    for _ in range(steps):
        pin.computeJointJacobians(model, data, q)
        pin.updateFramePlacement(model, data, frame)
        pin.getFrameJacobian(model, data, frame, pin.LOCAL)
        pin.computeGeneralizedGravity(model, data, q)
        pin.centerOfMass(model, data, q, False)
        pin.aba(model, data, q, v, tau, fext)
        pin.integrate(model, q, dv)
    return (time.perf_counter() - started) / steps


def _time_recorded(vehicle: Vehicle, setpoint: VehicleSetpoint, steps: int) -> float:
    """Seconds per step as ``uavm-sitl scenario`` records: the step, then its row of the table (simulate.fill_row)."""
    from uavm_sitl.orchestration.simulate import columns, fill_row

    table = np.empty((steps, len(columns(vehicle.sensing))))
    step = vehicle.step
    started = time.perf_counter()
    for k in range(steps):
        fill_row(table[k], step(setpoint), setpoint, vehicle)
    return (time.perf_counter() - started) / steps


VEHICLE_WAIT_S = 60.0  # s (wall): how long a benched vehicle waits for its Zenoh subscriber
CHUNKS = 10  # each repeat alternates the four timings in this many slices, so a change of load hits all alike


def bench_core(steps: int = 3000, repeats: int = 5) -> dict[str, Any]:
    """Median µs per full step (ideal, recorded, sensed) and per floor, their ratios and the real-time factor.

    Every repeat times the four in :data:`CHUNKS` alternating slices of ``steps / CHUNKS``
    steps; a ratio is the median over the slices of the two timings taken side by side,
    which keeps it steady on a shared machine where the absolute figures move.
    """
    uavm = load_model()
    vehicle = Vehicle(uavm, ParamSet(), environment="wall")
    recorded = Vehicle(uavm, ParamSet(), environment="wall")
    sensed = Vehicle(uavm, ParamSet({"SIM_SENSED": 1}), environment="wall")
    setpoint = VehicleSetpoint(UavSetpoint(np.zeros(3)), np.array((0.6, 0.0, -0.75, 0.0, 0.0, 0.0)))
    for v in (vehicle, recorded, sensed):
        _time_steps(v, setpoint, WARMUP_STEPS)
    chunk = max(steps // CHUNKS, 10)
    times: dict[str, list[float]] = {"step": [], "recorded": [], "sensed": [], "floor": []}
    for _ in range(repeats * CHUNKS):
        times["step"].append(_time_steps(vehicle, setpoint, chunk))
        times["recorded"].append(_time_recorded(recorded, setpoint, chunk))
        times["sensed"].append(_time_steps(sensed, setpoint, chunk))
        times["floor"].append(_time_floor(vehicle, chunk))
    us = {name: statistics.median(values) * 1e6 for name, values in times.items()}

    def ratio(a: str, b: str) -> float:
        return round(statistics.median(x / y for x, y in zip(times[a], times[b], strict=True)), 3)

    dt = vehicle.dt
    return {
        "step_us": round(us["step"], 3),
        "sensed_step_us": round(us["sensed"], 3),
        "sensed_over_ideal": ratio("sensed", "step"),
        "floor_us": round(us["floor"], 3),
        "ratio": ratio("step", "floor"),
        "recorded_step_us": round(us["recorded"], 3),
        "recorded_over_step": ratio("recorded", "step"),
        "real_time_factor": round(dt / (us["step"] * 1e-6), 2),
        "control_rate_hz": 1.0 / dt,
        "steps": steps,
        "repeats": repeats,
    }


def bench_vehicle(sim_seconds: float = 20.0, runs: int = 3, overrides: Sequence[str] = ()) -> dict[str, Any]:
    """Real-time factor of ``firmware-sim --speed max`` with its telemetry going to listening sockets and Zenoh.

    Each run starts a fresh vehicle process for ``sim_seconds`` of simulation time, with
    its MAVLink links sending to two listening sockets and a Zenoh subscriber on all its
    keys (``--zenoh-wait`` holds its first step until the subscriber is there, so every
    record from seq 0 can be counted); the factor is the simulation time over the wall
    time of its loop, as the process reports on exit. The median of ``runs`` is returned
    with each run. Then two vehicles started together, each with its own ports and listeners:
    each one's factor over a lone one's, both without a subscriber (``two_vehicles_over_lone``),
    says what a second vehicle costs on this machine; ``two_subscribed_vehicles_over_lone`` is the
    same with a subscriber each (on two cores, two vehicles' Zenoh threads and this process's
    subscribers share the cores with the two loops). ``vehicle_zenoh_records_lost``: the records
    missing in the subscribers' sequence numbers, over every key and run.
    ``overrides`` (``KEY=VALUE``, ``uavm-sitl bench --vehicle-set``) go to every vehicle as ``--set``,
    e.g. ``SIM_SENSED=0`` for the ideal sensing (the vehicle's default is 1, the sensed chain).
    """
    lone_runs = [_vehicle_runs(sim_seconds, 1, overrides, subscribe=True)[0] for _ in range(runs)]
    factors = [factor for factor, _ in lone_runs]
    lone = statistics.median(factors)
    # the second vehicle's cost: lone and two at once compared as the vehicle runs when nobody subscribes
    bare = statistics.median(_vehicle_runs(sim_seconds, 1, overrides)[0][0] for _ in range(runs))
    pair = [factor for factor, _ in _vehicle_runs(sim_seconds, 2, overrides)]
    pair_subscribed = _vehicle_runs(sim_seconds, 2, overrides, subscribe=True)
    lost = sum(missing for _, missing in lone_runs + pair_subscribed)
    return {"vehicle_real_time_factor": round(lone, 2), "vehicle_runs": factors, "vehicle_sim_seconds": sim_seconds,
            "vehicle_unsubscribed_real_time_factor": round(bare, 2),
            "two_vehicles_real_time_factors": pair,
            "two_vehicles_over_lone": [round(f / bare, 3) for f in pair],
            "two_subscribed_vehicles_over_lone": [round(f / lone, 3) for f, _ in pair_subscribed],
            "vehicle_zenoh_records_lost": lost}  # fmt: skip


def _step_s(overrides: Sequence[str]) -> float:
    """SIM_DT (s) the vehicles run with: the registry's default or the override's."""
    chosen = [item.split("=", 1)[1] for item in overrides if item.split("=", 1)[0].strip() == "SIM_DT"]
    return float(chosen[-1]) if chosen else float(ParamSet()["SIM_DT"])


class _RecordCounter:
    """Counts a vehicle's Zenoh records per key and the records missing in their sequence numbers."""

    def __init__(self) -> None:
        self._next: dict[type, int] = {}
        self.missing = 0

    def __call__(self, sample: Any) -> None:
        kind = type(sample)
        expected = self._next.get(kind, 0)
        self.missing += max(0, sample.seq - expected)
        self._next[kind] = sample.seq + 1

    def lost(self, steps: int) -> int:
        """Missing records, the ones after the last received included (each key has one record per step)."""
        return self.missing + sum(max(0, steps - received) for received in self._next.values())


def _vehicle_runs(
    sim_seconds: float, count: int, overrides: Sequence[str] = (), subscribe: bool = False
) -> list[tuple[float, int]]:
    """Start ``count`` vehicles at once, each on its own free ports with two listening sockets; (factor, records lost) each.

    ``subscribe``: a Zenoh subscriber on each vehicle's keys (records lost: 0 without).
    """
    import re
    import socket
    import subprocess
    import sys
    import tempfile

    from uavm_sitl.transport.ports import free_layout
    from uavm_sitl.transport.zenoh_client import Subscription

    listeners, processes, subscriptions, layouts = [], [], [], []
    try:
        for _ in range(count):
            layout = free_layout()
            for port in (layout.gcs_port, layout.api_remote):  # the ground tools' sockets, so every send is received
                sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
                sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 1 << 22)
                sock.bind(("127.0.0.1", port))
                listeners.append(sock)
            cmd = [sys.executable, "-m", "firmware_sim.io.node", *layout.args(), "--speed", "max",
                   "--duration", str(sim_seconds), *(a for item in overrides for a in ("--set", item)),
                   *(("--zenoh-wait", str(VEHICLE_WAIT_S)) if subscribe else ())]  # fmt: skip
            err = tempfile.TemporaryFile(mode="w+")  # noqa: SIM115 (closed in the finally: one per vehicle)
            process = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=err, text=True)
            processes.append((process, err))
            layouts.append(layout)
        for (process, _), layout in zip(processes, layouts, strict=True) if subscribe else ():
            # every vehicle started before any subscribes: their first steps are held until the last moment
            assert process.stdout is not None
            process.stdout.readline()  # the readiness line: its Zenoh peer listens
            counter = _RecordCounter()
            subscriptions.append((Subscription(layout.zenoh_endpoint, layout.system_id, counter), counter))
        results = []
        for index, (process, err) in enumerate(processes):
            code = process.wait(timeout=600)
            err.seek(0)
            log = err.read()
            match = re.search(r"real-time factor ([0-9.]+)", log)
            if code != 0 or match is None:
                raise RuntimeError(f"firmware-sim failed (exit {code}): {log.strip()[-500:]}")
            lost = 0
            if subscribe:
                subscription, counter = subscriptions[index]
                subscription.close()  # after the vehicle's exit: it flushed every record
                lost = counter.lost(round(sim_seconds / _step_s(overrides)))
            results.append((float(match.group(1)), lost))
        return results
    finally:
        for subscription, _ in subscriptions:
            subscription.close()
        for process, err in processes:
            if process.poll() is None:
                process.kill()
                process.wait()
            err.close()
        for sock in listeners:
            sock.close()


def _vehicle_run(sim_seconds: float) -> float:
    """One lone vehicle's real-time factor (:func:`_vehicle_runs` with one vehicle)."""
    return _vehicle_runs(sim_seconds, 1)[0][0]


def bench_vehicle_view(sim_seconds: float = 20.0, runs: int = 3, rate_hz: float = 30.0) -> dict[str, Any]:
    """The vehicle's real-time factor with ``uavm-gcs view --web`` attached against without it, and the records it lost.

    Run pairs alternate: the vehicle alone (as :func:`bench_vehicle`: nobody subscribes to its Zenoh keys), then
    the vehicle with the live view on its GCS link and Zenoh (the view serving the web viewer, no browser open:
    what a headless machine runs; ``--zenoh-wait`` holds the vehicle's first step until the view subscribed, so
    the view can account for every record from seq 0). The factor of each is the vehicle's own (simulation time
    over the wall time of its loop); the ratio of the medians is the figure. ``view_records_lost`` adds the
    records missing in the view's sequence numbers over every key and run, ``view_state_records`` the state
    records it received against the steps the vehicle made, ``view_cpu_s`` the view process's CPU seconds
    per run (all its threads: Rerun's and Zenoh's too; start-up included).
    """
    alone: list[float] = []
    viewed: list[float] = []
    lost = 0
    received = expected = 0
    cpu: list[float] = []
    for _ in range(runs):
        alone.append(_vehicle_run(sim_seconds))
        factor, summary = _vehicle_run_viewed(sim_seconds, rate_hz)
        viewed.append(factor)
        cpu.append(float(summary["cpu_s"]))
        lost += int(summary["zenoh_lost"])
        received += int(summary["zenoh"]["state"]["received"])
        expected += round(sim_seconds / 0.001)  # SIM_DT's default: one record per step
    ratio = statistics.median(viewed) / statistics.median(alone)
    return {"view_vehicle_real_time_factor": round(statistics.median(viewed), 2), "view_runs": viewed,
            "view_alone_real_time_factor": round(statistics.median(alone), 2), "view_alone_runs": alone,
            "view_ratio": round(ratio, 3), "view_records_lost": lost, "view_state_records": received,
            "view_steps": expected, "view_cpu_s": cpu, "view_rate_hz": rate_hz,
            "view_sim_seconds": sim_seconds}  # fmt: skip


def _vehicle_run_viewed(sim_seconds: float, rate_hz: float) -> tuple[float, dict[str, Any]]:
    """One run of ``firmware-sim --speed max`` with ``uavm-gcs view --web 0 --rate HZ`` attached: (its factor, the view's summary)."""
    import json
    import re
    import signal
    import socket
    import subprocess
    import sys
    import tempfile

    from uavm_sitl.transport.ports import free_layout

    layout = free_layout()
    with socket.socket() as probe:  # a free TCP port for the vehicle's Zenoh peer
        probe.bind(("127.0.0.1", 0))
        zenoh = f"tcp/127.0.0.1:{probe.getsockname()[1]}"
    api = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)  # the API link's ground socket, as in _vehicle_run
    api.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 1 << 22)
    api.bind(("127.0.0.1", layout.api_remote))
    view_cmd = [sys.executable, "-m", "gcs.cli", "view", "--connect", f"udpin://127.0.0.1:{layout.gcs_port}",
                "--zenoh", zenoh, "--web", "0", "--json", "--timeout", "120", "--rate", str(rate_hz)]  # fmt: skip
    vehicle_cmd = [sys.executable, "-m", "firmware_sim.io.node", *layout.args(), "--speed", "max",
                   "--duration", str(sim_seconds), "--zenoh-listen", zenoh, "--zenoh-wait", "120"]  # fmt: skip
    with tempfile.TemporaryFile(mode="w+") as view_err, tempfile.TemporaryFile(mode="w+") as err:
        view = subprocess.Popen(view_cmd, stdout=subprocess.PIPE, stderr=view_err, text=True)
        try:
            _wait_for_line(view_err, "waiting for the vehicle", view)
            result = subprocess.run(vehicle_cmd, stdout=subprocess.DEVNULL, stderr=err, timeout=600, check=False)
            time.sleep(1.0)  # wall: the vehicle's last put crosses the loopback before the view is told to stop
            view.send_signal(signal.SIGINT)
            out, _ = view.communicate(timeout=60)
        finally:
            api.close()
            if view.poll() is None:
                view.kill()
                view.wait()
        err.seek(0)
        log = err.read()
        view_err.seek(0)
        view_log = view_err.read()
    match = re.search(r"real-time factor ([0-9.]+)", log)
    if result.returncode != 0 or match is None:
        raise RuntimeError(f"firmware-sim failed (exit {result.returncode}): {log.strip()[-500:]}")
    if view.returncode != 0 or not out.strip():
        raise RuntimeError(f"uavm-gcs view failed (exit {view.returncode}): {view_log.strip()[-500:]}")
    return float(match.group(1)), json.loads(out.strip().splitlines()[-1])


def _wait_for_line(log: Any, text: str, process: Any, wall_s: float = 120.0) -> None:
    """Until ``text`` is in the file ``log`` (a process's stderr); RuntimeError if it exits or ``wall_s`` passes."""
    deadline = time.monotonic() + wall_s
    while time.monotonic() < deadline:
        log.seek(0)
        if text in log.read():
            return
        if process.poll() is not None:
            break
        time.sleep(0.05)  # wall: polling another process's start-up
    log.seek(0)
    raise RuntimeError(f"uavm-gcs view did not start: {log.read().strip()[-500:]}")
