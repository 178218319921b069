"""Energy bookkeeping of the control ports (hypothesis properties)."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from firmware_sim.core.control.compliance import ComplianceController, ComplianceGains
from firmware_sim.core.control.ports import PortEnergies

DT = 1e-3


@given(
    mass=st.floats(0.5, 20.0),
    start=st.lists(st.floats(-0.5, 0.5), min_size=6, max_size=6),
    target=st.lists(st.floats(-0.5, 0.5), min_size=6, max_size=6),
    push=st.lists(st.floats(-30.0, 30.0), min_size=6, max_size=6),
)
@settings(max_examples=40, deadline=None)
def test_compliance_port_never_gives_more_than_its_spring_stored(
    mass: float, start: list[float], target: list[float], push: list[float]
) -> None:
    # A unit point mass per axis (J_eq = T = I) driven by eq. (26) and a passive environment (a
    # spring pulling to `push`/1000): the spring-damper's work never exceeds the energy stored at the step.
    gains = ComplianceGains(K_p=np.full(6, 100.0), K_d=np.full(6, 10.0), gravity_compensation=False)
    ctrl = ComplianceController(gains)
    x, v = np.array(start), np.zeros(6)
    x_des, anchor = np.array(target), np.array(push) / 1000.0
    ports = PortEnergies()
    stored = 0.5 * float((x_des - x) @ (100.0 * (x_des - x)))
    eye = np.eye(6)
    for _ in range(3000):
        cmd = ctrl.update(x, v, x_des, eye, eye, np.zeros(6))
        ports.update(0.0, 0.0, np.zeros(3), np.zeros(3), cmd.tau_m, cmd.tau_spring_damper, v, DT)
        force = cmd.tau_m - 1000.0 * (x - anchor)
        v = v + force / mass * DT
        x = x + v * DT
        assert ports.port_energy_m_spring_damper <= stored + 1e-3 * (1.0 + stored)


@given(st.lists(st.tuples(st.floats(-100, 100), st.floats(-5, 5)), min_size=1, max_size=50))
def test_port_energies_add_up_step_by_step(steps: list[tuple[float, float]]) -> None:
    ports = PortEnergies()
    total = 0.0
    for f_th, v_z in steps:
        ports.update(f_th, v_z, np.zeros(3), np.zeros(3), np.zeros(6), np.zeros(6), np.zeros(6), DT)
        total += f_th * v_z * DT
    assert np.isclose(ports.port_energy_th, total, rtol=1e-12, atol=1e-12)
