from __future__ import annotations

import math
from pathlib import Path

import pytest

from uavm_sitl.contracts.errors import ParameterError
from uavm_sitl.contracts.params import PARAMETERS, ParamSet, parse_assignments


def test_every_parameter_is_mavlink_legal_and_documented() -> None:
    assert len(PARAMETERS) > 30
    for p in PARAMETERS.values():
        assert len(p.name) <= 16 and p.name.upper() == p.name
        assert p.min <= p.default <= p.max
        assert p.doc


def test_paper_gains_are_the_defaults() -> None:
    p = ParamSet()
    assert (p["EE_KP_T"], p["EE_KP_R"], p["EE_KD_T"], p["EE_KD_R"]) == (100.0, 100.0, 10.0, 10.0)
    assert p["ENV_WALL_X"] == 0.4 and p["ENV_WALL_K"] == 1000.0 and p["ENV_SPRING_K"] == 1000.0


def test_rotational_gains_exceed_translational_ones() -> None:
    # Paper, Section III-B: D_w, D_phi larger than D_r,p, D_r,i.
    p = ParamSet()
    rotational = min(p["UAV_DW_X"], p["UAV_DW_Y"], p["UAV_DPHI_RP"])
    translational = max(p["UAV_DRP_XY"], p["UAV_DRI_XY"])
    assert rotational > translational


@pytest.mark.parametrize(
    "name, value, message",
    [
        ("UAV_DZ", "nan", "not finite"),
        ("UAV_DZ", math.inf, "not finite"),
        ("UAV_DZ", -1, "outside"),
        ("UAV_DZ", "abc", "not a number"),
        ("PC_Z_EN", 0.5, "not an integer"),
        ("PC_Z_EN", 2, "outside"),
        ("NOPE", 1, "unknown parameter"),
    ],
)
def test_invalid_values_are_refused_and_change_nothing(name: str, value: object, message: str) -> None:
    p = ParamSet()
    before = dict(p)
    with pytest.raises(ParameterError, match=message):
        p.set(name, value)
    assert dict(p) == before


def test_update_is_all_or_nothing() -> None:
    p = ParamSet()
    with pytest.raises(ParameterError):
        p.update({"UAV_DZ": 10, "EE_KP_T": "nan"})
    assert p["UAV_DZ"] == PARAMETERS["UAV_DZ"].default


def test_unknown_name_suggests_the_closest() -> None:
    with pytest.raises(ParameterError, match="did you mean UAV_DZ"):
        ParamSet().set("UAV_DZZ", 1)


def test_file_round_trip(tmp_path: Path) -> None:
    p = ParamSet({"UAV_DZ": 123.0, "PC_Z_EN": 0})
    path = tmp_path / "p.yaml"
    p.save(path)
    q = ParamSet()
    q.load(path)
    assert dict(q) == dict(p)


@pytest.mark.parametrize("text", ["UAV_DZ: [1, 2]\n", "- 1\n- 2\n", "UAV_DZ: 1\nBOGUS: 2\n", "UAV_DZ: {\n"])
def test_broken_files_are_refused_with_the_file_name(tmp_path: Path, text: str) -> None:
    path = tmp_path / "bad.yaml"
    path.write_text(text)
    p = ParamSet()
    with pytest.raises(ParameterError, match="bad.yaml"):
        p.load(path)
    assert dict(p) == dict(ParamSet())


def test_parse_assignments() -> None:
    assert parse_assignments(["uav_dz=5", "EE_KP_T = 3"]) == {"UAV_DZ": "5", "EE_KP_T": " 3"}
    with pytest.raises(ParameterError, match="KEY=VALUE"):
        parse_assignments(["UAV_DZ"])


@pytest.mark.parametrize(
    ("text", "error"),
    [
        ("UAV_DZ: 250\nEE_KP_T: 1e9\n", ":2: EE_KP_T: 1000000000.0 is outside [0, 10000] N/m"),
        ("UAV_DZ: 250\nUAV_DZ: 3\n", ":2: UAV_DZ appears twice"),
        ("UAV_DZ: [1, 2]\n", ":1: expected NAME: value"),
        ("UAV_DZ: 250\nEE_KPX: 3\n", ":2: unknown parameter 'EE_KPX' (did you mean EE_KP_T?)"),
        ("UAV_DZ: abc\n", ":1: UAV_DZ: 'abc' is not a number"),
        ("UAV_DZ: 2\n  bad: [\n", ":2: not valid YAML: mapping values are not allowed here"),
        ("- UAV_DZ\n", ": expected a mapping of NAME: value"),
    ],
)
def test_a_bad_parameter_file_names_file_and_line_and_changes_nothing(tmp_path: Path, text: str, error: str) -> None:
    path = tmp_path / "params.yaml"
    path.write_text(text)
    params = ParamSet()
    with pytest.raises(ParameterError) as caught:
        params.load(path)
    assert str(caught.value) == f"{path}{error}"
    assert params.changed() == {}
