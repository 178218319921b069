"""How a parameter change reaches the running vehicle.

The registry (:class:`~uavm_sitl.contracts.params.ParamSet`) holds the values; this module
decides whether a parameter may change while the vehicle flies and, if so,
rebuilds the object that reads it:

- ``UAV_*``: :class:`UavGains` rebuilt (the controller picks the new object up at
  its next step; its w_f^ref and integral state are kept);
- ``EE_*``: :class:`ComplianceGains` rebuilt;
- ``PC_Z_EN``, ``PC_W_EN``, ``PC_Z_DMAX``, ``PC_W_DMAX``: the PO/PC ports updated;
- ``PO_OBS_GRAV``, ``PO_SP_CREDIT``: the vehicle's flags updated;
- the autopilot's and the battery's (``MIS_*``, ``MPC_*``, ``RTL_*``, ``COM_*``,
  ``NAV_*``, ``BAT*``, ``SIM_BAT_*``): read from the registry whenever used, so the
  stored value is all it takes.

Everything else is fixed at start (``--set``) and refused in flight with a reason:
``SIM_*`` builds the dynamics and the clock, ``PO_EZ0``/``PO_EW0`` are *initial*
port energies, ``PO_DT`` the observer's dT, ``ENV_*`` the environment.
"""

from __future__ import annotations

from collections.abc import Callable

from firmware_sim.core.control.compliance import ComplianceGains
from firmware_sim.core.control.uav import UavGains
from firmware_sim.core.vehicle import Vehicle
from uavm_sitl.contracts.errors import ParameterError
from uavm_sitl.contracts.params import IN_FLIGHT_PREFIXES, ParamSet, settable_in_flight

_PORT_FIELDS: dict[str, tuple[str, str, Callable[[float], object]]] = {
    "PC_Z_EN": ("port_z", "enabled", bool),
    "PC_W_EN": ("port_w", "enabled", bool),
    "PC_Z_DMAX": ("port_z", "damping_max", float),
    "PC_W_DMAX": ("port_w", "damping_max", float),
}
_VEHICLE_FLAGS = {"PO_OBS_GRAV": "observe_gravity", "PO_SP_CREDIT": "credit_setpoints"}
#: Parameters read from the registry at every use (commander, missions, battery, the node's MAV_GCS_SYSID).
_READ_WHEN_USED = tuple(p for p in IN_FLIGHT_PREFIXES if p not in ("UAV_", "EE_"))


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
    if name.startswith("UAV_"):
        vehicle.uav_controller.gains = UavGains.from_params(params)
    elif name.startswith("EE_"):
        vehicle.compliance.gains = ComplianceGains.from_params(params)
    elif name.startswith(_READ_WHEN_USED):
        pass
    elif name in _PORT_FIELDS:
        port, attribute, convert = _PORT_FIELDS[name]
        setattr(getattr(vehicle, port), attribute, convert(params[name]))
    else:
        setattr(vehicle, _VEHICLE_FLAGS[name], bool(params[name]))
