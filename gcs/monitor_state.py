"""The monitor's state model: MAVLink messages and Zenoh batches in, a :class:`Snapshot` out. Pure.

No sockets and no clocks: the I/O loop (:mod:`gcs.monitor`) passes every
message with the wall time (s, any monotonic origin) at which it arrived, so the
model is unit-tested with fabricated messages and times
(tests/unit/test_monitor_state.py).

Interface:

- :class:`MonitorState` -- ``feed_mavlink(msg, wall_s)`` (a pymavlink message;
  only the vehicle's, the first non-GCS system that sends a HEARTBEAT),
  ``feed_zenoh(batch, wall_s)``, ``set_zenoh_status(...)``, ``tick(wall_s)``
  (link-loss check) and ``snapshot(wall_s)``. ``sysid``, ``boot`` and
  ``sim_elapsed_s`` tell the loop when to (re)subscribe and when to stop.
- :class:`ZenohBatch` and :func:`batch_from_payload` -- one Zenoh put reduced to
  what the monitor shows (sequence range, first/last time, last record, number
  of PC-active or in-contact steps, peak force), without building a Python
  object per record: 1-3 us per single-step put, ~0.3 us per record in the
  50-record batches of ``--speed max``.
- :class:`Snapshot` (and the view dataclasses it nests) and :func:`snapshot_dict`
  (JSON-ready: tuples become lists, NaN/inf become null).
- :data:`EXPECTED_MAVLINK_HZ` -- the vehicle's default stream rates
  (:data:`uavm_sitl.contracts.stream_rates.DEFAULT_RATES_HZ`).

Clocks and windows:

- Rates are per second of **simulation time**, so a vehicle at ``--speed 10``
  shows the same rates as at 1x: MAVLink rates over the last
  :data:`MAVLINK_RATE_WINDOW_S` of ``time_boot_ms`` (messages without a time
  field take the time of the next message that has one), Zenoh rates over the
  last :data:`ZENOH_RATE_WINDOW_S` of the samples' own ``t``; each rate is the
  samples after the last arrival before the window over the time they span
  (:meth:`RateWindow.rate`). Expected Zenoh rate: 1 / SIM_DT, with SIM_DT = t / step.
- The PC's activity counts the steps with ``pc_z_active`` / ``pc_w_active`` among
  the passivity samples of the last :data:`PC_WINDOW_S` of simulation time; the
  contact, the steps with a non-zero environment force and the largest |F|
  among the wrench samples of that second (a contact shorter than a refresh
  still shows).
- The real-time factor is simulation seconds (``time_boot_ms``) per wall second
  over the last :data:`RTF_WINDOW_S` of wall time; 0 while the link is lost.
- The link is LOST after ``link_timeout_s`` of **wall** time without any message
  from the vehicle (a dead process has no simulation time); the snapshot also
  gives the wall seconds since the last HEARTBEAT.
- A new boot is a ``time_boot_ms`` lower than the last one (the vehicle process
  restarted): rates, sequence counters, Zenoh streams and the vehicle's state are
  reset; the STATUSTEXT log is kept, with a line of the monitor's own.
- MAVLink packet loss: gaps in the 8-bit sequence number of the vehicle's
  messages. Zenoh gaps: records missing between consecutive ``seq`` of a key
  (a lower ``seq`` restarts the stream's counters).

Frames: positions and velocities come in NED (LOCAL_POSITION_NED) and are shown
in NED and ENU (rel. home, the local frame's origin); attitude in MAVLink's
FRD/NED RPY and in the paper's FLU/ENU RPY (:mod:`uavm_sitl.contracts.protocol.frames`);
the end-effector in {f} FLU (as UAVM_EE_STATE carries it); contact forces in
{g} ENU (UAVM_EE_STATE's NED force is converted, the Zenoh wrench is ENU); eta_m
in {f} FLU.
"""

from __future__ import annotations

import dataclasses
import math
import struct
from collections import deque
from collections.abc import Iterable
from dataclasses import dataclass
from enum import IntEnum
from typing import Any, Final, NamedTuple

from gcs.json_values import finite_json
from uavm_sitl.contracts.errors import ProtocolError, UnknownModeError
from uavm_sitl.contracts.protocol.frames import enu_from_ned, yaw_enu_from_ned
from uavm_sitl.contracts.protocol.enums import (
    MavAutopilot,
    MavBatteryChargeState,
    MavLandedState,
    MavModeFlag,
    MavSeverity,
    MavState,
    MavType,
)
from uavm_sitl.contracts.protocol.px4_modes import mode_from_custom_mode
from uavm_sitl.contracts.protocol.zenoh_schema import (
    HEADER,
    PASSIVITY_RECORD,
    RECORD,
    SCHEMA_VERSION,
    WRENCH_RECORD,
    Kind,
    decode_header,
)
from uavm_sitl.contracts.stream_rates import DEFAULT_RATES_HZ

SCHEMA: Final = "uavm-gcs.monitor/1"
MAVLINK_RATE_WINDOW_S: Final = 2.0  # s of simulation time: two periods of the 1 Hz streams
ZENOH_RATE_WINDOW_S: Final = 1.0  # s of simulation time
PC_WINDOW_S: Final = 1.0  # s of simulation time ("steps active in the last second")
RTF_WINDOW_S: Final = 2.0  # s of wall time
#: s of simulation time a Zenoh stream may lag the MAVLink clock (a batch at --speed max spans 50 ms)
#: before its rate is measured up to the MAVLink clock instead of its own latest sample.
ZENOH_STALE_S: Final = 0.25
STALE_INTERVALS: Final = 2.5  # a stream silent for this many of its intervals is shown decaying
DEFAULT_LINK_TIMEOUT_S: Final = 3.0  # s of wall time without any message: link lost (MAVSDK's heartbeat timeout)
DEFAULT_LOG_LINES: Final = 200
EARLY_MESSAGES: Final = 64  # messages kept from before the vehicle's first HEARTBEAT, replayed when it comes

#: Default stream rates of the vehicle (Hz of simulation time), message name -> rate.
EXPECTED_MAVLINK_HZ: Final[dict[str, float]] = dict(DEFAULT_RATES_HZ)
ZENOH_KEYS: Final[dict[Kind, str]] = {
    Kind.WRENCH: "arm/wrench",
    Kind.COMMAND_WRENCH: "arm/command_wrench",
    Kind.PASSIVITY: "passivity",
}

_STATUSTEXT_CHUNK = 50  # bytes of text per STATUSTEXT; a shorter chunk ends a chunked text
_F64 = struct.Struct("<d")
_KIND_OF_BYTE: Final = {int(kind): kind for kind in Kind}

Vec3 = tuple[float, float, float]


# --- Zenoh batches ----------------------------------------------------------------------------
class ZenohBatch(NamedTuple):
    """One Zenoh put reduced to what the monitor needs.

    ``last`` holds the last record's fields after ``step`` and ``t`` in layout
    order (wrench kinds: force xyz N, torque xyz N*m; passivity: E_obs_z ...
    port_energy_m_spring_damper, then the two flags). Over all records:
    passivity: ``active_z`` / ``active_w`` the number with the PC active on each
    port; arm/wrench: ``active_z`` the number in contact (a non-zero force) and
    ``peak`` the largest force magnitude (N); otherwise 0.
    """

    kind: Kind
    seq0: int
    count: int
    step_last: int
    t_first: float  # s, simulation time of the first record
    t_last: float  # s, simulation time of the last record
    last: tuple[float, ...]
    active_z: int = 0
    active_w: int = 0
    peak: float = 0.0

    @property
    def next_seq(self) -> int:
        return self.seq0 + self.count


def batch_from_payload(payload: bytes, expected: Kind | None = None) -> ZenohBatch:
    """The :class:`ZenohBatch` of one payload (ProtocolError if malformed or of another kind than ``expected``)."""
    try:  # the common case without building a Header; decode_header says what is wrong otherwise
        version, kind_byte, count, seq0 = HEADER.unpack_from(payload, 0)
        kind = _KIND_OF_BYTE[kind_byte]
        ok = version == SCHEMA_VERSION and count > 0 and len(payload) == HEADER.size + count * RECORD[kind].size
    except (struct.error, KeyError):
        ok = False
    if not ok:
        header = decode_header(payload)
        kind, count, seq0 = header.kind, header.count, header.seq0  # not reached: decode_header raised
    if expected is not None and kind != expected:
        raise ProtocolError(f"payload kind {kind.name.lower()} received on a {Kind(expected).name.lower()} key")
    record = RECORD[kind]
    (t_first,) = _F64.unpack_from(payload, HEADER.size + 8)
    fields = record.unpack_from(payload, HEADER.size + (count - 1) * record.size)
    active_z = active_w = 0
    peak = 0.0
    if kind is Kind.PASSIVITY:
        size = PASSIVITY_RECORD.size  # the flags are the record's last two bytes: count them without unpacking
        data = bytes(payload)
        active_z = count - data[HEADER.size + size - 2 :: size].count(0)
        active_w = count - data[HEADER.size + size - 1 :: size].count(0)
    elif kind is Kind.WRENCH:  # a contact can be shorter than a refresh: every step counts
        squares = [fx * fx + fy * fy + fz * fz for _, _, fx, fy, fz, _, _, _ in
                   WRENCH_RECORD.iter_unpack(memoryview(payload)[HEADER.size :])]  # fmt: skip
        active_z = count - squares.count(0.0)
        peak = math.sqrt(max(squares))
    return ZenohBatch(kind, seq0, count, fields[0], t_first, fields[1], fields[2:], active_z, active_w, peak)


# --- views (what a snapshot shows) -----------------------------------------------------------------
@dataclass(frozen=True)
class UavView:
    """The UAV: HEARTBEAT, EXTENDED_SYS_STATE, LOCAL_POSITION_NED, GLOBAL_POSITION_INT, ATTITUDE."""

    mode: str | None = None  # PX4's label, e.g. "AUTO.LOITER"
    armed: bool | None = None
    system_status: str | None = None  # MAV_STATE without the prefix
    landed_state: str | None = None  # MAV_LANDED_STATE without the prefix
    position_enu_m: Vec3 | None = None  # rel. home (local frame origin), ENU
    position_ned_m: Vec3 | None = None
    velocity_enu_m_s: Vec3 | None = None
    velocity_ned_m_s: Vec3 | None = None
    altitude_rel_home_m: float | None = None
    lat_deg: float | None = None
    lon_deg: float | None = None
    attitude_frd_ned_deg: Vec3 | None = None  # roll, pitch, yaw as ATTITUDE carries them
    attitude_flu_enu_deg: Vec3 | None = None  # the paper's RPY of gR_f
    body_rates_frd_deg_s: Vec3 | None = None


@dataclass(frozen=True)
class EndEffectorView:
    """x_e and xdot_e in {f} FLU (UAVM_EE_STATE)."""

    t_s: float | None = None
    position_m: Vec3 | None = None
    rpy_deg: Vec3 | None = None
    velocity_m_s: Vec3 | None = None
    rpy_rate_deg_s: Vec3 | None = None


@dataclass(frozen=True)
class ContactView:
    """Contact: UAVM_EE_STATE (50 Hz, force converted to ENU) and the Zenoh arm/wrench stream (every step).

    The ``zenoh_*`` counts cover every step of the last second, so a contact
    shorter than a refresh (or than UAVM_EE_STATE's 20 ms) still shows.
    """

    contact: bool | None = None  # UAVM_EE_STATE.contact
    force_enu_n: Vec3 | None = None
    force_n: float | None = None  # magnitude
    zenoh_contact: bool | None = None  # a non-zero environment wrench
    zenoh_force_enu_n: Vec3 | None = None
    zenoh_force_n: float | None = None
    zenoh_torque_enu_nm: Vec3 | None = None
    zenoh_t_s: float | None = None
    zenoh_contact_steps: int = 0  # steps in contact among the wrench samples of the last PC_WINDOW_S
    zenoh_window_steps: int = 0  # wrench samples in that window
    zenoh_peak_force_n: float | None = None  # largest |F| in that window


@dataclass(frozen=True)
class PassivityView:
    """PO/PC of eqs. (24)-(25) and the port energies of eq. (8) (Zenoh passivity), latest sample + 1 s window."""

    t_s: float | None = None
    E_obs_z_j: float | None = None
    E_obs_w_j: float | None = None
    D_z_pc: float | None = None  # N*s/m
    D_w_pc: float | None = None  # N*m*s/rad
    pc_z_active: bool | None = None
    pc_w_active: bool | None = None
    active_z_steps: int = 0  # steps with the z-port PC active in the last PC_WINDOW_S
    active_w_steps: int = 0
    window_steps: int = 0  # passivity samples in that window
    port_energy_th_j: float | None = None
    port_energy_uav_j: float | None = None
    port_energy_m_j: float | None = None
    port_energy_m_spring_damper_j: float | None = None


@dataclass(frozen=True)
class CommandWrenchView:
    """eta_m (eq. 26, without g_m) in {f} FLU (Zenoh arm/command_wrench)."""

    t_s: float | None = None
    force_flu_n: Vec3 | None = None
    torque_flu_nm: Vec3 | None = None
    force_n: float | None = None
    torque_nm: float | None = None


@dataclass(frozen=True)
class BatteryView:
    """BATTERY_STATUS (SYS_STATUS until one arrives)."""

    voltage_v: float | None = None
    current_a: float | None = None
    remaining_pct: float | None = None
    consumed_mah: float | None = None
    charge_state: str | None = None


@dataclass(frozen=True)
class RateView:
    """One stream's rate (Hz of simulation time) against what the vehicle sends by default."""

    name: str
    rate_hz: float | None
    expected_hz: float | None
    count: int  # received in this boot


@dataclass(frozen=True)
class LinkView:
    """The MAVLink link: status, heartbeat age (wall s), packet loss, rates per message."""

    status: str  # "waiting" (no vehicle yet), "ok", "lost"
    sysid: int | None
    compid: int | None
    since_heartbeat_s: float | None  # wall
    since_message_s: float | None  # wall
    received: int  # messages this boot
    lost: int  # from sequence-number gaps, this boot
    loss_pct: float | None
    link_losses: int  # times the link was lost since the monitor started
    rates: tuple[RateView, ...]


@dataclass(frozen=True)
class ZenohStreamView:
    """One Zenoh key: rate (Hz of simulation time), expected (1 / SIM_DT), gaps in seq."""

    key: str
    rate_hz: float | None
    expected_hz: float | None
    samples: int  # this boot
    gaps: int  # places where seq jumped forward
    missing: int  # records missing in those gaps
    restarts: int  # times seq went back
    last_seq: int | None
    t_s: float | None  # simulation time of the latest sample
    since_sample_s: float | None  # wall


@dataclass(frozen=True)
class ZenohView:
    status: str  # "off", "waiting" (no sysid yet), "connecting", "connected", "unreachable"
    endpoint: str | None
    error: str | None
    decode_errors: int
    streams: tuple[ZenohStreamView, ...]


@dataclass(frozen=True)
class SimView:
    time_s: float | None  # simulation time of the vehicle (MAVLink time_boot_ms)
    boot: int  # 0 before the first vehicle message, 1 for the first boot seen, +1 per restart
    real_time_factor: float | None  # simulation s per wall s over RTF_WINDOW_S
    elapsed_s: float  # simulation time observed since the monitor started, summed over boots


@dataclass(frozen=True)
class LogLine:
    time_s: float | None  # simulation time when it arrived
    severity: int  # MAV_SEVERITY
    level: str  # its name
    text: str
    source: str  # "vehicle" (STATUSTEXT) or "monitor"


@dataclass(frozen=True)
class Snapshot:
    """Everything the view shows, at one wall time."""

    schema: str
    wall_s: float
    sim: SimView
    link: LinkView
    zenoh: ZenohView
    uav: UavView
    end_effector: EndEffectorView
    contact: ContactView
    passivity: PassivityView
    command_wrench: CommandWrenchView
    battery: BatteryView
    log: tuple[LogLine, ...]


def snapshot_dict(snapshot: Snapshot) -> dict[str, Any]:
    """``snapshot`` as JSON-ready data (NaN and infinities become None)."""
    return finite_json(dataclasses.asdict(snapshot))




# --- windows ------------------------------------------------------------------------------------
class RateWindow:
    """Arrivals of a stream, ``(t, n)`` with ``n`` samples at simulation time ``t``, over a sliding window."""

    __slots__ = ("_entries", "_sum", "count", "first_t", "window_s")

    def __init__(self, window_s: float) -> None:
        self.window_s = window_s
        self._entries: deque[tuple[float, int]] = deque()
        self._sum = 0
        self.count = 0  # all samples ever added
        self.first_t: float | None = None

    def add(self, t: float, n: int = 1) -> None:
        if self.first_t is None:
            self.first_t = t
        self._entries.append((t, n))
        self._sum += n
        self.count += n

    def _prune(self, now: float) -> None:
        """Drop what lies before the window, but keep the last arrival before it as the anchor of the span."""
        entries, start = self._entries, now - self.window_s
        while len(entries) > 1 and entries[1][0] <= start:
            self._sum -= entries.popleft()[1]

    def rate(self, now: float) -> float | None:
        """Samples per second of simulation time at ``now``; None until two arrivals are known.

        The samples after the anchor (the last arrival before the window, or the
        first ever) over the time from it to the latest arrival: exact for a
        periodic stream whatever the phase of ``now``, even with a single period
        in the window (counting in a fixed window would give 0.5 or 1.5 Hz for a
        1 Hz stream whose stamps jitter at the window's edge). A stream silent
        for longer than STALE_INTERVALS of its own intervals decays as
        samples / (now - anchor), and shows 0 once nothing is left in the window.
        """
        if self.first_t is None:
            return None
        self._prune(now)
        entries = self._entries
        (t0, n0), (t1, _) = entries[0], entries[-1]
        if t1 <= now - self.window_s:
            return 0.0
        if len(entries) < 2 or t1 <= t0:
            return None
        arrivals = self._sum - n0
        if now - t1 > STALE_INTERVALS * (t1 - t0) / arrivals:
            return arrivals / (now - t0)
        return arrivals / (t1 - t0)


class StepWindow:
    """Batches of the last ``window_s`` of simulation time: steps, two counts of steps, the peak of a value."""

    def __init__(self, window_s: float) -> None:
        self.window_s = window_s
        self._entries: deque[tuple[float, int, int, int, float]] = deque()
        self.steps = self.count_a = self.count_b = 0

    def add(self, t: float, steps: int, count_a: int = 0, count_b: int = 0, peak: float = 0.0) -> None:
        self._entries.append((t, steps, count_a, count_b, peak))
        self.steps += steps
        self.count_a += count_a
        self.count_b += count_b

    def prune(self, now: float) -> None:
        """Drop the batches at or before ``now - window_s``."""
        start = now - self.window_s
        while self._entries and self._entries[0][0] <= start:
            _, n, a, b, _ = self._entries.popleft()
            self.steps -= n
            self.count_a -= a
            self.count_b -= b

    def peak(self) -> float:
        return max((e[4] for e in self._entries), default=0.0)


class _ZenohStream:
    """Counters of one key in this boot."""

    def __init__(self, key: str) -> None:
        self.key = key
        self.rate = RateWindow(ZENOH_RATE_WINDOW_S)
        self.next_seq: int | None = None
        self.gaps = self.missing = self.restarts = 0
        self.last: ZenohBatch | None = None
        self.wall_s: float | None = None
        self.dt: float | None = None  # SIM_DT inferred from t = step * dT

    def add(self, batch: ZenohBatch, wall_s: float) -> bool:
        """Count ``batch``; False when seq went back (the stream restarted: the caller resets it)."""
        if self.next_seq is not None and batch.seq0 < self.next_seq:
            return False
        if self.next_seq is not None and batch.seq0 > self.next_seq:
            self.gaps += 1
            self.missing += batch.seq0 - self.next_seq
        self.next_seq = batch.next_seq
        self.rate.add(batch.t_last, batch.count)
        self.last, self.wall_s = batch, wall_s
        if batch.step_last > 0:
            self.dt = batch.t_last / batch.step_last
        return True

    def view(self, wall_s: float, restarts: int, sim_now: float | None) -> ZenohStreamView:
        last = self.last
        t = None if last is None else last.t_last
        now = t
        if t is not None and sim_now is not None and sim_now - t > ZENOH_STALE_S:
            now = sim_now  # measured up to the vehicle's clock, so a stream that stopped falls to 0
        return ZenohStreamView(
            key=self.key,
            rate_hz=None if now is None else self.rate.rate(now),
            expected_hz=None if not self.dt else 1.0 / self.dt,
            samples=self.rate.count,
            gaps=self.gaps,
            missing=self.missing,
            restarts=restarts,
            last_seq=None if last is None else last.next_seq - 1,
            t_s=t,
            since_sample_s=None if self.wall_s is None else max(0.0, wall_s - self.wall_s),
        )


# --- the model ------------------------------------------------------------------------------------
class MonitorState:
    """What the monitor knows about one vehicle, from its MAVLink messages and Zenoh batches."""

    def __init__(self, *, link_timeout_s: float = DEFAULT_LINK_TIMEOUT_S, log_lines: int = DEFAULT_LOG_LINES) -> None:
        if not link_timeout_s > 0:
            raise ValueError(f"link_timeout_s must be > 0, got {link_timeout_s}")
        self.link_timeout_s = link_timeout_s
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

    def _heartbeat(self, msg: Any, wall_s: float) -> None:
        self._last_hb_wall = wall_s
        try:
            mode = mode_from_custom_mode(int(msg.custom_mode)).label
        except UnknownModeError:
            mode = f"custom {int(msg.custom_mode):#010x}"
        self._uav["mode"] = mode
        self._uav["armed"] = bool(msg.base_mode & MavModeFlag.SAFETY_ARMED)
        self._uav["system_status"] = _name(MavState, msg.system_status)

    def _extended_sys_state(self, msg: Any, wall_s: float) -> None:
        self._uav["landed_state"] = _name(MavLandedState, msg.landed_state)

    def _local_position(self, msg: Any, wall_s: float) -> None:
        ned, vned = (msg.x, msg.y, msg.z), (msg.vx, msg.vy, msg.vz)
        self._uav.update(position_ned_m=ned, position_enu_m=enu_from_ned(ned), velocity_ned_m_s=vned,
                         velocity_enu_m_s=enu_from_ned(vned))  # fmt: skip

    def _global_position(self, msg: Any, wall_s: float) -> None:
        self._uav.update(lat_deg=msg.lat * 1e-7, lon_deg=msg.lon * 1e-7, altitude_rel_home_m=msg.relative_alt * 1e-3)

    def _attitude(self, msg: Any, wall_s: float) -> None:
        roll, pitch, yaw = msg.roll, msg.pitch, msg.yaw
        flu = (roll, -pitch, yaw_enu_from_ned(yaw))  # roll_frd = roll_flu, pitch_frd = -pitch_flu
        self._uav.update(attitude_frd_ned_deg=_deg((roll, pitch, yaw)), attitude_flu_enu_deg=_deg(flu),
                         body_rates_frd_deg_s=_deg((msg.rollspeed, msg.pitchspeed, msg.yawspeed)))  # fmt: skip

    def _ee_state(self, msg: Any, wall_s: float) -> None:
        self._ee = EndEffectorView(
            t_s=msg.time_boot_ms / 1000.0,
            position_m=(msg.x, msg.y, msg.z),
            rpy_deg=_deg((msg.roll, msg.pitch, msg.yaw)),
            velocity_m_s=(msg.vx, msg.vy, msg.vz),
            rpy_rate_deg_s=_deg((msg.roll_rate, msg.pitch_rate, msg.yaw_rate)),
        )
        force = enu_from_ned((msg.force_x, msg.force_y, msg.force_z))
        self._contact = {"contact": bool(msg.contact), "force_enu_n": force, "force_n": _norm(force)}

    def _sys_status(self, msg: Any, wall_s: float) -> None:
        if self._battery_from_status:
            return  # BATTERY_STATUS has more
        self._battery = BatteryView(
            voltage_v=None if msg.voltage_battery == 0xFFFF else msg.voltage_battery / 1000.0,
            current_a=None if msg.current_battery == -1 else msg.current_battery / 100.0,
            remaining_pct=None if msg.battery_remaining == -1 else float(msg.battery_remaining),
        )

    def _battery_status(self, msg: Any, wall_s: float) -> None:
        self._battery_from_status = True
        cells = [v for v in msg.voltages if v != 0xFFFF]
        self._battery = BatteryView(
            voltage_v=sum(cells) / 1000.0 if cells else None,
            current_a=None if msg.current_battery == -1 else msg.current_battery / 100.0,
            remaining_pct=None if msg.battery_remaining == -1 else float(msg.battery_remaining),
            consumed_mah=None if msg.current_consumed == -1 else float(msg.current_consumed),
            charge_state=_name(MavBatteryChargeState, getattr(msg, "charge_state", 0)),
        )

    def _statustext(self, msg: Any, wall_s: float) -> None:
        ident = int(getattr(msg, "id", 0) or 0)
        text = str(msg.text)
        if ident == 0:
            self._add_log(int(msg.severity), text, "vehicle")
            return
        severity, parts = self._chunks.setdefault(ident, (int(msg.severity), []))
        parts.append(text)
        if len(text.encode("ascii", "replace")) < _STATUSTEXT_CHUNK:  # the last chunk is short (NUL-terminated)
            del self._chunks[ident]
            self._add_log(severity, "".join(parts), "vehicle")
        elif len(self._chunks) > 16:  # bounded: an id whose last chunk was lost
            self._chunks.pop(next(iter(self._chunks)))

    # --- log --------------------------------------------------------------------------------
    def _add_log(self, severity: int, text: str, source: str) -> None:
        self._log.append(LogLine(self.sim_time_s, severity, _name(MavSeverity, severity), text, source))

    def _note(self, severity: int, text: str) -> None:
        self._add_log(severity, text, "monitor")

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


_HANDLERS = {
    "HEARTBEAT": MonitorState._heartbeat,
    "EXTENDED_SYS_STATE": MonitorState._extended_sys_state,
    "LOCAL_POSITION_NED": MonitorState._local_position,
    "GLOBAL_POSITION_INT": MonitorState._global_position,
    "ATTITUDE": MonitorState._attitude,
    "UAVM_EE_STATE": MonitorState._ee_state,
    "SYS_STATUS": MonitorState._sys_status,
    "BATTERY_STATUS": MonitorState._battery_status,
    "STATUSTEXT": MonitorState._statustext,
}


def _name(kind: type[IntEnum], value: int) -> str:
    """The entry's name without the enum's prefix (``MavState.ACTIVE`` -> ``"ACTIVE"``), the number if unknown."""
    try:
        return kind(value).name
    except ValueError:
        return str(value)


def _deg(v: tuple[float, float, float]) -> Vec3:
    return (math.degrees(v[0]), math.degrees(v[1]), math.degrees(v[2]))


def _vec3(values: tuple[float, ...], start: int) -> Vec3:
    return (values[start], values[start + 1], values[start + 2])


def _norm(v: Iterable[float]) -> float:
    return math.sqrt(sum(x * x for x in v))


def _since(now: float, then: float | None) -> float | None:
    return None if then is None else max(0.0, now - then)
