"""The soak's report: everything it measured and a verdict per check, as text, as a dict and as a JSON file.

Interface: :class:`SoakReport` (``.passed``, ``.to_dict()``, ``.render()``; filled by
:mod:`uavm_sitl.orchestration.soak.checks`), :func:`check_json_path` (before the flight) and :func:`write_json`.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from uavm_sitl.contracts.errors import UavmError


@dataclass
class SoakReport:
    """Everything a soak measured, and a verdict per check."""

    options: dict[str, Any]
    sim_s: float = 0.0  # simulation time measured (from the first whole second after start-up)
    wall_s: float = 0.0  # wall time of the whole soak, start-up and shut-down included
    flight_wall_s: float = 0.0  # wall time of the measured span
    checks: dict[str, bool] = field(default_factory=dict)
    problems: list[str] = field(default_factory=list)
    processes: dict[str, Any] = field(default_factory=dict)
    missions: dict[str, Any] = field(default_factory=dict)
    zenoh: dict[str, Any] = field(default_factory=dict)
    mavlink: dict[str, Any] = field(default_factory=dict)
    memory: dict[str, Any] = field(default_factory=dict)
    recorder: dict[str, Any] = field(default_factory=dict)
    out: str = ""

    @property
    def rtf(self) -> float:
        return self.sim_s / self.wall_s if self.wall_s > 0 else 0.0

    @property
    def flight_rtf(self) -> float:
        return self.sim_s / self.flight_wall_s if self.flight_wall_s > 0 else 0.0

    @property
    def passed(self) -> bool:
        return bool(self.checks) and all(self.checks.values())

    def to_dict(self) -> dict[str, Any]:
        return {"passed": self.passed, "sim_s": round(self.sim_s, 3), "wall_s": round(self.wall_s, 2),
                "real_time_factor": round(self.rtf, 2), "flight_wall_s": round(self.flight_wall_s, 2),
                "flight_real_time_factor": round(self.flight_rtf, 2),
                "checks": self.checks, "problems": self.problems,
                "options": self.options, "processes": self.processes, "missions": self.missions,
                "zenoh": self.zenoh, "mavlink": self.mavlink, "memory": self.memory,
                "recorder": self.recorder, "out": self.out}  # fmt: skip

    def render(self) -> str:
        lines = [(f"uavm-sitl soak: {self.sim_s:.1f} s of simulation in {self.wall_s:.1f} s of wall time "
                  f"(real-time factor {self.rtf:.2f}; {self.flight_rtf:.2f} over the measured span); "
                  f"{self.missions.get('loops', 0)} mission loops, "
                  f"{self.missions.get('failed', 0)} failed")]  # fmt: skip
        keys = self.zenoh.get("keys", {})
        for key, k in keys.items():
            lines.append(f"  zenoh {key:<28} {k['received']:>9} samples, seq {k['first_seq']}..{k['last_seq']}, "
                         f"{k['dropped']} dropped, {k['step_mismatches'] + k['time_mismatches']} step/time mismatches")
        for label, name in (("gcs link (this meter)", "seq"), ("api link (recorder tlog)", "api_seq_recorder")):
            seq = self.mavlink.get(name)
            if seq:
                lines.append(f"  mavlink {label}: {seq['received']} messages, {seq['dropped']} dropped by seq, "
                             f"{seq['out_of_order']} out of order")  # fmt: skip
        for name, r in self.mavlink.get("streams", {}).items():
            wmin = "-" if r["window_min_hz"] is None else f"{r['window_min_hz']:.2f}"
            wmax = "-" if r["window_max_hz"] is None else f"{r['window_max_hz']:.2f}"
            lines.append(f"  {name:<28} {r['rate_hz']:8.3f} Hz (requested {r['expected_hz']:g}; windows "
                         f"{wmin}..{wmax}, {r['windows_failed']}/{r['windows_checked']} off) max gap "
                         f"{r['max_gap_s'] * 1000:.0f} ms"
                         f"{'' if not r['events_subtracted'] else ' (' + str(r['events_subtracted']) + ' event-driven extras subtracted)'}"
                         f"{'' if r['ok'] else '  FAIL'}")  # fmt: skip
        for name, m in self.memory.items():
            if "error" in m:
                lines.append(f"  VmRSS {name}: {m['error']}")
                continue
            lines.append(f"  VmRSS {name:<9} warm-up {m['warmup_kib'] / 1024:.1f} MiB, end {m['end_kib'] / 1024:.1f} MiB,"
                         f" max {m['max_after_warmup_kib'] / 1024:.1f} MiB: growth {m['growth'] * 100:+.2f} %")
        for check, ok in self.checks.items():
            lines.append(f"  {'PASS' if ok else 'FAIL'}  {check}")
        lines.extend(f"  problem: {p}" for p in self.problems[:30])
        lines.append(f"uavm-sitl soak: {'PASS' if self.passed else 'FAIL'} (outputs in {self.out})")
        return "\n".join(lines)


def check_json_path(path: Path) -> None:
    """UavmError now, before an hour of flying, if the report could not be written at ``path``."""
    import os

    folder = path.parent if str(path.parent) else Path(".")
    existing = next((p for p in (folder, *folder.parents) if p.exists()), Path("."))
    if path.is_dir() or not existing.is_dir() or not os.access(existing, os.W_OK):
        raise UavmError(f"cannot write the report to {path}")


def write_json(report: SoakReport, path: Path) -> None:
    """The report as JSON at ``path``; UavmError if it cannot be written."""
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(json.dumps(report.to_dict(), indent=2) + "\n")
    except OSError as exc:
        raise UavmError(f"cannot write {path}: {exc.strerror}") from None
