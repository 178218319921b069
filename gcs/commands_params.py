"""``uavm-gcs params list | get | set | save | load``: the parameter protocol through MAVSDK's param plugin.

Names, units, bounds and docs come from the registry (:mod:`uavm_sitl.contracts.params`); MAVSDK
handles PX4's byte-wise int32 encoding, so a parameter is read and written with the
plugin call of its registry type (``get_param_int`` / ``get_param_float``).

- ``set NAME VALUE``: validated against the registry before anything is sent (unknown
  name with a "did you mean", wrong type, out of bounds: exit 2), refused locally if the
  parameter is fixed at the vehicle's start (the registry's ``Param.live``, which the vehicle
  reads too: :func:`uavm_sitl.contracts.params.settable_in_flight`), then set, read back and
  reported (old -> new). A refusal by the vehicle is exit 2 with
  its STATUSTEXT reason.
- ``save FILE``: every parameter as YAML ``NAME: value`` (floats as the shortest decimal of
  their float32), loadable by ``firmware-sim --params FILE`` and by ``params load``.
- ``load FILE``: the whole file validated first (:func:`uavm_sitl.contracts.params.read_param_file`, the
  loader of ``firmware-sim --params``: errors with file, line and reason for bad encoding, YAML,
  tags, names, duplicates, types and bounds; nothing is sent on any error), then the
  parameters settable in flight whose value differs are set and read back. Those fixed at
  the vehicle's start are skipped and reported, not an error: a saved file holds them too.
  If the vehicle's value of a skipped one differs from the file's, a warning says so (restart
  the vehicle with ``firmware-sim --params FILE`` to apply it); the exit code stays 0.
"""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Mapping
from pathlib import Path

from gcs.commands_logic import (
    checked_value,
    dump_params,
    param_rows,
    plan_param_load,
    show_value,
    spec_of,
)
from gcs.commands_view import param_lines, param_table
from gcs.errors import Refused
from gcs.link import Link
from uavm_sitl.contracts.errors import UavmError
from uavm_sitl.contracts.params import Param, read_param_file, settable_in_flight


async def vehicle_values(link: Link) -> dict[str, float]:
    """Every parameter of the vehicle (PARAM_REQUEST_LIST through MAVSDK's get_all_params)."""
    everything = await link.request("params list", link.param.get_all_params)
    values: dict[str, float] = {p.name: float(p.value) for p in everything.int_params}
    values.update({p.name: float(p.value) for p in everything.float_params})
    return values


async def get_value(link: Link, spec: Param) -> float:
    """The vehicle's value of ``spec`` (read with the call of its type)."""
    if spec.type == "int":
        return float(await link.request(f"params get {spec.name}", lambda: link.param.get_param_int(spec.name)))
    return float(await link.request(f"params get {spec.name}", lambda: link.param.get_param_float(spec.name)))


async def set_value(link: Link, spec: Param, value: float) -> float:
    """Set ``spec`` to ``value`` (validated already) and return the value read back."""
    what = f"params set {spec.name}"
    if spec.type == "int":
        await link.request(what, lambda: link.param.set_param_int(spec.name, int(value)))
    else:
        await link.request(what, lambda: link.param.set_param_float(spec.name, float(value)))
    return await get_value(link, spec)


def check_settable(name: str) -> None:
    """Refused (nothing sent) for a parameter the vehicle only takes at its start."""
    if not settable_in_flight(name):
        raise Refused(f"{name} is fixed at the vehicle's start: restart it with firmware-sim --set {name}=VALUE"
                      " (or --params FILE)")  # fmt: skip


async def set_checked(link: Link, values: Mapping[str, float | int]) -> dict[str, tuple[float, float]]:
    """Set validated ``values`` one by one; name -> (value sent, value read back). Refused if one does not stick."""
    out: dict[str, tuple[float, float]] = {}
    for name, value in values.items():
        spec = spec_of(name)
        back = await set_value(link, spec, value)
        if show_value(spec, back) != show_value(spec, value):
            raise Refused(f"params set {name}: the vehicle kept {show_value(spec, back)} instead of {show_value(spec, value)}")
        out[name] = (float(value), back)
    return out


# --- commands ---------------------------------------------------------------------------------
async def run_list(args: argparse.Namespace) -> int:
    async with Link(args.connect, args.timeout) as link:
        values = await vehicle_values(link)
    rows = param_rows(values, args.filter)
    if args.json:
        print(json.dumps([r.as_json() for r in rows], indent=2))
    elif sys.stdout.isatty():
        from rich.console import Console

        Console().print(param_table(rows))
    else:
        print("\n".join(param_lines(rows)))
    if not rows and args.filter:
        print(f"uavm-gcs: no parameter matches {args.filter!r}", file=sys.stderr)
    return 0


async def run_get(args: argparse.Namespace) -> int:
    spec = spec_of(args.name)  # before anything is sent (exit 2)
    async with Link(args.connect, args.timeout) as link:
        value = await get_value(link, spec)
    row = param_rows({spec.name: value})[0]
    print(json.dumps(row.as_json()) if args.json else param_lines([row])[0])
    return 0


async def run_set(args: argparse.Namespace) -> int:
    spec, value = checked_value(args.name, args.value)  # before anything is sent (exit 2)
    check_settable(spec.name)
    async with Link(args.connect, args.timeout) as link:
        old = await get_value(link, spec)
        back = (await set_checked(link, {spec.name: value}))[spec.name][1]
    if args.json:
        print(json.dumps({"name": spec.name, "old": old, "value": back, "unit": spec.unit}))
    else:
        print(f"{spec.name}: {show_value(spec, old)} -> {show_value(spec, back)} {spec.unit}".rstrip())
    return 0


async def run_save(args: argparse.Namespace) -> int:
    async with Link(args.connect, args.timeout) as link:
        values = await vehicle_values(link)
        header = (f"uavm-gcs params save: vehicle {link.system_id} at {link.url}, {len(values)} parameters.\n"
                  "Load with: firmware-sim --params FILE  (or uavm-gcs params load FILE)")  # fmt: skip
    text = dump_params(values, header)
    if args.file == "-":
        sys.stdout.write(text)
    else:
        write_file(Path(args.file), text)
        print(f"wrote {len(values)} parameters to {args.file}")
    return 0


def write_file(path: Path, text: str) -> None:
    """Write ``text`` to ``path`` via a temporary file beside it (a failed write leaves the old file)."""
    tmp = path.with_name(f".{path.name}.tmp")
    try:
        tmp.write_text(text, encoding="utf-8")
        tmp.replace(path)
    except OSError as exc:
        tmp.unlink(missing_ok=True)
        raise UavmError(f"cannot write {path}: {exc.strerror or exc}") from None


async def run_load(args: argparse.Namespace) -> int:
    wanted = read_param_file(Path(args.file))  # the whole file before anything is sent (exit 2)
    async with Link(args.connect, args.timeout) as link:
        plan = plan_param_load(wanted, await vehicle_values(link))
        done = await set_checked(link, plan.to_set)
    for name, (_, back) in done.items():
        spec = spec_of(name)
        print(f"{name}: {show_value(spec, back)} {spec.unit}".rstrip())
    skipped = len(plan.skipped_same) + len(plan.skipped_different)
    print(f"{args.file}: set {len(done)}, unchanged {len(plan.unchanged)}, skipped {skipped} (fixed at the vehicle's start)")
    for name, (value, current) in plan.skipped_different.items():
        spec = spec_of(name)
        print(f"uavm-gcs: warning: {name} is {show_value(spec, current)} on the vehicle, {show_value(spec, value)} in"
              f" {args.file}: fixed at start, restart with firmware-sim --params {args.file}", file=sys.stderr)  # fmt: skip
    return 0
