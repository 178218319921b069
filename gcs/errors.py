"""The ground client's errors; ``uavm-gcs`` prints each as one line.

All are :class:`~uavm_sitl.contracts.errors.UavmError`, so the CLI's one handler covers them:
exit 2, except :class:`VehicleFailed` (exit 1: the command was valid and accepted,
the vehicle did not do it).
"""

from __future__ import annotations

from uavm_sitl.contracts.errors import UavmError

#: Wall seconds without telemetry from the vehicle after which uavm-gcs calls its link lost.
LINK_LOSS_S = 3.0


class NoVehicle(UavmError):
    """No vehicle answered at the connection within the timeout, or its link was lost."""


class Refused(UavmError):
    """The vehicle refused a command, parameter or mission; the message carries its reason."""


class VehicleFailed(UavmError):
    """The vehicle accepted the request but did not complete it (a timeout in simulation time, a failsafe)."""
