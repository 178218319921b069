"""The writing thread: :class:`Recorder` writes what the link threads receive, and decides when to stop.

Interface
---------
- :class:`Recorder` ``(options, conn, writer, out)`` -- ``run() -> summary`` (starts the reader,
  writes the inbox, flushes every ``flush_s`` wall seconds, checks the stops, then catches up
  with the Zenoh span of the stop and drains); ``request_stop(reason)``; ``summary() -> dict``.
  The stops: ``--duration`` (simulation time, summed over runs), ``--until-disarmed``,
  ``--until-exit``, a signal (:meth:`Recorder.request_stop`); a vehicle silent for LINK_LOSS_S
  is reported once and the files flushed. NoVehicle without a heartbeat within ``timeout_s``.
- :data:`ZENOH_CATCH_UP_S`, :data:`TAKE_ITEMS`, :data:`BURST_ITEMS`, :data:`POLL_S`.
"""

from __future__ import annotations

import sys
import time
from collections.abc import Callable
from datetime import UTC, datetime
from typing import Any

from gcs.endpoints import vehicle_zenoh_endpoint
from gcs.errors import LINK_LOSS_S, NoVehicle
from gcs.record.inbox import _MAV, _ZENOH, Inbox
from gcs.record.mavlink_link import MavlinkReader
from gcs.record.memory import release_free_memory
from gcs.record.options import RecordOptions
from gcs.record.vehicle import _VehicleState
from gcs.record.zenoh_feed import ZenohFeed
from gcs.recording import (
    JOIN_SETTLE_SAMPLES,
    META_RUN,
    MavlinkClock,
    RecordingWriter,
    SeqTracker,
    Timeline,
    zenoh_topic,
)
from uavm_sitl.contracts.protocol.enums import MAV_CMD_SET_MESSAGE_INTERVAL, MavAutopilot, MavType

#: After --duration is reached, wait this long (wall) for the Zenoh samples of the recorded span.
ZENOH_CATCH_UP_S = 1.0
#: The writer takes this many items at a time (its memory comes on top of the inbox's).
TAKE_ITEMS = 256
#: Items written between two looks at the flush timer and the stops during a long backlog.
BURST_ITEMS = 5_000
POLL_S = 0.01  # wall s an idle writer waits at most for WAKE_ITEMS (gcs.record.inbox), for the flush timer and the stops


class Recorder:
    """Writes what the link threads receive; :meth:`run` returns the summary once a stop condition holds."""

    def __init__(self, options: RecordOptions, conn: Any, writer: RecordingWriter, out: Callable[[str], None]) -> None:
        self.options, self.conn, self.writer, self.say = options, conn, writer, out
        self.inbox = Inbox()
        self.reader = MavlinkReader(conn, self.inbox, keepalive=options.sends_first)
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
        if msg.autopilot == MavAutopilot.INVALID or msg.type == MavType.GCS:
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
