"""``firmware-sim``'s Zenoh telemetry with real processes and real zenoh sessions on loopback.

Every step's arm wrench, compliance wrench, PO/PC and state sample must arrive,
numbered contiguously, at t = k * dT, with the values of an in-process run of the
same vehicle (the hover start with no input is deterministic), and the state's
estimate is what LOCAL_POSITION_NED and ATTITUDE say at the same time stamp. The environment is
the wall at x = 0.28 m: the end-effector starts 2 cm into it (20 N), bounces
off at t = 0.36 s and touches it again at t = 4.4 s, so wrenches and observed
energies are non-trivial.

Waits are bounded by counts of samples (simulation time) with a wall-clock
safety net; processes are always killed and sessions always closed (zenoh 1.x
can hang interpreter exit while a Python callback is declared).
"""

from __future__ import annotations

import dataclasses
import json
import math
import re
import select
import socket
import subprocess
import sys
import tempfile
import threading
import time
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import IO, Any

import pytest
import zenoh
from pymavlink import mavutil

from firmware_sim.core.vehicle import StepRecord
from firmware_sim.io.node import Node, config_from_args, main
from firmware_sim.io.zenoh_publisher import ZenohPublisher, ZenohSettings
from uavm_sitl.contracts.errors import UavmError
from uavm_sitl.contracts.protocol.frames import attitude_fields, ned_from_enu
from uavm_sitl.contracts.protocol.zenoh_schema import (
    CommandWrenchSample,
    Kind,
    PassivitySample,
    Sample,
    StateSample,
    WrenchSample,
    decode_header,
    decode_received,
    encode,
    fields_of,
    state_key,
    vehicle_keys,
)
from uavm_sitl.contracts.rotations import mat3_vec, quaternion_rows, rows_quaternion
from uavm_sitl.transport.ports import Layout, free_layout, udp_port_free
from uavm_sitl.transport.router import router_settings
from uavm_sitl.transport.zenoh_client import CHANNEL_PUTS, TelemetryStream, open_session, subscribe

from .conftest import READY_TIMEOUT_S, WALL_SAFETY_S

WALL = ("--env", "wall", "--set", "ENV_WALL_X=0.28")
IDEAL = ("--set", "SIM_SENSED=0")  # the truth is the estimate (firmware-sim's default is the sensed chain)
LOSSLESS = ("--zenoh-delivery", "block")  # these tests check that every step arrives
DT = 0.001  # SIM_DT's default
KIND_OF: dict[type, Kind] = {WrenchSample: Kind.WRENCH, CommandWrenchSample: Kind.COMMAND_WRENCH,
                             PassivitySample: Kind.PASSIVITY, StateSample: Kind.STATE}  # fmt: skip
Fields = tuple[float | int | bool, ...]


# --- the reference: the same vehicle, in process ----------------------------------------------
class _Recorder:
    """Takes the publisher's place in an in-process Node: keeps every step's record."""

    def __init__(self) -> None:
        self.records: list[StepRecord] = []

    def publish(self, record: StepRecord) -> None:
        self.records.append(record)

    def close(self) -> None:
        pass


def reference_records(args: tuple[str, ...], n_steps: int) -> list[StepRecord]:
    """The first ``n_steps`` step records of an in-process Node with ``args`` and Zenoh off."""
    node = Node(config_from_args([*args, "--zenoh-mode", "off", *free_layout().args()]))
    try:
        assert node.zenoh is None and node.readiness_line().endswith("; zenoh off")
        recorder = _Recorder()
        node.zenoh = recorder  # type: ignore[assignment]
        for _ in range(n_steps):
            node.step()
    finally:
        node.close()
    return recorder.records


def _state_half(r_f: Any, R_f: Any, v_f: Any, w_f: Any, q_m: Any) -> Fields:
    """One half of the state record from a state's own fields (body velocity rotated into {g})."""
    return (*r_f, *rows_quaternion(R_f), *mat3_vec(R_f, v_f), *w_f, *q_m)


def expected_state(record: StepRecord) -> Fields:
    """The truth's then the estimate's fields: the estimate is ``record.sensed``, the truth ``record.truth`` (None: the same)."""
    s = record.sensed
    estimate = _state_half(s.r_f.tolist(), s.R_f.tolist(), s.v_f.tolist(), s.w_f.tolist(), s.q_m.tolist())
    truth = record.truth
    return (estimate if truth is None else _state_half(truth.r_f, truth.R_f, truth.v_f, truth.w_f, truth.q_m)) + estimate


def expected_fields(record: StepRecord, step: int) -> dict[Kind, Fields]:
    """The record fields each key must carry for ``record`` (the schema's layout order)."""
    p = record.ports
    return {
        Kind.STATE: (step, record.t, *expected_state(record)),
        Kind.WRENCH: (step, record.t, *record.contact_force.tolist(), 0.0, 0.0, 0.0),
        Kind.COMMAND_WRENCH: (step, record.t, *record.eta_m.tolist()),
        Kind.PASSIVITY: (step, record.t, record.E_obs_z, record.E_obs_w, record.D_z_pc, record.D_w_pc,
                         p.port_energy_th, p.port_energy_uav, p.port_energy_m, p.port_energy_m_spring_damper,
                         bool(record.pc_z_active), bool(record.pc_w_active)),
    }  # fmt: skip


# --- helpers ----------------------------------------------------------------------------------
def collect(stream: TelemetryStream, done: Callable[[dict[Kind, list[Sample]]], bool],
            log: Callable[[], str] = str) -> dict[Kind, list[Sample]]:  # fmt: skip
    """Samples by kind until ``done`` says enough, or none came for WALL_SAFETY_S (a stall; ``log()``'s tail says why).

    The safety net is on progress, not on the whole collection: 10 s simulated at --speed max
    are 40,000 samples, which took longer than WALL_SAFETY_S on the loaded 2-core machine.
    """
    got: dict[Kind, list[Sample]] = {kind: [] for kind in Kind}
    deadline = time.monotonic() + WALL_SAFETY_S
    while not done(got):
        assert time.monotonic() < deadline, f"stalled at {[len(v) for v in got.values()]} samples; {log()[-800:]}"
        try:
            sample = stream.get(timeout=1.0)
        except TimeoutError:
            continue
        got[KIND_OF[type(sample)]].append(sample)
        deadline = time.monotonic() + WALL_SAFETY_S
    return got


def assert_every_step(samples: list[Sample], first: int, last: int) -> None:
    """One sample per step first..last: sequence numbers contiguous and equal to the step, t = k dT."""
    steps = list(range(first, last + 1))
    assert [s.seq for s in samples] == steps
    assert [s.step for s in samples] == steps
    assert [s.t for s in samples] == [k * DT for k in steps]


def assert_match_reference(got: dict[Kind, list[Sample]], records: list[StepRecord]) -> None:
    for kind, samples in got.items():
        for s in samples:
            assert fields_of(s) == expected_fields(records[s.step], s.step)[kind], (kind, s.step)


def assert_non_trivial(got: dict[Kind, list[Sample]]) -> None:
    wrenches = got[Kind.WRENCH]
    assert any(s.force[0] < -1.0 for s in wrenches) and any(s.force == (0.0, 0.0, 0.0) for s in wrenches)
    assert any(max(map(abs, s.eta_m)) > 0.1 for s in got[Kind.COMMAND_WRENCH])  # type: ignore[union-attr]
    assert any(s.E_obs_w > 0.0 and s.port_energy_m != 0.0 for s in got[Kind.PASSIVITY])  # type: ignore[union-attr]


class _PayloadSizes:
    """A raw zenoh subscriber on the same session: the record count of every put, per kind."""

    def __init__(self, session: Any, sysid: int) -> None:
        self.counts: dict[Kind, list[int]] = {kind: [] for kind in Kind}
        self._sub = session.declare_subscriber(vehicle_keys(sysid), self._on_sample)

    def _on_sample(self, sample: Any) -> None:
        header = decode_header(sample.payload.to_bytes())
        self.counts[header.kind].append(header.count)

    def close(self) -> None:
        self._sub.undeclare()


class _MavlinkPoses:
    """LOCAL_POSITION_NED and ATTITUDE of the vehicle's GCS link, read on a thread while the test reads Zenoh."""

    TYPES = ("LOCAL_POSITION_NED", "ATTITUDE")

    def __init__(self, layout: Layout) -> None:
        self.messages: list[Any] = []
        self._conn = mavutil.mavlink_connection(f"udpin:127.0.0.1:{layout.gcs_port}", source_system=245,
                                                source_component=190)  # fmt: skip
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)
        self._thread.start()

    def _run(self) -> None:
        while not self._stop.is_set():
            msg = self._conn.recv_match(type=list(self.TYPES), blocking=True, timeout=0.2)
            if msg is not None:
                self.messages.append(msg)

    def close(self) -> None:
        self._stop.set()
        self._thread.join(timeout=5)
        self._conn.close()


def _same_float32(sent: float, value: float) -> bool:
    """``sent`` (a MAVLink float) is ``value`` rounded to float32 (within an ulp: the vehicle rounds its own copy)."""
    return math.isclose(sent, value, rel_tol=2.0**-23, abs_tol=1e-37)


def assert_state_is_the_telemetry(states: list[Sample], messages: list[Any]) -> int:
    """The estimate of the state at step k (dT = 1 ms) is what LOCAL_POSITION_NED / ATTITUDE say at time_boot_ms k.

    Returns how many messages were compared.
    """
    compared = 0
    for msg in messages:
        k = msg.time_boot_ms
        if k >= len(states):
            continue
        est = states[k].estimate  # type: ignore[union-attr]
        if msg.get_type() == "LOCAL_POSITION_NED":
            expected = (*ned_from_enu(est.r_f), *ned_from_enu(est.v_g))
            sent = (msg.x, msg.y, msg.z, msg.vx, msg.vy, msg.vz)
        else:
            a = attitude_fields(quaternion_rows(est.quaternion), est.w_f)
            expected = (a.roll, a.pitch, a.yaw, a.rollspeed, a.pitchspeed, a.yawspeed)
            sent = (msg.roll, msg.pitch, msg.yaw, msg.rollspeed, msg.pitchspeed, msg.yawspeed)
        assert all(map(_same_float32, sent, expected)), (k, msg.get_type(), sent, expected)
        compared += 1
    return compared


def _endpoint(ready_line: str, word: str = "listen") -> str:
    m = re.search(rf"; zenoh {word} (tcp/127\.0\.0\.1:(\d+))", ready_line)
    assert m is not None and int(m.group(2)) != 0, ready_line
    return m.group(1)


class _Vehicle:
    """A firmware-sim process on ``layout`` (stderr to a file: a pipe could fill and block it)."""

    def __init__(self, layout: Layout, *args: str) -> None:
        self.sysid = layout.system_id
        self._stderr: IO[str] = tempfile.TemporaryFile(mode="w+")  # noqa: SIM115 - lives as long as the process
        cmd = [sys.executable, "-m", "firmware_sim.io.node", *layout.args(), *args]
        self.proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=self._stderr, text=True)
        try:
            self.ready_line = self._ready_line()
        except BaseException:
            self.stop()
            raise

    def _ready_line(self) -> str:
        stdout = self.proc.stdout
        assert stdout is not None
        deadline = time.monotonic() + READY_TIMEOUT_S
        while time.monotonic() < deadline and self.proc.poll() is None:
            if select.select([stdout], [], [], 0.2)[0]:
                line = stdout.readline()
                if line.startswith("firmware-sim ready"):
                    return line.strip()
        raise AssertionError(f"firmware-sim did not become ready: {self.stop()[-2000:]}")

    def log(self) -> str:
        """Its stderr so far (whether --zenoh-wait saw the subscribers, for a stalled test)."""
        self._stderr.seek(0)
        return self._stderr.read()

    def stop(self) -> str:
        """Kill the process if it still runs; its stderr."""
        if self.proc.poll() is None:
            self.proc.kill()
        self.proc.wait(timeout=10)
        if self.proc.stdout is not None:
            self.proc.stdout.close()
        self._stderr.seek(0)
        err = self._stderr.read()
        self._stderr.close()
        return err


@pytest.fixture
def router() -> Iterator[str]:
    """A zenoh router on a free loopback port (a Python session with ``uavm-sitl router``'s settings), its endpoint."""
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        endpoint = f"tcp/127.0.0.1:{s.getsockname()[1]}"
    session = zenoh.open(zenoh.Config.from_json5(json.dumps(router_settings(endpoint, None, (), ""))))
    try:
        yield endpoint
    finally:
        session.close()


# --- the vehicle process ------------------------------------------------------------------------
def test_speed_1_publishes_every_step_in_its_own_put_with_the_vehicle_values() -> None:
    layout = free_layout()
    telemetry = _MavlinkPoses(layout)
    try:
        vehicle = _Vehicle(layout, *WALL, *IDEAL, "--speed", "1", "--zenoh-wait", "10", *LOSSLESS)  # starts once subscribed
        sysid = vehicle.sysid
        try:
            with TelemetryStream(_endpoint(vehicle.ready_line), sysid) as stream:
                sizes = _PayloadSizes(stream.session, sysid)
                try:  # the first 5 s of simulation time on every key, from step 0
                    got = collect(stream, lambda g: all(len(v) >= 5000 for v in g.values()), vehicle.log)
                finally:
                    sizes.close()
                assert stream.errors == []
        finally:
            vehicle.stop()
    finally:
        telemetry.close()
    got = {kind: samples[:5000] for kind, samples in got.items()}
    for samples in got.values():
        assert_every_step(samples, 0, 4999)
    records = reference_records((*WALL, *IDEAL), max(v[-1].step for v in got.values()) + 1)
    assert_match_reference(got, records)
    assert_non_trivial(got)
    assert all(set(c) == {1} for c in sizes.counts.values()), "at speed 1 every step is one put"
    states = got[Kind.STATE]
    assert all(r.truth is None for r in records)  # ideal sensing: the estimate is the truth, bit for bit
    assert all(s.truth == s.estimate for s in states)  # type: ignore[union-attr]
    # what MAVLink says is the truth (the estimate), at the same time stamp, to float32 precision
    assert assert_state_is_the_telemetry(states, telemetry.messages) > 100  # ATTITUDE alone is 50 Hz or more


def test_held_by_zenoh_wait_the_vehicle_says_boot_and_starts_at_step_0_once_subscribed() -> None:
    layout = free_layout()
    gcs = mavutil.mavlink_connection(f"udpin:127.0.0.1:{layout.gcs_port}", source_system=245, source_component=190)
    vehicle = _Vehicle(layout, "--speed", "max", "--zenoh-wait", str(WALL_SAFETY_S), *LOSSLESS)
    try:
        first = gcs.recv_match(blocking=True, timeout=WALL_SAFETY_S)  # a ground client finds it before it runs
        assert first is not None and first.get_type() == "HEARTBEAT", first
        assert first.system_status == mavutil.mavlink.MAV_STATE_BOOT
        with TelemetryStream(_endpoint(vehicle.ready_line), vehicle.sysid) as stream:
            got = collect(stream, lambda g: all(len(v) >= 100 for v in g.values()), vehicle.log)
        assert all(samples[0].step == 0 for samples in got.values()), {k: v[0] for k, v in got.items()}
        running = gcs.recv_match(type="HEARTBEAT", blocking=True, timeout=WALL_SAFETY_S,
                                 condition="HEARTBEAT.system_status != 0 and HEARTBEAT.system_status != 1")  # fmt: skip
        assert running is not None and running.system_status == mavutil.mavlink.MAV_STATE_ACTIVE  # hovering, armed
    finally:
        vehicle.stop()
        gcs.close()


def test_a_key_of_a_kind_the_subscribers_do_not_know_is_skipped() -> None:
    """Kinds are additive: a vehicle of a later schema putting on a key this one does not know disturbs no one.

    The project's clients subscribe to the keys they know; a ``uavm/<sysid>/**``
    subscriber receives the new key, and decode_received gives no samples for it.
    """
    publisher = ZenohPublisher(207, DT, ZenohSettings("peer"), batch_steps=1)
    try:
        with TelemetryStream(publisher.endpoint or "", 207) as stream:
            everything = _RawKeys(stream.session, 207)
            try:
                future = encode(Kind.WRENCH, 0, [(0, 0.0, 1.0, 2.0, 3.0, 0.0, 0.0, 0.0)])[:1] + b"\x09" + b"\x00" * 30
                deadline = time.monotonic() + WALL_SAFETY_S
                while not publisher.has_subscribers():
                    assert time.monotonic() < deadline, "subscriber never matched"
                    time.sleep(0.01)
                records = reference_records((), 2)
                for k in range(3):
                    publisher._session.put("uavm/207/future/kind", future)  # what a later vehicle would add
                    publisher.publish(dataclasses.replace(records[k % 2], t=k * DT))
                got = collect(stream, lambda g: all(len(v) >= 3 for v in g.values()))
                while len(everything.keys()) < 3 * (len(Kind) + 1) and time.monotonic() < deadline:
                    time.sleep(0.01)
            finally:
                everything.close()
            assert stream.errors == []
    finally:
        publisher.close()
    assert all([s.step for s in samples] == [0, 1, 2] for samples in got.values())
    keys = everything.keys()
    assert keys.count("uavm/207/future/kind") == 3 and keys.count(state_key(207)) == 3
    for key, payload in everything.received:
        samples = decode_received(key, payload)[1]
        assert (samples == []) == (key == "uavm/207/future/kind"), key


class _RawKeys:
    """A raw zenoh subscriber on uavm/<sysid>/**: every (key, payload) received."""

    def __init__(self, session: Any, sysid: int) -> None:
        self.received: list[tuple[str, bytes]] = []
        self._lock = threading.Lock()
        self._sub = session.declare_subscriber(vehicle_keys(sysid), self._on_sample)

    def _on_sample(self, sample: Any) -> None:
        with self._lock:
            self.received.append((str(sample.key_expr), sample.payload.to_bytes()))

    def keys(self) -> list[str]:
        with self._lock:
            return [key for key, _ in self.received]

    def close(self) -> None:
        self._sub.undeclare()


def test_speed_max_batches_and_delivers_every_step_from_0_through_the_stop(router: str) -> None:
    """Client mode through a router the subscriber joined first, so even step 0 is received.

    9.99 s of simulation time are 9990 steps: 199 full batches of 50 and a last one of 40,
    which only the flush at close delivers.
    """
    layout = free_layout()
    with TelemetryStream(router, layout.system_id) as stream:
        sizes = _PayloadSizes(stream.session, layout.system_id)
        try:
            vehicle = _Vehicle(layout, *WALL, "--speed", "max", "--duration", "9.99", "--zenoh-mode", "client",
                               "--zenoh-connect", router, *LOSSLESS)  # fmt: skip
            try:
                assert vehicle.ready_line.endswith(f"; speed max; zenoh connect {router}")
                got = collect(stream, lambda g: all(v and v[-1].step >= 9989 for v in g.values()), vehicle.log)
                assert vehicle.proc.wait(timeout=WALL_SAFETY_S) == 0
            finally:
                err = vehicle.stop()
        finally:
            sizes.close()
        assert "stopped at t = 9.990 s" in err
        assert stream.errors == []
    for samples in got.values():
        assert_every_step(samples, 0, 9989)
    records = reference_records(WALL, 9990)
    assert_match_reference(got, records)  # the sensed chain (firmware-sim's default): truth and estimate apart
    assert_non_trivial(got)
    assert all(r.truth is not None for r in records)
    errors = [math.dist(s.truth.r_f, s.estimate.r_f) for s in got[Kind.STATE]]  # type: ignore[union-attr]
    assert 0.0 < max(errors) < 1.0, max(errors)  # an estimate, and a good one
    for counts in sizes.counts.values():
        assert counts == [50] * 199 + [40]


def test_a_taken_listen_endpoint_fails_the_start_before_anything_binds(capsys: pytest.CaptureFixture[str]) -> None:
    layout = free_layout()
    with socket.socket() as taken:
        taken.bind(("127.0.0.1", 0))
        taken.listen()
        endpoint = f"tcp/127.0.0.1:{taken.getsockname()[1]}"
        code = main([*layout.args(), "--zenoh-listen", endpoint])
    err = capsys.readouterr().err
    assert code == 2
    assert f"firmware-sim: error: zenoh: cannot open a peer session listening on {endpoint}" in err
    assert "in use" in err and "Traceback" not in err
    assert udp_port_free(layout.gcs_local) and udp_port_free(layout.api_local)  # the links were never bound


def test_an_unreachable_router_fails_the_start(capsys: pytest.CaptureFixture[str]) -> None:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        nobody = f"tcp/127.0.0.1:{s.getsockname()[1]}"  # bound, not listening: connections are refused
        code = main([*free_layout().args(), "--zenoh-mode", "client", "--zenoh-connect", nobody])
    assert code == 2
    assert f"firmware-sim: error: zenoh: cannot connect to {nobody}" in capsys.readouterr().err


@pytest.mark.parametrize(
    ("args", "reason"),
    [(["--zenoh-mode", "client"], "client needs --zenoh-connect"),
     (["--zenoh-mode", "off", "--zenoh-listen", "tcp/127.0.0.1:0"], "need --zenoh-mode peer or client"),
     (["--zenoh-connect", "localhost:7447"], "not a Zenoh endpoint"),
     (["--zenoh-mode", "off", "--zenoh-delivery", "block"], "--zenoh-delivery needs --zenoh-mode peer or client")],
)  # fmt: skip
def test_bad_zenoh_options_are_refused(args: list[str], reason: str, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(args) == 2
    err = capsys.readouterr().err
    assert err.startswith("firmware-sim: error: ") and reason in err


# --- the publisher and the client helper, in process ---------------------------------------------
def test_the_client_fails_clearly_when_nobody_listens() -> None:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        nobody = f"tcp/127.0.0.1:{s.getsockname()[1]}"
        with pytest.raises(UavmError, match=f"zenoh: cannot connect to {nobody}"):
            open_session(nobody, timeout_s=0.3)
    with pytest.raises(UavmError, match="not a Zenoh endpoint"):
        TelemetryStream("127.0.0.1:7447", 1)


def test_zenoh_failing_under_the_vehicle_is_logged_and_never_raises(caplog: pytest.LogCaptureFixture) -> None:
    record = reference_records((), 1)[0]
    publisher = ZenohPublisher(202, DT, ZenohSettings("peer"), batch_steps=1)
    try:
        publisher._session.close()  # zenoh fails at run time: every put raises ZError
        with caplog.at_level("ERROR", logger="firmware_sim.zenoh"):
            for _ in range(2):
                publisher.publish(record)
        assert publisher.failures == 8  # 4 keys x 2 steps, none raised
        assert "put on uavm/202/arm/wrench failed" in caplog.text and caplog.text.count("Traceback") == 1
    finally:
        publisher.close()


def test_a_stalled_subscriber_holds_the_lossless_publisher_back_and_loses_nothing() -> None:
    """``--zenoh-delivery block``: the subscriber reads nothing until the publisher has stopped making progress, then everything.

    30000 steps in single-record puts; loopback buffers hold ~13000 of them, so the
    publisher must wait (congestion control BLOCK) until the subscriber reads again.
    With DROP, the steps published while the subscriber was stalled are lost (the next test).
    """
    records = reference_records((), 2)
    n_steps = 30_000
    progress = [0]  # steps published so far
    publisher = ZenohPublisher(201, DT, ZenohSettings("peer", delivery="block"), batch_steps=1)
    try:
        stream = TelemetryStream(publisher.endpoint or "", 201, maxsize=64)  # a small queue: TCP holds the rest
        try:
            deadline = time.monotonic() + WALL_SAFETY_S
            while not publisher.has_subscribers():  # the subscription reached the publisher
                assert time.monotonic() < deadline, "subscriber never matched"
                time.sleep(0.01)
            got: list[Sample] = []
            reader = threading.Thread(target=_read_after_stall, args=(stream, got, progress, n_steps))
            reader.start()
            for k in range(n_steps):
                publisher.publish(dataclasses.replace(records[k % 2], t=k * DT))
                progress[0] = k + 1
            publisher.flush()
            reader.join(timeout=2 * WALL_SAFETY_S)
            assert not reader.is_alive()
        finally:
            stream.close()
    finally:
        publisher.close()
    assert publisher.failures == 0 and stream.errors == []
    by_kind = {kind: [s for s in got if KIND_OF[type(s)] is kind] for kind in Kind}
    for samples in by_kind.values():
        assert_every_step(samples, 0, n_steps - 1)


def test_by_default_a_stalled_subscriber_never_holds_the_publisher_back_and_sees_what_it_lost() -> None:
    """``--zenoh-delivery drop``: 30000 steps are published while the subscriber reads nothing; it then sees gaps.

    The same stalled subscriber as above, which a BLOCK publisher would wait for (60 s
    before zenoh gives up on it): every put returns at once, the samples that found no
    room are lost for this subscriber, and it sees that as gaps in the sequence numbers.
    """
    records = reference_records((), 2)
    n_steps = 30_000
    publisher = ZenohPublisher(203, DT, ZenohSettings("peer"), batch_steps=1)
    try:
        assert publisher.settings.delivery == "drop"
        stream = TelemetryStream(publisher.endpoint or "", 203, maxsize=64)  # stalled: full after 64 samples
        try:
            deadline = time.monotonic() + WALL_SAFETY_S
            while not publisher.has_subscribers():
                assert time.monotonic() < deadline, "subscriber never matched"
                time.sleep(0.01)
            done = threading.Event()

            def publish_all() -> None:
                for k in range(n_steps):
                    publisher.publish(dataclasses.replace(records[k % 2], t=k * DT))
                publisher.flush()
                done.set()

            writer = threading.Thread(target=publish_all, daemon=True)
            writer.start()
            assert done.wait(timeout=WALL_SAFETY_S), "the publisher waited for a subscriber that reads nothing"
            got: list[Sample] = []
            while True:  # now the subscriber reads: what the buffers held, then what came after the gap
                try:
                    got.append(stream.get(timeout=3.0))
                except TimeoutError:
                    break
        finally:
            stream.close()
    finally:
        publisher.close()
    assert publisher.failures == 0 and stream.errors == []
    for kind in Kind:
        seqs = [s.seq for s in got if KIND_OF[type(s)] is kind]
        assert seqs[0] == 0 and seqs == sorted(set(seqs)), kind  # from step 0, in order, each once
        assert len(seqs) < n_steps, f"{kind.name}: nothing lost by a subscriber that read nothing"


STALLED_S = 0.1  # wall: the publisher made no progress for this long, so it waits for the subscriber


def _read_after_stall(stream: TelemetryStream, got: list[Sample], progress: list[int], n_steps: int) -> None:
    last, since = -1, time.monotonic()
    while progress[0] < n_steps and time.monotonic() - since < STALLED_S:
        if progress[0] != last:
            last, since = progress[0], time.monotonic()
        time.sleep(0.005)  # the subscriber is stalled: it polls the publisher's progress, reads nothing
    deadline = time.monotonic() + 2 * WALL_SAFETY_S
    while len(got) < len(Kind) * n_steps and time.monotonic() < deadline:
        try:
            got.append(stream.get(timeout=3.0))
        except TimeoutError:
            if progress[0] >= n_steps:
                return  # all published and nothing more arrives: some were lost


def _publish_steps(publisher: ZenohPublisher, n_steps: int) -> None:
    """Once the subscription reached the publisher: ``n_steps`` steps, a put on each key per step."""
    deadline = time.monotonic() + WALL_SAFETY_S
    while not publisher.has_subscribers():
        assert time.monotonic() < deadline, "subscriber never matched"
        time.sleep(0.01)
    records = reference_records((), 2)
    for k in range(n_steps):
        publisher.publish(dataclasses.replace(records[k % 2], t=k * DT))
    publisher.flush()


HELD_S = 0.5  # wall: long enough for the puts of the other keys to reach their callbacks


def test_a_held_back_callback_keeps_at_most_a_channel_of_puts_and_then_holds_zenoh_back() -> None:
    """The recorder's back-pressure: its callback waits while its inbox is full.

    zenoh-python's own callback threads queue up to 256 puts per key meanwhile
    (1.3 MiB a key at --speed max, kept by the allocator afterwards). Here a held-back
    key keeps CHANNEL_PUTS; then zenoh's receiving thread waits, so the other keys
    stop too, and everything arrives in order once the callback goes on.
    """
    n_steps = 200  # 800 small puts: loopback buffers hold them all, so the publisher never waits
    publisher = ZenohPublisher(203, DT, ZenohSettings("peer"), batch_steps=1)
    steps: dict[Kind, list[int]] = {kind: [] for kind in Kind}
    held, release = threading.Event(), threading.Event()

    def on_sample(sample: Sample) -> None:
        kind = KIND_OF[type(sample)]
        steps[kind].append(sample.step)
        if kind is Kind.PASSIVITY and not held.is_set():
            held.set()
            release.wait()

    try:
        subscription = subscribe(publisher.endpoint or "", 203, on_sample)
        try:
            _publish_steps(publisher, n_steps)
            assert held.wait(WALL_SAFETY_S)
            release.wait(HELD_S)  # the other keys go on until zenoh's receiving thread waits
            others = [len(v) for kind, v in steps.items() if kind is not Kind.PASSIVITY]
            release.set()
            deadline = time.monotonic() + WALL_SAFETY_S
            while any(len(v) < n_steps for v in steps.values()) and time.monotonic() < deadline:
                time.sleep(0.01)
        finally:
            release.set()
            subscription.close()
    finally:
        publisher.close()
    assert all(n <= CHANNEL_PUTS + 2 for n in others), others  # a channel behind the held step, and one in hand
    assert all(v == list(range(n_steps)) for v in steps.values())


def test_closing_waits_for_a_held_back_callback_and_returns_once_it_is_released() -> None:
    """Why the recorder releases its callbacks (closes its inbox) before it closes the subscription."""
    publisher = ZenohPublisher(204, DT, ZenohSettings("peer"), batch_steps=1)
    events: list[str] = []
    entered, release = threading.Event(), threading.Event()

    def on_sample(sample: Sample) -> None:
        if not entered.is_set():
            entered.set()
            release.wait()
            events.append("callback returned")

    def close() -> None:
        subscription.close()
        events.append("closed")

    try:
        subscription = subscribe(publisher.endpoint or "", 204, on_sample)
        closer = threading.Thread(target=close, daemon=True)
        try:
            _publish_steps(publisher, 1)
            assert entered.wait(WALL_SAFETY_S)
            closer.start()
            closer.join(HELD_S)
            assert closer.is_alive()  # waits for the callback
        finally:
            release.set()
            if closer.ident is not None:
                closer.join(WALL_SAFETY_S)
            subscription.close()
    finally:
        publisher.close()
    assert not closer.is_alive() and events == ["callback returned", "closed"]


def test_a_callback_that_raises_is_logged_and_its_key_goes_on(caplog: pytest.LogCaptureFixture) -> None:
    """A key's thread that stopped would leave its channel full, and zenoh's receiving thread waiting for ever."""
    publisher = ZenohPublisher(206, DT, ZenohSettings("peer"), batch_steps=1)
    steps: list[int] = []
    done = threading.Event()

    def on_sample(sample: Sample) -> None:
        if isinstance(sample, PassivitySample):
            steps.append(sample.step)
            if sample.step == 0:
                raise RuntimeError("a bug in the callback")
            if len(steps) == 3 * CHANNEL_PUTS:
                done.set()

    try:
        with caplog.at_level("ERROR", logger="uavm_sitl.zenoh"), subscribe(publisher.endpoint or "", 206, on_sample):
            _publish_steps(publisher, 3 * CHANNEL_PUTS)
            assert done.wait(WALL_SAFETY_S), steps
    finally:
        publisher.close()
    assert steps == list(range(3 * CHANNEL_PUTS))
    assert "the callback failed on uavm/206/passivity" in caplog.text and "a bug in the callback" in caplog.text


_EXIT_WITH_A_FULL_STREAM = """
import time
from firmware_sim.io.zenoh_publisher import ZenohPublisher, ZenohSettings
from tests.sitl.test_zenoh import reference_records
from uavm_sitl.transport.zenoh_client import TelemetryStream
record = reference_records((), 1)[0]
publisher = ZenohPublisher(205, 0.001, ZenohSettings("peer"), batch_steps=1)
stream = TelemetryStream(publisher.endpoint or "", 205, maxsize=1)
while not publisher.has_subscribers():
    time.sleep(0.01)
for _ in range(5):  # 15 puts: the first fills the queue, the next waits in the callback
    publisher.publish(record)
publisher.flush()
while stream._queue.qsize() < 1:
    time.sleep(0.01)
print("exiting", flush=True)
"""


def test_a_stream_left_open_with_a_full_queue_lets_the_interpreter_exit() -> None:
    """At exit the stream is closed before its session: its held-back callback lets the session close.

    Closed the other way round, zenoh's close waits for the callback, times out and
    the interpreter aborts.
    """
    root = Path(__file__).resolve().parents[2]
    done = subprocess.run([sys.executable, "-c", _EXIT_WITH_A_FULL_STREAM], cwd=root, capture_output=True, text=True,
                          timeout=READY_TIMEOUT_S + WALL_SAFETY_S)  # a start, then a close that never waits long  # fmt: skip
    assert done.returncode == 0 and done.stdout == "exiting\n", done.stderr
    assert "Traceback" not in done.stderr
