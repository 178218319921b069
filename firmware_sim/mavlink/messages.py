"""Telemetry messages built from the vehicle state, converted to NED/FRD here and only here.

Each builder takes a :class:`TelemetrySource` and a pymavlink encoder and returns
one message object; :data:`BUILDERS` maps message ids to builders (what the
telemetry scheduler can stream and REQUEST_MESSAGE can ask for). Time fields
carry simulation time (:class:`~firmware_sim.mavlink.clock.SimClock`).

Frames: ``Sensed.r_f`` is ENU (m), ``v_f`` and ``w_f`` are FLU body vectors
(m/s, rad/s), ``R_f`` maps FLU to ENU; :mod:`uavm_sitl.protocol.frames` does
every conversion.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from firmware_sim.kinematics import Sensed
from firmware_sim.mavlink.autopilot import Autopilot
from firmware_sim.mavlink.clock import SimClock
from firmware_sim.mavlink.home import Home
from firmware_sim.rotations import mat3_vec
from uavm_sitl.protocol import frames
from uavm_sitl.protocol.dialect import load_dialect
from uavm_sitl.protocol.px4_modes import MAV_AUTOPILOT_PX4, MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, MAV_MODE_FLAG_SAFETY_ARMED

_d = load_dialect()

#: The sensors and controllers SYS_STATUS reports present, enabled and healthy (PX4's set, so
#: MAVSDK's health checks pass: gyro, accel, mag, GPS, pre-arm check; the rest as PX4 flags them).
SENSORS = (
    _d.MAV_SYS_STATUS_SENSOR_3D_GYRO
    | _d.MAV_SYS_STATUS_SENSOR_3D_ACCEL
    | _d.MAV_SYS_STATUS_SENSOR_3D_MAG
    | _d.MAV_SYS_STATUS_SENSOR_ABSOLUTE_PRESSURE
    | _d.MAV_SYS_STATUS_SENSOR_GPS
    | _d.MAV_SYS_STATUS_SENSOR_ANGULAR_RATE_CONTROL
    | _d.MAV_SYS_STATUS_SENSOR_ATTITUDE_STABILIZATION
    | _d.MAV_SYS_STATUS_SENSOR_YAW_POSITION
    | _d.MAV_SYS_STATUS_SENSOR_Z_ALTITUDE_CONTROL
    | _d.MAV_SYS_STATUS_SENSOR_XY_POSITION_CONTROL
    | _d.MAV_SYS_STATUS_SENSOR_MOTOR_OUTPUTS
    | _d.MAV_SYS_STATUS_AHRS
    | _d.MAV_SYS_STATUS_PREARM_CHECK
)
#: AUTOPILOT_VERSION.capabilities: MAVLink 2, COMMAND_INT, PX4-style byte-wise parameter values.
CAPABILITIES = (
    _d.MAV_PROTOCOL_CAPABILITY_MAVLINK2
    | _d.MAV_PROTOCOL_CAPABILITY_COMMAND_INT
    | _d.MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_BYTEWISE
)
FLIGHT_SW_VERSION = (0 << 24) | (1 << 16) | (0 << 8) | 0xFF  # 0.1.0, release (PX4's encoding)


@dataclass
class TelemetrySource:
    """What every builder reads: the latest sensed state and its simulation time, the autopilot, home."""

    sensed: Sensed
    time_s: float  # s, simulation time of ``sensed``
    clock: SimClock
    autopilot: Autopilot
    home: Home
    system_id: int

    @property
    def time_boot_ms(self) -> int:
        """``time_s`` in ms (uint32)."""
        return round(self.time_s * 1e3) & 0xFFFFFFFF

    def position_ned(self) -> frames.Vec3:
        """UAV position (m) in the local NED frame at home."""
        return frames.ned_from_enu(self.sensed.r_f.tolist())

    def velocity_ned(self) -> frames.Vec3:
        """UAV velocity (m/s) in NED: the FLU body velocity rotated to ENU, then converted."""
        return frames.ned_from_enu(mat3_vec(self.sensed.R_f.tolist(), self.sensed.v_f.tolist()))


Builder = Callable[[TelemetrySource, Any], Any]


def heartbeat(src: TelemetrySource, mav: Any) -> Any:
    """HEARTBEAT: helicopter, PX4, custom mode in PX4's encoding, armed bit when armed."""
    base_mode = MAV_MODE_FLAG_CUSTOM_MODE_ENABLED | (MAV_MODE_FLAG_SAFETY_ARMED if src.autopilot.armed else 0)
    return mav.heartbeat_encode(
        _d.MAV_TYPE_HELICOPTER, MAV_AUTOPILOT_PX4, base_mode, int(src.autopilot.mode), _d.MAV_STATE_ACTIVE
    )


def attitude(src: TelemetrySource, mav: Any) -> Any:
    """ATTITUDE: roll, pitch, yaw (rad, NED/FRD) and body rates (rad/s, FRD)."""
    a = frames.attitude_fields(src.sensed.R_f, src.sensed.w_f.tolist())
    return mav.attitude_encode(src.time_boot_ms, a.roll, a.pitch, a.yaw, a.rollspeed, a.pitchspeed, a.yawspeed)


def attitude_quaternion(src: TelemetrySource, mav: Any) -> Any:
    """ATTITUDE_QUATERNION: (w, x, y, z) of R_ned_frd and body rates (rad/s, FRD)."""
    a = frames.attitude_quaternion_fields(src.sensed.R_f, src.sensed.w_f.tolist())
    return mav.attitude_quaternion_encode(
        src.time_boot_ms, a.q1, a.q2, a.q3, a.q4, a.rollspeed, a.pitchspeed, a.yawspeed
    )


def local_position_ned(src: TelemetrySource, mav: Any) -> Any:
    """LOCAL_POSITION_NED: position (m) and velocity (m/s), NED at home."""
    x, y, z = src.position_ned()
    vx, vy, vz = src.velocity_ned()
    return mav.local_position_ned_encode(src.time_boot_ms, x, y, z, vx, vy, vz)


def global_position_int(src: TelemetrySource, mav: Any) -> Any:
    """GLOBAL_POSITION_INT: lat/lon (degE7), alt AMSL and above home (mm), NED velocity (cm/s), heading (cdeg)."""
    east, north, up = src.sensed.r_f.tolist()
    g = src.home.geodetic_from_enu(east, north, up)
    vx, vy, vz = src.velocity_ned()
    yaw_ned = frames.yaw_ned_from_enu(float(src.sensed.phi_f[2]))
    hdg = round(math.degrees(yaw_ned) * 100.0) % 36000
    return mav.global_position_int_encode(
        src.time_boot_ms,
        round(g.lat_deg * 1e7),
        round(g.lon_deg * 1e7),
        round(g.alt_amsl_m * 1e3),
        round(up * 1e3),
        _int16(vx * 100.0),
        _int16(vy * 100.0),
        _int16(vz * 100.0),
        hdg,
    )


def sys_status(src: TelemetrySource, mav: Any) -> Any:
    """SYS_STATUS: every simulated sensor present, enabled, healthy; battery unknown."""
    return mav.sys_status_encode(SENSORS, SENSORS, SENSORS, 0, 0xFFFF, -1, -1, 0, 0, 0, 0, 0, 0)


def extended_sys_state(src: TelemetrySource, mav: Any) -> Any:
    """EXTENDED_SYS_STATE: not a VTOL; in the air or on the ground."""
    landed = _d.MAV_LANDED_STATE_IN_AIR if src.autopilot.in_air else _d.MAV_LANDED_STATE_ON_GROUND
    return mav.extended_sys_state_encode(_d.MAV_VTOL_STATE_UNDEFINED, landed)


def home_position(src: TelemetrySource, mav: Any) -> Any:
    """HOME_POSITION: the geodetic home (degE7, mm AMSL), the origin of the local frame."""
    h = src.home
    return mav.home_position_encode(
        round(h.lat_deg * 1e7), round(h.lon_deg * 1e7), round(h.alt_amsl_m * 1e3),
        0.0, 0.0, 0.0, (1.0, 0.0, 0.0, 0.0), 0.0, 0.0, 0.0, src.clock.time_us,
    )  # fmt: skip


def system_time(src: TelemetrySource, mav: Any) -> Any:
    """SYSTEM_TIME: Unix time and boot time, both on the simulation clock."""
    return mav.system_time_encode(src.clock.unix_us, src.clock.time_boot_ms)


def autopilot_version(src: TelemetrySource, mav: Any) -> Any:
    """AUTOPILOT_VERSION: capabilities and version 0.1.0; uid from the system id."""
    zeros8 = (0,) * 8
    return mav.autopilot_version_encode(
        CAPABILITIES, FLIGHT_SW_VERSION, 0, 0, 0, zeros8, zeros8, zeros8, 0, 0, src.system_id
    )


def _int16(value: float) -> int:
    return max(-32768, min(32767, round(value)))


BUILDERS: dict[int, Builder] = {
    _d.MAVLINK_MSG_ID_HEARTBEAT: heartbeat,
    _d.MAVLINK_MSG_ID_ATTITUDE: attitude,
    _d.MAVLINK_MSG_ID_ATTITUDE_QUATERNION: attitude_quaternion,
    _d.MAVLINK_MSG_ID_LOCAL_POSITION_NED: local_position_ned,
    _d.MAVLINK_MSG_ID_GLOBAL_POSITION_INT: global_position_int,
    _d.MAVLINK_MSG_ID_SYS_STATUS: sys_status,
    _d.MAVLINK_MSG_ID_EXTENDED_SYS_STATE: extended_sys_state,
    _d.MAVLINK_MSG_ID_HOME_POSITION: home_position,
    _d.MAVLINK_MSG_ID_SYSTEM_TIME: system_time,
    _d.MAVLINK_MSG_ID_AUTOPILOT_VERSION: autopilot_version,
}

#: Default stream intervals (us of simulation time); messages absent here are sent on request only.
DEFAULT_INTERVALS_US: dict[int, int] = {
    _d.MAVLINK_MSG_ID_HEARTBEAT: 1_000_000,
    _d.MAVLINK_MSG_ID_ATTITUDE: 20_000,
    _d.MAVLINK_MSG_ID_ATTITUDE_QUATERNION: 20_000,
    _d.MAVLINK_MSG_ID_LOCAL_POSITION_NED: 33_333,
    _d.MAVLINK_MSG_ID_GLOBAL_POSITION_INT: 100_000,
    _d.MAVLINK_MSG_ID_SYS_STATUS: 1_000_000,
    _d.MAVLINK_MSG_ID_EXTENDED_SYS_STATE: 200_000,
    _d.MAVLINK_MSG_ID_HOME_POSITION: 2_000_000,
    _d.MAVLINK_MSG_ID_SYSTEM_TIME: 1_000_000,
}


def statustext_messages(mav: Any, severity: int, text: str, chunk_id: int) -> list[Any]:
    """STATUSTEXT messages carrying ``text`` (ASCII), split in 50-byte chunks when longer (MAVLink 2 ``id``)."""
    data = text.encode("ascii", errors="replace")
    if len(data) <= 50:
        return [mav.statustext_encode(severity, data)]
    chunks = [data[i : i + 50] for i in range(0, len(data), 50)]
    return [mav.statustext_encode(severity, c, chunk_id, seq) for seq, c in enumerate(chunks)]
