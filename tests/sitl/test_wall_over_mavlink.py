"""The paper's wall scenario (Task 1, Fig. 6) flown through MAVLink matches the in-process scenario.

A real ``firmware-sim --env wall`` hovers; a pymavlink client sends the
scenario's end-effector set-point as UAVM_EE_SETPOINT. The vehicle logs the step
that handled it, and the in-process scenario is run with its set-point step at
that same instant, so the two flights differ only by where they fly (the vehicle
hovers above its ground, the scenario at the origin). Their metrics must agree:
first contact, the UAV pushed back, the pitch it settles at, and no PC action.
"""

from __future__ import annotations

import json
import math
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from uavm_sitl.orchestration.report import compute_metrics
from uavm_sitl.orchestration.scenarios import SetpointChange, get_scenario
from uavm_sitl.orchestration.simulate import run_scenario

from .conftest import start_sim, stop_sim

DURATION_S = 12.0


def _contact_times(texts: list[str]) -> list[float]:
    return [float(t.split("t=")[1].split(" s")[0]) for t in texts if t.startswith("Contact made")]


def test_wall_scenario_over_mavlink_matches_in_process(tmp_path: Path) -> None:
    wall = get_scenario("wall")
    x_e_des = wall.changes[0].x_e
    assert x_e_des is not None
    log = tmp_path / "log"
    sim = start_sim("--env", "wall", "--log", str(log), "--duration", str(DURATION_S), speed="max")
    try:
        start = sim.wait_for("LOCAL_POSITION_NED")
        sim.mav.mav.uavm_ee_setpoint_send(sim.sysid, 1, sim.sim_ms, *x_e_des)
        positions, attitudes = [], []
        for msg in sim.collect(DURATION_S - 0.5 - sim.sim_ms / 1000.0):
            if msg.get_type() == "LOCAL_POSITION_NED":
                positions.append(msg)
            elif msg.get_type() == "ATTITUDE":
                attitudes.append(msg)
        assert sim.proc.wait(timeout=60) == 0
        texts = sim.texts()
    finally:
        stop_sim(sim)
    handled_step = json.loads((log / "inputs.jsonl").read_text().splitlines()[0])["step"]

    acts_at = (handled_step + 1) * 1e-3  # input is handled after step k's dynamics: it acts from step k + 1
    change = SetpointChange(acts_at, uav_position=(0.0, 0.0, 0.0), x_e=x_e_des)
    scenario = replace(wall, changes=(change,), ee_step_time_s=acts_at)
    result = run_scenario(scenario, duration_s=DURATION_S)
    metrics = compute_metrics(scenario, result.series, 1.0)

    # first contact: the vehicle's STATUSTEXT gives it to the millisecond
    first_contact = _contact_times(texts)[0]
    assert first_contact == pytest.approx(metrics["first_contact_time_s"], abs=5e-4)
    # the UAV is pushed back from its hover point (NED: the wall's global x is east = NED y)
    pushed = max(math.dist((p.x, p.y, p.z), (start.x, start.y, start.z)) for p in positions)
    assert pushed == pytest.approx(metrics["max_uav_position_deviation_m"], abs=0.01)
    east = np.array([p.y - start.y for p in positions])
    assert east.min() < -0.1  # pushed away from the wall, not towards it
    # the attitude it settles at (FRD pitch = the paper's pitch about FLU y, negated)
    assert -attitudes[-1].pitch == pytest.approx(float(result.series["uav_pitch_rad"][-1]), abs=0.005)
    assert metrics["pc_z_active_steps"] == 0 and not any(t.startswith("PC active") for t in texts)
