"""A small pure-Python Table 5.1 combine, written for the tests (thesis ch. 5).

Independent of the kernel's event merge: it classifies the elementary intervals
between all ends by Table 5.1, takes maximal runs of "in" intervals, fuses runs whose
gap is under ``tol`` and drops those no longer than ``tol`` (the regularised result).
"""

from __future__ import annotations

import math

TABLE_5_1 = {
    "+": lambda a, b: a or b,
    "*": lambda a, b: a and b,
    "-": lambda a, b: a and not b,
}


def _inside(spans, x: float) -> bool:
    return any(t0 < x < t1 for t0, _, t1, _ in spans)


def _mid(a: float, b: float) -> float:
    if math.isinf(a) and math.isinf(b):
        return 0.0
    if math.isinf(a):
        return b - 1.0
    if math.isinf(b):
        return a + 1.0
    return a + (b - a) / 2


def combine(op: str, a, b, tol: float):
    """``a op b`` for lists of ``(t0, code0, t1, code1)``; codes of B flip (xor 1) under -."""
    code_at: dict[float, int] = {}
    for t0, c0, t1, c1 in b:
        flip = (lambda c: c ^ 1 if c >= 0 else c) if op == "-" else (lambda c: c)
        code_at.setdefault(t0, flip(c0))
        code_at.setdefault(t1, flip(c1))
    for t0, c0, t1, c1 in a:  # A wins ties, as in the kernel
        code_at[t0] = c0
        code_at[t1] = c1
    ends = sorted(code_at)
    runs = []
    for lo, hi in zip(ends, ends[1:]):
        if not TABLE_5_1[op](_inside(a, _mid(lo, hi)), _inside(b, _mid(lo, hi))):
            continue
        if runs and runs[-1][1] == lo:
            runs[-1][1] = hi
        else:
            runs.append([lo, hi])
    fused = []
    for lo, hi in runs:
        if fused and lo - fused[-1][1] < tol:
            fused[-1][1] = hi
        else:
            fused.append([lo, hi])
    return [(lo, code_at[lo], hi, code_at[hi]) for lo, hi in fused if hi - lo > tol]
