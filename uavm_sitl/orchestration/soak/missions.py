"""The soak's mission loops: one ``uavm-gcs mission run`` at a time, each loop a new seeded mission.

Interface: :func:`loop_mission` (the mission file of loop ``index``, no I/O) and :class:`MissionLoops`
(``.tend(vehicle, now, end_s)`` on every pass of the flight loop starts the next loop or collects the
finished one; ``.loops`` (index, start_s, end_s, exit), ``.outputs`` (the loops' logs), ``.current``).
Files: ``OUT/missions/loop-NNNN.yaml`` and ``.log``.
"""

from __future__ import annotations

import random
import subprocess
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from uavm_sitl.orchestration.processes import gcs_command, kill_process
from uavm_sitl.orchestration.soak.config import MISSION_WALL_S


def loop_mission(rng: random.Random, index: int) -> str:
    """One soak loop as a mission file (YAML): west and back with an end-effector move, then a wall push.

    UAV positions are ENU metres from home; the vehicle hovers at (0, 0, 3) facing east and
    the wall of ``--env wall`` is the plane east = 0.4 m. End-effector poses are in {f} FLU.
    The outbound leg stays west of home so the arm never meets the wall in flight.
    """
    x, y, z = -rng.uniform(0.5, 2.5), rng.uniform(-1.5, 1.5), rng.uniform(2.5, 3.5)
    yaw = rng.uniform(-30.0, 30.0)
    ex, ey, ez, pitch = rng.uniform(0.3, 0.4), rng.uniform(-0.05, 0.05), rng.uniform(-0.78, -0.7), rng.uniform(0.0, 5.7)
    push_s = rng.uniform(2.0, 6.0)
    return (
        f"# uavm-sitl soak, loop {index}\n"
        "version: 1\n"
        f"name: soak-{index}\n"
        "frame: enu\n"
        "items:\n"
        "  - speed: {m_s: 1}\n"
        f"  - waypoint: {{x: {x:.3f}, y: {y:.3f}, z: {z:.3f}, yaw_deg: {yaw:.1f}, hold_s: 1}}\n"
        f"  - ee: {{x: {ex:.3f}, y: {ey:.3f}, z: {ez:.3f}, pitch_deg: {pitch:.2f}, hold_s: 2}}\n"
        "  - waypoint: {x: 0, y: 0, z: 3, yaw_deg: 0, hold_s: 1}\n"
        f"  - ee: {{x: 0.6, y: 0, z: -0.75, hold_s: {push_s:.2f}}}\n"
        "  - ee: {x: 0.3, y: 0, z: -0.75, hold_s: 1}\n"
    )


@dataclass
class Mission:
    index: int
    process: subprocess.Popen[bytes]
    log: Path
    started_wall: float


class MissionLoops:
    """The loops flown so far and the one flying (``current``), their files in ``out / "missions"``."""

    def __init__(self, out: Path, rng: random.Random) -> None:
        self.out = out
        self.rng = rng
        self.loops: list[dict[str, Any]] = []
        self.current: Mission | None = None
        self.outputs: list[Path] = []

    def tend(self, vehicle: Any, now: float, end_s: float) -> None:
        m = self.current
        if m is not None:
            if m.process.poll() is None and time.monotonic() - m.started_wall > MISSION_WALL_S:
                kill_process(m.process)
            if m.process.poll() is not None:
                self.finish(m, now)
                self.current = None
        if self.current is None and now < end_s:
            index = len(self.loops)
            path = self.out / "missions" / f"loop-{index:04d}.yaml"
            path.write_text(loop_mission(self.rng, index))
            log = path.with_suffix(".log")
            api = f"udpout://127.0.0.1:{vehicle.layout.api_local}"
            cmd = gcs_command("mission", "run", str(path), "--connect", api, "--json")
            with log.open("w") as handle:
                process = subprocess.Popen(cmd, stdout=handle, stderr=subprocess.STDOUT)
            self.current = Mission(index, process, log, time.monotonic())
            self.loops.append({"index": index, "start_s": round(now, 3)})

    def finish(self, m: Mission, now: float) -> None:
        code = m.process.wait()
        self.loops[m.index] |= {"end_s": round(now, 3), "exit": code}
        self.outputs.append(m.log)

    def kill(self) -> None:
        if self.current is not None:
            kill_process(self.current.process)
