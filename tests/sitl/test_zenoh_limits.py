"""A careless or hostile Zenoh peer neither stalls the vehicle nor keeps its subscribers out.

Real ``firmware-sim`` processes (and a real ``uavm-sitl router``), real zenoh sessions,
loopback only; every flood and stall is bounded in count and in wall time.

- **A slow subscriber** (its callback takes 50 ms per sample) at ``--speed 2``: with
  congestion control BLOCK the vehicle froze once the loopback buffers were full,
  MAVLink output included. With the default ``--zenoh-delivery drop`` the vehicle
  keeps its pace, measured from the simulation time (``time_boot_ms``) of the
  telemetry it sends on its GCS link, and the subscriber counts the samples it lost
  as gaps in the sequence numbers. Peer mode, open and with ``--zenoh-auth``, and
  through an authenticated router.
- **A connection flood**: 300 idle TCP connections to the Zenoh port, re-opened as
  they are closed, with zenoh's default 100 handshake slots kept every subscriber
  out; with :mod:`uavm_sitl.transport.zenoh_limits` a (authenticated) subscriber
  connects and receives within zenoh's 5 s connect timeout.

The pace and the time the vehicle stood still are asserted loosely (a shared 2-core
machine): a blocking vehicle is silent for seconds at a time, a loaded one still runs at
some fraction of its speed.
"""

from __future__ import annotations

import itertools
import json
import selectors
import socket
import subprocess
import sys
import threading
import time
from collections.abc import Callable, Iterator
from contextlib import ExitStack, contextmanager
from dataclasses import dataclass, field
from pathlib import Path

import pytest
from pymavlink import mavutil

from uavm_sitl.contracts.protocol.zenoh_schema import Sample
from uavm_sitl.orchestration.testing import RunningVehicle, running_vehicle
from uavm_sitl.transport.zenoh_client import TelemetryStream, open_session, subscribe
from uavm_sitl.transport.zenoh_security import Credentials

from .test_zenoh_access import _free_port

GROUND = Credentials("ground", "ground-secret")
VEHICLE = Credentials("vehicle1", "vehicle-secret")
SPEED = "2"  # paced, and twice the bytes per wall second of --speed 1: the loopback buffers fill sooner
CALLBACK_S = 0.05  # wall: the slow subscriber's time per sample
FILLED_SIM_S = 16.0  # sim: the buffers hold ~12 s of it: a blocking vehicle stands still before, a dropping one drops
FILLED_WALL_S = 25.0  # wall: the safety net of that wait
WINDOW_S = 10.0  # wall: the pace is measured over this much wall time afterwards
MIN_PACE = 0.2  # simulated s per wall s in the window, loosely: 0.37-1.9 measured on a loaded machine
SILENCE_S = 1.0  # wall: MAVLink silent this long or longer: the vehicle stood still
MAX_STILL = 0.5  # of the window, in such silences (a blocking vehicle: over 0.9; a loaded machine: under 0.1)
CATCH_UP_S = 20.0  # wall: safety net for the subscriber, fast again, to read its way to the present
FLOOD_SOCKETS = 300
FLOOD_S = 20.0  # wall: the flood stops after this, whatever happens
SUBSCRIBE_S = 5.0  # wall: the subscriber's connect timeout (the zenoh client's default)
FIRST_SAMPLE_S = 10.0  # wall: safety net for the first sample once connected


@pytest.fixture
def access(tmp_path: Path) -> Path:
    path = tmp_path / "access.yaml"
    path.write_text(json.dumps({"vehicle": {"user": VEHICLE.user, "password": VEHICLE.password},
                                "subscribers": [{"user": GROUND.user, "password": GROUND.password}]}))  # fmt: skip
    return path


@contextmanager
def _router(access: Path | None) -> Iterator[str]:
    """A ``uavm-sitl router`` process on a free loopback port; its endpoint. Killed afterwards."""
    endpoint = f"tcp/127.0.0.1:{_free_port()}"
    cmd = [sys.executable, "-m", "uavm_sitl.orchestration.cli", "router", "--listen", endpoint]
    cmd += [] if access is None else ["--zenoh-auth", str(access)]
    process = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True)
    try:
        assert process.stdout is not None
        assert process.stdout.readline().startswith("uavm-sitl router ready"), "the router did not start"
        yield endpoint
    finally:
        process.kill()
        process.wait(timeout=10)


@dataclass
class _Setup:
    """Where a subscriber connects (and how) to reach the vehicle."""

    vehicle: RunningVehicle
    endpoint: str
    mode: str
    credentials: Credentials | None


@contextmanager
def _vehicle(case: str, access: Path) -> Iterator[_Setup]:
    """A vehicle at --speed SPEED: a peer (``open``, ``auth``) or a client of a router (``router-auth``)."""
    with ExitStack() as stack:
        credentials = None if case == "open" else GROUND
        auth = None if case == "open" else access
        if case == "router-auth":
            router = stack.enter_context(_router(access))
            args = ("--zenoh-mode", "client", "--zenoh-connect", router)
            vehicle = stack.enter_context(running_vehicle(speed=SPEED, zenoh=False, zenoh_auth=auth, extra_args=args))
            yield _Setup(vehicle, router, "client", credentials)
        else:
            vehicle = stack.enter_context(running_vehicle(speed=SPEED, zenoh_auth=auth))
            yield _Setup(vehicle, vehicle.zenoh_endpoint, "peer", credentials)


# --- a slow subscriber ----------------------------------------------------------------------------
@dataclass
class _SlowSubscriber:
    """Counts what it receives and the gaps in each key's sequence numbers; ``delay_s`` per sample."""

    delay_s: float = CALLBACK_S
    received: int = 0
    lost: int = 0  # samples missing between two received ones (sequence gaps)
    last_seq: dict[type, int] = field(default_factory=dict)
    _lock: threading.Lock = field(default_factory=threading.Lock)

    def __call__(self, sample: Sample) -> None:
        with self._lock:
            last = self.last_seq.get(type(sample))
            if last is not None and sample.seq > last + 1:
                self.lost += sample.seq - last - 1
            self.last_seq[type(sample)] = sample.seq
            self.received += 1
        if self.delay_s:
            time.sleep(self.delay_s)  # the slow part: zenoh's thread waits for it

    def newest(self) -> int:
        """The newest sequence number received on any key (-1: none yet)."""
        with self._lock:
            return max(self.last_seq.values(), default=-1)


class _GcsClock:
    """The vehicle's simulation time, from the ``time_boot_ms`` of what it sends on its GCS link."""

    def __init__(self, vehicle: RunningVehicle) -> None:
        self.mav = mavutil.mavlink_connection(vehicle.gcs_url, source_system=245, source_component=190)
        self.sysid = vehicle.system_id

    def read(self, until: Callable[[float, int], object]) -> list[tuple[float, int]]:
        """(wall s, sim ms) of every timed message until ``until(wall_elapsed, sim_ms)`` is true."""
        out: list[tuple[float, int]] = []
        start = time.monotonic()
        while not until(time.monotonic() - start, out[-1][1] if out else 0):
            msg = self.mav.recv_match(blocking=True, timeout=0.2)
            if msg is not None and msg.get_srcSystem() == self.sysid and hasattr(msg, "time_boot_ms"):
                out.append((time.monotonic(), int(msg.time_boot_ms)))
        return out

    def close(self) -> None:
        self.mav.close()


def _pace_and_still(times: list[tuple[float, int]], start: float, end: float) -> tuple[float, float]:
    """Over the wall interval [start, end]: simulated s per wall s, and the part of it in silences of SILENCE_S or more.

    A silence is the wall time between two pieces of telemetry; a blocking vehicle is
    silent for seconds at a time, a loaded machine now and then for a fraction of one.
    """
    walls = [start, *(w for w, _ in times), end]
    still = sum(gap for a, b in itertools.pairwise(walls) if (gap := b - a) >= SILENCE_S)
    simulated_s = (times[-1][1] - times[0][1]) / 1000.0 if times else 0.0
    return simulated_s / (end - start), still / (end - start)


@pytest.mark.parametrize("case", ["open", "auth", "router-auth"])
def test_a_slow_subscriber_costs_the_vehicle_neither_its_pace_nor_its_mavlink(case: str, access: Path) -> None:
    """50 ms per sample: the vehicle keeps its pace and its MAVLink output; the subscriber counts what it lost.

    What the subscriber lost comes after what the buffers held for it, so it sees the gaps
    once it is fast again and has read its way past the backlog to samples of the present.
    """
    with ExitStack() as stack, _vehicle(case, access) as setup:
        clock = _GcsClock(setup.vehicle)
        stack.callback(clock.close)
        session = open_session(setup.endpoint, mode=setup.mode, credentials=setup.credentials)
        stack.callback(session.close)
        slow = _SlowSubscriber()
        stack.enter_context(subscribe(session, setup.vehicle.system_id, slow))
        fill = clock.read(lambda wall, sim_ms: sim_ms >= FILLED_SIM_S * 1000 or wall >= FILLED_WALL_S)  # buffers fill
        start = time.monotonic()
        times = clock.read(lambda wall, sim_ms: wall >= WINDOW_S)
        pace, still = _pace_and_still(times, start, time.monotonic())
        assert pace >= MIN_PACE and still <= MAX_STILL, (f"{case}: {pace:.2f} simulated s per wall s, standing still "
                                                         f"{still:.0%} of the time; vehicle: {setup.vehicle.stderr()[-800:]}")
        slow.delay_s = 0.0  # fast again; SIM_DT = 1 ms, so the step now is the time in ms
        now_step = max((sim_ms for _, sim_ms in fill + times), default=0)
        clock.read(lambda wall, sim_ms: (slow.lost and slow.newest() >= now_step) or wall >= CATCH_UP_S)
    assert slow.newest() >= now_step, f"the subscriber never got past step {slow.newest()} to {now_step}"
    assert slow.lost > 0, "the subscriber lost nothing: it was not slow enough to test anything"


# --- a connection flood ---------------------------------------------------------------------------
class _Flood:
    """FLOOD_SOCKETS idle TCP connections to ``port``, each re-opened when the other side closes it; FLOOD_S at most."""

    def __init__(self, port: int) -> None:
        self.address = ("127.0.0.1", port)
        self.selector = selectors.DefaultSelector()
        self.reopened = 0
        self._stop = threading.Event()
        self._deadline = time.monotonic() + FLOOD_S
        for _ in range(FLOOD_SOCKETS):
            self._open()
        self._thread = threading.Thread(target=self._run, daemon=True)
        self._thread.start()

    @property
    def open(self) -> int:
        return len(self.selector.get_map())

    def _open(self) -> None:
        s = socket.create_connection(self.address, timeout=1.0)  # loopback: the kernel completes it at once
        s.setblocking(False)
        self.selector.register(s, selectors.EVENT_READ)

    def _run(self) -> None:
        while not self._stop.is_set() and time.monotonic() < self._deadline:
            for key, _ in self.selector.select(timeout=0.1):
                s = key.fileobj
                assert isinstance(s, socket.socket)
                try:
                    if s.recv(4096):
                        continue  # an idle connection answers nothing
                except OSError:
                    pass
                self.selector.unregister(s)  # closed by the other side: open another
                s.close()
                try:
                    self._open()
                    self.reopened += 1
                except OSError:
                    continue

    def close(self) -> None:
        self._stop.set()
        self._thread.join(timeout=5)
        for key in list(self.selector.get_map().values()):
            key.fileobj.close()  # type: ignore[union-attr]
        self.selector.close()


@pytest.mark.parametrize("case", ["open", "auth", "router-auth"])
def test_idle_connections_do_not_keep_a_subscriber_out(case: str, access: Path) -> None:
    """300 idle connections, re-opened as closed: a subscriber (with credentials when asked) still receives within 5 s.

    The subscriber connects right after them, so the listener takes it in after all 300.
    """
    with ExitStack() as stack, _vehicle(case, access) as setup:
        flood = _Flood(int(setup.endpoint.rsplit(":", 1)[1]))
        stack.callback(flood.close)
        session = open_session(setup.endpoint, mode=setup.mode, timeout_s=SUBSCRIBE_S, credentials=setup.credentials)
        stack.callback(session.close)
        with TelemetryStream(session, setup.vehicle.system_id) as stream:
            sample = stream.get(timeout=FIRST_SAMPLE_S)
        assert sample.seq >= 0
        assert flood.open >= 0.9 * FLOOD_SOCKETS  # the flood still at (about) full strength
