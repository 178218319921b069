"""The vehicle's MAVLink messages, one decoder each, into the monitor's state; and its log.

Interface
---------
- ``_MavlinkMessages`` -- the base of :class:`~gcs.monitor_state.state.MonitorState` that holds
  one method per message it shows (HEARTBEAT, EXTENDED_SYS_STATE, LOCAL_POSITION_NED,
  GLOBAL_POSITION_INT, ATTITUDE, UAVM_EE_STATE, SYS_STATUS, BATTERY_STATUS, STATUSTEXT, chunked
  texts joined), each ``(self, msg, wall_s)``, and the log (``_add_log``, ``_note``). The
  attributes they set are created by MonitorState.
- ``_HANDLERS`` -- message name -> decoder; ``_name(enum, value)`` -- an entry's name, or the number.
"""

from __future__ import annotations

from collections import deque
from enum import IntEnum
from typing import Any

from gcs.monitor_state.views import BatteryView, EndEffectorView, LogLine, _deg, _norm
from uavm_sitl.contracts.errors import UnknownModeError
from uavm_sitl.contracts.protocol.enums import (
    MavBatteryChargeState,
    MavLandedState,
    MavModeFlag,
    MavSeverity,
    MavState,
)
from uavm_sitl.contracts.protocol.frames import enu_from_ned, yaw_enu_from_ned
from uavm_sitl.contracts.protocol.px4_modes import mode_from_custom_mode

_STATUSTEXT_CHUNK = 50  # bytes of text per STATUSTEXT; a shorter chunk ends a chunked text


class _MavlinkMessages:
    """The decoders of the vehicle's messages and the log; the state they write is :class:`MonitorState`'s."""

    sim_time_s: float | None
    _log: deque[LogLine]
    _chunks: dict[int, tuple[int, list[str]]]
    _last_hb_wall: float | None
    _uav: dict[str, Any]
    _ee: EndEffectorView
    _contact: dict[str, Any]
    _battery: BatteryView
    _battery_from_status: bool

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


_HANDLERS = {
    "HEARTBEAT": _MavlinkMessages._heartbeat,
    "EXTENDED_SYS_STATE": _MavlinkMessages._extended_sys_state,
    "LOCAL_POSITION_NED": _MavlinkMessages._local_position,
    "GLOBAL_POSITION_INT": _MavlinkMessages._global_position,
    "ATTITUDE": _MavlinkMessages._attitude,
    "UAVM_EE_STATE": _MavlinkMessages._ee_state,
    "SYS_STATUS": _MavlinkMessages._sys_status,
    "BATTERY_STATUS": _MavlinkMessages._battery_status,
    "STATUSTEXT": _MavlinkMessages._statustext,
}


def _name(kind: type[IntEnum], value: int) -> str:
    """The entry's name without the enum's prefix (``MavState.ACTIVE`` -> ``"ACTIVE"``), the number if unknown."""
    try:
        return kind(value).name
    except ValueError:
        return str(value)
