"""The package as a user installs it: ``pip install .`` (no extras, not editable) into a fresh venv.

A copy of the checkout is installed (so the checkout gets no ``build/``) with the venv's own pip,
then the three scripts' ``--help``, every ``uavm-gcs`` and ``uavm-sitl`` sub-command's ``--help``
(through the installed entry points, in one process) and a few real commands run from that venv,
in a folder outside the checkout and without ``PYTHONPATH``, so only what was installed is used.

The wheels come from the wheelhouse ``make setup`` fills (``.venv/wheels``, or
``$UAVM_WHEELHOUSE``), offline; without one, or if it lacks a wheel, from the package index
(minutes more). ``--no-compile`` leaves byte-compiling to the first import (the install's
slowest part on 2 cores otherwise).
"""

from __future__ import annotations

import json
import os
import shutil
import socket
import subprocess
import sys
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import pytest

pytestmark = pytest.mark.packaging

ROOT = Path(__file__).resolve().parents[2]
INSTALL_TIMEOUT_S = 1800
COMMAND_TIMEOUT_S = 300
NOT_SOURCE = (".git", ".venv", "runs", "build", "*.egg-info", "__pycache__", ".pytest_cache", ".hypothesis")


@dataclass(frozen=True)
class Venv:
    """A fresh venv with the project installed; ``pip_output`` is what ``pip install -v`` printed."""

    path: Path
    cwd: Path
    pip_output: str

    def run(self, program: str, *args: str) -> subprocess.CompletedProcess[str]:
        return subprocess.run([str(self.path / "bin" / program), *args], capture_output=True, text=True,
                              timeout=COMMAND_TIMEOUT_S, cwd=self.cwd, env=_clean_env(), check=False)  # fmt: skip

    def python(self, code: str) -> object:
        out = self.run("python", "-c", code)
        assert out.returncode == 0, out.stderr
        return json.loads(out.stdout)


def _clean_env() -> dict[str, str]:
    """This environment without what would put the checkout or another venv on the path."""
    return {k: v for k, v in os.environ.items() if k not in {"PYTHONPATH", "PYTHONHOME", "VIRTUAL_ENV"}}


def _wheelhouse() -> Path | None:
    folder = Path(os.environ.get("UAVM_WHEELHOUSE") or Path(sys.prefix) / "wheels")
    return folder if any(folder.glob("*.whl")) else None


def _pip_install(venv: Path, source: Path, cwd: Path) -> subprocess.CompletedProcess[str]:
    pip = [str(venv / "bin" / "python"), "-m", "pip", "install", "-v", "--no-compile"]

    def install(*options: str) -> subprocess.CompletedProcess[str]:
        return subprocess.run([*pip, *options, str(source)], capture_output=True, text=True, cwd=cwd,
                              env=_clean_env(), timeout=INSTALL_TIMEOUT_S, check=False)  # fmt: skip

    wheels = _wheelhouse()
    if wheels is not None:
        offline = install("--no-index", "--find-links", str(wheels))
        if offline.returncode == 0:
            return offline
    return install()


@pytest.fixture(scope="module")
def venv(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Venv]:
    base = tmp_path_factory.mktemp("install")
    try:
        yield _installed(base)
    finally:
        shutil.rmtree(base, ignore_errors=True)  # some 700 MB


def _installed(base: Path) -> Venv:
    source = base / "source"
    shutil.copytree(ROOT, source, ignore=shutil.ignore_patterns(*NOT_SOURCE))
    subprocess.run([sys.executable, "-m", "venv", str(base / "venv")], check=True, timeout=COMMAND_TIMEOUT_S,
                   env=_clean_env())  # fmt: skip
    work = base / "work"
    work.mkdir()
    out = _pip_install(base / "venv", source, work)
    assert out.returncode == 0, out.stdout[-3000:] + out.stderr[-3000:]
    return Venv(base / "venv", work, out.stdout + out.stderr)


def _free_udp_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as sock:
        sock.bind(("127.0.0.1", 0))
        return int(sock.getsockname()[1])


def _one_line_error(out: subprocess.CompletedProcess[str]) -> str:
    assert out.returncode == 2, (out.stdout, out.stderr)
    assert "Traceback" not in out.stderr and len(out.stderr.strip().splitlines()) == 1, out.stderr
    return out.stderr.strip()


HELPS = """
import contextlib, importlib.metadata as md, io, json
scripts = {ep.name: ep for ep in md.distribution("uavm-sitl").entry_points if ep.group == "console_scripts"}
from gcs.cli import build_parser as gcs_parser
from uavm_sitl.orchestration.cli import _build_parser as sitl_parser
def paths(parser, prefix=()):
    subs = [a for a in parser._actions if a.__class__.__name__ == "_SubParsersAction"]
    if not subs:
        return [list(prefix)]
    return [p for name, sub in subs[0].choices.items() for p in paths(sub, (*prefix, name))]
seen = {}
for program, parser in (("uavm-gcs", gcs_parser()), ("uavm-sitl", sitl_parser())):
    main = scripts[program].load()
    for path in paths(parser):
        out = io.StringIO()
        with contextlib.redirect_stdout(out), contextlib.redirect_stderr(out):
            try:
                main([*path, "--help"])
                code = None
            except SystemExit as exc:
                code = exc.code
        seen[" ".join([program, *path])] = [code, out.getvalue().split("\\n", 1)[0]]
print(json.dumps({"scripts": sorted(scripts), "helps": seen}))
"""

INSTALLED = """
import importlib.metadata as md, json, pathlib, re
import firmware_sim, gcs, uavm_sitl
dist = md.distribution("uavm-sitl")
print(json.dumps({
    "packages": [str(pathlib.Path(m.__file__).parent) for m in (uavm_sitl, firmware_sim, gcs)],
    "license": dist.metadata["License-Expression"],
    "license_files": [str(f) for f in dist.files if f.name == "LICENSE"],
    "requires": sorted(re.split(r"[<>=!~;\\[ ]", r)[0] for r in dist.requires if "extra ==" not in r),
    "mission": str(pathlib.Path(gcs.__file__).parent / "missions" / "wall.yaml"),
}))
"""


def test_pip_prints_no_deprecation_warning(venv: Venv) -> None:
    assert "Successfully installed" in venv.pip_output
    assert [line for line in venv.pip_output.splitlines() if "deprecat" in line.lower()] == []


def test_the_packages_license_and_typing_are_installed(venv: Venv) -> None:
    found = venv.python(INSTALLED)
    assert isinstance(found, dict)
    site = venv.path.resolve()
    for package in found["packages"]:
        assert Path(package).resolve().is_relative_to(site), package  # not the checkout
        assert (Path(package) / "py.typed").is_file()
    assert found["license"] == "BSD-3-Clause"
    assert found["license_files"]
    assert "mavsdk" in found["requires"] and "pytest" not in found["requires"]


def test_every_command_has_help(venv: Venv) -> None:
    """The three scripts' ``--help`` as processes; every sub-command's through its script's entry point."""
    for program in ("uavm-gcs", "uavm-sitl", "firmware-sim"):
        out = venv.run(program, "--help")
        assert out.returncode == 0 and out.stdout.startswith(f"usage: {program}"), (program, out.stderr)
    found = venv.python(HELPS)
    assert isinstance(found, dict)
    assert found["scripts"] == ["firmware-sim", "uavm-gcs", "uavm-sitl"]
    helps: dict[str, list[object]] = found["helps"]
    assert {"uavm-gcs status", "uavm-gcs params list", "uavm-gcs mission run", "uavm-gcs monitor"} <= set(helps)
    assert {"uavm-sitl model", "uavm-sitl params", "uavm-sitl scenario", "uavm-sitl report"} <= set(helps)
    wrong = {c: r for c, r in helps.items() if r[0] != 0 or not str(r[1]).startswith(f"usage: {c}")}
    assert wrong == {}


def test_real_commands(venv: Venv) -> None:
    params = venv.run("uavm-sitl", "params", "--json")
    assert params.returncode == 0, params.stderr
    assert {"EE_KP_T", "MIS_TAKEOFF_ALT"} <= {row["name"] for row in json.loads(params.stdout)}

    model = venv.run("uavm-sitl", "model")
    assert model.returncode == 0, model.stderr
    urdf = Path(model.stdout.split("URDF:", 1)[1].split()[0])
    assert urdf.name == "uavm.urdf" and urdf.resolve().is_relative_to(venv.path.resolve())

    url = f"udpin://127.0.0.1:{_free_udp_port()}"
    nothing = ["--connect", url, "--timeout", "0.5"]
    no_vehicle = f"uavm-gcs: error: no vehicle at {url} within 0.5 s"
    assert _one_line_error(venv.run("uavm-gcs", "status", *nothing)) == no_vehicle
    found = venv.python(INSTALLED)
    assert isinstance(found, dict)
    upload = venv.run("uavm-gcs", "mission", "upload", found["mission"], *nothing)  # validated by the shipped schema
    assert _one_line_error(upload) == no_vehicle
    (venv.cwd / "flight.mcap").write_bytes(b"")  # without the view extra the 3D view says what to install, first
    no_view = "uavm-gcs: error: the 3D view needs the Rerun SDK: pip install 'uavm-sitl[view]'"
    assert _one_line_error(venv.run("uavm-gcs", "rrd", "flight.mcap")) == no_view
    assert _one_line_error(venv.run("uavm-gcs", "view", "--web", "0", *nothing)) == no_view  # before any vehicle

    from uavm_sitl.transport.ports import free_layout

    layout = free_layout()
    vehicle = venv.run("firmware-sim", *layout.args(), "--zenoh-mode", "off", "--speed", "max", "--start", "ground",
                       "--duration", "0.5")  # fmt: skip
    assert vehicle.returncode == 0, vehicle.stderr
    assert "firmware-sim: stopped at t = 0.500 s" in vehicle.stdout + vehicle.stderr
