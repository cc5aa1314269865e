"""Writes csgcheck/scenes/extreme/*.rt, the built cases of the stability study (csgcheck/harness/studies/stress.py).

Run: .venv/bin/python tools/make_extreme_scenes.py  (the files are committed; this says
how they were made).
"""

from __future__ import annotations

import dataclasses
import math
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from csgcheck import scenes
from csgcheck.scenes.model import Box, CsgLine, Ground, Lamp, Material, Sphere

OUT = Path(__file__).resolve().parent.parent / "csgcheck" / "scenes" / "extreme"
BASE = scenes.load("goruntu2")
MAT = (Material("M", "DUZ", (0.2, 0.2, 0.2), (0.7, 0.5, 0.3), (0.2, 0.2, 0.2), 10.0),)
LAMP = (Lamp((-1000.0, -800.0, 1000.0), 300.0, (1.0, 1.0, 1.0)),)


def scene(prims, lines=(), obspos=(450.0, -850.0, 300.0), rotate=-25.0, tilt=8.0):
    obs = dataclasses.replace(BASE.observer, obspos=obspos, rotate=rotate, tilt=tilt)
    return dataclasses.replace(BASE, observer=obs, materials=MAT, lamps=LAMP, primitives=tuple(prims), csg=tuple(lines))


def write(name: str, s, why: str) -> None:
    scenes.write(s, OUT / f"{name}.rt", header=f"{name}.rt: {why}\nmade by tools/make_extreme_scenes.py")


def main() -> None:
    OUT.mkdir(parents=True, exist_ok=True)
    cube = Box((0.0, 0.0, 0.0), (200.0, 0.0, 0.0), (0.0, 200.0, 0.0), (0.0, 0.0, 200.0), "M", "B")
    # the eye 0.1 above the plane of the cube's top face, looking along it
    write(
        "grazing",
        scene([Ground("M", "G"), cube], obspos=(100.0, -900.0, 200.1), tilt=0.0, rotate=0.0),
        "a grazing view: the eye 1e-4 of the scene's size above the plane of a face",
    )
    write(
        "tangent_ground",
        scene([Ground("M", "G"), Sphere((0.0, 0.0, 90.0), 90.0, "M", "S")]),
        "a sphere resting on the ground (tangent at one point)",
    )
    a, b = Sphere((-60.0, 0.0, 120.0), 60.0, "M", "A"), Sphere((40.0, 0.0, 120.0), 40.0, "M", "B")
    write(
        "tangent_spheres",
        scene([Ground("M", "G"), a, b], [CsgLine("A", "P", "B", "P", "+", "AB")]),
        "two spheres touching at one point, in a union",
    )
    slab = Box(
        (-150.0, -150.0, 100.0), (300.0, 0.0, 0.0), (0.0, 300.0, 0.0), (0.0, 0.0, 300e-6 * math.sqrt(2)), "M", "T"
    )
    write("thin_slab", scene([Ground("M", "G"), slab]), "a slab 1e-6 of the scene's size thick, seen from above")
    far = scene([Sphere((0.0, 20000.0, 0.0), 0.5, "M", "S")], obspos=(0.0, 0.0, 0.0), rotate=0.0, tilt=0.0)
    far = dataclasses.replace(far, observer=dataclasses.replace(far.observer, flength=4000.0))
    write(
        "far_small_sphere",
        far,
        "a sphere of radius 0.5 seen from 2e4 through a telephoto lens: b^2 - c cancels in fp32",
    )
    for k in (-4, -1, 1, 4):
        y = -70.0
        for _ in range(abs(k)):
            y = math.nextafter(y, math.copysign(math.inf, k))
        outer = Box((-100.0, -70.0, 60.0), (250.0, 0.0, 0.0), (0.0, 300.0, 0.0), (0.0, 0.0, 250.0), "M", "P9")
        inner = Box((-50.0, y, 60.0), (150.0, 0.0, 0.0), (0.0, 300.0, 0.0), (0.0, 0.0, 150.0), "M", "P6")
        s = scene([Ground("M", "G"), outer, inner], [CsgLine("P9", "P", "P6", "P", "-", "GATE")])
        write(
            f"ulp_faces_{'m' if k < 0 else 'p'}{abs(k)}",
            s,
            f"scene 1's gate with P6's front face moved by {k:+d} ulp (fp64) off P9's",
        )


if __name__ == "__main__":
    main()
