"""The project's exception hierarchy (shallow, like httpx's).

Everything a user can cause derives from :class:`UavmError`; the CLI prints its
message on one line and exits with code 2, never a stack trace.
"""

from __future__ import annotations


class UavmError(Exception):
    """Base class of every error a user can cause."""


class ParameterError(UavmError, ValueError):
    """An unknown parameter name, a value of the wrong type, NaN/Inf or out of bounds."""


class ScenarioError(UavmError, ValueError):
    """An unknown scenario or an invalid scenario option."""


class ModelError(UavmError):
    """The robot model cannot be loaded or has no valid start configuration."""


class SimulationError(UavmError):
    """The simulation left its valid domain (a non-finite state, a singular arm)."""


class ProtocolError(UavmError, ValueError):
    """A MAVLink message or dialect that cannot be encoded, decoded or honoured."""


class UnknownModeError(ProtocolError):
    """A PX4 custom mode (or DO_SET_MODE request) that names no supported mode."""
