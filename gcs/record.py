"""``uavm-gcs record``: MAVLink + Zenoh into an MCAP file and a tlog.

``uavm-gcs record --out flight.mcap [--duration S] [--until-disarmed] [--until-exit [S]]
[--rate MSG=HZ ...] [--flush S] [--force] [--json]`` listens on ``--connect`` (default
``udpin://0.0.0.0:14540``, the API link of instance 0; ``udpin://0.0.0.0:14550`` is
the GCS link, where a recorder leaves the API link to MAVSDK) with the project's
MAVLink dialect, so ``UAVM_*`` messages decode. It is passive: it sends nothing
unless ``--rate`` asks the vehicle for a message rate (MAV_CMD_SET_MESSAGE_INTERVAL,
sent again after each vehicle restart). The first HEARTBEAT of an autopilot gives the
vehicle's system id, and with it its Zenoh endpoint (``--zenoh`` overrides it), where
the recorder subscribes to ``uavm/<sysid>/**``. What goes where: :mod:`gcs.recording`.

It prints where it records, one line when the vehicle is found and when the Zenoh
samples arrive steadily (``zenoh: receiving ... from seq N``, printed 100 samples
after the join: from then on every step is recorded), one per vehicle
restart, and at the end a one-line summary (``--json``: the summary as JSON):
simulated seconds recorded, MAVLink messages, Zenoh samples per key and the
samples dropped (gaps in the sequence numbers; samples before the recorder joined
are not counted as dropped, the ``joined`` seq says where it joined, and a gap in
the first 100 samples after a join, zenoh settling the new subscription, is counted
apart as ``join_skipped``).

Stops: Ctrl-C or SIGTERM (the normal way: exit code 0, both files complete; a
second Ctrl-C aborts, the files are still closed), ``--duration S`` (S seconds of
the vehicle's simulation time, its ``time_boot_ms``, summed over restarts; the
recorder then waits up to 1 s of wall time for the Zenoh samples of the same
span), ``--until-disarmed`` (the vehicle's HEARTBEAT goes from armed to disarmed),
``--until-exit [S]`` (no MAVLink for S wall seconds, default 2, once the vehicle was
seen). No vehicle heartbeat within ``--timeout``: exit 2 and nothing is left behind.

A vehicle silent for 3 s of wall time (killed, unplugged) is reported once on stderr
("lost the vehicle"), and both files are flushed at that moment; the recorder keeps
recording, so a vehicle that comes back is recorded too ("heard again"), and the
summary counts the losses (``link_losses``).

The vehicle may restart while recording: its clock going back (or a Zenoh sequence
number going back) starts a new run, the Zenoh subscription is renewed at once, and
log time continues (see :mod:`gcs.recording`).

Cost, measured on the project's 2-core machine: the recorder takes about 0.15 CPU
seconds per simulated second when the vehicle batches its Zenoh samples (``--speed``
5 and more) and 0.35 at 1x (a Python callback per sample and key, of which a bare
zenoh subscriber costs 0.16); files grow by about 15 MB (MCAP) and 0.8 MB (tlog) per
simulated minute. The vehicle's Zenoh publishers block rather than drop, so a
recorder that cannot keep up slows the simulation down instead of losing samples.
Memory is bounded over a long recording (about 100 MiB resident; +0.7 to +5.7 % over
one-hour soaks at ``--speed max``, see the README): at most
:data:`INBOX_LIMIT` items wait for the writer (:class:`Inbox`), the MCAP summary's
chunk index grows by ~1 MiB per simulated hour at ``--speed max``
(:mod:`gcs.mcap_index`), and the C heap freed by the writer and the link threads
goes back to the OS after each flush (:func:`release_free_memory`).

The report of a recording (figures, metrics.json) needs the vehicle's model, so it is an
orchestration command: ``uavm-sitl report RECORDING --out DIR``; ``uavm-gcs report`` says so.
"""

from __future__ import annotations

import argparse
import collections
import ctypes
import json
import math
import queue
import signal
import socket
import sys
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from datetime import UTC, datetime
from pathlib import Path
from types import FrameType
from typing import Any, Self

from gcs.endpoints import parse_connect, vehicle_zenoh_endpoint
from gcs.errors import LINK_LOSS_S, NoVehicle
from gcs.recording import (
    JOIN_SETTLE_SAMPLES,
    META_RUN,
    MavlinkClock,
    RecordingWriter,
    SeqTracker,
    Timeline,
    zenoh_topic,
)
from uavm_sitl.contracts.errors import UavmError

DEFAULT_FLUSH_S = 1.0
DEFAULT_EXIT_SILENCE_S = 2.0
#: After --duration is reached, wait this long (wall) for the Zenoh samples of the recorded span.
ZENOH_CATCH_UP_S = 1.0
#: Items waiting to be written before the Zenoh subscriber holds the vehicle back (``--zenoh-delivery block``;
#: with the default ``drop`` the vehicle drops what the recorder has no room for, counted as dropped):
#: ~1 MiB of samples, 0.2 s of wall time at --speed max (see :class:`Inbox`).
INBOX_LIMIT = 2_000
#: The writer takes this many items at a time (its memory comes on top of the inbox's).
TAKE_ITEMS = 256
#: Items written between two looks at the flush timer and the stops during a long backlog.
BURST_ITEMS = 5_000
#: An idle writer is woken once this many items are queued ...
WAKE_ITEMS = 64
POLL_S = 0.01  # ... or after this long (wall s), for the flush timer and the stops
ZENOH_RETRY_S = 2.0
UDP_RECEIVE_BUFFER = 8 << 20  # bytes: room for seconds of telemetry at --speed max while the writer is busy
RECORDER_SYSID, RECORDER_COMPID = 255, 190
MAV_AUTOPILOT_INVALID, MAV_TYPE_GCS, MAV_MODE_FLAG_SAFETY_ARMED = 8, 6, 128
MAV_CMD_SET_MESSAGE_INTERVAL = 511

_MAV, _ZENOH, _NOTE = 0, 1, 2  # kinds of inbox items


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


# --- options ------------------------------------------------------------------------------
@dataclass(frozen=True)
class RecordOptions:
    """``record``'s command line, validated."""

    mcap: Path
    tlog: Path
    connect: str
    pymavlink_url: str
    timeout_s: float
    zenoh: str | None = None
    zenoh_credentials: Any = field(default=None, repr=False)  # --zenoh-auth (zenoh_security.Credentials)
    duration_s: float | None = None
    until_disarmed: bool = False
    until_exit_s: float | None = None
    rates: dict[int, float] = field(default_factory=dict)  # message id -> Hz
    flush_s: float = DEFAULT_FLUSH_S
    json: bool = False


def output_paths(out: Path, force: bool) -> tuple[Path, Path]:
    """(mcap, tlog) for ``--out``; UavmError if the name is not .mcap or a file exists (without ``force``)."""
    if out.suffix.lower() != ".mcap":
        raise UavmError(f"--out {out}: the recording is an MCAP file, give it the suffix .mcap (the .tlog goes beside it)")
    tlog = out.with_suffix(".tlog")
    for path in (out, tlog):
        if path.is_dir():
            raise UavmError(f"--out: {path} is a directory")
        if path.exists() and not force:
            raise UavmError(f"{path} exists; use --force to overwrite it")
    return out, tlog


def parse_rates(items: list[str], dialect: Any) -> dict[int, float]:
    """``MSG=HZ`` items as {message id: Hz}; UavmError for an unknown message or a rate that is not > 0."""
    rates: dict[int, float] = {}
    for item in items:
        name, sep, value = item.partition("=")
        msg_id = getattr(dialect, f"MAVLINK_MSG_ID_{name.strip().upper()}", None) if sep else None
        if msg_id is None:
            raise UavmError(f"--rate {item!r}: expected MSG=HZ with a MAVLink message name, e.g. ATTITUDE=100")
        try:
            hz = float(value)
        except ValueError:
            hz = math.nan
        if not (math.isfinite(hz) and hz > 0):
            raise UavmError(f"--rate {item!r}: the rate must be a number of Hz > 0")
        rates[int(msg_id)] = hz
    return rates


def options_from_args(args: argparse.Namespace, dialect: Any) -> RecordOptions:
    endpoint = parse_connect(args.connect)
    for name, value in (("--duration", args.duration), ("--until-exit", args.until_exit), ("--flush", args.flush)):
        if value is not None and not (math.isfinite(value) and value > 0):
            raise UavmError(f"{name} must be a positive number of seconds, got {value:g}")
    mcap, tlog = output_paths(args.out, args.force)
    return RecordOptions(
        mcap=mcap,
        tlog=tlog,
        connect=endpoint.mavsdk_url,
        pymavlink_url=endpoint.pymavlink_url,
        timeout_s=args.timeout,
        zenoh=args.zenoh,
        zenoh_credentials=getattr(args, "zenoh_auth", None),
        duration_s=args.duration,
        until_disarmed=args.until_disarmed,
        until_exit_s=args.until_exit,
        rates=parse_rates(args.rate, dialect),
        flush_s=args.flush,
        json=args.json,
    )


# --- threads that feed the writer ----------------------------------------------------------
class Inbox:
    """What the link threads hand to the writing thread, in arrival order, with the Zenoh part bounded.

    The writer falls behind now and then (another process takes the CPU, a full
    garbage collection, a chunk compressed): whatever waits here then is memory
    that CPython keeps for the rest of the run (its small-object arenas are
    freed only when empty; a sample's item is ~540 bytes, and one backlog of
    10,500 items in the one-hour soak left the arenas 2 MiB larger for good), so
    the largest backlog yet sets the recorder's size. Hence a Zenoh callback waits
    (:meth:`put_zenoh`) while ``limit`` items are queued: the vehicle's reliable
    BLOCK publishers then wait for the recorder, which slows the simulation
    instead of losing samples. MAVLink arrives over UDP and cannot be held back
    (the socket would drop it), so :meth:`put` never waits; it is a small
    share of the items (~1 in 10 at ``--speed max``).

    The writer takes batches (:meth:`take`) and, when there is nothing, waits
    (:meth:`wait`) until ``wake_items`` are queued or ``timeout_s`` passed:
    at 1 kHz of single-sample puts, waking the writer per item would cost more
    than writing the items. After :meth:`close` nothing waits any more.
    """

    def __init__(self, limit: int = INBOX_LIMIT, wake_items: int = WAKE_ITEMS) -> None:
        if not 1 <= wake_items <= limit:
            raise ValueError(f"need 1 <= wake_items <= limit, got {wake_items} and {limit}")
        self.limit, self.wake_items = limit, wake_items
        self._items: collections.deque[tuple[Any, ...]] = collections.deque()
        self._lock = threading.Lock()
        self._not_full = threading.Condition(self._lock)  # a Zenoh callback waits on it
        self._ready = threading.Condition(self._lock)  # the writer waits on it
        self._writer_waiting = False
        self.producers_waiting = 0  # Zenoh callbacks held back right now
        self.closed = False

    def __len__(self) -> int:
        return len(self._items)

    def put(self, item: tuple[Any, ...]) -> None:
        """Queue ``item`` now (MAVLink, notes): never waits."""
        with self._lock:
            self._append(item)

    def put_zenoh(self, item: tuple[Any, ...]) -> None:
        """Queue ``item`` once fewer than ``limit`` are queued (or the inbox is closed)."""
        with self._lock:
            while len(self._items) >= self.limit and not self.closed:
                self.producers_waiting += 1
                try:
                    self._not_full.wait()
                finally:
                    self.producers_waiting -= 1
            self._append(item)

    def _append(self, item: tuple[Any, ...]) -> None:  # with the lock held
        self._items.append(item)
        if self._writer_waiting and len(self._items) >= self.wake_items:
            self._ready.notify()

    def take(self, max_items: int) -> list[tuple[Any, ...]]:
        """Up to ``max_items`` of the oldest items (none: an empty list), making room for waiting callbacks."""
        with self._lock:
            pop = self._items.popleft
            batch = [pop() for _ in range(min(max_items, len(self._items)))]
            if batch and self.producers_waiting:
                self._not_full.notify_all()
        return batch

    def wait(self, timeout_s: float) -> None:
        """Return once ``wake_items`` are queued, the inbox is closed, or after ``timeout_s`` (wall s)."""
        with self._lock:
            if len(self._items) >= self.wake_items or self.closed:
                return
            self._writer_waiting = True
            try:
                self._ready.wait(timeout_s)
            finally:
                self._writer_waiting = False

    def close(self) -> None:
        """From now on nothing waits: held-back callbacks queue their items, and so does every later put."""
        with self._lock:
            self.closed = True
            self._not_full.notify_all()
            self._ready.notify_all()


class MavlinkReader(threading.Thread):
    """Receives every MAVLink message on the connection; sends what :meth:`send` queued (the link's only user)."""

    def __init__(self, conn: Any, inbox: Inbox) -> None:
        super().__init__(name="uavm-record-mavlink", daemon=True)
        self.conn, self.inbox = conn, inbox
        self.stopping = threading.Event()
        #: system id -> monotonic s of its latest message *received* (the writer may lag behind under load)
        self.heard: dict[int, float] = {}
        self._outgoing: queue.Queue[Callable[[Any], None]] = queue.Queue()

    def send(self, action: Callable[[Any], None]) -> None:
        self._outgoing.put(action)

    def run(self) -> None:
        conn, put = self.conn, self.inbox.put
        while not self.stopping.is_set():
            try:
                msg = conn.recv_match(blocking=True, timeout=0.1)
            except OSError as exc:  # e.g. ICMP port unreachable after a send
                put((_NOTE, f"mavlink: {exc}", True))
                continue
            if msg is not None and msg.get_type() != "BAD_DATA":
                self.heard[msg.get_srcSystem()] = time.monotonic()
                put((_MAV, time.time_ns(), msg))
            while not self._outgoing.empty():
                try:
                    self._outgoing.get_nowait()(conn)
                except OSError as exc:
                    put((_NOTE, f"mavlink: cannot send: {exc}", True))

    def stop(self) -> None:
        self.stopping.set()
        self.join(timeout=2.0)


class ZenohFeed:
    """The Zenoh subscription to one vehicle, (re)opened off the writing thread, retried until it works.

    Samples go to the inbox tagged with the subscription's generation, so the
    writer can tell a renewed subscription's samples from the old ones.
    """

    def __init__(self, inbox: Inbox, credentials: Any = None) -> None:
        self.inbox = inbox
        self._credentials = credentials  # --zenoh-auth, or None
        self.generation = 0
        self._lock = threading.Lock()
        self._subscription: Any = None
        self._wanted: tuple[str, int, int] | None = None  # (endpoint, sysid, generation)
        self._wake = threading.Event()
        self._closed = False
        self._thread = threading.Thread(target=self._run, name="uavm-record-zenoh", daemon=True)
        self._thread.start()

    def subscribe(self, endpoint: str, sysid: int) -> int:
        """(Re)subscribe to vehicle ``sysid`` at ``endpoint``; returns the new generation."""
        with self._lock:
            self.generation += 1
            self._wanted = (endpoint, sysid, self.generation)
        self._wake.set()
        return self.generation

    def _run(self) -> None:
        from uavm_sitl.transport.zenoh_client import subscribe

        warned: set[int] = set()
        while True:
            self._wake.wait(ZENOH_RETRY_S)
            self._wake.clear()
            with self._lock:
                if self._closed:
                    return
                wanted = self._wanted
            if wanted is None:
                continue
            endpoint, sysid, generation = wanted
            self._close_subscription()

            def on_sample(sample: Any, _g: int = generation, _s: int = sysid, _put: Any = self.inbox.put_zenoh) -> None:
                _put((_ZENOH, time.time_ns(), _g, _s, sample))

            def on_error(key: str, exc: Exception) -> None:
                self.inbox.put((_NOTE, f"zenoh: undecodable payload on {key}: {exc}", True))

            try:
                subscription = subscribe(endpoint, sysid, on_sample, on_error=on_error, credentials=self._credentials)
            except UavmError as exc:
                if generation not in warned:
                    warned.add(generation)
                    self.inbox.put((_NOTE, f"{exc}; recording MAVLink only, retrying every {ZENOH_RETRY_S:g} s", True))
                continue  # the wait above retries
            with self._lock:
                if self._closed or self._wanted != wanted:  # closed or superseded meanwhile
                    subscription.close()
                    continue
                self._subscription, self._wanted = subscription, None
            self.inbox.put((_NOTE, f"zenoh: subscribed to uavm/{sysid}/** at {endpoint}", False))

    def _close_subscription(self) -> None:
        with self._lock:
            subscription, self._subscription = self._subscription, None
        if subscription is not None:
            subscription.close()

    def close(self) -> None:
        with self._lock:
            self._closed = True
        self._wake.set()
        self._thread.join(timeout=10.0)
        self._close_subscription()


# --- the writing thread --------------------------------------------------------------------
@dataclass
class ArmingWatch:
    """``--until-disarmed``: true once a HEARTBEAT says disarmed after one said armed."""

    armed_seen: bool = False
    disarmed_after_armed: bool = False

    def update(self, base_mode: int) -> bool:
        if base_mode & MAV_MODE_FLAG_SAFETY_ARMED:
            self.armed_seen = True
        elif self.armed_seen:
            self.disarmed_after_armed = True
        return self.disarmed_after_armed


@dataclass
class _VehicleState:
    sysid: int | None = None
    zenoh_endpoint: str | None = None
    arming: ArmingWatch = field(default_factory=ArmingWatch)
    last_mav_wall: float = 0.0  # monotonic s of the latest message from the vehicle
    mavlink_types: set[str] = field(default_factory=set)
    mavlink_count: int = 0
    lost: bool = False  # silent for LINK_LOSS_S: reported once, until it is heard again
    losses: int = 0


class Recorder:
    """Writes what the link threads receive; :meth:`run` returns the summary once a stop condition holds."""

    def __init__(self, options: RecordOptions, conn: Any, writer: RecordingWriter, out: Callable[[str], None]) -> None:
        self.options, self.conn, self.writer, self.say = options, conn, writer, out
        self.inbox = Inbox()
        self.reader = MavlinkReader(conn, self.inbox)
        self.zenoh = ZenohFeed(self.inbox, options.zenoh_credentials)
        self.timeline = Timeline()
        self.clock = MavlinkClock()
        self.trackers: dict[str, SeqTracker] = {}
        self.vehicle = _VehicleState()
        self.stop_reason: str | None = None
        self._duration_reached_at: float | None = None
        self._stop_at: tuple[int, int] | None = None  # (run, time_boot_ms) where --duration was reached

    # --- stop conditions
    def request_stop(self, reason: str) -> None:
        if self.stop_reason is None:
            self.stop_reason = reason

    def _check_stops(self, now: float) -> None:
        o, v = self.options, self.vehicle
        if self._duration_reached(now):
            assert self._duration_reached_at is not None
            if self._zenoh_caught_up() or now - self._duration_reached_at >= ZENOH_CATCH_UP_S:
                self.request_stop(f"{o.duration_s:g} s of simulation time recorded")
        if o.until_disarmed and v.arming.disarmed_after_armed:
            self.request_stop("the vehicle disarmed")
        if o.until_exit_s is not None and v.sysid is not None and self._silent_s(now) >= o.until_exit_s:
            self.request_stop(f"the vehicle has been silent for {o.until_exit_s:g} s")
        self._check_link(now)

    def _duration_reached(self, now: float) -> bool:
        """Whether --duration is recorded; the first time, nothing later than this is recorded any more."""
        limit_s = self.options.duration_s
        if limit_s is None or self.clock.recorded_ms < limit_s * 1000.0:
            return False
        if self._duration_reached_at is None:  # record nothing later than this; wait for Zenoh to get here
            self._duration_reached_at, self._stop_at = now, (self.clock.run, self.clock.latest_ms or 0)
        return True

    def _silent_s(self, now: float) -> float:
        """Wall seconds since the vehicle's latest message was received (not written: the writer may lag)."""
        v = self.vehicle
        heard = self.reader.heard.get(v.sysid, 0.0) if v.sysid is not None else 0.0
        return now - max(v.last_mav_wall, heard)

    def _check_link(self, now: float) -> None:
        """Report a vehicle silent for LINK_LOSS_S wall seconds (killed, unplugged) once; flush what was recorded."""
        v = self.vehicle
        if v.sysid is None or v.lost or self._silent_s(now) < LINK_LOSS_S:
            return
        v.lost, v.losses = True, v.losses + 1
        self._flush()  # everything up to the loss is on disk now, whatever happens next
        print(f"uavm-gcs record: lost the vehicle: no MAVLink for {LINK_LOSS_S:g} s of wall time;"
              " the recording so far is flushed, still recording", file=sys.stderr, flush=True)  # fmt: skip

    def _zenoh_caught_up(self) -> bool:
        """Every key of the current run has samples up to the stop time (or there is no Zenoh part)."""
        assert self._stop_at is not None
        run, stop_ms = self._stop_at
        trackers = [t for t in self.trackers.values() if t.run == run]
        if not trackers:
            return not self.trackers
        return all(t.latest_t is not None and _sample_ms(t.latest_t) >= stop_ms for t in trackers)

    def _beyond_stop(self, run: int, t_ms: float) -> bool:
        return self._stop_at is not None and (run, t_ms) > self._stop_at

    # --- the loop
    def run(self) -> dict[str, Any]:
        self.reader.start()
        started = time.monotonic()
        last_flush = started
        try:
            while self.stop_reason is None:
                if not self._write_some(BURST_ITEMS):  # then flush and check the stops, also during a backlog
                    self.inbox.wait(POLL_S)
                now = time.monotonic()
                if self.vehicle.sysid is None and now - started > self.options.timeout_s:
                    raise NoVehicle(
                        f"no vehicle heartbeat on {self.options.connect} within {self.options.timeout_s:g} s"
                    )
                if now - last_flush >= self.options.flush_s:
                    self._flush()
                    last_flush = now
                self._check_stops(now)
            self._catch_up_zenoh()
        finally:
            self.inbox.close()
            self.zenoh.close()
            self.reader.stop()
            self._drain()
        return self.summary()

    def _write_some(self, max_items: int) -> int:
        """Write up to about ``max_items`` of the inbox (whole batches); how many were written."""
        handled = 0
        while handled < max_items and (batch := self.inbox.take(TAKE_ITEMS)):
            for item in batch:
                self._handle(item)
            handled += len(batch)
        return handled

    def _catch_up_zenoh(self) -> None:
        """After a stop, the Zenoh samples up to the latest MAVLink time, within ZENOH_CATCH_UP_S of wall time.

        A writer that is behind holds the Zenoh span it has not written upstream
        (:class:`Inbox` takes only INBOX_LIMIT items; the rest waits in zenoh, the
        vehicle held back), and closing the subscription would drop it. So: write
        what was received before the stop (MAVLink included), make its latest
        MAVLink time the stop (as --duration does: what comes later is not
        written), and wait for the Zenoh samples up to it. Nothing is awaited from
        a vehicle silent that long already; --duration has caught up before it stops.
        """
        if self._stop_at is not None or self._silent_s(time.monotonic()) >= ZENOH_CATCH_UP_S:
            return
        self._write_some(len(self.inbox))
        self._stop_at = (self.clock.run, self.clock.latest_ms or 0)
        deadline = time.monotonic() + ZENOH_CATCH_UP_S
        while not self._zenoh_caught_up() and time.monotonic() < deadline:
            if not self._write_some(TAKE_ITEMS):
                self.inbox.wait(POLL_S)

    def _flush(self) -> None:
        """Both files to the OS, and with them the memory their chunk and the backlog freed (:func:`release_free_memory`)."""
        self.writer.flush()
        release_free_memory()

    def _drain(self) -> None:
        """Write what was received before the links closed."""
        while self._write_some(TAKE_ITEMS):
            pass

    def _handle(self, item: tuple[Any, ...]) -> None:
        kind = item[0]
        if kind == _MAV:
            self._mavlink(item[1], item[2])
        elif kind == _ZENOH:
            self._zenoh_sample(item[1], item[2], item[3], item[4])
        elif item[2]:  # a warning
            print(f"uavm-gcs record: {item[1]}", file=sys.stderr, flush=True)
        else:
            self.say(item[1])

    def _mavlink(self, wall_ns: int, msg: Any) -> None:
        if self._stop_at is not None:
            return  # --duration reached: only the Zenoh samples up to it are still wanted
        v = self.vehicle
        src = msg.get_srcSystem()
        if msg.get_type() == "HEARTBEAT":
            self._heartbeat(msg, src)
        if src == v.sysid or v.sysid is None:  # before the first heartbeat: whoever sends telemetry
            v.last_mav_wall = time.monotonic()
            if v.lost:
                v.lost = False
                self.say(f"vehicle {v.sysid} heard again")
            stamp = getattr(msg, "time_boot_ms", None)
            if isinstance(stamp, int) and self.clock.update(stamp):
                self._restarted()
        log_time = self.timeline.log_time_ns(self.clock.run, self.clock.sim_ns)
        self._announce_runs()
        self.writer.mavlink(msg, log_time, wall_ns)
        v.mavlink_count += 1
        v.mavlink_types.add(msg.get_type())
        self._duration_reached(time.monotonic())  # at once, not after the batch: a backlog must not overshoot

    def _heartbeat(self, msg: Any, src: int) -> None:
        v = self.vehicle
        if msg.autopilot == MAV_AUTOPILOT_INVALID or msg.type == MAV_TYPE_GCS:
            return
        if v.sysid is None:
            v.sysid = src
            v.last_mav_wall = time.monotonic()
            v.zenoh_endpoint = vehicle_zenoh_endpoint(src, self.options.zenoh)
            self.say(f"vehicle {src} found; zenoh {v.zenoh_endpoint}")
            self._run_metadata(0, 0)
            self.zenoh.subscribe(v.zenoh_endpoint, src)
            self._send_rates()
        if src == v.sysid:
            v.arming.update(msg.base_mode)

    def _restarted(self) -> None:
        v = self.vehicle
        self.say(f"vehicle {v.sysid or '?'} restarted: run {self.clock.run}")
        if v.zenoh_endpoint is None or v.sysid is None:
            return  # restarted before its first heartbeat: the subscription starts with that heartbeat
        # renew the subscription unless zenoh's own reconnection already brings the new run's samples:
        # closing it then would drop the samples until the new one is up
        if not self.trackers or any(t.run < self.clock.run for t in self.trackers.values()):
            self.zenoh.subscribe(v.zenoh_endpoint, v.sysid)
        self._send_rates()

    def _send_rates(self) -> None:
        sysid = self.vehicle.sysid
        for msg_id, hz in self.options.rates.items():

            def send(conn: Any, _id: int = msg_id, _hz: float = hz) -> None:
                conn.mav.command_long_send(sysid, 1, MAV_CMD_SET_MESSAGE_INTERVAL, 0, _id, 1e6 / _hz, 0, 0, 0, 0, 0)

            self.reader.send(send)

    def _announce_runs(self) -> None:
        timeline = self.timeline
        while timeline.new_runs:
            run, offset = timeline.new_runs.pop(0)
            self._run_metadata(run, offset)

    def _run_metadata(self, run: int, offset_ns: int) -> None:
        v = self.vehicle
        wall = datetime.now(UTC).isoformat(timespec="milliseconds")
        self.writer.metadata(META_RUN, {"run": run, "offset_ns": offset_ns, "sysid": v.sysid, "zenoh": v.zenoh_endpoint, "wall": wall})

    def _zenoh_sample(self, wall_ns: int, generation: int, sysid: int, sample: Any) -> None:
        topic = zenoh_topic(sample, sysid)
        tracker = self.trackers.get(topic)
        if tracker is None:
            tracker = self.trackers[topic] = SeqTracker()
        if self._beyond_stop(tracker.run, _sample_ms(sample.t)):
            tracker.latest_t = sample.t
            return
        run = tracker.observe(sample.seq, generation, self.clock.run)
        tracker.latest_t = sample.t
        if tracker.since_join == JOIN_SETTLE_SAMPLES and topic.endswith("/passivity"):  # once per (re)join
            seq = tracker.joined[-1][1]
            self.say(f"zenoh: receiving uavm/{sysid}/** from seq {seq} (run {run}, settled at t = {sample.t:.3f} s)")
        log_time = self.timeline.log_time_ns(run, sample.t_us * 1000)
        self._announce_runs()
        self.writer.zenoh(sample, sysid, log_time, wall_ns)

    # --- the end
    def summary(self) -> dict[str, Any]:
        v = self.vehicle
        zenoh = {
            topic: {
                "samples": t.received,
                "dropped": t.dropped,
                "join_skipped": t.join_skipped,
                "joined": [{"run": r, "seq": s} for r, s in t.joined],
            }
            for topic, t in sorted(self.trackers.items())
        }
        return {
            "mcap": str(self.options.mcap),
            "tlog": str(self.options.tlog),
            "stopped": self.stop_reason,
            "sysid": v.sysid,
            "sim_time_s": self.clock.recorded_ms / 1000.0,
            "runs": self.timeline.runs if v.sysid is not None else 0,
            "mavlink_messages": v.mavlink_count,
            "link_losses": v.losses,
            "mavlink_types": len(v.mavlink_types),
            "zenoh": zenoh,
            "zenoh_dropped": sum(t.dropped for t in self.trackers.values()),
            "zenoh_join_skipped": sum(t.join_skipped for t in self.trackers.values()),
        }


def _sample_ms(t_s: float) -> float:
    """A Zenoh sample's time (s, step x dT) in ms to the microsecond, comparable with ``time_boot_ms``.

    56660 x 0.001 s is 56.660000000000004 s: unrounded, the sample at the stop time would
    count as beyond it and be dropped.
    """
    return round(t_s * 1000.0, 3)


def summary_line(summary: dict[str, Any]) -> str:
    """The one-line summary printed at the end."""
    zenoh = summary["zenoh"]
    if zenoh:
        keys = ", ".join(f"{topic} {z['samples']}" for topic, z in zenoh.items())
        first: dict[int, int] = {}  # run -> the earliest seq any key was joined at
        for z in zenoh.values():
            for j in z["joined"]:
                first[j["run"]] = min(j["seq"], first.get(j["run"], j["seq"]))
        joined = ", ".join(f"run {run} at seq {seq}" for run, seq in sorted(first.items()))
        skipped = summary.get("zenoh_join_skipped", 0)
        settling = f"; {skipped} skipped while zenoh settled the subscription" if skipped else ""
        zenoh_text = f"Zenoh samples {keys}, {summary['zenoh_dropped']} dropped (joined {joined}{settling})"
    else:
        zenoh_text = "no Zenoh samples"
    runs = summary["runs"]
    return (
        f"recorded {summary['sim_time_s']:.3f} s of simulation time ({runs} vehicle run{'s' if runs != 1 else ''}): "
        f"{summary['mavlink_messages']} MAVLink messages ({summary['mavlink_types']} types) -> {summary['tlog']}; "
        f"{zenoh_text} -> {summary['mcap']}"
    )


# --- memory ------------------------------------------------------------------------------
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


# --- entry point ---------------------------------------------------------------------------
def open_mavlink(url: str) -> Any:
    """A pymavlink connection on ``url`` with the UAV-M dialect and a large receive buffer; UavmError if it cannot bind."""
    from pymavlink import mavutil

    from uavm_sitl.contracts.protocol.dialect import install_for_mavutil

    mavutil.set_dialect(install_for_mavutil())
    try:
        conn = mavutil.mavlink_connection(url, source_system=RECORDER_SYSID, source_component=RECORDER_COMPID)
    except OSError as exc:
        raise UavmError(f"cannot open {url}: {exc}") from None
    port = getattr(conn, "port", None)
    if isinstance(port, socket.socket):
        try:
            port.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, UDP_RECEIVE_BUFFER)
        except OSError:
            pass  # the default buffer still works, with less slack
    return conn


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
