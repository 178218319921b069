"""``uavm-sitl campaign``: its arguments, the run from the file to the table and the figure, its messages.

    uavm-sitl campaign FILE.yaml [--out DIR] [--address ADDR] [--workers N] [--resume] [--no-progress]
    uavm-sitl campaign --report DIR

Everything is checked before anything starts (the file, ``--workers``, the output folder,
that Ray and pyarrow are installed): a fault is one line and exit 2. The output folder
(default ``runs/campaign-NAME``) gets ``campaign.json`` (the campaign as read, the code
version), ``results.csv`` / ``results.parquet`` (:mod:`.table`) and ``campaign.png``
(:mod:`.figure`). Exit 0 when every case has a row (whatever its status), 130 on Ctrl-C
(the finished cases kept: ``--resume`` runs the rest).

Interface: :func:`register` (adds ``campaign`` to the ``uavm-sitl`` parser), :func:`run_campaign_command`.
"""

from __future__ import annotations

import argparse
import json
import sys
from dataclasses import asdict
from pathlib import Path
from typing import Any

from uavm_sitl.contracts.errors import UavmError
from uavm_sitl.orchestration.folders import make_output_folder

CAMPAIGN_JSON = "campaign.json"


def register(subparsers: Any) -> None:
    """Add ``campaign`` to ``uavm-sitl`` (nothing heavy is imported here: ``--help`` stays fast)."""
    p = subparsers.add_parser(
        "campaign", help="fly a campaign file's cases (parameter grid, samples, seeds) on Ray; one table, one figure",
        description="Fly every case of a campaign file on Ray (a local cluster on this machine's cores, or --address / "
        "RAY_ADDRESS), one row per case in results.csv and results.parquet, and draw campaign.png.",
    )  # fmt: skip
    p.add_argument("file", nargs="?", type=Path, metavar="FILE.yaml", help="the campaign file (or a shipped campaign's name)")
    p.add_argument("--out", type=Path, default=None, metavar="DIR", help="output folder (default runs/campaign-NAME)")
    p.add_argument("--address", default=None, metavar="ADDR", help="a Ray cluster's address (default RAY_ADDRESS, else a local cluster)")
    p.add_argument("--workers", type=int, default=None, metavar="N", help="cases at a time (default every CPU of the cluster)")
    p.add_argument("--resume", action="store_true", help="continue the campaign in --out: run only the cases it has no row for")
    p.add_argument("--report", type=Path, default=None, metavar="DIR", help="redraw DIR's campaign.png from its table and stop")
    p.add_argument("--no-progress", action="store_true", help="a line per case instead of the progress bar")
    p.set_defaults(run=run_campaign_command)


def run_campaign_command(args: argparse.Namespace) -> int:
    """``uavm-sitl campaign``; see the module docstring."""
    if args.report is not None:
        if args.file is not None:
            raise UavmError("campaign: give FILE.yaml or --report DIR, not both")
        return _redraw(args.report)
    if args.file is None:
        raise UavmError("campaign: give a campaign file (FILE.yaml), or --report DIR")
    from uavm_sitl.orchestration.campaign.cases import code_version, expand
    from uavm_sitl.orchestration.campaign.runner import import_ray
    from uavm_sitl.orchestration.campaign.spec import load_campaign

    campaign = load_campaign(args.file)
    if args.workers is not None and args.workers < 1:
        raise UavmError(f"--workers must be >= 1, got {args.workers}")
    cases = expand(campaign)
    import_ray()
    _import_pyarrow()
    out = args.out if args.out is not None else Path("runs") / f"campaign-{campaign.name}"
    return _run(campaign, cases, code_version(), out, args)


def _import_pyarrow() -> None:
    try:
        import pyarrow  # noqa: F401
    except ImportError:
        raise UavmError("the campaign command needs Ray and pyarrow: pip install 'uavm-sitl[campaign]'") from None


def _run(campaign: Any, cases: list[Any], version: str, out: Path, args: argparse.Namespace) -> int:
    from uavm_sitl.orchestration.campaign.progress import CampaignProgress
    from uavm_sitl.orchestration.campaign.runner import run_on_ray
    from uavm_sitl.orchestration.campaign.table import ResultTable

    make_output_folder(out)
    varied = campaign.varied()
    names = list(dict.fromkeys([*varied, *(name for case in cases for name, _ in case.params)]))
    table = ResultTable(out, names, resume=args.resume)
    (out / CAMPAIGN_JSON).write_text(json.dumps(_describe(campaign, len(cases), version), indent=2) + "\n")
    done = table.done()
    todo = [c for c in cases if (c.case_id, version) not in done]
    bar = CampaignProgress(len(cases), len(cases) - len(todo), enabled=not args.no_progress and sys.stderr.isatty())

    def on_rows(batch: list[tuple[Any, dict[str, Any]]]) -> None:
        finished = [(case, _full_row(case, row, version)) for case, row in batch if row.get("status") != "interrupted"]
        table.append([row for _, row in finished])
        for case, row in finished:
            bar.finished(row, case.describe(varied))
        if not batch:
            bar.tick()

    interrupted = False
    with bar:
        if todo:
            try:
                run_on_ray(todo, version, args.address, args.workers, on_rows, on_start=bar.started)
            except KeyboardInterrupt:
                interrupted = True
        else:
            print(f"uavm-sitl campaign: all {len(cases)} cases are in {out / 'results.csv'}", file=sys.stderr)
    figure = _figure(out)
    statuses = [r["status"] for r in table.rows if (r["case_id"], r["code_version"]) in {(c.case_id, version) for c in cases}]
    counts = ", ".join(f"{statuses.count(s)} {s}" for s in ("ok", "diverged", "failed"))
    print(f"uavm-sitl campaign: {campaign.name}: {len(statuses)}/{len(cases)} cases ({counts}); "
          f"{bar.done} run now in {bar.span_s:.1f} s ({bar.rate_per_min:.1f} cases/min)")  # fmt: skip
    print(f"wrote {out / 'results.csv'}, {out / 'results.parquet'}" + (f", {figure}" if figure else ""))
    if interrupted:
        print(f"uavm-sitl campaign: interrupted; the finished cases are kept: uavm-sitl campaign {args.file} --out {out} --resume",
              file=sys.stderr)  # fmt: skip
        return 130
    return 0


def _figure(out: Path) -> Path | None:
    """campaign.png, or a warning: the table is the campaign's result, the figure a view of it."""
    from uavm_sitl.orchestration.campaign.figure import draw_campaign

    try:
        return draw_campaign(out)
    except Exception as exc:
        print(f"uavm-sitl campaign: warning: no figure ({type(exc).__name__}: {exc}); `--report {out}` redraws it", file=sys.stderr)
        return None


def _full_row(case: Any, row: dict[str, Any], version: str) -> dict[str, Any]:
    """The case's columns (what it is), then the worker's row (how it ended)."""
    base = {"case_id": case.case_id, "code_version": version, "index": case.index, "flight": case.flight.label,
            "duration_s": case.duration_s, **dict(case.params)}  # fmt: skip
    return base | {k: v for k, v in row.items() if v is not None or k not in base}


def _describe(campaign: Any, n_cases: int, version: str) -> dict[str, Any]:
    data = asdict(campaign)
    data["cases"] = n_cases
    data["code_version"] = version
    return data


def _redraw(folder: Path) -> int:
    from uavm_sitl.orchestration.campaign.figure import draw_campaign

    if not (folder / "results.csv").is_file() or not (folder / CAMPAIGN_JSON).is_file():
        raise UavmError(f"{folder}: no campaign here (results.csv and {CAMPAIGN_JSON})")
    figure = draw_campaign(folder)
    print(f"wrote {figure}" if figure else f"uavm-sitl campaign: {folder}: no finished case to draw")
    return 0
