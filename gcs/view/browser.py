"""A screenshot of a web page (the Rerun web viewer) in headless Chromium, driven over the DevTools protocol.

Chromium is started with ``--remote-debugging-pipe``: the DevTools protocol runs over
two pipes (file descriptors 3 and 4 of the browser, one NUL-terminated JSON message
each way), so nothing but the standard library is needed and no debugging port is
opened. Rendering is software (SwiftShader's WebGL, the Rerun viewer's "Software
rasterizer"): no GPU and no display are needed.

Interface
---------
- :func:`find_chromium` -> path; :class:`~uavm_sitl.contracts.errors.UavmError` naming what to
  install when there is none (``$UAVM_CHROMIUM``, then ``chromium``, ``chromium-browser``,
  ``google-chrome`` on the PATH).
- :func:`screenshot` ``(url, out, *, width, height, timeout_s, settle_s)`` -> PNG bytes (also
  written to ``out`` when given): loads ``url``, waits until the Rerun viewer's canvas is
  shown (the page's loading screen gone) and two captures ``settle_s`` wall seconds
  apart differ in at most :data:`SETTLED_FRACTION` of their pixels (the viewer has drawn what it
  has; :func:`changed_fraction`), and returns the last. UavmError
  if that does not happen within ``timeout_s`` wall seconds (the page's own error text, if any).
- :data:`CHROMIUM_FLAGS` -- the flags (headless as root, no network but the page's, software GL).
"""

from __future__ import annotations

import base64
import contextlib
import fcntl
import io
import json
import os
import select
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from types import TracebackType
from typing import Any, Self

from uavm_sitl.contracts.errors import UavmError

CHROMIUM_NAMES = ("chromium", "chromium-browser", "google-chrome")
CHROMIUM_FLAGS = (
    "--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
    "--disable-background-networking", "--disable-component-update", "--disable-sync",
    "--use-angle=swiftshader", "--enable-unsafe-swiftshader", "--mute-audio", "--hide-scrollbars",
)  # fmt: skip
DEFAULT_TIMEOUT_S = 300.0  # wall: the viewer's wasm compiles and renders in software on a shared machine
CAPTURE_PERIOD_S = 1.0
#: Two captures differing in at most this fraction of their pixels show a viewer that has drawn its data
#: (the time stamps and anti-aliased text flicker by a few hundred pixels).
SETTLED_FRACTION = 0.002
_READY_JS = "(() => { const c = document.getElementById('the_canvas_id'); return !!c && !c.classList.contains('hidden'); })()"
_ERROR_JS = "(() => { const e = document.getElementById('center_text'); return e && e.classList.contains('visible') ? e.innerText : ''; })()"


def find_chromium() -> str:
    """The Chromium executable ($UAVM_CHROMIUM or the first on the PATH); UavmError saying what to install."""
    explicit = os.environ.get("UAVM_CHROMIUM")
    if explicit:
        if not os.access(explicit, os.X_OK):
            raise UavmError(f"UAVM_CHROMIUM={explicit} is not an executable")
        return explicit
    for name in CHROMIUM_NAMES:
        path = shutil.which(name)
        if path:
            return path
    raise UavmError("no Chromium for the screenshot: install it (Debian/Ubuntu: apt-get install chromium) or set UAVM_CHROMIUM")


class _DevTools:
    """One headless Chromium process and its DevTools pipe."""

    def __init__(self, executable: str, width: int, height: int) -> None:
        self._profile = tempfile.TemporaryDirectory(prefix="uavm-chromium-", ignore_cleanup_errors=True)
        to_browser_r, self._to_browser = os.pipe()
        self._from_browser, from_browser_w = os.pipe()
        args = [executable, *CHROMIUM_FLAGS, f"--user-data-dir={self._profile.name}", f"--window-size={width},{height}",
                "--remote-debugging-pipe", "about:blank"]  # fmt: skip
        # the protocol's fixed descriptors (3 reads our commands, 4 writes the answers), set by a tiny exec
        # wrapper: no preexec_fn, the caller may run threads
        r, w = (fcntl.fcntl(fd, fcntl.F_DUPFD, 10) for fd in (to_browser_r, from_browser_w))  # clear of 3 and 4
        os.close(to_browser_r)
        os.close(from_browser_w)
        wrapper = f"import os, sys; os.dup2({r}, 3); os.dup2({w}, 4); os.close({r}); os.close({w}); os.execv(sys.argv[1], sys.argv[1:])"
        self.log = tempfile.TemporaryFile()  # noqa: SIM115 - closed with the browser
        try:
            self.process = subprocess.Popen([sys.executable, "-c", wrapper, *args], pass_fds=(r, w), stdin=subprocess.DEVNULL,
                                            stdout=subprocess.DEVNULL, stderr=self.log, start_new_session=True)  # fmt: skip
        finally:
            os.close(r)
            os.close(w)
        self._buffer = b""
        self._id = 0

    def call(self, method: str, params: dict[str, Any] | None = None, session: str | None = None,
             timeout_s: float = 30.0) -> dict[str, Any]:  # fmt: skip
        """Send one command and wait for its result (events in between are skipped)."""
        self._id += 1
        message: dict[str, Any] = {"id": self._id, "method": method, "params": params or {}}
        if session is not None:
            message["sessionId"] = session
        try:
            os.write(self._to_browser, json.dumps(message).encode() + b"\0")
        except BrokenPipeError:
            raise UavmError(f"chromium exited (code {self.process.wait(10)}): {self.stderr_tail()}") from None
        deadline = time.monotonic() + timeout_s
        while True:
            while b"\0" in self._buffer:
                raw, self._buffer = self._buffer.split(b"\0", 1)
                reply = json.loads(raw)
                if reply.get("id") == self._id:
                    if "error" in reply:
                        raise UavmError(f"chromium: {method}: {reply['error'].get('message', reply['error'])}")
                    return dict(reply.get("result", {}))
            left = deadline - time.monotonic()
            if left <= 0:
                raise UavmError(f"chromium: no answer to {method} within {timeout_s:g} s")
            ready, _, _ = select.select([self._from_browser], [], [], left)
            if ready:
                chunk = os.read(self._from_browser, 1 << 20)
                if not chunk:
                    raise UavmError(f"chromium exited (code {self.process.poll()}): {self.stderr_tail()}")
                self._buffer += chunk

    def stderr_tail(self) -> str:
        self.log.seek(0)
        lines = [ln for ln in self.log.read().decode(errors="replace").splitlines() if "dbus" not in ln.lower()]
        return " | ".join(lines[-3:])

    def close(self) -> None:
        with contextlib.suppress(ProcessLookupError):  # the browser and its helpers: the group it leads
            os.killpg(self.process.pid, signal.SIGKILL)
        self.process.wait(timeout=10)
        for fd in (self._to_browser, self._from_browser):
            os.close(fd)
        self.log.close()
        self._profile.cleanup()

    def __enter__(self) -> Self:
        return self

    def __exit__(self, exc_type: type[BaseException] | None, exc: BaseException | None, tb: TracebackType | None) -> None:
        self.close()


def screenshot(url: str, out: Path | None = None, *, width: int = 1280, height: int = 720,
               timeout_s: float = DEFAULT_TIMEOUT_S, settle_s: float = CAPTURE_PERIOD_S) -> bytes:  # fmt: skip
    """The PNG of ``url`` once the viewer has drawn (see the module); written to ``out`` if given."""
    with _DevTools(find_chromium(), width, height) as browser:
        target = browser.call("Target.createTarget", {"url": "about:blank"})["targetId"]
        session = browser.call("Target.attachToTarget", {"targetId": target, "flatten": True})["sessionId"]
        browser.call("Emulation.setDeviceMetricsOverride",
                     {"width": width, "height": height, "deviceScaleFactor": 1, "mobile": False}, session)  # fmt: skip
        browser.call("Page.navigate", {"url": url}, session)
        deadline = time.monotonic() + timeout_s
        previous: bytes | None = None
        captures = 0
        debug = Path(os.environ["UAVM_SCREENSHOT_DEBUG"]) if os.environ.get("UAVM_SCREENSHOT_DEBUG") else None
        while True:
            time.sleep(settle_s)  # the viewer renders on its own clock: captures are compared, not timed
            if _evaluate(browser, session, _READY_JS, max(1.0, deadline - time.monotonic())):
                left = max(1.0, deadline - time.monotonic())  # software rendering under load: a capture can take long
                png = base64.b64decode(browser.call("Page.captureScreenshot", {"format": "png"}, session, left)["data"])
                if debug:
                    (debug / f"capture-{captures:03d}.png").write_bytes(png)
                captures += 1
                if previous is not None and changed_fraction(previous, png) <= SETTLED_FRACTION:
                    break
                previous = png
            if time.monotonic() > deadline:
                error = _evaluate(browser, session, _ERROR_JS)
                why = f": the page says {error!r}" if error else (" (the viewer's canvas never showed)" if previous is None
                                                                   else " (it kept changing)")
                raise UavmError(f"chromium: {url} did not settle within {timeout_s:g} s{why}")
    if out is not None:
        out.parent.mkdir(parents=True, exist_ok=True)
        out.write_bytes(png)
    return png


def changed_fraction(a: bytes, b: bytes, box: tuple[int, int, int, int] | None = None) -> float:
    """The fraction of pixels (in ``box``: left, top, right, bottom; default all) that differ between two PNGs."""
    import numpy as np
    from PIL import Image

    def pixels(png: bytes) -> np.ndarray:
        image = Image.open(io.BytesIO(png)).convert("RGB")
        return np.asarray(image.crop(box) if box else image, dtype=np.int16)

    x, y = pixels(a), pixels(b)
    if x.shape != y.shape:
        return 1.0
    return float(np.mean(np.abs(x - y).max(axis=2) > 16))


def _evaluate(browser: _DevTools, session: str, expression: str, timeout_s: float = 30.0) -> Any:
    """The value of ``expression`` in the page (the page's thread may be busy a while: the viewer's wasm)."""
    result = browser.call("Runtime.evaluate", {"expression": expression, "returnByValue": True}, session, timeout_s)
    return result.get("result", {}).get("value")
