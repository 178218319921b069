"""What the recorder keeps about the vehicle it records.

Interface
---------
- :class:`ArmingWatch` -- ``--until-disarmed``: ``update(base_mode)`` is true once a
  HEARTBEAT said disarmed after one said armed.
- ``_VehicleState`` -- system id, Zenoh endpoint, arming, the latest message's monotonic
  time, message counts and types, link losses.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from uavm_sitl.contracts.protocol.enums import MavModeFlag


@dataclass
class ArmingWatch:
    """``--until-disarmed``: true once a HEARTBEAT says disarmed after one said armed."""

    armed_seen: bool = False
    disarmed_after_armed: bool = False

    def update(self, base_mode: int) -> bool:
        if base_mode & MavModeFlag.SAFETY_ARMED:
            self.armed_seen = True
        elif self.armed_seen:
            self.disarmed_after_armed = True
        return self.disarmed_after_armed


@dataclass
class _VehicleState:
    sysid: int | None = None
    zenoh_endpoint: str | None = None
    arming: ArmingWatch = field(default_factory=ArmingWatch)
    last_mav_wall: float = 0.0  # monotonic s of the latest message from the vehicle
    mavlink_types: set[str] = field(default_factory=set)
    mavlink_count: int = 0
    lost: bool = False  # silent for LINK_LOSS_S: reported once, until it is heard again
    losses: int = 0
