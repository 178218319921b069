"""The live view's loop: a running vehicle's MAVLink and Zenoh telemetry into a Rerun recording.

Two rates, both in wall time, and neither slows the vehicle (this is another process; the
vehicle only delivers to its sockets and Zenoh):

- The **3D scene** is logged at the display rate (``rate_hz``, 30 by default): each tick logs the
  newest pose once (:meth:`gcs.view.scene.Scene.log_pose`), whatever the vehicle's speed; the
  poses in between are not drawn (at ``--speed max`` a tick spans about 0.3 s of simulation time).
- The **time series** lose nothing: every Zenoh record (one per control step) is kept in columns
  (:mod:`gcs.view.columns`) and sent in batches every :data:`SERIES_PERIOD_S` of wall time
  (:func:`gcs.view.series.log_series_columns`, one ``send_columns`` per series and batch).

Zenoh arrives through :class:`gcs.monitor.ZenohFeed` (its ring channels hold ~16 s of puts per
key, drained by this loop; the vehicle's default ``--zenoh-delivery drop`` is never held back).
Without Zenoh (unreachable, ``--no-zenoh``) the scene and the contact and UAV-error plots come
from the MAVLink telemetry (:mod:`gcs.view.mavlink_pose`), and a notice says so; a Zenoh
endpoint that becomes reachable later takes over.

Interface
---------
- :class:`LiveView` ``(rec, scene, mavlink, zenoh, ...)`` -- :meth:`~LiveView.run` ``(duration_s,
  timeout_s, stop)`` until ``duration_s`` of simulation time since the first sample (None: until
  ``stop`` is set or Ctrl-C), :meth:`~LiveView.summary` (counters: poses drawn, records per Zenoh
  key received and lost).
- The layout (:func:`gcs.view.scene.blueprint`) shows the panels of the series received so far (an ideal-sensing
  vehicle has no estimate panel, a MAVLink-only view no energy panel), the camera on the vehicle's first pose.
- :data:`SERIES_PERIOD_S`; the display rate's default and range are the command's
  (:data:`gcs.view.command.DEFAULT_RATE_HZ`).
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable
from typing import Any

import numpy as np

from gcs.endpoints import vehicle_zenoh_endpoint
from gcs.errors import NoVehicle
from gcs.view.columns import KeyCounter, records, series_columns
from gcs.view.mavlink_pose import MavlinkPose
from gcs.view.scene import blueprint
from gcs.view.series import log_series_columns, views_for
from uavm_sitl.contracts.protocol.zenoh_schema import Kind

SERIES_PERIOD_S = 0.2  # wall s between two batches of the time series
ZENOH_FRESH_S = 1.0  # wall s: a Zenoh pose older than this gives way to the MAVLink one


def reduce_put(payload: bytes, kind: Kind) -> tuple[Kind, int, np.ndarray]:
    """One Zenoh put as (kind, seq0, records): what :class:`gcs.monitor.ZenohFeed` hands the loop."""
    seq0, rows = records(payload, kind)
    return kind, seq0, rows


class _Series:
    """Series chunks (t, {name: column}) waiting for the next batch."""

    def __init__(self) -> None:
        self._chunks: list[tuple[np.ndarray, dict[str, np.ndarray]]] = []

    def add(self, t: np.ndarray, columns: dict[str, np.ndarray]) -> None:
        if columns and len(t):
            self._chunks.append((t, columns))

    def add_rows(self, rows: list[tuple[float, dict[str, float]]]) -> None:
        for t, values in rows:
            self.add(np.array([t]), {name: np.array([v]) for name, v in values.items()})

    def flush(self, rec: Any, names_seen: set[str]) -> int:
        """Send every chunk, those with the same names together (added to ``names_seen``); the number of values sent."""
        chunks, self._chunks = self._chunks, []
        sent = 0
        while chunks:
            names = chunks[0][1].keys()
            same = [c for c in chunks if c[1].keys() == names]
            chunks = [c for c in chunks if c[1].keys() != names]
            t = np.concatenate([c[0] for c in same])
            columns = {name: np.concatenate([c[1][name] for c in same]) for name in names}
            log_series_columns(rec, t, columns)
            names_seen.update(columns)
            sent += t.size * len(columns)
        return sent


class LiveView:
    """One vehicle's telemetry into ``rec`` (see the module)."""

    def __init__(self, rec: Any, scene: Any, mavlink: Any, zenoh: Any, *, zenoh_override: str | None = None,
                 rate_hz: float = 30.0, notice: Callable[[str], None] = print) -> None:  # fmt: skip
        self.rec, self.scene, self.mavlink, self.zenoh = rec, scene, mavlink, zenoh
        self.zenoh_override = zenoh_override
        self.period_s = 1.0 / rate_hz
        self.notice = notice
        self.pose = MavlinkPose()
        self.counters: dict[Kind, KeyCounter] = {kind: KeyCounter() for kind in Kind}
        self.restarts = 0
        self.mavlink_messages = 0
        self.poses_logged = 0
        self.series_values = 0
        self.ticks = 0
        self._series = _Series()
        self._state: Any = None  # the newest state record (numpy void), or None
        self._state_wall = -np.inf
        self._force_g: np.ndarray | None = None  # N, {g}: the newest wrench record's force
        self._sensed = False  # the estimate differs from the truth (SIM_SENSED = 1)
        self._logged_t = -np.inf  # simulation time of the last pose logged
        self._first_t: float | None = None
        self._zenoh_status: tuple[str, str | None, str | None] | None = None
        self._next_series = 0.0
        self._names: set[str] = set()  # the series sent so far: their panels are shown
        self._layout: tuple[tuple[tuple[str, str], ...], tuple[float, float, float] | None] | None = None
        self._look_at: tuple[float, float, float] | None = None  # m, {g}: the first pose, where the camera looks

    # --- input ----------------------------------------------------------------------------
    def _on_mavlink(self, msg: Any) -> None:
        if self.pose.feed(msg):
            self.mavlink_messages += 1

    def _drain_zenoh(self, wall_s: float) -> None:
        for kind, seq0, rows in self.zenoh.drain():
            counter = self.counters[kind]
            if not counter.add(seq0, len(rows)):  # seq went back: a new boot of the vehicle
                self.restarts += 1
                counter = self.counters[kind] = KeyCounter()
                counter.add(seq0, len(rows))
            setpoint = self.pose.uav_setpoint_g
            if kind is Kind.STATE:
                self._state, self._state_wall = rows[-1], wall_s
                self._sensed = self._sensed or not np.array_equal(rows["truth"], rows["estimate"])
            elif kind is Kind.WRENCH:
                self._force_g = rows[-1]["force"]
            self._series.add(*series_columns(kind, rows, setpoint))

    def _zenoh_delivers(self, wall_s: float) -> bool:
        return self._state is not None and wall_s - self._state_wall < ZENOH_FRESH_S

    def _watch_zenoh(self) -> None:
        if self.pose.sysid is not None:
            self.zenoh.want(self.pose.sysid, vehicle_zenoh_endpoint(self.pose.sysid, self.zenoh_override), self.pose.boot)
        status = self.zenoh.status
        if status == self._zenoh_status or status[0] in ("waiting", "connecting"):
            return
        self._zenoh_status = status
        state, endpoint, error = status
        if state == "off":
            self.notice("Zenoh off (--no-zenoh): the MAVLink-only view (pose at 30-50 Hz, joints at 10 Hz of simulation time)")
        elif state == "unreachable":
            self.notice(f"no Zenoh at {endpoint} ({error}): the MAVLink-only view (pose at 30-50 Hz, joints at 10 Hz of "
                        "simulation time); retrying")  # fmt: skip
        elif state == "connected":
            self.notice(f"Zenoh at {endpoint}: every control step (uavm/{self.pose.sysid}/**)")

    # --- output ---------------------------------------------------------------------------
    def _log_pose(self, wall_s: float) -> None:
        if self._zenoh_delivers(wall_s):
            row = self._state
            t = float(row["t"])
            if t <= self._logged_t:
                return
            truth = row["truth"]
            x, y, z, w = truth["quat_xyzw"]
            estimate = row["estimate"]["r_f"] if self._sensed else None
            self.scene.log_pose(self.rec, t, truth["r_f"], (w, x, y, z), truth["q_m"], contact_force_g=self._force_g,
                                uav_setpoint_g=self.pose.uav_setpoint_g, r_f_estimate=estimate)  # fmt: skip
        elif self.pose.complete() and self.pose.t is not None and self.pose.t > self._logged_t:
            t = self.pose.t
            self.scene.log_pose(self.rec, t, self.pose.r_f, self.pose.quat_wxyz, self.pose.q_m,  # type: ignore[arg-type]
                                contact_force_g=self.pose.contact_force_g, uav_setpoint_g=self.pose.uav_setpoint_g)  # fmt: skip
        else:
            return
        self._logged_t = t
        self.poses_logged += 1
        if self._look_at is None:
            r = self._state["truth"]["r_f"] if self._zenoh_delivers(wall_s) else self.pose.r_f
            self._look_at = (float(r[0]), float(r[1]), float(r[2]))

    def _send_layout(self) -> None:
        """The layout (:func:`gcs.view.scene.blueprint`): the panels of the series sent so far, the camera on the
        vehicle's first pose; sent again only when that changes."""
        layout = (views_for(self._names), self._look_at)
        if layout != self._layout:
            self._layout = layout
            self.rec.send_blueprint(blueprint(*layout))

    def tick(self, wall_s: float) -> None:
        """One display tick: Zenoh drained, the newest pose logged, the series batch sent when due."""
        self.ticks += 1
        self._watch_zenoh()
        self._drain_zenoh(wall_s)
        rows = self.pose.take_rows()
        if not self._zenoh_delivers(wall_s):
            self._series.add_rows(rows)  # the MAVLink series only where Zenoh's (every step) are missing
        self._log_pose(wall_s)
        if wall_s >= self._next_series:
            self.series_values += self._series.flush(self.rec, self._names)
            self._next_series = wall_s + SERIES_PERIOD_S
        self._send_layout()

    def sim_now(self) -> float | None:
        """The newest simulation time (s) seen on either input."""
        times = [t for t in (self.pose.t, None if self._state is None else float(self._state["t"])) if t is not None]
        return max(times) if times else None

    # --- loop -----------------------------------------------------------------------------
    def run(self, duration_s: float | None, timeout_s: float, stop: threading.Event | None = None) -> None:
        """Until ``duration_s`` of simulation time since the first sample, ``stop`` or Ctrl-C; NoVehicle if no
        vehicle within ``timeout_s`` wall seconds. The last batch is sent in any case."""
        started = time.monotonic()
        next_tick = started
        try:
            while stop is None or not stop.is_set():
                self.mavlink.read(max(0.0, next_tick - time.monotonic()), self._on_mavlink)
                now = time.monotonic()
                self.mavlink.keepalive(now)
                if now < next_tick:
                    continue
                next_tick = max(next_tick + self.period_s, now)  # behind: skip ticks, never queue them
                self.tick(now)
                if self.pose.sysid is None and now - started > timeout_s:
                    raise NoVehicle(f"no vehicle at {self.mavlink.endpoint.mavsdk_url} within {timeout_s:g} s")
                sim_now = self.sim_now()
                if sim_now is not None and self._first_t is None:
                    self._first_t = sim_now
                if duration_s is not None and sim_now is not None and sim_now - self._first_t >= duration_s:  # type: ignore[operator]
                    break
        except KeyboardInterrupt:
            pass
        finally:
            self.finish()

    def finish(self) -> None:
        """The last Zenoh puts, pose and batch (what arrived before the loop ended)."""
        now = time.monotonic()
        self._drain_zenoh(now)
        self._log_pose(now)
        self.series_values += self._series.flush(self.rec, self._names)
        self._send_layout()
        state, endpoint, _ = self.zenoh.status
        if self._zenoh_status is None and state in ("waiting", "connecting") and self.pose.sysid is not None:
            # a view shorter than one connection attempt: it still says what it showed
            where = vehicle_zenoh_endpoint(self.pose.sysid, self.zenoh_override) if endpoint is None else endpoint
            self.notice(f"no Zenoh at {where} (no answer yet): the MAVLink-only view (pose at 30-50 Hz, joints at 10 Hz "
                        "of simulation time)")  # fmt: skip

    def summary(self) -> dict[str, Any]:
        """What the view received and drew (JSON-ready)."""
        zenoh = {kind.name.lower(): {"received": c.received, "lost": c.lost, "first_seq": c.first_seq}
                 for kind, c in self.counters.items()}  # fmt: skip
        first = self._first_t
        now = self.sim_now()
        return {
            "sim_seconds": None if first is None or now is None else round(now - first, 6),
            "poses_drawn": self.poses_logged, "display_ticks": self.ticks, "series_values": self.series_values,
            "mavlink_messages": self.mavlink_messages, "zenoh": zenoh,
            "zenoh_lost": sum(c.lost for c in self.counters.values()), "vehicle_restarts": self.restarts,
            "series": sorted(self._names), "look_at": self._look_at, "cpu_s": round(time.process_time(), 2),
        }  # fmt: skip
