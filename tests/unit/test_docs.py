"""The Markdown documentation: the README stays short, and what the pages point at exists.

Checked in README.md, docs/*.md and the Markdown files in the packages (gcs/missions/README.md,
firmware_sim/core/*/README.md):

- every relative link and image resolves to a file or folder of the repository, and a
  ``#fragment`` to a heading of the Markdown file it names (GitHub's heading anchors);
- every repository path written in the text (``firmware_sim/io/node.py``,
  ``tests/sitl/test_validation*.py``) exists;
- every dotted reference to the project's code (``uavm_sitl.transport.zenoh_client.subscribe``)
  names a module, and the name after it is defined at the top level of that module;
- nothing refers to files outside the repository (``DESIGN.md``, ``shared/``).
"""

from __future__ import annotations

import ast
import re
from functools import cache
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
README_MAX_BYTES = 12_500
PACKAGES = ("uavm_sitl", "firmware_sim", "gcs")


def markdown_files() -> list[Path]:
    files = [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]
    for top in (*PACKAGES, "tests", "tools"):
        files += sorted((ROOT / top).rglob("*.md"))
    return files


FILES = markdown_files()
IDS = [str(path.relative_to(ROOT)) for path in FILES]

_FENCE = re.compile(r"^```.*?^```", re.S | re.M)
_LINK = re.compile(r"!?\[(?:[^\]\[]|\[[^\]]*\])*\]\(\s*<?([^)\s>]+)>?(?:\s+\"[^\"]*\")?\s*\)")
_REFERENCE = re.compile(r"^\s*\[[^\]]+\]:\s*(\S+)", re.M)
_PATH = re.compile(r"(?<![\w./-])((?:uavm_sitl|firmware_sim|gcs|tests|tools|docs|\.ci)/[\w./*-]*[\w*/])")
_DOTTED = re.compile(r"(?<![\w./-])((?:uavm_sitl|firmware_sim|gcs)(?:\.\w+)+)")
_OUTSIDE = re.compile(r"DESIGN\.md|(?<![\w.-])shared/")


def prose(text: str) -> str:
    """The text without fenced code blocks (links there are not links)."""
    return _FENCE.sub("", text)


def slug(heading: str) -> str:
    """GitHub's anchor of a heading: lower case, punctuation dropped, spaces to hyphens."""
    text = re.sub(r"[`*_]|\[([^\]]*)\]\([^)]*\)", lambda m: m.group(1) or "", heading.strip().lower())
    return re.sub(r"[^\w\- ]", "", text).replace(" ", "-")


@cache
def anchors(path: Path) -> frozenset[str]:
    seen: dict[str, int] = {}
    found = set()
    for line in prose(path.read_text(encoding="utf-8")).splitlines():
        match = re.match(r"^#{1,6}\s+(.*?)\s*#*\s*$", line)
        if match:
            base = slug(match.group(1))
            count = seen.get(base, 0)
            seen[base] = count + 1
            found.add(base if count == 0 else f"{base}-{count}")
    return frozenset(found)


def link_fault(source: Path, target: str) -> str | None:
    """Why a link target of ``source`` does not resolve, or None."""
    if re.match(r"^[a-z][a-z0-9+.-]*:", target, re.I):  # https:, mailto:
        return None
    name, _, fragment = target.partition("#")
    path = (source.parent / name).resolve() if name else source
    if not path.exists():
        return f"{target}: no such file"
    if ROOT not in path.parents and path != ROOT:
        return f"{target}: outside the repository"
    if fragment and path.suffix == ".md" and fragment not in anchors(path):
        return f"{target}: no heading #{fragment} in {path.relative_to(ROOT)}"
    return None


@cache
def top_level_names(module: Path) -> frozenset[str]:
    names: set[str] = set()
    for node in ast.parse(module.read_text(encoding="utf-8")).body:
        if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef, ast.ClassDef)):
            names.add(node.name)
        elif isinstance(node, (ast.Assign, ast.AnnAssign)):
            targets = node.targets if isinstance(node, ast.Assign) else [node.target]
            names.update(n.id for t in targets for n in ast.walk(t) if isinstance(n, ast.Name))
        elif isinstance(node, (ast.Import, ast.ImportFrom)):
            names.update((alias.asname or alias.name).split(".")[0] for alias in node.names)
    return frozenset(names)


def dotted_fault(reference: str) -> str | None:
    """Why ``package.module.name`` does not name the project's code, or None."""
    parts = reference.split(".")
    path = ROOT
    for i, part in enumerate(parts):
        if (path / part / "__init__.py").exists():
            path = path / part
            continue
        if (path / f"{part}.py").exists():
            return None if i == len(parts) - 1 else _name_fault(reference, path / f"{part}.py", parts[i + 1])
        if part in top_level_names(path / "__init__.py"):
            return None
        return f"{reference}: no module or name {part!r} in {path.relative_to(ROOT)}"
    return None


def _name_fault(reference: str, module: Path, name: str) -> str | None:
    if name in top_level_names(module):
        return None
    return f"{reference}: {module.relative_to(ROOT)} defines no {name!r}"


def test_readme_is_short() -> None:
    size = (ROOT / "README.md").stat().st_size
    assert size < README_MAX_BYTES, f"README.md is {size} bytes: move reference material into docs/"


def test_readme_links_every_docs_page() -> None:
    readme = (ROOT / "README.md").read_text(encoding="utf-8")
    linked = {(ROOT / target.partition("#")[0]).resolve() for target in _LINK.findall(prose(readme))}
    unlinked = [p.name for p in sorted((ROOT / "docs").glob("*.md")) if p.resolve() not in linked]
    assert not unlinked, f"docs pages the README does not link: {unlinked}"


@pytest.mark.parametrize("path", FILES, ids=IDS)
def test_relative_links_resolve(path: Path) -> None:
    text = prose(path.read_text(encoding="utf-8"))
    targets = _LINK.findall(text) + _REFERENCE.findall(text)
    faults = [fault for target in targets if (fault := link_fault(path, target))]
    assert not faults, f"{path.relative_to(ROOT)}: " + "; ".join(faults)


@pytest.mark.parametrize("path", FILES, ids=IDS)
def test_repository_paths_exist(path: Path) -> None:
    missing = sorted({p for p in _PATH.findall(path.read_text(encoding="utf-8")) if not list(ROOT.glob(p.rstrip("/")))})
    assert not missing, f"{path.relative_to(ROOT)} names paths that do not exist: {missing}"


@pytest.mark.parametrize("path", FILES, ids=IDS)
def test_code_references_resolve(path: Path) -> None:
    references = set(_DOTTED.findall(path.read_text(encoding="utf-8")))
    faults = sorted(fault for ref in references if (fault := dotted_fault(ref)))
    assert not faults, f"{path.relative_to(ROOT)}: " + "; ".join(faults)


@pytest.mark.parametrize("path", FILES, ids=IDS)
def test_nothing_outside_the_repository(path: Path) -> None:
    lines = [f"{n}: {line.strip()}" for n, line in enumerate(path.read_text(encoding="utf-8").splitlines(), 1)
             if _OUTSIDE.search(line)]  # fmt: skip
    assert not lines, f"{path.relative_to(ROOT)} refers outside the repository: {lines}"


def test_the_checks_can_fail() -> None:
    page = ROOT / "docs" / "architecture.md"
    assert link_fault(page, "vehicle.md") is None
    assert link_fault(page, "vehicle.md#start") is None
    assert link_fault(page, "no-such-page.md") == "no-such-page.md: no such file"
    assert link_fault(page, "vehicle.md#no-such-heading") is not None
    assert link_fault(page, "https://zenoh.io") is None
    assert slug("Access control (`--zenoh-auth`)") == "access-control---zenoh-auth"
    assert slug("The report of a recording: `uavm-sitl report`") == "the-report-of-a-recording-uavm-sitl-report"
    assert dotted_fault("uavm_sitl.transport.zenoh_client.subscribe") is None
    assert dotted_fault("uavm_sitl.contracts.protocol.zenoh_schema") is None
    assert dotted_fault("uavm_sitl.params.read_param_file") is not None  # the flat layout before the move
    assert dotted_fault("gcs.recording.no_such_function") is not None
    assert _PATH.findall("see `uavm_sitl/params.py` and tests/sitl/test_validation*.py.") == [
        "uavm_sitl/params.py", "tests/sitl/test_validation*.py"]  # fmt: skip
    assert _OUTSIDE.search("the frames (DESIGN.md)") and _OUTSIDE.search("see shared/notes/x.md")
    assert not _OUTSIDE.search("a shared session")
