"""Where ``uavm-gcs view`` sends its recording: the native Rerun viewer, or the web viewer for a browser.

Interface
---------
- :func:`import_rerun` -> the ``rerun`` module; :class:`~uavm_sitl.contracts.errors.UavmError`
  (one line, what to install) when the ``view`` extra is not installed.
- :func:`check_port_free` ``(port, what)`` -- UavmError when a TCP port is taken (before anything starts).
- :func:`free_port` -> a TCP port free now.
- :func:`serve_web` ``(rec, web_port, grpc_port, memory_limit)`` -> the URL to open: a gRPC
  server in this process (it keeps up to ``memory_limit`` of data for viewers that
  connect late: a browser opened later still gets the whole flight) and the web viewer's
  files on ``web_port``, connected to it. Both bind every interface (Rerun's choice):
  on a remote machine forward both ports (docs/view.md, "Live").
- :func:`spawn_native` ``(rec, memory_limit)`` -- the native viewer (``rerun`` of the
  rerun-sdk wheel) in its own process, the recording streamed to it; UavmError where
  there is no display (Linux without $DISPLAY or $WAYLAND_DISPLAY): use ``--web``.
- :data:`DEFAULT_WEB_PORT` (``--web`` without a port), :data:`DEFAULT_GRPC_PORT`.
"""

from __future__ import annotations

import os
import socket
import sys
from typing import Any
from urllib.parse import quote

from uavm_sitl.contracts.errors import UavmError

DEFAULT_WEB_PORT = 9090  # Rerun's
DEFAULT_GRPC_PORT = 9876  # Rerun's


def import_rerun() -> Any:
    """``rerun``, or UavmError saying what to install (the line of :func:`gcs.view.scene.import_rerun`)."""
    from gcs.view.scene import ViewUnavailable
    from gcs.view.scene import import_rerun as scene_import

    try:
        return scene_import()
    except ViewUnavailable as exc:
        raise UavmError(str(exc)) from None


def check_port_free(port: int, what: str) -> None:
    """UavmError when TCP ``port`` cannot be bound on every interface (where Rerun binds it)."""
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as sock:
        try:
            sock.bind(("0.0.0.0", port))
        except OSError as exc:
            raise UavmError(f"{what} {port}: the port is in use ({exc.strerror or exc}); choose another, "
                            "or 0 for a free one") from None  # fmt: skip


def free_port() -> int:
    """A TCP port nobody listens on now."""
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as sock:
        sock.bind(("0.0.0.0", 0))
        return int(sock.getsockname()[1])


def serve_web(rec: Any, web_port: int, grpc_port: int | None, memory_limit: str) -> str:
    """Serve ``rec`` to web viewers: its gRPC server, the viewer's files on ``web_port`` (0: a free one, and a free
    gRPC port unless ``grpc_port`` is given); the URL."""
    rr = import_rerun()
    if web_port == 0:
        web_port = free_port()
        if grpc_port is None:
            grpc_port = 0  # a free one too (not Rerun's default and its warning when that is taken)
    check_port_free(web_port, "--web")
    if grpc_port:
        check_port_free(grpc_port, "--grpc-port")
    try:
        uri = rec.serve_grpc(grpc_port=grpc_port, server_memory_limit=memory_limit)
        rr.serve_web_viewer(web_port=web_port, open_browser=False, connect_to=uri)
    except (RuntimeError, OSError) as exc:  # a port taken between the check and the bind
        raise UavmError(f"the web viewer could not start: {exc}") from None
    return f"http://127.0.0.1:{web_port}/?url={quote(uri, safe='')}"


def has_display() -> bool:
    """Whether a native window can open here (always True but on Linux without X11 or Wayland)."""
    if not sys.platform.startswith("linux"):
        return True
    return bool(os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))


def spawn_native(rec: Any, memory_limit: str) -> None:
    """The native viewer in its own process, ``rec`` streamed to it; UavmError without a display."""
    if not has_display():
        raise UavmError("no display for the native viewer ($DISPLAY and $WAYLAND_DISPLAY are unset): "
                        "use --web [PORT] and open the printed URL in a browser")  # fmt: skip
    try:
        rec.spawn(memory_limit=memory_limit, connect=True)
    except Exception as exc:  # rerun raises a plain RuntimeError when the executable cannot start
        raise UavmError(f"the native viewer could not start: {exc}") from None
