"""The campaign file, its cases, the table and one case's row: in-process, no Ray.

A bad file is one line ``FILE:LINE: reason`` and exit 2 before anything starts; the cases
and their hashes follow the file alone; the table reads back bit for bit, a row cut by a
kill dropped; a case that raises or diverges is a row with its error.
"""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

from uavm_sitl.contracts.errors import UavmError
from uavm_sitl.contracts.params import ParamSet
from uavm_sitl.orchestration.campaign import execute
from uavm_sitl.orchestration.campaign.cases import Case, expand
from uavm_sitl.orchestration.campaign.metrics_columns import METRIC_COLUMNS, flatten
from uavm_sitl.orchestration.campaign.runner import import_ray
from uavm_sitl.orchestration.campaign.spec import Flight, load_campaign, parse_campaign, shipped_campaigns
from uavm_sitl.orchestration.campaign.table import CSV_NAME, ResultTable, read_rows
from uavm_sitl.orchestration.cli import main
from uavm_sitl.orchestration.report import compute_metrics
from uavm_sitl.orchestration.scenarios import get_scenario
from uavm_sitl.orchestration.simulate import run_scenario

HEAD = "version: 1\nscenarios: [wall]\n"
BAD = [
    ("version: 1\nscenarios: [wall]\ngrdi:\n  ENV_WALL_K: [1]\n", 3, "grdi: unknown key (did you mean 'grid'?)"),
    (HEAD + "grid:\n  ENV_WALL_KK: [1, 2]\n", 4, "unknown parameter 'ENV_WALL_KK' (did you mean ENV_WALL_K?)"),
    (HEAD + "grid:\n  ENV_WALL_K:\n    - 100\n    - -5\n", 6, "grid.ENV_WALL_K[1]: ENV_WALL_K: -5.0 is outside [0, 1e+06] N/m"),
    ("version: 1\nscenarios: [wal]\n", 2, "'wal' is not one of free-flight, wall, springs"),
    ("version: 1\nname: x\n", 1, "nothing to fly"),
    (HEAD + "params: {ENV_WALL_K: 5}\ngrid:\n  ENV_WALL_K: [1, 2]\n", 5, "ENV_WALL_K is already given at line 3"),
    ("version: 2\nscenarios: [wall]\n", 1, "version: 2 is not supported"),
    ("version: 1\nscenarios: [wall\n", 2, "the file ends in the middle of something"),
    (HEAD + "name: &a [*a]\n", 3, "nested more than 32 levels deep"),  # a recursive alias (was a RecursionError)
    (HEAD + "duration_s: !!float fast\n", 3, "duration_s: 'fast' is not a valid !!float"),
    (HEAD + "duration_s: 2020-01-01\n", 3, "duration_s: expected a number, got a date"),
    (HEAD + "scenarios: [wall]\n", 3, "scenarios: duplicate key (first at line 2)"),
    (HEAD + "grid:\n  ENV_WALL_D: {from: 0, to: 10, n: 3, scale: log}\n", 4, "log needs from and to > 0"),
    (HEAD + "sample:\n  n: 3\n  params:\n    SIM_SEED: {uniform: [0, 10]}\n", 6, "integer parameter"),
    (HEAD + "sample:\n  n: 3\n  params:\n    EE_KP_T: {uniform: [0, 1.0e+5]}\n", 6, "EE_KP_T: 100000.0 is outside"),
    (HEAD + "sample:\n  n: 3\n  params:\n    EE_KP_T: {uniform: [0, 1e5]}\n", 6, "YAML reads a number with an exponent as text"),
    (HEAD + "grid:\n  EE_KP_T: [1, abc]\n", 4, "grid.EE_KP_T[1]: expected a number, got the text 'abc'"),
    (HEAD + "grid:\n  EE_KP_T: [1, 2]\nfigure: {x: EE_KD_T}\n", 5, "figure.x: EE_KD_T does not vary"),
    (HEAD + "duration_s: -1\n", 3, "duration_s: -1 must be > 0 s"),
    ("version: 1\nsitl:\n  - {scenario: wall, mission: nope.yaml}\n", 3, "sitl[0].mission: no mission file"),
    ("- 1\n", 1, "expected a mapping"),
]


@pytest.mark.parametrize(("text", "line", "reason"), BAD, ids=[b[2][:40] for b in BAD])
def test_a_bad_file_is_its_line_and_reason(text: str, line: int, reason: str) -> None:
    with pytest.raises(UavmError) as caught:
        parse_campaign(text, "c.yaml")
    assert str(caught.value).startswith(f"c.yaml:{line}: "), str(caught.value)
    assert reason in str(caught.value)


def test_a_bad_file_exits_2_and_starts_nothing(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    path = tmp_path / "bad.yaml"
    path.write_text(HEAD + "grid:\n  EE_KP_T: [100, 1.0e+9]\n")
    out = tmp_path / "out"
    assert main(["campaign", str(path), "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip()
    assert err == f"uavm-sitl: error: {path}:4: grid.EE_KP_T[1]: EE_KP_T: 1000000000.0 is outside [0, 10000] N/m"
    assert not out.exists()
    assert main(["campaign", str(tmp_path / "missing.yaml")]) == 2
    assert "cannot read the file" in capsys.readouterr().err


def test_the_shipped_campaigns_load() -> None:
    counts = {name: len(expand(load_campaign(path))) for name, path in shipped_campaigns().items()}
    assert counts == {"wall-stiffness-damping": 28, "gains": 18, "payload": 14, "sensed-seeds": 16, "gains-sampled": 40}


def test_the_cases_follow_the_file_alone() -> None:
    text = HEAD + "seeds: 2\ngrid:\n  ENV_WALL_K: {from: 100, to: 100000, n: 4, scale: log}\n" \
        "sample:\n  n: 3\n  seed: 7\n  params:\n    EE_KP_T: {uniform: [50, 150]}\n    SIM_PAYLOAD_M: {normal: [1, 5]}\n"
    first, again = expand(parse_campaign(text)), expand(parse_campaign(text))
    assert len(first) == 4 * 2 * 3
    assert [c.case_id for c in first] == [c.case_id for c in again]
    assert sorted({dict(c.params)["ENV_WALL_K"] for c in first}) == [100.0, 1000.0, 10000.0, 100000.0]
    assert all(0.0 <= dict(c.params)["SIM_PAYLOAD_M"] <= 7.0 for c in first)  # a normal, clipped to the bounds
    moved = Case(99, first[0].flight, first[0].duration_s, first[0].params)
    assert moved.case_id == first[0].case_id  # the place in the file is not the case
    duplicated = expand(parse_campaign(HEAD + "grid:\n  EE_KP_T: [100]\n  SIM_SEED: [0]\nparams: {EE_KD_T: 10}\n"))
    assert len(duplicated) == 1


def test_the_metric_columns_are_every_metrics_json_key() -> None:
    scenario = get_scenario("wall")
    result = run_scenario(scenario, ParamSet({"SIM_DT": 0.01}), duration_s=0.1)
    metrics = compute_metrics(scenario, result.series, result.wall_time_s) | {"parameters_changed": {}, "stopped_early": None}
    assert list(flatten(metrics)) == list(METRIC_COLUMNS)


def test_the_table_reads_back_bit_for_bit_and_drops_a_cut_row(tmp_path: Path) -> None:
    rows = [{"case_id": f"c{i}", "code_version": "v", "index": i, "status": "ok", "EE_KP_T": 0.1 + i / 3,
             "max_contact_force_N": 1 / 7 + i, "converged": i % 2 == 0, "pc_z_active_steps": i, "first_contact_time_s": None}
            for i in range(3)]  # fmt: skip
    table = ResultTable(tmp_path, ["EE_KP_T"], resume=False)
    table.append(rows)
    with pytest.raises(UavmError, match="--resume"):
        ResultTable(tmp_path, ["EE_KP_T"], resume=False)
    with (tmp_path / CSV_NAME).open("a") as stream:
        stream.write("c3,v,3,ok,,0.5")  # a row cut by a kill
    again = ResultTable(tmp_path, ["EE_KP_T", "EE_KD_T"], resume=True)
    assert again.done() == {("c0", "v"), ("c1", "v"), ("c2", "v")}
    for old, new in zip(rows, again.rows, strict=True):
        assert {k: new[k] for k in old} == old
        assert new["EE_KD_T"] == 10.0  # not set by the earlier campaign: it flew at its default
    import pyarrow.parquet as pq

    parquet = pq.read_table(tmp_path / "results.parquet").to_pylist()
    assert [r["max_contact_force_N"] for r in parquet] == [r["max_contact_force_N"] for r in rows]
    assert read_rows(tmp_path) == again.rows


def _case(**params: float) -> Case:
    return Case(0, Flight("scenario", "wall"), 1.0, tuple(sorted(params.items())))


def test_a_case_that_diverges_is_a_row_with_its_error() -> None:
    row = execute.run_case(_case(SIM_DT=0.01, EE_KD_T=1000.0), execute.code_version())
    assert row["status"] == "diverged"
    assert row["error"] == "non-finite state at t = 0.120 s; the run diverged"
    assert row["sim_time_s"] == pytest.approx(0.12)


def test_a_case_that_raises_is_a_row_with_its_error(monkeypatch: pytest.MonkeyPatch) -> None:
    def boom(*args: object, **kwargs: object) -> None:
        raise RuntimeError("the model\nbroke")

    monkeypatch.setattr("uavm_sitl.orchestration.simulate.run_scenario", boom)
    row = execute.run_case(_case(), execute.code_version())
    assert (row["status"], row["error"]) == ("failed", "RuntimeError: the model broke")
    stale = execute.run_case(_case(), "0" * 16)
    assert stale["status"] == "failed" and "code version" in stale["error"]


def test_help_imports_neither_ray_nor_pyarrow() -> None:
    code = ("import sys; from uavm_sitl.orchestration.cli import _build_parser; _build_parser(); "
            "print(sorted(m for m in ('ray', 'pyarrow', 'matplotlib', 'pinocchio') if m in sys.modules))")  # fmt: skip
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.strip() == "[]"


def test_without_ray_one_line_says_what_to_install(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setitem(sys.modules, "ray", None)
    with pytest.raises(UavmError, match=r"pip install 'uavm-sitl\[campaign\]'"):
        import_ray()
