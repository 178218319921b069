"""``uavm-sitl compile``: compile the control step's kernels into numba's cache, once after an install.

The compiled step (:mod:`firmware_sim.core.jit`) is machine code numba writes beside the
sources on its first use. ``make setup`` runs this command so that no vehicle, test or
scenario pays the compilation: without it, the first process to step a vehicle compiles
(tens of seconds on a 2-core machine) and every process started meanwhile compiles too.
It steps each kind of vehicle the project builds for a few steps, so every argument
type the kernels see is compiled: the ideal and the sensed step, in the air and on the
ground, with the controllers' own model, with exact sensor samples (the node's), and the
sensed step composed law by law (``Vehicle.fused = False``, what the tests compare against).
"""

from __future__ import annotations

import time

import numpy as np

from firmware_sim.core.control.uav import UavSetpoint
from firmware_sim.core.model import load_model
from firmware_sim.core.vehicle import Vehicle, VehicleSetpoint
from uavm_sitl.contracts.params import ParamSet

_STEPS = 3


def compile_kernels() -> float:
    """Step every kind of vehicle a few times (compiling or loading each kernel); returns the seconds it took."""
    started = time.perf_counter()
    uavm = load_model()
    hover = VehicleSetpoint(UavSetpoint(np.zeros(3)), np.array((0.6, 0.0, -0.75, 0.0, 0.0, 0.0)))
    kinds = [
        ({"SIM_SENSED": 0}, {"environment": "wall"}),
        ({"SIM_SENSED": 0}, {"environment": "springs", "sample_sensors": True}),
        ({"SIM_SENSED": 0, "CTRL_PAYLOAD_M": 0.5}, {"environment": "none"}),
        ({"SIM_SENSED": 1}, {"environment": "wall"}),
        ({"SIM_SENSED": 0}, {"ground": True, "start": "ground", "sample_sensors": True}),
        ({"SIM_SENSED": 1}, {"ground": True, "start": "ground"}),
        ({"SIM_SENSED": 1}, {"environment": "wall", "fused": False}),  # the laws one by one (Actuators' own calls)
    ]
    for overrides, given in kinds:
        options = {key: value for key, value in given.items() if key != "fused"}
        vehicle = Vehicle(uavm, ParamSet(overrides), **options)  # type: ignore[arg-type]
        vehicle.fused = bool(given.get("fused", True))
        setpoint = hover if not options.get("ground") else VehicleSetpoint(UavSetpoint(vehicle.q[:3].copy()), hover.x_e, armed=False)
        for _ in range(_STEPS):
            vehicle.step(setpoint)
        vehicle.step(VehicleSetpoint(setpoint.uav, setpoint.x_e, armed=not setpoint.armed))
    return time.perf_counter() - started
