"""MAVLink 2 signing on a real ``firmware-sim``: the GCS link requires it, the API link does not."""

from __future__ import annotations

import hashlib
from pathlib import Path
from typing import Any

import pytest
from pymavlink import mavutil

from uavm_sitl.contracts.params import PARAMETERS
from uavm_sitl.contracts.protocol.signing import signing_timestamp

from .conftest import Sim, start_sim, stop_sim

M = mavutil.mavlink
PASSPHRASE = "correct horse battery staple"
KEY = hashlib.sha256(PASSPHRASE.encode()).digest()  # MAVProxy's `signing key <passphrase>`


@pytest.fixture
def signed_sim(tmp_path: Path) -> Any:
    key_file = tmp_path / "key"
    key_file.write_text(PASSPHRASE + "\n")
    log = tmp_path / "log"
    sim = start_sim("--signing-key", str(key_file), "--signing-require", "gcs", "--log", str(log))
    try:
        yield sim, log
    finally:
        stop_sim(sim)


def _mode_command(sim: Sim) -> Any:
    return sim.mav.mav.command_long_encode(sim.sysid, 1, M.MAV_CMD_DO_SET_MODE, 0, 1, 3, 0, 0, 0, 0, 0)


def _acks(sim: Sim, sim_seconds: float = 1.0) -> list[Any]:
    return sim.collect(sim_seconds, lambda m: m.get_type() == "COMMAND_ACK" and m.command == M.MAV_CMD_DO_SET_MODE)


def _signed_frame(sim: Sim, key: bytes, timestamp: int, link_id: int = 0) -> bytes:
    sender = mavutil.mavlink.MAVLink(None, srcSystem=245, srcComponent=190)
    sender.signing.secret_key, sender.signing.sign_outgoing = key, True
    sender.signing.timestamp, sender.signing.link_id = timestamp, link_id
    return bytes(_mode_command(sim).pack(sender))


def _send(sim: Sim, frame: bytes) -> None:
    sim.mav.write(frame)


def test_signed_commands_are_accepted_and_everything_else_is_dropped(signed_sim: Any) -> None:
    sim, _ = signed_sim
    assert "signing required on gcs" in sim.ready_line
    sim.mav.mav.send(_mode_command(sim))  # unsigned
    _send(sim, _signed_frame(sim, hashlib.sha256(b"wrong").digest(), signing_timestamp()))  # wrongly signed
    assert _acks(sim) == []
    now = signing_timestamp()
    good = _signed_frame(sim, KEY, now)
    _send(sim, good)
    assert [a.result for a in _acks(sim)] == [M.MAV_RESULT_ACCEPTED]
    _send(sim, good)  # replayed
    assert _acks(sim) == []
    _send(sim, _signed_frame(sim, KEY, now - 7_000_000, link_id=7))  # a new stream 70 s behind: stale
    assert _acks(sim) == []


def test_a_bad_signature_never_advances_the_stored_timestamp(signed_sim: Any) -> None:
    sim, _ = signed_sim
    now = signing_timestamp()
    forged = bytearray(_signed_frame(sim, KEY, now + 10**9))  # far in the future...
    forged[-1] ^= 0xFF  # ...with a corrupted signature
    _send(sim, bytes(forged))
    _send(sim, _signed_frame(sim, KEY, now))  # a genuine frame at the present is still fresh
    assert [a.result for a in _acks(sim)] == [M.MAV_RESULT_ACCEPTED]


def test_the_api_link_accepts_unsigned_and_the_vehicle_signs_what_it_sends(signed_sim: Any) -> None:
    sim, _ = signed_sim
    api = mavutil.mavlink_connection(f"udpout:127.0.0.1:{sim.vehicle.layout.api_local}", source_system=246)
    try:
        api.mav.command_long_send(sim.sysid, 1, M.MAV_CMD_DO_SET_MODE, 0, 1, 3, 0, 0, 0, 0, 0)
        ack = api.recv_match(type="COMMAND_ACK", blocking=True, timeout=10)
        assert ack is not None and ack.result == M.MAV_RESULT_ACCEPTED
    finally:
        api.close()
    beat = sim.wait_for("HEARTBEAT", cond=lambda m: m.get_srcSystem() == sim.sysid)
    assert beat.get_msgbuf()[2] & 0x01  # telemetry goes out signed (incompat flag MAVLINK_IFLAG_SIGNED)


def test_the_key_appears_in_no_log_and_no_parameter(signed_sim: Any) -> None:
    sim, log = signed_sim
    sim.mav.setup_signing(KEY, sign_outgoing=True)  # the GCS link answers only signed requests
    sim.mav.mav.param_request_list_send(sim.sysid, 1)
    names = {m.param_id for m in sim.collect(2.0, lambda m: m.get_type() == "PARAM_VALUE")}
    assert names == set(PARAMETERS) and not any("KEY" in n or "SIGNING" in n for n in names)
    sim.proc.send_signal(2)
    sim.proc.wait(timeout=30)
    text = sim.stderr() + "".join(p.read_text(errors="replace") for p in log.iterdir() if p.suffix != ".bin")
    blobs = text + "".join(p.read_bytes().hex() for p in log.iterdir())
    for secret in (PASSPHRASE, KEY.hex()):
        assert secret not in blobs
