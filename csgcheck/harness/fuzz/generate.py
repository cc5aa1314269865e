"""Random valid ``.RT`` scenes over the whole format, for differential fuzzing (issue 12), in
the manner of Csmith (Yang et al., PLDI 2011) and GraphicsFuzz (Donaldson et al., OOPSLA 2017):
programs drawn at random but always valid, so that every disagreement between implementations
is a finding, not an input error.

A scene is a function of ``(seed, index)`` alone (``numpy.random.default_rng([seed, index])``),
so the same seed gives the same scenes whatever the number of workers or the order they run in.
It has:

- 1 to :attr:`GeneratorOptions.max_primitives` primitives of every kind (sphere, box, cone,
  cylinder, ground, PLANE, POLYGON) in any orientation, boxes sheared at times;
- CSG trees of ``+ * -`` up to depth 8 over the solids, some solids left standalone;
- DUZ and CHECKER materials, 1 to 3 lamps, RDEPTH 1 to 4, at times an XRANGE/YRANGE window;
- a camera that frames the finite primitives' bounds;
- with :attr:`GeneratorOptions.special` probability each, a deliberately coincident (a box on
  another's face, a subtrahend flush with its minuend), tangent, grazing (the camera's central
  ray along a face) or nested (concentric) configuration;
- a scale of ``10^u``, u uniform over ``[-6, 6]`` (twelve orders of magnitude).

Every scene is checked by the strict reader (``scenes.read_text(scenes.write_text(s))``): a
scene the reader refuses is a bug of this generator.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np

from csgcheck import scenes
from csgcheck.scenes import Scene, transform
from csgcheck.scenes.model import (
    AmbientLight,
    Box,
    Checker,
    Cone,
    CsgLine,
    Cylinder,
    Environment,
    Ground,
    Lamp,
    Material,
    Observer,
    Plane,
    Polygon,
    Resolution,
    Sphere,
)

KINDS = ("SPHERE", "BOX", "CONE", "CYLINDER", "PLANE", "POLYGON")
#: Relative frequency of each kind (the ground is decided apart).
KIND_WEIGHTS = (0.3, 0.25, 0.15, 0.15, 0.05, 0.1)
OPERATORS = ("+", "*", "-")
#: Deepest CSG tree.
MAX_DEPTH = 8
#: Special configurations, each planted with probability ``special``.
SPECIALS = ("coincident", "tangent", "grazing", "nested")
#: Extent of the world before scaling (primitives lie in this cube, z from 0 up).
WORLD = 100.0


@dataclass(frozen=True)
class GeneratorOptions:
    """What the generator may draw.

    Attributes
    ----------
    size : (width, height)
        XRES x YRES of every scene.
    max_primitives : int
        Most primitives in a scene.
    special : float
        Probability of each special configuration (coincident, tangent, grazing, nested).
    scale_decades : float
        Scales are ``10^u`` with u uniform in ``[-scale_decades, scale_decades]``.
    """

    size: tuple[int, int] = (96, 60)
    max_primitives: int = 8
    special: float = 0.25
    scale_decades: float = 6.0


def _unit(rng: np.random.Generator) -> np.ndarray:
    v = rng.normal(size=3)
    return v / np.linalg.norm(v)


def _rotation(rng: np.random.Generator) -> np.ndarray:
    q, r = np.linalg.qr(rng.normal(size=(3, 3)))
    return q * np.sign(np.diag(r))


def _vec(v) -> tuple[float, float, float]:
    return (float(v[0]), float(v[1]), float(v[2]))


def _round(x: float, digits: int = 4) -> float:
    """``x`` to ``digits`` significant digits (short numbers, as a person writes them)."""
    if x == 0 or not math.isfinite(x):
        return float(x)
    return float(f"{x:.{digits}g}")


def _rv(v, digits: int = 4) -> tuple[float, float, float]:
    return tuple(_round(float(c), digits) for c in v)  # type: ignore[return-value]


class _Draw:
    """One scene's random draws (all from one generator, in a fixed order)."""

    def __init__(self, rng: np.random.Generator, options: GeneratorOptions):
        self.rng, self.options = rng, options
        self.count = 0

    def name(self) -> str:
        self.count += 1
        return f"P{self.count}"

    def centre(self) -> np.ndarray:
        return np.array([*self.rng.uniform(-0.3 * WORLD, 0.3 * WORLD, 2), self.rng.uniform(0, 0.4 * WORLD)])

    def size(self) -> float:
        return float(self.rng.uniform(0.2, 0.6) * WORLD)

    def primitive(self, kind: str, matl: str):
        rng, c, s = self.rng, self.centre(), self.size()
        if kind == "SPHERE":
            return Sphere(_rv(c), _round(s / 2), matl, self.name())
        if kind == "BOX":
            rot = _rotation(rng) if rng.random() < 0.7 else np.eye(3)
            lengths = rng.uniform(0.3, 1.0, 3) * s
            edges = rot * lengths
            if rng.random() < 0.2:  # sheared: the edges need not be orthogonal
                edges[:, 2] += rng.uniform(-0.3, 0.3) * edges[:, 0]
            loc = c - edges.sum(axis=1) / 2
            return Box(_rv(loc), _rv(edges[:, 0]), _rv(edges[:, 1]), _rv(edges[:, 2]), matl, self.name())
        if kind in ("CONE", "CYLINDER"):
            axis = _unit(rng) if rng.random() < 0.7 else np.array([0.0, 0.0, 1.0])
            height, radius = s * rng.uniform(0.5, 1.2), s * rng.uniform(0.15, 0.5)
            cls = Cone if kind == "CONE" else Cylinder
            base = c - axis * height / 2
            loc = c + axis * height / 2 if kind == "CONE" else base  # a cone's LOC is its apex
            return cls(_rv(loc), _rv(axis, 5), _round(radius), _round(height), matl, self.name())
        if kind == "PLANE":
            n = _unit(rng)
            n[2] = -abs(n[2]) - 0.3  # mostly a floor-like half-space: inside below
            n /= np.linalg.norm(n)
            d = -float(n @ (c - np.array([0, 0, WORLD / 2])))
            return Plane((*_rv(n, 5), _round(d)), matl, self.name())
        # POLYGON: 3 to 6 vertices, convex or a star, on an integer lattice of a plane
        # (c + a u + b v with integer c, u, v, a, b): exactly planar in any tilt, so rounding
        # cannot break the reader's planarity check
        while True:
            u, v = rng.integers(-3, 4, 3), rng.integers(-3, 4, 3)
            if np.linalg.norm(np.cross(u, v)) >= 2:
                break
        step = max(1, round(s / 2 / (8 * max(np.linalg.norm(u), np.linalg.norm(v)))))
        k = int(rng.integers(3, 7))
        angles = np.sort(rng.uniform(0, 2 * np.pi, k))
        radii = 8 * (rng.uniform(0.5, 1.0, k) if rng.random() < 0.5 else np.ones(k))
        ab = list(dict.fromkeys((round(r * math.cos(t)), round(r * math.sin(t))) for t, r in zip(angles, radii)))
        if len(ab) < 3 or _lattice_area2(ab) == 0:
            # rounding merged the vertices, or left them on one line ((4, 0), (7, 0), (-5, 0),
            # (-8, 0): found by fuzzing, a POLYGON the reader rightly refuses): a triangle
            ab = [(0, 0), (8, 0), (0, 8)]
        origin = np.round(c)
        pts = [origin + step * (a * u + b * v) for a, b in ab]
        return Polygon(tuple(_vec(p) for p in pts), matl, self.name())


def _lattice_area2(ab: list[tuple[int, int]]) -> int:
    """Twice the signed area of the lattice polygon ``ab`` (the shoelace formula, exact in
    integers): zero when its vertices enclose no area. The plane's ``u x v`` is not zero, so
    the polygon in space encloses ``|u x v|`` times this."""
    return sum(a0 * b1 - a1 * b0 for (a0, b0), (a1, b1) in zip(ab, ab[1:] + ab[:1]))


def _materials(rng: np.random.Generator) -> tuple[Material, ...]:
    out = []
    for k in range(int(rng.integers(1, 4))):
        amb, dif, spc = (
            tuple(_round(x, 3) for x in rng.uniform(lo, hi, 3)) for lo, hi in ((0, 0.3), (0.2, 1), (0, 0.5))
        )
        gloss = _round(float(rng.uniform(1, 40)), 3)
        if rng.random() < 0.3:
            check = Checker(
                tuple(_round(x, 3) for x in rng.uniform(0.2, 1, 3)),
                tuple(_round(x, 3) for x in rng.uniform(0.2, 1, 3)),
                _round(float(rng.uniform(2, 20) / WORLD), 3),
            )
            out.append(Material(f"M{k + 1}", "CHECKER", amb, dif, spc, gloss, check))
        else:
            out.append(Material(f"M{k + 1}", "DUZ", amb, dif, spc, gloss))
    return tuple(out)


def _trees(rng: np.random.Generator, solids: list[str]) -> list[CsgLine]:
    """Random CSG lines combining some of ``solids`` into trees of depth at most MAX_DEPTH."""
    roots = [(name, "P", 0) for name in solids]
    lines: list[CsgLine] = []
    rng.shuffle(roots)
    keep = int(rng.integers(1, max(2, len(roots) // 2 + 1)))  # how many roots are left
    while len(roots) > keep:
        i, j = (int(x) for x in rng.choice(len(roots), 2, replace=False))
        (a, ca, da), (b, cb, db) = roots[i], roots[j]
        if max(da, db) + 1 > MAX_DEPTH:
            break
        name = f"C{len(lines) + 1}"
        lines.append(CsgLine(a, ca, b, cb, str(rng.choice(OPERATORS)), name))
        roots = [r for k, r in enumerate(roots) if k not in (i, j)] + [(name, "C", max(da, db) + 1)]
    return lines


def _special(draw: _Draw, prims: list, which: str, matl: str) -> list:
    """Add primitives that make the configuration ``which`` with an existing one."""
    rng = draw.rng
    spheres = [p for p in prims if isinstance(p, Sphere)]
    boxes = [p for p in prims if isinstance(p, Box)]
    if which == "coincident" and boxes:
        b = boxes[int(rng.integers(len(boxes)))]
        if rng.random() < 0.5:  # a box on the other's face a2 = 1
            loc = tuple(b.loc[k] + b.v2[k] for k in range(3))
            return [Box(_rv(loc), b.v1, b.v2, b.v3, matl, draw.name())]
        half = tuple(0.5 * x for x in b.v1)  # a subtrahend flush with the minuend's face a1 = 0
        return [Box(b.loc, half, tuple(0.5 * x for x in b.v2), b.v3, matl, draw.name())]
    if which == "tangent" and spheres:
        s = spheres[int(rng.integers(len(spheres)))]
        r = _round(s.radius * float(rng.uniform(0.4, 1.0)))
        d = _unit(rng) * (s.radius + r)
        return [Sphere(_rv(np.array(s.loc) + d), r, matl, draw.name())]
    if which == "nested" and spheres:
        s = spheres[int(rng.integers(len(spheres)))]
        return [Sphere(s.loc, _round(s.radius * float(rng.uniform(0.3, 0.9))), matl, draw.name())]
    return []


def _camera(rng: np.random.Generator, prims: list, grazing: bool) -> Observer:
    """An eye that frames the finite primitives' bounding sphere, looking down at it."""
    from csgcheck.scenes.geometry import primitive_bounds

    boxes = [primitive_bounds(p) for p in prims]
    finite = [b for b in boxes if np.all(np.isfinite(b))] or [np.array([-WORLD / 2] * 3 + [WORLD / 2] * 3)]
    lo = np.min([b[:3] for b in finite], axis=0)
    hi = np.max([b[3:] for b in finite], axis=0)
    centre, radius = (lo + hi) / 2, max(float(np.linalg.norm(hi - lo)) / 2, 1e-3 * WORLD)
    flength = _round(float(rng.uniform(2.0, 5.0)), 3)
    rotate = _round(float(rng.uniform(-180, 180)), 4)
    tilt = 0.0 if grazing else _round(float(rng.uniform(5, 50)), 4)
    rot, tl = math.radians(rotate), math.radians(tilt)
    forward = np.array([math.sin(rot) * math.cos(tl), math.cos(rot) * math.cos(tl), -math.sin(tl)])
    half_fov = math.atan(1.0 / flength)
    distance = radius / math.sin(half_fov) * float(rng.uniform(0.7, 1.1))
    eye = centre - forward * distance
    if eye[2] < 1e-2 * WORLD:  # stay above the ground
        eye[2] = 1e-2 * WORLD
    return Observer(flength, _rv(eye, 6), rotate, tilt)


def _lamps(rng: np.random.Generator, centre: np.ndarray) -> tuple[Lamp, ...]:
    out = []
    for _ in range(int(rng.integers(1, 4))):
        d = _unit(rng)
        d[2] = abs(d[2]) + 0.3
        loc = centre + d / np.linalg.norm(d) * WORLD * float(rng.uniform(2, 8))
        intens = tuple(_round(x, 3) for x in (rng.uniform(0.5, 1, 3) if rng.random() < 0.3 else [1.0] * 3))
        out.append(Lamp(_rv(loc), _round(float(rng.uniform(0.5, 5))), intens))
    return tuple(out)


def _resolution(rng: np.random.Generator, size: tuple[int, int]) -> Resolution:
    xr, yr = (0.0, 1.0), (0.0, 1.0)
    if rng.random() < 0.15:  # a render window
        a, b = sorted(rng.uniform(0, 1, 2))
        c, d = sorted(rng.uniform(0, 1, 2))
        if b - a > 0.2 and d - c > 0.2:
            xr, yr = (_round(a, 2), _round(b, 2)), (_round(c, 2), _round(d, 2))
    return Resolution(size[0], size[1], None, 1.0, 1.0, xr, yr)


def generate(seed: int, index: int, options: GeneratorOptions | None = None) -> Scene:
    """Scene ``index`` of the run with ``seed`` (a function of the two alone)."""
    options = options or GeneratorOptions()
    rng = np.random.default_rng([seed, index])
    draw = _Draw(rng, options)
    materials = _materials(rng)
    names = [m.type for m in materials]

    def matl() -> str:
        return names[int(rng.integers(len(names)))]

    n = int(rng.integers(1, options.max_primitives + 1))
    kinds = rng.choice(KINDS, n, p=np.array(KIND_WEIGHTS) / sum(KIND_WEIGHTS))
    prims: list = [draw.primitive(str(k), matl()) for k in kinds]
    specials = [s for s in SPECIALS if rng.random() < options.special]
    for which in specials:
        prims += _special(draw, prims, which, matl())
    prims = prims[: options.max_primitives + 2]
    if rng.random() < 0.5:
        prims.append(Ground(matl(), draw.name()))
    solids = [p.name for p in prims if not isinstance(p, Polygon)]
    lines = _trees(rng, solids) if len(solids) > 1 and rng.random() < 0.85 else []
    observer = _camera(rng, prims, "grazing" in specials)
    rdepth = int(rng.choice([1, 1, 2, 3, 4]))
    reflwgt = tuple(_round(x, 3) for x in rng.uniform(0.1, 0.5, 3)) if rdepth > 1 else (0.0, 0.0, 0.0)
    env = Environment((0.8, 0.8, 0.8), reflwgt, (0.03, 0.03, 0.03), (1.0, 1.0, 1.0), rdepth)
    centre = np.array([0.0, 0.0, WORLD / 4])
    scene = Scene(
        _resolution(rng, options.size),
        env,
        observer,
        AmbientLight(tuple(_round(x, 3) for x in rng.uniform(0.2, 0.7, 3))),
        materials,
        _lamps(rng, centre),
        tuple(prims),
        tuple(lines),
        name=f"fuzz-{seed}-{index}",
    )
    scale = 10.0 ** float(rng.uniform(-options.scale_decades, options.scale_decades))
    scene = transform.similarity(scene, _round(scale, 3))
    return checked(scene)


def checked(scene: Scene) -> Scene:
    """``scene`` as the strict reader reads its ``.RT`` text back (what every renderer gets);
    a ``scenes.SceneError`` here is a bug of the generator."""
    back = scenes.read_text(scenes.write_text(scene), scene.name)
    return dataclasses.replace(back, name=scene.name)
