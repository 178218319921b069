"""What the processes wrote: the lines that show an error, the recorder's ``--json`` summary.

Interface: :func:`error_lines` (by :data:`~uavm_sitl.orchestration.soak.config.ERROR_PATTERN`) and
:func:`recorder_summary`. No I/O: both read text already read.
"""

from __future__ import annotations

import json
from typing import Any

from uavm_sitl.orchestration.soak.config import ERROR_PATTERN


def error_lines(text: str, limit: int = 20) -> list[str]:
    """The lines of ``text`` that show an exception or an error (:data:`ERROR_PATTERN`), at most ``limit``."""
    return [line.strip() for line in text.splitlines() if ERROR_PATTERN.search(line)][:limit]


def recorder_summary(text: str) -> dict[str, Any]:
    """The recorder's ``--json`` summary (the last JSON object of its output), or {} if none."""
    start = text.rfind("\n{")
    start = 0 if start < 0 and text.startswith("{") else start
    if start < 0:
        return {}
    try:
        value = json.loads(text[start:])
    except ValueError:
        return {}
    return value if isinstance(value, dict) else {}
