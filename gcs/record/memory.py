"""Freed C heap memory back to the OS, so a long recording's resident size stays bounded.

Interface
---------
- :func:`release_free_memory` ``() -> bool``: glibc ``malloc_trim(0)``; False where there is none.
- ``_MALLOC_TRIM`` -- the call, or None (musl, macOS).
"""

from __future__ import annotations

import ctypes
from collections.abc import Callable


def _load_malloc_trim() -> Callable[[int], int] | None:
    """glibc's ``malloc_trim``, or None where the C library has none (musl, macOS)."""
    try:
        trim = ctypes.CDLL(None).malloc_trim
    except (AttributeError, OSError, TypeError):
        return None
    trim.argtypes, trim.restype = [ctypes.c_size_t], ctypes.c_int
    return trim


_MALLOC_TRIM = _load_malloc_trim()


def release_free_memory() -> bool:
    """Give the pages of freed C heap memory back to the OS (glibc ``malloc_trim(0)``); False if there is no such call.

    glibc returns freed memory only from the top of a heap; what is freed below
    a live block stays resident, in the main heap and in each thread's arena.
    The recorder frees several MiB a second in transient blocks (each 1 MiB
    MCAP chunk, its zstd context and compressed copy; the Zenoh and MAVLink
    threads' receive buffers), so the resident size kept creeping up to the
    largest such peak yet: +3.3 MiB an hour in the one-hour soak, in blocks glibc
    held free. Called after every flush (once a second of wall time by default,
    ``--flush``); a call takes about 0.3 ms. CPython's own small-object arenas
    (what the Zenoh samples use) are not affected; :class:`Inbox` bounds those.
    """
    if _MALLOC_TRIM is None:
        return False
    _MALLOC_TRIM(0)
    return True
