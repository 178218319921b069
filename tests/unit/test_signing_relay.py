"""The signing relay of ``uavm-gcs --signing-key`` (gcs.signing_relay): timestamps, framing, both directions.

Frames are made by pymavlink (the UAV-M dialect); what the relay signs is checked
against pymavlink's own signing (byte for byte) and the vehicle's verifier
(:class:`uavm_sitl.contracts.protocol.signing.SignatureCheck`). The last tests run the relay
thread between two real loopback UDP sockets.
"""

from __future__ import annotations

import argparse
import hashlib
import socket
import time
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from gcs import endpoints, signing_relay
from gcs.endpoints import Endpoint, parse_connect
from gcs.errors import NoVehicle
from gcs.signing_relay import (
    Counters,
    Inbound,
    Outbound,
    SigningClock,
    SigningRelay,
    crc_extras,
    sign_frame,
    split_frames,
)
from uavm_sitl.contracts.errors import UavmError
from uavm_sitl.contracts.protocol.dialect import load_dialect
from uavm_sitl.contracts.protocol.signing import SignatureCheck

KEY = hashlib.sha256(b"correct horse battery staple").digest()
OTHER = hashlib.sha256(b"wrong").digest()
NOW = 37_600_000_000_000  # 10 us units since 2015-01-01: late 2026
CRC_EXTRAS = crc_extras()


def _mav(system: int = 245, component: int = 190, key: bytes | None = None, timestamp: int = NOW, link_id: int = 0) -> Any:
    mav = load_dialect().MAVLink(None, srcSystem=system, srcComponent=component)
    if key is not None:
        mav.signing.secret_key, mav.signing.sign_outgoing = key, True
        mav.signing.timestamp, mav.signing.link_id = timestamp, link_id
    return mav


def _command(mav: Any) -> bytes:
    return bytes(mav.command_long_encode(1, 1, 400, 0, 1.0, float("nan"), 0, 0, 0, 0, 0).pack(mav))


def _heartbeat(mav: Any) -> bytes:
    return bytes(mav.heartbeat_encode(6, 8, 0, 0, 0).pack(mav))


def _outbound(clock: SigningClock | None = None, link_id: int = 7) -> tuple[Outbound, Counters]:
    counters = Counters()
    return Outbound(KEY, link_id, CRC_EXTRAS, clock or SigningClock(lambda: NOW), counters), counters


def _parse(frame: bytes, key: bytes | None = KEY) -> list[Any]:
    """pymavlink's own parse of ``frame`` (with signature checking when ``key`` is given)."""
    mav = _mav(system=1, component=1)
    if key is not None:
        mav.signing.secret_key = key
    return [m for m in (mav.parse_buffer(frame) or []) if m.get_type() != "BAD_DATA"]


# --- timestamps --------------------------------------------------------------------------------
def test_the_clock_follows_now_and_never_repeats_or_goes_back() -> None:
    now = [NOW]
    clock = SigningClock(lambda: now[0])
    assert [clock.next(), clock.next(), clock.next()] == [NOW, NOW + 1, NOW + 2]  # within one 10 us tick
    now[0] = NOW + 1000
    assert clock.next() == NOW + 1000  # back on the clock
    now[0] = NOW - 10**6  # the wall clock stepped back 10 s
    assert clock.next() == NOW + 1001


def test_a_clock_started_after_another_continues_after_its_last_timestamp() -> None:
    first = SigningClock(lambda: NOW)
    used = [first.next() for _ in range(5)]
    second = SigningClock(lambda: NOW, last=first.last)  # e.g. a relay handed the last timestamp
    assert second.next() > max(used)


def test_the_default_clock_is_the_wall_clock_in_mavlink_units() -> None:
    from uavm_sitl.contracts.protocol.signing import signing_timestamp

    before = signing_timestamp()
    stamp = SigningClock().next()
    assert before <= stamp <= signing_timestamp() + 1


def test_a_timestamp_beyond_48_bits_is_an_error() -> None:
    clock = SigningClock(lambda: (1 << 48) - 1)
    clock.next()
    with pytest.raises(UavmError, match="48 bits"):
        clock.next()


# --- framing -----------------------------------------------------------------------------------
def test_split_finds_mavlink1_and_2_frames_and_skips_junk_and_a_cut_frame() -> None:
    v2, signed = _heartbeat(_mav()), _heartbeat(_mav(key=KEY))
    v1_mav = _mav()
    v1 = bytes(v1_mav.heartbeat_encode(6, 8, 0, 0, 0).pack(v1_mav, force_mavlink1=True))
    frames, skipped = split_frames(b"\x00\x01" + v2 + v1 + signed + v2[:-3])
    assert frames == [v2, v1, signed]
    assert skipped == 2 + len(v2) - 3
    assert split_frames(b"") == ([], 0)
    assert split_frames(b"\xfd\x09") == ([], 2)  # a header cut short


@settings(max_examples=300, deadline=None)
@given(st.binary(max_size=600))
def test_any_bytes_are_split_without_error_and_nothing_is_invented(data: bytes) -> None:
    frames, skipped = split_frames(data)
    assert sum(map(len, frames)) + skipped == len(data)
    for frame in frames:
        assert frame in data


# --- outbound: client -> vehicle ---------------------------------------------------------------
def test_the_crc_extra_table_is_the_dialects() -> None:
    assert {msg_id: cls.crc_extra for msg_id, cls in load_dialect().mavlink_map.items()} == CRC_EXTRAS
    assert {56000, 56001, 56002} <= set(CRC_EXTRAS)  # the UAVM_* messages


def test_a_signed_frame_is_byte_identical_to_pymavlinks_signing() -> None:
    plain = _command(_mav())
    theirs = _command(_mav(key=KEY, timestamp=NOW, link_id=7))  # same sequence number 0, same payload
    ours = sign_frame(plain, KEY, 7, NOW, CRC_EXTRAS[76])
    assert ours == theirs


def test_outbound_frames_pass_the_vehicles_check_once_and_in_order() -> None:
    out, counters = _outbound()
    mav = _mav()
    first, second = out.process(_command(mav)), out.process(_command(mav))
    check = SignatureCheck(KEY, newest=NOW)
    assert check.accept(first) and check.accept(second)
    assert not check.accept(first)  # a replay of it is not
    assert [m.get_type() for m in _parse(first + second)] == ["COMMAND_LONG", "COMMAND_LONG"]
    assert counters.signed == 2 and out.clock.last == NOW + 1


def test_several_frames_of_one_datagram_are_each_signed_and_junk_is_dropped() -> None:
    out, counters = _outbound()
    mav = _mav()
    signed = out.process(b"junk" + _heartbeat(mav) + _command(mav))
    frames, skipped = split_frames(signed)
    assert skipped == 0 and len(frames) == 2 and all(f[2] & 1 for f in frames)
    assert counters.skipped_bytes == 4
    assert [m.get_type() for m in _parse(signed)] == ["HEARTBEAT", "COMMAND_LONG"]


def test_mavlink1_bad_crc_and_unknown_messages_are_dropped_not_signed() -> None:
    out, counters = _outbound()
    mav = _mav()
    v1 = bytes(mav.heartbeat_encode(6, 8, 0, 0, 0).pack(mav, force_mavlink1=True))
    corrupted = bytearray(_command(mav))
    corrupted[12] ^= 0x40  # a payload bit flipped in transit: signing it would make it look genuine
    unknown = bytearray(_heartbeat(mav))
    unknown[7:10] = (54321).to_bytes(3, "little")  # no such message id in the dialect
    odd_flag = bytearray(_heartbeat(mav))
    odd_flag[2] = 0x02  # an incompatibility flag this relay does not know
    for frame in (v1, bytes(corrupted), bytes(unknown), bytes(odd_flag)):
        assert out.process(frame) == b""
    assert (counters.mavlink1, counters.unsignable, counters.signed) == (1, 3, 0)
    assert out.clock.last == -1  # no timestamp used


def test_a_frame_signed_already_is_signed_again_with_the_relays_key_and_clock() -> None:
    out, _ = _outbound()
    resigned = out.process(_command(_mav(key=OTHER, timestamp=5)))
    assert _parse(resigned, KEY) and SignatureCheck(KEY, newest=NOW).accept(resigned)
    assert int.from_bytes(resigned[-12:-6], "little") == NOW


@settings(max_examples=200, deadline=None)
@given(st.binary(max_size=400))
def test_whatever_outbound_emits_is_validly_signed(data: bytes) -> None:
    out, _ = _outbound()
    mav = _mav()
    signed = out.process(data + _heartbeat(mav))  # junk may swallow the heartbeat (its CRC then fails): no output
    frames, skipped = split_frames(signed)
    assert skipped == 0
    check = SignatureCheck(KEY, newest=0)
    assert all(check.accept(f) for f in frames)
    assert data or len(frames) == 1


# --- inbound: vehicle -> client ----------------------------------------------------------------
def test_inbound_passes_frames_signed_with_the_key_unchanged() -> None:
    counters = Counters()
    inbound = Inbound(KEY, counters)
    vehicle = _mav(system=1, component=1, key=KEY, timestamp=NOW - 10**8)  # 1000 s behind: the vehicle's lag
    beat = _heartbeat(vehicle)
    assert inbound.process(beat) == beat
    two = _heartbeat(vehicle) + _heartbeat(vehicle)
    assert inbound.process(two) == two
    assert counters.verified == 3 and counters.diagnosis() is None


def test_inbound_drops_unsigned_wrongly_signed_and_replayed_frames() -> None:
    counters = Counters()
    inbound = Inbound(KEY, counters)
    vehicle = _mav(system=1, component=1, key=KEY)
    good = _heartbeat(vehicle)
    assert inbound.process(good) == good
    assert inbound.process(good) == b""  # replayed
    unsigned = _heartbeat(_mav(system=1, component=1))
    other = _heartbeat(_mav(system=1, component=1, key=OTHER, timestamp=NOW + 50))
    fresh = _heartbeat(vehicle)
    assert inbound.process(unsigned + other + fresh) == fresh  # only the good one of a mixed datagram
    assert (counters.verified, counters.unsigned, counters.bad_signature) == (2, 1, 2)


@settings(max_examples=300, deadline=None)
@given(st.binary(max_size=400), st.integers(0, 400))
def test_inbound_passes_nothing_but_genuine_frames_whatever_arrives(noise: bytes, cut: int) -> None:
    genuine = _heartbeat(_mav(system=1, component=1, key=KEY))
    datagram = noise[:cut] + genuine + noise[cut:]
    passed = Inbound(KEY, Counters()).process(datagram)
    frames, _ = split_frames(passed)
    assert all(f == genuine for f in frames)  # noise never passes; the genuine frame does unless noise swallowed it


def test_the_diagnosis_names_a_wrong_key_an_unsigned_vehicle_and_a_key_change() -> None:
    wrong = Counters()
    Inbound(KEY, wrong).process(_heartbeat(_mav(system=1, component=1, key=OTHER)))
    assert "signed with another key" in (wrong.diagnosis() or "") and "is --signing-key right?" in (wrong.diagnosis() or "")
    unsigned = Counters()
    Inbound(KEY, unsigned).process(_heartbeat(_mav(system=1, component=1)))
    assert "does not sign" in (unsigned.diagnosis() or "")
    changed = Counters()
    inbound = Inbound(KEY, changed)
    inbound.process(_heartbeat(_mav(system=1, component=1, key=KEY)))
    inbound.process(_heartbeat(_mav(system=1, component=1, key=OTHER, timestamp=NOW + 10)))
    assert "no longer signs with this key" in (changed.diagnosis() or "")
    assert Counters().diagnosis() is None  # nothing heard at all: nothing to explain


def test_the_key_is_in_no_repr() -> None:
    out, counters = _outbound()
    relay_text = repr(SigningRelay(Endpoint("udpout", "127.0.0.1", 9), KEY))
    for text in (repr(out), repr(Inbound(KEY, counters)), relay_text):
        assert KEY.hex() not in text and repr(KEY) not in text


# --- the CLI wrapper and the route ---------------------------------------------------------------
def _args(tmp_path: Path, connect: str, command: str = "status", key: str | None = "passphrase") -> argparse.Namespace:
    key_file = None
    if key is not None:
        key_file = tmp_path / "key"
        key_file.write_text(key)
    return argparse.Namespace(connect=connect, command=command, signing_key=key_file)


def test_without_a_key_or_for_report_no_relay_is_started(tmp_path: Path) -> None:
    for args in (_args(tmp_path, "udpin://127.0.0.1:1", key=None), _args(tmp_path, "udpin://127.0.0.1:1", "report")):
        with signing_relay.around(args) as relay:
            assert relay is None and parse_connect(args.connect).via is None


def test_a_bad_key_file_or_connection_is_refused_before_anything_is_sent(tmp_path: Path) -> None:
    with pytest.raises(UavmError, match="the file is empty"), signing_relay.around(_args(tmp_path, "udpin://127.0.0.1:1", key="")):
        pass
    missing = argparse.Namespace(connect="udpin://127.0.0.1:1", command="arm", signing_key=tmp_path / "none")
    with pytest.raises(UavmError, match="cannot read it"), signing_relay.around(missing):
        pass
    with pytest.raises(UavmError, match="udpin:// and udpout://"), signing_relay.around(_args(tmp_path, "tcpout://127.0.0.1:5760")):
        pass


def test_inside_the_wrapper_the_url_leads_to_the_relay_and_only_there(tmp_path: Path) -> None:
    args = _args(tmp_path, "udpout://127.0.0.1:9")
    with signing_relay.around(args):
        endpoint = parse_connect("udpout://127.0.0.1:9")
        assert endpoint.mavsdk_url == "udpout://127.0.0.1:9"  # messages name the user's URL
        assert endpoint.via is not None and endpoint.mavsdk_connect_url == endpoint.via.mavsdk_url
        assert endpoint.pymavlink_url == f"udpin:127.0.0.1:{endpoint.via.port}"
        assert parse_connect("udpout://127.0.0.1:10").via is None
    assert parse_connect("udpout://127.0.0.1:9").via is None and not endpoints._RELAYS


def test_no_vehicle_inside_the_wrapper_gets_the_diagnosis(tmp_path: Path) -> None:
    with pytest.raises(NoVehicle) as caught, signing_relay.around(_args(tmp_path, "udpout://127.0.0.1:9")):
        raise NoVehicle("no vehicle at udpout://127.0.0.1:9 within 1 s")
    assert str(caught.value) == "no vehicle at udpout://127.0.0.1:9 within 1 s"  # nothing heard: nothing added
    with _udp() as probe:
        port = probe.getsockname()[1]
    args = _args(tmp_path, f"udpin://127.0.0.1:{port}", key="not the vehicle's key")
    with pytest.raises(NoVehicle) as caught, signing_relay.around(args) as relay, _udp() as vehicle:
        assert relay is not None
        vehicle.sendto(_heartbeat(_mav(system=1, component=1, key=KEY)), ("127.0.0.1", port))
        _wait(lambda: relay.counters.bad_signature == 1)
        raise NoVehicle(f"no vehicle at {args.connect} within 1 s")
    assert str(caught.value).startswith(f"no vehicle at {args.connect} within 1 s: 1 frames heard signed with another key")
    assert "is --signing-key right?" in str(caught.value)


# --- the relay between real sockets -------------------------------------------------------------
def _udp(bind: tuple[str, int] = ("127.0.0.1", 0)) -> socket.socket:
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sock.bind(bind)
    sock.settimeout(5.0)  # wall-clock safety net; every receive below expects a datagram
    return sock


def _wait(cond: Callable[[], bool], wall_s: float = 5.0) -> None:
    """Wait for the relay thread to get somewhere (a readiness wait with a wall-clock safety net)."""
    deadline = time.monotonic() + wall_s
    while not cond():
        assert time.monotonic() < deadline, "the relay thread did not get there"
        time.sleep(0.001)


@pytest.fixture
def relay_between() -> Iterator[tuple[SigningRelay, socket.socket, socket.socket]]:
    """A relay on udpout:// to a fake vehicle socket, and a fake client socket on the relay's client port."""
    vehicle = _udp()
    relay = SigningRelay(Endpoint("udpout", "127.0.0.1", vehicle.getsockname()[1]), KEY, link_id=9).start()
    client = _udp(("127.0.0.1", relay.client_endpoint.port))
    try:
        yield relay, vehicle, client
    finally:
        relay.close()
        client.close()
        vehicle.close()


def test_the_relay_signs_client_frames_and_passes_verified_vehicle_frames(
    relay_between: tuple[SigningRelay, socket.socket, socket.socket],
) -> None:
    relay, vehicle, client = relay_between
    relay_address = None
    for _ in range(3):  # three commands: each arrives signed, with increasing timestamps
        assert relay._sockets is not None
        client.sendto(_command(_mav()), ("127.0.0.1", relay._sockets.client.getsockname()[1]))
        data, relay_address = vehicle.recvfrom(65535)
        assert [m.get_type() for m in _parse(data)] == ["COMMAND_LONG"]
    assert relay.counters.signed == 3 and data[-13] == 9  # link id
    vehicle_mav = _mav(system=1, component=1, key=KEY)
    dropped = _heartbeat(_mav(system=1, component=1, key=OTHER)) + _heartbeat(_mav(system=1, component=1))
    vehicle.sendto(dropped, relay_address)  # the wrong key and unsigned: never reach the client
    good = _heartbeat(vehicle_mav)
    vehicle.sendto(good, relay_address)
    assert client.recvfrom(65535)[0] == good  # the first datagram the client gets is the good one, unchanged
    assert (relay.counters.verified, relay.counters.bad_signature, relay.counters.unsigned) == (1, 1, 1)


def test_the_relay_signs_only_its_own_clients_frames(relay_between: tuple[SigningRelay, socket.socket, socket.socket]) -> None:
    relay, vehicle, client = relay_between
    assert relay._sockets is not None
    relay_port = relay._sockets.client.getsockname()[1]
    with _udp() as stranger:  # another local process that found the relay's port
        stranger.sendto(_command(_mav()), ("127.0.0.1", relay_port))
    client.sendto(_heartbeat(_mav()), ("127.0.0.1", relay_port))
    data, _ = vehicle.recvfrom(65535)
    assert [m.get_type() for m in _parse(data)] == ["HEARTBEAT"]  # the stranger's command was not signed
    assert relay.counters.signed == 1


def test_on_udpin_the_relay_answers_only_a_verified_vehicle(tmp_path: Path) -> None:
    with _udp() as probe:
        port = probe.getsockname()[1]
    relay = SigningRelay(Endpoint("udpin", "127.0.0.1", port), KEY).start()
    try:
        client = _udp(("127.0.0.1", relay.client_endpoint.port))
        vehicle = _udp()
        assert relay._sockets is not None
        relay_port = relay._sockets.client.getsockname()[1]
        client.sendto(_heartbeat(_mav()), ("127.0.0.1", relay_port))  # nobody to send it to yet
        _wait(lambda: relay.counters.no_vehicle_yet == 1)
        vehicle.sendto(_heartbeat(_mav(system=1, component=1, key=OTHER)), ("127.0.0.1", port))  # not trusted
        vehicle.sendto(_heartbeat(_mav(system=1, component=1, key=KEY)), ("127.0.0.1", port))
        client.recvfrom(65535)  # the verified heartbeat: the vehicle's address is known now
        client.sendto(_command(_mav()), ("127.0.0.1", relay_port))
        data, _ = vehicle.recvfrom(65535)
        assert [m.get_type() for m in _parse(data)] == ["COMMAND_LONG"]
        with pytest.raises(UavmError, match="cannot bind"):
            SigningRelay(Endpoint("udpin", "127.0.0.1", port), KEY).start()  # the port is the relay's now
        client.close()
        vehicle.close()
    finally:
        relay.close()
