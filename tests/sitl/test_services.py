"""In-process checks of the node's pieces: live parameters, the scheduler, FTP NAK, set-point checks."""

from __future__ import annotations

import math

import pytest

from firmware_sim.core.flight.setpoint import checked_setpoint
from firmware_sim.core.model import UavmModel
from firmware_sim.core.vehicle import Vehicle
from firmware_sim.io.mavlink.live_params import apply_live
from firmware_sim.io.mavlink.replies import ftp_nak_payload
from firmware_sim.io.mavlink.telemetry import TelemetryScheduler
from uavm_sitl.contracts.errors import ParameterError, ProtocolError
from uavm_sitl.contracts.params import PARAMETERS, ParamSet


def test_gain_change_reaches_the_controller(uavm: UavmModel) -> None:
    params = ParamSet()
    vehicle = Vehicle(uavm, params)
    apply_live(params, vehicle, "UAV_DZ", 250.0)
    apply_live(params, vehicle, "EE_KP_T", 120.0)
    apply_live(params, vehicle, "PC_Z_EN", 0)
    assert vehicle.uav_controller.gains.D_z == 250.0 and params["UAV_DZ"] == 250.0
    assert vehicle.compliance.gains.K_p[0] == 120.0 and not vehicle.port_z.enabled


@pytest.mark.parametrize(("name", "value"), [("UAV_DZ", math.nan), ("UAV_DZ", 2e4), ("SIM_DT", 0.002), ("NOPE", 1)])
def test_refused_changes_leave_everything(uavm: UavmModel, name: str, value: float) -> None:
    params = ParamSet()
    vehicle = Vehicle(uavm, params)
    gains = vehicle.uav_controller.gains
    with pytest.raises(ParameterError):
        apply_live(params, vehicle, name, value)
    assert params["UAV_DZ"] == 200.0 and params["SIM_DT"] == 0.001 and vehicle.uav_controller.gains is gains


def test_a_parameter_changes_in_flight_exactly_when_the_registry_gives_it_a_live_kind(uavm: UavmModel) -> None:
    params = ParamSet()
    vehicle = Vehicle(uavm, params)
    for spec in PARAMETERS.values():
        if spec.live is None:
            with pytest.raises(ParameterError, match="fixed at start"):
                apply_live(params, vehicle, spec.name, spec.default)
        else:
            assert apply_live(params, vehicle, spec.name, spec.max) == spec.max and params[spec.name] == spec.max, spec.name
    assert vehicle.uav_controller.gains.D_z == PARAMETERS["UAV_DZ"].max and vehicle.port_w.damping_max == PARAMETERS["PC_W_DMAX"].max
    assert vehicle.observe_gravity and vehicle.compliance.gains.K_d[0] == PARAMETERS["EE_KD_T"].max


def test_scheduler_rates_in_simulation_time() -> None:
    sched = TelemetryScheduler({30: 20_000}, {30, 31})
    due = [t for t in range(0, 1_000_000, 1000) if 30 in sched.due(t)]
    assert len(due) == 50
    sched.set_interval(31, 100_000, 0)
    assert sum(31 in sched.due(t) for t in range(1_000_000, 2_000_000, 1000)) == 10
    for bad in ((31, math.nan), (99, 1000), (31, 10), (math.nan, 1000)):
        with pytest.raises(ProtocolError):
            sched.set_interval(*bad, 0)


def test_ftp_nak_echoes_the_request() -> None:
    payload = ftp_nak_payload([0xFF, 0x00, 3, 4] + [0] * 247)
    assert payload[:2] == [0x00, 0x01] and payload[3] == 129 and payload[5] == 4 and payload[12] == 10
    assert len(payload) == 251


@pytest.mark.parametrize("values", [(math.nan, 0, 0, 0), (0, 0, math.inf, 0), (2000, 0, 0, 0), (0, 0, 600, 0)])
def test_setpoints_are_checked(values: tuple[float, float, float, float]) -> None:
    with pytest.raises(ProtocolError):
        checked_setpoint(*values)
