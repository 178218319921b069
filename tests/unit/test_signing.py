"""MAVLink 2 signature checks of the vehicle's links (uavm_sitl.contracts.protocol.signing), on frames pymavlink signs."""

from __future__ import annotations

import hashlib
from pathlib import Path

import pytest

from uavm_sitl.contracts.errors import UavmError
from uavm_sitl.contracts.protocol.dialect import load_dialect
from uavm_sitl.contracts.protocol.signing import SignatureCheck, load_key, parse_policy, signing_timestamp

KEY = hashlib.sha256(b"secret").digest()


def _frame(key: bytes | None, timestamp: int, link_id: int = 0, system: int = 245) -> bytes:
    mav = load_dialect().MAVLink(None, srcSystem=system, srcComponent=190)
    if key is not None:
        mav.signing.secret_key, mav.signing.sign_outgoing = key, True
        mav.signing.timestamp, mav.signing.link_id = timestamp, link_id
    return bytes(mav.heartbeat_encode(6, 8, 0, 0, 0).pack(mav))


def test_fresh_genuine_frames_pass_once_in_order() -> None:
    now = 10**9
    check = SignatureCheck(KEY, newest=now)
    assert check.accept(_frame(KEY, now + 2))
    assert not check.accept(_frame(KEY, now + 2))  # replay
    assert not check.accept(_frame(KEY, now + 1))  # older
    assert check.accept(_frame(KEY, now + 3))
    assert check.accept(_frame(KEY, now - 5_000_000, system=3))  # a new stream 50 s behind: within the minute
    assert not check.accept(_frame(KEY, now - 7_000_000, system=4))  # 70 s behind: stale
    assert check.rejected == 3


def test_unsigned_wrong_key_and_tampered_frames_fail_and_change_nothing() -> None:
    check = SignatureCheck(KEY, newest=1000)
    tampered = bytearray(_frame(KEY, 10**12))
    tampered[12] ^= 0x01  # a payload byte: the signature no longer matches
    for frame in (_frame(None, 0), _frame(hashlib.sha256(b"other").digest(), 2000), bytes(tampered), b"\xfd\x01"):
        assert not check.accept(frame)
    assert check.streams == {} and check.newest == 1000
    assert check.accept(_frame(KEY, 2000))  # the forged future timestamp did not poison the stream


def test_key_files(tmp_path: Path) -> None:
    hex_file, phrase_file, empty = tmp_path / "hex", tmp_path / "phrase", tmp_path / "empty"
    hex_file.write_text(KEY.hex().upper() + "\n")
    phrase_file.write_text("secret\n")
    empty.write_text("  \n")
    assert load_key(hex_file) == KEY == load_key(phrase_file)
    with pytest.raises(UavmError, match="empty"):
        load_key(empty)
    with pytest.raises(UavmError, match="cannot read"):
        load_key(tmp_path / "missing")


def test_policy() -> None:
    assert parse_policy("gcs") == {"gcs"} and parse_policy("gcs, api") == {"gcs", "api"} and parse_policy("none") == set()
    with pytest.raises(UavmError):
        parse_policy("gcs,foo")


def test_timestamps_count_10us_since_2015() -> None:
    assert signing_timestamp(1_420_070_400 + 1.0) == 100_000


def test_the_vehicle_signs_with_wall_time_however_many_frames_it_sends() -> None:
    """pymavlink adds 10 us per signed frame; a link's clock must not fall behind wall time (stale to clients)."""
    from firmware_sim.io.mavlink.link import LinkConfig, MavlinkLink

    link = MavlinkLink(LinkConfig("test", ("127.0.0.1", 0), ("127.0.0.1", 9)), 1, 1)
    try:
        link.enable_signing(b"\x07" * 32, 0, require=False)
        link.mav.signing.timestamp -= 90 * 100_000  # as after a minute and a half of pymavlink's counting
        before = signing_timestamp()
        link.poll()
        link.mav.heartbeat_send(2, 12, 0, 0, 4)
        assert link.mav.signing.timestamp > before  # the frame just sent carries (at least) wall time
        ahead = link.mav.signing.timestamp = signing_timestamp() + 500_000
        link.poll()
        assert link.mav.signing.timestamp == ahead  # never backwards
    finally:
        link.close()
