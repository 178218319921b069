"""Run a scenario headless, in-process, and record every control step.

The recording is columnar: one float64 array per column, one row per step of
dT, column names carrying their unit (``uav_x_m``, ``E_obs_z_J``...). Frames:
``uav_*`` in {g} (ENU), ``ee_*`` is x_e in {f}, ``ee_world_*`` in {g},
``force_*`` is the environment's force on the end-effector in {g}.

With the sensed chain (``SIM_SENSED = 1``) the state columns are the truth (the flight
as it happened) and :data:`ESTIMATE_COLUMNS` follow: ``est_*``, what the controllers
believed (the estimator's state and the encoders' arm), and the estimator's accuracy.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from firmware_sim.core.control.uav import UavSetpoint
from firmware_sim.core.jit import kernel
from firmware_sim.core.kinematics import smallest_singular_value
from firmware_sim.core.model import UavmModel, load_model
from firmware_sim.core.step_kernel import ARM_COMMAND, CONTACT, PC, PORTS, TAU_B
from firmware_sim.core.vehicle import StepRecord, Vehicle, VehicleSetpoint
from uavm_sitl.contracts.errors import ScenarioError, SimulationError
from uavm_sitl.contracts.params import ParamSet
from uavm_sitl.orchestration.scenarios import Scenario

Array = NDArray[np.float64]

_XYZ = ("x", "y", "z")
_RPY = ("roll", "pitch", "yaw")

COLUMNS: tuple[str, ...] = (
    "t_s",
    *(f"uav_{a}_m" for a in _XYZ),
    *(f"uav_{a}_rad" for a in _RPY),
    *(f"uav_v{a}_body_mps" for a in _XYZ),
    *(f"uav_w{a}_body_radps" for a in _XYZ),
    *(f"uav_sp_{a}_m" for a in _XYZ),
    *(f"ee_{a}_m" for a in _XYZ),
    *(f"ee_{a}_rad" for a in _RPY),
    *(f"ee_sp_{a}_m" for a in _XYZ),
    *(f"ee_sp_{a}_rad" for a in _RPY),
    *(f"ee_world_{a}_m" for a in _XYZ),
    *(f"q{i}_rad" for i in range(1, 7)),
    *(f"force_{a}_N" for a in _XYZ),
    "f_th_N",
    *(f"tau_uav_{a}_Nm" for a in _XYZ),
    *(f"tau_m{i}_Nm" for i in range(1, 7)),
    "E_obs_z_J",
    "E_obs_w_J",
    "E_z_budget_J",
    "E_w_budget_J",
    "D_z_pc_Nspm",
    "D_w_pc_Nmsprad",
    "pc_z_active",
    "pc_w_active",
    "spring_energy_J",
    "port_energy_th_J",
    "port_energy_uav_J",
    "port_energy_m_J",
    "port_energy_m_sd_J",
    "sigma_min_J_eq",
)
INDEX: dict[str, int] = {name: i for i, name in enumerate(COLUMNS)}
ESTIMATE_COLUMNS: tuple[str, ...] = (
    *(f"est_uav_{a}_m" for a in _XYZ),
    *(f"est_uav_{a}_rad" for a in _RPY),
    *(f"est_uav_v{a}_body_mps" for a in _XYZ),
    *(f"est_uav_w{a}_body_radps" for a in _XYZ),
    *(f"est_ee_{a}_m" for a in _XYZ),
    *(f"est_q{i}_rad" for i in range(1, 7)),
    "est_pos_h_acc_m",
    "est_pos_v_acc_m",
)


def columns(sensed: bool) -> tuple[str, ...]:
    """The recording's columns: :data:`COLUMNS`, then :data:`ESTIMATE_COLUMNS` with the sensed chain."""
    return COLUMNS + ESTIMATE_COLUMNS if sensed else COLUMNS


@dataclass
class RunResult:
    scenario: Scenario
    params: ParamSet
    series: dict[str, Array]
    wall_time_s: float
    stopped: str | None = None  # why the run ended early (Ctrl-C, divergence); None if it ran to the end


def fill_row(row: Array, record: StepRecord, setpoint: VehicleSetpoint, vehicle: Vehicle) -> None:
    """Write ``record``'s row of :func:`columns` into ``row`` (the compiled step's records in one call)."""
    if record.packed is not None:
        budget_z, budget_w = vehicle.port_z.threshold, vehicle.port_w.threshold
        _ideal_row(record.t, record.sensed.packed, record.packed, setpoint.uav.position, setpoint.x_e, budget_z, budget_w, row)
    else:
        row[:] = _row(record, setpoint, vehicle)


@kernel
def _ideal_row(
    t: float, sensed: Array, out: Array, uav_setpoint: Array, x_des: Array, budget_z: float, budget_w: float, row: Array
) -> None:
    """:func:`_row` of an ideal step from its packed vectors (kinematics.Sensed, step_kernel offsets)."""
    row[0] = t
    row[1:4] = sensed[0:3]  # r_f
    row[4:7] = sensed[12:15]  # phi_f
    row[7:13] = sensed[111:117]  # v_f, w_f
    row[13:16] = uav_setpoint
    row[16:22] = sensed[18:24]  # x_e
    row[22:28] = x_des
    row[28:31] = sensed[123:126]  # r_e
    row[31:37] = sensed[27:33]  # q_m
    row[37:40] = out[CONTACT : CONTACT + 3]
    row[40:44] = out[TAU_B + 2 : TAU_B + 6]  # f_th, tau_uav after the PC
    row[44:50] = out[ARM_COMMAND : ARM_COMMAND + 6]  # tau_m
    row[50], row[51], row[52], row[53] = out[PC + 2], out[PC + 3], budget_z, budget_w  # E_obs, budgets
    row[54:56] = out[PC : PC + 2]  # D^pc
    row[56:58] = out[PC + 4 : PC + 6]  # PC active
    row[58] = out[ARM_COMMAND + 18]  # spring energy
    row[59:63] = out[PORTS : PORTS + 4]
    row[63] = smallest_singular_value(sensed[75:111].reshape(6, 6))


def _row(record: StepRecord, setpoint: VehicleSetpoint, vehicle: Vehicle) -> list[float]:
    s = record.sensed
    p = record.ports
    sigma = smallest_singular_value(s.J_eq)
    truth = s if record.truth is None else record.truth
    row = [
        record.t,
        *truth.r_f,
        *truth.phi_f,
        *truth.v_f,
        *truth.w_f,
        *setpoint.uav.position,
        *truth.x_e,
        *setpoint.x_e,
        *truth.r_e,
        *truth.q_m,
        *record.contact_force,
        record.f_th,
        *record.tau_uav,
        *record.tau_m,
        record.E_obs_z,
        record.E_obs_w,
        vehicle.port_z.threshold,
        vehicle.port_w.threshold,
        record.D_z_pc,
        record.D_w_pc,
        float(record.pc_z_active),
        float(record.pc_w_active),
        record.spring_energy,
        p.port_energy_th,
        p.port_energy_uav,
        p.port_energy_m,
        p.port_energy_m_spring_damper,
        sigma,
    ]
    if record.truth is not None:
        status = record.estimator
        accuracy = (math.nan, math.nan) if status is None else (status.position_horiz_accuracy, status.position_vert_accuracy)
        row += [*s.r_f, *s.phi_f, *s.v_f, *s.w_f, *s.x_e[:3], *s.q_m, *accuracy]
    return row


def run_scenario(
    scenario: Scenario,
    params: ParamSet | None = None,
    duration_s: float | None = None,
    progress: Callable[[float], None] | None = None,
    uavm: UavmModel | None = None,
) -> RunResult:
    """Fly ``scenario`` for ``duration_s`` (default: the scenario's) and record every step.

    ``progress`` is called with the simulated time about every 0.1 s of simulation.
    Ctrl-C or a diverging simulation end the run early: the steps recorded so far
    are returned, with the reason in ``stopped``.
    """
    params = params.copy() if params is not None else ParamSet()
    duration = scenario.duration_s if duration_s is None else float(duration_s)
    if not np.isfinite(duration) or duration <= 0.0:
        raise ScenarioError(f"--duration must be a positive number of seconds, got {duration_s}")
    uavm = uavm or load_model()
    vehicle = Vehicle(
        uavm,
        params,
        environment=scenario.environment,
        position=np.array(scenario.initial_position, dtype=float),
        x_e=np.array(scenario.initial_x_e, dtype=float),
    )
    dt = vehicle.dt
    steps = int(round(duration / dt))
    names = columns(vehicle.sensing)
    table = np.empty((steps, len(names)))
    report_every = max(1, int(round(0.1 / dt)))
    started = time.perf_counter()
    setpoint = _vehicle_setpoint(scenario, 0.0)
    next_change = _next_change(scenario, 0.0)
    done, stopped = 0, None
    try:
        for k in range(steps):
            t = k * dt
            if next_change is not None and t >= next_change - 1e-12:
                setpoint = _vehicle_setpoint(scenario, t)
                next_change = _next_change(scenario, t)
            record = vehicle.step(setpoint)
            fill_row(table[k], record, setpoint, vehicle)
            done = k + 1
            if progress is not None and k % report_every == 0:
                progress(t)
    except KeyboardInterrupt:
        stopped = f"interrupted at t = {done * dt:.3f} s"
    except SimulationError as exc:
        stopped = str(exc)
    wall = time.perf_counter() - started
    series = {name: table[:done, i].copy() for i, name in enumerate(names)}
    return RunResult(scenario=scenario, params=params, series=series, wall_time_s=wall, stopped=stopped)


def _vehicle_setpoint(scenario: Scenario, t: float) -> VehicleSetpoint:
    sp = scenario.setpoints_at(t)
    return VehicleSetpoint(UavSetpoint(sp.uav_position, sp.uav_yaw), sp.x_e)


def _next_change(scenario: Scenario, t: float) -> float | None:
    later = [c for c in scenario.change_times() if c > t + 1e-12]
    return min(later) if later else None

