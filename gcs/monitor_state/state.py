"""The model: :class:`MonitorState`, what the monitor knows about one vehicle. Pure (no sockets, no clock).

Interface
---------
- :class:`MonitorState` ``(*, link_timeout_s=3.0, log_lines=200)`` -- ``feed_mavlink(msg, wall_s) -> bool``
  (only the vehicle's: the first non-GCS system that sends a HEARTBEAT; messages before it are
  kept and replayed), ``feed_zenoh(batch, wall_s)``, ``set_zenoh_status(...)``, ``tick(wall_s)``
  (link loss after ``link_timeout_s`` of wall time), ``snapshot(wall_s) -> Snapshot``;
  ``sysid``, ``boot``, ``sim_elapsed_s``, ``link_status``. Here: boots (a ``time_boot_ms`` going
  back resets the run's state), link quality (sequence gaps, rates, the real-time factor), the
  Zenoh streams and the snapshot; the message decoders are :mod:`~gcs.monitor_state.mavlink_messages`.
- :data:`EXPECTED_MAVLINK_HZ` -- the vehicle's default stream rates; the windows' lengths.
"""

from __future__ import annotations

import dataclasses
import math
from collections import deque
from typing import Any, Final

from gcs.monitor_state.mavlink_messages import _HANDLERS, _MavlinkMessages
from gcs.monitor_state.views import (
    SCHEMA,
    BatteryView,
    CommandWrenchView,
    ContactView,
    EndEffectorView,
    EstimateView,
    LinkView,
    LogLine,
    PassivityView,
    RateView,
    SimView,
    Snapshot,
    UavView,
    ZenohView,
    _norm,
    _vec3,
)
from gcs.monitor_state.windows import RateWindow, StepWindow
from gcs.monitor_state.zenoh_feed import ZENOH_KEYS, ZenohBatch, _ZenohStream
from uavm_sitl.contracts.protocol.enums import MavAutopilot, MavSeverity, MavType
from uavm_sitl.contracts.protocol.zenoh_schema import STATE_FIELDS, Kind
from uavm_sitl.contracts.stream_rates import DEFAULT_RATES_HZ

MAVLINK_RATE_WINDOW_S: Final = 2.0  # s of simulation time: two periods of the 1 Hz streams
PC_WINDOW_S: Final = 1.0  # s of simulation time ("steps active in the last second")
RTF_WINDOW_S: Final = 2.0  # s of wall time
DEFAULT_LINK_TIMEOUT_S: Final = 3.0  # s of wall time without any message: link lost (MAVSDK's heartbeat timeout)
DEFAULT_LOG_LINES: Final = 200
EARLY_MESSAGES: Final = 64  # messages kept from before the vehicle's first HEARTBEAT, replayed when it comes

#: Default stream rates of the vehicle (Hz of simulation time), message name -> rate.
EXPECTED_MAVLINK_HZ: Final[dict[str, float]] = dict(DEFAULT_RATES_HZ)


class MonitorState(_MavlinkMessages):
    """What the monitor knows about one vehicle, from its MAVLink messages and Zenoh batches."""

    def __init__(self, *, link_timeout_s: float = DEFAULT_LINK_TIMEOUT_S, log_lines: int = DEFAULT_LOG_LINES,
                 follow_sysid: int | None = None) -> None:  # fmt: skip
        """``follow_sysid``: the one system to follow where several send (a fleet's shared GCS port); None: the first."""
        if not link_timeout_s > 0:
            raise ValueError(f"link_timeout_s must be > 0, got {link_timeout_s}")
        self.link_timeout_s = link_timeout_s
        self.follow_sysid = follow_sysid
        self.sysid: int | None = None
        self.compid: int | None = None
        self.boot = 0
        self.sim_elapsed_s = 0.0
        self.link_losses = 0
        self._lost = False
        self._log: deque[LogLine] = deque(maxlen=log_lines)
        self._chunks: dict[int, tuple[int, list[str]]] = {}  # STATUSTEXT id -> (severity, parts)
        self._last_msg_wall: float | None = None
        self._last_hb_wall: float | None = None
        self._last_kind: str | None = None  # type of the previous vehicle message
        self._early: deque[tuple[Any, float]] = deque(maxlen=EARLY_MESSAGES)  # before the first HEARTBEAT
        self._uav: dict[str, Any] = {}
        self._zenoh = ZenohView("waiting", None, None, 0, ())
        self._zenoh_restarts = {kind: 0 for kind in Kind}
        self._reset_boot()

    # --- boots ------------------------------------------------------------------------------
    def _reset_boot(self) -> None:
        """Forget everything that belongs to one run of the vehicle process."""
        self.sim_time_s: float | None = None
        self._last_seq: int | None = None
        self._received = self._lost_packets = 0
        self._rates: dict[str, RateWindow] = {}
        self._untimed: list[RateWindow] = []  # messages without a time field, waiting for a stamp
        self._rtf: deque[tuple[float, float]] = deque()  # (wall, sim)
        # the new process sends its HEARTBEAT before the first timed message that reveals the restart: keep it
        kept = ("mode", "armed", "system_status") if self._last_kind == "HEARTBEAT" else ()
        self._uav = {k: v for k, v in self._uav.items() if k in kept}
        self._ee = EndEffectorView()
        self._contact: dict[str, Any] = {}
        self._battery = BatteryView()
        self._battery_from_status = False
        self._reset_zenoh()

    def _reset_zenoh(self) -> None:
        self._streams = {kind: _ZenohStream(suffix) for kind, suffix in ZENOH_KEYS.items()}
        self._pc = StepWindow(PC_WINDOW_S)
        self._touch = StepWindow(PC_WINDOW_S)  # contact steps and peak |F| of the wrench stream

    def _new_boot(self, old_ms: float, new_ms: float) -> None:
        self._reset_boot()
        self.boot += 1
        self._note(MavSeverity.NOTICE, f"vehicle restarted: time_boot_ms went back from {old_ms:.0f} to {new_ms:.0f} (boot {self.boot})")

    # --- MAVLink ------------------------------------------------------------------------------
    def feed_mavlink(self, msg: Any, wall_s: float) -> bool:
        """Take one message received at ``wall_s``; False when it is not the vehicle's (ignored)."""
        kind = msg.get_type()
        if kind == "BAD_DATA":
            return False
        if self.sysid is None:
            if self.follow_sysid is not None and msg.get_srcSystem() != self.follow_sysid:
                return False  # another vehicle of the fleet
            if kind != "HEARTBEAT" or msg.type == MavType.GCS or msg.autopilot == MavAutopilot.INVALID:
                self._early.append((msg, wall_s))  # e.g. the STATUSTEXT a vehicle sends before its first HEARTBEAT
                return False
            self.sysid, self.compid = msg.get_srcSystem(), msg.get_srcComponent()
            self.boot = 1
            self._note(MavSeverity.NOTICE, f"vehicle found: system {self.sysid} component {self.compid}")
            early, self._early = list(self._early), deque()
            for early_msg, early_wall in early:
                self.feed_mavlink(early_msg, early_wall)
        if msg.get_srcSystem() != self.sysid or msg.get_srcComponent() != self.compid:
            return False
        if self._lost:
            self._lost = False
            gap = wall_s - (self._last_msg_wall or wall_s)
            self._rtf.clear()  # the factor restarts from the resumed stream
            self._note(MavSeverity.NOTICE, f"link resumed after {gap:.1f} s")
        self._last_msg_wall = wall_s
        time_ms = getattr(msg, "time_boot_ms", None)
        if time_ms is not None:
            self._sim_time(float(time_ms) / 1000.0, wall_s)
        self._count(kind, msg.get_seq(), time_ms is not None)
        handler = _HANDLERS.get(kind)
        if handler is not None:
            handler(self, msg, wall_s)
        self._last_kind = kind
        return True

    def _sim_time(self, t: float, wall_s: float) -> None:
        last = self.sim_time_s
        if last is not None and t < last:
            self._new_boot(last * 1000.0, t * 1000.0)
            last = None
        if last is not None:
            self.sim_elapsed_s += t - last
        self.sim_time_s = t
        rtf = self._rtf
        if not rtf or wall_s - rtf[-1][0] >= 0.05:  # a sample per 50 ms wall is plenty for a factor
            rtf.append((wall_s, t))
        while len(rtf) > 2 and wall_s - rtf[1][0] >= RTF_WINDOW_S:
            rtf.popleft()

    def _count(self, kind: str, seq: int, timed: bool) -> None:
        if self._last_seq is not None:
            self._lost_packets += (seq - self._last_seq - 1) & 0xFF
        self._last_seq = seq
        self._received += 1
        window = self._rates.get(kind)
        if window is None:
            window = self._rates[kind] = RateWindow(MAVLINK_RATE_WINDOW_S)
        if not timed:
            # stamped with the next timed message (of the same step, or the next ones): never counted before it
            # came, so a window of whole periods holds whole periods
            self._untimed.append(window)
            if len(self._untimed) > EARLY_MESSAGES and self.sim_time_s is not None:
                self._stamp_untimed(self.sim_time_s)  # a vehicle that sends no timed messages at all
            return
        self._stamp_untimed(self.sim_time_s)
        window.add(self.sim_time_s)

    def _stamp_untimed(self, t: float | None) -> None:
        for window in self._untimed:
            if t is None:  # before the first timed message of a boot: counted, not timed
                window.count += 1
            else:
                window.add(t)
        self._untimed.clear()

    # --- Zenoh ------------------------------------------------------------------------------
    def set_zenoh_status(self, status: str, endpoint: str | None = None, error: str | None = None,
                         decode_errors: int = 0) -> None:  # fmt: skip
        """What the I/O side says about the Zenoh session (a change of status is logged)."""
        old = self._zenoh
        if (status, endpoint, error) != (old.status, old.endpoint, old.error) and status in ("connected", "unreachable"):
            where = f" {endpoint}" if endpoint else ""
            why = f": {error}" if error else ""
            self._note(MavSeverity.NOTICE if status == "connected" else MavSeverity.WARNING, f"zenoh {status}{where}{why}")
        self._zenoh = ZenohView(status, endpoint, error, decode_errors, ())

    def feed_zenoh(self, batch: ZenohBatch, wall_s: float) -> None:
        """Take one Zenoh batch received at ``wall_s``."""
        stream = self._streams[batch.kind]
        if not stream.add(batch, wall_s):
            self._zenoh_restarts[batch.kind] += 1
            self._streams[batch.kind] = stream = _ZenohStream(stream.key)
            stream.add(batch, wall_s)
            if batch.kind is Kind.PASSIVITY:
                self._pc = StepWindow(PC_WINDOW_S)
            elif batch.kind is Kind.WRENCH:
                self._touch = StepWindow(PC_WINDOW_S)
        # the views are built from each stream's last batch when a snapshot is taken, not per put
        if batch.kind is Kind.PASSIVITY:
            self._pc.add(batch.t_last, batch.count, batch.active_z, batch.active_w)
        elif batch.kind is Kind.WRENCH:
            self._touch.add(batch.t_last, batch.count, batch.active_z, peak=batch.peak)

    # --- time ---------------------------------------------------------------------------------
    def tick(self, wall_s: float) -> None:
        """Check the link at ``wall_s``: LOST after link_timeout_s without a message."""
        if self._lost or self._last_msg_wall is None:
            return
        if wall_s - self._last_msg_wall > self.link_timeout_s:
            self._lost = True
            self.link_losses += 1
            self._note(MavSeverity.WARNING, f"link lost: no message for {wall_s - self._last_msg_wall:.1f} s")

    @property
    def link_status(self) -> str:
        return "waiting" if self.sysid is None else "lost" if self._lost else "ok"

    def snapshot(self, wall_s: float) -> Snapshot:
        """Everything known at ``wall_s`` (call :meth:`tick` first to update the link status)."""
        return Snapshot(
            schema=SCHEMA,
            wall_s=wall_s,
            sim=SimView(self.sim_time_s, self.boot, self._real_time_factor(), self.sim_elapsed_s),
            link=self._link_view(wall_s),
            zenoh=self._zenoh_view(wall_s),
            uav=UavView(**self._uav),
            end_effector=self._ee,
            contact=self._contact_view(),
            passivity=self._passivity_view(),
            command_wrench=self._command_view(),
            estimate=self._estimate_view(),
            battery=self._battery,
            log=tuple(self._log),
        )

    def _real_time_factor(self) -> float | None:
        if self._lost:  # the window empties while the link is down: lost reads 0, not unknown
            return 0.0
        if len(self._rtf) < 2:
            return None
        (w0, s0), (w1, s1) = self._rtf[0], self._rtf[-1]
        return (s1 - s0) / (w1 - w0) if w1 > w0 else None

    def _link_view(self, wall_s: float) -> LinkView:
        now = self.sim_time_s
        names = list(EXPECTED_MAVLINK_HZ) + sorted(set(self._rates) - set(EXPECTED_MAVLINK_HZ))
        rates = []
        for name in names:
            window = self._rates.get(name)
            rate = None if window is None or now is None else window.rate(now)
            rates.append(RateView(name, rate, EXPECTED_MAVLINK_HZ.get(name), 0 if window is None else window.count))
        total = self._received + self._lost_packets
        return LinkView(
            status=self.link_status,
            sysid=self.sysid,
            compid=self.compid,
            since_heartbeat_s=_since(wall_s, self._last_hb_wall),
            since_message_s=_since(wall_s, self._last_msg_wall),
            received=self._received,
            lost=self._lost_packets,
            loss_pct=100.0 * self._lost_packets / total if total else None,
            link_losses=self.link_losses,
            rates=tuple(rates),
        )

    def _zenoh_view(self, wall_s: float) -> ZenohView:
        now = self.sim_time_s
        streams = tuple(self._streams[kind].view(wall_s, self._zenoh_restarts[kind], now) for kind in Kind)
        return dataclasses.replace(self._zenoh, streams=streams)

    def _passivity_view(self) -> PassivityView:
        batch = self._streams[Kind.PASSIVITY].last
        if batch is None:
            return PassivityView()
        ez, ew, dz, dw, pth, puav, pm, pmsd, az, aw = batch.last
        pc = self._pc
        pc.prune(batch.t_last)
        return PassivityView(
            t_s=batch.t_last, E_obs_z_j=ez, E_obs_w_j=ew, D_z_pc=dz, D_w_pc=dw, pc_z_active=bool(az),
            pc_w_active=bool(aw), active_z_steps=pc.count_a, active_w_steps=pc.count_b, window_steps=pc.steps,
            port_energy_th_j=pth, port_energy_uav_j=puav, port_energy_m_j=pm, port_energy_m_spring_damper_j=pmsd,
        )  # fmt: skip

    def _contact_view(self) -> ContactView:
        batch = self._streams[Kind.WRENCH].last
        if batch is None:
            return ContactView(**self._contact)
        force, torque = _vec3(batch.last, 0), _vec3(batch.last, 3)
        touch = self._touch
        touch.prune(batch.t_last)
        return ContactView(
            **self._contact, zenoh_contact=any(force), zenoh_force_enu_n=force, zenoh_force_n=_norm(force),
            zenoh_torque_enu_nm=torque, zenoh_t_s=batch.t_last, zenoh_contact_steps=touch.count_a,
            zenoh_window_steps=touch.steps, zenoh_peak_force_n=touch.peak(),
        )  # fmt: skip

    def _command_view(self) -> CommandWrenchView:
        batch = self._streams[Kind.COMMAND_WRENCH].last
        if batch is None:
            return CommandWrenchView()
        force, torque = _vec3(batch.last, 0), _vec3(batch.last, 3)
        return CommandWrenchView(batch.t_last, force, torque, _norm(force), _norm(torque))

    def _estimate_view(self) -> EstimateView:
        """Estimate against truth from the latest state record (the truth's 19 floats, then the estimate's)."""
        batch = self._streams[Kind.STATE].last
        if batch is None:
            return EstimateView()
        truth, estimate = batch.last[:STATE_FIELDS], batch.last[STATE_FIELDS:]
        dot = abs(sum(a * b for a, b in zip(truth[3:7], estimate[3:7], strict=True)))  # q and -q: one rotation
        angle = math.nan if math.isnan(dot) else math.degrees(2.0 * math.acos(min(dot, 1.0)))  # NaN stays unknown
        return EstimateView(batch.t_last, math.dist(truth[0:3], estimate[0:3]), math.dist(truth[7:10], estimate[7:10]), angle)


def _since(now: float, then: float | None) -> float | None:
    return None if then is None else max(0.0, now - then)
