"""``uavm-gcs`` loads neither the vehicle nor Pinocchio nor matplotlib (no command draws a figure).

One fresh interpreter runs every command's ``--help`` and then ``status`` against a free port with
no vehicle, and says after each which of those modules it had loaded.
"""

from __future__ import annotations

import json
import socket
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
HEAVY = ("pinocchio", "matplotlib", "firmware_sim")

PROBE = """
import contextlib, io, json, sys
HEAVY = set(sys.argv[1].split(","))
def loaded():
    return sorted({m.split(".")[0] for m in sys.modules} & HEAVY)
from gcs.cli import build_parser, main
seen = {"import gcs.cli": loaded()}
def paths(parser, prefix=()):
    subs = [a for a in parser._actions if a.__class__.__name__ == "_SubParsersAction"]
    if not subs:
        yield list(prefix)
        return
    for name, sub in subs[0].choices.items():
        yield from paths(sub, (*prefix, name))
for path in [[], *paths(build_parser())]:
    with contextlib.redirect_stdout(io.StringIO()), contextlib.suppress(SystemExit):
        main([*path, "--help"])
    seen[" ".join([*path, "--help"])] = loaded()
status = ["status", "--connect", sys.argv[2], "--timeout", "0.5"]
with contextlib.redirect_stderr(io.StringIO()) as err:
    code = main(status)
seen[" ".join(status)] = loaded()
print(json.dumps({"seen": seen, "status": [code, err.getvalue()]}))
"""


def _free_udp_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as sock:
        sock.bind(("127.0.0.1", 0))
        return int(sock.getsockname()[1])


def test_no_command_loads_the_vehicle_pinocchio_or_matplotlib() -> None:
    url = f"udpin://127.0.0.1:{_free_udp_port()}"
    out = subprocess.run([sys.executable, "-c", PROBE, ",".join(HEAVY), url], capture_output=True, text=True,
                         timeout=300, cwd=ROOT, check=False)  # fmt: skip
    assert out.returncode == 0, out.stderr
    result = json.loads(out.stdout)
    seen: dict[str, list[str]] = result["seen"]
    assert {"--help", "status --help", "params list --help", "mission run --help", "monitor --help"} <= set(seen)
    assert result["status"] == [2, f"uavm-gcs: error: no vehicle at {url} within 0.5 s\n"]  # it did try to connect
    assert {command: modules for command, modules in seen.items() if modules} == {}
