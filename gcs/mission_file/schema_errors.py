"""Schema violations as one line: the first in file order, with its line and a reason a person can act on.

Interface
---------
- ``_schema_error(doc, file) -> MissionFileError | None``: None if ``doc`` (a composed
  document) satisfies :data:`~gcs.mission_file.schema.SCHEMA`; an unknown key or item kind
  comes with a "did you mean", a wrong type with what was expected.
"""

from __future__ import annotations

import difflib
import math
from collections.abc import Sequence

import jsonschema

from gcs.mission_file.composer import _Document
from gcs.mission_file.errors import DocPath, MissionFileError, format_path
from gcs.mission_file.items import KINDS
from gcs.mission_file.prose import _range_message
from gcs.mission_file.schema import _VALIDATOR, FORMAT_VERSION, SCHEMA, _range_of
from uavm_sitl.contracts.protocol.mission_items import MAX_ITEMS
from uavm_sitl.contracts.yaml_document import first_violation
from uavm_sitl.contracts.yaml_values import TYPE_NAMES, describe, looks_numeric, show

_VALIDATOR_RANK = {"additionalProperties": 0, "maxProperties": 0, "type": 1}


def _schema_error(doc: _Document, file: str) -> MissionFileError | None:
    """The first schema violation in file order, as a MissionFileError; None if the document is valid."""

    def explain(e: jsonschema.ValidationError, path: DocPath) -> tuple[int, str, str]:
        line, reason = _explain(e, path, doc)
        return line, "", reason  # the reason names its path itself

    first = first_violation(_VALIDATOR.iter_errors(doc.data), explain, _VALIDATOR_RANK)
    return None if first is None else MissionFileError(file, *first)


def _explain(e: jsonschema.ValidationError, path: DocPath, doc: _Document) -> tuple[int, str]:
    """(line, reason) of one schema error."""
    where = format_path(path)
    prefix = f"{where}: " if where else ""
    value, schema, kind = e.instance, e.schema, e.validator
    is_item = len(path) == 2 and path[0] == "items"
    if kind == "additionalProperties":
        allowed = list(schema.get("properties", {}))
        extra = [k for k in value if k not in allowed]
        key = extra[0]
        return doc.line(path + (key,)), prefix + _unknown(key, allowed, item=is_item)
    if kind == "maxProperties" and is_item:
        keys = list(value)
        return doc.line(path + (keys[1],)), f"{prefix}one item per list entry, got {' and '.join(map(repr, keys))} (start each item with '- ')"
    if kind == "minProperties" and is_item:
        return doc.line(path), f"{prefix}empty item: write one of {', '.join(SCHEMA['$defs']['item']['properties'])}"
    if kind == "type":
        return doc.line(path), prefix + _type_message(value, e.validator_value, path)
    if kind == "required":
        missing = [k for k in e.validator_value if k not in value]
        return doc.line(path), f"{prefix}missing {', '.join(map(repr, missing))}"
    if kind == "minItems" and path == ("items",):
        return doc.line(path), "items: the mission has no items"
    if kind == "maxItems" and path == ("items",):
        return doc.line(path), f"items: {len(value)} items, at most {MAX_ITEMS} (the vehicle's limit)"
    if kind == "const" and path == ("version",):
        return doc.line(path), f"version: {show(value)} is not supported (this uavm-gcs reads version {FORMAT_VERSION})"
    if kind == "enum":
        return doc.line(path), f"{prefix}{show(value)} is not one of {', '.join(map(str, e.validator_value))}"
    if kind in ("minimum", "maximum", "exclusiveMinimum", "exclusiveMaximum"):
        if isinstance(value, float) and not math.isfinite(value):
            return doc.line(path), f"{prefix}{show(value)} is not a finite number"
        return doc.line(path), prefix + _range_message(value, _range_of(schema))
    if kind == "oneOf":
        return doc.line(path), f"{prefix}{describe(value)} is not {schema.get('description', 'allowed here')}"
    if kind == "dependentRequired":
        present = [k for k in e.validator_value if k in value and any(d not in value for d in e.validator_value[k])]
        need = [d for d in e.validator_value[present[0]] if d not in value] if present else []
        key = present[0] if present else ""
        return doc.line(path + (key,)), f"{format_path(path + (key,))}: needs {', '.join(map(repr, need))} too (both, or neither for here)"
    if kind == "pattern" and len(path) == 2 and path[0] == "vehicle":
        return doc.line(path + (value,)), f"{prefix}{value!r} is not a parameter name (upper case, as EE_KP_T)"
    return doc.line(path), f"{prefix}{e.message}"


def _unknown(key: str, allowed: Sequence[str], *, item: bool) -> str:
    close = difflib.get_close_matches(key, allowed, n=1, cutoff=0.6)
    if not close and f"{key}_deg" in allowed:
        close = [f"{key}_deg"]
    hint = f" (did you mean {close[0]!r}?)" if close else ""
    if close and close[0] == f"{key}_deg":
        hint = f" (did you mean {close[0]!r}? angles are in degrees)"
    if item:
        return f"unknown item kind {key!r}{hint}; kinds: {', '.join(allowed)}"
    return f"unknown key {key!r}{hint}; allowed: {', '.join(allowed)}"


def _type_message(value: object, expected: object, path: DocPath) -> str:
    if len(path) == 2 and path[0] == "items":
        hint = f": write `- {value}: {{}}`" if isinstance(value, str) and value in KINDS else ""
        return f"expected an item, a mapping such as `- waypoint: {{x: 1, y: 0, z: 2}}`, got {describe(value)}{hint}"
    if path == ("items",):
        return f"expected a list of items (each line starting with '- '), got {describe(value)}"
    names = [expected] if isinstance(expected, str) else list(expected)  # type: ignore[call-overload]
    wanted = " or ".join(TYPE_NAMES.get(str(n), str(n)) for n in names)
    hint = ""
    if isinstance(value, str) and "number" in names and looks_numeric(value):
        exponent = "e" in value.lower() and "inf" not in value.lower()
        hint = " (YAML 1.1 reads a number with an exponent as text unless it has a dot and a sign: 1.0e+3)" if exponent else " (remove the quotes)"
    return f"expected {wanted}, got {describe(value)}{hint}"

