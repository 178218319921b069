"""The mission file's JSON Schema (``gcs/schemas/mission.schema.json``), completed from the contracts.

The schema file names the shared limits rather than writing them down: every keyword an
``x-contract`` names, and every ``${NAME}`` of a description, is filled from
:mod:`uavm_sitl.contracts.limits` (and the registry's UAV_VEL_MAX_XY) when it is loaded.

Interface
---------
- :data:`FORMAT_VERSION` -- the mission-file version this client reads and writes (1).
- :data:`SCHEMA` -- the completed schema; ``_VALIDATOR`` its Draft 2020-12 validator.
- ``_Range`` -- a numeric field's bounds, unit and reason (``problem(value) -> str | None``);
  ``_range_of(subschema)``, ``_resolve(subschema)`` (follows ``$ref``), ``_RANGES``
  ((item kind, field) -> range, read from the schema) and ``_SPEED_RANGE``.
"""

from __future__ import annotations

import json
import math
import re
from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from importlib import resources
from typing import Any

import jsonschema

from gcs.mission_file.prose import _range_message
from uavm_sitl.contracts import limits
from uavm_sitl.contracts.params import PARAMETERS
from uavm_sitl.contracts.protocol.mission_items import MAX_ITEMS

FORMAT_VERSION = 1


#: The shared limits the schema file names rather than writes down ("x-contract", "${NAME}" in a description).
_CONTRACT_VALUES: Mapping[str, float] = {
    "MAX_HORIZONTAL_M": limits.MAX_HORIZONTAL_M,
    "MAX_UP_M": limits.MAX_UP_M,
    "EE_MAX_OFFSET_M": limits.EE_MAX_OFFSET_M,
    "EE_MAX_PITCH_DEG": limits.EE_MAX_PITCH_DEG,
    "EE_MAX_ROLL_YAW_DEG": limits.EE_MAX_ROLL_YAW_DEG,
    "MAX_ITEMS": MAX_ITEMS,
    "UAV_VEL_MAX_XY.max": PARAMETERS["UAV_VEL_MAX_XY"].max,
}
_PLACEHOLDER = re.compile(r"\$\{([A-Za-z0-9_.]+)\}")


def _contract_value(name: str) -> float:
    """The value of ``name`` (``-NAME``: its negative) in :data:`_CONTRACT_VALUES`."""
    value = _CONTRACT_VALUES[name.removeprefix("-")]
    return -value if name.startswith("-") else value


def _fill_contract(node: object) -> None:
    """Set every keyword an ``x-contract`` names, and every ``${NAME}`` of a description, from the contract."""
    if isinstance(node, dict):
        for keyword, name in node.get("x-contract", {}).items():
            node[keyword] = _contract_value(name)
        if isinstance(node.get("description"), str):
            node["description"] = _PLACEHOLDER.sub(lambda m: f"{_contract_value(m[1]):g}", node["description"])
        children: Iterable[object] = node.values()
    elif isinstance(node, list):
        children = node
    else:
        return
    for child in children:
        _fill_contract(child)


def _load_schema() -> dict[str, Any]:
    text = resources.files("gcs").joinpath("schemas", "mission.schema.json").read_text(encoding="utf-8")
    schema: dict[str, Any] = json.loads(text)
    _fill_contract(schema)
    return schema


SCHEMA: Mapping[str, Any] = _load_schema()
_VALIDATOR = jsonschema.Draft202012Validator(SCHEMA)


@dataclass(frozen=True)
class _Range:
    """A numeric field's bounds from the schema, with its unit and the reason of the limit."""

    lo: float
    hi: float
    lo_open: bool
    hi_open: bool
    unit: str
    reason: str

    def problem(self, value: float) -> str | None:
        """Why ``value`` is out of range, or None."""
        below = value <= self.lo if self.lo_open else value < self.lo
        above = value >= self.hi if self.hi_open else value > self.hi
        return _range_message(value, self) if below or above else None


def _range_of(sub: Mapping[str, Any]) -> _Range:
    lo_open = "exclusiveMinimum" in sub
    hi_open = "exclusiveMaximum" in sub
    lo = float(sub.get("exclusiveMinimum", sub.get("minimum", -math.inf)))
    hi = float(sub.get("exclusiveMaximum", sub.get("maximum", math.inf)))
    return _Range(lo, hi, lo_open, hi_open, str(sub.get("x-unit", "")), str(sub.get("x-reason", "")))


def _resolve(sub: Mapping[str, Any]) -> Mapping[str, Any]:
    while "$ref" in sub:
        sub = SCHEMA["$defs"][sub["$ref"].rsplit("/", 1)[1]]
    return sub


def _item_ranges() -> dict[tuple[str, str], _Range]:
    """(kind, field) -> range of every numeric item field, read from the schema (one source of truth)."""
    out: dict[tuple[str, str], _Range] = {}
    for kind, ref in SCHEMA["$defs"]["item"]["properties"].items():
        for name, sub in _resolve(ref).get("properties", {}).items():
            sub = _resolve(sub)  # noqa: PLW2901 - the reference, resolved
            if sub.get("type") == "number":
                out[(kind, name)] = _range_of(sub)
    return out


_RANGES = _item_ranges()
_SPEED_RANGE = _range_of(_resolve(SCHEMA["$defs"]["speed"])["properties"]["m_s"]["oneOf"][0])
