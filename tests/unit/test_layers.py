"""The layers: each package imports only the layers below it, and the core imports no I/O.

An AST walk over every ``.py`` file of ``uavm_sitl/``, ``firmware_sim/`` and ``gcs/`` that sees
every import: at module level and inside functions (``TYPE_CHECKING`` blocks too: a type is a
dependency), ``import x`` and ``from x import y`` (``y`` counts as the module ``x.y`` where that
is a file of the project), relative imports resolved against the file's package,
``importlib.import_module("...")`` / ``__import__("...")`` with a literal name, and any string
literal that is exactly the dotted name of a project module (the tables that feed a dynamic import,
as ``gcs.cli.COMMAND_MODULES``; a bare package name such as ``"gcs"`` is a word, not counted).
A violation is reported as ``file:line: source line (layer -> layer: what the layer may import)``.
"""

from __future__ import annotations

import ast
from dataclasses import dataclass
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
PACKAGES = ("uavm_sitl", "firmware_sim", "gcs")

LAYERS: dict[str, tuple[str, ...]] = {
    "contracts": (),
    "transport": ("contracts",),
    "core": ("contracts",),
    "io": ("contracts", "transport", "core"),
    "gcs": ("contracts", "transport"),
    "orchestration": ("contracts", "transport", "core", "io", "gcs"),
}
"""The layer table, the one place the order is written: each layer and the layers it may import
(besides itself). Lowest first: contracts < transport < core < io; the ground client ``gcs`` sits
on contracts and transport only (never the vehicle, never orchestration); orchestration may import
everything and nothing imports it. The core imports the contracts only: the transport is I/O
(Zenoh, sockets), and the core has none.

``MODULE_LAYERS`` maps a module to its layer by its longest dotted prefix; a package root
(``uavm_sitl``, ``firmware_sim``) is its own entry, matched exactly, at the lowest layer that
imports it implicitly (``uavm_sitl/__init__.py`` re-exports the contracts only; importing the core
runs ``firmware_sim/__init__.py``). ``CORE_FORBIDDEN`` are the modules the core must not import
(third-party and standard I/O, threads, processes, the clock)."""

MODULE_LAYERS: dict[str, str] = {
    "uavm_sitl": "contracts",
    "uavm_sitl.contracts": "contracts",
    "uavm_sitl.transport": "transport",
    "uavm_sitl.orchestration": "orchestration",
    "firmware_sim": "core",
    "firmware_sim.core": "core",
    "firmware_sim.io": "io",
    "gcs": "gcs",
}
EXACT_ONLY = frozenset({"uavm_sitl", "firmware_sim"})
CORE_FORBIDDEN = frozenset({
    "pymavlink", "zenoh", "mavsdk", "socket", "socketserver", "select", "selectors", "time",
    "threading", "subprocess", "multiprocessing", "asyncio",
})  # fmt: skip


@dataclass(frozen=True)
class Import:
    """One imported module, seen at ``line`` of a file, in the source lines ``text``."""

    module: str
    line: int
    text: str


def module_name(relative: Path) -> str:
    """``gcs/cli.py`` -> ``gcs.cli``; ``gcs/__init__.py`` -> ``gcs``."""
    parts = list(relative.with_suffix("").parts)
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def layer_of(module: str) -> str | None:
    """The layer of a project module (longest dotted prefix of :data:`MODULE_LAYERS`), None outside."""
    parts = module.split(".")
    for n in range(len(parts), 0, -1):
        prefix = ".".join(parts[:n])
        if prefix in MODULE_LAYERS and (prefix not in EXACT_ONLY or n == len(parts)):
            return MODULE_LAYERS[prefix]
    return None


def _is_project(module: str) -> bool:
    return module.partition(".")[0] in PACKAGES


def _resolve_relative(module: str | None, level: int, package: str) -> str:
    base = package.split(".")
    base = base[: len(base) - (level - 1)] if level > 1 else base
    return ".".join([*base, module] if module else base)


def imports_of(source: str, module: str, is_package: bool, known: frozenset[str]) -> list[Import]:
    """Every module ``source`` (the file of ``module``) imports, wherever the statement stands.

    ``known`` are the project's module names: ``from p import m`` imports ``p.m`` where that is one
    of them, and a string literal equal to a dotted one of them counts as an import of it.
    """
    tree = ast.parse(source)
    package = module if is_package else module.rpartition(".")[0]
    lines = source.splitlines()
    found: list[Import] = []
    seen: set[int] = set()  # the literal names of import calls, counted once (as the call)

    def add(name: str, node: ast.expr | ast.stmt) -> None:
        text = " ".join(line.strip() for line in lines[node.lineno - 1 : node.end_lineno])
        found.append(Import(name, node.lineno, text))

    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            for alias in node.names:
                add(alias.name, node)
        elif isinstance(node, ast.ImportFrom):
            base = _resolve_relative(node.module, node.level, package) if node.level else (node.module or "")
            for alias in node.names:
                sub = f"{base}.{alias.name}"
                add(sub if sub in known else base, node)
        elif isinstance(node, ast.Call) and _is_import_call(node):
            first = node.args[0] if node.args else None
            if isinstance(first, ast.Constant) and isinstance(first.value, str):
                seen.add(id(first))
                add(_literal_target(first.value, _package_argument(node) or package), node)
        elif isinstance(node, ast.Constant) and node.value in known and "." in node.value and id(node) not in seen:
            add(node.value, node)
    return found


def _literal_target(name: str, package: str) -> str:
    """The module ``import_module(name, package)`` loads."""
    bare = name.lstrip(".")
    return _resolve_relative(bare, len(name) - len(bare), package) if bare != name else name


def _is_import_call(node: ast.Call) -> bool:
    func = node.func
    name = func.attr if isinstance(func, ast.Attribute) else func.id if isinstance(func, ast.Name) else ""
    return name in {"import_module", "__import__"}


def _package_argument(node: ast.Call) -> str | None:
    for keyword in node.keywords:
        if keyword.arg == "package" and isinstance(keyword.value, ast.Constant):
            return str(keyword.value.value)
    if len(node.args) > 1 and isinstance(node.args[1], ast.Constant):
        return str(node.args[1].value)
    return None


def violations(relative: Path, source: str, known: frozenset[str]) -> list[str]:
    """The imports of the file ``relative`` (to the root) against the layer order, one line each."""
    module = module_name(relative)
    own = layer_of(module)
    if own is None:
        return [f"{relative}:1: {module} is in no layer (add it to MODULE_LAYERS)"]
    allowed = {own, *LAYERS[own]}
    found: list[str] = []
    for imp in imports_of(source, module, relative.name == "__init__.py", known):
        where = f"{relative}:{imp.line}: {imp.text}"
        if _is_project(imp.module):
            target = layer_of(imp.module)
            if target is None:
                found.append(f"{where} ({imp.module} is in no layer)")
            elif target not in allowed:
                found.append(f"{where} ({own} -> {target}: {own} may import {', '.join(sorted(allowed))})")
        elif own == "core" and imp.module.split(".")[0] in CORE_FORBIDDEN:
            found.append(f"{where} (core imports I/O or a clock: {imp.module})")
    return found


def project_files(root: Path = ROOT) -> list[Path]:
    return sorted(p.relative_to(root) for package in PACKAGES for p in (root / package).rglob("*.py"))


def known_modules(files: list[Path]) -> frozenset[str]:
    return frozenset(module_name(f) for f in files)


def check_tree(root: Path = ROOT) -> list[str]:
    """Every violation in the tree at ``root``."""
    files = project_files(root)
    known = known_modules(files)
    return [line for f in files for line in violations(f, (root / f).read_text(encoding="utf-8"), known)]


# --- the tree ---


def test_every_import_follows_the_layer_order() -> None:
    found = check_tree()
    assert not found, "imports against the layer order:\n" + "\n".join(found)


def test_the_walk_sees_the_tree() -> None:
    """Guards against a vacuous pass: files in every layer, and the imports the code is known to make."""
    files = project_files()
    assert {layer_of(module_name(f)) for f in files} == set(LAYERS)
    known = known_modules(files)
    cli = imports_of((ROOT / "gcs/cli.py").read_text(), "gcs.cli", False, known)
    assert {"gcs.commands", "gcs.monitor", "gcs.record", "uavm_sitl.contracts.errors"} <= {i.module for i in cli}


# --- the checker itself ---

KNOWN = frozenset({
    "gcs", "gcs.commands", "gcs.status", "firmware_sim", "firmware_sim.core", "firmware_sim.core.model",
    "firmware_sim.io", "firmware_sim.io.node", "uavm_sitl", "uavm_sitl.contracts", "uavm_sitl.contracts.params",
    "uavm_sitl.transport", "uavm_sitl.transport.ports", "uavm_sitl.orchestration", "uavm_sitl.orchestration.cli",
})  # fmt: skip


def test_a_gcs_module_importing_the_core_fails() -> None:
    """The check fails once an import against the order is added (here, to a real gcs module)."""
    files = project_files()
    known = known_modules(files)
    victim = Path("gcs/endpoints.py")
    source = (ROOT / victim).read_text(encoding="utf-8")
    assert violations(victim, source, known) == []
    lines = source.splitlines()
    found = violations(victim, "\n".join([*lines, "from firmware_sim.core.model import load_model"]), known)
    assert found == [f"gcs/endpoints.py:{len(lines) + 1}: from firmware_sim.core.model import load_model "
                     "(gcs -> core: gcs may import contracts, gcs, transport)"]  # fmt: skip


@pytest.mark.parametrize(
    "path, source",
    [
        ("gcs/status.py", "def run():\n    import firmware_sim.io.node\n"),
        ("gcs/status.py", "from firmware_sim import core\n"),
        ("gcs/status.py", "import importlib\nimportlib.import_module('uavm_sitl.orchestration.cli')\n"),
        ("gcs/status.py", "MODULES = ('gcs.commands', 'firmware_sim.io.node')\n"),
        ("gcs/status.py", "from typing import TYPE_CHECKING\nif TYPE_CHECKING:\n    from firmware_sim import core\n"),
        ("uavm_sitl/contracts/params.py", "from ..transport import ports\n"),
        ("uavm_sitl/contracts/params.py", "from uavm_sitl.orchestration import cli\n"),
        ("uavm_sitl/contracts/__init__.py", "from . import params\nfrom ..orchestration.cli import main\n"),
        ("uavm_sitl/__init__.py", "from uavm_sitl import transport\n"),
        ("firmware_sim/core/model.py", "from uavm_sitl.transport.ports import x\n"),
        ("firmware_sim/core/model.py", "from ..io import node\n"),
        ("firmware_sim/core/model.py", "def now():\n    import time\n    return time.monotonic()\n"),
        ("firmware_sim/core/model.py", "from pymavlink import mavutil\n"),
        ("firmware_sim/io/node.py", "import gcs.commands\n"),
        ("uavm_sitl/transport/ports.py", "import importlib\nimportlib.import_module('.io.node', 'firmware_sim')\n"),
    ],
)
def test_each_kind_of_import_is_seen(path: str, source: str) -> None:
    found = violations(Path(path), source, KNOWN)
    assert len(found) == 1 and found[0].startswith(f"{path}:"), found


@pytest.mark.parametrize(
    "path, source",
    [
        ("gcs/status.py", "from uavm_sitl.contracts.params import PARAMETERS\nfrom uavm_sitl.transport import ports\n"),
        ("gcs/status.py", "from . import commands\nimport mavsdk\n"),
        ("firmware_sim/io/node.py", "import time, socket\nfrom ..core import model\nfrom uavm_sitl import transport\n"),
        ("firmware_sim/core/model.py", "import numpy, pinocchio\nfrom . import model\nfrom uavm_sitl import Param\n"),
        ("uavm_sitl/orchestration/cli.py", "import gcs.commands, firmware_sim.io.node\n"),
    ],
)
def test_imports_along_the_order_pass(path: str, source: str) -> None:
    assert violations(Path(path), source, KNOWN) == []
