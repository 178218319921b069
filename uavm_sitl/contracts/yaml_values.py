"""Values as the project's file errors write them: pure functions of a value read from YAML.

Interface
---------
- :func:`show` ``(value) -> str``: a value as YAML would write it (``true``, ``.nan``, ``3`` for 3.0, ``'text'``).
- :func:`describe` ``(value) -> str``: what a value is (``"the text 'x'"``, ``"a list"``, ``"nothing (null)"``).
- :func:`kind_of` ``(value) -> str``: the kind only (``"a number"``, ``"a collection"``).
- :func:`looks_numeric` ``(text) -> bool``: text that ``float`` reads (a number YAML 1.1 took for text).
- :data:`TYPE_NAMES`: a JSON Schema ``type`` as "expected ..." writes it (``object``: ``a mapping``).
"""

from __future__ import annotations

import math

TYPE_NAMES = {"number": "a number", "integer": "an integer", "object": "a mapping", "array": "a list",
              "string": "text", "boolean": "true or false", "null": "nothing"}  # fmt: skip


def show(value: object) -> str:
    """``value`` as YAML would write it: ``true``, ``.nan``, ``-.inf``, ``3`` for 3.0, ``'text'``."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        if math.isnan(value):
            return ".nan"
        if math.isinf(value):
            return ".inf" if value > 0 else "-.inf"
        return str(int(value)) if value.is_integer() and abs(value) < 1e15 else repr(value)
    if isinstance(value, str):
        return repr(value)
    return str(value)


def kind_of(value: object) -> str:
    """The kind of ``value`` only: ``null``, ``a boolean``, ``a number``, ``a collection``, ``a date``..."""
    if value is None:
        return "null"
    if isinstance(value, bool):
        return "a boolean"
    if isinstance(value, (int, float)):
        return "a number"
    return "a collection" if isinstance(value, (list, dict)) else f"a {type(value).__name__}"


def describe(value: object) -> str:
    """What ``value`` is, for "got ...": ``1.5``, ``true (a boolean)``, ``the text 'x'``, ``a list``, ``nothing (null)``."""
    if value is None:
        return "nothing (null)"
    if isinstance(value, bool):
        return f"{show(value)} (a boolean)"
    if isinstance(value, (int, float)):
        return show(value)
    if isinstance(value, str):
        return f"the text {value!r}"
    if isinstance(value, list):
        return "a list"
    if isinstance(value, dict):
        return "a mapping"
    return f"a {type(value).__name__}"


def looks_numeric(text: str) -> bool:
    """True if ``float`` reads ``text`` (``"1e5"``: YAML 1.1 reads it as text)."""
    try:
        float(text)
    except ValueError:
        return False
    return True
