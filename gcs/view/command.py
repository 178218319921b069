"""``uavm-gcs view``: the vehicle in 3D, live, or a recorded ``.rrd``, in the Rerun viewer.

- ``uavm-gcs view [--env wall]`` -- a running vehicle (``--connect``, its Zenoh endpoint or
  ``--zenoh``) streamed to the native Rerun viewer; ``--web [PORT]`` serves the web viewer
  instead (default port 9090, 0 a free one) for a browser on this or another machine (a
  headless one). The scene is drawn at ``--rate`` Hz of wall time, the time series keep every
  control step (:mod:`gcs.view.live`).
- ``uavm-gcs view FILE.rrd [--web [PORT]]`` -- a recording written by the offline writers.
- ``--screenshot PNG`` -- the web viewer rendered by headless Chromium into PNG
  (:mod:`gcs.view.browser`), after ``--duration`` of a live vehicle or once a file is loaded; then exit.
- ``--json`` -- at the end, what the view received as JSON on stdout (records per Zenoh key,
  lost records, poses drawn): ``uavm-sitl bench --vehicle-view`` reads it.

Errors (one line on stderr, exit 2, nothing started): the Rerun SDK missing (the ``view`` extra:
the line says what to install), a ``--web`` or ``--grpc-port`` port in use, no display for the
native viewer, a missing or non-Rerun file, no vehicle within ``--timeout``. A vehicle without
Zenoh is shown from its MAVLink telemetry, with a notice. Ctrl-C (or SIGTERM) ends the view (exit 0).

Rerun is imported only here, when the command runs: ``uavm-gcs --help`` and the other
commands never load it.
"""

from __future__ import annotations

import argparse
import json
import math
import signal
import sys
import threading
from pathlib import Path
from types import FrameType
from typing import Any

from uavm_sitl.contracts.errors import UavmError

ENVIRONMENTS = ("none", "wall", "springs")
RRD_MAGIC = b"RRF2"
APPLICATION_ID = "uavm-sitl"
DEFAULT_RATE_HZ = 30.0  # the 3D scene's updates per wall second
RATE_RANGE_HZ = (1.0, 60.0)


def _port(text: str) -> int:
    try:
        port = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a TCP port: {text!r}") from None
    if not 0 <= port <= 65535:
        raise argparse.ArgumentTypeError(f"a TCP port is 0..65535, got {port}")
    return port


def _size(text: str) -> tuple[int, int]:
    try:
        w, h = (int(v) for v in text.lower().split("x"))
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected WIDTHxHEIGHT, e.g. 1280x720, got {text!r}") from None
    if not (320 <= w <= 4096 and 240 <= h <= 4096):
        raise argparse.ArgumentTypeError(f"--size must be 320..4096 x 240..4096 pixels, got {text}")
    return w, h


def register(subparsers: Any, common: argparse.ArgumentParser) -> None:
    """Add ``view`` to ``uavm-gcs``."""
    from gcs.view.viewer import DEFAULT_WEB_PORT

    p = subparsers.add_parser(
        "view", parents=[common], help="the vehicle in 3D (Rerun), live or from an .rrd file",
        description="Stream a running vehicle (MAVLink and Zenoh) to the Rerun viewer: the 3D scene at the display "
        "rate, the time series with every control step. The native viewer opens where a display exists; --web serves "
        "the web viewer for a browser (a headless machine). With FILE.rrd, show that recording. Ctrl-C quits.",
    )  # fmt: skip
    p.add_argument("file", nargs="?", type=Path, metavar="FILE.rrd", help="a recording to show instead of a live vehicle")
    p.add_argument("--web", nargs="?", type=_port, const=DEFAULT_WEB_PORT, default=None, metavar="PORT",
                   help=f"serve the web viewer on PORT (default {DEFAULT_WEB_PORT}; 0: a free port) instead of the "
                   "native viewer, and print its URL")  # fmt: skip
    p.add_argument("--grpc-port", type=_port, default=None, metavar="PORT",
                   help="with --web, the port of the data server the browser connects to (default 9876, or a free one)")
    p.add_argument("--env", choices=ENVIRONMENTS, default="none", help="the vehicle's environment, drawn (default none)")
    p.add_argument("--wall-x", type=float, default=None, metavar="M", help="the wall plane x (m, {g}; default ENV_WALL_X)")
    p.add_argument("--rate", type=float, default=DEFAULT_RATE_HZ, metavar="HZ",
                   help=f"3D scene updates per wall second (default {DEFAULT_RATE_HZ:g}, {RATE_RANGE_HZ[0]:g}.."
                   f"{RATE_RANGE_HZ[1]:g}); the time series keep every step")  # fmt: skip
    p.add_argument("--duration", type=float, metavar="S", help="stop after S seconds of simulation time")
    p.add_argument("--no-zenoh", action="store_true", help="MAVLink only: do not subscribe to the Zenoh streams")
    p.add_argument("--memory-limit", default="1GiB", metavar="SIZE",
                   help="data kept for viewers (the web viewer's server; the native viewer's limit), e.g. 2GiB or 25%% "
                   "(default 1GiB); beyond it the oldest data goes")  # fmt: skip
    p.add_argument("--screenshot", type=Path, metavar="PNG",
                   help="render the web viewer in headless Chromium into PNG and exit (live: after --duration)")
    p.add_argument("--size", type=_size, default=(1280, 720), metavar="WxH", help="--screenshot size (default 1280x720)")
    p.add_argument("--json", action="store_true", help="at the end, print what was received as JSON")
    p.set_defaults(run=run)


def _check(args: argparse.Namespace) -> None:
    """UavmError for option values that make no sense (nothing has been opened yet)."""
    low, high = RATE_RANGE_HZ
    if not low <= args.rate <= high:
        raise UavmError(f"--rate must be {low:g}..{high:g} Hz, got {args.rate}")
    if args.duration is not None and not (math.isfinite(args.duration) and args.duration > 0):
        raise UavmError(f"--duration must be a positive number of seconds, got {args.duration}")
    if args.wall_x is not None and not math.isfinite(args.wall_x):
        raise UavmError(f"--wall-x must be a number of metres, got {args.wall_x}")
    if args.file is not None:
        _check_rrd(args.file)
    elif args.screenshot is not None and args.duration is None:
        raise UavmError("--screenshot of a live vehicle needs --duration S (the screenshot is taken at its end)")
    if args.screenshot is not None and args.screenshot.suffix.lower() != ".png":
        raise UavmError(f"--screenshot {args.screenshot}: the file must end in .png")


def _check_rrd(path: Path) -> None:
    try:
        with path.open("rb") as f:
            magic = f.read(len(RRD_MAGIC))
    except OSError as exc:
        raise UavmError(f"{path}: {exc.strerror or exc}") from None
    if magic != RRD_MAGIC:
        raise UavmError(f"{path}: not a Rerun recording (.rrd)")


def _terminate(signum: int, frame: FrameType | None) -> None:
    raise KeyboardInterrupt  # SIGTERM ends the view as Ctrl-C does: the last batch is sent


def _note(text: str) -> None:
    print(f"uavm-gcs view: {text}", file=sys.stderr, flush=True)


def run(args: argparse.Namespace) -> int:
    """``uavm-gcs view``; 0 at the end of --duration, after --screenshot, on Ctrl-C."""
    _check(args)
    from gcs.view.viewer import import_rerun

    rr = import_rerun()  # the one line to install it, before anything opens
    web = args.web if args.web is not None else (0 if args.screenshot is not None else None)
    rec = rr.RecordingStream(APPLICATION_ID)
    previous = signal.signal(signal.SIGTERM, _terminate) if threading.current_thread() is threading.main_thread() else None
    try:
        url = _open_viewer(rec, web, args)
        summary = _show_file(rec, args, url) if args.file is not None else _show_live(rec, args, url)
        rec.flush()
        if args.screenshot is not None:
            from gcs.view.browser import screenshot

            width, height = args.size
            screenshot(url, args.screenshot, width=width, height=height)  # type: ignore[arg-type]
            _note(f"wrote {args.screenshot} ({width}x{height})")
        elif web is not None and args.file is not None:
            _wait_for_interrupt()
    finally:
        if previous is not None:
            signal.signal(signal.SIGTERM, previous)
    if args.json:
        print(json.dumps(summary))
    return 0


def _open_viewer(rec: Any, web: int | None, args: argparse.Namespace) -> str | None:
    from gcs.view.viewer import serve_web, spawn_native

    if web is None:
        spawn_native(rec, args.memory_limit)
        return None
    url = serve_web(rec, web, args.grpc_port, args.memory_limit)
    _note(f"web viewer at {url} (Ctrl-C quits)")
    return url


def _show_file(rec: Any, args: argparse.Namespace, url: str | None) -> dict[str, Any]:
    rec.log_file_from_path(args.file)
    _note(f"showing {args.file}")
    return {"file": str(args.file)}


def _wait_for_interrupt() -> None:
    try:
        threading.Event().wait()
    except KeyboardInterrupt:
        pass


def _show_live(rec: Any, args: argparse.Namespace, url: str | None) -> dict[str, Any]:
    from gcs.endpoints import parse_connect
    from gcs.monitor import MavlinkFeed, ZenohFeed
    from gcs.view.live import LiveView, reduce_put
    from gcs.view.scene import Scene

    scene = Scene.from_description(args.env, wall_x=args.wall_x)  # the layout follows the data (LiveView)
    scene.log_static(rec)
    endpoint = parse_connect(args.connect)
    with MavlinkFeed(endpoint) as mavlink, ZenohFeed(enabled=not args.no_zenoh, credentials=args.zenoh_auth,
                                                     reduce=reduce_put) as zenoh:  # fmt: skip
        view = LiveView(rec, scene, mavlink, zenoh, zenoh_override=getattr(args, "zenoh", None), rate_hz=args.rate,
                        notice=_note)
        _note(f"waiting for the vehicle at {endpoint.mavsdk_url}")
        view.run(args.duration, args.timeout)
    summary = view.summary()
    lost = summary["zenoh_lost"]
    state = summary["zenoh"]["state"]
    _note(f"{summary['sim_seconds']} s of simulation time: {summary['poses_drawn']} poses drawn, "
          f"{state['received']} state records from Zenoh, {lost} Zenoh records lost")  # fmt: skip
    return summary
