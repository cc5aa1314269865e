"""The judge's cost as the work grows (``make bench``; issue 45, item 2).

``compare`` renders a scene every way, then judges: allowances, predictions, the ID and
colour comparisons, the explanations (which may render the reference again under a tool's
rules). Here each scene is compared once to fill a :class:`RenderCache` with every render
the judge asks for, then compared again from that cache: the second run's time is the
judge's alone (its cache look-ups included), printed against

- **pixels**: thesis scene 1 from 320x200 to 1920x1200;
- **primitives**: n spheres as a flat union and as a slab minus a chain of n spheres (the
  deep tree of ``bench.py``'s section 3a), n = 10, 100, 1000;
- **PLANEs**: a convex cell of n half-spaces tangent to a sphere (what a meshed import of a
  sphere writes: a polyhedron as an intersection of PLANEs), n = 100 to 5,000,

with the exponent of a least-squares fit of log time on log work (1: linear). The goal
(issue 45): linear in pixels, at most n log n in primitives (an exponent a little over 1),
a 1000-primitive scene judged in under 5 s at 320x200.

Usage: ``.venv/bin/python benchmarks/judge_scaling.py [--renderers pov,mesh] [--quick]``.
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import statistics
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from benchmarks.bench import _many  # noqa: E402
from benchmarks.machine import describe  # noqa: E402
from csgcheck import scenes  # noqa: E402
from csgcheck.harness.judge.compare import compare  # noqa: E402
from csgcheck.harness.renderers import RenderCache  # noqa: E402
from csgcheck.scenes.model import CsgLine, Material, Plane  # noqa: E402
from csgcheck.scenes.request import RenderRequest  # noqa: E402


def planes_cell(n: int) -> scenes.Scene:
    """A convex cell of ``n`` PLANEs tangent to a sphere of radius 220 about (0, 0, 120)
    (normals on a Fibonacci sphere), intersected in a chain, in thesis scene 2's setting."""
    base = scenes.load("goruntu2")
    mat = Material("M", "DUZ", (0.1, 0.1, 0.1), (0.6, 0.5, 0.4), (0.2, 0.2, 0.2), 10.0)
    centre, r = np.array([0.0, 0.0, 120.0]), 220.0
    k = np.arange(n) + 0.5
    z = 1 - 2 * k / n
    phi = math.pi * (1 + 5**0.5) * k
    normals = np.stack([np.sqrt(1 - z * z) * np.cos(phi), np.sqrt(1 - z * z) * np.sin(phi), z], axis=1)
    prims = []
    for i, nv in enumerate(normals):
        # inside where a x + b y + c z + d <= 0: the side of the tangent plane the centre is on
        d = -float(nv @ centre) - r
        prims.append(Plane((*map(float, nv), d), "M", f"H{i}"))
    lines, prev, pc = [], "H0", "P"
    for i in range(1, n):
        lines.append(CsgLine(prev, pc, f"H{i}", "P", "*", f"C{i}"))
        prev, pc = f"C{i}", "C"
    return dataclasses.replace(base, materials=(mat,), primitives=tuple(prims), csg=tuple(lines), name=f"cell{n}")


def judge_seconds(scene: scenes.Scene, size, renderers, repeats: int) -> tuple[float, float]:
    """(median seconds of the judge alone over ``repeats`` compares from a filled cache,
    seconds of the first compare, renders included)."""
    cache = RenderCache()
    request = RenderRequest(size=size)
    t0 = time.perf_counter()
    compare(scene, request, ["ref", *renderers], cache=cache)
    first = time.perf_counter() - t0
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        compare(scene, request, ["ref", *renderers], cache=cache)
        times.append(time.perf_counter() - t0)
    return statistics.median(times), first


def exponent(work: list[float], seconds: list[float]) -> float:
    """The slope of log seconds against log work (least squares)."""
    return float(np.polyfit(np.log(work), np.log(seconds), 1)[0])


def sweep(title: str, cases, renderers, repeats: int) -> None:
    print(f"\n{title}")
    print(f"{'case':<28} {'work':>10} {'judge s':>9} {'first s':>9}")
    work, secs = [], []
    for label, units, scene, size in cases:
        judge, first = judge_seconds(scene, size, renderers, repeats)
        work.append(units)
        secs.append(judge)
        print(f"{label:<28} {units:>10} {judge:9.2f} {first:9.2f}")
    if len(work) > 1:
        print(f"fitted exponent: {exponent(work, secs):.2f}")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--renderers", default="pov,mesh", help="the renderers judged beside the reference")
    ap.add_argument("--quick", action="store_true", help="smaller sweeps, one repeat")
    args = ap.parse_args(argv)
    renderers = [r for r in args.renderers.split(",") if r]
    repeats = 1 if args.quick else 3
    print(f"machine: {describe()}")
    print(f"the judge alone (renders cached), renderers ref,{','.join(renderers)}; median of {repeats}")
    g1 = scenes.load("goruntu1")
    sizes = [(320, 200), (640, 400), (1280, 800)] + ([] if args.quick else [(1920, 1200)])
    sweep("pixels (thesis scene 1)", [(f"{w}x{h}", w * h, g1, (w, h)) for w, h in sizes], renderers, repeats)
    counts = (10, 100) if args.quick else (10, 100, 1000)
    for deep in (False, True):
        cases = [(f"{n} spheres, {'deep' if deep else 'flat'}", n, _many(n, deep), (320, 200)) for n in counts]
        sweep(f"primitives ({'deep tree' if deep else 'flat union'}, 320x200)", cases, renderers, repeats)
    planes = (100, 500) if args.quick else (100, 500, 1000, 2000, 5000)
    cases = [(f"cell of {n} PLANEs", n, planes_cell(n), (320, 200)) for n in planes]
    sweep("PLANEs (a convex cell, 320x200)", cases, renderers, repeats)
    return 0


if __name__ == "__main__":
    sys.exit(main())
