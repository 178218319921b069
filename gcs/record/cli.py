"""``uavm-gcs record`` on the command line: the sub-parser, the signals, the run.

Interface
---------
- :func:`register` ``(subparsers, common)`` -- adds ``record``, and ``report`` as a pointer to
  ``uavm-sitl report`` (:mod:`gcs.cli` calls it through :mod:`gcs.record`).
- :func:`run_record` ``(args) -> int``: exit 0 once stopped with both files complete; UavmError
  (exit 2) for bad options, a file that cannot be created or no vehicle (nothing left behind).
- ``_Signals`` -- SIGINT/SIGTERM ask the recorder to stop, a second one aborts; restored on exit.
"""

from __future__ import annotations

import argparse
import json
import signal
from datetime import UTC, datetime
from pathlib import Path
from types import FrameType
from typing import Any, Self

from gcs.errors import NoVehicle
from gcs.record.mavlink_link import open_mavlink
from gcs.record.options import DEFAULT_EXIT_SILENCE_S, DEFAULT_FLUSH_S, options_from_args
from gcs.record.recorder import Recorder
from gcs.record.summary import summary_line
from gcs.recording import RecordingWriter
from uavm_sitl.contracts.errors import UavmError


def register(subparsers: Any, common: argparse.ArgumentParser) -> None:
    """Add ``record``, and ``report`` as a pointer to ``uavm-sitl report``."""
    p = subparsers.add_parser(
        "record", parents=[common], help="record MAVLink (tlog) and Zenoh (MCAP) until stopped",
        description="Record the vehicle's MAVLink as a tlog and everything (MAVLink + Zenoh) as JSON in an MCAP file "
        "(Foxglove). Ctrl-C or SIGTERM stops and finishes both files.",
    )  # fmt: skip
    p.add_argument("--out", required=True, type=Path, metavar="FILE.mcap",
                   help="the MCAP file; the tlog goes beside it with the suffix .tlog")  # fmt: skip
    p.add_argument("--force", action="store_true", help="overwrite existing files")
    p.add_argument("--duration", type=float, metavar="S", help="stop after S s of the vehicle's simulation time")
    p.add_argument("--until-disarmed", action="store_true", help="stop when the vehicle disarms")
    p.add_argument("--until-exit", nargs="?", type=float, const=DEFAULT_EXIT_SILENCE_S, metavar="S",
                   help=f"stop when the vehicle has been silent for S s of wall time (default {DEFAULT_EXIT_SILENCE_S:g})")  # fmt: skip
    p.add_argument("--rate", action="append", default=[], metavar="MSG=HZ",
                   help="ask the vehicle to stream MSG at HZ (e.g. LOCAL_POSITION_NED=100); repeatable")  # fmt: skip
    p.add_argument("--flush", type=float, default=DEFAULT_FLUSH_S, metavar="S",
                   help=f"flush both files every S s of wall time (default {DEFAULT_FLUSH_S:g})")  # fmt: skip
    p.add_argument("--json", action="store_true", help="print the final summary as JSON")
    p.set_defaults(run=run_record)
    moved = subparsers.add_parser("report", parents=[common], help="moved: uavm-sitl report RECORDING --out DIR",
                                  description="The report of a recording is `uavm-sitl report RECORDING --out DIR`.")  # fmt: skip
    moved.add_argument("rest", nargs=argparse.REMAINDER)
    for option in ("--out", "--scenario", "--duration", "--run", "--set"):  # the report's own options, in any order
        moved.add_argument(option, help=argparse.SUPPRESS)
    moved.add_argument("--json", action="store_true", help=argparse.SUPPRESS)
    moved.set_defaults(run=_report_moved)


def _report_moved(args: argparse.Namespace) -> int:
    raise UavmError("the report of a recording is `uavm-sitl report RECORDING --out DIR` (it needs the vehicle's model)")


class _Signals:
    """SIGINT/SIGTERM ask the recorder to stop (a second one raises KeyboardInterrupt); restored on exit."""

    def __init__(self, recorder: Recorder) -> None:
        self.recorder = recorder
        self._previous: dict[int, Any] = {}

    def __enter__(self) -> Self:
        for signum in (signal.SIGINT, signal.SIGTERM):
            self._previous[signum] = signal.signal(signum, self._handle)
        return self

    def _handle(self, signum: int, frame: FrameType | None) -> None:
        if self.recorder.stop_reason is not None:
            raise KeyboardInterrupt
        self.recorder.request_stop(signal.Signals(signum).name)

    def __exit__(self, *exc: object) -> None:
        for signum, handler in self._previous.items():
            signal.signal(signum, handler)


def run_record(args: argparse.Namespace) -> int:
    """``uavm-gcs record``: exit 0 once stopped with both files complete; 2 for bad options or no vehicle."""
    from uavm_sitl.contracts.protocol.dialect import load_dialect

    options = options_from_args(args, load_dialect())
    conn = open_mavlink(options.pymavlink_url)

    def say(text: str) -> None:
        print(f"uavm-gcs record: {text}", flush=True)

    try:
        options.mcap.parent.mkdir(parents=True, exist_ok=True)
        metadata = {
            "connect": options.connect,
            "tlog": options.tlog.name,
            "started": datetime.now(UTC).isoformat(timespec="milliseconds"),
            "log_time": "simulation time (ns); each vehicle run continues 1 s after the previous one (uavm.run offset_ns)",
            "publish_time": "wall-clock time of reception (ns since the Unix epoch)",
        }
        writer = RecordingWriter(options.mcap, options.tlog, metadata)
    except OSError as exc:
        conn.close()
        raise UavmError(f"cannot create {options.mcap}: {exc}") from None
    say(f"recording {options.connect} to {options.mcap} (MAVLink also to {options.tlog}); Ctrl-C to stop")
    recorder = Recorder(options, conn, writer, say)
    summary: dict[str, Any] | None = None
    try:
        with _Signals(recorder):
            summary = recorder.run()
    except NoVehicle:
        writer.close()
        options.mcap.unlink(missing_ok=True)
        options.tlog.unlink(missing_ok=True)
        raise
    finally:
        final = summary if summary is not None else recorder.summary()
        writer.close(final)
        conn.close()
    print(json.dumps(summary, indent=2) if options.json else f"uavm-gcs record: {summary_line(summary)}", flush=True)
    return 0
