"""SITL integration tests for anyone: a running ``firmware-sim`` per test, as a pytest plugin.

Installed with the package (entry point ``pytest11``), so any project that has
``uavm-sitl`` installed gets the ``uavm_vehicle`` fixture::

    import pytest
    from pymavlink import mavutil

    @pytest.mark.uavm_vehicle(env="wall", speed="max", params={"EE_KP_T": 150})
    def test_my_gcs_sees_the_vehicle(uavm_vehicle):
        link = mavutil.mavlink_connection(uavm_vehicle.gcs_url)
        assert link.wait_heartbeat(timeout=10).get_srcSystem() == uavm_vehicle.system_id

The fixture starts ``firmware-sim`` on free ports (its GCS and API links send to
ports nobody else uses, the Zenoh peer listens on a free TCP port), waits for its
readiness line, hands the test a :class:`RunningVehicle` with every endpoint, and
stops the process after the test (SIGTERM, then SIGKILL), whatever the outcome.
The marker's keywords are those of :func:`start_vehicle`. Outside pytest,
:func:`running_vehicle` is the same as a context manager.

Connect where the vehicle sends: MAVSDK on :attr:`RunningVehicle.api_url`
(``udpin://127.0.0.1:<port>``), pymavlink or MAVProxy on
:attr:`RunningVehicle.gcs_url`, Zenoh subscribers on
:attr:`RunningVehicle.zenoh_endpoint`. A test that needs every Zenoh sample asks for
``zenoh_delivery="block"``: by default the vehicle drops what a subscriber that falls
behind has no room for (a gap in its sequence numbers) rather than wait for it.
"""

from __future__ import annotations

import contextlib
import os
import select
import signal
import subprocess
import sys
import tempfile
import time
from collections.abc import Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import IO, Any

from uavm_sitl.contracts.errors import UavmError
from uavm_sitl.contracts.params import ParamSet
from uavm_sitl.transport import ports

#: Wall seconds a vehicle may take to print its readiness line (it imports Pinocchio and builds the dialect).
READY_TIMEOUT_S = 30.0
#: Wall seconds a vehicle gets to exit after SIGTERM before it is killed.
STOP_TIMEOUT_S = 10.0


@dataclass
class RunningVehicle:
    """A ``firmware-sim`` process and where to reach it."""

    process: subprocess.Popen[str]
    layout: ports.Layout
    api_port: int
    zenoh_endpoint: str  # e.g. tcp/127.0.0.1:40123; "" with zenoh off
    ready_line: str
    log_dir: Path | None
    _stderr: IO[str] = field(repr=False)

    @property
    def system_id(self) -> int:
        return self.layout.system_id

    @property
    def instance(self) -> int:
        return self.layout.instance

    @property
    def api_url(self) -> str:
        """MAVSDK connection URL of the API link (the vehicle sends there)."""
        return f"udpin://127.0.0.1:{self.api_port}"

    @property
    def gcs_url(self) -> str:
        """pymavlink connection string of the GCS link (the vehicle sends there)."""
        return f"udpin:127.0.0.1:{self.layout.gcs_port}"

    @property
    def gcs_connect_url(self) -> str:
        """The GCS link in ``uavm-gcs --connect`` syntax."""
        return f"udpin://127.0.0.1:{self.layout.gcs_port}"

    def stderr(self) -> str:
        """What the vehicle wrote to stderr so far (its log)."""
        self._stderr.seek(0)
        return self._stderr.read()

    def stop(self, sig: int = signal.SIGTERM) -> int:
        """Stop the process (``sig``, then SIGKILL after STOP_TIMEOUT_S); its exit code."""
        if self.process.poll() is None:
            self.process.send_signal(sig)
            try:
                self.process.wait(timeout=STOP_TIMEOUT_S)
            except subprocess.TimeoutExpired:
                self.process.kill()
                self.process.wait(timeout=STOP_TIMEOUT_S)
        return int(self.process.returncode)


def vehicle_command(
    layout: ports.Layout,
    api_port: int,
    *,
    env: str = "none",
    speed: str | float = "max",
    start: str = "hover",
    params: Mapping[str, object] | None = None,
    zenoh: bool = True,
    log_dir: Path | None = None,
    extra_args: Sequence[str] = (),
    zenoh_auth: Path | None = None,
    zenoh_delivery: str | None = None,
) -> list[str]:
    """The ``firmware-sim`` command line for these settings (parameters validated here first).

    ``zenoh_auth``: the vehicle's access file (``--zenoh-auth``, :mod:`uavm_sitl.transport.zenoh_security`);
    subscribers then need ``credentials=`` (:func:`uavm_sitl.transport.zenoh_security.load_credentials`).
    ``zenoh_delivery``: ``"block"`` when the test needs every Zenoh sample (a subscriber that falls
    behind then holds the vehicle back); None or ``"drop"``: the vehicle's default, a subscriber that
    falls behind loses samples (``--zenoh-delivery``).
    """
    values = dict(params or {})
    ParamSet(values)  # a bad name or value fails the test set-up with the registry's message
    cmd = [sys.executable, "-m", "firmware_sim.io.node", *layout.args(), "--api-port", str(api_port),
           "--speed", str(speed), "--env", env, "--start", start]  # fmt: skip
    for name, value in values.items():
        cmd += ["--set", f"{name}={value}"]
    cmd += ["--zenoh-listen", "tcp/127.0.0.1:0"] if zenoh else ["--zenoh-mode", "off"]
    if zenoh_auth is not None:
        cmd += ["--zenoh-auth", str(zenoh_auth)]
    if zenoh_delivery is not None:
        cmd += ["--zenoh-delivery", zenoh_delivery]
    if log_dir is not None:
        cmd += ["--log", str(log_dir)]
    return [*cmd, *extra_args]


#: Attempts to start on fresh ports when another process took one between the probe and the bind.
START_ATTEMPTS = 3


def start_vehicle(*, layout: ports.Layout | None = None, api_port: int | None = None, **settings: Any) -> RunningVehicle:
    """Start ``firmware-sim`` on free ports and wait until it is ready (keywords: :func:`vehicle_command`).

    ``layout`` and ``api_port`` (both, e.g. an earlier vehicle's, to restart it as the same
    instance on the same ports) replace the free ones; those ports are then tried once.
    """
    if (layout is None) != (api_port is None):
        raise ValueError("start_vehicle: give layout and api_port together")
    if layout is not None and api_port is not None:
        return _start_once(settings, (layout, api_port))
    for attempt in range(START_ATTEMPTS):
        try:
            return _start_once(settings)
        except _PortTaken:
            if attempt == START_ATTEMPTS - 1:
                raise
    raise AssertionError("unreachable")


class _PortTaken(UavmError):
    """The vehicle could not bind a port that was free a moment before."""


def _start_once(settings: dict[str, Any], where: tuple[ports.Layout, int] | None = None) -> RunningVehicle:
    if where is None:
        layout = ports.free_layout()
        api_port = _free_udp_port(exclude={layout.gcs_port, layout.gcs_local, layout.api_local})
    else:
        layout, api_port = where
    cmd = vehicle_command(layout, api_port, **settings)
    stderr = tempfile.TemporaryFile(mode="w+")  # noqa: SIM115 - a file (a chatty vehicle never blocks on a full pipe), closed with the vehicle
    process = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=stderr, text=True, env={**os.environ})
    try:
        line = _readiness_line(process, stderr)
    except BaseException:
        if process.poll() is None:
            process.kill()
        process.wait(timeout=STOP_TIMEOUT_S)
        stderr.close()
        raise
    # the endpoint is the word after "zenoh listen" (an access-control note or "; signing ..." may follow)
    zenoh = line.rsplit("zenoh listen ", 1)[1].split()[0].rstrip(";") if "zenoh listen " in line else ""
    return RunningVehicle(process, layout, api_port, zenoh, line, settings.get("log_dir"), stderr)


@contextlib.contextmanager
def running_vehicle(**settings: Any) -> Iterator[RunningVehicle]:
    """:func:`start_vehicle` as a context manager: the vehicle is stopped on exit, whatever happens."""
    vehicle = start_vehicle(**settings)
    try:
        yield vehicle
    finally:
        vehicle.stop()
        if vehicle.process.stdout is not None:
            vehicle.process.stdout.close()
        vehicle._stderr.close()


def _free_udp_port(exclude: set[int]) -> int:
    for _ in range(200):
        port = ports.free_layout().gcs_port
        if port not in exclude and ports.udp_port_free(port):
            return port
    raise UavmError("no free UDP port found")


def _readiness_line(process: subprocess.Popen[str], stderr: IO[str]) -> str:
    assert process.stdout is not None
    deadline = time.monotonic() + READY_TIMEOUT_S
    while time.monotonic() < deadline:
        ready, _, _ = select.select([process.stdout], [], [], 0.2)
        if ready:
            line = process.stdout.readline()
            if line.startswith("firmware-sim ready"):
                return line.strip()
            if not line and process.poll() is not None:
                break
        elif process.poll() is not None:
            break
    stderr.seek(0)
    log = stderr.read().strip()[-2000:]
    error = _PortTaken if "cannot bind" in log or "in use" in log else UavmError
    raise error(f"firmware-sim did not become ready (exit {process.poll()}): {log}")


# --- the pytest plugin --------------------------------------------------------------
def pytest_configure(config: Any) -> None:
    config.addinivalue_line(
        "markers",
        "uavm_vehicle(env='none', speed='max', start='hover', params=None, zenoh=True, log_dir=None, extra_args=(), zenoh_auth=None, "
        "zenoh_delivery=None): "
        "settings of the uavm_vehicle fixture's firmware-sim",
    )


def _fixture() -> Any:
    import pytest

    @pytest.fixture
    def uavm_vehicle(request: Any) -> Iterator[RunningVehicle]:
        """A running ``firmware-sim`` on free ports, configured by the ``uavm_vehicle`` marker; stopped after the test."""
        marker = request.node.get_closest_marker("uavm_vehicle")
        settings = dict(marker.kwargs) if marker is not None else {}
        with running_vehicle(**settings) as vehicle:
            yield vehicle

    return uavm_vehicle


uavm_vehicle = _fixture()
