"""``firmware-sim`` as a real process on loopback UDP, driven by pymavlink.

Rates and convergence are measured in simulation time (the vehicle's
``time_boot_ms``); the vehicle runs at ``--speed 10``.
"""

from __future__ import annotations

import math
import signal
import socket
import struct

import pytest
from pymavlink import mavutil

from uavm_sitl.contracts.geodesy import Home
from uavm_sitl.contracts.params import PARAMETERS
from uavm_sitl.contracts.protocol.param_codec import decode_param, encode_param
from uavm_sitl.contracts.protocol.param_wire import received_raw_value, with_raw_value
from uavm_sitl.contracts.protocol.px4_modes import Px4Mode

from .conftest import Sim, start_sim, stop_sim

M = mavutil.mavlink
PARAMETERS_INDEX = {name: i for i, name in enumerate(PARAMETERS)}
QUIET_NAN_FLOAT32 = bytes.fromhex("0000c07f")


def _from_vehicle(sim: Sim, kind: str):
    return lambda m: m.get_type() == kind and m.get_srcSystem() == sim.sysid


def test_readiness_line_names_both_links(sim: Sim) -> None:
    line = sim.ready_line
    assert f"sysid {sim.sysid}" in line
    assert f"gcs listen udp:0.0.0.0:{18570 + sim.instance} send udp:127.0.0.1:{sim.gcs_port}" in line
    assert f"api listen udp:0.0.0.0:{14580 + sim.instance} send udp:127.0.0.1:{sim.vehicle.api_port}" in line


def test_heartbeat_fields_and_rate(sim: Sim) -> None:
    beats = sim.collect(10.0, _from_vehicle(sim, "HEARTBEAT"))
    assert 9 <= len(beats) <= 11  # 1 Hz over 10 s of simulation time
    hb = beats[-1]
    assert hb.get_srcComponent() == 1
    assert hb.type == M.MAV_TYPE_HELICOPTER and hb.autopilot == M.MAV_AUTOPILOT_PX4
    assert hb.base_mode & M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED and hb.base_mode & M.MAV_MODE_FLAG_SAFETY_ARMED
    assert hb.custom_mode == int(Px4Mode.AUTO_LOITER) == 50593792
    assert hb.system_status == M.MAV_STATE_ACTIVE


def test_telemetry_sane_in_hover(sim: Sim) -> None:
    msgs = sim.collect(2.0)
    by_type = {m.get_type(): m for m in msgs}
    for kind in ("ATTITUDE", "ATTITUDE_QUATERNION", "LOCAL_POSITION_NED", "GLOBAL_POSITION_INT", "SYS_STATUS",
                 "EXTENDED_SYS_STATE", "HOME_POSITION", "SYSTEM_TIME"):  # fmt: skip
        assert kind in by_type, kind
    lp = by_type["LOCAL_POSITION_NED"]
    hover_ned = (0.0, 0.0, -PARAMETERS["SIM_HOVER_ALT"].default)  # airborne above home, which is on the ground
    assert math.dist((lp.x, lp.y, lp.z), hover_ned) < 0.05 and max(abs(lp.vx), abs(lp.vy), abs(lp.vz)) < 0.05
    att = by_type["ATTITUDE"]
    assert abs(att.roll) < 0.05 and abs(att.pitch) < 0.05 and abs(att.yaw - math.pi / 2) < 0.05  # ENU yaw 0 = east
    q = by_type["ATTITUDE_QUATERNION"]
    assert abs(q.q1**2 + q.q2**2 + q.q3**2 + q.q4**2 - 1.0) < 1e-5
    home, gp = Home(), by_type["GLOBAL_POSITION_INT"]
    assert abs(gp.lat - round(home.lat_deg * 1e7)) < 10 and abs(gp.lon - round(home.lon_deg * 1e7)) < 10
    hover_mm = PARAMETERS["SIM_HOVER_ALT"].default * 1000
    assert abs(gp.relative_alt - hover_mm) < 50 and abs(gp.alt - home.alt_amsl_m * 1000 - hover_mm) < 50
    health = 1 | 2 | 4 | 32 | (1 << 28)
    ss = by_type["SYS_STATUS"]
    assert ss.onboard_control_sensors_health & health == health == ss.onboard_control_sensors_present & health
    assert by_type["EXTENDED_SYS_STATE"].landed_state == M.MAV_LANDED_STATE_IN_AIR
    st = by_type["SYSTEM_TIME"]
    assert abs(st.time_boot_ms - sim.sim_ms) < 1500 and st.time_unix_usec > 1.6e15


def test_set_message_interval_changes_rate(sim: Sim) -> None:
    ack = sim.command_long(M.MAV_CMD_SET_MESSAGE_INTERVAL, M.MAVLINK_MSG_ID_ATTITUDE, 200_000)  # 5 Hz
    assert ack.result == M.MAV_RESULT_ACCEPTED
    sim.collect(0.5)
    slow = sim.collect(4.0, _from_vehicle(sim, "ATTITUDE"))
    assert 18 <= len(slow) <= 22
    assert sim.command_long(M.MAV_CMD_SET_MESSAGE_INTERVAL, M.MAVLINK_MSG_ID_ATTITUDE, -1).result == 0
    sim.collect(0.5)
    assert sim.collect(2.0, _from_vehicle(sim, "ATTITUDE")) == []
    assert sim.command_long(M.MAV_CMD_SET_MESSAGE_INTERVAL, M.MAVLINK_MSG_ID_ATTITUDE, float("nan")).result == (
        M.MAV_RESULT_DENIED
    )


def test_request_message_is_one_shot(sim: Sim) -> None:
    ack = sim.command_long(M.MAV_CMD_REQUEST_MESSAGE, M.MAVLINK_MSG_ID_AUTOPILOT_VERSION)
    assert ack.result == M.MAV_RESULT_ACCEPTED
    versions = sim.collect(3.0, _from_vehicle(sim, "AUTOPILOT_VERSION"))
    assert len(versions) == 1
    assert versions[0].capabilities & M.MAV_PROTOCOL_CAPABILITY_MAVLINK2


def test_unknown_and_nan_commands_are_answered(sim: Sim) -> None:
    assert sim.command_long(31999).result == M.MAV_RESULT_UNSUPPORTED
    assert sim.command_long(M.MAV_CMD_COMPONENT_ARM_DISARM, float("nan"), float("nan")).result == M.MAV_RESULT_DENIED
    disarm = sim.command_long(M.MAV_CMD_COMPONENT_ARM_DISARM, 0.0, float("nan"))
    assert disarm.result == M.MAV_RESULT_DENIED
    assert any("in the air" in text for text in sim.texts())
    assert sim.command_long(M.MAV_CMD_PREFLIGHT_REBOOT_SHUTDOWN, 1.0).result == M.MAV_RESULT_DENIED
    hold = sim.command_long(M.MAV_CMD_DO_SET_MODE, 1.0, 4.0, 3.0)
    assert hold.result == M.MAV_RESULT_ACCEPTED
    assert sim.command_long(M.MAV_CMD_DO_SET_MODE, 1.0, 77.0, float("nan")).result == M.MAV_RESULT_DENIED
    sim.mav.mav.timesync_send(0, 12345)
    assert sim.wait_for("TIMESYNC", cond=lambda m: m.ts1 == 12345).tc1 > 0


def test_param_list_count_and_set_with_echo(sim: Sim) -> None:
    sim.mav.mav.param_request_list_send(sim.sysid, 1)
    values = sim.collect(1.0, _from_vehicle(sim, "PARAM_VALUE"))
    assert len(values) == len(PARAMETERS)
    assert {v.param_count for v in values} == {len(PARAMETERS)}
    assert sorted(v.param_index for v in values) == list(range(len(PARAMETERS)))
    assert {v.param_id for v in values} == set(PARAMETERS)

    def set_and_echo(name: str, raw: bytes, mav_type: int) -> object:
        msg = sim.mav.mav.param_set_encode(sim.sysid, 1, name.encode(), 0.0, mav_type)
        sim.mav.mav.send(with_raw_value(msg, raw))
        echo = sim.wait_for("PARAM_VALUE", cond=lambda m: m.param_id == name)
        return decode_param(PARAMETERS[name], received_raw_value(echo), echo.param_type)

    spec = PARAMETERS["UAV_DZ"]
    assert set_and_echo("UAV_DZ", encode_param(spec, 250.0).raw, 9) == 250.0
    assert set_and_echo("UAV_DZ", QUIET_NAN_FLOAT32, 9) == 250.0  # refused, unchanged
    assert any("UAV_DZ" in text and "not finite" in text for text in sim.texts())
    assert set_and_echo("UAV_DZ", struct.pack("<f", 2e4), 9) == 250.0  # out of range [0, 1e4]
    assert set_and_echo("UAV_DZ", struct.pack("<i", 3), 6) == 250.0  # wrong type
    assert set_and_echo("SIM_DT", struct.pack("<f", 0.002), 9) == 0.001  # start-only
    assert any("SIM_DT is fixed at start" in text for text in sim.texts())
    sim.mav.mav.param_request_read_send(sim.sysid, 1, b"", PARAMETERS_INDEX["UAV_DZ"])
    read = sim.wait_for("PARAM_VALUE", cond=lambda m: m.param_id == "UAV_DZ")
    assert read.param_value == 250.0 and read.param_index == PARAMETERS_INDEX["UAV_DZ"]


def test_do_reposition_moves_the_vehicle(sim: Sim) -> None:
    home = Home()
    g = home.geodetic_from_enu(1.0, 2.0, 0.0)  # 1 m east, 2 m north
    lat, lon = round(g.lat_deg * 1e7), round(g.lon_deg * 1e7)
    frame = M.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT
    sim.mav.mav.command_int_send(sim.sysid, 1, frame, 192, 0, 0, -1, 0, 0, float("nan"), lat, lon, 1.0)
    assert sim.wait_for("COMMAND_ACK", cond=lambda m: m.command == 192).result == M.MAV_RESULT_ACCEPTED
    positions = sim.collect(20.0, _from_vehicle(sim, "LOCAL_POSITION_NED"))
    target = (2.0, 1.0, -1.0)  # NED: north, east, down
    distances = [math.dist((p.x, p.y, p.z), target) for p in positions]
    assert distances[0] > 2.0 and distances[-1] < 0.1  # the paper's integral action overshoots, then settles
    sim.mav.mav.command_int_send(sim.sysid, 1, frame, 192, 0, 0, -1, 0, 0, 0, lat, lon, float("inf"))
    assert sim.wait_for("COMMAND_ACK", cond=lambda m: m.command == 192).result == M.MAV_RESULT_DENIED
    # NaN altitude keeps the current one (PX4), so the vehicle stays put
    sim.mav.mav.command_int_send(sim.sysid, 1, frame, 192, 0, 0, -1, 0, 0, 0, lat, lon, float("nan"))
    assert sim.wait_for("COMMAND_ACK", cond=lambda m: m.command == 192).result == M.MAV_RESULT_ACCEPTED
    sim.mav.mav.command_int_send(sim.sysid, 1, frame, 192, 0, 0, -1, 0, 0, 0, 95 * 10**7, lon, 1.0)
    assert sim.wait_for("COMMAND_ACK", cond=lambda m: m.command == 192).result == M.MAV_RESULT_DENIED
    hold = sim.collect(2.0, _from_vehicle(sim, "LOCAL_POSITION_NED"))[-1]
    assert math.dist((hold.x, hold.y, hold.z), (2.0, 1.0, -1.0)) < 0.1


def test_garbage_and_foreign_input_do_not_hurt(sim: Sim) -> None:
    good = sim.mav.mav.command_long_encode(sim.sysid, 1, 31999, 0, 0, 0, 0, 0, 0, 0, 0).pack(sim.mav.mav)
    bad_crc = good[:-2] + bytes(((good[-2] + 1) % 256, good[-1]))
    foreign = sim.mav.mav.command_long_encode(sim.sysid + 1, 1, 31998, 0, 0, 0, 0, 0, 0, 0, 0).pack(sim.mav.mav)
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        for payload in (b"\xfd" * 300, bytes(range(256)) * 4, good[:7], bad_crc, foreign, b"", b"\xfe\x09"):
            s.sendto(payload, sim.vehicle_address)
        for _ in range(2000):  # a flood: the kernel drops what the capped input does not read
            s.sendto(bytes(range(200)), sim.vehicle_address)
    ack = sim.command_long(31997, attempts=4)  # still answering (retried: the flood may drop a datagram)
    assert ack.result == M.MAV_RESULT_UNSUPPORTED
    sim.mav.mav.command_long_send(sim.sysid + 1, 1, 31998, 0, 0, 0, 0, 0, 0, 0, 0)  # another system's
    with pytest.raises(AssertionError):
        sim.wait_for("COMMAND_ACK", 1.0, lambda m: m.command == 31998)
    later = sim.collect(3.0, _from_vehicle(sim, "LOCAL_POSITION_NED"))
    hover_ned = (0.0, 0.0, -PARAMETERS["SIM_HOVER_ALT"].default)
    assert later and math.dist((later[-1].x, later[-1].y, later[-1].z), hover_ned) < 0.05
    assert sim.proc.poll() is None


def test_ftp_is_nakked(sim: Sim) -> None:
    payload = [7, 0, 0, 4, 0, 0, 0, 0, 0, 0, 0, 0] + [0] * 239  # seq 7, OpenFileRO
    sim.mav.mav.file_transfer_protocol_send(0, sim.sysid, 1, payload)
    reply = sim.wait_for("FILE_TRANSFER_PROTOCOL")
    assert reply.payload[3] == 129 and reply.payload[5] == 4 and reply.payload[0] == 8


def test_sigterm_exits_zero() -> None:
    sim = start_sim(speed="max")
    try:
        sim.collect(1.0)
        sim.proc.send_signal(signal.SIGTERM)
        assert sim.proc.wait(timeout=10) == 0
        err = sim.stderr()
    finally:
        stop_sim(sim)
    assert "Traceback" not in err and "real-time factor" in err
