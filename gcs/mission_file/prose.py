"""A mission file's range messages; values are written by :mod:`uavm_sitl.contracts.yaml_values`.

Interface
---------
- ``_range_message(value, range) -> str``: ``"95 is beyond ±80 deg (RPY singular)"`` or
  ``"... is outside (0, 300] m"`` for a :class:`~gcs.mission_file.schema._Range`.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from uavm_sitl.contracts.yaml_values import show

if TYPE_CHECKING:
    from gcs.mission_file.schema import _Range


def _range_message(value: object, r: _Range) -> str:
    unit = f" {r.unit}" if r.unit else ""
    reason = f" ({r.reason})" if r.reason else ""
    if not r.lo_open and not r.hi_open and r.lo == -r.hi:
        return f"{show(value)} is beyond ±{show(r.hi)}{unit}{reason}"
    interval = f"{'(' if r.lo_open else '['}{show(r.lo)}, {show(r.hi)}{')' if r.hi_open else ']'}"
    return f"{show(value)} is outside {interval}{unit}{reason}"
