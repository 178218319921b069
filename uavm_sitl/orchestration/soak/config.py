"""What a soak is asked to do and its limits: the thresholds of the checks, the requested rates, the options.

Interface: the constants below (read by the checks, the meters and the run), :class:`SoakOptions`
(``.validate()`` raises UavmError for a bad option, ``.rss_interval_s``) and :func:`default_out`.
No I/O.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass
from datetime import datetime
from pathlib import Path

from uavm_sitl.contracts.errors import UavmError

#: Allowed relative deviation of a stream's rate from its configured rate.
RATE_TOLERANCE = 0.05
#: Allowed relative VmRSS growth after the warm-up.
RSS_GROWTH_LIMIT = 0.05
#: Fraction of the run that is warm-up (memory is compared from there on).
WARMUP_FRACTION = 0.10
#: VmRSS samples per run: 50 in each span :func:`~uavm_sitl.orchestration.soak.memory.rss_growth` takes a median of
#: (at 200, 5 read the recorder's sawtooth between two trims as up to +-2.4 % of growth; tests/soak/test_soak.py).
RSS_SAMPLES = 2000
#: Rates the measuring listener requests on the GCS link (message name -> Hz of simulation time).
REQUESTED_HZ: dict[str, float] = {"UAVM_EE_STATE": 100.0, "LOCAL_POSITION_NED": 50.0, "UAVM_ARM_JOINT_STATE": 20.0}
#: Streams the vehicle also sends at once on an event (stream -> the event's message), as PX4 does.
EVENT_EXTRAS: dict[str, str] = {"MISSION_CURRENT": "MISSION_ITEM_REACHED"}
#: Wall seconds without any MAVLink message from the vehicle before the soak gives up (a stall).
STALL_WALL_S = 15.0
#: Wall seconds one mission loop may take before it is killed and counted as failed.
MISSION_WALL_S = 600.0
#: Output lines that count as an exception or error.
ERROR_PATTERN = re.compile(r"Traceback \(most recent call last\)|\bERROR\b|\bCRITICAL\b|\bException\b|: error: ")
#: Smallest --sim-s: a warm-up and two windows must fit.
MIN_SIM_S = 30.0
MAX_SIM_S = 48 * 3600.0


@dataclass(frozen=True)
class SoakOptions:
    sim_s: float = 3600.0
    seed: int = 0
    env: str = "wall"
    out: Path | None = None
    window_s: float = 60.0
    rss_every_s: float | None = None  # default: sim_s / RSS_SAMPLES, at least 0.5 s

    def validate(self) -> None:
        """UavmError for a bad option (nothing is started)."""
        if not (math.isfinite(self.sim_s) and MIN_SIM_S <= self.sim_s <= MAX_SIM_S):
            raise UavmError(f"--sim-s must be {MIN_SIM_S:g}..{MAX_SIM_S:g} s of simulation time, got {self.sim_s:g}")
        if not (math.isfinite(self.window_s) and 5.0 <= self.window_s <= self.sim_s / 2):
            raise UavmError(f"--window-s must be 5 s .. half of --sim-s ({self.sim_s / 2:g} s), got {self.window_s:g}")
        if self.env not in ("none", "wall", "springs"):
            raise UavmError(f"--env must be none, wall or springs, got {self.env!r}")
        if not 0 <= self.seed < 2**63:
            raise UavmError(f"--seed must be 0 .. 2**63-1, got {self.seed}")

    @property
    def rss_interval_s(self) -> float:
        return self.rss_every_s if self.rss_every_s is not None else max(0.5, self.sim_s / RSS_SAMPLES)


def default_out(base: Path) -> Path:
    """``base/runs/soak-YYYYmmdd-HHMMSS`` (not created)."""
    return base / "runs" / f"soak-{datetime.now().strftime('%Y%m%d-%H%M%S')}"
