"""Shared fixtures: the model is loaded once per session (it is read-only)."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import settings

from firmware_sim.core.arm_poses import X_E_INITIAL
from firmware_sim.core.model import UavmModel, load_model, solve_arm_ik

# No wall-clock limit on a property test's examples (hypothesis's 200 ms default): the suite times
# nothing in wall time, and a first example may load numba's compiled kernels (~0.4 s).
settings.register_profile("uavm", deadline=None)
settings.load_profile("uavm")


@pytest.fixture(scope="session")
def uavm() -> UavmModel:
    return load_model()


@pytest.fixture(scope="session")
def q_m0(uavm: UavmModel) -> np.ndarray:
    return solve_arm_ik(uavm, X_E_INITIAL)
