"""The campaign's summary figure ``campaign.png``: its metrics over the parameters it varied, and where the PC acted.

Read from the folder's table and ``campaign.json`` (so ``uavm-sitl campaign --report DIR``
redraws it at any time, also of a campaign cut short). Per metric (``figure.metrics``, by
default the UAV's push-back, the contact-force peak and the final pitch) one panel over
``figure.x`` (and ``figure.y``):

- two parameters on a grid: a map, one cell per (x, y), its value written in it (the mean
  over the cases of the cell, e.g. seeds); a dot where the passivity controller acted
  (``pc_z_active_steps`` + ``pc_w_active_steps`` > 0), a hatched cell where the cases diverged
  or failed;
- one parameter: the metric against it, a filled marker where the PC acted;
- samples (too many distinct values for a map): a scatter over x and y coloured by the metric.

A cell's value is the last row of each case (a resumed campaign's latest code).

Interface: :func:`draw_campaign` ``(folder) -> Path | None`` (None: no finished case yet).
"""

from __future__ import annotations

import json
from collections import defaultdict
from pathlib import Path
from typing import Any

import numpy as np

from uavm_sitl.orchestration.campaign.table import is_number, read_rows

FIGURE_NAME = "campaign.png"
_MAP_CELLS = 400  # at most this many (x, y) cells make a map; more is a scatter


def draw_campaign(folder: Path) -> Path | None:
    """Draw ``folder/campaign.png`` from its table and campaign.json; its path, or None without rows."""
    described = json.loads((folder / "campaign.json").read_text())
    latest = {row["case_id"]: row for row in read_rows(folder)}  # the last row of each case
    rows = list(latest.values())
    if not rows:
        return None
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    spec = described["figure"]
    x, y, metrics = spec["x"], spec["y"], list(spec["metrics"])
    fig, axes = plt.subplots(1, len(metrics), figsize=(4.8 * len(metrics), 4.2), squeeze=False)
    for ax, metric in zip(axes[0], metrics, strict=True):
        if x is None:
            _bars(ax, rows, metric)
        elif y is None:
            _line(ax, rows, x, metric, spec.get("log_x"))
        elif len(_distinct(rows, x)) * len(_distinct(rows, y)) <= _MAP_CELLS:
            _map(fig, ax, rows, x, y, metric)
        else:
            _scatter(fig, ax, rows, x, y, metric, spec)
    counts = defaultdict(int)
    for row in rows:
        counts[row["status"]] += 1
    status = ", ".join(f"{n} {s}" for s, n in sorted(counts.items()))
    acted = sum(_pc_acted(r) for r in rows)
    fig.suptitle(f"campaign {described['name']}: {len(rows)} cases ({status}; the PC acted in {acted}); "
                 f"{described.get('description', '')}"[:200], fontsize=10)  # fmt: skip
    fig.tight_layout()
    path = folder / FIGURE_NAME
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def _distinct(rows: list[dict[str, Any]], name: str) -> list[Any]:
    return sorted({r.get(name) for r in rows if is_number(r.get(name))})


def _pc_acted(row: dict[str, Any]) -> bool:
    return bool((row.get("pc_z_active_steps") or 0) + (row.get("pc_w_active_steps") or 0))


def _log(values: list[float], wanted: bool | None) -> bool:
    if wanted is not None:
        return wanted
    return bool(values) and min(values) > 0 and max(values) / min(values) >= 100


def _map(fig: Any, ax: Any, rows: list[dict[str, Any]], x: str, y: str, metric: str) -> None:
    xs, ys = _distinct(rows, x), _distinct(rows, y)
    value = np.full((len(ys), len(xs)), np.nan)
    acted = np.zeros_like(value, dtype=bool)
    broken = np.zeros_like(acted)
    cells: dict[tuple[int, int], list[dict[str, Any]]] = defaultdict(list)
    for row in rows:
        if row.get(x) in xs and row.get(y) in ys:
            cells[(ys.index(row[y]), xs.index(row[x]))].append(row)
    for (i, j), group in cells.items():
        good = [r[metric] for r in group if r["status"] == "ok" and is_number(r.get(metric))]
        value[i, j] = np.mean(good) if good else np.nan
        acted[i, j] = any(_pc_acted(r) for r in group)
        broken[i, j] = any(r["status"] != "ok" for r in group)
    image = ax.imshow(value, origin="lower", aspect="auto", cmap="viridis")
    fig.colorbar(image, ax=ax, shrink=0.85)
    for i in range(len(ys)):
        for j in range(len(xs)):
            if broken[i, j]:
                ax.add_patch(_hatch(j, i))
            if np.isfinite(value[i, j]) and len(xs) * len(ys) <= 64:
                ax.text(j, i + 0.22, f"{value[i, j]:.3g}", ha="center", va="center", fontsize=7, color="w")
    jj, ii = np.nonzero(acted.T)
    if jj.size:
        ax.plot(jj, ii - 0.15, "o", ms=5, mfc="#ff4d4d", mec="k", mew=0.5, ls="", label="PC acted")
        ax.legend(loc="upper right", fontsize=7, framealpha=0.8)
    ax.set_xticks(range(len(xs)), [_tick(v) for v in xs], rotation=45 if len(xs) > 6 else 0, fontsize=8)
    ax.set_yticks(range(len(ys)), [_tick(v) for v in ys], fontsize=8)
    ax.set_xlabel(x)
    ax.set_ylabel(y)
    ax.set_title(metric, fontsize=9)


def _tick(value: float) -> str:
    """3 significant digits, never an exponent: 316, 3160, 100000."""
    return np.format_float_positional(value, precision=3, unique=False, fractional=False, trim="-")


def _hatch(j: int, i: int) -> Any:
    from matplotlib.patches import Rectangle

    return Rectangle((j - 0.5, i - 0.5), 1, 1, fill=False, hatch="xx", edgecolor="0.6", lw=0)


def _line(ax: Any, rows: list[dict[str, Any]], x: str, metric: str, log_x: bool | None) -> None:
    ok = sorted((r for r in rows if r["status"] == "ok" and is_number(r.get(x)) and is_number(r.get(metric))), key=lambda r: r[x])
    xs = [r[x] for r in ok]
    ax.plot(xs, [r[metric] for r in ok], "-", color="0.6", lw=0.8)
    for acted in (False, True):
        pts = [r for r in ok if _pc_acted(r) == acted]
        ax.plot([r[x] for r in pts], [r[metric] for r in pts], "o", ms=5, mfc="#ff4d4d" if acted else "w", mec="k", ls="",
                label="PC acted" if acted else "PC idle")  # fmt: skip
    for r in rows:
        if r["status"] != "ok" and is_number(r.get(x)):
            ax.axvline(r[x], color="r", lw=0.6, ls=":")
    if _log(xs, log_x):
        ax.set_xscale("log")
    ax.set_xlabel(x)
    ax.set_title(metric, fontsize=9)
    ax.legend(fontsize=7)
    ax.grid(alpha=0.3)


def _scatter(fig: Any, ax: Any, rows: list[dict[str, Any]], x: str, y: str, metric: str, spec: dict[str, Any]) -> None:
    ok = [r for r in rows if r["status"] == "ok" and all(is_number(r.get(k)) for k in (x, y, metric))]
    points = ax.scatter([r[x] for r in ok], [r[y] for r in ok], c=[r[metric] for r in ok], s=22, cmap="viridis",
                        edgecolors=["#ff4d4d" if _pc_acted(r) else "k" for r in ok], linewidths=0.8)  # fmt: skip
    fig.colorbar(points, ax=ax, shrink=0.85)
    bad = [r for r in rows if r["status"] != "ok" and is_number(r.get(x)) and is_number(r.get(y))]
    ax.plot([r[x] for r in bad], [r[y] for r in bad], "x", color="r", ls="", label="diverged or failed")
    if _log([r[x] for r in ok], spec.get("log_x")):
        ax.set_xscale("log")
    if _log([r[y] for r in ok], spec.get("log_y")):
        ax.set_yscale("log")
    ax.set_xlabel(x)
    ax.set_ylabel(y)
    ax.set_title(f"{metric} (red edge: PC acted)", fontsize=9)


def _bars(ax: Any, rows: list[dict[str, Any]], metric: str) -> None:
    ok = [r for r in rows if r["status"] == "ok" and is_number(r.get(metric))]
    ax.bar(range(len(ok)), [r[metric] for r in ok], color=["#ff4d4d" if _pc_acted(r) else "0.5" for r in ok])
    ax.set_xticks(range(len(ok)), [r["flight"] for r in ok], rotation=45, fontsize=7)
    ax.set_title(metric, fontsize=9)
