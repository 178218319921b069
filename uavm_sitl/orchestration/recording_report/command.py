"""The ``report`` sub-command of ``uavm-sitl``: its arguments, its messages and its exit code.

Interface: :func:`register` (adds ``report`` to the ``uavm-sitl`` parser) and :func:`run_report`
(``uavm-sitl report``: :func:`~uavm_sitl.orchestration.recording_report.make.make_report`, then one
summary line, or ``metrics.json`` with ``--json``; warnings on stderr; UavmError for a bad recording).
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any

from uavm_sitl.contracts.errors import UavmError
from uavm_sitl.contracts.params import parse_assignments
from uavm_sitl.orchestration.recording_report.make import make_report
from uavm_sitl.orchestration.scenarios import SCENARIOS


def register(subparsers: Any) -> None:
    """Add ``report`` to ``uavm-sitl``."""
    p = subparsers.add_parser(
        "report", help="figures and metrics.json from a recording",
        description="The paper-style figure, metrics.json (the keys of `uavm-sitl scenario`) and timeseries.npz "
        "from a recording of `uavm-gcs record`.",
    )  # fmt: skip
    p.add_argument("recording", type=Path, metavar="RECORDING", help="the .mcap file of `uavm-gcs record`")
    p.add_argument("--out", required=True, type=Path, metavar="DIR", help="output directory (created)")
    p.add_argument("--scenario", choices=tuple(SCENARIOS), help="the scenario flown (default: from the contact force)")
    p.add_argument("--duration", type=float, metavar="S",
                   help="seconds of the series after the scenario's origin (default the scenario's duration)")  # fmt: skip
    p.add_argument("--run", type=int, dest="run_index", metavar="N", help="vehicle run (0 = first; default the one with most Zenoh samples)")
    p.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                   help="a parameter the vehicle flew with (K_p, K_d, PO budgets), if not in the recording")  # fmt: skip
    p.add_argument("--json", action="store_true", help="print metrics.json to stdout")
    p.set_defaults(run=run_report)


def run_report(args: argparse.Namespace) -> int:
    """``uavm-sitl report``: exit 0 with the files written; 2 for a recording that lacks what it needs."""
    if not args.recording.is_file():
        raise UavmError(f"{args.recording}: no such recording")
    if args.recording.suffix.lower() == ".tlog" and args.recording.with_suffix(".mcap").is_file():
        args.recording = args.recording.with_suffix(".mcap")  # the tlog has no Zenoh part: use its MCAP sibling
    metrics, provenance, paths = make_report(
        args.recording, args.out, args.scenario, args.run_index, parse_assignments(args.set), args.duration
    )
    if provenance["truncated"]:
        problem = provenance["problem"]
        print(
            f"uavm-sitl report: warning: {args.recording} is cut short (no MCAP footer{f'; {problem}' if problem else ''}): "
            f"the report covers what was written, up to step {provenance['steps'][1]}",
            file=sys.stderr,
        )
    if provenance["origin_placed_by"] is None:
        print(
            f"uavm-sitl report: warning: no end-effector set-point change of the {provenance['scenario']} scenario found; "
            "the series starts at the first recorded step",
            file=sys.stderr,
        )
    if args.json:
        print(json.dumps(metrics, indent=2))
        return 0
    contact = metrics["first_contact_time_s"]
    print(
        f"uavm-sitl report: {provenance['scenario']} from {args.recording} (run {provenance['run']}, steps "
        f"{provenance['steps'][0]}..{provenance['steps'][1]}, origin at t = {provenance['origin_sim_time_s']:.3f} s): "
        f"first contact {'none' if contact is None else f'{contact:.3f} s'}, "
        f"max UAV deviation {metrics['max_uav_position_deviation_m']:.3f} m, "
        f"final pitch {metrics['final_pitch_rad']:.4f} rad, PC steps z/w "
        f"{metrics['pc_z_active_steps']}/{metrics['pc_w_active_steps']}"
    )
    print(f"uavm-sitl report: wrote {', '.join(str(p) for p in paths)}")
    return 0
