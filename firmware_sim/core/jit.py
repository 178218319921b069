"""The compiler of the control step: numba's ``njit``, set once for the whole core.

Why numba (and not Cython or C++ on Pinocchio's C++ API): the control laws stay the
readable Python functions they are, with their equation-numbered docstrings, and the
same function object runs compiled inside the fused step
(:mod:`firmware_sim.core.step_kernel`) and from Python (the unit tests, the composed
step, ``Vehicle.fused = False``): there is no second copy of the law to keep equal. The Pinocchio calls stay in
Python, around one compiled call per step; a step is almost all small-vector
arithmetic, which is what numba turns from ~100 Python operations into one call.

Settings, and why:

- ``cache=True``: the machine code is written beside the sources (``__pycache__``, or
  ``NUMBA_CACHE_DIR``) on the first use after an install and loaded afterwards, so a
  vehicle process starts in well under a second once the cache is warm.
- no ``fastmath``: IEEE arithmetic in the order the source writes it, so the compiled
  step gives the trajectories of the interpreted one (to rounding) and runs stay
  deterministic bit for bit.
- ``error_model="numpy"``: a division by zero gives inf/NaN as numpy does (the step then
  stops with SimulationError on its non-finite state) instead of raising inside the kernel.

``NUMBA_DISABLE_JIT=1`` runs every kernel as plain Python (slow; for a debugger or coverage).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import TypeVar

import numba
import numpy as np
from numpy.typing import NDArray

F = TypeVar("F", bound=Callable[..., object])


def float_array(x: object) -> NDArray[np.float64]:
    """``x`` as the float64 array a kernel takes: itself when it already is one (no copy)."""
    return x if isinstance(x, np.ndarray) and x.dtype == np.float64 else np.asarray(x, dtype=float)


def kernel(function: F) -> F:
    """Compile ``function`` with the core's settings (see the module docstring); it stays callable from Python."""
    return numba.njit(cache=True, nogil=True, error_model="numpy")(function)  # type: ignore[no-any-return]
