"""The UAV-M MAVLink 2 dialect as a pymavlink module, generated on first use.

Interface:

- :func:`dialect_xml_text` -- the text of ``uavm.xml`` (it includes common.xml),
  e.g. for MAVSDK's ``MavlinkDirect.load_custom_xml``.
- :func:`load_dialect` -- the generated pymavlink module (cached per process):
  ``load_dialect().MAVLink(file, srcSystem=1, srcComponent=1)`` encodes and
  decodes every common.xml message and the ``UAVM_*`` messages.
- :func:`install_for_mavutil` -- registers that module as the pymavlink dialect
  ``"uavm"`` so that ``mavutil.mavlink_connection(url, dialect="uavm")`` works.
- :data:`DIALECT_NAME`, :func:`xml_path`, :func:`module_path` (the generated file).

The module is generated with pymavlink's own generator (``mavgen``, language
Python3, wire protocol 2.0, with schema validation) into a cache directory keyed
by the SHA-256 of the XML, of the included XML files and of the pymavlink
version, so a changed dialect or a pymavlink upgrade regenerates it. The cache
is ``$UAVM_MAVLINK_CACHE``, else ``$XDG_CACHE_HOME/uavm-sitl/mavlink``, else
``~/.cache/uavm-sitl/mavlink`` (the temp directory if that is not writable); generation writes to a private directory first
and renames the result into place, so concurrent processes do not race.

Beside the module the cache keeps its bytecode for this interpreter
(``uavm.<cache_tag>.pyc``), written once with :mod:`py_compile`: importing the
1.8 MB source compiles it again in every process (0.6 s on an idle machine, several
seconds under load) whenever ``PYTHONDONTWRITEBYTECODE`` is set or the cache is
read-only, and every vehicle and tool start imports it.

``<include>`` is resolved the way mavgen resolves it, relative to the including
file; the included files (common.xml, standard.xml, minimal.xml) are taken from
pymavlink's bundled ``dialects/v20`` and copied next to ``uavm.xml`` in the
build directory.
"""

from __future__ import annotations

import contextlib
import functools
import hashlib
import importlib.machinery
import importlib.util
import io
import os
import py_compile
import shutil
import sys
import tempfile
import xml.etree.ElementTree as ET
from importlib import resources
from pathlib import Path
from types import ModuleType

import pymavlink
from pymavlink.generator import mavgen, mavparse

from uavm_sitl.contracts.errors import ProtocolError

DIALECT_NAME = "uavm"
_XML_NAME = f"{DIALECT_NAME}.xml"


def xml_path() -> Path:
    """Path of the installed ``uavm.xml``."""
    return Path(str(resources.files("uavm_sitl.contracts.protocol").joinpath(_XML_NAME)))


def dialect_xml_text() -> str:
    """The dialect's XML text (includes ``common.xml``)."""
    return xml_path().read_text(encoding="utf-8")


def pymavlink_xml_dir() -> Path:
    """Directory of the MAVLink 2 XML definitions bundled with pymavlink."""
    return Path(pymavlink.__file__).resolve().parent / "dialects" / "v20"


def included_files(xml_file: Path) -> list[Path]:
    """``xml_file`` and, depth first, every file it includes from pymavlink's XML directory."""
    seen: list[Path] = []
    pending = [xml_file]
    while pending:
        current = pending.pop()
        if current in seen:
            continue
        seen.append(current)
        for name in _include_names(current):
            pending.append(pymavlink_xml_dir() / name)
    return seen


def _include_names(xml_file: Path) -> list[str]:
    try:
        root = ET.parse(xml_file).getroot()
    except (OSError, ET.ParseError) as exc:
        raise ProtocolError(f"cannot read MAVLink XML {xml_file}: {exc}") from None
    return [(node.text or "").strip() for node in root.findall("include")]


def cache_key(files: list[Path]) -> str:
    """Hex digest over the pymavlink version and the names and bytes of ``files``."""
    digest = hashlib.sha256(pymavlink.__version__.encode())
    for path in files:
        digest.update(path.name.encode() + b"\0" + path.read_bytes() + b"\0")
    return digest.hexdigest()[:20]


def cache_dir() -> Path:
    """Root directory of generated dialect modules."""
    explicit = os.environ.get("UAVM_MAVLINK_CACHE")
    if explicit:
        return Path(explicit)
    base = os.environ.get("XDG_CACHE_HOME") or str(Path.home() / ".cache")
    return Path(base) / "uavm-sitl" / "mavlink"


def generate(files: list[Path], out_py: Path) -> None:
    """Run mavgen (Python3, MAVLink 2, validated) on ``files[0]`` and write ``out_py`` atomically."""
    out_py.parent.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(dir=out_py.parent, prefix=".build-") as build:
        for path in files:
            shutil.copyfile(path, Path(build) / path.name)
        staged = Path(build) / out_py.name
        log = _run_mavgen(Path(build) / files[0].name, staged)
        if not staged.is_file():
            raise ProtocolError(f"mavgen failed on {files[0].name}: {_summary(log)}")
        os.replace(staged, out_py)


def _summary(log: str) -> str:
    """mavgen's ERROR lines, else the last lines of its log."""
    lines = [line.strip() for line in log.splitlines() if line.strip()]
    errors = [line for line in lines if "error" in line.lower()]
    return "; ".join(errors or lines[-5:]) or "no output"


def _run_mavgen(xml_file: Path, out_py: Path) -> str:
    """Call mavgen with its chatter captured; returns that log. mavgen may ``exit(1)``."""
    opts = mavgen.Opts(str(out_py), wire_protocol=mavparse.PROTOCOL_2_0, language="Python3", validate=True)
    log = io.StringIO()
    with contextlib.redirect_stdout(log), contextlib.redirect_stderr(log):
        try:
            ok = mavgen.mavgen(opts, [str(xml_file)])
        except SystemExit as exc:  # mavgen exits on schema errors, the message in exc.code
            print(exc.code)
            ok = False
    if not ok:
        out_py.unlink(missing_ok=True)
    return log.getvalue()


def _import_file(path: Path, name: str) -> ModuleType:
    """Import the generated module at ``path``, from its cached bytecode when there is one."""
    bytecode = _bytecode(path)
    if bytecode is not None:
        loader = importlib.machinery.SourcelessFileLoader(name, str(bytecode))
        spec = importlib.util.spec_from_file_location(name, bytecode, loader=loader)
    else:
        spec = importlib.util.spec_from_file_location(name, path)
    if spec is None or spec.loader is None:
        raise ProtocolError(f"cannot import generated dialect {path}")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def _bytecode(source: Path) -> Path | None:
    """The bytecode of ``source`` for this interpreter, compiled into the cache on first use; None if impossible."""
    tag = sys.implementation.cache_tag
    if tag is None:
        return None
    compiled = source.with_name(f"{source.stem}.{tag}.pyc")
    if not compiled.is_file():
        staged = compiled.with_name(f".{compiled.name}.{os.getpid()}")
        try:  # staged, then renamed: a concurrent process never reads half a file
            py_compile.compile(str(source), cfile=str(staged), doraise=True)
            os.replace(staged, compiled)
        except (OSError, py_compile.PyCompileError):
            staged.unlink(missing_ok=True)
            return None
    return compiled


def module_path() -> Path:
    """Path of the generated module, generating it first if the cache lacks it."""
    files = included_files(xml_path())
    key = cache_key(files)
    out_py = cache_dir() / key / f"{DIALECT_NAME}.py"
    if out_py.is_file():
        return out_py
    try:
        generate(files, out_py)
    except OSError:  # an unwritable cache: fall back to the temp directory
        out_py = _fallback_dir() / key / out_py.name
        if not out_py.is_file():
            generate(files, out_py)
    return out_py


def _fallback_dir() -> Path:
    user = os.getuid() if hasattr(os, "getuid") else "user"
    return Path(tempfile.gettempdir()) / f"uavm-sitl-mavlink-{user}"


@functools.cache
def load_dialect() -> ModuleType:
    """The generated pymavlink module of the UAV-M dialect (common.xml + ``UAVM_*``)."""
    return _import_file(module_path(), f"uavm_sitl.contracts.protocol._generated_{DIALECT_NAME}")


def install_for_mavutil() -> str:
    """Register :func:`load_dialect`'s module as ``pymavlink.dialects.v20.uavm``; returns ``"uavm"``.

    ``mavutil.set_dialect`` imports ``pymavlink.dialects.v20.<name>`` when the
    environment variable ``MAVLINK20`` is set and ``...v10.<name>`` otherwise
    (and tries to generate a missing module inside the pymavlink installation),
    so this sets ``MAVLINK20=1``. Note that ``mavutil``'s dialect is global to the process.
    """
    module = load_dialect()
    from pymavlink.dialects import v20

    sys.modules[f"pymavlink.dialects.v20.{DIALECT_NAME}"] = module
    setattr(v20, DIALECT_NAME, module)
    os.environ["MAVLINK20"] = "1"
    return DIALECT_NAME
