"""One-line descriptions of PyYAML's errors, for ``FILE:LINE: reason`` messages.

Interface: :func:`yaml_fault` ``(exc, text) -> (":LINE" or "", reason)``. PyYAML's
own messages span several lines, and its ReaderError (a control character such as
NUL) carries a position in the text instead of a line mark.
"""

from __future__ import annotations

import yaml


def yaml_fault(exc: yaml.YAMLError, text: str) -> tuple[str, str]:
    """(":LINE" or "", one-line reason) of a PyYAML error raised while reading ``text``."""
    if isinstance(exc, yaml.MarkedYAMLError):
        mark = exc.problem_mark or exc.context_mark
        reason = exc.problem or exc.context or type(exc).__name__
        return (f":{mark.line + 1}" if mark is not None else ""), reason
    if isinstance(exc, yaml.reader.ReaderError):  # a control character: no mark, a position in the text
        line = text.count("\n", 0, exc.position) + 1
        code = ord(exc.character) if isinstance(exc.character, str) else int(exc.character)
        return f":{line}", f"character {code:#06x} is not allowed in a YAML file"
    return "", str(exc).splitlines()[0]
