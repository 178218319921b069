"""``firmware-sim``: the UAV-M as a MAVLink 2 vehicle process that talks like PX4 SITL.

One process, one loop, one clock (simulation time). Each iteration:

1. steps the :class:`~firmware_sim.vehicle.Vehicle` by dT under the autopilot's set-point
   (the step's record carries the state at the current simulation time);
2. reads at most a few datagrams per link and answers them (commands, parameters,
   TIMESYNC, FTP NAK), so a flooding client cannot starve the simulation;
3. sends the telemetry due at this simulation time on each link;
4. advances the clock and, at ``--speed X``, sleeps until the step is due on the wall clock.

Links (PX4's layout for instance N, system id N+1, component 1): the GCS link
listens on UDP 18570+N and sends to 127.0.0.1:14550 (``--gcs-port``), the API
link listens on 14580+N and sends to 127.0.0.1:14540+N (``--api-port``); a peer
that sends to a local port is answered at its own address. The process prints
one readiness line on stdout; SIGINT/SIGTERM stop it cleanly with exit code 0.

Scope (first slice of issue 3): ``--start hover`` only, armed in AUTO.LOITER
holding the start position; no Zenoh, missions, offboard or signing yet.
"""

from __future__ import annotations

import argparse
import logging
import signal
import sys
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from types import FrameType
from typing import Any, NoReturn

from firmware_sim.kinematics import Sensed
from firmware_sim.mavlink.autopilot import Autopilot
from firmware_sim.mavlink.clock import Pacer, SimClock, parse_speed
from firmware_sim.mavlink.commands import CommandHandler
from firmware_sim.mavlink.home import Home
from firmware_sim.mavlink.link import LinkConfig, MavlinkLink
from firmware_sim.mavlink.messages import BUILDERS, DEFAULT_INTERVALS_US, TelemetrySource, statustext_messages
from firmware_sim.mavlink.params_service import ParamsService
from firmware_sim.mavlink.replies import answer_ftp, answer_timesync
from firmware_sim.mavlink.telemetry import TelemetryScheduler
from firmware_sim.model import load_model
from firmware_sim.vehicle import Vehicle
from uavm_sitl.errors import SimulationError, UavmError
from uavm_sitl.params import ParamSet, parse_assignments
from uavm_sitl.protocol.dialect import load_dialect

GCS_LOCAL_BASE = 18570
GCS_REMOTE_PORT = 14550
API_LOCAL_BASE = 14580
API_REMOTE_BASE = 14540
REMOTE_HOST = "127.0.0.1"
BIND_HOST = "0.0.0.0"  # as PX4: any interface, answered at the sender's address
MAX_INSTANCE = 254  # system id = instance + 1 <= 255
COMPONENT_ID = 1

_d = load_dialect()
_log = logging.getLogger("firmware_sim.node")
_COMMANDS = frozenset({"COMMAND_LONG", "COMMAND_INT"})


@dataclass(frozen=True)
class NodeConfig:
    """The command line, validated."""

    instance: int = 0
    speed: float | None = 1.0  # None: as fast as possible
    start: str = "hover"
    env: str = "none"
    overrides: dict[str, str] = field(default_factory=dict)
    gcs_port: int = GCS_REMOTE_PORT
    api_port: int | None = None  # None: 14540 + instance

    @property
    def system_id(self) -> int:
        return self.instance + 1

    def link_configs(self) -> tuple[LinkConfig, LinkConfig]:
        """(GCS, API) link: local bind address and default remote."""
        api_port = API_REMOTE_BASE + self.instance if self.api_port is None else self.api_port
        return (
            LinkConfig("gcs", (BIND_HOST, GCS_LOCAL_BASE + self.instance), (REMOTE_HOST, self.gcs_port)),
            LinkConfig("api", (BIND_HOST, API_LOCAL_BASE + self.instance), (REMOTE_HOST, api_port)),
        )


class Node:
    """The vehicle, its autopilot and its two MAVLink links, stepped by :meth:`step`."""

    def __init__(self, config: NodeConfig) -> None:
        self.config = config
        self.system_id = config.system_id
        self.params = ParamSet(config.overrides)
        self.vehicle = Vehicle(load_model(), self.params, environment=config.env)
        self.clock = SimClock(self.vehicle.dt)
        self.home = Home()
        self._sensed: Sensed = self.vehicle.sense()
        self.autopilot = Autopilot(self._sensed, in_air=True)
        self.links: list[MavlinkLink] = []
        for link_config in config.link_configs():
            self.links.append(MavlinkLink(link_config, self.system_id, COMPONENT_ID))
        self._schedulers = {id(link): TelemetryScheduler(DEFAULT_INTERVALS_US, set(BUILDERS)) for link in self.links}
        self._source = TelemetrySource(self._sensed, 0.0, self.clock, self.autopilot, self.home, self.system_id)
        self.params_service = ParamsService(self.params, self.vehicle, self.warn)
        self.commands = CommandHandler(self, self.warn)
        self._statustext_id = 0
        self.stop_requested = False

    # --- CommandHost -----------------------------------------------------------------
    def latest_sensed(self) -> Sensed:
        """The state at the current simulation time."""
        return self._sensed

    def now_us(self) -> int:
        """Current simulation time (us)."""
        return self.clock.time_us

    def scheduler_of(self, link: MavlinkLink) -> TelemetryScheduler:
        return self._schedulers[id(link)]

    def send_message(self, link: MavlinkLink, msg_id: int) -> bool:
        """Send one ``msg_id`` now on ``link``; False when it cannot be built."""
        builder = BUILDERS.get(msg_id)
        if builder is None:
            return False
        link.mav.send(builder(self._source, link.mav))
        return True

    # --- events ----------------------------------------------------------------------
    def warn(self, text: str) -> None:
        """A STATUSTEXT warning on every link (and the log)."""
        self.statustext(_d.MAV_SEVERITY_WARNING, text)

    def statustext(self, severity: int, text: str) -> None:
        _log.info("t=%.3f s: %s", self.clock.time_s, text)
        self._statustext_id = self._statustext_id % 65535 + 1
        for link in self.links:
            for msg in statustext_messages(link.mav, severity, text, self._statustext_id):
                link.mav.send(msg)

    # --- the loop ----------------------------------------------------------------------
    def readiness_line(self) -> str:
        """The one line printed when the node is ready: where it listens and sends."""
        speed = "max" if self.config.speed is None else f"{self.config.speed:g}"
        links = "; ".join(
            f"{link.config.name} listen udp:{link.local[0]}:{link.local[1]} send udp:{link.remote[0]}:{link.remote[1]}"
            for link in self.links
        )
        return f"firmware-sim ready: sysid {self.system_id} compid {COMPONENT_ID}; {links}; speed {speed}"

    def step(self) -> None:
        """One control step, its input and its telemetry; then the clock advances by dT."""
        record = self.vehicle.step(self.autopilot.vehicle_setpoint())
        self._sensed = record.sensed
        self._source.sensed, self._source.time_s = record.sensed, record.t
        for link in self.links:
            for msg in link.poll():
                self._dispatch(link, msg)
        now_us = self.clock.time_us
        for link in self.links:
            for msg_id in self._schedulers[id(link)].due(now_us):
                link.mav.send(BUILDERS[msg_id](self._source, link.mav))
        self.params_service.pump()
        self.clock.tick()

    def run(self, pacer: Pacer) -> None:
        """Step until :attr:`stop_requested`; raises SimulationError if the dynamics diverge."""
        while not self.stop_requested:
            self.step()
            pacer.wait(self.clock.time_s)

    def close(self) -> None:
        for link in self.links:
            link.close()

    # --- input -------------------------------------------------------------------------
    def _dispatch(self, link: MavlinkLink, msg: Any) -> None:
        try:
            self._handle(link, msg)
        except Exception:  # a handler bug must not take the vehicle down; it is logged loudly
            _log.exception("error handling %s from %d/%d", msg.get_type(), msg.get_srcSystem(), msg.get_srcComponent())

    def _handle(self, link: MavlinkLink, msg: Any) -> None:
        kind = msg.get_type()
        if kind in _COMMANDS:
            self.commands.handle(link, msg)
        elif self.params_service.handle(link, msg):
            pass
        elif kind == "TIMESYNC":
            answer_timesync(link.mav, msg, self.clock.time_us * 1000)
        elif kind == "FILE_TRANSFER_PROTOCOL":
            answer_ftp(link.mav, msg)


# --- command line ---------------------------------------------------------------------
class _Parser(argparse.ArgumentParser):
    """argparse with one-line errors (exit 2)."""

    def error(self, message: str) -> NoReturn:
        self.exit(2, f"firmware-sim: error: {message}\n")


def build_parser() -> argparse.ArgumentParser:
    p = _Parser(prog="firmware-sim", description="The UAV-M vehicle process: MAVLink 2 like a PX4 SITL instance.")
    p.add_argument("--instance", type=int, default=0, help="instance N: system id N+1, PX4 port layout (default 0)")
    p.add_argument("--speed", default="1", help="simulation speed: a factor > 0 of real time, or 'max' (default 1)")
    p.add_argument("--start", choices=("hover",), default="hover", help="start state (hover: armed, AUTO.LOITER)")
    p.add_argument("--env", choices=("none", "wall", "springs"), default="none", help="environment (default none)")
    p.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", help="override a parameter (repeatable)")
    p.add_argument("--gcs-port", type=int, default=GCS_REMOTE_PORT, help="remote port of the GCS link (default 14550)")
    p.add_argument("--api-port", type=int, default=None, help="remote port of the API link (default 14540+N)")
    return p


def config_from_args(argv: Sequence[str] | None) -> NodeConfig:
    """Parse and validate the command line; UavmError for invalid values."""
    args = build_parser().parse_args(argv)
    if not 0 <= args.instance <= MAX_INSTANCE:
        raise UavmError(f"--instance must be in 0..{MAX_INSTANCE}, got {args.instance}")
    for name, port in (("--gcs-port", args.gcs_port), ("--api-port", args.api_port)):
        if port is not None and not 1 <= port <= 65535:
            raise UavmError(f"{name} must be a UDP port 1..65535, got {port}")
    overrides = parse_assignments(args.set)
    ParamSet(overrides)  # validate here, so a bad --set fails before anything binds
    return NodeConfig(
        instance=args.instance,
        speed=parse_speed(args.speed),
        start=args.start,
        env=args.env,
        overrides=overrides,
        gcs_port=args.gcs_port,
        api_port=args.api_port,
    )


def _install_signal_handlers(node: Node) -> None:
    def request_stop(signum: int, frame: FrameType | None) -> None:
        node.stop_requested = True

    signal.signal(signal.SIGINT, request_stop)
    signal.signal(signal.SIGTERM, request_stop)


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of ``firmware-sim``; returns the exit code (0 clean stop, 1 divergence, 2 usage)."""
    logging.basicConfig(level=logging.INFO, format="firmware-sim: %(message)s", stream=sys.stderr)
    try:
        config = config_from_args(argv)
        node = Node(config)
    except UavmError as exc:
        print(f"firmware-sim: error: {exc}", file=sys.stderr)
        return 2
    _install_signal_handlers(node)
    print(node.readiness_line(), flush=True)
    started = time.monotonic()
    try:
        node.run(Pacer(config.speed))
    except SimulationError as exc:
        _log.error("stopped: %s", exc)
        return 1
    finally:
        node.close()
        _log_rate(node.clock.time_s, time.monotonic() - started)
    return 0


def _log_rate(sim_s: float, wall_s: float) -> None:
    factor = sim_s / wall_s if wall_s > 0 else float("inf")
    _log.info("stopped at t = %.3f s simulated in %.3f s wall (real-time factor %.2f)", sim_s, wall_s, factor)


if __name__ == "__main__":
    sys.exit(main())
