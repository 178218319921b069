"""``uavm-gcs``'s common options before or after the command: the last one given wins."""

from __future__ import annotations

import socket
import subprocess
import sys
from pathlib import Path

import pytest

from gcs.cli import COMMON_HELP, DEFAULT_TIMEOUT_S, build_parser
from gcs.endpoints import DEFAULT_CONNECT

A, B = "udpin://127.0.0.1:14601", "udpin://127.0.0.1:14602"


@pytest.mark.parametrize(
    "argv, connect, timeout",
    [
        (["status"], DEFAULT_CONNECT, DEFAULT_TIMEOUT_S),
        (["--connect", A, "status"], A, DEFAULT_TIMEOUT_S),
        (["status", "--connect", B], B, DEFAULT_TIMEOUT_S),
        (["--connect", A, "status", "--connect", B], B, DEFAULT_TIMEOUT_S),
        (["--connect", A, "--timeout", "3", "status", "--connect", B], B, 3.0),
        (["--timeout", "3", "status", "--timeout", "4"], DEFAULT_CONNECT, 4.0),
        (["--connect", A, "params", "list"], A, DEFAULT_TIMEOUT_S),
        (["params", "--connect", A, "list"], A, DEFAULT_TIMEOUT_S),
        (["--connect", A, "params", "list", "--connect", B], B, DEFAULT_TIMEOUT_S),
        (["--connect", A, "mission", "--timeout", "2", "run", "f.yaml", "--timeout", "5"], A, 5.0),
    ],
)
def test_common_options_before_or_after_the_command(argv: list[str], connect: str, timeout: float) -> None:
    args = build_parser().parse_args(argv)
    assert (args.connect, args.timeout) == (connect, timeout)


def test_every_common_option_is_taken_in_both_places(tmp_path: Path) -> None:
    key = tmp_path / "key.txt"
    before = build_parser().parse_args(["--zenoh", "tcp/127.0.0.1:7500", "--signing-key", str(key), "monitor"])
    after = build_parser().parse_args(["monitor", "--zenoh", "tcp/127.0.0.1:7500", "--signing-key", str(key)])
    for args in (before, after):
        assert (args.zenoh, args.signing_key, args.zenoh_auth) == ("tcp/127.0.0.1:7500", key, None)


def test_the_rule_is_in_the_help() -> None:
    parser = build_parser()
    flat = " ".join(parser.format_help().split())
    assert " ".join(COMMON_HELP.split()) in flat
    assert "after COMMAND wins" in COMMON_HELP


def _free_udp_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as sock:
        sock.bind(("127.0.0.1", 0))
        return int(sock.getsockname()[1])


@pytest.mark.parametrize("before", [True, False])
def test_status_uses_the_connect_given_before_or_after(before: bool) -> None:
    """A real ``uavm-gcs`` process with no vehicle: exit 2, one line naming the URL it was given."""
    url = f"udpin://127.0.0.1:{_free_udp_port()}"
    common = ["--connect", url, "--timeout", "0.5"]
    argv = [*common, "status"] if before else ["status", *common]
    out = subprocess.run([sys.executable, "-m", "gcs.cli", *argv], capture_output=True, text=True, timeout=120,
                         check=False)  # fmt: skip
    assert out.returncode == 2, out.stderr
    assert out.stderr.strip() == f"uavm-gcs: error: no vehicle at {url} within 0.5 s"
