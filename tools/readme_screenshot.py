"""The README's picture of the 3D view, made by the project's own commands: ``docs/img/wall.png``.

    python tools/readme_screenshot.py [--out docs/img/wall.png] [--duration S] [--size 1280x720]

Runs the paper's wall task headless (``uavm-sitl scenario wall``, which writes ``wall.rrd``) into a
temporary folder, then renders that file in the Rerun web viewer with headless Chromium
(``uavm-gcs view wall.rrd --screenshot OUT``): the scene and the plots at the end of the task.
Chromium must be installed (``tools/ensure_chromium.sh``).
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--out", type=Path, default=ROOT / "docs" / "img" / "wall.png", help="the PNG (default docs/img/wall.png)")
    parser.add_argument("--duration", type=float, default=None, help="simulated seconds (default: the scenario's)")
    parser.add_argument("--size", default="1280x720", help="pixels (default 1280x720)")
    args = parser.parse_args()
    with tempfile.TemporaryDirectory(prefix="uavm-screenshot-") as tmp:
        scenario = [sys.executable, "-m", "uavm_sitl.orchestration.cli", "scenario", "wall", "--out", tmp, "--no-progress"]
        if args.duration is not None:
            scenario += ["--duration", str(args.duration)]
        subprocess.run(scenario, check=True, cwd=ROOT, stdout=subprocess.DEVNULL)
        view = [sys.executable, "-m", "gcs.cli", "view", str(Path(tmp) / "wall.rrd"), "--screenshot", str(args.out),
                "--size", args.size]  # fmt: skip
        return subprocess.run(view, check=False, cwd=ROOT).returncode


if __name__ == "__main__":
    sys.exit(main())
