"""The monitor's pure state model (gcs/monitor_state/) and its view, fed with real MAVLink 2 frames and Zenoh payloads.

MAVLink messages are encoded with the project's dialect, packed with a sequence
number and parsed back, as they arrive from a socket; a fake vehicle emits them
on the vehicle's default schedule in simulation time. Zenoh payloads come from
the schema's own encoder. Wall times are plain numbers: the model reads no clock.
"""

from __future__ import annotations

import json
import math
from collections.abc import Iterator
from typing import Any

import pytest

from gcs.monitor_state import (
    EXPECTED_MAVLINK_HZ,
    SCHEMA,
    MonitorState,
    RateWindow,
    Snapshot,
    batch_from_payload,
    snapshot_dict,
)
from gcs.monitor_view import render_text
from uavm_sitl.contracts.errors import ProtocolError
from uavm_sitl.contracts.protocol.dialect import load_dialect
from uavm_sitl.contracts.protocol.enums import MavAutopilot, MavModeFlag
from uavm_sitl.contracts.protocol.px4_modes import Px4Mode
from uavm_sitl.contracts.protocol.zenoh_schema import Kind, decode, encode

_d = load_dialect()
DT = 0.001


# --- MAVLink helpers ----------------------------------------------------------------------------
def message(name: str, **fields: Any) -> Any:
    """A ``name`` message of the dialect with ``fields`` set and every other field zero."""
    cls = getattr(_d, f"MAVLink_{name.lower()}_message")
    lengths = dict(zip(cls.ordered_fieldnames, cls.array_lengths, strict=True))
    values: list[Any] = []
    for field, ftype in zip(cls.fieldnames, cls.fieldtypes, strict=True):
        if field in fields:
            values.append(fields[field])
        elif ftype == "char":
            values.append(b"")
        else:
            values.append([0] * lengths[field] if lengths[field] else 0)
    return cls(*values)


class Sender:
    """One MAVLink component: packs messages with its sequence number, returns them as parsed from the wire."""

    def __init__(self, sysid: int = 1, compid: int = 1) -> None:
        self.tx = _d.MAVLink(None, srcSystem=sysid, srcComponent=compid)
        self.rx = _d.MAVLink(None)

    def wire(self, msg: Any, *, drop: bool = False) -> Any | None:
        """``msg`` after a trip over the wire (None when ``drop``: the sequence number is used up all the same)."""
        buf = msg.pack(self.tx)
        self.tx.seq = (self.tx.seq + 1) % 256
        return None if drop else self.rx.decode(bytearray(buf))


def heartbeat(mode: Px4Mode = Px4Mode.AUTO_LOITER, armed: bool = True, mav_type: int = 4) -> Any:
    base = 1 | (MavModeFlag.SAFETY_ARMED if armed else 0)
    return message("HEARTBEAT", type=mav_type, autopilot=MavAutopilot.PX4, base_mode=base, custom_mode=int(mode),
                   system_status=4)  # fmt: skip


class FakeVehicle:
    """Emits the vehicle's default streams (EXPECTED_MAVLINK_HZ) step by step in simulation time, like its scheduler."""

    def __init__(self, sysid: int = 1, rates: dict[str, float] | None = None) -> None:
        self.sender = Sender(sysid)
        self.intervals_us = {name: round(1e6 / hz) for name, hz in (rates or EXPECTED_MAVLINK_HZ).items()}
        self.next_due = dict.fromkeys(self.intervals_us, 0)
        self.t_us = 0

    def build(self, name: str) -> Any:
        t_ms = self.t_us // 1000
        if name == "HEARTBEAT":
            return heartbeat()
        if name == "ATTITUDE":
            return message(name, time_boot_ms=t_ms, roll=0.1, pitch=-0.2, yaw=math.pi / 2)
        if name == "LOCAL_POSITION_NED":
            return message(name, time_boot_ms=t_ms, x=1.0, y=2.0, z=-3.0, vx=0.1, vy=0.2, vz=-0.3)
        if name == "UAVM_EE_STATE":
            return message(name, time_boot_ms=t_ms, x=0.3, z=-0.75, force_x=-20.0, contact=1)
        fields = {"time_boot_ms": t_ms} if "time_boot_ms" in getattr(_d, f"MAVLink_{name.lower()}_message").fieldnames else {}
        return message(name, **fields)

    def steps(self, seconds: float, drop_every: int = 0) -> Iterator[tuple[float, Any]]:
        """(simulation time s, message) for ``seconds`` of steps of 1 ms; every ``drop_every``-th frame lost."""
        end = self.t_us + round(seconds * 1e6)
        sent = 0
        while self.t_us < end:
            for name, interval in self.intervals_us.items():
                if self.t_us >= self.next_due[name]:
                    following = self.next_due[name] + interval
                    self.next_due[name] = following if following > self.t_us else self.t_us + interval
                    sent += 1
                    msg = self.sender.wire(self.build(name), drop=bool(drop_every) and sent % drop_every == 0)
                    if msg is not None:
                        yield self.t_us / 1e6, msg
            self.t_us += 1000


def run(state: MonitorState, vehicle: FakeVehicle, seconds: float, wall0: float = 0.0, speed: float = 1.0,
        drop_every: int = 0) -> float:  # fmt: skip
    """Feed ``seconds`` of the vehicle at ``speed`` x real time from wall time ``wall0``; the last wall time."""
    start = vehicle.t_us / 1e6
    wall = wall0
    for t, msg in vehicle.steps(seconds, drop_every):
        wall = wall0 + (t - start) / speed
        state.feed_mavlink(msg, wall)
    return wall


def rates(snapshot: Snapshot) -> dict[str, float | None]:
    return {r.name: r.rate_hz for r in snapshot.link.rates}


# --- Zenoh helpers ------------------------------------------------------------------------------
def wrench_records(first_step: int, n: int, force: tuple[float, float, float] = (0.0, 0.0, 0.0)) -> list[tuple]:
    return [(k, k * DT, *force, 0.0, 0.0, 0.0) for k in range(first_step, first_step + n)]


def passivity_records(first_step: int, n: int, active_z: bool = False, active_w: bool = False) -> list[tuple]:
    return [(k, k * DT, 0.5, 0.25, 2.0 if active_z else 0.0, 0.0, 1.0, 2.0, 3.0, 4.0, active_z, active_w)
            for k in range(first_step, first_step + n)]  # fmt: skip


def state_records(first_step: int, n: int) -> list[tuple]:
    half = (1.0, 2.0, 3.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, *[0.1] * 6)
    return [(k, k * DT, *half, *half) for k in range(first_step, first_step + n)]


def feed_steps(state: MonitorState, kind: Kind, first_step: int, n: int, batch: int, wall: float = 0.0, **kw: Any) -> None:
    """``n`` steps of ``kind`` from ``first_step``, ``batch`` records per payload, seq = step."""
    make = {Kind.PASSIVITY: passivity_records, Kind.STATE: state_records}.get(kind, wrench_records)
    for k in range(first_step, first_step + n, batch):
        count = min(batch, first_step + n - k)
        state.feed_zenoh(batch_from_payload(encode(kind, k, make(k, count, **kw)), kind), wall)


# --- Zenoh batches ------------------------------------------------------------------------------
@pytest.mark.parametrize("count", [1, 7, 50])
def test_a_passivity_batch_keeps_the_last_record_and_counts_the_active_steps(count: int) -> None:
    records = [(100 + i, (100 + i) * DT, 0.1 * i, -0.2 * i, float(i), 2.0 * i, 1.0, 2.0, 3.0, 4.0, i % 3 == 0, i % 2 == 1)
               for i in range(count)]  # fmt: skip
    payload = encode(Kind.PASSIVITY, 500, records)
    batch = batch_from_payload(payload, Kind.PASSIVITY)
    samples = decode(payload)
    assert (batch.seq0, batch.count, batch.next_seq) == (500, count, 500 + count)
    assert (batch.t_first, batch.t_last, batch.step_last) == (samples[0].t, samples[-1].t, samples[-1].step)
    last = samples[-1]
    assert batch.last == (last.E_obs_z, last.E_obs_w, last.D_z_pc, last.D_w_pc, last.port_energy_th,
                          last.port_energy_uav, last.port_energy_m, last.port_energy_m_spring_damper,
                          last.pc_z_active, last.pc_w_active)  # fmt: skip
    assert batch.active_z == sum(s.pc_z_active for s in samples)
    assert batch.active_w == sum(s.pc_w_active for s in samples)


def test_a_wrench_batch_counts_contact_steps_and_the_peak_force() -> None:
    records = wrench_records(0, 5) + wrench_records(5, 1, (3.0, 4.0, 0.0)) + wrench_records(6, 2, (0.0, 0.0, -2.0))
    batch = batch_from_payload(encode(Kind.WRENCH, 0, records), Kind.WRENCH)
    assert (batch.active_z, batch.peak) == (3, 5.0)
    assert batch.last == (0.0, 0.0, -2.0, 0.0, 0.0, 0.0)


def test_a_payload_of_the_wrong_kind_or_malformed_is_refused() -> None:
    payload = encode(Kind.WRENCH, 0, wrench_records(0, 2))
    with pytest.raises(ProtocolError, match="received on a passivity key"):
        batch_from_payload(payload, Kind.PASSIVITY)
    with pytest.raises(ProtocolError):
        batch_from_payload(payload[:-1], Kind.WRENCH)


# --- MAVLink: vehicle, rates, loss --------------------------------------------------------------
def test_only_the_vehicle_is_monitored_and_what_it_sent_before_its_heartbeat_is_kept() -> None:
    state = MonitorState()
    gcs, other, vehicle = Sender(255, 190), Sender(7, 1), Sender(3, 1)
    assert not state.feed_mavlink(gcs.wire(heartbeat(mav_type=6)), 0.0)  # a GCS is not a vehicle
    text = vehicle.wire(message("STATUSTEXT", severity=6, text=b"Contact made at t=0.000 s (20.0 N)"))
    assert not state.feed_mavlink(text, 0.1)  # no vehicle yet: kept for later
    assert state.snapshot(0.1).link.status == "waiting"
    assert state.feed_mavlink(vehicle.wire(heartbeat()), 0.2)
    assert not state.feed_mavlink(other.wire(heartbeat()), 0.3)
    snap = state.snapshot(0.3)
    assert (state.sysid, snap.link.sysid, snap.link.status, snap.sim.boot) == (3, 3, "ok", 1)
    assert (snap.uav.mode, snap.uav.armed, snap.uav.system_status) == ("AUTO.LOITER", True, "ACTIVE")
    assert [line.text for line in snap.log if line.source == "vehicle"] == ["Contact made at t=0.000 s (20.0 N)"]


def test_following_one_system_id_ignores_the_other_vehicles_of_a_fleet() -> None:
    state = MonitorState(follow_sysid=3)
    first, followed = Sender(2, 1), Sender(3, 1)
    assert not state.feed_mavlink(first.wire(heartbeat()), 0.0)  # heard first, but not the one asked for
    assert not state.feed_mavlink(first.wire(message("STATUSTEXT", severity=6, text=b"not mine")), 0.1)
    assert state.sysid is None
    assert state.feed_mavlink(followed.wire(heartbeat()), 0.2)
    assert not state.feed_mavlink(first.wire(heartbeat()), 0.3)
    snap = state.snapshot(0.3)
    assert (state.sysid, snap.link.sysid) == (3, 3)
    assert not [line for line in snap.log if line.source == "vehicle"]


@pytest.mark.parametrize("speed", [1.0, 10.0])
def test_mavlink_rates_are_per_second_of_simulation_time(speed: float) -> None:
    state, vehicle = MonitorState(), FakeVehicle()
    wall = run(state, vehicle, 3.0, speed=speed)
    snap = state.snapshot(wall)
    assert rates(snap) == pytest.approx(EXPECTED_MAVLINK_HZ, rel=0.02)
    assert snap.sim.real_time_factor == pytest.approx(speed, rel=0.02)
    assert (snap.link.lost, snap.link.loss_pct) == (0, 0.0)
    assert snap.sim.elapsed_s == pytest.approx(2.98)  # first to last ATTITUDE


def test_a_stream_that_stops_falls_to_zero() -> None:
    state, vehicle = MonitorState(), FakeVehicle()
    run(state, vehicle, 2.5)
    del vehicle.intervals_us["UAVM_EE_STATE"]
    wall = run(state, vehicle, 2.5, wall0=2.5)
    assert rates(state.snapshot(wall))["UAVM_EE_STATE"] == 0.0


def test_rates_are_estimated_before_a_whole_window() -> None:
    window = RateWindow(2.0)
    assert window.rate(0.0) is None
    for k in range(6):  # 50 Hz for 0.1 s
        window.add(k * 0.02)
    assert window.rate(0.1) == pytest.approx(50.0)
    assert window.count == 6


@pytest.mark.parametrize("now", [2.0, 2.01, 2.5, 2.99])
def test_a_slow_stream_is_measured_whatever_the_phase_of_the_window(now: float) -> None:
    window = RateWindow(2.0)
    for t in (0.0, 1.0, 2.0)[: 2 if now < 2.01 else 3]:  # at now = 2.0 the third has not been stamped yet
        window.add(t)
    assert window.rate(now) == pytest.approx(1.0)


def test_a_silent_stream_decays_to_zero() -> None:
    window = RateWindow(2.0)
    for k in range(101):  # 50 Hz for 2 s
        window.add(k * 0.02)
    assert window.rate(2.04) == pytest.approx(50.0)  # within its intervals: unchanged
    assert window.rate(2.5) == pytest.approx(75 / 2.0)  # silent for 25 intervals: decaying (anchor at 0.5 s)
    assert window.rate(4.0) == 0.0  # nothing left in the window


def test_packet_loss_comes_from_gaps_in_the_sequence_numbers() -> None:
    state, vehicle = MonitorState(), FakeVehicle()
    wall = run(state, vehicle, 3.0, drop_every=10)  # over several wraps of the 8-bit sequence number
    link = state.snapshot(wall).link
    total = link.received + link.lost
    assert total > 2 * 256
    assert link.lost == pytest.approx(total / 10, abs=1)
    assert link.loss_pct == pytest.approx(10.0, abs=0.2)


def test_positions_and_attitudes_are_shown_in_both_frames() -> None:
    state, vehicle = MonitorState(), FakeVehicle()
    snap = state.snapshot(run(state, vehicle, 0.1))
    u = snap.uav
    assert u.position_ned_m == pytest.approx((1.0, 2.0, -3.0))
    assert u.position_enu_m == pytest.approx((2.0, 1.0, 3.0))
    assert u.velocity_enu_m_s == pytest.approx((0.2, 0.1, 0.3))
    assert u.attitude_frd_ned_deg == pytest.approx((math.degrees(0.1), math.degrees(-0.2), 90.0), abs=1e-4)
    assert u.attitude_flu_enu_deg == pytest.approx((math.degrees(0.1), math.degrees(0.2), 0.0), abs=1e-4)  # facing north
    c = snap.contact
    assert (c.contact, c.force_n) == (True, pytest.approx(20.0))
    assert c.force_enu_n == pytest.approx((0.0, -20.0, 0.0))  # NED -x (south) is ENU -y
    assert snap.end_effector.position_m == pytest.approx((0.3, 0.0, -0.75))


def test_a_chunked_statustext_is_joined() -> None:
    state, sender = MonitorState(), Sender()
    state.feed_mavlink(sender.wire(heartbeat()), 0.0)
    text = "PC active: z port, E_obs,z -0.12 J at t=1.234 s, and a little more text"
    first, second = text[:50].encode(), text[50:].encode()
    state.feed_mavlink(sender.wire(message("STATUSTEXT", severity=4, text=first, id=7, chunk_seq=0)), 0.1)
    assert [line.text for line in state.snapshot(0.1).log if line.source == "vehicle"] == []
    state.feed_mavlink(sender.wire(message("STATUSTEXT", severity=4, text=second, id=7, chunk_seq=1)), 0.2)
    lines = [line for line in state.snapshot(0.2).log if line.source == "vehicle"]
    assert [(line.text, line.level) for line in lines] == [(text, "WARNING")]


# --- link loss and restarts ---------------------------------------------------------------------
def test_the_link_is_lost_after_the_timeout_and_resumes_with_the_next_message() -> None:
    state, vehicle = MonitorState(link_timeout_s=1.5), FakeVehicle()
    wall = run(state, vehicle, 2.0)
    state.tick(wall + 1.4)
    assert state.snapshot(wall + 1.4).link.status == "ok"
    state.tick(wall + 1.6)
    snap = state.snapshot(wall + 4.0)
    assert (snap.link.status, snap.link.link_losses) == ("lost", 1)
    assert snap.link.since_heartbeat_s == pytest.approx(4.0 + (2.0 - 1.0), abs=0.03)  # last heartbeat at t = 1 s
    assert snap.sim.real_time_factor == 0.0
    assert "link lost" in snap.log[-1].text
    wall = run(state, vehicle, 2.0, wall0=wall + 4.0)  # the same process again (e.g. a network outage)
    snap = state.snapshot(wall)
    assert (snap.link.status, snap.sim.boot, snap.link.link_losses) == ("ok", 1, 1)
    assert any("link resumed" in line.text for line in snap.log)
    assert snap.sim.real_time_factor == pytest.approx(1.0, rel=0.02)


def test_a_restarted_vehicle_is_a_new_boot_with_fresh_counters() -> None:
    state = MonitorState(link_timeout_s=1.0)
    old = FakeVehicle()
    wall = run(state, old, 3.0, drop_every=50)
    feed_steps(state, Kind.PASSIVITY, 0, 3000, 50, wall)
    before = state.snapshot(wall)
    assert before.link.lost > 0 and before.zenoh.streams[2].samples == 3000
    state.tick(wall + 2.0)
    assert state.link_status == "lost"
    new = FakeVehicle()  # a new process: time_boot_ms and sequence numbers from 0
    wall = run(state, new, 0.5, wall0=wall + 5.0)
    snap = state.snapshot(wall)
    assert (snap.link.status, snap.sim.boot) == ("ok", 2)
    assert snap.sim.time_s == pytest.approx(0.48)  # the last ATTITUDE
    assert snap.link.lost == 0 and snap.link.received < before.link.received
    assert snap.zenoh.streams[2].samples == 0 and snap.passivity.t_s is None  # Zenoh waits for the new subscription
    assert snap.uav.mode == "AUTO.LOITER"  # from the new boot's first HEARTBEAT, which came before the restart showed
    assert rates(snap)["ATTITUDE"] == pytest.approx(50.0, rel=0.05)
    assert snap.sim.elapsed_s == pytest.approx(2.98 + 0.48)  # summed over the boots
    assert any("vehicle restarted" in line.text for line in snap.log)


# --- Zenoh streams ------------------------------------------------------------------------------
@pytest.mark.parametrize("batch", [1, 50])
def test_zenoh_rates_are_per_second_of_simulation_time_whatever_the_batching(batch: int) -> None:
    state = MonitorState()
    for kind in Kind:
        feed_steps(state, kind, 0, 2500, batch)
    for stream in state.snapshot(1.0).zenoh.streams:
        assert stream.rate_hz == pytest.approx(1000.0, rel=1e-6)
        assert stream.expected_hz == pytest.approx(1000.0)
        assert (stream.samples, stream.gaps, stream.last_seq, stream.t_s) == (2500, 0, 2499, pytest.approx(2.499))


def test_gaps_in_the_zenoh_sequence_numbers_are_counted_and_a_lower_one_restarts_the_stream() -> None:
    state = MonitorState()
    feed_steps(state, Kind.WRENCH, 0, 100, 10)
    feed_steps(state, Kind.WRENCH, 130, 100, 10)  # 30 records lost
    feed_steps(state, Kind.WRENCH, 240, 10, 10)  # 10 more
    stream = state.snapshot(0.0).zenoh.streams[0]
    assert (stream.gaps, stream.missing, stream.samples, stream.restarts) == (2, 40, 210, 0)
    feed_steps(state, Kind.WRENCH, 0, 20, 10)  # a new vehicle process
    stream = state.snapshot(0.0).zenoh.streams[0]
    assert (stream.gaps, stream.missing, stream.samples, stream.restarts, stream.last_seq) == (0, 0, 20, 1, 19)


def test_the_pc_activity_counts_the_active_steps_of_the_last_second() -> None:
    state = MonitorState()
    feed_steps(state, Kind.PASSIVITY, 0, 1000, 10)
    feed_steps(state, Kind.PASSIVITY, 1000, 300, 10, active_z=True)
    feed_steps(state, Kind.PASSIVITY, 1300, 200, 10, active_w=True)
    p = state.snapshot(0.0).passivity
    assert (p.active_z_steps, p.active_w_steps, p.window_steps) == (300, 200, 1000)
    assert (p.pc_z_active, p.pc_w_active, p.E_obs_z_j, p.port_energy_m_spring_damper_j) == (False, True, 0.5, 4.0)
    feed_steps(state, Kind.PASSIVITY, 1500, 1000, 50)  # a quiet second later nothing is active
    p = state.snapshot(0.0).passivity
    assert (p.active_z_steps, p.active_w_steps, p.window_steps) == (0, 0, 1000)


def test_a_contact_shorter_than_a_refresh_shows_in_the_last_second() -> None:
    state = MonitorState()
    feed_steps(state, Kind.WRENCH, 0, 500, 50)
    feed_steps(state, Kind.WRENCH, 500, 30, 10, force=(-12.0, 0.0, 5.0))  # 30 ms of contact
    feed_steps(state, Kind.WRENCH, 530, 400, 50)
    c = state.snapshot(0.0).contact
    assert (c.zenoh_contact, c.zenoh_force_n) == (False, 0.0)  # the latest sample: free
    assert (c.zenoh_contact_steps, c.zenoh_window_steps, c.zenoh_peak_force_n) == (30, 930, pytest.approx(13.0))
    feed_steps(state, Kind.WRENCH, 930, 700, 50)
    assert state.snapshot(0.0).contact.zenoh_contact_steps == 0


def test_the_command_wrench_is_shown_with_its_magnitudes() -> None:
    state = MonitorState()
    records = [(1, DT, 3.0, 0.0, 4.0, 0.0, 1.0, 0.0)]
    state.feed_zenoh(batch_from_payload(encode(Kind.COMMAND_WRENCH, 1, records)), 0.0)
    w = state.snapshot(0.0).command_wrench
    assert (w.force_flu_n, w.torque_flu_nm, w.force_n, w.torque_nm, w.t_s) == ((3.0, 0.0, 4.0), (0.0, 1.0, 0.0), 5.0, 1.0, DT)


def test_zenoh_status_changes_are_shown_and_logged() -> None:
    state = MonitorState()
    state.set_zenoh_status("unreachable", "tcp/127.0.0.1:7447", "timeout")
    state.set_zenoh_status("unreachable", "tcp/127.0.0.1:7447", "timeout")  # logged once
    snap = state.snapshot(0.0)
    assert (snap.zenoh.status, snap.zenoh.error) == ("unreachable", "timeout")
    assert [line.text for line in snap.log] == ["zenoh unreachable tcp/127.0.0.1:7447: timeout"]
    assert "Zenoh  unreachable tcp/127.0.0.1:7447  timeout" in render_text(snap, width=160)


# --- snapshot and view --------------------------------------------------------------------------
def test_the_snapshot_is_strict_json() -> None:
    state, vehicle = MonitorState(), FakeVehicle()
    wall = run(state, vehicle, 1.0)
    feed_steps(state, Kind.PASSIVITY, 0, 100, 10)
    state.feed_zenoh(batch_from_payload(encode(Kind.WRENCH, 0, [(0, 0.0, math.nan, 0.0, 0.0, 0.0, 0.0, 0.0)])), wall)
    data = json.loads(json.dumps(snapshot_dict(state.snapshot(wall)), allow_nan=False))
    assert data["schema"] == SCHEMA
    assert data["contact"]["zenoh_force_enu_n"] == [None, 0.0, 0.0]
    assert set(data) == {"schema", "wall_s", "sim", "link", "zenoh", "uav", "end_effector", "contact", "passivity",
                         "command_wrench", "estimate", "battery", "log"}  # fmt: skip


def test_the_estimate_error_is_from_the_latest_state_record() -> None:
    state = MonitorState()
    assert state.snapshot(0.0).estimate.position_error_m is None
    feed_steps(state, Kind.STATE, 0, 100, 10)  # ideal sensing: both halves the same
    e = state.snapshot(0.0).estimate
    assert (e.t_s, e.position_error_m, e.velocity_error_m_s, e.attitude_error_deg) == (pytest.approx(0.099), 0.0, 0.0, 0.0)
    truth = (1.0, 2.0, 3.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, *[0.1] * 6)
    half_turn = math.radians(10.0) / 2.0  # the estimate 3-4-0 cm off, 0.5 m/s off, yawed by 10 deg (its quaternion negated)
    estimate = (1.03, 2.04, 3.0, 0.0, 0.0, -math.sin(half_turn), -math.cos(half_turn), 0.5, 0.0, 0.0, *truth[10:])
    state.feed_zenoh(batch_from_payload(encode(Kind.STATE, 100, [(100, 0.1, *truth, *estimate)]), Kind.STATE), 0.0)
    e = state.snapshot(0.0).estimate
    assert e.position_error_m == pytest.approx(0.05) and e.velocity_error_m_s == pytest.approx(0.5)
    assert e.attitude_error_deg == pytest.approx(10.0)
    assert "est. error    0.050 m  0.500 m/s  10.00°" in render_text(state.snapshot(0.0), width=160)


def test_the_view_shows_the_state_and_a_lost_link() -> None:
    state, vehicle = MonitorState(link_timeout_s=1.0), FakeVehicle()
    wall = run(state, vehicle, 2.0)
    feed_steps(state, Kind.PASSIVITY, 0, 2000, 50, active_z=True)
    text = render_text(state.snapshot(wall), width=160)
    assert "LINK OK" in text and "AUTO.LOITER" in text and "CONTACT" in text
    assert "ACTIVE  1000/1000 steps in 1 s" in text
    state.tick(wall + 2.5)
    text = render_text(state.snapshot(wall + 2.5), width=100)
    assert "LINK LOST 3.5 s since heartbeat" in text  # last heartbeat at t = 1 s
    assert "link lost: no message for 2.5 s" in text
    assert render_text(MonitorState().snapshot(0.0), width=80).count("WAITING FOR VEHICLE") == 1
