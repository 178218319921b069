"""``uavm-sitl bench``: the full control step against its Pinocchio floor, in one run.

The floor is the bare Pinocchio work one step needs, called directly on the
same model and state: joint Jacobians (with forward kinematics), the
end-effector frame placement and Jacobian, the gravity vector, the centre of
mass, ABA with an external force, and integrate. The step is
:meth:`firmware_sim.vehicle.Vehicle.step` in the wall scenario (kinematics, UAV
controller, both PO/PC ports, compliance controller, port energies,
environment, dynamics). The two are timed alternately, ``repeats`` times each,
and the medians are reported, so machine noise hits both alike.
"""

from __future__ import annotations

import statistics
import time
from typing import Any

import numpy as np
import pinocchio as pin

from firmware_sim.control.uav import UavSetpoint
from firmware_sim.model import load_model
from firmware_sim.vehicle import Vehicle, VehicleSetpoint
from uavm_sitl.params import ParamSet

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


def bench_core(steps: int = 3000, repeats: int = 5) -> dict[str, Any]:
    """Median µs per full step and per floor, their ratio and the real-time factor."""
    params = ParamSet()
    vehicle = Vehicle(load_model(), params, environment="wall")
    setpoint = VehicleSetpoint(UavSetpoint(np.zeros(3)), np.array((0.6, 0.0, -0.75, 0.0, 0.0, 0.0)))
    _time_steps(vehicle, setpoint, WARMUP_STEPS)
    step_times, floor_times = [], []
    for _ in range(repeats):
        step_times.append(_time_steps(vehicle, setpoint, steps))
        floor_times.append(_time_floor(vehicle, steps))
    step_us = statistics.median(step_times) * 1e6
    floor_us = statistics.median(floor_times) * 1e6
    dt = vehicle.dt
    return {
        "step_us": round(step_us, 3),
        "floor_us": round(floor_us, 3),
        "ratio": round(step_us / floor_us, 3),
        "real_time_factor": round(dt / (step_us * 1e-6), 2),
        "control_rate_hz": 1.0 / dt,
        "steps": steps,
        "repeats": repeats,
    }
