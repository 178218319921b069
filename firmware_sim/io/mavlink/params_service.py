"""The MAVLink parameter protocol over the whole registry, PX4-style.

- PARAM_REQUEST_LIST: every registry parameter, in registry order, with
  ``param_index`` its position and ``param_count`` the registry's size; queued
  and sent :data:`LIST_PER_STEP` per control step so a list never stalls the loop.
- PARAM_REQUEST_READ: by index (``param_index >= 0``) or by name (``-1``).
- PARAM_SET: validated by the registry and :mod:`.live_params`; answered with a
  PARAM_VALUE echo of the value now in force. A refused value (NaN, out of
  range, wrong type, start-only) leaves the value unchanged: the echo carries the
  current value and a STATUSTEXT says why. Unknown names get only the STATUSTEXT
  (there is no parameter to echo), as PX4 answers nothing.
- A refused value or an unknown name is also answered with PARAM_ERROR (common.xml,
  work in progress) *before* any echo: VALUE_OUT_OF_RANGE, READ_ONLY (fixed at start)
  or DOES_NOT_EXIST. MAVSDK 4 then reports that reason at once (ParamResult) instead
  of retrying on the unchanged echo and ending in TIMEOUT; clients that do not know
  the message ignore it. A wrong param_type gets no PARAM_ERROR (the bundled common.xml
  has no TYPE_MISMATCH): the echo's type says it. Checked in this order: unknown name,
  param_type, fixed at start (READ_ONLY, whatever the value), the value (NaN, Inf,
  fraction, out of range: VALUE_OUT_OF_RANGE).

Values travel PX4-style (int32 byte-wise) through :mod:`uavm_sitl.contracts.protocol.param_codec`
and exactly through :mod:`uavm_sitl.contracts.protocol.param_wire`.
"""

from __future__ import annotations

from collections import deque
from collections.abc import Callable
from typing import Any

from firmware_sim.core.vehicle import Vehicle
from firmware_sim.io.mavlink.link import MavlinkLink
from firmware_sim.io.mavlink.live_params import apply_live, start_only_reason
from uavm_sitl.contracts.errors import ParameterError
from uavm_sitl.contracts.params import PARAMETERS, ParamSet
from uavm_sitl.contracts.protocol.dialect import load_dialect
from uavm_sitl.contracts.protocol.param_codec import (
    MavParamType,
    decode_param,
    encode_param,
    mav_type_of,
    param_name,
)
from uavm_sitl.contracts.protocol.param_wire import received_raw_value, with_raw_value

_d = load_dialect()
#: PARAM_VALUE messages of a PARAM_REQUEST_LIST sent per control step (per link).
LIST_PER_STEP = 2

Notify = Callable[[str], None]  # sends a STATUSTEXT warning


class ParamsService:
    """Answers the parameter protocol for one vehicle; ``notify`` reports refusals."""

    def __init__(self, params: ParamSet, vehicle: Vehicle, notify: Notify) -> None:
        self.params = params
        self.vehicle = vehicle
        self._notify = notify
        self._names = list(PARAMETERS)
        self._index = {name: i for i, name in enumerate(self._names)}
        self._pending: dict[int, tuple[MavlinkLink, deque[int]]] = {}

    @property
    def count(self) -> int:
        """Number of parameters (PARAM_VALUE.param_count)."""
        return len(self._names)

    def handle(self, link: MavlinkLink, msg: Any) -> bool:
        """Handle ``msg`` if it belongs to the parameter protocol; True when it did."""
        kind = msg.get_type()
        if kind == "PARAM_REQUEST_LIST":
            self._pending[id(link)] = (link, deque(range(self.count)))
        elif kind == "PARAM_REQUEST_READ":
            self._read(link, msg)
        elif kind == "PARAM_SET":
            self._set(link, msg)
        else:
            return False
        return True

    def pump(self) -> None:
        """Send the next queued PARAM_VALUEs of running list requests (call once per step)."""
        for key, (link, queue) in list(self._pending.items()):
            for _ in range(min(LIST_PER_STEP, len(queue))):
                self.send_value(link, self._names[queue.popleft()])
            if not queue:
                del self._pending[key]

    def send_value(self, link: MavlinkLink, name: str) -> None:
        """PARAM_VALUE of ``name`` with its current value, exact bytes."""
        wire = encode_param(PARAMETERS[name], self.params[name])
        msg = link.mav.param_value_encode(wire.param_id, wire.value, int(wire.type), self.count, self._index[name])
        link.mav.send(with_raw_value(msg, wire.raw))

    def _read(self, link: MavlinkLink, msg: Any) -> None:
        index = int(msg.param_index)
        if index >= 0:
            if index >= self.count:
                self._notify(f"param index {index} out of range 0..{self.count - 1}")
                self._send_error(link, msg, "", index, _d.MAV_PARAM_ERROR_DOES_NOT_EXIST)
                return
            self.send_value(link, self._names[index])
            return
        name = param_name(msg.param_id)
        if name not in self._index:
            self._notify(f"unknown parameter {name!r}")
            self._send_error(link, msg, name, -1, _d.MAV_PARAM_ERROR_DOES_NOT_EXIST)
            return
        self.send_value(link, name)

    def _set(self, link: MavlinkLink, msg: Any) -> None:
        name = param_name(msg.param_id)
        spec = PARAMETERS.get(name)
        if spec is None:
            self._notify(f"unknown parameter {name!r}")
            self._send_error(link, msg, name, -1, _d.MAV_PARAM_ERROR_DOES_NOT_EXIST)
            return
        mav_type, expected = int(msg.param_type), mav_type_of(spec)
        if mav_type != expected:  # no PARAM_ERROR (this dialect has no TYPE_MISMATCH): the echo's type tells the client
            self._notify(f"param refused: {name} is {expected.name}, got param_type {_type_label(mav_type)}")
            self.send_value(link, name)
            return
        read_only = start_only_reason(name)
        try:
            if read_only is not None:  # before the value: any value is refused, NaN included
                raise ParameterError(read_only)
            apply_live(self.params, self.vehicle, name, decode_param(spec, received_raw_value(msg), mav_type))
        except ParameterError as exc:
            self._notify(f"param refused: {exc}")
            code = _d.MAV_PARAM_ERROR_READ_ONLY if read_only is not None else _d.MAV_PARAM_ERROR_VALUE_OUT_OF_RANGE
            self._send_error(link, msg, name, -1, code)
        self.send_value(link, name)

    @staticmethod
    def _send_error(link: MavlinkLink, request: Any, name: str, index: int, error: int) -> None:
        """PARAM_ERROR to the sender of ``request``: by name (index -1) or by index."""
        link.mav.param_error_send(request.get_srcSystem(), request.get_srcComponent(), name.encode(), index, error)


def _type_label(mav_type: int) -> str:
    try:
        return MavParamType(mav_type).name
    except ValueError:
        return str(mav_type)
