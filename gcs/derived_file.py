"""Where a command that reads a recording writes what it derives from it (``recover``, ``rrd``).

Interface: :func:`derived_target` ``(source, target, force) -> Path``: ``target``, once it is
sure the source exists and the target neither is the source (whatever ``--force`` says:
overwriting the recording being read would lose it) nor exists without ``force``.
UavmError (one line, exit 2) otherwise.
"""

from __future__ import annotations

from pathlib import Path

from uavm_sitl.contracts.errors import UavmError


def derived_target(source: Path, target: Path, force: bool) -> Path:
    """``target`` if it may be written from ``source`` (see the module docstring)."""
    if not source.is_file():
        raise UavmError(f"{source}: no such recording")
    if target.exists() and target.resolve() == source.resolve():
        raise UavmError(f"--out {target} is the recording itself; write it elsewhere")
    if target.exists() and not force:
        raise UavmError(f"{target} exists (--force to overwrite it)")
    return target
