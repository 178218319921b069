"""The campaign file's JSON Schema (``campaign.schema.json`` beside this module) and its faults as one line.

The schema file lists the scenarios as ``"x-scenarios"``; they are filled from
:data:`~uavm_sitl.orchestration.scenarios.SCENARIOS` when it is loaded (one source).

Interface
---------
- :data:`SCHEMA` -- the completed schema (Draft 2020-12); :data:`FORMAT_VERSION` (1).
- :func:`schema_error` ``(doc) -> CampaignFileError | None``: the first violation in file order
  with its line and a reason a person can act on (an unknown key with a "did you mean").
"""

from __future__ import annotations

import difflib
import json
from collections.abc import Mapping
from importlib import resources
from typing import Any

import jsonschema

from uavm_sitl.contracts.yaml_document import DocPath, first_violation, format_path
from uavm_sitl.contracts.yaml_values import TYPE_NAMES, describe, looks_numeric
from uavm_sitl.orchestration.campaign.document import CampaignFileError, Document
from uavm_sitl.orchestration.scenarios import SCENARIOS

FORMAT_VERSION = 1


def _fill_scenarios(node: object) -> None:
    if isinstance(node, dict):
        if node.get("enum") == ["x-scenarios"]:
            node["enum"] = list(SCENARIOS)
        for child in node.values():
            _fill_scenarios(child)
    elif isinstance(node, list):
        for child in node:
            _fill_scenarios(child)


def _load_schema() -> dict[str, Any]:
    text = resources.files(__package__).joinpath("campaign.schema.json").read_text(encoding="utf-8")
    schema: dict[str, Any] = json.loads(text)
    _fill_scenarios(schema)
    return schema


SCHEMA: Mapping[str, Any] = _load_schema()
_VALIDATOR = jsonschema.Draft202012Validator(SCHEMA)
_RANK = {"additionalProperties": 0, "type": 1}


def schema_error(doc: Document) -> CampaignFileError | None:
    """The first schema violation of ``doc`` in file order; None if it is valid."""

    def explain(e: jsonschema.ValidationError, path: DocPath) -> tuple[int, str, str]:
        where, reason = _explain(e, path)
        return doc.line(where), format_path(where), reason

    first = first_violation(_VALIDATOR.iter_errors(doc.data), explain, _RANK)
    return None if first is None else CampaignFileError(doc.file, *first)


def _explain(e: jsonschema.ValidationError, path: DocPath) -> tuple[DocPath, str]:
    """(where, reason) of one schema error."""
    value, schema, kind = e.instance, e.schema, str(e.validator)
    if kind == "additionalProperties":
        allowed = list(schema.get("properties", {}))
        key = next(k for k in value if k not in allowed)
        close = difflib.get_close_matches(key, allowed, n=1, cutoff=0.6)
        hint = f" (did you mean {close[0]!r}?)" if close else ""
        return path + (key,), f"unknown key{hint}; allowed: {', '.join(allowed)}"
    if kind == "type":
        names = [e.validator_value] if isinstance(e.validator_value, str) else list(e.validator_value)
        wanted = " or ".join(TYPE_NAMES.get(str(n), str(n)) for n in names)
        hint = ""
        if isinstance(value, str) and {"number", "integer"} & set(names) and looks_numeric(value):
            hint = " (YAML reads a number with an exponent as text unless it has a dot and a signed exponent: 1.0e+5)"
        return path, f"expected {wanted}, got {describe(value)}{hint}"
    if kind == "required":
        missing = [k for k in e.validator_value if k not in value]
        return path, f"missing {', '.join(map(repr, missing))}"
    if kind == "const" and path == ("version",):
        return path, f"{describe(value)} is not supported (this uavm-sitl reads version {FORMAT_VERSION})"
    if kind == "enum":
        return path, f"{describe(value)} is not one of {', '.join(map(str, e.validator_value))}"
    if kind in ("minimum", "maximum", "exclusiveMinimum", "exclusiveMaximum"):
        sign = {"minimum": ">=", "maximum": "<=", "exclusiveMinimum": ">", "exclusiveMaximum": "<"}[kind]
        return path, f"{describe(value)} must be {sign} {e.validator_value:g}{' ' + schema['x-unit'] if 'x-unit' in schema else ''}"
    if kind == "pattern":
        return path, f"{value!r} is not a parameter name (upper case, as EE_KP_T)" if "A-Z0-9_]{0,15}" in str(e.validator_value) else f"{value!r} is not allowed here"
    if kind == "oneOf":
        branches = schema["oneOf"]
        inner = [c for c in e.context if _same_type(branches[c.relative_schema_path[0]], value)]
        if inner:  # the branch of the value's own type says what is wrong inside it
            first = min(inner, key=lambda c: tuple(map(str, c.absolute_path)))
            return _explain(first, tuple(first.absolute_path))
        return path, f"{describe(value)} is not {schema.get('description', 'allowed here')}"
    if kind in ("minItems", "maxItems", "minProperties", "maxProperties"):
        return path, f"{e.message}" if kind != "maxProperties" else f"one of {', '.join(schema.get('properties', {}))}, not {len(value)} of them"
    if kind == "uniqueItems":
        return path, "a value appears twice"
    return path, e.message


def _same_type(branch: Mapping[str, Any], value: object) -> bool:
    kinds = {"array": list, "object": dict, "string": str, "number": (int, float), "integer": int}
    expected = kinds.get(str(branch.get("type")))
    return expected is not None and isinstance(value, expected) and not isinstance(value, bool)

