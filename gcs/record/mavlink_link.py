"""The recorder's MAVLink side: the connection and the thread that reads it.

Interface
---------
- :func:`open_mavlink` ``(url) -> connection``: pymavlink with the UAV-M dialect, system
  RECORDER_SYSID / component RECORDER_COMPID, a receive buffer of UDP_RECEIVE_BUFFER bytes;
  UavmError if it cannot bind.
- :class:`MavlinkReader` ``(conn, inbox, keepalive)`` -- a daemon thread: every message into the inbox
  (``_MAV`` items; errors as ``_NOTE``), ``heard`` (system id -> monotonic s of its latest
  message), ``send(action)`` (run on the reading thread, the link's only user), ``stop()``;
  with ``keepalive`` (a link the recorder opens: udpout://, tcpout://) a GENERIC heartbeat once
  per wall second, so the vehicle learns where to send (:func:`gcs.endpoints.send_keepalive`).
"""

from __future__ import annotations

import queue
import socket
import threading
import time
from collections.abc import Callable
from typing import Any

from gcs.endpoints import KEEPALIVE_S, send_keepalive
from gcs.record.inbox import _MAV, _NOTE, Inbox
from uavm_sitl.contracts.errors import UavmError

UDP_RECEIVE_BUFFER = 8 << 20  # bytes: room for seconds of telemetry at --speed max while the writer is busy
RECORDER_SYSID, RECORDER_COMPID = 255, 190


class MavlinkReader(threading.Thread):
    """Receives every MAVLink message on the connection; sends what :meth:`send` queued (the link's only user)."""

    def __init__(self, conn: Any, inbox: Inbox, keepalive: bool = False) -> None:
        super().__init__(name="uavm-record-mavlink", daemon=True)
        self.conn, self.inbox, self.keepalive = conn, inbox, keepalive
        self._last_keepalive = -KEEPALIVE_S
        self.stopping = threading.Event()
        #: system id -> monotonic s of its latest message *received* (the writer may lag behind under load)
        self.heard: dict[int, float] = {}
        self._outgoing: queue.Queue[Callable[[Any], None]] = queue.Queue()

    def send(self, action: Callable[[Any], None]) -> None:
        self._outgoing.put(action)

    def run(self) -> None:
        conn, put = self.conn, self.inbox.put
        while not self.stopping.is_set():
            if self.keepalive and time.monotonic() - self._last_keepalive >= KEEPALIVE_S:
                self._last_keepalive = time.monotonic()
                self._outgoing.put(send_keepalive)
            while not self._outgoing.empty():  # before reading: on udpout the vehicle answers what we sent
                try:
                    self._outgoing.get_nowait()(conn)
                except OSError as exc:
                    put((_NOTE, f"mavlink: cannot send: {exc}", True))
            try:
                msg = conn.recv_match(blocking=True, timeout=0.1)
            except OSError as exc:  # e.g. ICMP port unreachable after a send
                put((_NOTE, f"mavlink: {exc}", True))
                continue
            if msg is not None and msg.get_type() != "BAD_DATA":
                self.heard[msg.get_srcSystem()] = time.monotonic()
                put((_MAV, time.time_ns(), msg))

    def stop(self) -> None:
        self.stopping.set()
        self.join(timeout=2.0)


def open_mavlink(url: str) -> Any:
    """A pymavlink connection on ``url`` with the UAV-M dialect and a large receive buffer; UavmError if it cannot bind."""
    from pymavlink import mavutil

    from uavm_sitl.contracts.protocol.dialect import install_for_mavutil

    mavutil.set_dialect(install_for_mavutil())
    try:
        conn = mavutil.mavlink_connection(url, source_system=RECORDER_SYSID, source_component=RECORDER_COMPID)
    except OSError as exc:
        raise UavmError(f"cannot open {url}: {exc}") from None
    port = getattr(conn, "port", None)
    if isinstance(port, socket.socket):
        try:
            port.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, UDP_RECEIVE_BUFFER)
        except OSError:
            pass  # the default buffer still works, with less slack
    return conn
