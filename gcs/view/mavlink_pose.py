"""The live view's MAVLink input: the vehicle's pose, joint angles and contact from its telemetry. Pure.

Used for the 3D scene when the vehicle has no Zenoh (``--zenoh-mode off``, a firewall): the pose
then comes at the telemetry's rates (LOCAL_POSITION_NED 30 Hz, ATTITUDE_QUATERNION 50 Hz,
UAVM_ARM_JOINT_STATE 10 Hz, UAVM_EE_STATE 50 Hz of simulation time) instead of every step.
The UAV position set-point (POSITION_TARGET_LOCAL_NED) is used with Zenoh too.

Frames: MAVLink's NED/FRD converted to the simulator's {g} ENU and {f} FLU
(:mod:`uavm_sitl.contracts.protocol.frames`): r_f = ENU of LOCAL_POSITION_NED (home is the
origin of both), gR_f = T_NED_ENU R_ned_frd T_FLU_FRD, forces ENU.

Interface
---------
- :class:`MavlinkPose` -- ``feed(msg) -> bool`` (True: a message of the vehicle, the first non-GCS
  system that sent a HEARTBEAT), then ``t`` (s, the newest ``time_boot_ms``), ``r_f``,
  ``quat_wxyz``, ``q_m``, ``contact_force_g``, ``uav_setpoint_g`` (None until received),
  ``sysid``, ``boot`` (counts restarts: ``time_boot_ms`` went back), :meth:`complete`, and
  :meth:`take_rows` (the series rows since the last take, for the MAVLink-only view).
"""

from __future__ import annotations

from typing import Any

from uavm_sitl.contracts.protocol.enums import MavType
from uavm_sitl.contracts.protocol.frames import (
    enu_flu_from_ned_frd,
    enu_from_ned,
    matrix_from_quaternion,
    quaternion_from_matrix,
)

#: A step back of time_boot_ms larger than this (ms) is a restart of the vehicle process.
RESTART_MS = 1000
_GROUND_TYPES = {int(MavType.GCS), int(MavType.GENERIC)}  # ground stations, and passive clients' keepalives


class MavlinkPose:
    """The latest pose of one vehicle from its MAVLink telemetry."""

    def __init__(self) -> None:
        self.sysid: int | None = None
        self.boot = 0
        self.t: float | None = None  # s, simulation time of the newest message with a time_boot_ms
        self.r_f: tuple[float, float, float] | None = None  # m, {g} ENU
        self.quat_wxyz: tuple[float, float, float, float] | None = None  # gR_f
        self.q_m: tuple[float, ...] | None = None  # rad
        self.contact_force_g: tuple[float, float, float] | None = None  # N, {g} ENU
        self.uav_setpoint_g: tuple[float, float, float] | None = None  # m, {g} ENU
        self._last_ms: int | None = None
        self._rows: list[tuple[float, dict[str, float]]] = []

    def complete(self) -> bool:
        """Whether a whole pose (position, attitude, joints) has arrived."""
        return self.r_f is not None and self.quat_wxyz is not None and self.q_m is not None

    def feed(self, msg: Any) -> bool:
        """Take one pymavlink message; False if it is not the vehicle's (or none of the ones used)."""
        kind = msg.get_type()
        if self.sysid is None:
            if kind != "HEARTBEAT" or int(msg.type) in _GROUND_TYPES:
                return False
            self.sysid = int(msg.get_srcSystem())
        if msg.get_srcSystem() != self.sysid:
            return False
        ms = getattr(msg, "time_boot_ms", None)
        if ms is not None:
            if self._last_ms is not None and ms + RESTART_MS < self._last_ms:
                self.boot += 1
                self.r_f = self.quat_wxyz = self.q_m = self.contact_force_g = self.uav_setpoint_g = None
            self._last_ms = int(ms)
            self.t = ms / 1000.0
        handler = _HANDLERS.get(kind)
        if handler is not None:
            handler(self, msg)
        return True

    def take_rows(self) -> list[tuple[float, dict[str, float]]]:
        """The series rows (t, {name: value}) since the last take (:mod:`gcs.view.series` names)."""
        rows, self._rows = self._rows, []
        return rows

    def _local_position(self, msg: Any) -> None:
        self.r_f = enu_from_ned((msg.x, msg.y, msg.z))
        if self.uav_setpoint_g is not None and self.t is not None:
            e = [a - b for a, b in zip(self.r_f, self.uav_setpoint_g, strict=True)]
            norm = (e[0] ** 2 + e[1] ** 2 + e[2] ** 2) ** 0.5
            self._rows.append((self.t, {"uav_error/x": e[0], "uav_error/y": e[1], "uav_error/z": e[2], "uav_error/norm": norm}))

    def _attitude_quaternion(self, msg: Any) -> None:
        r_enu_flu = enu_flu_from_ned_frd(matrix_from_quaternion((msg.q1, msg.q2, msg.q3, msg.q4)))
        self.quat_wxyz = quaternion_from_matrix(r_enu_flu)

    def _joints(self, msg: Any) -> None:
        self.q_m = tuple(float(a) for a in msg.position)

    def _ee_state(self, msg: Any) -> None:
        fx, fy, fz = enu_from_ned((msg.force_x, msg.force_y, msg.force_z))
        self.contact_force_g = (fx, fy, fz)
        if self.t is not None:
            norm = (fx * fx + fy * fy + fz * fz) ** 0.5
            self._rows.append((self.t, {"contact/fx": fx, "contact/fy": fy, "contact/fz": fz, "contact/norm": norm}))

    def _position_target(self, msg: Any) -> None:
        self.uav_setpoint_g = enu_from_ned((msg.x, msg.y, msg.z))


_HANDLERS = {
    "LOCAL_POSITION_NED": MavlinkPose._local_position,
    "ATTITUDE_QUATERNION": MavlinkPose._attitude_quaternion,
    "UAVM_ARM_JOINT_STATE": MavlinkPose._joints,
    "UAVM_EE_STATE": MavlinkPose._ee_state,
    "POSITION_TARGET_LOCAL_NED": MavlinkPose._position_target,
}
