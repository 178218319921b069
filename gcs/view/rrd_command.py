"""``uavm-gcs rrd RECORDING.mcap [--out FILE.rrd] [--force]``: the 3D view of a recording as a Rerun file.

Writes what :func:`gcs.view.replay.recording_rrd` makes of the recording (default: beside it, with
the suffix ``.rrd``), then one line with the poses drawn and one line per part that is missing
(a recording without its Zenoh part, a file cut by ``kill -9``: a partial view). Open it with
``rerun FILE.rrd``. Exit 2 with one line if RECORDING is not an MCAP file, FILE exists (without
``--force``) or is RECORDING itself, or the Rerun SDK is not installed (the line says what to install).

Interface: :func:`register` (the sub-command, registered by :mod:`gcs.cli`), :func:`run_rrd`.
"""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

from gcs.derived_file import derived_target
from uavm_sitl.contracts.errors import UavmError


def register(subparsers: Any, common: argparse.ArgumentParser) -> None:
    """Add ``rrd`` (it talks to no vehicle: ``common``'s options are taken, as every command does, and unused)."""
    p = subparsers.add_parser(
        "rrd", parents=[common], help="write the 3D view of a recording as a Rerun file (.rrd)",
        description="Read an MCAP recording of `uavm-gcs record` (also one cut short) and write its 3D scene and "
        "plots on simulation time as a Rerun file; open it with `rerun FILE.rrd`.",
    )  # fmt: skip
    p.add_argument("recording", type=Path, metavar="RECORDING.mcap", help="the recording")
    p.add_argument("--out", type=Path, metavar="FILE.rrd", help="where to write it (default RECORDING.rrd beside it)")
    p.add_argument("--force", action="store_true", help="overwrite --out if it exists")
    p.set_defaults(run=run_rrd)


def run_rrd(args: argparse.Namespace) -> int:
    from gcs.view.replay import recording_rrd
    from gcs.view.scene import ViewUnavailable

    source: Path = args.recording
    target: Path = args.out if args.out is not None else source.with_suffix(".rrd")
    derived_target(source, target, args.force)
    try:
        done = recording_rrd(source, target)
    except ViewUnavailable as exc:
        raise UavmError(str(exc)) from None
    except OSError as exc:
        raise UavmError(f"rrd {source} -> {target}: {exc.strerror or exc}") from None
    print(f"uavm-gcs rrd: wrote {target}: {done.poses} poses, {len(done.series)} series; open it with `rerun {target}`")
    for line in done.missing:
        print(f"uavm-gcs rrd: partial: {line}")
    return 0
