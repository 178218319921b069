"""The MAVLink mission protocol, PX4-style: upload, download, clear, set current.

One transaction at a time per vehicle, whichever link it comes on (PX4 keeps one
transfer across its MAVLink instances), and for at most MIS_XFER_MAX s of simulation
time from its first message, restarts by the same client included (see *Turns* below).
Mission type MISSION (0) is stored; FENCE and
RALLY hold nothing here: their download is an empty list (MISSION_COUNT 0), clearing
them or uploading an empty list is ACCEPTED, uploading items is answered
MAV_MISSION_UNSUPPORTED (each MISSION_ACK carries the request's mission type).

- Upload: MISSION_COUNT -> MISSION_REQUEST_INT for seq 0..n-1 (MISSION_REQUEST after a
  client refused the INT request with MAV_MISSION_UNSUPPORTED, as PX4) -> MISSION_ACK.
  Each item is checked as it arrives (:func:`~firmware_sim.core.flight.mission.parse_item`);
  the first bad one ends the upload with its MAV_MISSION_RESULT and a STATUSTEXT. The
  whole list is validated again at the end; only then is the stored mission replaced
  (and ``on_mission`` called): bad input changes nothing. MISSION_ITEM (float) is
  accepted too: lat/lon in degrees, local x/y and the end-effector item's x/y in metres
  (stored in MISSION_ITEM_INT's integer encoding, so float32 coordinates lose
  precision -- the reason MAVLink deprecated it). A missing item is requested again
  every MIS_XFER_RETRY s of simulation time; after MIS_XFER_TMO s without a message
  from the client the upload is aborted (STATUSTEXT, MISSION_ACK OPERATION_CANCELLED).
  MISSION_COUNT count 0 clears the mission, as PX4. A new MISSION_COUNT from the same
  client restarts its upload; from another client it is answered MAV_MISSION_ERROR and
  the running transfer goes on, as PX4's ``handle_mission_count`` does.
- Download: MISSION_REQUEST_LIST -> MISSION_COUNT; MISSION_REQUEST_INT -> MISSION_ITEM_INT
  and MISSION_REQUEST -> MISSION_ITEM (as PX4), any requested seq in range (MAVProxy asks
  for several at once). The items are returned exactly as uploaded (including their
  ``current`` flag; PX4 instead marks its current item). The client's final
  MISSION_ACK is optional (MAVProxy sends none): the download ends with the last item.
  Requests for stored items are answered when no transfer runs too (late retries).
- MISSION_CLEAR_ALL -> MISSION_ACK (DENIED while an upload runs). MISSION_SET_CURRENT ->
  ``on_set_current(seq)`` and a MISSION_CURRENT echo (also when refused, with the
  unchanged seq, as the message's definition asks). MISSION_WRITE_PARTIAL_LIST ->
  MAV_MISSION_UNSUPPORTED (PX4 does not implement it either).

Turns: a client (link, system, component) refused because another one's transfer runs
is put in line (at most :data:`MAX_WAITING`). A transfer that lasts MIS_XFER_MAX is
cancelled (STATUSTEXT, MISSION_ACK OPERATION_CANCELLED to its client; mission unchanged),
and when any transfer ends, the first client in line has the next turn for MIS_XFER_TMO:
only it may start one meanwhile (the others are refused with MAV_MISSION_ERROR and queue
up), then the turn passes on. So a client that keeps re-sending MISSION_COUNT (which
restarts its own upload and would hold the transfer for ever) cannot keep anyone else out
for longer than MIS_XFER_MAX plus the other's own retry interval. A client in line waits
at most for the running transfer and MIS_XFER_MAX or MIS_XFER_TMO for each client ahead
of it (at most MAX_WAITING): many system ids can slow it, none can lock it out.

Missions live in memory only: they are lost when the process stops.

Times are simulation time: :meth:`MissionService.pump` (every control step) passes
``now_us``; :meth:`MissionService.handle` uses the latest one (at most one step old).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any

from firmware_sim.core.flight.mission import (
    EMPTY_MISSION,
    MISSION_TYPE_MISSION,
    MavCmd,
    Mission,
    MissionItem,
    MissionRejected,
    parse_item,
    validate_mission,
    xy_scale,
)
from firmware_sim.io.mavlink.link import MavlinkLink
from uavm_sitl.contracts.errors import ProtocolError
from uavm_sitl.contracts.geodesy import Home
from uavm_sitl.contracts.params import PARAMETERS
from uavm_sitl.contracts.protocol.enums import MavMissionResult, MavMissionType, MissionMode, MissionState
from uavm_sitl.contracts.protocol.mission_items import INT32_MAX, INT32_MIN, MAX_ITEMS

UINT16_MAX = 65535

_R = MavMissionResult
_EMPTY_TYPES = frozenset({MavMissionType.FENCE, MavMissionType.RALLY})
_US = 1_000_000
#: Commands whose x/y carry nothing (a non-finite float there is stored as 0).
_XY_UNUSED = frozenset({MavCmd.NAV_RETURN_TO_LAUNCH, MavCmd.DO_CHANGE_SPEED, MavCmd.NAV_TAKEOFF})
#: Commands for which NaN x/y in a float MISSION_ITEM mean "here" (stored as INT32_MAX).
_XY_HERE = frozenset({MavCmd.NAV_LAND, MavCmd.NAV_LOITER_TIME})

Partner = tuple[int, int, int]  # (id of the link, system, component)
#: Clients remembered in line for a turn (the first comes first once the transfer ends).
MAX_WAITING = 16


@dataclass(frozen=True)
class MissionStatus:
    """What MISSION_CURRENT reports: current seq, MISSION_STATE and mission mode (1 in AUTO.MISSION, 2 not)."""

    seq: int
    state: int
    mode: int


def mission_current_message(mav: Any, seq: int, total: int, mission_state: int, mission_mode: int) -> Any:
    """MISSION_CURRENT with PX4's extension fields: ``total`` items (0 is sent as UINT16_MAX, "no mission")."""
    return mav.mission_current_encode(seq, total if total > 0 else UINT16_MAX, mission_state, mission_mode)


def mission_item_reached_message(mav: Any, seq: int) -> Any:
    """MISSION_ITEM_REACHED of item ``seq``."""
    return mav.mission_item_reached_encode(seq)


def px4_mission_status(count: int, current_seq: int, finished: bool, in_mission_mode: bool, last_reached: int) -> MissionStatus:
    """MISSION_CURRENT's fields as PX4 derives them (mavlink_mission.cpp, update_mission_state)."""
    mode = MissionMode.ACTIVE if in_mission_mode else MissionMode.SUSPENDED
    if count == 0:
        state = MissionState.NO_MISSION
    elif finished:
        state = MissionState.COMPLETE
    elif in_mission_mode:
        state = MissionState.ACTIVE
    elif last_reached >= 0:
        state = MissionState.PAUSED
    else:
        state = MissionState.NOT_STARTED
    return MissionStatus(current_seq, state, mode)


@dataclass
class _Upload:
    link: MavlinkLink
    partner: Partner
    count: int
    last_sent_us: int
    last_recv_us: int
    items: list[MissionItem]
    int_mode: bool = True  # MISSION_REQUEST_INT, else MISSION_REQUEST
    started_us: int = 0  # the partner's first message of this transfer (restarts keep it): MIS_XFER_MAX counts from here

    @property
    def next_seq(self) -> int:
        return len(self.items)


@dataclass
class _Download:
    link: MavlinkLink
    partner: Partner
    count: int
    last_recv_us: int
    started_us: int = 0


class MissionService:
    """The mission protocol of one vehicle; ``notify`` sends a STATUSTEXT (refusals, aborts).

    ``on_mission`` is called with each newly accepted mission (an empty one after a clear);
    raising ProtocolError there refuses it (MISSION_ACK DENIED, nothing stored).
    ``on_set_current`` gets the seq of a MISSION_SET_CURRENT in range (ProtocolError refuses).
    ``params`` supplies MIS_XFER_RETRY, MIS_XFER_TMO and MIS_XFER_MAX (read as a transfer
    runs; default, also for any missing: the registry's defaults). ``status`` gives the
    MISSION_CURRENT fields of the echo (default: the service's own idea -- the set seq,
    NOT_STARTED, mode unknown).
    """

    def __init__(
        self,
        home: Home,
        notify: Callable[[str], None],
        on_mission: Callable[[Mission], None],
        on_set_current: Callable[[int], None],
        *,
        params: Mapping[str, float] | None = None,
        status: Callable[[], MissionStatus] | None = None,
    ) -> None:
        self.home = home
        self.mission: Mission = EMPTY_MISSION
        self._notify = notify
        self._on_mission = on_mission
        self._on_set_current = on_set_current
        self._params = params
        self._status = status
        self._current_seq = 0
        self._now_us = 0
        self._transfer: _Upload | _Download | None = None
        self._waiting: list[Partner] = []  # refused while another's transfer ran, in order
        self._turn: tuple[Partner, int] | None = None  # who alone may start a transfer, until when (us)
        self._last_upload: tuple[Partner, int, int] | None = None  # partner, count, result: re-ACK a repeated last item
        self._handlers: dict[str, Callable[[MavlinkLink, Any], None]] = {
            "MISSION_COUNT": self._count,
            "MISSION_ITEM_INT": self._item,
            "MISSION_ITEM": self._item,
            "MISSION_REQUEST_LIST": self._request_list,
            "MISSION_REQUEST_INT": self._request,
            "MISSION_REQUEST": self._request,
            "MISSION_ACK": self._ack,
            "MISSION_CLEAR_ALL": self._clear_all,
            "MISSION_SET_CURRENT": self._set_current,
            "MISSION_WRITE_PARTIAL_LIST": self._partial_list,
        }

    @property
    def busy(self) -> bool:
        """A transfer is in progress."""
        return self._transfer is not None

    def handle(self, link: MavlinkLink, msg: Any) -> bool:
        """Handle ``msg`` if it belongs to the mission protocol; True when it did."""
        handler = self._handlers.get(msg.get_type())
        if handler is None:
            return False
        handler(link, msg)
        return True

    def pump(self, now_us: int) -> None:
        """Retries and timeouts of the running transfer (call every control step; nothing to do when idle)."""
        self._now_us = now_us
        transfer = self._transfer
        if transfer is None:
            if self._turn is not None and now_us >= self._turn[1]:
                self._pass_turn()  # its client did not come: the next in line
            return
        timeout_us, retry_us, longest_us = self._timing()
        if now_us - transfer.started_us >= longest_us:
            self._end_transfer()
            kind = "upload" if isinstance(transfer, _Upload) else "download"
            self._notify(f"Mission {kind} by system {transfer.partner[1]} cancelled: it took longer than "
                         f"MIS_XFER_MAX = {longest_us / _US:g} s; mission unchanged")  # fmt: skip
            self._send_ack(transfer.link, transfer.partner, _R.OPERATION_CANCELLED, MISSION_TYPE_MISSION)
            return
        if now_us - transfer.last_recv_us >= timeout_us:
            self._end_transfer()
            if isinstance(transfer, _Upload):
                self._notify(f"Mission upload timed out waiting for item {transfer.next_seq} of {transfer.count}; mission unchanged")
                self._send_ack(transfer.link, transfer.partner, _R.OPERATION_CANCELLED, MISSION_TYPE_MISSION)
            else:
                self._notify("Mission download timed out")
            return
        if isinstance(transfer, _Upload) and now_us - transfer.last_sent_us >= retry_us:
            self._send_request(transfer)

    # --- turns -------------------------------------------------------------------------------
    def _may_start(self, partner: Partner, kind: str) -> bool:
        """Whether ``partner`` may start a transfer now; if not it is told why (a STATUSTEXT) and put in line."""
        transfer = self._transfer
        if transfer is not None and transfer.partner != partner:
            self._notify(f"Mission {kind} refused: another transfer is in progress")
        elif transfer is None and self._turn is not None and self._turn[0] != partner:
            self._notify(f"Mission {kind} refused: system {self._turn[0][1]} has the next turn")
        else:
            if transfer is None and self._turn is not None:
                self._turn = None  # its turn, taken
            if partner in self._waiting:
                self._waiting.remove(partner)
            return True
        if partner not in self._waiting and len(self._waiting) < MAX_WAITING:
            self._waiting.append(partner)
        return False

    def _end_transfer(self) -> None:
        """The running transfer is over: the first client in line has the next turn."""
        self._transfer = None
        self._pass_turn()

    def _pass_turn(self) -> None:
        self._turn = None
        if self._waiting:
            timeout_us = self._timing()[0]
            self._turn = (self._waiting.pop(0), self._now_us + timeout_us)

    # --- upload ------------------------------------------------------------------------------
    def _count(self, link: MavlinkLink, msg: Any) -> None:
        partner = _partner(link, msg)
        mission_type = _mission_type(msg)
        count = int(msg.count)
        if mission_type in _EMPTY_TYPES:
            result = _R.ACCEPTED if count == 0 else _R.UNSUPPORTED
            if result != _R.ACCEPTED:
                self._notify(f"Mission type {mission_type} (fence/rally) not supported")
            self._send_ack(link, partner, result, mission_type)
            return
        if mission_type != MISSION_TYPE_MISSION:
            self._send_ack(link, partner, _R.INVALID, mission_type)
            return
        if not self._may_start(partner, "upload"):
            self._send_ack(link, partner, _R.ERROR, mission_type)
            return
        transfer = self._transfer
        if isinstance(transfer, _Upload):
            transfer.last_recv_us = self._now_us
            if transfer.next_seq == 0 and transfer.count == count:  # our first request was lost
                self._send_request(transfer)
                return
            self._notify("Mission upload restarted by the client")
        started_us = self._now_us if transfer is None else transfer.started_us  # a restart does not restart the bound
        if count > MAX_ITEMS or count == 0:
            if transfer is not None:
                self._end_transfer()
            if count == 0:
                self._accept(link, partner, EMPTY_MISSION)
                return
            self._send_ack(link, partner, _R.NO_SPACE, mission_type)
            self._notify(f"Mission refused: {count} items, at most {MAX_ITEMS}")
            return
        self._transfer = _Upload(link, partner, count, self._now_us, self._now_us, [], started_us=started_us)
        self._send_request(self._transfer)

    def _item(self, link: MavlinkLink, msg: Any) -> None:
        partner = _partner(link, msg)
        transfer = self._transfer
        seq = int(msg.seq)
        if not isinstance(transfer, _Upload) or transfer.partner != partner:
            last = self._last_upload
            if transfer is None and last is not None and last[0] == partner and seq == last[1] - 1:
                self._send_ack(link, partner, last[2], MISSION_TYPE_MISSION)  # our final ACK was lost
                return
            self._notify("Mission item ignored: no upload in progress from this client")
            self._send_ack(link, partner, _R.ERROR, _mission_type(msg))
            return
        transfer.last_recv_us = self._now_us
        if seq != transfer.next_seq:
            return  # a duplicate or out of order: the retry asks for the expected one again
        try:
            raw = _raw_item(msg)
            item = parse_item(raw, self.home)
        except MissionRejected as exc:
            self._reject(transfer, exc)
            return
        transfer.items.append(item)
        if transfer.next_seq < transfer.count:
            self._send_request(transfer)
            return
        self._end_transfer()
        try:
            mission = validate_mission(transfer.items, self.home)  # the whole list, once more
        except MissionRejected as exc:
            self._reject(transfer, exc)
            return
        self._accept(link, partner, mission)

    def _accept(self, link: MavlinkLink, partner: Partner, mission: Mission) -> None:
        """Store ``mission`` if ``on_mission`` agrees; ACK either way."""
        try:
            self._on_mission(mission)
        except ProtocolError as exc:
            self._notify(f"Mission refused: {exc}")
            result = _R.DENIED
        else:
            self.mission = mission
            self._current_seq = mission.start_seq
            result = _R.ACCEPTED
        self._last_upload = (partner, mission.count, int(result))
        self._send_ack(link, partner, result, MISSION_TYPE_MISSION)

    def _reject(self, transfer: _Upload, exc: MissionRejected) -> None:
        self._end_transfer()
        self._last_upload = (transfer.partner, transfer.count, exc.result)
        self._notify(f"Mission rejected: {exc}")
        self._send_ack(transfer.link, transfer.partner, exc.result, MISSION_TYPE_MISSION)

    def _send_request(self, transfer: _Upload) -> None:
        transfer.last_sent_us = self._now_us
        send = transfer.link.mav.mission_request_int_send if transfer.int_mode else transfer.link.mav.mission_request_send
        send(transfer.partner[1], transfer.partner[2], transfer.next_seq, MISSION_TYPE_MISSION)

    # --- download ----------------------------------------------------------------------------
    def _request_list(self, link: MavlinkLink, msg: Any) -> None:
        partner = _partner(link, msg)
        mission_type = _mission_type(msg)
        if mission_type in _EMPTY_TYPES:
            link.mav.mission_count_send(partner[1], partner[2], 0, mission_type)
            return
        if mission_type != MISSION_TYPE_MISSION:
            self._send_ack(link, partner, _R.INVALID, mission_type)
            return
        transfer = self._transfer
        if isinstance(transfer, _Upload) and transfer.partner == partner:
            self._notify("Mission download refused: your upload is in progress")
            return
        if not self._may_start(partner, "download"):
            return
        count = self.mission.count
        started_us = self._now_us if transfer is None else transfer.started_us  # a restart does not restart the bound
        if count:
            self._transfer = _Download(link, partner, count, self._now_us, started_us)
        elif transfer is not None:
            self._end_transfer()
        link.mav.mission_count_send(partner[1], partner[2], count, MISSION_TYPE_MISSION)

    def _request(self, link: MavlinkLink, msg: Any) -> None:
        partner = _partner(link, msg)
        mission_type = _mission_type(msg)
        seq = int(msg.seq)
        transfer = self._transfer
        if isinstance(transfer, _Upload):
            if transfer.partner != partner:
                self._notify("Mission request ignored: an upload is in progress")
            return
        downloading = isinstance(transfer, _Download) and transfer.partner == partner
        if mission_type != MISSION_TYPE_MISSION or not 0 <= seq < self.mission.count:
            self._notify(f"Mission request for item {seq} refused: not in the mission (type {mission_type})")
            self._send_ack(link, partner, _R.ERROR if downloading else _R.INVALID_SEQUENCE, mission_type)
            if downloading:
                self._end_transfer()
            return
        self._send_item(link, partner, self.mission.items[seq], int_form=msg.get_type() == "MISSION_REQUEST_INT")
        if isinstance(transfer, _Download) and downloading:
            transfer.last_recv_us = self._now_us
            if seq == transfer.count - 1:
                self._end_transfer()  # the closing MISSION_ACK is optional

    def _send_item(self, link: MavlinkLink, partner: Partner, item: MissionItem, int_form: bool) -> None:
        seq, frame, command, current, autocontinue, p1, p2, p3, p4, x, y, z, mission_type = item.raw
        if int_form:
            link.mav.mission_item_int_send(
                partner[1], partner[2], seq, frame, command, current, autocontinue, p1, p2, p3, p4, x, y, z, mission_type
            )
            return
        scale = xy_scale(frame, command)
        link.mav.mission_item_send(
            partner[1], partner[2], seq, frame, command, current, autocontinue, p1, p2, p3, p4, x / scale, y / scale, z, mission_type
        )

    # --- the rest ------------------------------------------------------------------------------
    def _ack(self, link: MavlinkLink, msg: Any) -> None:
        partner = _partner(link, msg)
        transfer = self._transfer
        if transfer is None or transfer.partner != partner:
            return
        if isinstance(transfer, _Download):
            self._end_transfer()  # accepted or not, the client is done
        elif int(msg.type) == _R.OPERATION_CANCELLED:
            self._end_transfer()
            self._notify("Mission upload cancelled by the client; mission unchanged")
        elif int(msg.type) == _R.UNSUPPORTED:  # the client cannot answer that request kind: try the other (PX4)
            transfer.int_mode = not transfer.int_mode
            transfer.last_recv_us = self._now_us
            self._send_request(transfer)

    def _clear_all(self, link: MavlinkLink, msg: Any) -> None:
        partner = _partner(link, msg)
        mission_type = _mission_type(msg)
        if mission_type in _EMPTY_TYPES:
            self._send_ack(link, partner, _R.ACCEPTED, mission_type)
            return
        if mission_type not in (MISSION_TYPE_MISSION, MavMissionType.ALL):
            self._send_ack(link, partner, _R.INVALID, mission_type)
            return
        if isinstance(self._transfer, _Upload):
            self._notify("Mission clear refused: an upload is in progress")
            self._send_ack(link, partner, _R.DENIED, mission_type)
            return
        if self._transfer is not None:  # a download: the list it reads is going
            self._end_transfer()
        try:
            self._on_mission(EMPTY_MISSION)
        except ProtocolError as exc:
            self._notify(f"Mission clear refused: {exc}")
            self._send_ack(link, partner, _R.DENIED, mission_type)
            return
        self.mission = EMPTY_MISSION
        self._current_seq = 0
        self._send_ack(link, partner, _R.ACCEPTED, mission_type)

    def _set_current(self, link: MavlinkLink, msg: Any) -> None:
        seq = int(msg.seq)
        if not 0 <= seq < self.mission.count:
            self._notify(f"Mission set current {seq} refused: not in the mission ({self.mission.count} items)")
        else:
            try:
                self._on_set_current(seq)
            except ProtocolError as exc:
                self._notify(f"Mission set current {seq} refused: {exc}")
            else:
                self._current_seq = seq
        status = self._current_status()
        link.mav.send(mission_current_message(link.mav, status.seq, self.mission.count, status.state, status.mode))

    def _current_status(self) -> MissionStatus:
        if self._status is not None:
            return self._status()
        state = MissionState.NO_MISSION if self.mission.count == 0 else MissionState.NOT_STARTED
        return MissionStatus(self._current_seq, state, MissionMode.UNKNOWN)

    def _partial_list(self, link: MavlinkLink, msg: Any) -> None:
        self._notify("Mission partial upload (MISSION_WRITE_PARTIAL_LIST) not supported: upload the whole mission")
        self._send_ack(link, _partner(link, msg), _R.UNSUPPORTED, _mission_type(msg))

    def _send_ack(self, link: MavlinkLink, partner: Partner, result: int, mission_type: int) -> None:
        link.mav.mission_ack_send(partner[1], partner[2], int(result), mission_type)

    def _timing(self) -> tuple[int, int, int]:
        """(timeout, retry interval, longest transfer) in us of simulation time."""
        values = self._params if self._params is not None else _DEFAULTS
        timeout, retry, longest = (round((values[name] if name in values else _DEFAULTS[name]) * _US) for name in _TIMING)
        return timeout, retry, longest


_TIMING = ("MIS_XFER_TMO", "MIS_XFER_RETRY", "MIS_XFER_MAX")
_DEFAULTS = {name: PARAMETERS[name].default for name in _TIMING}


def _partner(link: MavlinkLink, msg: Any) -> Partner:
    return (id(link), msg.get_srcSystem(), msg.get_srcComponent())


def _mission_type(msg: Any) -> int:
    return int(getattr(msg, "mission_type", MISSION_TYPE_MISSION) or 0)


def _raw_item(msg: Any) -> MissionItem:
    """The MissionItem (raw fields, MISSION_ITEM_INT encoding) of a MISSION_ITEM_INT or MISSION_ITEM."""
    frame, command, seq = int(msg.frame), int(msg.command), int(msg.seq)
    if msg.get_type() == "MISSION_ITEM_INT":
        x, y = int(msg.x), int(msg.y)
    else:
        scale = xy_scale(frame, command)
        x = _int_of(msg.x * scale if math.isfinite(msg.x) else msg.x, seq, command, _R.INVALID_PARAM5_X)
        y = _int_of(msg.y * scale if math.isfinite(msg.y) else msg.y, seq, command, _R.INVALID_PARAM6_Y)
    return MissionItem(
        seq, frame, command, int(msg.current), int(msg.autocontinue),
        float(msg.param1), float(msg.param2), float(msg.param3), float(msg.param4), x, y, float(msg.z), _mission_type(msg),
    )  # fmt: skip


def _int_of(value: float, seq: int, command: int, result: MavMissionResult) -> int:
    """A float x/y scaled to MISSION_ITEM_INT's int32; non-finite only where unused (0) or meaning "here"."""
    if not math.isfinite(value):
        if command in _XY_UNUSED:
            return 0
        if command in _XY_HERE:
            return INT32_MAX
        raise MissionRejected(result, seq, f"coordinate {value!r} is not finite")
    rounded = round(value)
    if not INT32_MIN <= rounded <= INT32_MAX:
        raise MissionRejected(result, seq, f"coordinate {value!r} out of range")
    return rounded
