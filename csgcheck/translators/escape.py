"""Text from ``.RT`` files on its way into generated SDL or SCAD.

Names only ever appear inside ``//`` line comments in the output; identifiers are
generated from indices. A comment cannot be ended early except by a line break, but
the text is still reduced to a safe alphabet so that no brace, quote, backslash,
``#``, control character or line break from a scene file reaches the output.
"""

from __future__ import annotations

import re

_SAFE = re.compile(r"[^A-Za-z0-9_.+\-]")


def comment_text(text: str) -> str:
    """``text`` with every character outside ``[A-Za-z0-9_.+-]`` as ``?``."""
    return _SAFE.sub("?", text)


def number(x: float) -> str:
    """A float in the shortest form that reads back exactly (``repr``), finite only."""
    v = float(x)
    if v != v or v in (float("inf"), float("-inf")):
        raise ValueError(f"non-finite number {v!r} cannot be written")
    return repr(v) if v != 0 else "0"


def vector(v) -> str:
    """``<x, y, z>`` for SDL."""
    return "<" + ", ".join(number(x) for x in v) + ">"


def array(v) -> str:
    """``[x, y, z]`` for SCAD."""
    return "[" + ", ".join(number(x) for x in v) + "]"
