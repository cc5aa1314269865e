"""Writes the scenes the OpenCASCADE renderer was checked on (issue 42 item 1) beyond the
bundled and own ones: coincident faces at 1e-4 scale, a deep tree of mixed operators at
1e4 scale moved far from the origin, and PLANE half-spaces lying on box faces.

Run: ``.venv/bin/python tools/make_occt_scenes.py [OUTDIR]`` (default ``tests/occt_scenes/``;
the files are committed, and this says how they were made). Not in ``csgcheck/scenes/own/``:
every scene there is compared by every renderer at 320x200 in the test suite.
"""

from __future__ import annotations

import dataclasses
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from csgcheck import scenes  # noqa: E402
from csgcheck.scenes import transform  # noqa: E402
from csgcheck.scenes.model import Box, CsgLine, Cylinder, Ground, Plane, Sphere  # noqa: E402
from tools.make_own_scenes import GROUND_CHECK, PLAIN, RED, TEAL, scene  # noqa: E402


def _box(lo, size, m, n) -> Box:
    return Box(tuple(lo), (size[0], 0.0, 0.0), (0.0, size[1], 0.0), (0.0, 0.0, size[2]), m, n)


def coincident() -> scenes.Scene:
    """Coincident faces, every operator: a box minus a box sharing three of its faces (the
    thesis's gate), two boxes united along a shared face, a box intersected with a box that
    shares its top and a side, a cylinder minus a cylinder of the same axis and radius
    (sharing its side and base), a sphere minus a box whose face is tangent to it; on a
    checkered ground."""
    prims = [
        Ground("G", "P0"),
        _box((-300.0, -50.0, 0.0), (160.0, 100.0, 160.0), "R", "A1"),
        _box((-260.0, -50.0, 0.0), (80.0, 100.0, 120.0), "M", "A2"),
        _box((-100.0, -50.0, 0.0), (80.0, 100.0, 80.0), "T", "B1"),
        _box((-100.0, -50.0, 80.0), (80.0, 100.0, 60.0), "R", "B2"),
        _box((20.0, -50.0, 0.0), (100.0, 100.0, 150.0), "M", "I1"),
        _box((60.0, -80.0, 40.0), (60.0, 160.0, 110.0), "T", "I2"),
        Cylinder((200.0, 0.0, 0.0), (0.0, 0.0, 1.0), 50.0, 150.0, "R", "Y1"),
        Cylinder((200.0, 0.0, 0.0), (0.0, 0.0, 1.0), 50.0, 70.0, "M", "Y2"),
        Sphere((340.0, 0.0, 60.0), 60.0, "T", "S1"),
        _box((340.0, -70.0, 0.0), (70.0, 140.0, 140.0), "M", "S2"),
    ]
    lines = [
        CsgLine("A1", "P", "A2", "P", "-", "CA"),
        CsgLine("B1", "P", "B2", "P", "+", "CB"),
        CsgLine("I1", "P", "I2", "P", "*", "CI"),
        CsgLine("Y1", "P", "Y2", "P", "-", "CY"),
        CsgLine("S1", "P", "S2", "P", "-", "CS"),
    ]
    return scene(prims, lines, (PLAIN, RED, TEAL, GROUND_CHECK), eye=(200.0, -900.0, 350.0), rotate=-12.0, tilt=15.0)


def deep_mixed(levels: int = 120) -> scenes.Scene:
    """A tree ``levels`` deep whose operators change at every level, so that no chain of one
    operator can be built as one Boolean: a column of slices, each level the solid so far
    united with a thin box, then cut by a sphere, then intersected with a tall cylinder."""
    prims = [Ground("G", "P0"), _box((-60.0, -60.0, 0.0), (120.0, 120.0, 8.0), "R", "K0")]
    lines: list[CsgLine] = []
    prev, klass = "K0", "P"
    for k in range(levels):
        op = "+-*"[k % 3]
        z = 4.0 + 2.5 * k
        if op == "+":
            p = _box((-60.0 + 0.3 * k, -60.0, z), (120.0, 120.0, 4.0), "T" if k % 2 else "R", f"X{k}")
        elif op == "-":
            p = Sphere((55.0 - 0.9 * k, 40.0 * ((k // 3) % 3 - 1), z + 2.0), 14.0, "M", f"X{k}")
        else:
            p = Cylinder((0.0, 0.0, -1.0), (0.02 * (k % 5 - 2), 0.01, 1.0), 95.0 - 0.1 * k, 400.0, "M", f"X{k}")
        prims.append(p)
        lines.append(CsgLine(prev, klass, p.name, "P", op, f"D{k}"))  # type: ignore[arg-type]
        prev, klass = f"D{k}", "C"
    base = scene(prims, lines, (PLAIN, RED, TEAL, GROUND_CHECK), eye=(330.0, -620.0, 420.0), rotate=-28.0, tilt=24.0)
    return transform.similarity(base, 1e4, (3e7, -2e7, 0.0))


def planes_on_faces() -> scenes.Scene:
    """PLANE half-spaces lying on box faces: a box cut by a PLANE through its top face's
    plane (nothing left of the top face but the PLANE's), a box intersected with a tilted
    PLANE through two of its edges (a wedge), and the ground under boxes standing on it."""
    prims = [
        Ground("G", "P0"),
        _box((-250.0, -60.0, 0.0), (120.0, 120.0, 120.0), "R", "BA"),
        Plane((0.0, 0.0, -1.0, 120.0), "M", "QA"),
        _box((-60.0, -60.0, 0.0), (120.0, 120.0, 120.0), "T", "BB"),
        Plane((1.0, 0.0, 1.0, -60.0), "R", "QB"),
        _box((130.0, -60.0, 0.0), (120.0, 120.0, 120.0), "M", "BC"),
    ]
    lines = [CsgLine("BA", "P", "QA", "P", "-", "CA"), CsgLine("BB", "P", "QB", "P", "*", "CB")]
    return scene(prims, lines, (PLAIN, RED, TEAL, GROUND_CHECK), eye=(150.0, -800.0, 380.0), rotate=-10.0, tilt=20.0)


def main(argv=None) -> int:
    args = sys.argv[1:] if argv is None else argv
    out = Path(args[0]) if args else Path(__file__).resolve().parent.parent / "tests" / "occt_scenes"
    out.mkdir(parents=True, exist_ok=True)
    made = {
        "coincident_1e-4": (transform.similarity(coincident(), 1e-4, (0.05, -0.02, 0.0)), coincident.__doc__),
        "deep_mixed_1e4": (deep_mixed(), deep_mixed.__doc__),
        "planes_on_faces": (planes_on_faces(), planes_on_faces.__doc__),
    }
    for name, (s, why) in made.items():
        s = dataclasses.replace(s, materials=tuple(dict.fromkeys(s.materials)))
        text = " ".join((why or "").split())
        scenes.write(s, out / f"{name}.rt", header=f"{name}.rt: {text}\nmade by tools/make_occt_scenes.py")
        print(f"{out / name}.rt: {len(s.primitives)} primitives")
    return 0


if __name__ == "__main__":
    sys.exit(main())
