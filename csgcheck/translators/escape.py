"""Text and numbers from ``.RT`` files on their way into generated SDL or SCAD.

**Comments.** Names and notes only ever appear inside ``//`` line comments in the output;
identifiers are generated from indices. A ``//`` comment runs to the end of its line in both
targets (POV-Ray's tokenizer, ``Get_Token`` in ``source/tokenize.cpp`` of 3.6, ``case '/'``:
after ``//`` it reads to the next ``'\\n'``; OpenSCAD's lexer, ``src/lexer.l``:
``"//"[^\\n]*\\n?``), so the one thing the grammar needs escaped is a line break (CR too: an
editor ends a line there; tests/test_convert_output.py renders such names with POV-Ray 3.7).
Everything else of the scene's text is kept as written, punctuation and letters of any script
included (``{``, ``"``, ``#``, ``*/`` and ``è`` end nothing there). Escaped besides the line
breaks, as :mod:`csgcheck.harness.report.log_text` escapes what reaches a log (the same
categories and escapes: it takes them from here): the other control
characters, format characters (bidirectional overrides reorder what a reader of the file sees),
lone surrogates (a file name's bytes that are not UTF-8, which UTF-8 cannot encode), line and
paragraph separators and unassigned code points, each as a Python string literal writes it
(``\\n``, ``\\x1b``, ``\\u202e``).

**Numbers.** A number the scene holds is written with the digits it was read with; a number
computed from the scene's (a colour ``DIFRFL * LOCLWGT``, a cylinder's top ``LOC + HEIGHT *
AXIS``) is written with the fewest significant digits that come within :data:`NOISE_ULPS` units
in the last place of it: float64 arithmetic adds an error of half an ulp an operation (IEEE 754
round to nearest), so ``0.2 * 0.4``, ``0.08000000000000002`` in ``repr``, is written ``0.08``.
A scene's value typed with 16 or 17 digits may lose its last (it is within 4 ulps of the
16-digit number), which no picture can show. The basis is ulps, not a relative
1e-12: a scene moved 1e9 away (``csgcheck stress``) holds coordinates such as
``1000000000.1234568``, which a relative 1e-12 would move by 5e-4, 4000 times float64's own
resolution there; 4 ulps moves a value by at most 9e-16 of itself, so the renders of the
POV-Ray and OpenSCAD adapters stay the pictures of the exact numbers.
"""

from __future__ import annotations

import contextlib
import contextvars
import math
import unicodedata
from collections.abc import Iterator

#: Unicode categories a comment escapes, and a log line too (``csgcheck.harness.report.log_text``):
#: controls (line breaks among them), format characters, lone surrogates, line and paragraph
#: separators, unassigned code points.
ESCAPED_CATEGORIES = frozenset({"Cc", "Cf", "Cs", "Zl", "Zp", "Cn"})
#: Named escapes, as in a Python string literal.
NAMED = {"\n": "\\n", "\r": "\\r", "\t": "\\t"}
#: How far (units in the last place) a written number may be from the float it stands for:
#: a few float64 operations' rounding (module docstring).
NOISE_ULPS = 4
#: The longest ``repr`` written as it is without a search: 15 characters hold at most 14
#: significant digits, and two decimals of 15 digits or fewer lie more than 4 ulps apart.
SHORT = 15
#: float64 round-trips through 17 significant digits (IEEE 754-2008 §5.12.2): the most written.
MAX_DIGITS = 17


def escape_char(c: str) -> str:
    """One character as a Python string literal writes it (a lone surrogate of
    ``surrogateescape``, U+DC80-U+DCFF, as the byte it stands for: ``\\xff``)."""
    if c in NAMED:
        return NAMED[c]
    n = ord(c)
    if 0xDC80 <= n <= 0xDCFF:
        return f"\\x{n - 0xDC00:02x}"
    if n <= 0xFF:
        return f"\\x{n:02x}"
    if n <= 0xFFFF:
        return f"\\u{n:04x}"
    return f"\\U{n:08x}"


def comment_text(text: str) -> str:
    """``text`` for a ``//`` line comment: as written, but for the characters of
    :data:`ESCAPED_CATEGORIES` (line breaks first), escaped (module docstring)."""
    if text.isprintable():  # the common case, at C speed (no Cc, Cf, Cs, Zl, Zp, Cn; spaces kept)
        return text
    return "".join(escape_char(c) if unicodedata.category(c) in ESCAPED_CATEGORIES else c for c in text)


#: Whether :func:`number` writes for a person (:func:`readable_numbers`) or exactly.
_READABLE: contextvars.ContextVar[bool] = contextvars.ContextVar("csgcheck_readable_numbers", default=False)


@contextlib.contextmanager
def readable_numbers() -> Iterator[None]:
    """Within the block (``csgcheck convert``, whose output people read), :func:`number` writes
    :func:`readable`'s digits. Outside it, the exact ``repr``: what an adapter hands its tool
    is the scene's own floats, so that faces the scene makes coincident stay coincident in the
    tool (rounded by up to 4 ulps, two boxes' shared face in tests/test_fuzz_findings.py's
    intersection_of_flush_boxes no longer was, and POV-Ray's shadow feelers there changed)."""
    token = _READABLE.set(True)
    try:
        yield
    finally:
        _READABLE.reset(token)


def number(x: float) -> str:
    """A finite float: exactly (``repr``, the shortest form that reads back as it), or, within
    :func:`readable_numbers`, as :func:`readable` writes it."""
    v = float(x)
    if not math.isfinite(v):
        raise ValueError(f"non-finite number {v!r} cannot be written")
    if v == 0:
        return "0"
    return readable(v) if _READABLE.get() else repr(v)


def readable(v: float) -> str:
    """A finite, non-zero float in the fewest significant digits within :data:`NOISE_ULPS` of
    it (``repr``'s exact form where that is as short; module docstring)."""
    exact = repr(v)
    if len(exact) <= SHORT:  # no shorter decimal is within a few ulps of a number this short
        return exact
    # the error of rounding to d digits never grows with d (the finer grid holds the coarser):
    # the fewest digits within the allowance, by bisection
    allowed = NOISE_ULPS * math.ulp(v)

    def near(digits: int) -> bool:
        return abs(float(f"{v:.{digits}g}") - v) <= allowed

    if not near(15):  # most such numbers (a sphere's vertices): 16 or 17 digits, two tries
        return repr(float(f"{v:.16g}")) if near(16) else exact
    low, high = 1, 15
    while low < high:
        mid = (low + high) // 2
        if near(mid):
            high = mid
        else:
            low = mid + 1
    return repr(float(f"{v:.{low}g}"))  # the shortest exact form of the float written (1e5 as 100000.0)


def vector(v) -> str:
    """``<x, y, z>`` for SDL."""
    return "<" + ", ".join(number(x) for x in v) + ">"


def array(v) -> str:
    """``[x, y, z]`` for SCAD."""
    return "[" + ", ".join(number(x) for x in v) + "]"
