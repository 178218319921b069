"""``firmware-sim``: the UAV-M as a MAVLink 2 vehicle process that talks like PX4 SITL.

One process, one loop, one clock (simulation time). Each iteration:

1. asks the :class:`~firmware_sim.core.flight.commander.Commander` for the step's set-point
   and steps the :class:`~firmware_sim.core.vehicle.Vehicle` by dT under it (the step's
   record carries the state at the current simulation time);
2. reads its input and answers it (commands, parameters, offboard and end-effector
   set-points, TIMESYNC, FTP NAK), bounded per step in frames and in time and shared
   round-robin over the sources (:class:`~firmware_sim.io.mavlink.link.InputPoller`), so a
   flooding client can starve neither the simulation nor another client; what was shed
   is told by a STATUSTEXT warning at most once per :data:`REPEAT_TEXT_US` and counted in
   SYS_STATUS.errors_comm;
3. publishes the step's arm wrenches and passivity sample on Zenoh
   (:mod:`firmware_sim.io.zenoh_publisher`; ``--zenoh-mode off`` to disable), pumps the
   mission protocol, sends the commander's events as STATUSTEXT and the telemetry
   due at this simulation time on each link, and logs the step (``--log``);
4. advances the clock and, at ``--speed X``, sleeps until the step is due on the wall clock.

Links (PX4's layout for instance N, system id N+1, component 1): the GCS link
listens on UDP 18570+N and sends to 127.0.0.1:14550 (``--gcs-port``), the API
link listens on 14580+N and sends to 127.0.0.1:14540+N (``--api-port``); a peer
that sends to a local port is answered at its own address. The process prints
one readiness line on stdout; SIGINT/SIGTERM stop it cleanly with exit code 0.

Refusals of streamed input (offboard and end-effector set-points have no ACK)
are reported by STATUSTEXT, each distinct text at most once per
:data:`REPEAT_TEXT_US` of simulation time so a bad stream cannot flood the links.
"""

from __future__ import annotations

import argparse
import dataclasses
import logging
import math
import signal
import sys
import time
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from types import FrameType
from typing import Any, NoReturn

from firmware_sim.core.arm_poses import X_E_INITIAL, X_E_STOWED
from firmware_sim.core.battery import Battery
from firmware_sim.core.flight.commander import Commander
from firmware_sim.core.flight.events import InteractionEvents
from firmware_sim.core.flight.setpoint import EndEffectorLimits
from firmware_sim.core.kinematics import Sensed
from firmware_sim.core.land_detector import LandDetector, LandDetectorParams, LandState
from firmware_sim.core.model import load_model
from firmware_sim.core.sensors.readings import FailureMode, SensorKind
from firmware_sim.core.vehicle import Vehicle
from firmware_sim.io.flight_log import (
    PARAMS_FILE,
    RUN_FILE,
    FlightLog,
    LoggedInput,
    logged_steps,
    read_inputs,
    read_run,
)
from firmware_sim.io.mavlink.clock import Pacer, SimClock, parse_speed
from firmware_sim.io.mavlink.commands import CommandHandler
from firmware_sim.io.mavlink.link import INPUT_BUDGET_S, InputPoller, LinkConfig, MavlinkLink
from firmware_sim.io.mavlink.messages import BUILDERS, DEFAULT_INTERVALS_US, TelemetrySource, statustext_messages
from firmware_sim.io.mavlink.mission_service import MissionService, mission_item_reached_message
from firmware_sim.io.mavlink.offboard import parse_local_ned
from firmware_sim.io.mavlink.params_service import ParamsService
from firmware_sim.io.mavlink.replies import answer_ftp, answer_timesync
from firmware_sim.io.mavlink.signing_state import SigningState
from firmware_sim.io.mavlink.signing_state import default_path as default_state_path
from firmware_sim.io.mavlink.telemetry import TelemetryScheduler
from firmware_sim.io.zenoh_publisher import (
    DELIVERIES,
    ZENOH_MODES,
    ZenohPublisher,
    ZenohSettings,
    check_settings,
    open_publisher,
)
from uavm_sitl.contracts.errors import ProtocolError, SimulationError, UavmError
from uavm_sitl.contracts.geodesy import Home, parse_home
from uavm_sitl.contracts.params import ParamSet, parse_assignments
from uavm_sitl.contracts.protocol.dialect import load_dialect
from uavm_sitl.contracts.protocol.signing import SignatureCheck, load_key, parse_policy
from uavm_sitl.contracts.stop_signals import make_stop_signals_deliverable
from uavm_sitl.transport.ports import zenoh_endpoint

GCS_LOCAL_BASE = 18570
GCS_REMOTE_PORT = 14550
API_LOCAL_BASE = 14580
API_REMOTE_BASE = 14540
REMOTE_HOST = "127.0.0.1"
BIND_HOST = "0.0.0.0"  # as PX4: any interface, answered at the sender's address
MAX_INSTANCE = 254  # system id = instance + 1 <= 255
COMPONENT_ID = 1

_d = load_dialect()
_log = logging.getLogger("firmware_sim.io.node")
_COMMANDS = frozenset({"COMMAND_LONG", "COMMAND_INT"})
#: Messages any system may send when MAV_GCS_SYSID restricts who commands: they change nothing.
_ANYONE = frozenset({"HEARTBEAT", "TIMESYNC", "FILE_TRANSFER_PROTOCOL"})
#: A refusal text is repeated at most once per this much simulation time (us).
REPEAT_TEXT_US = 1_000_000
_SENSOR_NAMES = {SensorKind.GYRO: "gyro", SensorKind.ACCEL: "accel", SensorKind.MAG: "mag", SensorKind.BARO: "baro",
                 SensorKind.GPS: "GPS"}  # fmt: skip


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
    params_file: Path | None = None  # loaded before ``overrides``
    home: Home = field(default_factory=Home)
    log_dir: Path | None = None
    replay_dir: Path | None = None  # inputs come from this log instead of the links
    replay_system_id: int | None = None  # the logged vehicle's system id (run.json); None: not a replay, or an old log
    replay_steps: int | None = None  # a replay without --duration: the steps its state.bin covers
    duration_s: float | None = None  # stop after this much simulation time (a replay without it: where the log ends)
    zenoh_wait_s: float = 0.0  # wall seconds to wait for Zenoh subscribers before the first step
    signing_key: bytes | None = field(default=None, repr=False)  # never printed
    signing_require: frozenset[str] = frozenset({"gcs"})
    signing_state: Path | None = None  # the signing stream table's file (io.mavlink.signing_state); None: memory only
    zenoh: ZenohSettings = ZenohSettings()  # noqa: RUF009 - frozen, shared safely; peer on tcp/127.0.0.1:7447+N (zenoh_settings); 'off': no zenoh

    @property
    def system_id(self) -> int:
        """instance + 1; a replay is the logged system, whatever --instance (which then chooses the ports only)."""
        return self.instance + 1 if self.replay_system_id is None else self.replay_system_id

    def zenoh_settings(self) -> ZenohSettings:
        """The Zenoh settings, a peer listening on TCP 7447+N of loopback unless told otherwise."""
        z = self.zenoh
        if z.mode == "peer" and z.listen is None:
            return dataclasses.replace(z, listen=zenoh_endpoint(self.instance))
        return z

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
        self.params = load_params(config.params_file, config.overrides)
        uavm = load_model()
        self.vehicle = Vehicle(
            uavm,
            self.params,
            environment=config.env,
            ground=True,
            start=config.start,
            home_alt_amsl_m=config.home.alt_amsl_m,
            sample_sensors=True,
        )
        self.clock = SimClock(self.vehicle.dt)
        # before any MAVLink port binds: a zenoh endpoint that cannot be opened fails the start cleanly
        self.zenoh: ZenohPublisher | None = open_publisher(self.system_id, self.vehicle.dt, config.zenoh_settings(), config.speed)
        self.home = config.home
        self._sensed: Sensed = self.vehicle.sense()
        on_ground = config.start == "ground"
        self.commander = Commander(
            self.params, EndEffectorLimits(uavm, self.params), self.vehicle.dt, self._sensed, X_E_INITIAL, X_E_STOWED, on_ground
        )
        initial = LandState.LANDED if on_ground else LandState.IN_AIR
        self.land_detector = LandDetector(LandDetectorParams.from_params(self.params), initial)
        self._hover_thrust = uavm.total_mass * self.params["SIM_GRAVITY"]
        self._interaction = InteractionEvents()
        self._pending_ee: tuple[tuple[float, ...], tuple[int, int]] | None = None  # (x_e, its source)
        self.battery = Battery(self.params, uavm.total_mass * self.params["SIM_GRAVITY"])
        # before any port binds: a bad log fails the start without holding a port
        self._replay = _Replay(read_inputs(config.replay_dir)) if config.replay_dir is not None else None
        self.links: list[MavlinkLink] = []
        check = None if config.signing_key is None else _signature_check(config.signing_key, config.signing_state)
        for link_id, link_config in enumerate(config.link_configs()):
            link = MavlinkLink(link_config, self.system_id, COMPONENT_ID)
            if check is not None:  # one stream table for both links: a frame taken on one is a replay on the other
                link.enable_signing(check.key, link_id, link_config.name in config.signing_require, check)
            self.links.append(link)
        self._poller = InputPoller(self.links, budget_s=_input_budget_s(config.speed))
        self._shed_told = 0  # datagrams shed when the last warning was sent
        self._shed_told_us: int | None = None
        self._schedulers = {id(link): TelemetryScheduler(DEFAULT_INTERVALS_US, set(BUILDERS)) for link in self.links}
        self._source = TelemetrySource(self._sensed, 0.0, self.clock, self.commander, self.home, self.system_id, self.battery)
        self.params_service = ParamsService(self.params, self.vehicle, self.warn)
        self.commands = CommandHandler(self, self.warn)
        self.missions = MissionService(
            self.home, self.warn, self.commander.load_mission, self._set_mission_current, params=self.params
        )
        self._statustext_id = 0
        self._last_text_us: dict[str, int] = {}
        self.stop_requested = False
        self._links_by_name = {link.config.name: link for link in self.links}
        if self._replay is not None and config.replay_system_id is None:
            _log.warning(_old_log_warning(config, self._replay.entries))
        self._end_steps = self._last_step(config)
        self.log = self._open_log(config) if config.log_dir is not None else None

    def _last_step(self, config: NodeConfig) -> int | None:
        """Steps to run: --duration's, else a replay's to its last logged state or input, else None (until stopped)."""
        if config.duration_s is not None:
            return round(config.duration_s / self.clock.dt)
        if self._replay is None or config.replay_steps is None:
            return None
        last_input = self._replay.last_step
        return max(config.replay_steps, 0 if last_input is None else last_input + 1)

    def _open_log(self, config: NodeConfig) -> FlightLog:
        run = {"start": config.start, "env": config.env, "home": [self.home.lat_deg, self.home.lon_deg, self.home.alt_amsl_m],
               "system_id": self.system_id}  # fmt: skip
        model = self.vehicle.dynamics.model
        assert config.log_dir is not None
        return FlightLog(config.log_dir, self.params, run, model.nq, model.nv, self.vehicle.dt)

    # --- CommandHost -----------------------------------------------------------------
    def latest_sensed(self) -> Sensed:
        """The state at the current simulation time."""
        return self._sensed

    def now_us(self) -> int:
        """Current simulation time (us)."""
        return self.clock.time_us

    def scheduler_of(self, link: MavlinkLink) -> TelemetryScheduler:
        return self._schedulers[id(link)]

    def inject_failure(self, kind: SensorKind, mode: FailureMode) -> None:
        """MAV_CMD_INJECT_FAILURE, accepted: the sensor fails (or works again, OK) from the next step on."""
        self.vehicle.inject_failure(kind, mode)
        self._source.injected[kind] = mode
        severity = _d.MAV_SEVERITY_INFO if mode == FailureMode.OK else _d.MAV_SEVERITY_WARNING
        self.statustext(severity, f"Failure injection: {_SENSOR_NAMES[kind]} {mode.name}")

    def send_message(self, link: MavlinkLink, msg_id: int) -> bool:
        """Send one ``msg_id`` now on ``link``; False when it cannot be built."""
        builder = BUILDERS.get(msg_id)
        if builder is None:
            return False
        link.mav.send(builder(self._source, link.mav))
        return True

    # --- events ----------------------------------------------------------------------
    def warn(self, text: str) -> None:
        """A STATUSTEXT warning on every link (and the log); the same text at most once per REPEAT_TEXT_US."""
        now = self.clock.time_us
        last = self._last_text_us.get(text)
        if last is not None and now - last < REPEAT_TEXT_US:
            return
        if len(self._last_text_us) > 256:  # bounded: a fuzzer can make many distinct texts
            self._last_text_us.clear()
        self._last_text_us[text] = now
        self.statustext(_d.MAV_SEVERITY_WARNING, text)

    def statustext(self, severity: int, text: str) -> None:
        _log.info("t=%.3f s: %s", self.clock.time_s, text)
        if self.log is not None:
            self.log.event(self.clock.time_s, text)
        self._statustext_id = self._statustext_id % 65535 + 1
        for link in self.links:
            for msg in statustext_messages(link.mav, severity, text, self._statustext_id):
                link.mav.send(msg)

    def announce_boot(self) -> None:
        """HEARTBEAT with MAV_STATE_BOOT on every link: up, its clock not yet running (PX4 says BOOT while it boots).

        Sent while ``--zenoh-wait`` holds the first step, so that a ground client that
        learns the system id from the heartbeat (``uavm-gcs record``, ``monitor``) can
        subscribe to the Zenoh keys the vehicle waits for.
        """
        for link in self.links:
            link.advance_signing_clock()
            msg = BUILDERS[_d.MAVLINK_MSG_ID_HEARTBEAT](self._source, link.mav)
            msg.system_status = _d.MAV_STATE_BOOT
            link.mav.send(msg)

    # --- the loop ----------------------------------------------------------------------
    def readiness_line(self) -> str:
        """The one line printed when the node is ready: where it listens and sends."""
        speed = "max" if self.config.speed is None else f"{self.config.speed:g}"
        links = "; ".join(
            f"{link.config.name} listen udp:{link.local[0]}:{link.local[1]} send udp:{link.remote[0]}:{link.remote[1]}"
            for link in self.links
        )
        zenoh = "zenoh off" if self.zenoh is None else self.zenoh.describe()
        signed = [link.config.name for link in self.links if link.require_signed]
        signing = f"; signing required on {','.join(signed)}" if signed else ""
        return f"firmware-sim ready: sysid {self.system_id} compid {COMPONENT_ID}; {links}; speed {speed}; {zenoh}{signing}"

    def step(self) -> None:
        """One control step, its input and its telemetry; then the clock advances by dT."""
        now_us = self.clock.time_us
        setpoint = self.commander.update(self._sensed, self.land_detector.landed, now_us)
        record = self.vehicle.step(setpoint)
        self.land_detector.update_from_record(record, self._hover_thrust)
        if self.zenoh is not None:
            self.zenoh.publish(record)
        self.battery.update(self.commander.motors_on, record.f_th, self.clock.dt)
        self.commander.battery(self.battery.remaining)
        self._sensed = record.sensed
        source = self._source
        source.sensed, source.time_s, source.record = record.sensed, record.t, record
        source.readings.update(record.readings, record.t)
        source.estimator = record.estimator
        self.commander.estimator_status(record.estimator)
        self._read_inputs()
        if self._pending_ee is not None:
            (values, source), self._pending_ee = self._pending_ee, None
            self._refusing(lambda: self.commander.set_end_effector(values, source))
        self.missions.pump(now_us)
        for seq in self.commander.executor.drain_reached():
            self._mission_item_reached(seq)
        events = self.commander.events
        events.extend(self._interaction.update(record))
        while events:
            self.statustext(*events.pop(0))
        self._send_telemetry(now_us)
        self.params_service.pump()
        if self.log is not None:
            self.log.state(self.clock.steps, record.t, self.vehicle.q.tolist(), self.vehicle.v.tolist())
        self.clock.tick()

    def _read_inputs(self) -> None:
        """Handle this step's input: from the links, or from the replayed log (live input is then ignored)."""
        if self._replay is not None:
            for entry in self._replay.due(self.clock.steps):
                link = self._links_by_name[entry.link]
                for msg in link.decode_frames(entry.frame):
                    self._dispatch(link, msg)
            return
        for link, msg in self._poller.poll():  # one poll(2) for all links; bounded by frames and time (link.py)
            self._dispatch(link, msg)
        if self._poller.shed != self._shed_told:
            self._tell_shed()

    def _tell_shed(self) -> None:
        """Datagrams shed since the last warning, at most once per REPEAT_TEXT_US; SYS_STATUS.errors_comm counts them all."""
        now, shed = self.clock.time_us, self._poller.shed
        self._source.input_shed = shed
        if self._shed_told_us is not None and now - self._shed_told_us < REPEAT_TEXT_US:
            return
        (link, (host, port)), _ = max(self._poller.shed_by_source.items(), key=lambda item: item[1])
        self.warn(f"input shed: {shed - self._shed_told} datagrams over the input budget, most from {host}:{port} on {link}")
        self._shed_told, self._shed_told_us = shed, now

    def _send_telemetry(self, now_us: int) -> None:
        """Send the messages due at ``now_us`` on each link; one due on both links in this step is built once.

        A builder reads only this step's state (the encoder only constructs the message),
        so the message built and packed for one link gives the next link the bytes it
        would have built itself once its own sequence number is in
        (:meth:`MavlinkLink.send_packed_elsewhere`).
        """
        built: dict[int, Any] = {}
        source = self._source
        for link in self.links:
            due = self._schedulers[id(link)].due(now_us)
            if not due:
                continue
            mav = link.mav
            for msg_id in due:
                msg = built.get(msg_id)
                if msg is None:
                    msg = built[msg_id] = BUILDERS[msg_id](source, mav)
                    mav.send(msg)
                else:
                    link.send_packed_elsewhere(msg)

    def run(self, pacer: Pacer) -> None:
        """Step until :attr:`stop_requested` or the duration; raises SimulationError if the dynamics diverge."""
        end_steps = self._end_steps
        paced = pacer.speed is not None  # at --speed max there is nothing to wait for
        while not self.stop_requested and (end_steps is None or self.clock.steps < end_steps):
            self.step()
            if paced:
                pacer.wait(self.clock.time_s)

    def close(self) -> None:
        if self.zenoh is not None:
            self.zenoh.close()  # flushes the partial batch first
        for link in self.links:
            link.close()
        if self.log is not None:
            self.log.close()

    # --- input -------------------------------------------------------------------------
    def _dispatch(self, link: MavlinkLink, msg: Any) -> None:
        if self.log is not None:
            self.log.input(self.clock.steps, link.config.name, bytes(msg.get_msgbuf()))
        try:
            self._handle(link, msg)
        except Exception:  # a handler bug must not take the vehicle down; it is logged loudly
            _log.exception("error handling %s from %d/%d", msg.get_type(), msg.get_srcSystem(), msg.get_srcComponent())

    def _handle(self, link: MavlinkLink, msg: Any) -> None:
        kind = msg.get_type()
        if not self._from_allowed_gcs(link, msg, kind):
            return
        if kind in _COMMANDS:
            self.commands.handle(link, msg)
        elif self.missions.handle(link, msg) or self.params_service.handle(link, msg):
            pass
        elif kind == "SET_POSITION_TARGET_LOCAL_NED":
            self._refusing(lambda: self.commander.offboard_setpoint(parse_local_ned(msg, self.commander.target)))
        elif kind == "UAVM_EE_SETPOINT":  # checked once per step, the latest wins: the check runs an IK
            x_e = (msg.x, msg.y, msg.z, msg.roll, msg.pitch, msg.yaw)
            self._pending_ee = (x_e, (msg.get_srcSystem(), msg.get_srcComponent()))
        elif kind == "HEARTBEAT":
            if msg.type == _d.MAV_TYPE_GCS and self._is_configured_gcs(msg):
                self.commander.gcs_heartbeat()
        elif kind == "TIMESYNC":
            answer_timesync(link.mav, msg, self.clock.time_us * 1000)
        elif kind == "FILE_TRANSFER_PROTOCOL":
            answer_ftp(link.mav, msg)

    def _from_allowed_gcs(self, link: MavlinkLink, msg: Any, kind: str) -> bool:
        """MAV_GCS_SYSID: when set, only that system may command (heartbeats, TIMESYNC and FTP are answered for all)."""
        allowed = int(self.params["MAV_GCS_SYSID"])
        if allowed == 0 or msg.get_srcSystem() == allowed or kind in _ANYONE:
            return True
        reason = f"{kind} from system {msg.get_srcSystem()} refused: only system {allowed} may command (MAV_GCS_SYSID)"
        if kind in _COMMANDS:
            link.mav.command_ack_send(int(msg.command), _d.MAV_RESULT_DENIED, 0, 0, msg.get_srcSystem(), msg.get_srcComponent())
        self.warn(reason)
        return False

    def _is_configured_gcs(self, msg: Any) -> bool:
        """With MAV_GCS_SYSID set, only that system's heartbeats keep the GCS link alive (ArduPilot's rule).

        PX4 counts any MAV_TYPE_GCS heartbeat; with a configured GCS, a foreign one would
        hold off the link-loss failsafe after the configured GCS went silent.
        """
        allowed = int(self.params["MAV_GCS_SYSID"])
        return allowed == 0 or msg.get_srcSystem() == allowed

    def _set_mission_current(self, seq: int) -> None:
        self.commander.set_mission_current(seq)
        for link in self.links:
            self.send_message(link, _d.MAVLINK_MSG_ID_MISSION_CURRENT)

    def _mission_item_reached(self, seq: int) -> None:
        for link in self.links:
            link.mav.send(mission_item_reached_message(link.mav, seq))
            self.send_message(link, _d.MAVLINK_MSG_ID_MISSION_CURRENT)

    def _refusing(self, apply: Callable[[], None]) -> None:
        """Run ``apply``; a ProtocolError is told by STATUSTEXT (streamed set-points have no ACK)."""
        try:
            apply()
        except ProtocolError as exc:
            self.warn(str(exc))


# --- command line ---------------------------------------------------------------------
class _Parser(argparse.ArgumentParser):
    """argparse with one-line errors (exit 2)."""

    def error(self, message: str) -> NoReturn:
        self.exit(2, f"firmware-sim: error: {message}\n")


def build_parser() -> argparse.ArgumentParser:
    p = _Parser(prog="firmware-sim", description="The UAV-M vehicle process: MAVLink 2 like a PX4 SITL instance.")
    p.add_argument("--instance", type=int, default=0, help="instance N: system id N+1, PX4 port layout (default 0)")
    p.add_argument("--speed", default="1", help="simulation speed: a factor > 0 of real time, or 'max' (default 1)")
    p.add_argument("--start", choices=("hover", "ground"), default="hover",
                   help="hover: airborne at SIM_HOVER_ALT, armed, AUTO.LOITER (the paper's scenarios); "
                   "ground: landed, disarmed, arm stowed (default hover)")  # fmt: skip
    p.add_argument("--env", choices=("none", "wall", "springs"), default="none", help="environment (default none)")
    p.add_argument("--params", type=Path, metavar="FILE", help="parameter file (YAML NAME: value), before --set")
    p.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", help="override a parameter (repeatable)")
    p.add_argument("--home", type=parse_home, default=None, metavar="LAT,LON,ALT", help="geodetic home (deg, deg, m AMSL)")
    p.add_argument("--log", type=Path, metavar="DIR", help="log parameters, inputs, state and events to DIR")
    p.add_argument("--replay", type=Path, metavar="DIR",
                   help="replay the inputs logged in DIR as the logged system, to the log's last step unless --duration"
                        " (live input is ignored; --instance then chooses the ports only)")  # fmt: skip
    p.add_argument("--duration", type=float, metavar="S", help="stop after S seconds of simulation time")
    p.add_argument("--gcs-port", type=int, default=GCS_REMOTE_PORT, help="remote port of the GCS link (default 14550)")
    p.add_argument("--api-port", type=int, default=None, help="remote port of the API link (default 14540+N)")
    p.add_argument("--zenoh-mode", choices=ZENOH_MODES, default="peer",
                   help="Zenoh telemetry: peer (listen, no router), client (to --zenoh-connect), off (default peer)")
    p.add_argument("--zenoh-listen", metavar="ENDPOINT",
                   help="peer listen endpoint (default tcp/127.0.0.1:7447+N; tcp/127.0.0.1:0 for any free port)")
    p.add_argument("--zenoh-connect", metavar="ENDPOINT", help="Zenoh router to connect to, e.g. tcp/127.0.0.1:7447")
    p.add_argument("--zenoh-auth", type=Path, metavar="FILE",
                   help="Zenoh access control: a YAML access file (the vehicle's user/password, the users that may "
                   "subscribe); only authenticated subscribers read uavm/<sysid>/**, nobody else publishes there")  # fmt: skip
    p.add_argument("--signing-key", type=Path, metavar="FILE",
                   help="MAVLink 2 signing key: 64 hex digits or a passphrase (SHA-256, as MAVProxy's signing key)")
    p.add_argument("--signing-require", default="gcs", metavar="LINKS",
                   help="links that accept only signed input: gcs, api, gcs,api or none (default gcs; MAVSDK 4 cannot sign)")
    p.add_argument("--signing-state", type=Path, metavar="FILE",
                   help="where the signing timestamps survive restarts, so a captured frame cannot be replayed after one "
                   "(default: beside the key file, KEYFILE.sysid<N>.timestamps)")  # fmt: skip
    p.add_argument("--zenoh-wait", type=float, default=0.0, metavar="S",
                   help="before the first step, wait up to S wall seconds for a subscriber on every Zenoh key "
                        "(meanwhile a HEARTBEAT with state BOOT every wall second)")
    p.add_argument("--zenoh-delivery", choices=DELIVERIES, default=None,
                   help="drop: a subscriber that does not keep up loses samples (sequence gaps), never the vehicle "
                   "its pace; block: lossless, a slow subscriber holds the vehicle back (default drop)")  # fmt: skip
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
    params_file, start, env, home = args.params, args.start, args.env, args.home or Home()
    replay_system_id = replay_steps = None
    if args.replay is not None:
        if overrides or params_file is not None:
            raise UavmError("--replay takes the parameters of the log; --set and --params cannot change them")
        run = read_run(args.replay)
        params_file, start, env = args.replay / PARAMS_FILE, str(run.get("start")), str(run.get("env"))
        home = Home(*run["home"]) if "home" in run else home
        replay_system_id = run.get("system_id")  # what the logged inputs address
        replay_steps = logged_steps(args.replay) if args.duration is None else None
    if not (math.isfinite(args.zenoh_wait) and 0.0 <= args.zenoh_wait <= 3600.0):
        raise UavmError(f"--zenoh-wait must be 0..3600 s, got {args.zenoh_wait}")
    if args.duration is not None and not (math.isfinite(args.duration) and args.duration > 0):
        raise UavmError(f"--duration must be a positive number of seconds, got {args.duration}")
    load_params(params_file, overrides)  # validate here, so a bad file or --set fails before anything binds
    zenoh = check_settings(args.zenoh_mode, args.zenoh_listen, args.zenoh_connect, args.zenoh_auth, args.zenoh_delivery)
    return NodeConfig(
        instance=args.instance,
        speed=parse_speed(args.speed),
        start=start,
        env=env,
        overrides=overrides,
        gcs_port=args.gcs_port,
        api_port=args.api_port,
        params_file=params_file,
        home=home,
        log_dir=args.log,
        replay_dir=args.replay,
        replay_system_id=replay_system_id,
        replay_steps=replay_steps,
        duration_s=args.duration,
        zenoh=zenoh,
        zenoh_wait_s=args.zenoh_wait,
        signing_key=None if args.signing_key is None else load_key(args.signing_key),
        signing_require=parse_policy(args.signing_require),
        signing_state=_signing_state_path(args.signing_key, args.signing_state, args.instance + 1),
    )


def _input_budget_s(speed: float | None) -> float | None:
    """Wall time (s) a step's input may take on average: INPUT_BUDGET_S, more when slower than real time; None at max."""
    if speed is None:  # no pace to keep: input is bounded in frames only
        return None
    return INPUT_BUDGET_S / min(speed, 1.0)


def _signing_state_path(key_file: Path | None, state: Path | None, system_id: int) -> Path | None:
    """``--signing-state``, by default beside ``--signing-key``; it needs a key."""
    if key_file is None:
        if state is not None:
            raise UavmError("--signing-state needs --signing-key")
        return None
    return default_state_path(key_file, system_id) if state is None else state


def _signature_check(key: bytes, state: Path | None) -> SignatureCheck:
    """The vehicle's stream table, read from (and written ahead to) ``state`` when given."""
    return SignatureCheck(key) if state is None else SigningState(state).open(key)


#: Where the vehicle process departs from the registry's defaults (which are the paper's):
#: it flies on its simulated sensors through the estimator, as PX4 SITL does.
VEHICLE_DEFAULTS: dict[str, float] = {"SIM_SENSED": 1}


def load_params(path: Path | None, overrides: dict[str, str]) -> ParamSet:
    """The vehicle's defaults, then the file at ``path`` (if any), then ``overrides``; ParameterError names the culprit."""
    params = ParamSet(VEHICLE_DEFAULTS)
    if path is not None:
        params.load(path)
    params.update(overrides)
    return params


class _Replay:
    """The logged inputs, handed out step by step.

    ``firmware-sim --replay DIR`` replays them as the system ``run.json`` records
    (``system_id``): the inputs address it, so under another ``--instance`` the vehicle
    still is that system (the instance chooses the ports only). A log written before
    run.json recorded the system id is replayed as before, as system ``--instance`` + 1,
    with a warning that names the system its inputs address (inputs addressed to
    another system are ignored, as a live vehicle ignores them). Without ``--duration``
    the replay stops after the log's last step (:func:`logged_steps`).
    """

    def __init__(self, entries: Iterator[LoggedInput]) -> None:
        self._entries = list(entries)
        self._next = 0

    @property
    def entries(self) -> list[LoggedInput]:
        return self._entries

    @property
    def last_step(self) -> int | None:
        """The step of the last logged input (None: none logged)."""
        return self._entries[-1].step if self._entries else None

    def due(self, step: int) -> list[LoggedInput]:
        """The entries logged at ``step`` (the node asks for every step in order)."""
        start = self._next
        while self._next < len(self._entries) and self._entries[self._next].step <= step:
            self._next += 1
        return self._entries[start : self._next]


def _old_log_warning(config: NodeConfig, entries: list[LoggedInput]) -> str:
    """What replaying a log without a system id does, and which --instance its inputs want."""
    assert config.replay_dir is not None
    text = (f"{config.replay_dir / RUN_FILE} records no system id (a log written before it did): replaying as "
            f"system {config.system_id} (--instance {config.instance})")  # fmt: skip
    targets = _addressed_systems(entries)
    addressed = targets - {config.system_id}
    if not targets:
        return f"{text}; none of its inputs addresses a system"
    if not addressed:
        return f"{text}, the system its inputs address"
    if len(addressed) == 1:
        (target,) = addressed
        return f"{text}; its inputs address system {target}: replay with --instance {target - 1} to reproduce them"
    return f"{text}; its inputs address systems {', '.join(map(str, sorted(addressed)))}: those not to it are ignored"


def _addressed_systems(entries: list[LoggedInput]) -> set[int]:
    """The target systems (other than 0, everyone) of the logged frames."""
    decoder = _d.MAVLink(None)
    decoder.robust_parsing = True
    systems: set[int] = set()
    for entry in entries:
        try:
            messages = decoder.parse_buffer(entry.frame) or []
        except Exception:
            continue
        systems.update(t for m in messages if (t := getattr(m, "target_system", 0)))
    return systems


class _StopSignal:
    """SIGINT/SIGTERM as a stop request, installed before anything binds so that an early signal is kept.

    A signal while the node is being built (ports, Zenoh, log files) would otherwise
    kill the process with the default action and leave its log files empty.
    """

    def __init__(self) -> None:
        self.received = False
        self.node: Node | None = None
        make_stop_signals_deliverable()  # a mask inherited from the parent would hold the handlers' signals back
        signal.signal(signal.SIGINT, self._request_stop)
        signal.signal(signal.SIGTERM, self._request_stop)

    def _request_stop(self, signum: int, frame: FrameType | None) -> None:
        self.received = True
        if self.node is not None:
            self.node.stop_requested = True

    def attach(self, node: Node) -> None:
        self.node = node
        node.stop_requested = node.stop_requested or self.received  # a signal during the build stops it at once


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of ``firmware-sim``; returns the exit code (0 clean stop, 1 divergence, 2 usage)."""
    logging.basicConfig(level=logging.INFO, format="firmware-sim: %(message)s", stream=sys.stderr)
    stop = _StopSignal()
    try:
        config = config_from_args(argv)
        node = Node(config)
    except UavmError as exc:
        print(f"firmware-sim: error: {exc}", file=sys.stderr)
        return 2
    stop.attach(node)
    print(node.readiness_line(), flush=True)
    if config.zenoh_wait_s:
        _wait_for_zenoh_subscribers(node, config.zenoh_wait_s)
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


def _wait_for_zenoh_subscribers(node: Node, wall_s: float) -> None:
    """Before the first step, until every Zenoh key has a subscriber (at most ``wall_s``): a recording from step 0."""
    if node.zenoh is None:
        return
    deadline = time.monotonic() + wall_s
    next_heartbeat = time.monotonic()
    while not node.zenoh.has_subscribers() and not node.stop_requested:
        now = time.monotonic()
        if now >= deadline:
            _log.warning("no Zenoh subscriber on every key within %.1f s; starting anyway", wall_s)
            return
        if now >= next_heartbeat:  # 1 Hz of wall time, as a booting PX4 announces itself
            node.announce_boot()
            next_heartbeat = now + 1.0
        time.sleep(0.005)  # the simulation has not started: this wait is in wall time by nature
    _log.info("Zenoh subscribers present; starting")


def _log_rate(sim_s: float, wall_s: float) -> None:
    factor = sim_s / wall_s if wall_s > 0 else float("inf")
    _log.info("stopped at t = %.3f s simulated in %.3f s wall (real-time factor %.2f)", sim_s, wall_s, factor)


if __name__ == "__main__":
    sys.exit(main())
