"""``uavm-gcs monitor``: a live terminal view of the vehicle's MAVLink telemetry and its Zenoh streams.

Three parts, each in its own module:

- :mod:`gcs.monitor_state` -- the state model (pure: messages and batches in, a
  :class:`~gcs.monitor_state.Snapshot` out);
- :mod:`gcs.monitor_view` -- snapshot -> rich renderable;
- this module -- the I/O: a pymavlink connection on ``--connect`` with the
  project's dialect (:class:`MavlinkFeed`), a Zenoh session on the vehicle's
  endpoint (:class:`ZenohFeed`, its own thread; it never blocks the view), the
  loop that feeds the model and refreshes the view at ``--refresh`` Hz of wall
  time, and the ``monitor`` sub-command (:func:`register`).

Behaviour:

- The vehicle is the first non-GCS system whose HEARTBEAT arrives (``--sysid N``: system N,
  where several send, as a fleet's vehicles do to their shared GCS port); none within
  ``--timeout`` wall seconds raises :class:`~gcs.errors.NoVehicle` (exit 2). One monitor
  follows one vehicle: for a fleet, one monitor per system id (docs/fleet.md).
- Once its system id is known the monitor subscribes to ``uavm/<sysid>/**`` at
  :func:`gcs.endpoints.vehicle_zenoh_endpoint` (``--zenoh`` overrides); an
  unreachable endpoint shows as such and is retried every
  :data:`ZENOH_RETRY_S`, the MAVLink part runs on.
- A vehicle that stops sending shows LINK LOST after ``--link-timeout`` wall
  seconds; when it comes back the view resumes (a restarted process is detected
  from ``time_boot_ms`` going back, which resets the counters) and the Zenoh
  subscription is opened anew.
- Zenoh puts wait in ring channels and are reduced to
  :class:`~gcs.monitor_state.ZenohBatch` by the loop (a few microseconds per
  put, whatever the batch size), so the monitor keeps up with every step of a
  vehicle at any speed; one that falls behind loses the oldest puts (shown as
  gaps) rather than slowing the vehicle down.
- The monitor only listens on ``udpin://`` (the vehicle sends there); on
  ``udpout://`` and ``tcpout://`` it sends a HEARTBEAT of type GENERIC once per
  wall second so that the vehicle learns where to answer. It never sends a GCS
  heartbeat, which would arm the vehicle's GCS-link-loss failsafe for when the
  monitor quits.

Options: ``--json`` (one JSON snapshot per refresh, JSON Lines, instead of the
view; schema in :mod:`gcs.monitor_state`), ``--once`` (collect for
``--duration`` s of simulation time, default 1 s, and at most ``--timeout`` wall
seconds, then print one frame), ``--duration S`` (stop after S s of simulation
time, summed over vehicle restarts), ``--no-zenoh``. Ctrl-C ends the monitor
with exit code 0.
"""

from __future__ import annotations

import argparse
import json
import math
import select
import sys
import threading
import time
from collections.abc import Callable
from types import TracebackType
from typing import Any, Self, TextIO

from rich.console import Console
from rich.live import Live

from gcs.endpoints import KEEPALIVE_S, Endpoint, parse_connect, send_keepalive, vehicle_zenoh_endpoint
from gcs.errors import NoVehicle
from gcs.monitor_state import (
    MonitorState,
    Snapshot,
    batch_from_payload,
    snapshot_dict,
)
from gcs.monitor_view import render
from uavm_sitl.contracts.errors import ProtocolError, UavmError
from uavm_sitl.contracts.protocol.zenoh_schema import Kind, key_of

DEFAULT_REFRESH_HZ = 5.0
REFRESH_RANGE_HZ = (1.0, 20.0)
DEFAULT_ONCE_S = 1.0  # s of simulation time --once collects without --duration
ZENOH_RETRY_S = 2.0  # wall s between attempts to reach an unreachable Zenoh endpoint
ZENOH_CONNECT_TIMEOUT_S = 2.0  # wall s one attempt may take
MAX_READ_WAIT_S = 0.05  # wall s the loop waits for MAVLink before it looks at Zenoh and the clock again
MAX_MESSAGES_PER_PASS = 5000  # then the view refreshes anyway
JSON_LOG_LINES = 10
ZENOH_RING_PUTS = 1 << 14  # puts a key's ring channel holds for the loop: ~16 s of a vehicle at any speed (~1 ms a put)


# --- command line -----------------------------------------------------------------------------
def register(subparsers: Any, common: argparse.ArgumentParser) -> None:
    """Add ``monitor`` to ``uavm-gcs``."""
    p = subparsers.add_parser(
        "monitor", parents=[common], help="live view of MAVLink telemetry and the Zenoh streams",
        description="Live terminal view of the vehicle: UAV and end-effector state, contact, PO energies and the "
        "PC's activity, port energies, eta_m, battery, link quality (MAVLink and Zenoh) and the STATUSTEXT log. "
        "Survives the vehicle restarting. Ctrl-C quits (exit 0).",
    )  # fmt: skip
    p.add_argument("--json", action="store_true", help="print one JSON snapshot per refresh (JSON Lines) instead of the view")
    p.add_argument("--once", action="store_true",
                   help=f"collect for --duration (default {DEFAULT_ONCE_S:g} s of simulation time, at most --timeout "
                   "wall seconds), print one frame and exit")  # fmt: skip
    p.add_argument("--duration", type=float, metavar="S", help="stop after S seconds of simulation time")
    p.add_argument("--no-zenoh", action="store_true", help="MAVLink only: do not subscribe to the Zenoh streams")
    p.add_argument("--sysid", type=int, metavar="N",
                   help="follow system N only, where several vehicles send (a fleet's shared GCS port); default: the "
                   "first vehicle heard")  # fmt: skip
    p.add_argument("--refresh", type=float, default=DEFAULT_REFRESH_HZ, metavar="HZ",
                   help=f"refreshes per wall second (default {DEFAULT_REFRESH_HZ:g}, "
                   f"{REFRESH_RANGE_HZ[0]:g}..{REFRESH_RANGE_HZ[1]:g})")  # fmt: skip
    p.add_argument("--link-timeout", type=float, default=3.0, metavar="S",
                   help="wall seconds without a message before the link shows LOST (default 3)")  # fmt: skip
    p.add_argument("--log-lines", type=int, metavar="N",
                   help=f"STATUSTEXT lines shown (default: fit the terminal; {JSON_LOG_LINES} in --json)")  # fmt: skip
    p.set_defaults(run=run)


def _check(args: argparse.Namespace) -> None:
    """UavmError for option values that make no sense (nothing has been opened yet)."""
    if args.duration is not None and not (math.isfinite(args.duration) and args.duration > 0):
        raise UavmError(f"--duration must be a positive number of seconds, got {args.duration}")
    low, high = REFRESH_RANGE_HZ
    if not low <= args.refresh <= high:
        raise UavmError(f"--refresh must be {low:g}..{high:g} Hz, got {args.refresh}")
    if not (math.isfinite(args.link_timeout) and args.link_timeout > 0):
        raise UavmError(f"--link-timeout must be a positive number of seconds, got {args.link_timeout}")
    if args.log_lines is not None and not 0 <= args.log_lines <= 1000:
        raise UavmError(f"--log-lines must be 0..1000, got {args.log_lines}")
    if args.sysid is not None and not 1 <= args.sysid <= 255:
        raise UavmError(f"--sysid must be a MAVLink system id 1..255, got {args.sysid}")


def run(args: argparse.Namespace) -> int:
    """``uavm-gcs monitor``; 0 at the end of --duration/--once and on Ctrl-C, NoVehicle if none is found."""
    _check(args)
    endpoint = parse_connect(args.connect)
    output: _Output = _JsonOutput(sys.stdout, args) if args.json else _RichOutput(Console(), args)
    try:
        with MavlinkFeed(endpoint) as mavlink, ZenohFeed(enabled=not args.no_zenoh, credentials=args.zenoh_auth) as zenoh, output:
            Monitor(args, mavlink, zenoh, output).loop()
    except KeyboardInterrupt:
        pass  # how one leaves a monitor
    return 0


# --- MAVLink ----------------------------------------------------------------------------------
class MavlinkFeed:
    """A pymavlink connection with the project's dialect; :meth:`read` hands each message to a sink."""

    def __init__(self, endpoint: Endpoint) -> None:
        from pymavlink import mavutil

        from uavm_sitl.contracts.protocol.dialect import install_for_mavutil

        self.endpoint = endpoint
        try:
            self.conn = mavutil.mavlink_connection(
                endpoint.pymavlink_url, dialect=install_for_mavutil(), source_system=255, source_component=190
            )
        except OSError as exc:
            raise NoVehicle(f"--connect {endpoint.mavsdk_url}: {exc.strerror or exc}") from None
        self._fd: int | None = getattr(self.conn, "fd", None)
        self._outbound = endpoint.sends_first
        self._last_heartbeat = -math.inf

    def read(self, wait_s: float, sink: Callable[[Any], None]) -> int:
        """Wait up to ``wait_s`` wall seconds for data, then hand every message waiting to ``sink``."""
        if self._fd is not None:
            select.select([self._fd], [], [], max(0.0, wait_s))
        else:  # a transport without a file descriptor: poll
            time.sleep(min(wait_s, 0.01))
        n = 0
        while n < MAX_MESSAGES_PER_PASS:
            try:
                msg = self.conn.recv_msg()
            except OSError:  # e.g. ECONNREFUSED on a connected UDP socket while the vehicle is down
                break
            if msg is None:
                break
            sink(msg)
            n += 1
        return n

    def keepalive(self, now_s: float) -> None:
        """On outbound links, a GENERIC heartbeat once per wall second (the vehicle answers its sender)."""
        if not self._outbound or now_s - self._last_heartbeat < KEEPALIVE_S:
            return
        self._last_heartbeat = now_s
        try:
            send_keepalive(self.conn)
        except OSError:
            pass  # the vehicle is not there (yet): the view says so

    def close(self) -> None:
        self.conn.close()

    def __enter__(self) -> Self:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


# --- Zenoh ------------------------------------------------------------------------------------
class ZenohFeed:
    """One Zenoh session on the vehicle's three keys, (re)opened on a worker thread, drained by the loop.

    :meth:`want` (sysid, endpoint, token) asks for a session; a new token (a new
    boot, a resumed link) opens it anew. Connecting happens on the worker, so
    the loop never waits for an attempt (up to ZENOH_CONNECT_TIMEOUT_S). The
    subscribers put the samples in zenoh ring channels of ZENOH_RING_PUTS puts
    per key, which :meth:`drain` empties on the loop's thread: no Python callback
    per put on Zenoh's threads (about a third less CPU per put, and no GIL
    contention with the loop), and a monitor that falls behind (its output
    blocked) loses the oldest puts, which show as gaps, instead of holding the
    vehicle back (its publishers block on a subscriber that does not read).
    """

    def __init__(self, *, enabled: bool = True, credentials: Any = None,
                 reduce: Callable[[bytes, Kind], Any] = batch_from_payload) -> None:  # fmt: skip
        self.enabled = enabled
        self._reduce = reduce  # one put's payload -> what drain returns (the live 3D view keeps every record)
        self._credentials = credentials  # --zenoh-auth (uavm_sitl.transport.zenoh_security.Credentials) or None
        self._lock = threading.Lock()  # guards everything below but the thread
        self._wake = threading.Event()
        self._want: tuple[int, str, object] | None = None
        self._closed = False
        self._status: tuple[str, str | None, str | None] = ("waiting", None, None) if enabled else ("off", None, None)
        self.decode_errors = 0
        self._session: Any = None
        self._subscribers: list[tuple[Kind, Any]] = []
        self._installed: tuple[int, str, object] | None = None  # the want the subscribers were declared for
        self._thread: threading.Thread | None = None
        if enabled:
            self._thread = threading.Thread(target=self._run, name="monitor-zenoh", daemon=True)
            self._thread.start()

    @property
    def status(self) -> tuple[str, str | None, str | None]:
        """(status, endpoint, error): off, waiting, connecting, connected or unreachable."""
        with self._lock:
            return self._status

    def want(self, sysid: int, endpoint: str, token: object) -> None:
        """Be subscribed to vehicle ``sysid`` at ``endpoint``; a new ``token`` reconnects."""
        if not self.enabled:
            return
        wanted = (sysid, endpoint, token)
        with self._lock:
            if self._want == wanted:
                return
            self._want = wanted
        self._wake.set()

    def drain(self) -> list[Any]:
        """The batches (what ``reduce`` makes of each put) received since the last call, in order per key.

        None while a new want waits for its subscribers: the old session reconnects to
        a restarted vehicle by itself, and what it delivers until the new subscribers
        take over would join the new boot's stream to a later first sample as a gap.
        """
        out: list[Any] = []
        with self._lock:  # the worker swaps subscribers under it
            if self._installed != self._want:
                return out
            for kind, subscriber in self._subscribers:
                while True:
                    try:
                        zsample = subscriber.try_recv()
                    except Exception:
                        break
                    if zsample is None:
                        break
                    try:
                        out.append(self._reduce(zsample.payload.to_bytes(), kind))
                    except ProtocolError:
                        self.decode_errors += 1
        return out

    def _run(self) -> None:
        have: tuple[int, str, object] | None = None
        failed = False
        while True:
            self._wake.wait(ZENOH_RETRY_S if failed else None)
            self._wake.clear()
            with self._lock:
                closed, want = self._closed, self._want
            if closed:
                break
            if want is None or (want == have and not failed):
                continue
            self._disconnect()
            have, failed = want, not self._connect(want)
        self._disconnect()

    def _connect(self, want: tuple[int, str, object]) -> bool:
        import zenoh

        from uavm_sitl.transport.zenoh_client import open_session

        sysid, endpoint, _ = want
        self._set_status("connecting", endpoint, None)
        try:
            session = open_session(endpoint, timeout_s=ZENOH_CONNECT_TIMEOUT_S, credentials=self._credentials)
        except UavmError as exc:
            self._set_status("unreachable", endpoint, _reason(str(exc), endpoint))
            return False
        try:
            subscribers = [(kind, session.declare_subscriber(key_of(kind, sysid), zenoh.handlers.RingChannel(ZENOH_RING_PUTS)))
                           for kind in Kind]  # fmt: skip
        except Exception as exc:
            session.close()
            self._set_status("unreachable", endpoint, str(exc))
            return False
        with self._lock:
            self._session, self._subscribers, self._installed = session, subscribers, want
            self._status = ("connected", endpoint, None)
        return True

    def _disconnect(self) -> None:
        with self._lock:
            session, subscribers = self._session, self._subscribers
            self._session, self._subscribers, self._installed = None, [], None
        for _, subscriber in subscribers:
            try:
                subscriber.undeclare()
            except Exception:
                pass
        if session is not None:
            try:
                session.close()
            except Exception:
                pass

    def _set_status(self, status: str, endpoint: str | None, error: str | None) -> None:
        with self._lock:
            self._status = (status, endpoint, error)

    def close(self) -> None:
        """Undeclare and close (waits for a connection attempt in progress, at most its timeout)."""
        with self._lock:
            self._closed = True
        self._wake.set()
        if self._thread is not None:
            self._thread.join(ZENOH_CONNECT_TIMEOUT_S + 1.0)
        self._disconnect()

    def __enter__(self) -> Self:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def _reason(message: str, endpoint: str) -> str:
    """zenoh's error without the prefix open_session adds and the Rust source location zenoh appends."""
    reason = message.removeprefix(f"zenoh: cannot connect to {endpoint}: ")
    return reason.split(" at /", 1)[0].strip()


# --- output -----------------------------------------------------------------------------------
class _Output:
    """Where frames go: :meth:`frame` per refresh, :meth:`final` once at the end."""

    def frame(self, snapshot: Snapshot) -> None:
        raise NotImplementedError

    def final(self, snapshot: Snapshot) -> None:
        raise NotImplementedError

    def __enter__(self) -> Self:
        return self

    def __exit__(
        self, exc_type: type[BaseException] | None, exc: BaseException | None, tb: TracebackType | None
    ) -> None:
        pass


class _JsonOutput(_Output):
    """JSON Lines: one snapshot per refresh (``--once``: one at the end)."""

    def __init__(self, stream: TextIO, args: argparse.Namespace) -> None:
        self.stream = stream
        self.once = bool(args.once)
        self.log_lines = JSON_LOG_LINES if args.log_lines is None else args.log_lines

    def _write(self, snapshot: Snapshot) -> None:
        data = snapshot_dict(snapshot)
        data["log"] = data["log"][-self.log_lines :] if self.log_lines else []
        self.stream.write(json.dumps(data, separators=(",", ":")) + "\n")
        self.stream.flush()

    def frame(self, snapshot: Snapshot) -> None:
        if not self.once:
            self._write(snapshot)

    def final(self, snapshot: Snapshot) -> None:
        self._write(snapshot)


class _RichOutput(_Output):
    """The rich view, redrawn in place (``--once`` or not a terminal: printed once at the end)."""

    def __init__(self, console: Console, args: argparse.Namespace) -> None:
        self.console = console
        self.live_view = not args.once and console.is_terminal
        self.log_lines: int | None = args.log_lines
        self.live: Live | None = None
        self._fixed_rows: tuple[int, int] | None = None  # (rate rows, rows without the log)

    def _lines(self, snapshot: Snapshot) -> int:
        if self.log_lines is not None:
            return self.log_lines
        if not self.live_view:
            return 8
        rows = len(snapshot.link.rates)
        if self._fixed_rows is None or self._fixed_rows[0] != rows:  # measured again when a message type appears
            height = len(self.console.render_lines(render(snapshot, 0), self.console.options, pad=False))
            self._fixed_rows = (rows, height)
        return max(3, self.console.size.height - self._fixed_rows[1] - 1)

    def __enter__(self) -> Self:
        if self.live_view:
            self.live = Live(console=self.console, auto_refresh=False, transient=False, vertical_overflow="crop")
            self.live.start()
        return self

    def frame(self, snapshot: Snapshot) -> None:
        if self.live is not None:
            self.live.update(render(snapshot, self._lines(snapshot)), refresh=True)

    def final(self, snapshot: Snapshot) -> None:
        if self.live is not None:
            self.live.update(render(snapshot, self._lines(snapshot)), refresh=True)
        else:
            self.console.print(render(snapshot, self._lines(snapshot)))

    def __exit__(
        self, exc_type: type[BaseException] | None, exc: BaseException | None, tb: TracebackType | None
    ) -> None:
        if self.live is not None:
            self.live.stop()


# --- the loop ---------------------------------------------------------------------------------
class Monitor:
    """Feeds the state model from both feeds and refreshes the output until done."""

    def __init__(self, args: argparse.Namespace, mavlink: MavlinkFeed, zenoh: ZenohFeed, output: _Output) -> None:
        self.args = args
        self.mavlink, self.zenoh, self.output = mavlink, zenoh, output
        self.state = MonitorState(link_timeout_s=args.link_timeout, follow_sysid=args.sysid)
        self._t0 = time.monotonic()
        self.period_s = 1.0 / args.refresh
        self.duration_s: float | None = args.duration if args.duration is not None else DEFAULT_ONCE_S if args.once else None
        self._found_wall: float | None = None
        self._zenoh_token: tuple[int, int] | None = None

    def wall(self) -> float:
        """Wall seconds since the monitor started."""
        return time.monotonic() - self._t0

    def loop(self) -> None:
        """Run until --duration/--once is done (or Ctrl-C: the last frame is shown, then KeyboardInterrupt goes on)."""
        try:
            self._loop()
        except KeyboardInterrupt:
            if self.state.sysid is not None:
                self.output.final(self.state.snapshot(self.wall()))
            raise

    def _loop(self) -> None:
        state = self.state
        next_frame = 0.0
        while True:
            now = self.wall()
            self.mavlink.keepalive(now)
            self.mavlink.read(min(MAX_READ_WAIT_S, max(0.0, next_frame - now)), self._feed)
            now = self.wall()
            if state.sysid is None:
                if now > self.args.timeout:
                    which = "vehicle" if self.args.sysid is None else f"system {self.args.sysid}"
                    raise NoVehicle(f"no {which} heartbeat on {self.mavlink.endpoint.mavsdk_url} within {self.args.timeout:g} s")
            elif self._found_wall is None:
                self._found_wall = now
            self._pump_zenoh(now)
            state.tick(now)
            done = self._done(now)
            if done or now >= next_frame:
                snapshot = state.snapshot(now)
                if done:
                    self.output.final(snapshot)
                    return
                self.output.frame(snapshot)
                next_frame = max(next_frame + self.period_s, now)

    def _feed(self, msg: Any) -> None:
        self.state.feed_mavlink(msg, self.wall())

    def _pump_zenoh(self, now: float) -> None:
        state, zenoh = self.state, self.zenoh
        if state.sysid is not None and state.link_status == "ok":
            token = (state.boot, state.link_losses)  # a new boot or a resumed link: subscribe anew
            if token != self._zenoh_token:
                self._zenoh_token = token
                zenoh.want(state.sysid, vehicle_zenoh_endpoint(state.sysid, self.args.zenoh), token)
        for batch in zenoh.drain():
            state.feed_zenoh(batch, now)
        status, endpoint, error = zenoh.status
        state.set_zenoh_status(status, endpoint, error, zenoh.decode_errors)

    def _done(self, now: float) -> bool:
        if self._found_wall is None:
            return False
        if self.duration_s is not None and self.state.sim_elapsed_s >= self.duration_s:
            return True
        return bool(self.args.once) and now - self._found_wall > self.args.timeout
