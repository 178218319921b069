"""Values as a mission file's error messages write them. Pure functions of the value.

Interface
---------
- ``_show(value) -> str``: a value as YAML would write it (``true``, ``.nan``, ``3`` for 3.0, ``'text'``).
- ``_describe(value) -> str``: what a value is (``"the text 'x'"``, ``"a list"``, ``"nothing (null)"``).
- ``_kind_of(value) -> str``: the kind only (``"a number"``, ``"a collection"``).
- ``_range_message(value, range) -> str``: ``"95 is beyond ±80 deg (RPY singular)"`` or
  ``"... is outside (0, 300] m"`` for a :class:`~gcs.mission_file.schema._Range`.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from gcs.mission_file.schema import _Range

def _range_message(value: object, r: _Range) -> str:
    unit = f" {r.unit}" if r.unit else ""
    reason = f" ({r.reason})" if r.reason else ""
    if not r.lo_open and not r.hi_open and r.lo == -r.hi:
        return f"{_show(value)} is beyond ±{_show(r.hi)}{unit}{reason}"
    interval = f"{'(' if r.lo_open else '['}{_show(r.lo)}, {_show(r.hi)}{')' if r.hi_open else ']'}"
    return f"{_show(value)} is outside {interval}{unit}{reason}"


def _show(value: object) -> str:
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


def _kind_of(value: object) -> str:
    if value is None:
        return "null"
    if isinstance(value, bool):
        return "a boolean"
    if isinstance(value, (int, float)):
        return "a number"
    return "a collection" if isinstance(value, (list, dict)) else f"a {type(value).__name__}"


def _describe(value: object) -> str:
    if value is None:
        return "nothing (null)"
    if isinstance(value, bool):
        return f"{_show(value)} (a boolean)"
    if isinstance(value, (int, float)):
        return _show(value)
    if isinstance(value, str):
        return f"the text {value!r}"
    if isinstance(value, list):
        return "a list"
    if isinstance(value, dict):
        return "a mapping"
    return f"a {type(value).__name__}"
