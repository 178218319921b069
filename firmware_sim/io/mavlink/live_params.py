"""How a parameter change reaches the running vehicle.

The registry (:mod:`uavm_sitl.contracts.params`) says whether a parameter may change
while the vehicle flies and what the change rebuilds (``Param.live``); this module
validates the value, stores it and rebuilds that:

- ``Live.UAV_GAINS``: :class:`UavGains` rebuilt (the controller picks the new object up at
  its next step; its w_f^ref and integral state are kept);
- ``Live.COMPLIANCE_GAINS``: :class:`ComplianceGains` rebuilt;
- ``Live.PASSIVITY_PORTS``: the setting of the PO/PC port the parameter names (:data:`_PORT_FIELDS`);
- ``Live.VEHICLE_FLAGS``: the vehicle's flag the parameter names (:data:`_VEHICLE_FLAGS`);
- ``Live.READ_WHEN_USED``: nothing: the autopilot, the battery, the set-point limits and the
  node read the registry whenever they use it, so the stored value is all it takes.

A parameter without a ``live`` kind is fixed at start (``--set``) and refused in flight with a reason.
"""

from __future__ import annotations

from collections.abc import Callable

from firmware_sim.core.control.compliance import ComplianceGains
from firmware_sim.core.control.uav import UavGains
from firmware_sim.core.vehicle import Vehicle
from uavm_sitl.contracts.errors import ParameterError
from uavm_sitl.contracts.params import PARAMETERS, Live, ParamSet, settable_in_flight

_PORT_FIELDS: dict[str, tuple[str, str, Callable[[float], object]]] = {
    "PC_Z_EN": ("port_z", "enabled", bool),
    "PC_W_EN": ("port_w", "enabled", bool),
    "PC_Z_DMAX": ("port_z", "damping_max", float),
    "PC_W_DMAX": ("port_w", "damping_max", float),
}
_VEHICLE_FLAGS = {"PO_OBS_GRAV": "observe_gravity", "PO_SP_CREDIT": "credit_setpoints"}


def start_only_reason(name: str) -> str | None:
    """Why ``name`` cannot change in flight, or None when it can."""
    if settable_in_flight(name):
        return None
    return f"{name} is fixed at start (use --set)"


def apply_live(params: ParamSet, vehicle: Vehicle, name: str, value: object) -> float:
    """Validate and store ``value`` for ``name`` and make the vehicle use it; returns the stored value.

    Raises ParameterError (and changes nothing) when the value is invalid or the
    parameter cannot change in flight.
    """
    reason = start_only_reason(name)
    params.spec(name)  # unknown names first: their error names the closest match
    if reason is not None:
        raise ParameterError(reason)
    trial = params.copy()
    stored = trial.set(name, value)
    _rebuild(trial, vehicle, name)
    params.set(name, stored)
    return stored


def _rebuild(params: ParamSet, vehicle: Vehicle, name: str) -> None:
    live = PARAMETERS[name].live
    if live is Live.UAV_GAINS:
        vehicle.uav_controller.gains = UavGains.from_params(params)
    elif live is Live.COMPLIANCE_GAINS:
        vehicle.compliance.gains = ComplianceGains.from_params(params)
    elif live is Live.PASSIVITY_PORTS:
        port, attribute, convert = _PORT_FIELDS[name]
        setattr(getattr(vehicle, port), attribute, convert(params[name]))
    elif live is Live.VEHICLE_FLAGS:
        setattr(vehicle, _VEHICLE_FLAGS[name], bool(params[name]))
