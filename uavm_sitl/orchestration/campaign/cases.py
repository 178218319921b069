"""A campaign's cases: every flight x grid point x sample x seed, each with its identity hash.

A case carries every value it needs (the flight, the duration, the parameters the campaign
sets), so where it runs does not matter: the seed of its noise is its ``SIM_SEED``, never the
worker's. The samples are drawn once, by the driver, from ``sample.seed`` (NumPy's PCG64),
in file order (sample by sample, parameter by parameter): the same file gives the same cases.

:func:`code_version` hashes the project's source (every ``.py``, ``.json``, ``.xml``,
``.urdf`` and ``.yaml`` file of ``uavm_sitl``, ``firmware_sim`` and ``gcs``, the shipped
campaign files aside), so ``--resume``
re-runs a case whose code changed; a worker whose code differs from the driver's says so in
the case's row instead of mixing versions.

Interface: :class:`Case` (``case_id``: the hash of its identity, ``params``, ``describe()``),
:func:`expand` ``(campaign) -> list[Case]`` (duplicates merged, first kept), :func:`code_version`.
"""

from __future__ import annotations

import hashlib
import itertools
import json
from dataclasses import dataclass
from functools import cache
from pathlib import Path

import numpy as np

from uavm_sitl.contracts.params import PARAMETERS
from uavm_sitl.orchestration.campaign.spec import Campaign, Distribution, Flight, ParamValue
from uavm_sitl.orchestration.scenarios import get_scenario

_SOURCE_SUFFIXES = (".py", ".json", ".xml", ".urdf", ".yaml")
_SHIPPED = Path(__file__).resolve().parent / "files"


@dataclass(frozen=True)
class Case:
    """One flight of a campaign: ``index`` (its place in the campaign), what it flies, for how long, with which parameters."""

    index: int
    flight: Flight
    duration_s: float
    params: tuple[tuple[str, ParamValue], ...]  # every parameter the campaign sets, by name

    def identity(self) -> dict[str, object]:
        """What the case is (never where or when it runs): the flight, the duration, the parameters."""
        flight = {"kind": self.flight.kind, "scenario": self.flight.scenario}
        if self.flight.kind == "sitl":
            flight |= {"mission_sha256": self.flight.mission_sha256, "speed": self.flight.speed}
        return {"flight": flight, "duration_s": self.duration_s, "params": [[k, v] for k, v in self.params]}

    @property
    def case_id(self) -> str:
        """16 hex digits of SHA-256 over :meth:`identity` (JSON, floats as repr: exact)."""
        text = json.dumps(self.identity(), sort_keys=True, separators=(",", ":"))
        return hashlib.sha256(text.encode()).hexdigest()[:16]

    def describe(self, names: list[str]) -> str:
        """``wall ENV_WALL_K=1000 ENV_WALL_D=10`` for the parameters ``names``."""
        values = dict(self.params)
        return " ".join([self.flight.label, *(f"{n}={values[n]:g}" for n in names if n in values)])


def expand(campaign: Campaign) -> list[Case]:
    """Every case of ``campaign``, in order: flights, then grid points (axes in file order, last fastest), then samples."""
    samples = _draw(campaign.distributions, campaign.sample_n, campaign.sample_seed)
    grid = list(itertools.product(*(a.values for a in campaign.axes)))
    names = [a.name for a in campaign.axes]
    cases: list[Case] = []
    seen: set[str] = set()
    for flight in campaign.flights:
        duration = campaign.duration_s or get_scenario(flight.scenario).duration_s
        for point in grid:
            for sample in samples:
                params = dict(campaign.params) | dict(flight.params) | dict(zip(names, point, strict=True)) | sample
                case = Case(len(cases), flight, float(duration), tuple(sorted(params.items())))
                if case.case_id not in seen:
                    seen.add(case.case_id)
                    cases.append(case)
    return cases


def _draw(distributions: tuple[Distribution, ...], n: int, seed: int) -> list[dict[str, ParamValue]]:
    if not distributions:
        return [{}]
    rng = np.random.Generator(np.random.PCG64(seed))
    return [{d.name: _one(d, rng) for d in distributions} for _ in range(n)]


def _one(d: Distribution, rng: np.random.Generator) -> ParamValue:
    spec = PARAMETERS[d.name]
    if d.kind == "choice":
        return d.args[int(rng.integers(len(d.args)))]
    if d.kind == "integers":
        return int(rng.integers(int(d.args[0]), int(d.args[1]), endpoint=True))
    if d.kind == "uniform":
        value = float(rng.uniform(d.args[0], d.args[1]))
    elif d.kind == "loguniform":
        value = float(np.exp(rng.uniform(np.log(d.args[0]), np.log(d.args[1]))))
    else:  # normal, clipped to the registry's bounds
        value = float(np.clip(rng.normal(d.args[0], d.args[1]), spec.min, spec.max))
    return round(value) if spec.type == "int" else value


def _is_source(path: Path) -> bool:
    """A file the flights depend on: not a cache, not a shipped campaign file (a campaign is data)."""
    return path.suffix in _SOURCE_SUFFIXES and "__pycache__" not in path.parts and path.parent != _SHIPPED


@cache
def code_version() -> str:
    """16 hex digits of SHA-256 over the project's source files (paths and bytes, sorted)."""
    import firmware_sim
    import gcs
    import uavm_sitl

    digest = hashlib.sha256()
    for package in (uavm_sitl, firmware_sim, gcs):
        root = Path(package.__file__).resolve().parent
        for path in sorted(p for p in root.rglob("*") if _is_source(p)):
            digest.update(str(path.relative_to(root.parent)).encode() + b"\0" + path.read_bytes() + b"\0")
    return digest.hexdigest()[:16]
