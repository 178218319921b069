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
from typing import Any

import numpy as np
import pinocchio as pin

from firmware_sim.core.control.uav import UavSetpoint
from firmware_sim.core.model import UavmModel, load_model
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


def _time_recorded(uavm: UavmModel, steps: int) -> float:
    """Seconds per step of ``uavm-sitl scenario wall`` as it records (one row per step), without its outputs."""
    from uavm_sitl.orchestration.scenarios import get_scenario
    from uavm_sitl.orchestration.simulate import run_scenario

    scenario = get_scenario("wall")
    run = run_scenario(scenario, ParamSet(), duration_s=steps * float(ParamSet()["SIM_DT"]), uavm=uavm)
    return run.wall_time_s / steps


def bench_core(steps: int = 3000, repeats: int = 5) -> dict[str, Any]:
    """Median µs per full step (ideal and sensed) and per floor, their ratios and the real-time factor."""
    uavm = load_model()
    vehicle = Vehicle(uavm, ParamSet(), environment="wall")
    sensed = Vehicle(uavm, ParamSet({"SIM_SENSED": 1}), environment="wall")
    setpoint = VehicleSetpoint(UavSetpoint(np.zeros(3)), np.array((0.6, 0.0, -0.75, 0.0, 0.0, 0.0)))
    _time_steps(vehicle, setpoint, WARMUP_STEPS)
    _time_steps(sensed, setpoint, WARMUP_STEPS)
    step_times, sensed_times, floor_times, recorded_times = [], [], [], []
    for _ in range(repeats):
        step_times.append(_time_steps(vehicle, setpoint, steps))
        sensed_times.append(_time_steps(sensed, setpoint, steps))
        floor_times.append(_time_floor(vehicle, steps))
        recorded_times.append(_time_recorded(uavm, steps))
    step_us = statistics.median(step_times) * 1e6
    recorded_us = statistics.median(recorded_times) * 1e6
    sensed_us = statistics.median(sensed_times) * 1e6
    floor_us = statistics.median(floor_times) * 1e6
    dt = vehicle.dt
    return {
        "step_us": round(step_us, 3),
        "sensed_step_us": round(sensed_us, 3),
        "sensed_over_ideal": round(sensed_us / step_us, 3),
        "floor_us": round(floor_us, 3),
        "ratio": round(step_us / floor_us, 3),
        "recorded_step_us": round(recorded_us, 3),
        "recorded_over_step": round(recorded_us / step_us, 3),
        "real_time_factor": round(dt / (step_us * 1e-6), 2),
        "control_rate_hz": 1.0 / dt,
        "steps": steps,
        "repeats": repeats,
    }


def bench_vehicle(sim_seconds: float = 20.0, runs: int = 3) -> dict[str, Any]:
    """Real-time factor of ``firmware-sim --speed max`` with its telemetry going to listening sockets.

    Each run starts a fresh vehicle process for ``sim_seconds`` of simulation
    time; the factor is the simulation time over the wall time of its loop, as
    the process reports on exit. The median of ``runs`` is returned with each run,
    then two vehicles started together (each with its own ports and listeners): each
    one's factor over the lone median says what a second vehicle costs on this machine.
    """
    factors = [_vehicle_runs(sim_seconds, 1)[0] for _ in range(runs)]
    lone = statistics.median(factors)
    pair = _vehicle_runs(sim_seconds, 2)
    return {"vehicle_real_time_factor": round(lone, 2), "vehicle_runs": factors, "vehicle_sim_seconds": sim_seconds,
            "two_vehicles_real_time_factors": pair,
            "two_vehicles_over_lone": [round(f / lone, 3) for f in pair]}  # fmt: skip


def _vehicle_runs(sim_seconds: float, count: int) -> list[float]:
    """Start ``count`` vehicles at once, each on its own free ports with two listening sockets; their factors."""
    import re
    import socket
    import subprocess
    import sys
    import tempfile

    from uavm_sitl.transport.ports import free_layout

    listeners, processes = [], []
    try:
        for _ in range(count):
            layout = free_layout()
            for port in (layout.gcs_port, layout.api_remote):  # the ground tools' sockets, so every send is received
                sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
                sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 1 << 22)
                sock.bind(("127.0.0.1", port))
                listeners.append(sock)
            cmd = [sys.executable, "-m", "firmware_sim.io.node", *layout.args(), "--speed", "max",
                   "--duration", str(sim_seconds)]  # fmt: skip
            err = tempfile.TemporaryFile(mode="w+")  # noqa: SIM115 (closed in the finally: one per vehicle)
            processes.append((subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=err), err))
        factors = []
        for process, err in processes:
            code = process.wait(timeout=600)
            err.seek(0)
            log = err.read()
            match = re.search(r"real-time factor ([0-9.]+)", log)
            if code != 0 or match is None:
                raise RuntimeError(f"firmware-sim failed (exit {code}): {log.strip()[-500:]}")
            factors.append(float(match.group(1)))
        return factors
    finally:
        for process, err in processes:
            if process.poll() is None:
                process.kill()
                process.wait()
            err.close()
        for sock in listeners:
            sock.close()
