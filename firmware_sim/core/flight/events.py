"""Events of the physical interaction worth a STATUSTEXT: contact made and lost, the PC acting.

:class:`InteractionEvents` watches each control step's record and reports edges
only, with a hold-off in simulation time so a bouncing contact (the wall scenario
touches three times in its first second) or a PC that switches every other step
gives one message per episode, not one per step:

- contact made: the environment's force on {e} becomes non-zero after none for
  :data:`QUIET_STEPS`; contact lost: none for :data:`QUIET_STEPS`;
- PC active: a passivity controller (eqs. 24-25) dissipates after being idle for
  :data:`QUIET_STEPS`; the text names the port and its observed energy.

I/O-free: :meth:`update` returns (severity, text) pairs for the node to send.
"""

from __future__ import annotations

from dataclasses import dataclass

from firmware_sim.core.vehicle import StepRecord
from uavm_sitl.contracts.protocol.enums import MavSeverity

#: Steps of quiet (no contact / no PC action) that end an episode: 200 ms at dT = 1 ms.
QUIET_STEPS = 200


@dataclass
class _Episode:
    """Whether an on/off signal is in an episode, and for how many steps it has been off."""

    active: bool = False
    quiet_steps: int = QUIET_STEPS

    def update(self, on: bool) -> str | None:
        """'start', 'end' or None for this step's value."""
        if on:
            self.quiet_steps = 0
            if not self.active:
                self.active = True
                return "start"
            return None
        self.quiet_steps += 1
        if self.active and self.quiet_steps >= QUIET_STEPS:
            self.active = False
            return "end"
        return None


class InteractionEvents:
    """Edges of contact and PC activity, one message per episode."""

    def __init__(self) -> None:
        self._contact = _Episode()
        self._pc_z = _Episode()
        self._pc_w = _Episode()

    def update(self, record: StepRecord) -> list[tuple[int, str]]:
        events: list[tuple[int, str]] = []
        force = record.contact_force.tolist()
        edge = self._contact.update(force[0] != 0.0 or force[1] != 0.0 or force[2] != 0.0)
        if edge == "start":
            magnitude = (force[0] ** 2 + force[1] ** 2 + force[2] ** 2) ** 0.5
            events.append((MavSeverity.INFO, f"Contact made at t={record.t:.3f} s ({magnitude:.1f} N)"))
        elif edge == "end":
            events.append((MavSeverity.INFO, f"Contact lost at t={record.t:.3f} s"))
        if self._pc_z.update(record.pc_z_active) == "start":
            events.append((MavSeverity.WARNING, f"PC active: z port, E_obs,z {record.E_obs_z:.2f} J at t={record.t:.3f} s"))
        if self._pc_w.update(record.pc_w_active) == "start":
            events.append((MavSeverity.WARNING, f"PC active: w port, E_obs,w {record.E_obs_w:.2f} J at t={record.t:.3f} s"))
        return events
