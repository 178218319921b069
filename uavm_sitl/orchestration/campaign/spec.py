"""A campaign file read and checked: :class:`Campaign`, what to fly and over which parameters.

Every fault is a :class:`~uavm_sitl.orchestration.campaign.document.CampaignFileError`
``FILE:LINE: reason`` (exit 2, nothing started): YAML syntax, the JSON Schema
(``campaign.schema.json``), then every parameter name and value through the registry
(:class:`~uavm_sitl.contracts.params.ParamSet`: name, type, bounds), a parameter given twice
(fixed, on the grid, sampled, ``seeds``), a distribution that could leave the parameter's bounds,
a SITL mission file that does not load, a figure axis that does not vary, an unknown metric.

Interface
---------
- :func:`load_campaign` ``(path) -> Campaign``; :func:`parse_campaign` ``(text, file) -> Campaign``.
- :class:`Campaign`, :class:`Flight` (an in-process scenario or a SITL mission),
  :class:`Axis` (a grid axis: its values), :class:`Distribution` (a sampled parameter),
  :class:`FigureSpec`; :func:`shipped_campaigns` (the shipped files by name).
"""

from __future__ import annotations

import hashlib
import math
from collections.abc import Mapping
from dataclasses import dataclass
from importlib import resources
from pathlib import Path

import numpy as np

from uavm_sitl.contracts.errors import ParameterError, UavmError
from uavm_sitl.contracts.params import ParamSet
from uavm_sitl.orchestration.campaign.document import (
    DocPath,
    Document,
    parse_document,
    read_document,
)
from uavm_sitl.orchestration.campaign.metrics_columns import METRIC_COLUMNS
from uavm_sitl.orchestration.campaign.schema import schema_error

MAX_CASES = 100_000
ParamValue = float | int


@dataclass(frozen=True)
class Flight:
    """What one case flies: an in-process scenario (``kind`` "scenario") or a SITL mission (``kind`` "sitl")."""

    kind: str
    scenario: str
    mission: str | None = None  # the mission file's path (sitl)
    mission_sha256: str | None = None  # of its bytes: the case's identity follows the file's content
    speed: str = "max"
    params: tuple[tuple[str, ParamValue], ...] = ()  # the flight's own parameters (sitl)

    @property
    def label(self) -> str:
        return self.scenario if self.kind == "scenario" else f"sitl:{Path(self.mission or '').stem}"


@dataclass(frozen=True)
class Axis:
    """A grid axis: the parameter and its values, in file order."""

    name: str
    values: tuple[ParamValue, ...]


@dataclass(frozen=True)
class Distribution:
    """A sampled parameter: ``kind`` (uniform, loguniform, normal, integers, choice) and its arguments."""

    name: str
    kind: str
    args: tuple[float, ...]


@dataclass(frozen=True)
class FigureSpec:
    """The summary figure: metric maps over ``x`` (and ``y``)."""

    x: str | None
    y: str | None
    metrics: tuple[str, ...]
    log_x: bool | None
    log_y: bool | None


#: The summary figure's default metrics: the UAV's push-back, the contact-force peak, where the PC acted.
DEFAULT_METRICS = ("max_uav_position_deviation_m", "max_contact_force_N", "final_pitch_rad")


@dataclass(frozen=True)
class Campaign:
    """A checked campaign file."""

    file: str
    name: str
    description: str
    duration_s: float | None
    params: tuple[tuple[str, ParamValue], ...]
    axes: tuple[Axis, ...]
    sample_n: int
    sample_seed: int
    distributions: tuple[Distribution, ...]
    flights: tuple[Flight, ...]
    figure: FigureSpec

    def varied(self) -> list[str]:
        """The parameters that vary between cases: the grid's axes, then the sampled ones."""
        return [a.name for a in self.axes] + [d.name for d in self.distributions]


def shipped_campaigns() -> dict[str, Path]:
    """The campaign files shipped with the package, by name (the file's stem)."""
    folder = resources.files(__package__).joinpath("files")
    return {Path(str(f)).stem: Path(str(f)) for f in folder.iterdir() if str(f).endswith(".yaml")}


def load_campaign(path: Path) -> Campaign:
    """The checked campaign of the file at ``path`` (or a shipped campaign's name); CampaignFileError otherwise."""
    if not path.exists() and str(path) in shipped_campaigns():
        path = shipped_campaigns()[str(path)]
    return _check(read_document(path), path)


def parse_campaign(text: str, file: str = "<string>") -> Campaign:
    """The checked campaign of ``text``; errors name ``file`` (relative mission paths from the current folder)."""
    return _check(parse_document(text, file), Path(file))


def _check(doc: Document, path: Path) -> Campaign:
    if not isinstance(doc.data, dict):
        raise doc.error((), "expected a mapping with version: 1 and what to fly (scenarios, sitl) at the top")
    error = schema_error(doc)
    if error is not None:
        raise error
    data: dict[str, object] = doc.data
    if "scenarios" not in data and "sitl" not in data:
        raise doc.error((), "nothing to fly: give scenarios (in-process) and/or sitl (missions)")
    owners: dict[str, DocPath] = {}
    params = _fixed(doc, ("params",), owners)
    axes = [_axis(doc, name, owners) for name in data.get("grid", {})]  # type: ignore[union-attr]
    if "seeds" in data:
        axes.append(_seeds(doc, owners))
    sample = data.get("sample") or {}
    assert isinstance(sample, dict)
    distributions = [_distribution(doc, name, owners) for name in sample.get("params", {})]
    flights = [Flight("scenario", str(name)) for name in data.get("scenarios", [])]  # type: ignore[union-attr]
    flights += [_sitl(doc, i, path, owners) for i in range(len(data.get("sitl", [])))]  # type: ignore[arg-type]
    n_samples = int(sample.get("n", 1)) if distributions else 1
    count = len(flights) * n_samples * math.prod(len(a.values) for a in axes)
    if count > MAX_CASES:
        raise doc.error((), f"{count} cases, at most {MAX_CASES}")
    varied = [a.name for a in axes] + [d.name for d in distributions]
    return Campaign(
        file=str(path),
        name=str(data.get("name") or path.stem),
        description=str(data.get("description", "")),
        duration_s=float(data["duration_s"]) if "duration_s" in data else None,  # type: ignore[arg-type]
        params=tuple(params.items()),
        axes=tuple(axes),
        sample_n=n_samples if distributions else 0,
        sample_seed=int(sample.get("seed", 0)),
        distributions=tuple(distributions),
        flights=tuple(flights),
        figure=_figure(doc, varied),
    )


def _claim(doc: Document, name: str, path: DocPath, owners: dict[str, DocPath]) -> None:
    """A parameter may be set in one place only (fixed, a grid axis, sampled or seeds)."""
    if name in owners:
        first = owners[name]
        raise doc.error(path, f"{name} is already given at line {doc.line(first)} ({'.'.join(map(str, first[:1]))})")
    owners[name] = path


def _coerce(doc: Document, path: DocPath, name: str, value: object) -> ParamValue:
    try:
        return ParamSet.spec(name).coerce(value)
    except ParameterError as exc:
        raise doc.error(path, str(exc)) from None


def _fixed(doc: Document, path: DocPath, owners: dict[str, DocPath] | None) -> dict[str, ParamValue]:
    node: object = doc.data
    for part in path:
        node = node.get(part, {}) if isinstance(node, dict) else node[part]  # type: ignore[index]
    assert isinstance(node, Mapping)
    out: dict[str, ParamValue] = {}
    for name, value in node.items():
        if owners is not None:
            _claim(doc, name, path + (name,), owners)
        out[name] = _coerce(doc, path + (name,), name, value)
    return out


def _axis(doc: Document, name: str, owners: dict[str, DocPath]) -> Axis:
    path: DocPath = ("grid", name)
    _claim(doc, name, path, owners)
    spec = doc.data["grid"][name]  # type: ignore[index]
    if isinstance(spec, list):
        return Axis(name, tuple(_coerce(doc, path + (i,), name, v) for i, v in enumerate(spec)))
    lo, hi, n = float(spec["from"]), float(spec["to"]), int(spec["n"])
    log = spec.get("scale", "lin") == "log"
    if log and (lo <= 0.0 or hi <= 0.0):
        raise doc.error(path, f"scale: log needs from and to > 0, got {lo:g} and {hi:g}")
    for end in ("from", "to"):
        _coerce(doc, path + (end,), name, spec[end])
    values = np.geomspace(lo, hi, n) if log else np.linspace(lo, hi, n)
    if ParamSet.spec(name).type == "int":
        if not np.all(values == np.round(values)):
            raise doc.error(path, f"{name} is an integer parameter: from, to and n give values that are not integers")
        values = np.round(values)
    out = tuple(_coerce(doc, path, name, _round_sig(float(v))) for v in values)
    if len(set(out)) != len(out):
        raise doc.error(path, "the axis has a value twice")
    return Axis(name, out)


def _round_sig(x: float) -> float:
    """``x`` to 12 significant digits: geomspace(100, 1e5, 4) is 100, 1000, 10000, 100000, not 999.9999999999998."""
    return float(f"{x:.12g}")


def _seeds(doc: Document, owners: dict[str, DocPath]) -> Axis:
    path: DocPath = ("seeds",)
    _claim(doc, "SIM_SEED", path, owners)
    spec = doc.data["seeds"]  # type: ignore[index]
    values = list(range(int(spec))) if isinstance(spec, int) else list(spec)
    return Axis("SIM_SEED", tuple(_coerce(doc, path, "SIM_SEED", v) for v in values))


def _distribution(doc: Document, name: str, owners: dict[str, DocPath]) -> Distribution:
    path: DocPath = ("sample", "params", name)
    _claim(doc, name, path, owners)
    (kind, args), = doc.data["sample"]["params"][name].items()  # type: ignore[index]
    where = path + (kind,)
    spec = ParamSet.spec(name)
    if kind == "choice":
        return Distribution(name, kind, tuple(_coerce(doc, where + (i,), name, v) for i, v in enumerate(args)))
    lo, hi = float(args[0]), float(args[1])
    if kind == "normal":
        _coerce(doc, where + (0,), name, lo)
        if not hi > 0.0:
            raise doc.error(where + (1,), f"the standard deviation must be > 0, got {hi:g}")
        return Distribution(name, kind, (lo, hi))
    if spec.type == "int" and kind != "integers":
        raise doc.error(where, f"{name} is an integer parameter: sample it with integers: [lo, hi] or choice")
    ordered = lo <= hi if kind == "integers" else lo < hi
    if not ordered:
        raise doc.error(where, f"expected [lo, hi] with lo < hi, got [{lo:g}, {hi:g}]")
    if kind == "loguniform" and lo <= 0.0:
        raise doc.error(where, f"loguniform needs lo > 0, got {lo:g}")
    if kind == "integers" and (lo != int(lo) or hi != int(hi)):
        raise doc.error(where, "integers needs integer bounds")
    for i, end in enumerate((lo, hi)):
        _coerce(doc, where + (i,), name, end)
    return Distribution(name, kind, (lo, hi))


def _sitl(doc: Document, index: int, campaign_path: Path, owners: dict[str, DocPath]) -> Flight:
    from firmware_sim.io.mavlink.clock import parse_speed
    from gcs.mission_file import load_mission

    path: DocPath = ("sitl", index)
    entry = doc.data["sitl"][index]  # type: ignore[index]
    mission = _mission_path(str(entry["mission"]), campaign_path)
    if mission is None:
        raise doc.error(path + ("mission",), f"no mission file {entry['mission']!r} (a path relative to the campaign file, or a shipped mission's name)")
    try:
        load_mission(mission)
        parse_speed(str(entry.get("speed", "max")))
    except UavmError as exc:
        raise doc.error(path + ("mission" if "speed" not in str(exc) else "speed",), str(exc)) from None
    own = _fixed(doc, path + ("params",), None) if "params" in entry else {}
    for name in own:
        if name in owners and owners[name][0] != "params":
            raise doc.error(path + ("params", name), f"{name} varies on the grid or is sampled: it cannot be fixed for one flight")
    digest = hashlib.sha256(mission.read_bytes()).hexdigest()
    return Flight("sitl", str(entry["scenario"]), str(mission), digest, str(entry.get("speed", "max")), tuple(sorted(own.items())))


def _mission_path(text: str, campaign_path: Path) -> Path | None:
    candidates = [campaign_path.parent / text, Path(text)]
    if "/" not in text:
        shipped = Path(str(resources.files("gcs") / "missions"))
        candidates += [shipped / text, shipped / f"{text}.yaml"]
    return next((p.resolve() for p in candidates if p.is_file()), None)


def _figure(doc: Document, varied: list[str]) -> FigureSpec:
    spec = doc.data.get("figure", {})  # type: ignore[union-attr]
    assert isinstance(spec, dict)
    for key in ("x", "y"):
        if key in spec and spec[key] not in varied:
            raise doc.error(("figure", key), f"{spec[key]} does not vary in this campaign; it varies: {', '.join(varied) or 'nothing'}")
    for i, metric in enumerate(spec.get("metrics", [])):
        if metric not in METRIC_COLUMNS:
            raise doc.error(("figure", "metrics", i), f"unknown metric {metric!r}; metrics: {', '.join(METRIC_COLUMNS)}")
    x = spec.get("x", varied[0] if varied else None)
    y = spec.get("y", next((v for v in varied if v != x), None) if "x" not in spec or len(varied) > 1 else None)
    return FigureSpec(x, y, tuple(spec.get("metrics", DEFAULT_METRICS)), spec.get("log_x"), spec.get("log_y"))
