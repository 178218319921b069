"""Writing a plan as a mission file (YAML, version 1) that :func:`~gcs.mission_file.loading.parse_mission` reads back to it.

Interface
---------
- :func:`dump_mission` ``(plan, header=None) -> str``: explicit values, one flow mapping per item.
- ``_num(value) -> str``: a number as YAML that PyYAML reads back to the same float.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping

import yaml

from gcs.mission_file.items import EndEffector, Hold, Item, Land, ReturnToLaunch, Speed, Takeoff, Waypoint
from gcs.mission_file.plan import MissionPlan
from gcs.mission_file.schema import FORMAT_VERSION

_DUMP_FIELDS: Mapping[type[Item], tuple[str, ...]] = {
    Takeoff: ("alt",),
    Waypoint: ("x", "y", "z", "yaw_deg", "hold_s", "radius_m"),
    EndEffector: ("x", "y", "z", "roll_deg", "pitch_deg", "yaw_deg", "hold_s"),
    Hold: ("s", "x", "y", "z", "yaw_deg"),
    Speed: ("m_s",),
    Land: ("x", "y"),
    ReturnToLaunch: (),
}
_OMIT_ZERO = {"hold_s"}


def _num(value: float | str) -> str:
    """A number as YAML that PyYAML reads back to the same float (YAML 1.1 floats need a dot)."""
    if isinstance(value, str):
        return value
    if isinstance(value, int) or (value.is_integer() and abs(value) < 1e15):
        return str(int(value))
    text = repr(float(value))
    mantissa, e, exponent = text.partition("e")
    if e and "." not in mantissa:
        text = f"{mantissa}.0e{exponent}"
    return text


def _text(value: str) -> str:
    """``value`` as a double-quoted YAML scalar on one line (PyYAML's own escaping)."""
    return yaml.safe_dump(value, default_style='"', allow_unicode=True, width=math.inf).rstrip("\n")


def _flow(pairs: Iterable[tuple[str, str]]) -> str:
    return "{" + ", ".join(f"{k}: {v}" for k, v in pairs) + "}"


def _item_yaml(item: Item) -> str:
    pairs = []
    for name in _DUMP_FIELDS[type(item)]:
        value = getattr(item, name)
        if value is None or (name in _OMIT_ZERO and value == 0.0):
            continue
        pairs.append((name, _num(value)))
    if not item.autocontinue:
        pairs.append(("autocontinue", "false"))
    return f"  - {item.kind}: {_flow(pairs)}"


def dump_mission(plan: MissionPlan, header: str | None = None) -> str:
    """``plan`` as a mission file (YAML, version 1): explicit values, one flow mapping per item.

    ``header`` (text) is written as comment lines at the top.
    """
    out = [f"# {line}".rstrip() for line in header.splitlines()] if header else []
    out.append(f"version: {FORMAT_VERSION}")
    if plan.name is not None:
        out.append(f"name: {_text(plan.name)}")
    if plan.description is not None:
        out.append(f"description: {_text(plan.description)}")
    out.append(f"frame: {plan.frame}")
    if plan.params or plan.requires:
        out.append("vehicle:")
        for section, values in (("params", plan.params), ("requires", plan.requires)):
            if values:
                out.append(f"  {section}: {_flow((name, _num(v)) for name, v in values)}")
    out.append("items:")
    out.extend(_item_yaml(item) for item in plan.items)
    return "\n".join(out) + "\n"
