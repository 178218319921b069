"""``uavm-gcs view`` against a real ``firmware-sim``, and its web viewer in a real (headless) browser.

One vehicle for the module (the wall task's environment, ideal sensing, Zenoh on). The view runs as
a subprocess (``python -m gcs.cli view``) on the vehicle's GCS link; its ``--json`` summary says
what it received (records per Zenoh key, lost records, poses drawn). The browser is Chromium
(``tools/ensure_chromium.sh``, run by ``make test``, installs it on a fresh machine as root); without
it the browser test fails saying so, it never passes silently.

What a screenshot must show: the robot. The reference is the same viewer with the live view's layout
(its panels, its camera on the vehicle's first pose) and environment, without the robot (the static
scene alone, from an ``.rrd``: that is also the test of ``uavm-gcs view FILE.rrd --web``); the live
screenshot must differ from it in the middle of the 3D view, where the camera looks at the robot. Waits are bounded by the view's own ``--duration`` (simulation
time) and a wall-clock safety net.
"""

from __future__ import annotations

import json
import socket
import subprocess
import sys
from collections.abc import Iterator
from pathlib import Path

import pytest

from uavm_sitl.orchestration import testing

from .sensing import IDEAL_SENSING

ROOT = Path(__file__).resolve().parents[2]
WALL_SAFETY_S = 420.0  # wall: the view, then Chromium compiling and rendering the viewer in software under load
#: The middle of the 3D view (fractions of the screenshot: left, top, right, bottom), where the robot is drawn.
ROBOT_BOX = (0.22, 0.35, 0.38, 0.65)
SIZE = "960x540"  # fewer pixels for the software renderer than the default 1280x720
MIN_CHANGED = 0.02  # of the box's pixels: the robot covers far more; flicker far less (SETTLED_FRACTION)


@pytest.fixture(scope="module")
def vehicle() -> Iterator[testing.RunningVehicle]:
    with testing.running_vehicle(env="wall", speed="2", extra_args=IDEAL_SENSING) as v:
        yield v


def _view(*args: str, timeout: float = WALL_SAFETY_S) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "-m", "gcs.cli", "view", *args], capture_output=True, text=True,
                          timeout=timeout, cwd=ROOT, check=False)  # fmt: skip


def _live(vehicle: testing.RunningVehicle, *args: str) -> tuple[subprocess.CompletedProcess[str], dict]:
    done = _view("--connect", vehicle.gcs_connect_url, "--zenoh", vehicle.zenoh_endpoint, "--env", "wall",
                 "--json", *args)  # fmt: skip
    assert done.returncode == 0, done.stderr
    return done, json.loads(done.stdout)


def _static_scene_rrd(path: Path, summary: dict) -> None:
    """The live view's layout (its panels, its camera) and the wall scene without the robot's pose."""
    import rerun as rr

    from gcs.view.scene import Scene, blueprint
    from gcs.view.series import views_for

    rec = rr.RecordingStream("uavm-sitl")
    rec.save(path)
    rec.send_blueprint(blueprint(views_for(summary["series"]), look_at=summary["look_at"]))
    Scene.from_description("wall").log_static(rec)
    rec.flush()


def _box(size: tuple[int, int]) -> tuple[int, int, int, int]:
    w, h = size
    left, top, right, bottom = ROBOT_BOX
    return round(left * w), round(top * h), round(right * w), round(bottom * h)


def test_the_web_viewer_shows_the_live_vehicle_in_a_browser(vehicle: testing.RunningVehicle, tmp_path: Path) -> None:
    from gcs.view.browser import changed_fraction, find_chromium
    from uavm_sitl.contracts.errors import UavmError

    try:
        find_chromium()
    except UavmError as exc:
        pytest.fail(f"{exc} (tools/ensure_chromium.sh installs it as root; make test runs it)")
    empty, live = tmp_path / "empty.png", tmp_path / "live.png"
    done, summary = _live(vehicle, "--web", "0", "--duration", "1", "--screenshot", str(live), "--size", SIZE)
    assert "web viewer at http://127.0.0.1:" in done.stderr
    assert summary["poses_drawn"] > 0 and summary["zenoh"]["state"]["received"] > 0
    rrd = tmp_path / "static.rrd"
    _static_scene_rrd(rrd, summary)
    done = _view(str(rrd), "--web", "0", "--screenshot", str(empty), "--size", SIZE)
    assert done.returncode == 0, done.stderr
    from PIL import Image

    size = Image.open(live).size
    assert size == (960, 540) == Image.open(empty).size
    changed = changed_fraction(empty.read_bytes(), live.read_bytes(), _box(size))
    assert changed > MIN_CHANGED, f"the robot's region differs in {changed:.1%} of its pixels from the static scene"


def test_every_zenoh_record_reaches_the_view_and_the_scene_follows_at_the_display_rate(
    vehicle: testing.RunningVehicle,
) -> None:
    _, summary = _live(vehicle, "--web", "0", "--duration", "1", "--rate", "20")
    assert summary["zenoh_lost"] == 0  # every record from the first one received (it joins a running vehicle)
    for key in ("state", "wrench", "command_wrench", "passivity"):
        assert summary["zenoh"][key]["received"] >= 100, summary  # a good part of the 1 s at 1 kHz
    assert summary["series_values"] > 0
    assert 0 < summary["poses_drawn"] <= summary["display_ticks"]


def test_without_zenoh_the_view_is_mavlink_only_and_says_so(vehicle: testing.RunningVehicle) -> None:
    with socket.socket() as sock:  # a Zenoh endpoint nobody listens on: what a vehicle without Zenoh looks like
        sock.bind(("127.0.0.1", 0))
        nobody = f"tcp/127.0.0.1:{sock.getsockname()[1]}"
    done = _view("--connect", vehicle.gcs_connect_url, "--zenoh", nobody, "--web", "0", "--duration", "1", "--json")
    assert done.returncode == 0, done.stderr
    summary = json.loads(done.stdout)
    notices = [line for line in done.stderr.splitlines() if "MAVLink-only view" in line]
    assert len(notices) == 1 and notices[0].startswith(f"uavm-gcs view: no Zenoh at {nobody}")
    assert summary["poses_drawn"] > 0 and summary["zenoh"]["state"]["received"] == 0
