"""What the autopilot decides above the controllers: armed state, PX4 mode, UAV set-point.

Modes of this slice (issue 3 lists more; they come with takeoff, missions and offboard):

- ``AUTO.LOITER`` (hold): the start mode of ``--start hover``. Entering it
  captures the current position and yaw as the UAV set-point; DO_REPOSITION
  moves that set-point and switches to it.
- ``POSCTL``: accepted; with no RC sticks to read it holds the position it was
  entered at, exactly like hold.

Every set-point passes :func:`checked_setpoint` (finite, inside the reachable
box around home), so no NaN or absurd value reaches the :class:`Vehicle`.
Positions are ENU in {g} (m), yaw is ENU yaw (rad, about +z, 0 = east).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from firmware_sim.control.uav import UavSetpoint
from firmware_sim.kinematics import Sensed
from firmware_sim.model import X_E_INITIAL
from firmware_sim.vehicle import VehicleSetpoint
from uavm_sitl.errors import ProtocolError
from uavm_sitl.protocol.px4_modes import Px4Mode

#: Horizontal distance from home (m) a UAV set-point may be at.
MAX_HORIZONTAL_M = 1000.0
#: Altitude band above home (m) a UAV set-point may be in (no ground plane in hover start).
MIN_UP_M = -100.0
MAX_UP_M = 500.0

SUPPORTED_MODES: frozenset[Px4Mode] = frozenset({Px4Mode.AUTO_LOITER, Px4Mode.POSCTL})


@dataclass(frozen=True)
class Target:
    """A validated UAV set-point: ENU position (m) and ENU yaw (rad)."""

    east: float
    north: float
    up: float
    yaw: float


def checked_setpoint(east: float, north: float, up: float, yaw: float) -> Target:
    """``Target`` of the given values, or ProtocolError saying why they are refused."""
    for name, value in (("east", east), ("north", north), ("altitude", up), ("yaw", yaw)):
        if not math.isfinite(value):
            raise ProtocolError(f"set-point {name} is not finite")
    if math.hypot(east, north) > MAX_HORIZONTAL_M:
        raise ProtocolError(f"set-point is {math.hypot(east, north):.0f} m from home (max {MAX_HORIZONTAL_M:.0f})")
    if not MIN_UP_M <= up <= MAX_UP_M:
        raise ProtocolError(f"set-point altitude {up:.1f} m outside [{MIN_UP_M:.0f}, {MAX_UP_M:.0f}] m above home")
    return Target(float(east), float(north), float(up), math.remainder(float(yaw), 2.0 * math.pi))


class Autopilot:
    """Armed flag, PX4 mode and the UAV set-point handed to the vehicle every step."""

    def __init__(self, sensed: Sensed, in_air: bool = True) -> None:
        self.armed = True
        self.in_air = in_air
        self.mode = Px4Mode.AUTO_LOITER
        self._x_e = np.array(X_E_INITIAL, dtype=float)
        self._setpoint = VehicleSetpoint(UavSetpoint(np.zeros(3)), self._x_e)
        self.hold_here(sensed)

    @property
    def target(self) -> Target:
        """The current UAV set-point."""
        p = self._setpoint.uav.position
        return Target(float(p[0]), float(p[1]), float(p[2]), self._setpoint.uav.yaw)

    def vehicle_setpoint(self) -> VehicleSetpoint:
        """The set-point for the next control step (the same object until something changes)."""
        return self._setpoint

    def hold_here(self, sensed: Sensed) -> None:
        """Set the UAV set-point to the current position and yaw."""
        r = sensed.r_f
        self.set_target(checked_setpoint(float(r[0]), float(r[1]), float(r[2]), float(sensed.phi_f[2])))

    def set_target(self, target: Target) -> None:
        """Fly to ``target`` (already validated by :func:`checked_setpoint`)."""
        position = np.array((target.east, target.north, target.up))
        self._setpoint = VehicleSetpoint(UavSetpoint(position, target.yaw), self._x_e)

    def reposition(self, target: Target) -> None:
        """DO_REPOSITION: fly to ``target`` and hold there (AUTO.LOITER), as PX4 does."""
        self.mode = Px4Mode.AUTO_LOITER
        self.set_target(target)

    def set_mode(self, mode: Px4Mode, sensed: Sensed) -> None:
        """Switch to ``mode`` and hold the current position; ProtocolError for modes not flown yet."""
        if mode not in SUPPORTED_MODES:
            supported = ", ".join(sorted(m.label for m in SUPPORTED_MODES))
            raise ProtocolError(f"mode {mode.label} not supported yet (supported: {supported})")
        self.mode = mode
        self.hold_here(sensed)

    def set_armed(self, armed: bool) -> None:
        """Arm or disarm; ProtocolError when refused (disarming in the air)."""
        if not armed and self.in_air:
            raise ProtocolError("disarm refused: vehicle is in the air")
        self.armed = armed
