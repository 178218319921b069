"""A command's output folder: created before any work, or one line saying why not.

Interface: :func:`make_output_folder` ``(out)``: ``out`` and its parents created (an existing folder
is fine); UavmError "cannot create output folder OUT: REASON" or "output path OUT is not a folder".
"""

from __future__ import annotations

from pathlib import Path

from uavm_sitl.contracts.errors import UavmError


def make_output_folder(out: Path) -> None:
    """Create ``out`` (and its parents) if needed; UavmError if it cannot be, or is not a folder."""
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise UavmError(f"cannot create output folder {out}: {exc.strerror}") from None
    if not out.is_dir():
        raise UavmError(f"output path {out} is not a folder")
