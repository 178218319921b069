"""``uavm-sitl soak``: a vehicle at ``--speed max`` for a long simulated flight, every link watched.

What runs (all real processes and sockets on loopback):

- ``firmware-sim --speed max --env ENV --start hover --zenoh-delivery block``
  (:func:`uavm_sitl.orchestration.testing.running_vehicle`; lossless Zenoh, as the ``zenoh`` check needs);
- the **measuring pymavlink listener** of this process on the vehicle's GCS link (where
  the vehicle sends it), which asks for a few rates (:data:`REQUESTED_HZ`) with
  MAV_CMD_SET_MESSAGE_INTERVAL and is passive afterwards, so the link's streams are
  exactly the vehicle's defaults plus those requests;
- the **measuring Zenoh subscriber** of this process (:mod:`uavm_sitl.transport.zenoh_client`) on
  ``uavm/<sysid>/**``;
- the ground client ``uavm-gcs record`` on the API link (pymavlink tlog + its own Zenoh
  subscription into an MCAP file), for the whole run;
- ``uavm-gcs mission run`` (MAVSDK) over ``udpout`` to the API link's local port, in a
  loop: each loop is a new seeded mission (:func:`loop_mission`): fly 0.5-2.5 m west of
  home, move the end-effector, fly back, push the end-effector 0.2 m into the wall
  (``--env wall``) and pull it back. The vehicle answers MAVSDK at its address and
  keeps sending to the recorder (``firmware_sim.io.mavlink.link``).

Checks (:class:`SoakReport`), all in simulation time (``time_boot_ms``/``time_usec``
of the messages; a message without one takes the link's latest):

- ``exceptions``: no ``Traceback``/``ERROR``/``CRITICAL`` in any process's output,
  every process alive until it is stopped, exit codes 0 (each mission loop too), and
  the recorder never reported the vehicle lost;
- ``zenoh``: per key, sequence numbers contiguous from the first sample received to
  the last, ``step - seq`` constant, ``t == step * SIM_DT``, all keys ending at the same step;
- ``mavlink_rates``: every stream on the GCS link within :data:`RATE_TOLERANCE` of its
  configured rate over the run and in every whole window of ``--window-s``;
- ``mavlink_seq``: the GCS link's sequence numbers contiguous (nothing dropped);
- ``memory``: VmRSS growth of the vehicle and the recorder after the warm-up
  (:func:`rss_growth`) under :data:`RSS_GROWTH_LIMIT`.

The pure analysis (:class:`SeqTracker`, :class:`RateTracker`, :class:`ZenohKeyTracker`,
:func:`rate_result`, :func:`rss_growth`, :func:`error_lines`) has no I/O and no clock;
:func:`run_soak` does the I/O. Interface: :class:`SoakOptions` -> :func:`run_soak` ->
:class:`SoakReport` (``.passed``, ``.to_dict()``, ``.render()``).
"""

from __future__ import annotations

import json
import math
import random
import re
import signal
import socket
import statistics
import subprocess
import sys
import threading
import time
from collections.abc import Mapping, Sequence
from contextlib import ExitStack
from dataclasses import dataclass, field
from datetime import datetime
from pathlib import Path
from typing import Any

from uavm_sitl.contracts.errors import UavmError

#: Allowed relative deviation of a stream's rate from its configured rate.
RATE_TOLERANCE = 0.05
#: Allowed relative VmRSS growth after the warm-up.
RSS_GROWTH_LIMIT = 0.05
#: Fraction of the run that is warm-up (memory is compared from there on).
WARMUP_FRACTION = 0.10
#: Rates the measuring listener requests on the GCS link (message name -> Hz of simulation time).
REQUESTED_HZ: dict[str, float] = {"UAVM_EE_STATE": 100.0, "LOCAL_POSITION_NED": 50.0, "UAVM_ARM_JOINT_STATE": 20.0}
#: Streams the vehicle also sends at once on an event (stream -> the event's message), as PX4 does.
EVENT_EXTRAS: dict[str, str] = {"MISSION_CURRENT": "MISSION_ITEM_REACHED"}
#: Wall seconds without any MAVLink message from the vehicle before the soak gives up (a stall).
STALL_WALL_S = 15.0
#: Wall seconds one mission loop may take before it is killed and counted as failed.
MISSION_WALL_S = 600.0
#: Output lines that count as an exception or error.
ERROR_PATTERN = re.compile(r"Traceback \(most recent call last\)|\bERROR\b|\bCRITICAL\b|\bException\b|: error: ")
#: Smallest --sim-s: a warm-up and two windows must fit.
MIN_SIM_S = 30.0
MAX_SIM_S = 48 * 3600.0


# --- pure analysis ---------------------------------------------------------------------
@dataclass
class SeqTracker:
    """Sequence numbers of one stream: received, dropped (gaps) and out-of-order, modulo ``modulus`` (0: none)."""

    modulus: int = 0  # 256 for MAVLink's u8 seq; 0 for Zenoh's u64
    first: int | None = None
    last: int | None = None
    received: int = 0
    dropped: int = 0
    out_of_order: int = 0  # a repeated or earlier number
    gaps: list[tuple[int, int]] = field(default_factory=list)  # (after, before) of the first few gaps

    def feed(self, seq: int) -> None:
        """One received sequence number."""
        self.received += 1
        if self.last is None:
            self.first = self.last = seq
            return
        step = seq - self.last
        if self.modulus:
            step %= self.modulus
            step = step if step < self.modulus // 2 + 1 else step - self.modulus
        if step == 1:
            self.last = seq
            return
        if step <= 0:
            self.out_of_order += 1
            return
        self.dropped += step - 1
        if len(self.gaps) < 10:
            self.gaps.append((self.last, seq))
        self.last = seq

    @property
    def contiguous(self) -> bool:
        return self.received > 0 and self.dropped == 0 and self.out_of_order == 0


@dataclass
class RateTracker:
    """Arrival times (s of simulation time) of one stream: count, span, largest gap, counts per window."""

    window_s: float
    count: int = 0
    first_s: float | None = None
    last_s: float | None = None
    max_gap_s: float = 0.0
    windows: dict[int, int] = field(default_factory=dict)  # window index floor(t / window_s) -> messages

    def feed(self, t_s: float) -> None:
        if self.last_s is not None:
            self.max_gap_s = max(self.max_gap_s, t_s - self.last_s)
        else:
            self.first_s = t_s
        self.last_s = t_s
        self.count += 1
        index = math.floor(t_s / self.window_s + 1e-9)
        self.windows[index] = self.windows.get(index, 0) + 1


@dataclass(frozen=True)
class RateResult:
    """A stream's measured rate (Hz of simulation time) against its configured rate."""

    expected_hz: float
    rate_hz: float
    count: int
    max_gap_s: float
    window_min_hz: float | None
    window_max_hz: float | None
    windows_checked: int
    windows_failed: int
    ok: bool
    events_subtracted: int = 0

    def to_dict(self) -> dict[str, Any]:
        return {k: (round(v, 4) if isinstance(v, float) else v) for k, v in vars(self).items()}


def rate_result(tracker: RateTracker, expected_hz: float, tolerance: float = RATE_TOLERANCE,
                events: RateTracker | None = None) -> RateResult:  # fmt: skip
    """Check a stream's overall rate and each whole window's against ``expected_hz`` (relative ``tolerance``).

    The overall rate is (count - 1) / (last - first). A window counts only when the
    stream covered it entirely (it lies between the first and the last arrival); its
    rate is its count over ``window_s``, allowed one message either way for the
    phase of the window's edges on top of the tolerance. ``events``: arrivals of an
    event that makes the vehicle send one extra message of this stream at once
    (MISSION_ITEM_REACHED for MISSION_CURRENT, as PX4 does); they are subtracted,
    overall and per window, so the periodic part is what is checked.
    """
    if not (math.isfinite(expected_hz) and expected_hz > 0):
        raise ValueError(f"expected rate must be > 0 Hz, got {expected_hz!r}")
    extra = 0 if events is None else events.count
    span = (tracker.last_s or 0.0) - (tracker.first_s or 0.0)
    if tracker.count < 2 or span <= 0:
        return RateResult(expected_hz, 0.0, tracker.count, tracker.max_gap_s, None, None, 0, 0, False, extra)
    rate = (tracker.count - extra - 1) / span
    ok = abs(rate / expected_hz - 1.0) <= tolerance
    w = tracker.window_s
    assert tracker.first_s is not None and tracker.last_s is not None
    # whole windows between the first and the last arrival; one without any message counts as zero
    first_whole = math.ceil(tracker.first_s / w - 1e-9)
    last_whole = math.floor(tracker.last_s / w + 1e-9) - 1
    indices = range(first_whole, last_whole + 1) if last_whole >= first_whole else range(0)
    whole = list(indices)
    expected_n = expected_hz * w
    counts = {i: tracker.windows.get(i, 0) - (0 if events is None else events.windows.get(i, 0)) for i in whole}
    failed = [i for i in whole if abs(counts[i] - expected_n) > tolerance * expected_n + 1.0]
    rates = [counts[i] / w for i in whole]
    return RateResult(expected_hz, rate, tracker.count, tracker.max_gap_s, min(rates, default=None),
                      max(rates, default=None), len(whole), len(failed), ok and not failed, extra)  # fmt: skip


@dataclass
class ZenohKeyTracker:
    """One Zenoh key's samples: seq contiguity, ``step - seq`` constant, ``t == step * dt``."""

    dt_s: float
    seq: SeqTracker = field(default_factory=SeqTracker)
    step_offset: int | None = None  # step - seq of the first sample
    step_mismatches: int = 0
    time_mismatches: int = 0
    first_step: int | None = None
    last_step: int | None = None

    def feed(self, seq: int, step: int, t_s: float) -> None:
        self.seq.feed(seq)
        if self.step_offset is None:
            self.step_offset = step - seq
            self.first_step = step
        elif step - seq != self.step_offset:
            self.step_mismatches += 1
        if round(t_s * 1e6) != round(step * self.dt_s * 1e6):
            self.time_mismatches += 1
        self.last_step = step if self.last_step is None else max(self.last_step, step)

    @property
    def ok(self) -> bool:
        return self.seq.contiguous and self.step_mismatches == 0 and self.time_mismatches == 0

    def to_dict(self) -> dict[str, Any]:
        return {"received": self.seq.received, "first_seq": self.seq.first, "last_seq": self.seq.last,
                "dropped": self.seq.dropped, "out_of_order": self.seq.out_of_order, "gaps": self.seq.gaps,
                "step_minus_seq": self.step_offset, "step_mismatches": self.step_mismatches,
                "time_mismatches": self.time_mismatches, "first_step": self.first_step,
                "last_step": self.last_step, "ok": self.ok}  # fmt: skip


@dataclass(frozen=True)
class RssResult:
    """VmRSS (KiB) of one process: at the warm-up, at the end, the largest after warm-up, and the growth."""

    warmup_kib: float
    end_kib: float
    max_after_warmup_kib: float
    growth: float  # end / warm-up - 1
    samples: int
    ok: bool

    def to_dict(self) -> dict[str, Any]:
        return {k: (round(v, 4) if isinstance(v, float) else v) for k, v in vars(self).items()}


def rss_growth(samples: Sequence[tuple[float, float]], warmup_fraction: float = WARMUP_FRACTION,
               limit: float = RSS_GROWTH_LIMIT, span: float = 0.025) -> RssResult:  # fmt: skip
    """Memory growth from ``(t_s, rss_kib)`` samples in simulation time.

    The run spans [t_0, t_end] = T. The warm-up value is the median of the samples in
    [w, w + ``span`` T] with w = t_0 + ``warmup_fraction`` T, the end value the median of
    the last ``span`` T. A median rides over a single allocation spike; the spans are
    short so that a steady leak is measured nearly whole. ValueError with fewer than
    two samples in either span.
    """
    if not samples:
        raise ValueError("no memory samples")
    ordered = sorted(samples)
    t0, t_end = ordered[0][0], ordered[-1][0]
    total = t_end - t0
    w = t0 + warmup_fraction * total
    warm = [kib for t, kib in ordered if w <= t <= w + span * total]
    end = [kib for t, kib in ordered if t >= t_end - span * total]
    if len(warm) < 2 or len(end) < 2:
        raise ValueError(f"too few memory samples ({len(ordered)}) over {total:g} s to compare warm-up and end")
    warm_kib, end_kib = statistics.median(warm), statistics.median(end)
    after = max(kib for t, kib in ordered if t >= w)
    growth = end_kib / warm_kib - 1.0
    return RssResult(warm_kib, end_kib, after, growth, len(ordered), growth < limit)


def error_lines(text: str, limit: int = 20) -> list[str]:
    """The lines of ``text`` that show an exception or an error (:data:`ERROR_PATTERN`), at most ``limit``."""
    return [line.strip() for line in text.splitlines() if ERROR_PATTERN.search(line)][:limit]


def expected_rates(defaults_us: Mapping[int, int], requested_hz: Mapping[int, float]) -> dict[int, float]:
    """Configured rate (Hz) per message id: the vehicle's default intervals (us) overridden by the requests."""
    rates = {msg_id: 1e6 / interval for msg_id, interval in defaults_us.items() if interval > 0}
    rates.update(requested_hz)
    return rates


def loop_mission(rng: random.Random, index: int) -> str:
    """One soak loop as a mission file (YAML): west and back with an end-effector move, then a wall push.

    UAV positions are ENU metres from home; the vehicle hovers at (0, 0, 3) facing east and
    the wall of ``--env wall`` is the plane east = 0.4 m. End-effector poses are in {f} FLU.
    The outbound leg stays west of home so the arm never meets the wall in flight.
    """
    x, y, z = -rng.uniform(0.5, 2.5), rng.uniform(-1.5, 1.5), rng.uniform(2.5, 3.5)
    yaw = rng.uniform(-30.0, 30.0)
    ex, ey, ez, pitch = rng.uniform(0.3, 0.4), rng.uniform(-0.05, 0.05), rng.uniform(-0.78, -0.7), rng.uniform(0.0, 5.7)
    push_s = rng.uniform(2.0, 6.0)
    return (
        f"# uavm-sitl soak, loop {index}\n"
        "version: 1\n"
        f"name: soak-{index}\n"
        "frame: enu\n"
        "items:\n"
        "  - speed: {m_s: 1}\n"
        f"  - waypoint: {{x: {x:.3f}, y: {y:.3f}, z: {z:.3f}, yaw_deg: {yaw:.1f}, hold_s: 1}}\n"
        f"  - ee: {{x: {ex:.3f}, y: {ey:.3f}, z: {ez:.3f}, pitch_deg: {pitch:.2f}, hold_s: 2}}\n"
        "  - waypoint: {x: 0, y: 0, z: 3, yaw_deg: 0, hold_s: 1}\n"
        f"  - ee: {{x: 0.6, y: 0, z: -0.75, hold_s: {push_s:.2f}}}\n"
        "  - ee: {x: 0.3, y: 0, z: -0.75, hold_s: 1}\n"
    )


# --- the report --------------------------------------------------------------------------
@dataclass
class SoakReport:
    """Everything a soak measured, and a verdict per check."""

    options: dict[str, Any]
    sim_s: float = 0.0  # simulation time measured (from the first whole second after start-up)
    wall_s: float = 0.0  # wall time of the whole soak, start-up and shut-down included
    flight_wall_s: float = 0.0  # wall time of the measured span
    checks: dict[str, bool] = field(default_factory=dict)
    problems: list[str] = field(default_factory=list)
    processes: dict[str, Any] = field(default_factory=dict)
    missions: dict[str, Any] = field(default_factory=dict)
    zenoh: dict[str, Any] = field(default_factory=dict)
    mavlink: dict[str, Any] = field(default_factory=dict)
    memory: dict[str, Any] = field(default_factory=dict)
    recorder: dict[str, Any] = field(default_factory=dict)
    out: str = ""

    @property
    def rtf(self) -> float:
        return self.sim_s / self.wall_s if self.wall_s > 0 else 0.0

    @property
    def flight_rtf(self) -> float:
        return self.sim_s / self.flight_wall_s if self.flight_wall_s > 0 else 0.0

    @property
    def passed(self) -> bool:
        return bool(self.checks) and all(self.checks.values())

    def to_dict(self) -> dict[str, Any]:
        return {"passed": self.passed, "sim_s": round(self.sim_s, 3), "wall_s": round(self.wall_s, 2),
                "real_time_factor": round(self.rtf, 2), "flight_wall_s": round(self.flight_wall_s, 2),
                "flight_real_time_factor": round(self.flight_rtf, 2),
                "checks": self.checks, "problems": self.problems,
                "options": self.options, "processes": self.processes, "missions": self.missions,
                "zenoh": self.zenoh, "mavlink": self.mavlink, "memory": self.memory,
                "recorder": self.recorder, "out": self.out}  # fmt: skip

    def render(self) -> str:
        lines = [(f"uavm-sitl soak: {self.sim_s:.1f} s of simulation in {self.wall_s:.1f} s of wall time "
                  f"(real-time factor {self.rtf:.2f}; {self.flight_rtf:.2f} over the measured span); "
                  f"{self.missions.get('loops', 0)} mission loops, "
                  f"{self.missions.get('failed', 0)} failed")]  # fmt: skip
        keys = self.zenoh.get("keys", {})
        for key, k in keys.items():
            lines.append(f"  zenoh {key:<28} {k['received']:>9} samples, seq {k['first_seq']}..{k['last_seq']}, "
                         f"{k['dropped']} dropped, {k['step_mismatches'] + k['time_mismatches']} step/time mismatches")
        for label, name in (("gcs link (this meter)", "seq"), ("api link (recorder tlog)", "api_seq_recorder")):
            seq = self.mavlink.get(name)
            if seq:
                lines.append(f"  mavlink {label}: {seq['received']} messages, {seq['dropped']} dropped by seq, "
                             f"{seq['out_of_order']} out of order")  # fmt: skip
        for name, r in self.mavlink.get("streams", {}).items():
            wmin = "-" if r["window_min_hz"] is None else f"{r['window_min_hz']:.2f}"
            wmax = "-" if r["window_max_hz"] is None else f"{r['window_max_hz']:.2f}"
            lines.append(f"  {name:<28} {r['rate_hz']:8.3f} Hz (requested {r['expected_hz']:g}; windows "
                         f"{wmin}..{wmax}, {r['windows_failed']}/{r['windows_checked']} off) max gap "
                         f"{r['max_gap_s'] * 1000:.0f} ms"
                         f"{'' if not r['events_subtracted'] else ' (' + str(r['events_subtracted']) + ' event-driven extras subtracted)'}"
                         f"{'' if r['ok'] else '  FAIL'}")  # fmt: skip
        for name, m in self.memory.items():
            if "error" in m:
                lines.append(f"  VmRSS {name}: {m['error']}")
                continue
            lines.append(f"  VmRSS {name:<9} warm-up {m['warmup_kib'] / 1024:.1f} MiB, end {m['end_kib'] / 1024:.1f} MiB,"
                         f" max {m['max_after_warmup_kib'] / 1024:.1f} MiB: growth {m['growth'] * 100:+.2f} %")
        for check, ok in self.checks.items():
            lines.append(f"  {'PASS' if ok else 'FAIL'}  {check}")
        lines.extend(f"  problem: {p}" for p in self.problems[:30])
        lines.append(f"uavm-sitl soak: {'PASS' if self.passed else 'FAIL'} (outputs in {self.out})")
        return "\n".join(lines)


# --- I/O: options, processes, meters -------------------------------------------------------
@dataclass(frozen=True)
class SoakOptions:
    sim_s: float = 3600.0
    seed: int = 0
    env: str = "wall"
    out: Path | None = None
    window_s: float = 60.0
    rss_every_s: float | None = None  # default: sim_s / 200, at least 0.5 s

    def validate(self) -> None:
        """UavmError for a bad option (nothing is started)."""
        if not (math.isfinite(self.sim_s) and MIN_SIM_S <= self.sim_s <= MAX_SIM_S):
            raise UavmError(f"--sim-s must be {MIN_SIM_S:g}..{MAX_SIM_S:g} s of simulation time, got {self.sim_s:g}")
        if not (math.isfinite(self.window_s) and 5.0 <= self.window_s <= self.sim_s / 2):
            raise UavmError(f"--window-s must be 5 s .. half of --sim-s ({self.sim_s / 2:g} s), got {self.window_s:g}")
        if self.env not in ("none", "wall", "springs"):
            raise UavmError(f"--env must be none, wall or springs, got {self.env!r}")
        if not 0 <= self.seed < 2**63:
            raise UavmError(f"--seed must be 0 .. 2**63-1, got {self.seed}")

    @property
    def rss_interval_s(self) -> float:
        return self.rss_every_s if self.rss_every_s is not None else max(0.5, self.sim_s / 200.0)


def read_rss_kib(pid: int) -> float | None:
    """VmRSS of process ``pid`` in KiB from /proc, or None if it is gone."""
    try:
        with open(f"/proc/{pid}/status") as status:
            for line in status:
                if line.startswith("VmRSS:"):
                    return float(line.split()[1])
    except OSError:
        return None
    return None


def read_cpu_s(pid: int) -> float | None:
    """User + system CPU seconds of process ``pid`` from /proc, or None if it is gone."""
    import os

    try:
        with open(f"/proc/{pid}/stat") as stat:
            fields = stat.read().rsplit(")", 1)[1].split()
    except (OSError, IndexError):
        return None
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def _msg_time_s(msg: Any) -> float | None:
    """Simulation time (s) a message carries: time_boot_ms, else time_usec (both from vehicle boot), else None."""
    t_ms = getattr(msg, "time_boot_ms", None)
    if t_ms is not None:
        return float(t_ms) / 1e3
    t_us = getattr(msg, "time_usec", None)
    return float(t_us) / 1e6 if t_us else None


class MavlinkMeter:
    """The measuring pymavlink listener on the vehicle's GCS link (seq, rates in simulation time)."""

    def __init__(self, url: str, sysid: int, window_s: float) -> None:
        from pymavlink import mavutil

        from uavm_sitl.contracts.protocol.dialect import install_for_mavutil

        mavutil.set_dialect(install_for_mavutil())
        self.mavutil = mavutil
        self.conn: Any = mavutil.mavlink_connection(url, source_system=246, source_component=190)
        # 4 MiB of socket buffer: a stall of this process (2 shared cores) must not drop datagrams
        self.conn.port.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 1 << 22)
        self.rcvbuf_bytes = int(self.conn.port.getsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF))  # capped by rmem_max
        self.sysid = sysid
        self.window_s = window_s
        self.clock_s = 0.0  # the link's simulation time: the latest stamped message
        self.measuring_from_s: float | None = None
        self.seq = SeqTracker(modulus=256)
        self.streams: dict[int, RateTracker] = {}
        self.statustexts: list[str] = []
        self.last_wall = time.monotonic()

    def recv(self, timeout_s: float = 0.5) -> Any | None:
        """One message from the vehicle (None on timeout); updates the clock and, once measuring, the trackers."""
        msg = self.conn.recv_match(blocking=True, timeout=timeout_s)
        if msg is None or msg.get_type() == "BAD_DATA" or msg.get_srcSystem() != self.sysid:
            return None
        self.last_wall = time.monotonic()
        stamped = _msg_time_s(msg)
        if getattr(msg, "time_boot_ms", None) is not None:  # the clock: time_boot_ms only, never a time_usec
            self.clock_s = max(self.clock_s, stamped or 0.0)
        if msg.get_type() == "STATUSTEXT":
            self.statustexts.append(f"[{self.clock_s:.3f} s] {msg.text}")
        if self.measuring_from_s is not None and msg.get_srcComponent() == 1:
            self.seq.feed(msg.get_seq())
            t = stamped if stamped is not None else self.clock_s
            if t >= self.measuring_from_s:
                tracker = self.streams.get(msg.get_msgId())
                if tracker is None:
                    tracker = self.streams[msg.get_msgId()] = RateTracker(self.window_s)
                tracker.feed(t)
        return msg

    def request_rates(self, rates_hz: Mapping[str, float]) -> dict[int, float]:
        """SET_MESSAGE_INTERVAL for each; waits for each ACCEPTED ACK (2 s of simulation time, 3 tries)."""
        d = self.mavutil.mavlink
        out: dict[int, float] = {}
        for name, hz in rates_hz.items():
            msg_id = int(getattr(d, f"MAVLINK_MSG_ID_{name}"))
            for attempt in range(3):
                self.conn.mav.command_long_send(self.sysid, 1, d.MAV_CMD_SET_MESSAGE_INTERVAL, attempt,
                                                msg_id, 1e6 / hz, 0, 0, 0, 0, 0)  # fmt: skip
                ack = self._wait_ack(d.MAV_CMD_SET_MESSAGE_INTERVAL, 2.0)
                if ack is not None:
                    break
            if ack is None or ack.result != d.MAV_RESULT_ACCEPTED:
                raise UavmError(f"soak: the vehicle did not accept {name} at {hz:g} Hz ({ack})")
            out[msg_id] = hz
        return out

    def _wait_ack(self, command: int, sim_s: float) -> Any | None:
        start = self.clock_s
        deadline = time.monotonic() + STALL_WALL_S
        while self.clock_s < start + sim_s and time.monotonic() < deadline:
            msg = self.recv()
            if msg is not None and msg.get_type() == "COMMAND_ACK" and msg.command == command:
                return msg
        return None

    def id_of(self, name: str) -> int:
        return int(getattr(self.mavutil.mavlink, f"MAVLINK_MSG_ID_{name}"))

    def name_of(self, msg_id: int) -> str:
        entry = self.mavutil.mavlink.mavlink_map.get(msg_id)
        return entry.msgname if entry is not None else str(msg_id)

    def close(self) -> None:
        self.conn.close()


class ZenohMeter:
    """The measuring Zenoh subscriber (:func:`uavm_sitl.transport.zenoh_client.subscribe`) on every key of the vehicle."""

    def __init__(self, endpoint: str, sysid: int, dt_s: float) -> None:
        from uavm_sitl.contracts.protocol.zenoh_schema import Kind, key_of
        from uavm_sitl.transport.zenoh_client import subscribe

        self._lock = threading.Lock()
        self.keys = {kind: key_of(kind, sysid) for kind in Kind}
        self.trackers = {kind: ZenohKeyTracker(dt_s) for kind in Kind}
        self._kind_of = {cls: kind for kind, cls in _sample_classes().items()}
        self.errors: list[str] = []
        self.subscription = subscribe(endpoint, sysid, self._on_sample, on_error=self._on_error)

    def _on_sample(self, sample: Any) -> None:
        with self._lock:
            self.trackers[self._kind_of[type(sample)]].feed(sample.seq, sample.step, sample.t)

    def _on_error(self, key: str, exc: Exception) -> None:
        with self._lock:
            self.errors.append(f"{key}: {exc}")

    def received(self) -> int:
        with self._lock:
            return sum(t.seq.received for t in self.trackers.values())

    def snapshot(self) -> dict[str, Any]:
        with self._lock:
            keys = {self.keys[kind]: t.to_dict() for kind, t in self.trackers.items()}
            last_steps = {t.last_step for t in self.trackers.values()}
        return {"keys": keys, "same_last_step": len(last_steps) == 1 and None not in last_steps,
                "undecodable": list(self.errors)}  # fmt: skip

    def close(self) -> None:
        self.subscription.close()


def _sample_classes() -> dict[Any, type]:
    from uavm_sitl.contracts.protocol.zenoh_schema import (
        CommandWrenchSample,
        Kind,
        PassivitySample,
        WrenchSample,
    )

    return {Kind.WRENCH: WrenchSample, Kind.COMMAND_WRENCH: CommandWrenchSample, Kind.PASSIVITY: PassivitySample}


def _gcs(*args: str) -> list[str]:
    return [sys.executable, "-m", "gcs.cli", *args]


def default_out(base: Path) -> Path:
    """``base/runs/soak-YYYYmmdd-HHMMSS`` (not created)."""
    return base / "runs" / f"soak-{datetime.now().strftime('%Y%m%d-%H%M%S')}"


@dataclass
class _Mission:
    index: int
    process: subprocess.Popen[bytes]
    log: Path
    started_wall: float


class _Soak:
    """One soak run: starts everything, loops missions until the simulation time is reached, stops and checks."""

    def __init__(self, options: SoakOptions, out: Path) -> None:
        self.o = options
        self.out = out
        self.rng = random.Random(options.seed)
        self.report = SoakReport(options={"sim_s": options.sim_s, "seed": options.seed, "env": options.env,
                                          "window_s": options.window_s, "requested_hz": REQUESTED_HZ})  # fmt: skip
        self.report.out = str(out)
        self.rss: dict[str, list[tuple[float, float]]] = {"vehicle": [], "recorder": [], "soak": []}
        self.cpu: dict[str, tuple[float, float]] = {}  # name -> (simulation time, CPU s) at the latest sample
        self.loops: list[dict[str, Any]] = []
        self.mission: _Mission | None = None
        self.mission_outputs: list[Path] = []

    def run(self) -> SoakReport:
        from uavm_sitl.contracts.params import ParamSet
        from uavm_sitl.orchestration.testing import running_vehicle

        dt_s = float(ParamSet()["SIM_DT"])
        wall0 = time.monotonic()
        with ExitStack() as stack:
            vehicle = stack.enter_context(running_vehicle(env=self.o.env, speed="max", start="hover",
                                                          zenoh_delivery="block"))  # it checks every sample
            zenoh = ZenohMeter(vehicle.zenoh_endpoint, vehicle.system_id, dt_s)
            stack.callback(zenoh.close)
            meter = MavlinkMeter(vehicle.gcs_url, vehicle.system_id, self.o.window_s)
            stack.callback(meter.close)
            self._wait_heartbeat(meter)
            requested = meter.request_rates(REQUESTED_HZ)
            recorder_log = self.out / "record.log"
            recorder = self._start_recorder(vehicle, recorder_log)
            stack.callback(self._kill, recorder)
            stack.callback(self._kill_mission)  # a loop still flying when something fails or Ctrl-C
            self._wait_recorder(meter, recorder, recorder_log)
            # measure from the next whole second: every request has taken effect by then
            meter.measuring_from_s = math.floor(meter.clock_s) + 1.0
            end_s = meter.measuring_from_s + self.o.sim_s
            flight_wall0 = time.monotonic()
            alive = self._fly(meter, vehicle, recorder, end_s)
            self.report.flight_wall_s = time.monotonic() - flight_wall0
            sim_end = meter.clock_s
            recorder_code = self._stop(recorder, signal.SIGINT)
            vehicle_alive_at_end = vehicle.process.poll() is None
            vehicle_code = vehicle.stop()
            zenoh_settle(zenoh)
            self.report.wall_s = time.monotonic() - wall0
            self.report.sim_s = sim_end - meter.measuring_from_s
            self._check(meter, zenoh, requested, vehicle.stderr(), recorder_log, alive,
                        {"vehicle": (vehicle_alive_at_end, vehicle_code), "recorder": (alive["recorder"], recorder_code)})
        return self.report

    # --- start-up ---------------------------------------------------------------------------
    def _wait_heartbeat(self, meter: MavlinkMeter) -> None:
        deadline = time.monotonic() + STALL_WALL_S
        while time.monotonic() < deadline:
            msg = meter.recv()
            if msg is not None and msg.get_type() == "HEARTBEAT":
                return
        raise UavmError("soak: no heartbeat from the vehicle on its GCS link")

    def _start_recorder(self, vehicle: Any, log: Path) -> subprocess.Popen[bytes]:
        cmd = _gcs("record", "--connect", f"udpin://127.0.0.1:{vehicle.api_port}", "--zenoh", vehicle.zenoh_endpoint,
                   "--out", str(self.out / "flight.mcap"), "--force", "--json")  # fmt: skip
        with log.open("w") as handle:
            return subprocess.Popen(cmd, stdout=handle, stderr=subprocess.STDOUT)

    def _wait_recorder(self, meter: MavlinkMeter, recorder: subprocess.Popen[bytes], log: Path) -> None:
        """Until the recorder says it receives the Zenoh streams (the simulation runs on meanwhile)."""
        deadline = time.monotonic() + 60.0
        while time.monotonic() < deadline:
            meter.recv(0.1)  # keeps the link read while waiting, so its buffer never fills
            if "zenoh: receiving" in log.read_text():
                return
            if recorder.poll() is not None:
                raise UavmError(f"soak: the recorder stopped: {log.read_text().strip()[-500:]}")
        raise UavmError("soak: the recorder did not start receiving Zenoh within 60 s")

    # --- the flight -----------------------------------------------------------------------
    def _fly(self, meter: MavlinkMeter, vehicle: Any, recorder: subprocess.Popen[bytes], end_s: float) -> dict[str, bool]:
        """Mission loops until ``end_s`` (simulation time) and the last loop are done; RSS sampled meanwhile."""
        alive = {"vehicle": True, "recorder": True}
        next_rss = meter.clock_s
        start_s, wall0 = meter.clock_s, time.monotonic()
        next_progress = start_s + self.o.sim_s / 10
        pids = {"vehicle": vehicle.process.pid, "recorder": recorder.pid, "soak": _own_pid()}
        while True:
            meter.recv()
            now = meter.clock_s
            if now >= next_rss:
                for name, pid in pids.items():
                    kib, cpu = read_rss_kib(pid), read_cpu_s(pid)
                    if kib is not None:
                        self.rss[name].append((now, kib))
                    if cpu is not None:
                        self.cpu[name] = (now, cpu)
                next_rss = now + self.o.rss_interval_s
            if now >= next_progress:
                done = now - start_s
                print(f"uavm-sitl soak: {done:.0f}/{self.o.sim_s:g} s simulated, real-time factor "
                      f"{done / max(time.monotonic() - wall0, 1e-9):.2f}, {len(self.loops)} mission loops",
                      file=sys.stderr, flush=True)  # fmt: skip
                next_progress += self.o.sim_s / 10
            if vehicle.process.poll() is not None:
                alive["vehicle"] = False
                self.report.problems.append(f"the vehicle exited early (code {vehicle.process.returncode})")
                break
            if recorder.poll() is not None:
                alive["recorder"] = False
                self.report.problems.append(f"the recorder exited early (code {recorder.returncode})")
                break
            if time.monotonic() - meter.last_wall > STALL_WALL_S:
                self.report.problems.append(f"no MAVLink from the vehicle for {STALL_WALL_S:g} s of wall time at {now:.3f} s")
                alive["vehicle"] = False
                break
            self._tend_mission(vehicle, now, end_s)
            if now >= end_s and self.mission is None:
                break
        if self.mission is not None:  # the flight was cut short: the loop's outcome is that failure
            self._kill(self.mission.process)
            self._finish_mission(self.mission, meter.clock_s)
        return alive

    def _tend_mission(self, vehicle: Any, now: float, end_s: float) -> None:
        m = self.mission
        if m is not None:
            if m.process.poll() is None and time.monotonic() - m.started_wall > MISSION_WALL_S:
                self._kill(m.process)
            if m.process.poll() is not None:
                self._finish_mission(m, now)
                self.mission = None
        if self.mission is None and now < end_s:
            index = len(self.loops)
            path = self.out / "missions" / f"loop-{index:04d}.yaml"
            path.write_text(loop_mission(self.rng, index))
            log = path.with_suffix(".log")
            cmd = _gcs("mission", "run", str(path), "--connect", f"udpout://127.0.0.1:{vehicle.layout.api_local}", "--json")
            with log.open("w") as handle:
                process = subprocess.Popen(cmd, stdout=handle, stderr=subprocess.STDOUT)
            self.mission = _Mission(index, process, log, time.monotonic())
            self.loops.append({"index": index, "start_s": round(now, 3)})

    def _finish_mission(self, m: _Mission, now: float) -> None:
        code = m.process.wait()
        self.loops[m.index] |= {"end_s": round(now, 3), "exit": code}
        self.mission_outputs.append(m.log)

    # --- stopping ----------------------------------------------------------------------------
    @staticmethod
    def _stop(process: subprocess.Popen[bytes], sig: int) -> int:
        if process.poll() is None:
            process.send_signal(sig)
            try:
                process.wait(timeout=60)
            except subprocess.TimeoutExpired:
                process.kill()
                process.wait()
        return int(process.returncode)

    def _kill_mission(self) -> None:
        if self.mission is not None:
            self._kill(self.mission.process)

    @staticmethod
    def _kill(process: subprocess.Popen[bytes]) -> None:
        if process.poll() is None:
            process.kill()
            process.wait()

    # --- checks ---------------------------------------------------------------------------------
    def _check(self, meter: MavlinkMeter, zenoh: ZenohMeter, requested: Mapping[int, float], vehicle_err: str,
               recorder_log: Path, alive: Mapping[str, bool], exits: Mapping[str, tuple[bool, int]]) -> None:  # fmt: skip
        r = self.report
        self._check_exceptions(vehicle_err, recorder_log, alive, exits)
        self._check_zenoh(zenoh)
        self._check_mavlink(meter, requested)
        self._check_memory()
        r.mavlink["statustexts_sample"] = meter.statustexts[-20:]
        r.processes["cpu_s"] = {name: round(cpu, 2) for name, (_, cpu) in self.cpu.items()}
        (self.out / "vehicle.stderr.log").write_text(vehicle_err)

    def _check_exceptions(self, vehicle_err: str, recorder_log: Path, alive: Mapping[str, bool],
                          exits: Mapping[str, tuple[bool, int]]) -> None:  # fmt: skip
        r = self.report
        ok = True
        outputs = {"vehicle": vehicle_err, "recorder": recorder_log.read_text()}
        for path in self.mission_outputs:
            outputs[f"mission {path.stem}"] = path.read_text()
        for name, text in outputs.items():
            for line in error_lines(text):
                ok = False
                r.problems.append(f"{name}: {line}")
        for name, (alive_at_end, code) in exits.items():
            r.processes[name] = {"alive_at_end": alive_at_end and alive.get(name, True), "exit": code}
            if not (alive_at_end and alive.get(name, True)) or code != 0:
                ok = False
                r.problems.append(f"{name}: alive at the end {alive_at_end}, exit code {code}")
        failed = [loop for loop in self.loops if loop.get("exit") != 0]
        r.missions = {"loops": len(self.loops), "failed": len(failed), "failed_loops": failed[:10]}
        for loop in failed[:5]:
            tail = (self.out / "missions" / f"loop-{loop['index']:04d}.log").read_text().strip().splitlines()[-3:]
            r.problems.append(f"mission loop {loop['index']} exited {loop.get('exit')}: {' | '.join(tail)}")
        r.recorder = _recorder_summary(outputs["recorder"])
        losses = r.recorder.get("link_losses", 0)
        if losses:  # the vehicle never stops sending: a loss is the recorder's (or the link's) fault
            r.problems.append(f"recorder: reported the vehicle lost {losses} times")
        r.checks["exceptions"] = ok and not failed and bool(self.loops) and not losses

    def _check_zenoh(self, zenoh: ZenohMeter) -> None:
        r = self.report
        r.zenoh = zenoh.snapshot()
        keys_ok = all(k["ok"] for k in r.zenoh["keys"].values())
        dropped = r.recorder.get("zenoh_dropped")
        r.zenoh["recorder_dropped"] = dropped
        ok = keys_ok and r.zenoh["same_last_step"] and not r.zenoh["undecodable"] and dropped in (0, None)
        if not ok:
            r.problems.append(f"zenoh: keys ok {keys_ok}, same last step {r.zenoh['same_last_step']}, "
                              f"undecodable {len(r.zenoh['undecodable'])}, recorder dropped {dropped}")  # fmt: skip
        r.checks["zenoh"] = ok

    def _check_mavlink(self, meter: MavlinkMeter, requested: Mapping[int, float]) -> None:
        from firmware_sim.io.mavlink.messages import DEFAULT_INTERVALS_US

        r = self.report
        expected = expected_rates(DEFAULT_INTERVALS_US, requested)
        streams: dict[str, dict[str, Any]] = {}
        ok = True
        for msg_id, hz in sorted(expected.items(), key=lambda item: -item[1]):
            tracker = meter.streams.get(msg_id, RateTracker(self.o.window_s))
            event_id = EVENT_EXTRAS.get(meter.name_of(msg_id))
            events = None if event_id is None else meter.streams.get(meter.id_of(event_id))
            result = rate_result(tracker, hz, events=events)
            streams[meter.name_of(msg_id)] = result.to_dict()
            if not result.ok:
                ok = False
                r.problems.append(f"mavlink: {meter.name_of(msg_id)} at {result.rate_hz:.3f} Hz, requested {hz:g} Hz"
                                  f" ({result.windows_failed} of {result.windows_checked} windows off)")
        r.mavlink["streams"] = streams
        r.mavlink["rcvbuf_bytes"] = meter.rcvbuf_bytes
        r.mavlink["seq"] = {"received": meter.seq.received, "dropped": meter.seq.dropped,
                            "out_of_order": meter.seq.out_of_order, "gaps": meter.seq.gaps}  # fmt: skip
        r.checks["mavlink_rates"] = ok
        api = tlog_seq(self.out / "flight.tlog", meter.sysid)
        r.mavlink["api_seq_recorder"] = {"received": api.received, "dropped": api.dropped,
                                         "out_of_order": api.out_of_order, "gaps": api.gaps}  # fmt: skip
        r.checks["mavlink_seq"] = meter.seq.contiguous and api.contiguous
        if not meter.seq.contiguous:
            r.problems.append(f"mavlink: {meter.seq.dropped} messages dropped on the GCS link (seq gaps {meter.seq.gaps})")
        if not api.contiguous:
            r.problems.append(f"mavlink: {api.dropped} messages dropped on the API link as the recorder's tlog has it"
                              f" ({api.out_of_order} out of order; seq gaps {api.gaps})")

    def _check_memory(self) -> None:
        r = self.report
        ok = True
        with (self.out / "rss.csv").open("w") as csv:  # the raw samples, to recompute or plot
            csv.write("process,sim_s,vmrss_kib\n")
            for name, samples in self.rss.items():
                csv.writelines(f"{name},{t:.3f},{kib:.0f}\n" for t, kib in samples)
        for name, samples in self.rss.items():
            try:
                result = rss_growth(samples)
            except ValueError as exc:
                r.memory[name] = {"error": str(exc)}
                ok = ok if name == "soak" else False
                continue
            r.memory[name] = result.to_dict()
            if name != "soak" and not result.ok:  # the soak's own meters are reported, not judged
                ok = False
                r.problems.append(f"memory: {name} grew {result.growth * 100:.2f} % after the warm-up")
        r.checks["memory"] = ok


def zenoh_settle(zenoh: ZenohMeter, quiet_wall_s: float = 1.0, limit_wall_s: float = 10.0) -> None:
    """Wait (wall time, after the vehicle stopped) until no more Zenoh samples arrive."""
    deadline = time.monotonic() + limit_wall_s
    count = zenoh.received()
    quiet_since = time.monotonic()
    while time.monotonic() < deadline and time.monotonic() - quiet_since < quiet_wall_s:
        time.sleep(0.1)  # the vehicle has exited: this only lets in-flight samples land
        now = zenoh.received()
        if now != count:
            count, quiet_since = now, time.monotonic()


def tlog_seq(path: Path, sysid: int) -> SeqTracker:
    """MAVLink sequence numbers of vehicle ``sysid`` (component 1) in a tlog, as a recorder received them."""
    from pymavlink import mavutil

    tracker = SeqTracker(modulus=256)
    log = mavutil.mavlink_connection(str(path), robust_parsing=True)
    try:
        while (msg := log.recv_msg()) is not None:
            if msg.get_type() != "BAD_DATA" and msg.get_srcSystem() == sysid and msg.get_srcComponent() == 1:
                tracker.feed(msg.get_seq())
    finally:
        log.close()
    return tracker


def _own_pid() -> int:
    import os

    return os.getpid()


def _recorder_summary(text: str) -> dict[str, Any]:
    """The recorder's ``--json`` summary (the last JSON object of its output), or {} if none."""
    start = text.rfind("\n{")
    start = 0 if start < 0 and text.startswith("{") else start
    if start < 0:
        return {}
    try:
        value = json.loads(text[start:])
    except ValueError:
        return {}
    return value if isinstance(value, dict) else {}


def run_soak(options: SoakOptions) -> SoakReport:
    """Validate, create the output folder, fly the soak and return its report."""
    options.validate()
    out = options.out if options.out is not None else default_out(Path.cwd())
    try:
        (out / "missions").mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise UavmError(f"cannot create output folder {out}: {exc.strerror}") from None
    return _Soak(options, out).run()


def check_json_path(path: Path) -> None:
    """UavmError now, before an hour of flying, if the report could not be written at ``path``."""
    import os

    folder = path.parent if str(path.parent) else Path(".")
    existing = next((p for p in (folder, *folder.parents) if p.exists()), Path("."))
    if path.is_dir() or not existing.is_dir() or not os.access(existing, os.W_OK):
        raise UavmError(f"cannot write the report to {path}")


def write_json(report: SoakReport, path: Path) -> None:
    """The report as JSON at ``path``; UavmError if it cannot be written."""
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(json.dumps(report.to_dict(), indent=2) + "\n")
    except OSError as exc:
        raise UavmError(f"cannot write {path}: {exc.strerror}") from None


__all__ = ["MavlinkMeter", "RateResult", "RateTracker", "RssResult", "SeqTracker", "SoakOptions", "SoakReport",
           "ZenohKeyTracker", "ZenohMeter", "check_json_path", "error_lines", "expected_rates", "loop_mission", "rate_result",
           "read_rss_kib", "rss_growth", "run_soak", "write_json"]  # fmt: skip

