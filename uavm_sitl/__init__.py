"""UAV-M SITL: what the vehicle and the ground side share, and the orchestration on top.

Three layers, lowest first; each imports only the ones below it (tests/unit/test_layers.py):

- :mod:`uavm_sitl.contracts`      parameters, errors, protocol, geodesy, limits, stream rates, rotations
- :mod:`uavm_sitl.transport`      Zenoh client and access control, ports, router
- :mod:`uavm_sitl.orchestration`  ``uavm-sitl``, scenarios, bench, demo, soak, report, pytest plugin

Importing this package loads the contracts only. Public names are re-exported here.
"""

from uavm_sitl.contracts.errors import ModelError, ParameterError, ScenarioError, UavmError
from uavm_sitl.contracts.params import PARAMETERS, Param, ParamSet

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
