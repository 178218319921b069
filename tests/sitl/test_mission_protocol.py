"""The mission protocol of :class:`MissionService` over a real UDP socket pair, driven by pymavlink.

The vehicle side is in process: a real :class:`MavlinkLink` on a free loopback port and
the service, stepped by :meth:`Bench.step` one control step (1 ms of simulation time)
at a time. Clients are real pymavlink connections (``udpout`` to the vehicle's port)
whose replies the test scripts between steps, so every timeout is exact in
simulation time and no test sleeps.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from typing import Any

import pytest
from pymavlink import mavutil

from firmware_sim.core.flight.mission import (
    EMPTY_MISSION,
    MavCmd,
    MavFrame,
    Mission,
    MissionItem,
)
from firmware_sim.io.mavlink.link import LinkConfig, MavlinkLink
from firmware_sim.io.mavlink.mission_service import (
    MissionService,
    MissionStatus,
    mission_current_message,
    mission_item_reached_message,
    px4_mission_status,
)
from uavm_sitl.contracts.errors import ProtocolError
from uavm_sitl.contracts.geodesy import Home
from uavm_sitl.contracts.protocol.dialect import load_dialect
from uavm_sitl.contracts.protocol.enums import MissionState
from uavm_sitl.contracts.protocol.mission_items import ItemFields

d = load_dialect()
HOME = Home()
STEP_US = 1000
REL = MavFrame.GLOBAL_RELATIVE_ALT_INT
NAN = math.nan


def latlon(east: float, north: float) -> tuple[int, int]:
    g = HOME.geodetic_from_enu(east, north, 0.0)
    return round(g.lat_deg * 1e7), round(g.lon_deg * 1e7)


def research_mission() -> list[MissionItem]:
    """Takeoff, waypoints in every frame, an end-effector item, a speed change, return."""
    x1, y1 = latlon(5.0, 2.0)
    x2, y2 = latlon(-3.0, 8.0)
    return [
        MissionItem(0, REL, MavCmd.NAV_TAKEOFF, 1, 1, 0.0, 0.0, 0.0, NAN, 0, 0, 4.0),
        MissionItem(1, REL, MavCmd.NAV_WAYPOINT, 0, 1, 2.0, 0.5, 0.0, 90.0, x1, y1, 4.0),
        MissionItem(2, MavFrame.GLOBAL_INT, MavCmd.NAV_WAYPOINT, 0, 1, 0.0, 0.0, 0.0, NAN, x2, y2, HOME.alt_amsl_m + 6.0),
        MissionItem(3, MavFrame.LOCAL_NED, MavCmd.NAV_WAYPOINT, 0, 0, 1.0, 0.0, 0.0, -45.0, 12_345, -67_890, -5.5),
        MissionItem(4, MavFrame.MISSION, MavCmd.UAVM_EE_SETPOINT, 0, 1, 3.0, 0.0, 0.1, 0.0, 6000, -500, -0.75),
        MissionItem(5, MavFrame.MISSION, MavCmd.DO_CHANGE_SPEED, 0, 1, 1.0, 1.5, -1.0, 0.0, 0, 0, 0.0),
        MissionItem(6, MavFrame.MISSION, MavCmd.NAV_RETURN_TO_LAUNCH, 0, 1),
    ]


def bits(item: ItemFields) -> object:
    """The raw fields as MISSION_ITEM_INT carries them (float32 bit patterns: NaN == NaN, -0.0 != 0.0)."""
    return item.wire_key()


def wire_bits(msg: Any) -> object:
    """:func:`bits` of a received MISSION_ITEM_INT."""
    return bits(ItemFields.from_message(msg))


@dataclass
class Client:
    """A pymavlink ground station talking to the bench's vehicle."""

    conn: Any
    inbox: list[Any] = field(default_factory=list)

    @property
    def mav(self) -> Any:
        return self.conn.mav

    def drain(self) -> list[Any]:
        got = []
        while (msg := self.conn.recv_match(blocking=False)) is not None:
            if msg.get_type() != "BAD_DATA":
                got.append(msg)
        self.inbox.extend(got)
        return got

    def of(self, kind: str) -> list[Any]:
        return [m for m in self.inbox if m.get_type() == kind]

    def send_item(self, item: MissionItem, target: tuple[int, int] = (1, 1)) -> None:
        self.mav.mission_item_int_send(*target, *item.raw)


class Bench:
    """The vehicle side: one link, one MissionService, a simulation clock; clients attach with :meth:`client`."""

    def __init__(self, status: Callable[[], MissionStatus] | None = None) -> None:
        self.link = MavlinkLink(LinkConfig("test", ("127.0.0.1", 0), ("127.0.0.1", 9)), 1, 1)
        self.texts: list[str] = []
        self.missions: list[Mission] = []
        self.current: list[int] = []
        self.refuse: str | None = None  # on_mission raises ProtocolError with this text
        self.service = MissionService(HOME, self.texts.append, self._on_mission, self.current.append, status=status)
        self.now_us = 0
        self.clients: list[Client] = []

    def _on_mission(self, mission: Mission) -> None:
        if self.refuse is not None:
            raise ProtocolError(self.refuse)
        self.missions.append(mission)

    def client(self, sysid: int = 245, compid: int = 190) -> Client:
        conn = mavutil.mavlink_connection(
            f"udpout:127.0.0.1:{self.link.local[1]}", source_system=sysid, source_component=compid
        )
        c = Client(conn)
        self.clients.append(c)
        return c

    def step(self, steps: int = 1, react: Callable[[Any], None] | None = None) -> None:
        """``steps`` control steps; after each, every client's new messages go to ``react``."""
        for _ in range(steps):
            for msg in self.link.poll():
                assert self.service.handle(self.link, msg), msg.get_type()
            self.service.pump(self.now_us)
            self.now_us += STEP_US
            for c in self.clients:
                for msg in c.drain():
                    if react is not None:
                        react(msg)

    def run_until(self, done: Callable[[], bool], sim_s: float, react: Callable[[Any], None] | None = None) -> float:
        """Step until ``done()``; returns the simulation time it took (s); fails after ``sim_s``."""
        start = self.now_us
        while not done():
            assert self.now_us - start <= sim_s * 1e6, f"not done within {sim_s} s of simulation time"
            self.step(react=react)
        return (self.now_us - start) / 1e6

    def close(self) -> None:
        for c in self.clients:
            c.conn.close()
        self.link.close()


@pytest.fixture
def bench() -> Iterator[Bench]:
    b = Bench()
    try:
        yield b
    finally:
        b.close()


def upload(bench: Bench, client: Client, items: list[MissionItem], sim_s: float = 2.0) -> Any:
    """Upload ``items`` like MAVSDK's mission_raw (MISSION_ITEM_INT per request); returns the MISSION_ACK."""
    client.inbox.clear()
    client.mav.mission_count_send(1, 1, len(items), 0)

    def react(msg: Any) -> None:
        if msg.get_type() == "MISSION_REQUEST_INT":
            client.send_item(items[msg.seq])

    bench.run_until(lambda: bool(client.of("MISSION_ACK")), sim_s, react)
    return client.of("MISSION_ACK")[0]


def download(bench: Bench, client: Client, request: str = "MISSION_REQUEST_INT", ack: bool = True) -> list[Any]:
    """Download the mission one request at a time; returns the items received (MISSION_ITEM_INT or MISSION_ITEM)."""
    client.inbox.clear()
    client.mav.mission_request_list_send(1, 1, 0)
    bench.run_until(lambda: bool(client.of("MISSION_COUNT")), 1.0)
    count = client.of("MISSION_COUNT")[0].count
    reply = "MISSION_ITEM_INT" if request == "MISSION_REQUEST_INT" else "MISSION_ITEM"
    send = client.mav.mission_request_int_send if request == "MISSION_REQUEST_INT" else client.mav.mission_request_send
    for seq in range(count):
        send(1, 1, seq, 0)
        bench.run_until(lambda n=seq + 1: len(client.of(reply)) >= n, 1.0)
    if ack:
        client.mav.mission_ack_send(1, 1, d.MAV_MISSION_ACCEPTED, 0)
        bench.step()
    return client.of(reply)


# --- upload and download ---------------------------------------------------------------------
def test_upload_then_download_returns_exactly_the_uploaded_items(bench: Bench) -> None:
    items = research_mission()
    client = bench.client()
    ack = upload(bench, client, items)
    assert (ack.type, ack.mission_type, ack.target_system, ack.target_component) == (d.MAV_MISSION_ACCEPTED, 0, 245, 190)
    requests = client.of("MISSION_REQUEST_INT")
    assert [r.seq for r in requests] == list(range(len(items))) and all(r.target_system == 245 for r in requests)
    assert len(bench.missions) == 1 and bench.service.mission is bench.missions[0]
    assert bench.service.mission.count == len(items) and bench.service.mission.start_seq == 0
    got = download(bench, client)
    assert [wire_bits(m) for m in got] == [bits(i) for i in items]
    assert not bench.service.busy and bench.texts == []


def test_download_with_float_requests_answers_mission_item(bench: Bench) -> None:
    items = research_mission()
    client = bench.client()
    upload(bench, client, items)
    got = download(bench, client, request="MISSION_REQUEST")
    lat, lon = items[1].x / 1e7, items[1].y / 1e7
    assert got[1].x == pytest.approx(lat, abs=1e-5) and got[1].y == pytest.approx(lon, abs=1e-5)
    assert (got[3].x, got[3].y) == pytest.approx((1.2345, -6.789))  # LOCAL_NED in m
    assert (got[4].x, got[4].y, got[4].z) == pytest.approx((0.6, -0.05, -0.75))  # the EE item in m


def test_float_mission_items_are_accepted_as_mavproxy_sends_them(bench: Bench) -> None:
    client = bench.client()
    g = HOME.geodetic_from_enu(10.0, 0.0, 0.0)
    client.mav.mission_count_send(1, 1, 2, 0)

    def react(msg: Any) -> None:
        if msg.get_type() == "MISSION_REQUEST_INT" and msg.seq == 0:
            client.mav.mission_item_send(1, 1, 0, d.MAV_FRAME_GLOBAL_RELATIVE_ALT, 16, 1, 1, 0, 0, 0, NAN, g.lat_deg, g.lon_deg, 5.0, 0)
        elif msg.get_type() == "MISSION_REQUEST_INT":
            client.mav.mission_item_send(1, 1, 1, d.MAV_FRAME_MISSION, 20, 0, 1, 0, 0, 0, 0, NAN, NAN, NAN, 0)

    bench.run_until(lambda: bool(client.of("MISSION_ACK")), 1.0, react)
    assert client.of("MISSION_ACK")[0].type == d.MAV_MISSION_ACCEPTED
    item = bench.service.mission.items[0]
    assert item.x == pytest.approx(g.lat_deg * 1e7, abs=10) and item.east == pytest.approx(10.0, abs=0.5)


def test_float_items_with_nan_coordinates(bench: Bench) -> None:
    client = bench.client()
    client.mav.mission_count_send(1, 1, 2, 0)

    def react(msg: Any) -> None:
        if msg.get_type() == "MISSION_REQUEST_INT" and msg.seq == 0:  # land here: NaN lat/lon
            client.mav.mission_item_send(1, 1, 0, d.MAV_FRAME_GLOBAL_RELATIVE_ALT, 21, 1, 1, 0, 0, 0, NAN, NAN, NAN, 0.0, 0)
        elif msg.get_type() == "MISSION_REQUEST_INT":  # a waypoint needs its coordinates
            client.mav.mission_item_send(1, 1, 1, d.MAV_FRAME_GLOBAL_RELATIVE_ALT, 16, 0, 1, 0, 0, 0, NAN, NAN, 0.0, 5.0, 0)

    bench.run_until(lambda: bool(client.of("MISSION_ACK")), 1.0, react)
    assert client.of("MISSION_ACK")[0].type == d.MAV_MISSION_INVALID_PARAM5_X
    assert bench.service.mission is EMPTY_MISSION and any("item 1" in t for t in bench.texts)


def test_mavproxy_style_download_asks_ahead_and_sends_no_ack(bench: Bench) -> None:
    items = research_mission()
    client = bench.client()
    upload(bench, client, items)
    client.inbox.clear()
    client.mav.mission_request_list_send(1, 1, 0)
    bench.run_until(lambda: bool(client.of("MISSION_COUNT")), 1.0)
    for first in range(0, len(items), 5):  # MAVProxy requests up to five items at once
        for seq in range(first, min(first + 5, len(items))):
            client.mav.mission_request_int_send(1, 1, seq, 0)
        expected = min(first + 5, len(items))
        bench.run_until(lambda n=expected: len(client.of("MISSION_ITEM_INT")) >= n, 1.0)
    assert [m.seq for m in client.of("MISSION_ITEM_INT")] == list(range(len(items)))
    assert not bench.service.busy  # the download ended with its last item
    bench.step(6000)  # beyond the transfer timeout: nothing times out, nothing is said
    assert bench.texts == [] and not client.of("MISSION_ACK")


def test_an_empty_mission_downloads_as_count_zero(bench: Bench) -> None:
    client = bench.client()
    assert download(bench, client) == [] and client.of("MISSION_COUNT")[0].count == 0
    assert not bench.service.busy


# --- clear and set current ---------------------------------------------------------------------
def test_clear_all_empties_the_mission(bench: Bench) -> None:
    client = bench.client()
    upload(bench, client, research_mission())
    client.inbox.clear()
    client.mav.mission_clear_all_send(1, 1, 0)
    bench.run_until(lambda: bool(client.of("MISSION_ACK")), 1.0)
    assert client.of("MISSION_ACK")[0].type == d.MAV_MISSION_ACCEPTED
    assert bench.service.mission is EMPTY_MISSION and bench.missions[-1] is EMPTY_MISSION
    assert download(bench, client) == []


def test_count_zero_clears_too_as_px4(bench: Bench) -> None:
    client = bench.client()
    upload(bench, client, research_mission())
    assert upload(bench, client, []).type == d.MAV_MISSION_ACCEPTED
    assert bench.service.mission.count == 0


def test_set_current_calls_back_and_echoes_mission_current() -> None:
    status = MissionStatus(0, MissionState.NOT_STARTED, 2)
    bench = Bench(status=lambda: status)
    try:
        client = bench.client()
        upload(bench, client, research_mission())
        client.inbox.clear()
        status = MissionStatus(3, MissionState.ACTIVE, 1)  # what the node's executor would report
        client.mav.mission_set_current_send(1, 1, 3)
        bench.run_until(lambda: bool(client.of("MISSION_CURRENT")), 1.0)
        echo = client.of("MISSION_CURRENT")[0]
        assert bench.current == [3]
        assert (echo.seq, echo.total, echo.mission_state, echo.mission_mode) == (3, 7, MissionState.ACTIVE, 1)
        client.inbox.clear()
        client.mav.mission_set_current_send(1, 1, 7)  # not in the mission: refused, echo unchanged
        bench.run_until(lambda: bool(client.of("MISSION_CURRENT")), 1.0)
        assert bench.current == [3] and client.of("MISSION_CURRENT")[0].seq == 3
        assert any("not in the mission" in t for t in bench.texts)
    finally:
        bench.close()


def test_set_current_without_a_status_source(bench: Bench) -> None:
    client = bench.client()
    client.mav.mission_set_current_send(1, 1, 0)
    bench.run_until(lambda: bool(client.of("MISSION_CURRENT")), 1.0)
    echo = client.of("MISSION_CURRENT")[0]
    assert (echo.seq, echo.total, echo.mission_state) == (0, 65535, MissionState.NO_MISSION)
    assert bench.current == []


# --- failures change nothing -------------------------------------------------------------------
def test_a_bad_item_is_rejected_and_the_old_mission_kept(bench: Bench) -> None:
    client = bench.client()
    good = research_mission()
    upload(bench, client, good)
    bad = [*good[:2], MissionItem(2, REL, MavCmd.NAV_WAYPOINT, 0, 1, z=NAN, x=good[1].x, y=good[1].y), *good[3:]]
    ack = upload(bench, client, bad)
    assert ack.type == d.MAV_MISSION_INVALID_PARAM7
    assert [r.seq for r in client.of("MISSION_REQUEST_INT")] == [0, 1, 2]  # stopped at the bad one
    assert len(bench.missions) == 1 and [bits(i) for i in bench.service.mission.items] == [bits(i) for i in good]
    assert any("item 2" in t and "altitude" in t for t in bench.texts)
    assert not bench.service.busy
    assert [wire_bits(m) for m in download(bench, client)] == [bits(i) for i in good]


@pytest.mark.parametrize(
    ("item", "result"),
    [
        (MissionItem(0, 10, MavCmd.NAV_WAYPOINT, z=5.0), d.MAV_MISSION_UNSUPPORTED_FRAME),
        (MissionItem(0, REL, 183, z=5.0), d.MAV_MISSION_UNSUPPORTED),  # DO_SET_SERVO
        (MissionItem(0, MavFrame.MISSION, MavCmd.UAVM_EE_SETPOINT, 0, 1, 1.0, 0.0, 0.0, 0.0, 50_000, 0, 0.0), d.MAV_MISSION_INVALID_PARAM5_X),
    ],
)
def test_each_rejection_reaches_the_client(bench: Bench, item: MissionItem, result: int) -> None:
    client = bench.client()
    assert upload(bench, client, [item]).type == result
    assert bench.service.mission is EMPTY_MISSION and bench.missions == []


def test_a_refusal_by_the_vehicle_is_denied_and_stores_nothing(bench: Bench) -> None:
    client = bench.client()
    bench.refuse = "not while flying it"
    assert upload(bench, client, research_mission()).type == d.MAV_MISSION_DENIED
    assert bench.service.mission is EMPTY_MISSION and any("not while flying it" in t for t in bench.texts)


def test_a_silent_client_times_out_in_simulation_time(bench: Bench) -> None:
    client = bench.client()
    client.mav.mission_count_send(1, 1, 3, 0)
    took = bench.run_until(lambda: bool(client.of("MISSION_ACK")), 10.0)
    ack = client.of("MISSION_ACK")[0]
    assert ack.type == d.MAV_MISSION_OPERATION_CANCELLED
    assert took == pytest.approx(5.0, abs=0.0025)  # MIS_XFER_TMO after the MISSION_COUNT
    requests = client.of("MISSION_REQUEST_INT")
    assert [r.seq for r in requests] == [0] * 10  # the first and a retry every MIS_XFER_RETRY = 0.5 s
    assert any("timed out" in t and "item 0" in t for t in bench.texts)
    assert bench.service.mission is EMPTY_MISSION and not bench.service.busy


def test_timeouts_follow_the_parameters() -> None:
    bench = Bench()
    bench.service = MissionService(HOME, bench.texts.append, bench.missions.append, bench.current.append,
                                   params={"MIS_XFER_RETRY": 0.2, "MIS_XFER_TMO": 1.0})  # fmt: skip
    try:
        client = bench.client()
        client.mav.mission_count_send(1, 1, 1, 0)
        took = bench.run_until(lambda: bool(client.of("MISSION_ACK")), 5.0)
        assert took == pytest.approx(1.0, abs=0.0025) and len(client.of("MISSION_REQUEST_INT")) == 5
    finally:
        bench.close()


def test_a_lost_item_is_requested_again_and_the_upload_completes(bench: Bench) -> None:
    items = research_mission()
    client = bench.client()
    client.mav.mission_count_send(1, 1, len(items), 0)
    answered: set[int] = set()

    def react(msg: Any) -> None:  # the first answer to item 2 is "lost"
        if msg.get_type() == "MISSION_REQUEST_INT":
            if msg.seq == 2 and 2 not in answered:
                answered.add(2)
                return
            client.send_item(items[msg.seq])

    took = bench.run_until(lambda: bool(client.of("MISSION_ACK")), 3.0, react)
    assert client.of("MISSION_ACK")[0].type == d.MAV_MISSION_ACCEPTED
    assert 0.5 <= took < 0.6  # one retry interval
    assert [r.seq for r in client.of("MISSION_REQUEST_INT")].count(2) == 2


def test_a_second_upload_during_an_upload_is_refused(bench: Bench) -> None:
    items = research_mission()
    first = bench.client(245, 190)
    second = bench.client(246, 1)
    first.mav.mission_count_send(1, 1, len(items), 0)
    bench.run_until(lambda: bool(first.of("MISSION_REQUEST_INT")), 1.0)
    first.send_item(items[0])
    bench.run_until(lambda: len(first.of("MISSION_REQUEST_INT")) == 2, 1.0)
    second.mav.mission_count_send(1, 1, 1, 0)
    bench.run_until(lambda: bool(second.of("MISSION_ACK")), 1.0)
    assert second.of("MISSION_ACK")[0].type == d.MAV_MISSION_ERROR and not second.of("MISSION_REQUEST_INT")
    second.mav.mission_request_list_send(1, 1, 0)  # a download is refused as well
    second.mav.mission_clear_all_send(1, 1, 0)
    bench.run_until(lambda: len(second.of("MISSION_ACK")) == 2, 1.0)
    assert second.of("MISSION_ACK")[1].type == d.MAV_MISSION_DENIED and not second.of("MISSION_COUNT")

    def react(msg: Any) -> None:
        if msg.get_type() == "MISSION_REQUEST_INT":
            first.send_item(items[msg.seq])

    first.send_item(items[1])
    bench.run_until(lambda: bool(first.of("MISSION_ACK")), 1.0, react)
    assert first.of("MISSION_ACK")[0].type == d.MAV_MISSION_ACCEPTED and bench.service.mission.count == len(items)


@dataclass
class Contender:
    """A client that asks to upload ``items`` every ``every_s`` of simulation time and answers what it is asked."""

    client: Client
    items: list[MissionItem]
    every_s: float
    answers: bool = True  # a hostile one only ever re-sends its MISSION_COUNT
    next_us: int = 0
    acks: list[tuple[int, int]] = field(default_factory=list)  # (simulation time us, MAV_MISSION_RESULT)

    @property
    def accepted_us(self) -> int | None:
        return next((t for t, result in self.acks if result == d.MAV_MISSION_ACCEPTED), None)

    def tick(self, now_us: int) -> None:
        mine = self.client.conn.mav.srcSystem  # the link answers its latest peer: others' requests come here too
        uploading = self.answers and any(m.target_system == mine for m in self.client.of("MISSION_REQUEST_INT"))
        if now_us >= self.next_us and not uploading and self.accepted_us is None:
            self.client.inbox.clear()
            self.client.mav.mission_count_send(1, 1, len(self.items), 0)
            self.next_us = now_us + round(self.every_s * 1e6)

    def react(self, msg: Any, now_us: int) -> None:
        if msg.target_system != self.client.conn.mav.srcSystem:
            return
        if msg.get_type() == "MISSION_ACK":
            self.acks.append((now_us, msg.type))
            self.client.inbox.clear()
        elif msg.get_type() == "MISSION_REQUEST_INT" and self.answers:
            self.client.send_item(self.items[msg.seq])


def contend(bench: Bench, contenders: list[Contender], until: Callable[[], bool], sim_s: float) -> None:
    """Step the bench with every contender asking and answering, until ``until()`` (fails after ``sim_s``)."""

    def react(msg: Any) -> None:
        for c in contenders:
            c.react(msg, bench.now_us)

    start = bench.now_us
    while not until():
        assert bench.now_us - start <= sim_s * 1e6, f"not done within {sim_s} s of simulation time"
        for c in contenders:
            c.tick(bench.now_us)
        bench.step(react=react)


def test_a_client_re_sending_mission_count_keeps_no_one_out_longer_than_mis_xfer_max(bench: Bench) -> None:
    """The hostile client restarts its upload every 2 s (each restart would hold it for ever); MIS_XFER_MAX = 60 s bounds it."""
    hostile = Contender(bench.client(66, 1), research_mission()[:3], 2.0, answers=False)
    good = Contender(bench.client(245, 190), research_mission(), 1.0, next_us=1_000_000)
    contend(bench, [hostile, good], lambda: good.accepted_us is not None, 70.0)
    cut_us = 60_001_000  # MIS_XFER_MAX after the hostile's first MISSION_COUNT (handled in the step at 0 s)
    assert hostile.acks[0] == (cut_us, d.MAV_MISSION_OPERATION_CANCELLED)
    refused = [t for t, result in good.acks if result == d.MAV_MISSION_ERROR]
    assert refused == [k * 1_000_000 + 1000 for k in range(1, 61)]  # every try until the cut: "another transfer ..."
    assert good.accepted_us is not None and good.accepted_us - cut_us < 1_000_000 + 100_000  # its next try got the turn
    assert good.accepted_us - refused[0] < 60e6 + 1e6  # kept out no longer than MIS_XFER_MAX and one retry interval
    assert any("cancelled: it took longer than MIS_XFER_MAX = 60 s" in t for t in bench.texts)
    assert bench.service.mission.count == len(good.items)


def test_clients_refused_during_a_transfer_get_their_turns_in_order() -> None:
    bench = Bench()
    bench.service = MissionService(HOME, bench.texts.append, bench.missions.append, bench.current.append,
                                   params={"MIS_XFER_RETRY": 0.5, "MIS_XFER_TMO": 5.0, "MIS_XFER_MAX": 3.0})  # fmt: skip
    try:
        hostile = Contender(bench.client(66, 1), research_mission()[:3], 0.1, answers=False)
        first = Contender(bench.client(245, 190), research_mission()[:2], 0.25, next_us=1_000_000)
        second = Contender(bench.client(246, 190), research_mission()[:4], 0.25, next_us=1_100_000)
        contend(bench, [hostile, first, second], lambda: second.accepted_us is not None, 10.0)
        cut_us = 3_001_000
        assert hostile.acks[0] == (cut_us, d.MAV_MISSION_OPERATION_CANCELLED)
        assert first.accepted_us is not None and cut_us < first.accepted_us < second.accepted_us < cut_us + 500_000
        meanwhile = [result for t, result in hostile.acks[1:] if t <= second.accepted_us]
        assert meanwhile and set(meanwhile) == {d.MAV_MISSION_ERROR}  # the hostile queued behind them
        assert any("system 245 has the next turn" in t for t in bench.texts)
        assert bench.service.mission.count == 4
        contend(bench, [hostile], lambda: bench.service.busy, 0.2)  # and then it has its turn again
    finally:
        bench.close()


def test_a_new_count_from_the_same_client_restarts_its_upload(bench: Bench) -> None:
    items = research_mission()
    client = bench.client()
    client.mav.mission_count_send(1, 1, len(items), 0)
    bench.run_until(lambda: bool(client.of("MISSION_REQUEST_INT")), 1.0)
    client.send_item(items[0])
    bench.step(2)
    assert upload(bench, client, items[:2]).type == d.MAV_MISSION_ACCEPTED
    assert bench.service.mission.count == 2 and any("restarted" in t for t in bench.texts)


def test_a_cancelled_upload_changes_nothing(bench: Bench) -> None:
    items = research_mission()
    client = bench.client()
    upload(bench, client, items[:1])
    client.inbox.clear()
    client.mav.mission_count_send(1, 1, len(items), 0)
    bench.run_until(lambda: bool(client.of("MISSION_REQUEST_INT")), 1.0)
    client.mav.mission_ack_send(1, 1, d.MAV_MISSION_OPERATION_CANCELLED, 0)
    bench.step(2)
    assert not bench.service.busy and bench.service.mission.count == 1


def test_a_client_without_int_support_gets_float_requests(bench: Bench) -> None:
    client = bench.client()
    client.mav.mission_count_send(1, 1, 1, 0)
    bench.run_until(lambda: bool(client.of("MISSION_REQUEST_INT")), 1.0)
    client.mav.mission_ack_send(1, 1, d.MAV_MISSION_UNSUPPORTED, 0)  # what MAVSDK answers to the other kind
    bench.run_until(lambda: bool(client.of("MISSION_REQUEST")), 1.0)
    client.mav.mission_item_send(1, 1, 0, d.MAV_FRAME_MISSION, 20, 1, 1, 0, 0, 0, 0, 0, 0, 0, 0)
    bench.run_until(lambda: bool(client.of("MISSION_ACK")), 1.0)
    assert client.of("MISSION_ACK")[0].type == d.MAV_MISSION_ACCEPTED


def test_a_repeated_last_item_gets_the_final_ack_again(bench: Bench) -> None:
    items = research_mission()[:2]
    client = bench.client()
    upload(bench, client, items)
    client.inbox.clear()
    client.send_item(items[1])  # our ACK was "lost": the client sends its last item again
    bench.run_until(lambda: bool(client.of("MISSION_ACK")), 1.0)
    assert client.of("MISSION_ACK")[0].type == d.MAV_MISSION_ACCEPTED and len(bench.missions) == 1
    client.inbox.clear()
    client.send_item(items[0])  # anything else without an upload is an error
    bench.run_until(lambda: bool(client.of("MISSION_ACK")), 1.0)
    assert client.of("MISSION_ACK")[0].type == d.MAV_MISSION_ERROR


def test_too_many_items_is_no_space(bench: Bench) -> None:
    client = bench.client()
    client.mav.mission_count_send(1, 1, 5000, 0)
    bench.run_until(lambda: bool(client.of("MISSION_ACK")), 1.0)
    assert client.of("MISSION_ACK")[0].type == d.MAV_MISSION_NO_SPACE and not bench.service.busy


def test_partial_upload_is_unsupported(bench: Bench) -> None:
    client = bench.client()
    client.mav.mission_write_partial_list_send(1, 1, 0, 0, 0)
    bench.run_until(lambda: bool(client.of("MISSION_ACK")), 1.0)
    assert client.of("MISSION_ACK")[0].type == d.MAV_MISSION_UNSUPPORTED


# --- fence and rally ------------------------------------------------------------------------------
@pytest.mark.parametrize("mission_type", [d.MAV_MISSION_TYPE_FENCE, d.MAV_MISSION_TYPE_RALLY])
def test_fence_and_rally_are_empty_and_cannot_be_uploaded(bench: Bench, mission_type: int) -> None:
    client = bench.client()
    client.mav.mission_request_list_send(1, 1, mission_type)
    client.mav.mission_count_send(1, 1, 2, mission_type)
    client.mav.mission_count_send(1, 1, 0, mission_type)
    client.mav.mission_clear_all_send(1, 1, mission_type)
    bench.run_until(lambda: len(client.of("MISSION_ACK")) == 3 and bool(client.of("MISSION_COUNT")), 1.0)
    count = client.of("MISSION_COUNT")[0]
    assert (count.count, count.mission_type) == (0, mission_type)
    acks = [(a.type, a.mission_type) for a in client.of("MISSION_ACK")]
    assert acks == [(d.MAV_MISSION_UNSUPPORTED, mission_type), (d.MAV_MISSION_ACCEPTED, mission_type),
                    (d.MAV_MISSION_ACCEPTED, mission_type)]  # fmt: skip
    assert not bench.service.busy and not client.of("MISSION_REQUEST_INT")


# --- the other messages --------------------------------------------------------------------------
def test_non_mission_messages_are_not_consumed(bench: Bench) -> None:
    msg = d.MAVLink_heartbeat_message(6, 8, 0, 0, 0, 3)
    assert bench.service.handle(bench.link, msg) is False


def test_idle_pump_does_nothing(bench: Bench) -> None:
    client = bench.client()
    bench.step(3000)
    assert client.inbox == [] and bench.texts == []


def test_status_message_builders(bench: Bench) -> None:
    mav = bench.link.mav
    current = mission_current_message(mav, 2, 7, MissionState.ACTIVE, 1)
    assert (current.seq, current.total, current.mission_state, current.mission_mode) == (2, 7, MissionState.ACTIVE, 1)
    assert mission_current_message(mav, 0, 0, MissionState.NO_MISSION, 2).total == 65535
    assert mission_item_reached_message(mav, 4).seq == 4
    client = bench.client()
    client.mav.mission_request_list_send(1, 1, 0)  # teaches the link the client's address
    bench.step(2)
    mav.send(current)
    mav.send(mission_item_reached_message(mav, 4))
    bench.step()
    assert [m.get_type() for m in client.inbox[-2:]] == ["MISSION_CURRENT", "MISSION_ITEM_REACHED"]


def test_px4_mission_status() -> None:
    assert px4_mission_status(0, 0, True, False, -1) == MissionStatus(0, MissionState.NO_MISSION, 2)
    assert px4_mission_status(3, 0, False, False, -1) == MissionStatus(0, MissionState.NOT_STARTED, 2)
    assert px4_mission_status(3, 1, False, True, 0) == MissionStatus(1, MissionState.ACTIVE, 1)
    assert px4_mission_status(3, 1, False, False, 0) == MissionStatus(1, MissionState.PAUSED, 2)
    assert px4_mission_status(3, 2, True, True, 2) == MissionStatus(2, MissionState.COMPLETE, 1)
