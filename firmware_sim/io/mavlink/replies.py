"""Stateless replies: TIMESYNC and the FILE_TRANSFER_PROTOCOL NAK.

- TIMESYNC with ``tc1 == 0`` is a request: answered with ``tc1`` = the vehicle's
  simulation time (ns) and ``ts1`` echoed, as PX4 does. Replies (``tc1 != 0``)
  are ignored.
- FILE_TRANSFER_PROTOCOL: this vehicle has no MAVLink FTP server. Every request
  gets a NAK (opcode 129) with ``req_opcode`` echoed and the error in data[0]:
  FileNotFound for opening/listing requests, UnknownCommand otherwise, so
  MAVProxy gives up on the parameter file at once and uses the parameter protocol.
"""

from __future__ import annotations

from typing import Any

from uavm_sitl.contracts.protocol.dialect import load_dialect

_d = load_dialect()
#: The requests that name a file or directory (answered FileNotFound)
_FILE_OPCODES = frozenset({_d.MAV_FTP_OPCODE_LISTDIRECTORY, _d.MAV_FTP_OPCODE_OPENFILERO, _d.MAV_FTP_OPCODE_CREATEFILE,
                           _d.MAV_FTP_OPCODE_OPENFILEWO, _d.MAV_FTP_OPCODE_CALCFILECRC})  # fmt: skip
_FTP_HEADER_LEN = 12


def answer_timesync(mav: Any, msg: Any, now_ns: int) -> None:
    """Answer a TIMESYNC request (``tc1 == 0``) with the simulation time in ns."""
    if msg.tc1 == 0:
        mav.timesync_send(now_ns, msg.ts1)


def ftp_nak_payload(request: bytes | list[int]) -> list[int]:
    """The 251-byte FTP payload of a NAK for ``request`` (a received FTP payload)."""
    req = bytes(request[:_FTP_HEADER_LEN]).ljust(_FTP_HEADER_LEN, b"\0")
    seq = (req[0] | (req[1] << 8)) + 1
    session, req_opcode = req[2], req[3]
    error = _d.MAV_FTP_ERR_FILENOTFOUND if req_opcode in _FILE_OPCODES else _d.MAV_FTP_ERR_UNKNOWNCOMMAND
    header = [seq & 0xFF, (seq >> 8) & 0xFF, session, _d.MAV_FTP_OPCODE_NAK, 1, req_opcode, 0, 0, 0, 0, 0, 0]
    payload = header + [error]
    return payload + [0] * (251 - len(payload))


def answer_ftp(mav: Any, msg: Any) -> None:
    """NAK one FILE_TRANSFER_PROTOCOL request, addressed back to its sender."""
    payload = ftp_nak_payload(list(msg.payload))
    mav.file_transfer_protocol_send(0, msg.get_srcSystem(), msg.get_srcComponent(), payload)
