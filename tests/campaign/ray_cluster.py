"""A two-node Ray cluster on this machine for the tests: ``ray start --head`` and a second ``ray start --address``.

Each node is one ``ray start --block`` process in its own session (``--num-cpus 1``, no
dashboard, a small object store, every port picked free, the cluster's own ``--temp-dir``);
a node is ready when its process prints "Ray runtime started". :meth:`RayCluster.kill_node`
kills every process of a node's session at once (its raylet, its agents, its workers: a lost
node); :meth:`RayCluster.stop` does so for both, so nothing of the cluster outlives the tests.
"""

from __future__ import annotations

import os
import select
import shutil
import signal
import socket
import subprocess
import tempfile
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

READY_TIMEOUT_S = 120.0  # wall: a node starts in a few seconds, far longer on a loaded machine
STOP_TIMEOUT_S = 20.0


def _ray_executable() -> str:
    import sys

    candidate = Path(sys.executable).with_name("ray")
    return str(candidate) if candidate.exists() else "ray"


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def _node_ports() -> list[str]:
    return ["--node-manager-port", str(_free_port()), "--object-manager-port", str(_free_port()),
            "--dashboard-agent-listen-port", str(_free_port()), "--dashboard-agent-grpc-port", str(_free_port()),
            "--runtime-env-agent-port", str(_free_port()), "--metrics-export-port", str(_free_port())]  # fmt: skip


@dataclass
class RayCluster:
    """The cluster's address, its temporary folder and the ``ray start`` process of each node."""

    address: str
    temp_dir: Path
    nodes: list[subprocess.Popen[bytes]] = field(default_factory=list)

    @classmethod
    def start(cls, env: dict[str, str]) -> RayCluster:
        port = _free_port()
        cluster = cls(f"127.0.0.1:{port}", Path(tempfile.mkdtemp(prefix="uavm-rt-")))
        try:
            cluster._start_node(["--head", "--port", str(port), "--include-dashboard", "false", "--dashboard-port", str(_free_port()),
                                 "--ray-client-server-port", str(_free_port()), "--temp-dir", str(cluster.temp_dir)], env)  # fmt: skip
            cluster._start_node(["--address", cluster.address], env)
        except BaseException:
            cluster.stop()
            raise
        return cluster

    def _start_node(self, role: list[str], env: dict[str, str]) -> None:
        cmd = [_ray_executable(), "start", *role, "--node-ip-address", "127.0.0.1", "--num-cpus", "1",
               "--object-store-memory", str(80 * 1024 * 1024), "--disable-usage-stats", *_node_ports(), "--block"]  # fmt: skip
        env = {**env, "PYTHONUNBUFFERED": "1"}  # its lines as they are written (it blocks, never flushing at exit)
        process = subprocess.Popen(cmd, env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, start_new_session=True)
        self.nodes.append(process)
        assert process.stdout is not None
        text = read_until(process, process.stdout.fileno(), lambda seen: "Ray runtime started" in seen, READY_TIMEOUT_S)
        if "Ray runtime started" not in text:
            raise RuntimeError(f"ray start {' '.join(role[:2])} did not start: {text[-2000:]}")

    def kill_node(self, index: int) -> None:
        """Kill every process of node ``index``'s session (SIGKILL): the node is lost."""
        process = self.nodes[index]
        for pid in _session(process.pid):
            try:
                os.kill(pid, signal.SIGKILL)
            except ProcessLookupError:
                pass
        process.wait(timeout=STOP_TIMEOUT_S)

    def stop(self) -> None:
        for index in reversed(range(len(self.nodes))):
            if self.nodes[index].poll() is None or _session(self.nodes[index].pid):
                self.kill_node(index)
        shutil.rmtree(self.temp_dir, ignore_errors=True)


def read_until(process: subprocess.Popen[Any], fd: int, done: Callable[[str], bool], timeout_s: float) -> str:
    """What ``process`` wrote on ``fd`` until ``done(text)``, it exits or ``timeout_s`` (wall) pass (unbuffered reads)."""
    chunks: list[bytes] = []
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        ready, _, _ = select.select([fd], [], [], 0.5)
        if ready:
            chunk = os.read(fd, 65536)
            if not chunk:
                break
            chunks.append(chunk)
            if done(b"".join(chunks).decode(errors="replace")):
                break
        elif process.poll() is not None:
            break
    return b"".join(chunks).decode(errors="replace")


def _session(sid: int) -> list[int]:
    """The processes of session ``sid`` (a node's ``ray start`` and everything it started)."""
    out = subprocess.run(["ps", "-eo", "pid=,sid="], capture_output=True, text=True, check=True).stdout
    return [int(pid) for pid, s in (line.split() for line in out.splitlines()) if int(s) == sid]
