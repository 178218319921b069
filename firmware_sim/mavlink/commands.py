"""COMMAND_LONG and COMMAND_INT: every command addressed to this vehicle gets one COMMAND_ACK.

:func:`parse_command` turns both messages into one :class:`Command` (NaN stays
NaN: unset parameters arrive as NaN and every handler checks what it uses).
:class:`CommandHandler` maps command ids to handlers; a handler returns an
:class:`Outcome` (the MAV_RESULT and what to send after the ACK) or raises
ProtocolError, which is answered DENIED with a STATUSTEXT giving the reason.
Unknown commands are answered UNSUPPORTED.

Implemented: 20 NAV_RETURN_TO_LAUNCH, 21 NAV_LAND, 22 NAV_TAKEOFF, 176 DO_SET_MODE,
178 DO_CHANGE_SPEED, 192 DO_REPOSITION, 224 DO_SET_MISSION_CURRENT, 300 MISSION_START, 246 PREFLIGHT_REBOOT_SHUTDOWN (always
DENIED: a reboot is a process restart), 400 COMPONENT_ARM_DISARM,
510 GET_MESSAGE_INTERVAL, 511 SET_MESSAGE_INTERVAL, 512 REQUEST_MESSAGE,
520 REQUEST_AUTOPILOT_CAPABILITIES.

Positions follow PX4: COMMAND_LONG altitudes are AMSL, COMMAND_INT altitudes
follow its frame; latitude/longitude NaN (or INT32_MAX in COMMAND_INT) keep the
current position; yaw NaN keeps the current yaw.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, Protocol

from firmware_sim.flight.commander import Commander
from firmware_sim.flight.setpoint import Target, checked_setpoint
from firmware_sim.mavlink.home import Home
from firmware_sim.mavlink.link import MavlinkLink
from firmware_sim.mavlink.messages import BUILDERS
from firmware_sim.mavlink.telemetry import TelemetryScheduler
from uavm_sitl.errors import ProtocolError
from uavm_sitl.protocol import frames
from uavm_sitl.protocol.dialect import load_dialect
from uavm_sitl.protocol.px4_modes import Px4Mode, mode_from_do_set_mode

_d = load_dialect()
INT32_MAX = 2**31 - 1
FORCE_DISARM_MAGIC = 21196
_AMSL_FRAMES = frozenset({_d.MAV_FRAME_GLOBAL, _d.MAV_FRAME_GLOBAL_INT})
_RELATIVE_FRAMES = frozenset({_d.MAV_FRAME_GLOBAL_RELATIVE_ALT, _d.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT})


@dataclass(frozen=True)
class Command:
    """A command from COMMAND_LONG or COMMAND_INT; ``params[4]``/``[5]`` are x/y (degE7 ints for INT)."""

    command: int
    params: tuple[float, float, float, float, float, float, float]
    frame: int | None  # COMMAND_INT's frame; None for COMMAND_LONG
    source: tuple[int, int]  # (system, component) of the sender

    def param(self, n: int) -> float:
        """Parameter ``n`` (1..7)."""
        return self.params[n - 1]


@dataclass(frozen=True)
class Outcome:
    """A MAV_RESULT and an optional action run after the ACK is sent (e.g. the requested message)."""

    result: int
    then: Callable[[], None] | None = None


class CommandHost(Protocol):
    """What the handlers need from the node."""

    system_id: int
    commander: Commander
    home: Home

    def now_us(self) -> int: ...
    def scheduler_of(self, link: MavlinkLink) -> TelemetryScheduler: ...
    def send_message(self, link: MavlinkLink, msg_id: int) -> bool: ...


def parse_command(msg: Any) -> Command:
    """One :class:`Command` from a decoded COMMAND_LONG or COMMAND_INT."""
    source = (msg.get_srcSystem(), msg.get_srcComponent())
    if msg.get_type() == "COMMAND_INT":
        params = (msg.param1, msg.param2, msg.param3, msg.param4, float(msg.x), float(msg.y), msg.z)
        return Command(int(msg.command), params, int(msg.frame), source)
    params = (msg.param1, msg.param2, msg.param3, msg.param4, msg.param5, msg.param6, msg.param7)
    return Command(int(msg.command), params, None, source)


Handler = Callable[[Command, MavlinkLink], Outcome]


class CommandHandler:
    """Dispatches commands; ``notify`` sends a STATUSTEXT (the reason of a refusal)."""

    def __init__(self, host: CommandHost, notify: Callable[[str], None]) -> None:
        self.host = host
        self._notify = notify
        self._handlers: dict[int, Handler] = {
            _d.MAV_CMD_NAV_RETURN_TO_LAUNCH: self._return_to_launch,
            _d.MAV_CMD_NAV_LAND: self._land,
            _d.MAV_CMD_NAV_TAKEOFF: self._takeoff,
            _d.MAV_CMD_DO_SET_MODE: self._set_mode,
            _d.MAV_CMD_DO_CHANGE_SPEED: self._change_speed,
            _d.MAV_CMD_DO_SET_MISSION_CURRENT: self._set_mission_current,
            _d.MAV_CMD_MISSION_START: self._mission_start,
            _d.MAV_CMD_DO_REPOSITION: self._reposition,
            _d.MAV_CMD_PREFLIGHT_REBOOT_SHUTDOWN: self._reboot,
            _d.MAV_CMD_COMPONENT_ARM_DISARM: self._arm_disarm,
            _d.MAV_CMD_GET_MESSAGE_INTERVAL: self._get_interval,
            _d.MAV_CMD_SET_MESSAGE_INTERVAL: self._set_interval,
            _d.MAV_CMD_REQUEST_MESSAGE: self._request_message,
            _d.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES: self._capabilities,
        }

    def handle(self, link: MavlinkLink, msg: Any) -> None:
        """Answer one COMMAND_LONG / COMMAND_INT (the link has checked it is addressed to us)."""
        command = parse_command(msg)
        outcome = self._outcome(command, link)
        link.mav.command_ack_send(command.command, outcome.result, 0, 0, *command.source)
        if outcome.then is not None:
            outcome.then()

    def _outcome(self, command: Command, link: MavlinkLink) -> Outcome:
        handler = self._handlers.get(command.command)
        if handler is None:
            return Outcome(_d.MAV_RESULT_UNSUPPORTED)
        try:
            return handler(command, link)
        except ProtocolError as exc:
            self._notify(str(exc))  # the ACK names the command; the text says why
            return Outcome(_d.MAV_RESULT_DENIED)

    # --- handlers ------------------------------------------------------------------
    def _set_mode(self, command: Command, link: MavlinkLink) -> Outcome:
        mode = mode_from_do_set_mode(command.param(1), command.param(2), command.param(3))
        self.host.commander.set_mode(mode)
        return Outcome(_d.MAV_RESULT_ACCEPTED)

    def _set_mission_current(self, command: Command, link: MavlinkLink) -> Outcome:
        """DO_SET_MISSION_CURRENT: p1 the item to continue from."""
        seq = command.param(1)
        if not math.isfinite(seq) or seq != int(seq):
            raise ProtocolError(f"mission item {seq!r} is not an integer")
        self.host.commander.set_mission_current(int(seq))
        return Outcome(_d.MAV_RESULT_ACCEPTED, lambda: self._send(link, _d.MAVLINK_MSG_ID_MISSION_CURRENT))

    def _mission_start(self, command: Command, link: MavlinkLink) -> Outcome:
        """MISSION_START: p1 first item (0 or NaN: from the current one); AUTO.MISSION."""
        first = command.param(1)
        if math.isfinite(first) and first > 0:
            self._set_mission_current(command, link)
        self.host.commander.set_mode(Px4Mode.AUTO_MISSION)
        return Outcome(_d.MAV_RESULT_ACCEPTED)

    def _takeoff(self, command: Command, link: MavlinkLink) -> Outcome:
        """NAV_TAKEOFF: p4 yaw (rad NED, NaN keeps), p7 altitude (AMSL for COMMAND_LONG; NaN: MIS_TAKEOFF_ALT)."""
        altitude = command.param(7)
        up = None if math.isnan(altitude) else self._up_of(command, altitude)
        self.host.commander.takeoff(up, self._yaw_or_none(command.param(4)))
        return Outcome(_d.MAV_RESULT_ACCEPTED)

    def _land(self, command: Command, link: MavlinkLink) -> Outcome:
        """NAV_LAND: p4 yaw (rad NED, NaN keeps), p5/p6 lat/lon (NaN: here)."""
        latlon = self._latlon(command)
        east = north = None
        if latlon is not None:
            east, north, _ = self.host.home.enu_from_geodetic(latlon[0], latlon[1], self.host.home.alt_amsl_m)
        self.host.commander.land(east, north, self._yaw_or_none(command.param(4)))
        return Outcome(_d.MAV_RESULT_ACCEPTED)

    def _return_to_launch(self, command: Command, link: MavlinkLink) -> Outcome:
        self.host.commander.return_to_launch()
        return Outcome(_d.MAV_RESULT_ACCEPTED)

    def _change_speed(self, command: Command, link: MavlinkLink) -> Outcome:
        """DO_CHANGE_SPEED: p1 speed type (0 air, 1 ground), p2 speed m/s (-1 no change, -2 the default)."""
        kind, speed = command.param(1), command.param(2)
        if kind not in (0.0, 1.0) and not math.isnan(kind):
            raise ProtocolError(f"speed type {kind!r} not supported (0 airspeed or 1 ground speed)")
        if speed == -1.0:
            return Outcome(_d.MAV_RESULT_ACCEPTED)
        self.host.commander.change_speed(None if speed == -2.0 else speed)
        return Outcome(_d.MAV_RESULT_ACCEPTED)

    @staticmethod
    def _yaw_or_none(yaw_ned: float) -> float | None:
        if math.isnan(yaw_ned):
            return None
        if not math.isfinite(yaw_ned):
            raise ProtocolError("yaw (param4) is not finite")
        return frames.yaw_enu_from_ned(yaw_ned)

    def _up_of(self, command: Command, altitude: float) -> float:
        """Altitude above home (m) of a command's altitude field in its frame."""
        if not math.isfinite(altitude):
            raise ProtocolError("altitude (param7) is not finite")
        return altitude - self.host.home.alt_amsl_m if self._altitude_is_amsl(command) else altitude

    def _arm_disarm(self, command: Command, link: MavlinkLink) -> Outcome:
        request = command.param(1)
        if request not in (0.0, 1.0):
            raise ProtocolError(f"param1 must be 1 (arm) or 0 (disarm), got {request!r}")
        if request == 0.0 and command.param(2) == FORCE_DISARM_MAGIC:
            raise ProtocolError("force disarm refused: in the air, flight termination is not simulated")
        if request == 1.0:
            self.host.commander.arm()
        else:
            self.host.commander.disarm()
        return Outcome(_d.MAV_RESULT_ACCEPTED)

    def _reposition(self, command: Command, link: MavlinkLink) -> Outcome:
        self.host.commander.reposition(self._reposition_target(command))
        return Outcome(_d.MAV_RESULT_ACCEPTED)

    def _reposition_target(self, command: Command) -> Target:
        """DO_REPOSITION's target: p4 yaw (rad, NED; NaN keeps), p5/p6 lat/lon, p7 altitude (frame)."""
        current = self.host.commander.target
        home = self.host.home
        yaw = self._yaw_or_none(command.param(4))
        yaw = current.yaw if yaw is None else yaw
        altitude = command.param(7)
        up = current.up if math.isnan(altitude) else self._up_of(command, altitude)
        latlon = self._latlon(command)
        if latlon is None:
            east, north = current.east, current.north
        else:
            east, north, _ = home.enu_from_geodetic(latlon[0], latlon[1], home.alt_amsl_m)
        return checked_setpoint(east, north, up, yaw)

    @staticmethod
    def _altitude_is_amsl(command: Command) -> bool:
        if command.frame is None:  # COMMAND_LONG: PX4 takes the altitude as AMSL
            return True
        if command.frame in _AMSL_FRAMES:
            return True
        if command.frame in _RELATIVE_FRAMES:
            return False
        raise ProtocolError(f"frame {command.frame} not supported (use GLOBAL or GLOBAL_RELATIVE_ALT)")

    @staticmethod
    def _latlon(command: Command) -> tuple[float, float] | None:
        """(lat, lon) in degrees; None for "keep the current position" (NaN, or COMMAND_INT's INT32_MAX / 0, 0)."""
        x, y = command.param(5), command.param(6)
        if command.frame is not None:
            if (x == INT32_MAX and y == INT32_MAX) or (x == 0 and y == 0):
                return None
            x, y = x * 1e-7, y * 1e-7
        elif math.isnan(x) and math.isnan(y):
            return None
        if not (math.isfinite(x) and math.isfinite(y)):
            raise ProtocolError("latitude/longitude not finite")
        if not (-90.0 <= x <= 90.0 and -180.0 <= y <= 180.0):
            raise ProtocolError(f"latitude/longitude {x:.7f}/{y:.7f} out of range")
        return (x, y)

    def _reboot(self, command: Command, link: MavlinkLink) -> Outcome:
        raise ProtocolError("reboot not supported: restart the firmware-sim process")

    def _set_interval(self, command: Command, link: MavlinkLink) -> Outcome:
        self.host.scheduler_of(link).set_interval(command.param(1), command.param(2), self.host.now_us())
        return Outcome(_d.MAV_RESULT_ACCEPTED)

    def _get_interval(self, command: Command, link: MavlinkLink) -> Outcome:
        msg_id = _message_id(command.param(1))
        interval = self.host.scheduler_of(link).interval_us(msg_id)
        return Outcome(_d.MAV_RESULT_ACCEPTED, lambda: link.mav.message_interval_send(msg_id, interval))

    def _request_message(self, command: Command, link: MavlinkLink) -> Outcome:
        msg_id = _message_id(command.param(1))
        if msg_id not in BUILDERS:
            raise ProtocolError(f"message {msg_id} is not available")
        return Outcome(_d.MAV_RESULT_ACCEPTED, lambda: self._send(link, msg_id))

    def _capabilities(self, command: Command, link: MavlinkLink) -> Outcome:
        msg_id = _d.MAVLINK_MSG_ID_AUTOPILOT_VERSION
        return Outcome(_d.MAV_RESULT_ACCEPTED, lambda: self._send(link, msg_id))

    def _send(self, link: MavlinkLink, msg_id: int) -> None:
        self.host.send_message(link, msg_id)


def _message_id(value: float) -> int:
    if not math.isfinite(value) or value != int(value) or not 0 <= value <= 0xFFFFFF:
        raise ProtocolError(f"param1 {value!r} is not a message id")
    return int(value)
