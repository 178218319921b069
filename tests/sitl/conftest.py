"""A real ``firmware-sim`` process on free loopback ports, and a pymavlink client on its GCS link.

Every wait is bounded in simulation time (``time_boot_ms`` of the vehicle's own
telemetry) plus a wall-clock safety net, never a bare sleep. The process is
always killed in the fixture's finalizer.
"""

from __future__ import annotations

import subprocess
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from typing import Any

import pytest
from pymavlink import mavutil

from uavm_sitl import ports, testing
from uavm_sitl.protocol.dialect import install_for_mavutil

# The vehicle's own dialect (common.xml + UAVM_* messages), so clients decode UAVM_EE_STATE & co.
mavutil.set_dialect(install_for_mavutil())

READY_TIMEOUT_S = 15.0  # wall: the process imports Pinocchio and builds the dialect
WALL_SAFETY_S = 15.0  # wall: no single wait may exceed this, whatever the simulation does
GCS_LOCAL_BASE = ports.GCS_LOCAL_BASE


@dataclass
class Sim:
    """A running vehicle (:mod:`uavm_sitl.testing`, the plugin users get) and a pymavlink client on its GCS link."""

    vehicle: testing.RunningVehicle
    mav: Any
    sim_ms: int = 0  # latest time_boot_ms seen
    seen: list[Any] = field(default_factory=list)  # STATUSTEXTs received

    @property
    def proc(self) -> subprocess.Popen[str]:
        return self.vehicle.process

    @property
    def instance(self) -> int:
        return self.vehicle.instance

    @property
    def gcs_port(self) -> int:
        return self.vehicle.layout.gcs_port

    @property
    def ready_line(self) -> str:
        return self.vehicle.ready_line

    @property
    def sysid(self) -> int:
        return self.instance + 1

    @property
    def vehicle_address(self) -> tuple[str, int]:
        return ("127.0.0.1", GCS_LOCAL_BASE + self.instance)

    def recv(self, wall_timeout: float = 1.0) -> Any | None:
        msg = self.mav.recv_match(blocking=True, timeout=wall_timeout)
        if msg is not None and hasattr(msg, "time_boot_ms") and msg.get_srcSystem() == self.sysid:
            self.sim_ms = max(self.sim_ms, int(msg.time_boot_ms))
        if msg is not None and msg.get_type() == "STATUSTEXT":
            self.seen.append(msg)
        return msg

    def collect(self, sim_seconds: float, keep: Callable[[Any], bool] = lambda m: True) -> list[Any]:
        """Every message kept by ``keep`` during the next ``sim_seconds`` of simulation time."""
        out: list[Any] = []
        first = self.recv()
        if first is not None and keep(first):
            out.append(first)
        end_ms = self.sim_ms + sim_seconds * 1000.0
        deadline = time.monotonic() + WALL_SAFETY_S
        while self.sim_ms < end_ms:
            assert time.monotonic() < deadline, f"simulation stalled at {self.sim_ms} ms"
            msg = self.recv()
            if msg is not None and msg.get_type() != "BAD_DATA" and keep(msg):
                out.append(msg)
        return out

    def wait_for(self, kind: str, sim_seconds: float = 3.0, cond: Callable[[Any], bool] = lambda m: True) -> Any:
        """The first ``kind`` message satisfying ``cond`` within ``sim_seconds`` of simulation time."""
        start_ms: int | None = None
        deadline = time.monotonic() + WALL_SAFETY_S
        while time.monotonic() < deadline:
            msg = self.recv()
            if msg is not None and msg.get_type() == kind and cond(msg):
                return msg
            start_ms = self.sim_ms if start_ms is None else start_ms
            if self.sim_ms > start_ms + sim_seconds * 1000.0:
                break
        raise AssertionError(f"no {kind} within {sim_seconds} s of simulation time (at {self.sim_ms} ms)")

    def stderr(self) -> str:
        """What the process wrote to its stderr so far."""
        return self.vehicle.stderr()

    def texts(self) -> list[str]:
        """Every STATUSTEXT received so far, chunked ones (MAVLink 2 ``id`` != 0) joined in order."""
        out: list[str] = []
        chunks: dict[int, int] = {}  # id -> index in out
        for m in self.seen:
            ident = getattr(m, "id", 0)
            if ident and ident in chunks:
                out[chunks[ident]] += m.text
                continue
            if ident:
                chunks[ident] = len(out)
            out.append(m.text)
        return out

    def command_long(self, command: int, *params: float, attempts: int = 1) -> Any:
        """Send COMMAND_LONG (up to ``attempts`` times, 1 s of simulation time apart) and return its ACK."""
        p = list(params) + [0.0] * (7 - len(params))
        for attempt in range(attempts):
            self.mav.mav.command_long_send(self.sysid, 1, command, attempt, *p)
            try:
                return self.wait_for("COMMAND_ACK", 1.0, lambda m: m.command == command)
            except AssertionError:
                if attempt == attempts - 1:
                    raise
        raise AssertionError("unreachable")


def start_sim(*extra: str, speed: str = "10") -> Sim:
    """A vehicle started by :func:`uavm_sitl.testing.start_vehicle` (``extra`` appended to its command line)."""
    vehicle = testing.start_vehicle(speed=speed, extra_args=extra)
    try:
        mav = mavutil.mavlink_connection(vehicle.gcs_url, source_system=245, source_component=190)
    except BaseException:
        _stop(vehicle)
        raise
    sim = Sim(vehicle, mav)
    try:
        sim.wait_for("HEARTBEAT")  # the udpin client learns the vehicle's address from it
    except BaseException:
        stop_sim(sim)
        raise
    return sim


def _stop(vehicle: testing.RunningVehicle) -> None:
    if vehicle.process.poll() is None:
        vehicle.process.kill()
    vehicle.process.wait(timeout=10)
    if vehicle.process.stdout is not None:
        vehicle.process.stdout.close()
    vehicle._stderr.close()


def stop_sim(sim: Sim) -> None:
    _stop(sim.vehicle)
    sim.mav.close()


@pytest.fixture
def sim() -> Iterator[Sim]:
    s = start_sim()
    try:
        yield s
    finally:
        stop_sim(s)
