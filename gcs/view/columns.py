"""The live view's Zenoh input as columns: every record of a put decoded at once (numpy), and the gaps counted. Pure.

At ``--speed max`` a vehicle puts 50 steps per key and put, 10,000 or more steps per
second; a Python object per record would cost the view more than the vehicle's own
step. So a payload becomes one numpy structured array (:data:`DTYPES`, the layouts of
:mod:`uavm_sitl.contracts.protocol.zenoh_schema`, little-endian, packed) and the view
hands whole columns to Rerun (``send_columns``).

Interface
---------
- :data:`DTYPES` -- kind -> numpy dtype of one record (the schema's struct layouts).
- :func:`records` ``(payload, kind)`` -> (seq0, structured array); ProtocolError if malformed.
- :class:`KeyCounter` -- one key's sequence numbers: ``add(seq0, count) -> bool``
  (False: seq went back, the vehicle restarted), ``received``, ``lost`` (records missing
  between the first one received and the last), ``first_seq``.
- :class:`ColumnBuffer` -- the records of one kind since the last take: ``add(array)``,
  ``take() -> array | None`` (concatenated, in arrival order).
- :func:`series_columns` ``(kind, array, uav_setpoint_g)`` -> (t, {name: column}): the
  :mod:`gcs.view.series` plots of those records (passivity: ``energy/E_obs_*``, ``pc/*``; wrench:
  ``contact/*``; state: ``uav_error/*`` against the latest set-point, and ``estimate/*`` when the
  estimate differs from the truth, i.e. with the sensed chain).
"""

from __future__ import annotations

from typing import Final

import numpy as np

from uavm_sitl.contracts.errors import ProtocolError
from uavm_sitl.contracts.protocol.zenoh_schema import HEADER, RECORD, STATE_FIELDS, Kind, decode_header

_WRENCH = np.dtype([("step", "<u8"), ("t", "<f8"), ("force", "<f8", (3,)), ("torque", "<f8", (3,))])
_PASSIVITY = np.dtype(
    [("step", "<u8"), ("t", "<f8"), ("E_obs_z", "<f8"), ("E_obs_w", "<f8"), ("D_z_pc", "<f8"), ("D_w_pc", "<f8"),
     ("port_energy_th", "<f8"), ("port_energy_uav", "<f8"), ("port_energy_m", "<f8"),
     ("port_energy_m_spring_damper", "<f8"), ("pc_z_active", "u1"), ("pc_w_active", "u1")]
)  # fmt: skip
#: One KinematicState: r_f (m, {g} ENU), quaternion (x, y, z, w of gR_f), v_g (m/s, {g}), w_f (rad/s, {f}), q_m (rad).
_KINEMATIC = np.dtype([("r_f", "<f8", (3,)), ("quat_xyzw", "<f8", (4,)), ("v_g", "<f8", (3,)), ("w_f", "<f8", (3,)),
                       ("q_m", "<f8", (6,))])  # fmt: skip
_STATE = np.dtype([("step", "<u8"), ("t", "<f8"), ("truth", _KINEMATIC), ("estimate", _KINEMATIC)])

DTYPES: Final[dict[Kind, np.dtype]] = {
    Kind.WRENCH: _WRENCH,
    Kind.COMMAND_WRENCH: _WRENCH,
    Kind.PASSIVITY: _PASSIVITY,
    Kind.STATE: _STATE,
}
for _kind, _dtype in DTYPES.items():  # the layouts are the schema's: a change there must show here
    assert _dtype.itemsize == RECORD[_kind].size, (_kind, _dtype.itemsize)
assert _KINEMATIC.itemsize == 8 * STATE_FIELDS


def records(payload: bytes, kind: Kind) -> tuple[int, np.ndarray]:
    """(seq0, the payload's records as one structured array); ProtocolError if malformed or of another kind."""
    header = decode_header(payload)
    if header.kind != kind:
        raise ProtocolError(f"payload kind {header.kind.name.lower()} received on a {kind.name.lower()} key")
    return header.seq0, np.frombuffer(payload, DTYPES[kind], count=header.count, offset=HEADER.size)


class KeyCounter:
    """Sequence numbers of one key in one boot of the vehicle."""

    def __init__(self) -> None:
        self.first_seq: int | None = None  # the first record this view received (it may join late)
        self.next_seq: int | None = None
        self.received = 0
        self.lost = 0  # records missing between the first received and the latest

    def add(self, seq0: int, count: int) -> bool:
        """Count ``count`` records from ``seq0``; False (nothing counted) when seq went back: a new boot."""
        if self.next_seq is not None and seq0 < self.next_seq:
            return False
        if self.first_seq is None:
            self.first_seq = seq0
        elif seq0 > self.next_seq:  # type: ignore[operator]
            self.lost += seq0 - self.next_seq  # type: ignore[operator]
        self.next_seq = seq0 + count
        self.received += count
        return True


class ColumnBuffer:
    """Records of one kind waiting for the next display tick."""

    def __init__(self) -> None:
        self._parts: list[np.ndarray] = []

    def add(self, array: np.ndarray) -> None:
        self._parts.append(array)

    def __len__(self) -> int:
        return sum(len(p) for p in self._parts)

    def take(self) -> np.ndarray | None:
        """Everything added since the last take, concatenated (None if nothing)."""
        parts, self._parts = self._parts, []
        if not parts:
            return None
        return parts[0] if len(parts) == 1 else np.concatenate(parts)


Columns = dict[str, np.ndarray]


def series_columns(kind: Kind, rows: np.ndarray, uav_setpoint_g: tuple[float, float, float] | None) -> tuple[np.ndarray, Columns]:
    """(t (N,), {series name: (N,) values}) of ``rows`` of ``kind`` (see the module)."""
    t = rows["t"]
    out: Columns = {}
    if kind is Kind.PASSIVITY:
        out = {"energy/E_obs_z": rows["E_obs_z"], "energy/E_obs_w": rows["E_obs_w"], "pc/D_z": rows["D_z_pc"],
               "pc/D_w": rows["D_w_pc"], "pc/z_active": rows["pc_z_active"].astype(float),
               "pc/w_active": rows["pc_w_active"].astype(float)}  # fmt: skip
    elif kind is Kind.WRENCH:
        force = rows["force"]
        out = {"contact/fx": force[:, 0], "contact/fy": force[:, 1], "contact/fz": force[:, 2],
               "contact/norm": np.linalg.norm(force, axis=1)}  # fmt: skip
    elif kind is Kind.STATE:
        truth, estimate = rows["truth"]["r_f"], rows["estimate"]["r_f"]
        if uav_setpoint_g is not None:
            error = truth - np.asarray(uav_setpoint_g)
            out = {"uav_error/x": error[:, 0], "uav_error/y": error[:, 1], "uav_error/z": error[:, 2],
                   "uav_error/norm": np.linalg.norm(error, axis=1)}  # fmt: skip
        if not np.array_equal(truth, estimate):
            for i, axis in enumerate("xyz"):
                out[f"estimate/{axis}/truth"] = truth[:, i]
                out[f"estimate/{axis}/estimate"] = estimate[:, i]
            out["estimate/error"] = np.linalg.norm(estimate - truth, axis=1)
    return t, out
