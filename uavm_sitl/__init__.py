"""UAV-M SITL: what the vehicle and the ground side share, and the orchestration CLI.

Public names are re-exported here; the modules behind them are implementation detail.
"""

from uavm_sitl.errors import ModelError, ParameterError, ScenarioError, UavmError
from uavm_sitl.params import PARAMETERS, Param, ParamSet

__all__ = [
    "PARAMETERS",
    "ModelError",
    "Param",
    "ParamSet",
    "ParameterError",
    "ScenarioError",
    "UavmError",
]

__version__ = "0.1.0"
