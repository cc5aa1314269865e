"""Writes the scenes of issue 10 that stress what the thesis scenes do not: scales and
offsets at the tools' numeric limits, many primitives, faces on checker boundaries,
tangent solids, a mirror corridor, coloured lamps, several focal lengths and every
primitive kind as each operand of each operator.

Run: ``.venv/bin/python tools/make_own_scenes.py [OUTDIR]`` (default ``csgcheck/scenes/own/``; the
files are committed, and this says how they were made).
"""

from __future__ import annotations

import dataclasses
import math
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from csgcheck import scenes
from csgcheck.scenes import transform
from csgcheck.scenes.model import Box, Checker, Cone, CsgLine, Cylinder, Ground, Lamp, Material, Observer, Sphere

G1 = scenes.load("goruntu1")
BASE = scenes.load("goruntu2")
PLAIN = Material("M", "DUZ", (0.2, 0.2, 0.2), (0.7, 0.5, 0.3), (0.2, 0.2, 0.2), 10.0)
RED = Material("R", "DUZ", (0.2, 0.05, 0.05), (0.8, 0.2, 0.15), (0.3, 0.3, 0.3), 12.0)
TEAL = Material("T", "DUZ", (0.05, 0.2, 0.2), (0.15, 0.6, 0.55), (0.2, 0.2, 0.3), 8.0)
GROUND_CHECK = Material(
    "G",
    "CHECKER",
    (0.1, 0.1, 0.1),
    (0.7, 0.7, 0.7),
    (0.0, 0.0, 0.0),
    4.0,
    Checker((0.9, 0.85, 0.7), (0.25, 0.3, 0.45), 0.01),
)


def scene(
    prims,
    lines=(),
    materials=(PLAIN,),
    lamps=None,
    eye=(450.0, -850.0, 300.0),
    rotate=-25.0,
    tilt=8.0,
    flength=3.5,
    rdepth=1,
    reflwgt=(0.0, 0.0, 0.0),
) -> scenes.Scene:
    obs = Observer(flength, eye, rotate, tilt)
    env = dataclasses.replace(BASE.environment, rdepth=rdepth, reflwgt=reflwgt)
    lamps = lamps if lamps is not None else (Lamp((-1000.0, -800.0, 1000.0), 30.0, (1.0, 1.0, 1.0)),)
    return dataclasses.replace(
        BASE,
        observer=obs,
        environment=env,
        materials=tuple(materials),
        lamps=tuple(lamps),
        primitives=tuple(prims),
        csg=tuple(lines),
    )


def chain(first: str, names: list[str], op: str, prefix: str) -> list[CsgLine]:
    lines, prev, klass = [], first, "P"
    for k, name in enumerate(names):
        lines.append(CsgLine(prev, klass, name, "P", op, f"{prefix}{k}"))
        prev, klass = f"{prefix}{k}", "C"
    return lines


def holes_box() -> scenes.Scene:
    """A box drilled by 16 spherical holes, its faces on multiples of the checker's cube
    side 1/TILE = 25 (TILE 0.04): a face on a cube boundary must show one tile."""
    check = Material(
        "C",
        "CHECKER",
        (0.2, 0.2, 0.2),
        (0.7, 0.7, 0.7),
        (0.1, 0.1, 0.1),
        6.0,
        Checker((0.9, 0.3, 0.2), (0.2, 0.35, 0.9), 0.04),
    )
    box = Box((-150.0, -100.0, 0.0), (300.0, 0.0, 0.0), (0.0, 200.0, 0.0), (0.0, 0.0, 100.0), "C", "B")
    holes = [Sphere((-112.5 + 75.0 * (k % 4), -75.0 + 50.0 * (k // 4), 100.0), 20.0, "M", f"H{k}") for k in range(16)]
    return scene(
        [box, *holes],
        chain("B", [h.name for h in holes], "-", "D"),
        (PLAIN, check),
        eye=(-420.0, -620.0, 420.0),
        rotate=35.0,
        tilt=30.0,
        flength=6.0,
    )


def sphereflake(levels: int) -> list[Sphere]:
    """A sphereflake: each sphere carries children of a third its radius on its surface."""
    out = [Sphere((0.0, 0.0, 150.0), 100.0, "R", "F0")]
    frontier = [(out[0], None)]
    dirs = [
        (math.cos(a) * math.cos(e), math.sin(a) * math.cos(e), math.sin(e))
        for e in (0.0, 0.6)
        for a in [2 * math.pi * k / 6 + 0.3 * (e > 0) for k in range(6)]
    ]
    for _ in range(levels):
        nxt = []
        for parent, _ in frontier:
            for d in dirs[:9]:
                r = parent.radius / 3
                c = tuple(parent.loc[i] + (parent.radius + r) * d[i] for i in range(3))
                s = Sphere(c, r, "T", f"F{len(out)}")
                out.append(s)
                nxt.append((s, d))
        frontier = nxt
    return out


def flake_flat() -> scenes.Scene:
    """A sphereflake of 820 spheres as standalone primitives (their union)."""
    flake = sphereflake(3)
    return scene(
        [Ground("M", "G"), *flake],
        (),
        (PLAIN, RED, TEAL),
        eye=(350.0, -700.0, 420.0),
        rotate=-25.0,
        tilt=20.0,
        flength=3.0,
    )


def flake_chain() -> scenes.Scene:
    """A slab minus 600 spheres, one difference after another (a 600-deep chain)."""
    slab = Box((-300.0, -300.0, 0.0), (600.0, 0.0, 0.0), (0.0, 600.0, 0.0), (0.0, 0.0, 60.0), "R", "SLAB")
    k = 25
    balls = [Sphere((-288.0 + 24.0 * (i % k), -288.0 + 24.0 * (i // k), 60.0), 9.0, "T", f"S{i}") for i in range(600)]
    return scene(
        [Ground("M", "G"), slab, *balls],
        chain("SLAB", [b.name for b in balls], "-", "C"),
        (PLAIN, RED, TEAL),
        eye=(0.0, -820.0, 640.0),
        rotate=0.0,
        tilt=38.0,
    )


def tangent() -> scenes.Scene:
    """Solids that touch: a sphere on the ground, two spheres touching, a cube on a cube
    (sharing a face, in a union), a cylinder touching a box edge-on."""
    prims = [
        Ground("M", "G"),
        Sphere((-200.0, 0.0, 60.0), 60.0, "R", "S1"),
        Sphere((-80.0, 0.0, 60.0), 60.0, "T", "S2"),
        Box((40.0, -50.0, 0.0), (100.0, 0.0, 0.0), (0.0, 100.0, 0.0), (0.0, 0.0, 100.0), "R", "B1"),
        Box((40.0, -50.0, 100.0), (100.0, 0.0, 0.0), (0.0, 100.0, 0.0), (0.0, 0.0, 100.0), "T", "B2"),
        Cylinder((190.0, 0.0, 0.0), (0.0, 0.0, 1.0), 50.0, 150.0, "T", "Y1"),
    ]
    lines = [CsgLine("S1", "P", "S2", "P", "+", "U1"), CsgLine("B1", "P", "B2", "P", "+", "U2")]
    return scene(prims, lines, (PLAIN, RED, TEAL))


def mirror_corridor() -> scenes.Scene:
    """Two facing mirrors (RDEPTH 4) with a red and a blue lamp and a sphere between."""
    mirror = Material("MI", "DUZ", (0.05, 0.05, 0.05), (0.2, 0.2, 0.2), (0.5, 0.5, 0.5), 30.0)
    prims = [
        Ground("M", "G"),
        Box((-300.0, -400.0, 0.0), (10.0, 0.0, 0.0), (0.0, 800.0, 0.0), (0.0, 0.0, 300.0), "MI", "W1"),
        Box((290.0, -400.0, 0.0), (10.0, 0.0, 0.0), (0.0, 800.0, 0.0), (0.0, 0.0, 300.0), "MI", "W2"),
        Sphere((0.0, 100.0, 80.0), 80.0, "R", "S"),
        Cone((120.0, -50.0, 120.0), (0.0, 0.0, 1.0), 50.0, 120.0, "T", "K"),
    ]
    lamps = (Lamp((-150.0, -300.0, 400.0), 10.0, (0.9, 0.3, 0.2)), Lamp((150.0, 200.0, 350.0), 10.0, (0.2, 0.4, 0.9)))
    return scene(
        prims,
        (),
        (PLAIN, RED, TEAL, mirror),
        lamps,
        eye=(0.0, -900.0, 200.0),
        rotate=0.0,
        tilt=5.0,
        flength=2.5,
        rdepth=4,
        reflwgt=(0.5, 0.5, 0.5),
    )


def operators() -> scenes.Scene:
    """Every primitive kind as each operand of each operator: the twelve ordered pairs of
    sphere, box, cylinder and cone, the operator chosen by the distance of the kinds in
    the list (1: +, 2: *, 3: -), so that under each operator every kind is once the left
    and once the right operand; placed so that no two surfaces coincide. A green lamp
    close to the solids with a canopy just above it (a solid beyond the lamp, which no
    feeler may reach); FLENGTH 5."""
    kinds = {
        "S": lambda x, y, z, m, n: Sphere((x, y, 60.0 + z), 45.0, m, n),
        "B": lambda x, y, z, m, n: Box(
            (x - 40, y - 40, 20.0 + z), (80.0, 0.0, 0.0), (0.0, 80.0, 0.0), (0.0, 0.0, 80.0), m, n
        ),
        "Y": lambda x, y, z, m, n: Cylinder((x, y - 47, 60.0 + z), (0.0, 1.0, 0.0), 35.0, 100.0, m, n),
        "K": lambda x, y, z, m, n: Cone((x, y, 130.0 + z), (0.0, 0.0, 1.0), 45.0, 110.0, m, n),
    }
    prims = [Ground("M", "G")]
    lines = []
    col = 0
    for a in "SBYK":
        for b in "SBYK":
            if a == b:
                continue
            op = "+*-"[("SBYK".index(b) - "SBYK".index(a)) % 4 - 1]
            x, y = -330.0 + 220.0 * (col % 4), -220.0 + 220.0 * (col // 4)
            na, nb = f"{a}{b}a{col}", f"{a}{b}b{col}"
            # a subtrahend is raised, so that what it carves is a lit floor facing up (its
            # exit surface, seen only in a difference), not a wall in its own shadow
            dz = 40.0 if op == "-" else 0.0
            prims += [kinds[a](x, y, 0.0, "R", na), kinds[b](x + 25.0, y + 10.0, dz, "T", nb)]
            lines.append(CsgLine(na, "P", nb, "P", op, f"O{col}"))
            col += 1
    prims.append(Box((100.0, -10.0, 270.0), (60.0, 0.0, 0.0), (0.0, 60.0, 0.0), (0.0, 0.0, 6.0), "T", "canopy"))
    lamps = (Lamp((-400.0, -700.0, 900.0), 20.0, (0.9, 0.9, 0.8)), Lamp((130.0, 20.0, 240.0), 8.0, (0.3, 0.9, 0.4)))
    return scene(prims, lines, (PLAIN, RED, TEAL), lamps, eye=(0.0, -1250.0, 900.0), rotate=0.0, tilt=33.0, flength=5.0)


def main(argv=None) -> int:
    args = sys.argv[1:] if argv is None else argv
    out = Path(args[0]) if args else Path(__file__).resolve().parent.parent / "csgcheck" / "scenes" / "own"
    out.mkdir(parents=True, exist_ok=True)
    made = {
        "g1_scaled_1e4": (transform.similarity(G1, 1e4), "thesis scene 1 scaled by 1e4 about the origin"),
        "g1_scaled_1e-4": (transform.similarity(G1, 1e-4), "thesis scene 1 scaled by 1e-4 about the origin"),
        "g1_scaled_1e-5": (
            transform.similarity(G1, 1e-5),
            "thesis scene 1 scaled by 1e-5 about the origin (POV-Ray's absolute shadow tolerance of 1e-3 is a "
            "sixth of its size)",
        ),
        "g1_shifted_1e7": (transform.similarity(G1, 1.0, (1e7, 1e7, 0.0)), "thesis scene 1 moved by (1e7, 1e7, 0)"),
        "holes_box": (holes_box(), holes_box.__doc__),
        "flake_flat": (flake_flat(), flake_flat.__doc__),
        "flake_chain": (flake_chain(), flake_chain.__doc__),
        "tangent": (tangent(), tangent.__doc__),
        "mirror_corridor": (mirror_corridor(), mirror_corridor.__doc__),
        "operators": (operators(), operators.__doc__),
    }
    for name, (s, why) in made.items():
        text = " ".join(why.split())
        scenes.write(s, out / f"{name}.rt", header=f"{name}.rt: {text}\nmade by tools/make_own_scenes.py")
        print(f"{out / name}.rt: {len(s.primitives)} primitives")
    return 0


if __name__ == "__main__":
    sys.exit(main())
