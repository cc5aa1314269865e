"""The immutable, typed scene model of a thesis ``.RT`` file.

Every field holds the value as written in the file (so that
``read(write(scene)) == scene`` holds exactly); derived quantities such as a
normalised axis are properties. Block and key names follow the thesis
(``docs/thesis.md`` §5); the project's readings are documented on each class.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Literal

Vec3 = tuple[float, float, float]
RGB = tuple[float, float, float]


def _norm(v: Vec3) -> float:
    return math.sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2])


def normalized(v: Vec3) -> Vec3:
    """Return ``v / |v|``; ``v`` must be non-zero."""
    n = _norm(v)
    return (v[0] / n, v[1] / n, v[2] / n)


@dataclass(frozen=True)
class Resolution:
    """``RESOLUTION`` block: output file, pixel grid, pixel pitch and render window.

    ``xrange`` and ``yrange`` are fractions of the image to trace; ``yrange`` is
    measured from the top row (project reading: the thesis draws rows top-down).
    """

    xres: int
    yres: int
    outfile: str | None = None
    xpitch: float = 1.0
    ypitch: float = 1.0
    xrange: tuple[float, float] = (0.0, 1.0)
    yrange: tuple[float, float] = (0.0, 1.0)


@dataclass(frozen=True)
class Environment:
    """``ENVIRONMENT`` block: ray-tree weights (RGB) and depth (thesis §1).

    ``rdepth == 1`` means primary rays only, no reflection.
    """

    loclwgt: RGB
    reflwgt: RGB
    minwgt: RGB
    maxwgt: RGB
    rdepth: int


@dataclass(frozen=True)
class Observer:
    """``OBSERVER`` block: focal length, eye position, heading and tilt in degrees."""

    flength: float
    obspos: Vec3
    rotate: float
    tilt: float


@dataclass(frozen=True)
class AmbientLight:
    """``AMBIENTLIGHT`` block."""

    intens: RGB


@dataclass(frozen=True)
class Checker:
    """``CHECK`` block after a ``CHECKER`` material.

    Project reading: a 3-D solid checker of cubes of side ``1/tile``; ``tile1``
    on cubes whose index sum is even, ``tile2`` on odd ones; the tile colour
    multiplies ``AMBRFL`` and ``DIFRFL``.
    """

    tile1: RGB
    tile2: RGB
    tile: float


@dataclass(frozen=True)
class Material:
    """``MATERIAL`` block; ``type`` is the material's name (the thesis's ``TYPE``)."""

    type: str
    texture: Literal["DUZ", "CHECKER"]
    ambrfl: RGB
    difrfl: RGB
    spcrfl: RGB
    gloss: float
    check: Checker | None = None


@dataclass(frozen=True)
class Lamp:
    """``LAMP`` block: a spherical light, visible to primary rays (thesis §3)."""

    loc: Vec3
    radius: float
    intens: RGB


@dataclass(frozen=True)
class Ground:
    """``GROUND`` block: the half-space ``z <= 0`` (thesis §2, shape 0)."""

    matl: str
    name: str
    id: int | None = None
    kind = "GROUND"


@dataclass(frozen=True)
class Sphere:
    """``SPHERE`` block."""

    loc: Vec3
    radius: float
    matl: str
    name: str
    id: int | None = None
    kind = "SPHERE"


@dataclass(frozen=True)
class Box:
    """``BOX`` block: the parallelepiped ``{LOC + a V1 + b V2 + c V3 : a, b, c in [0, 1]}``.

    Project reading: the edges need not be orthogonal.
    """

    loc: Vec3
    v1: Vec3
    v2: Vec3
    v3: Vec3
    matl: str
    name: str
    id: int | None = None
    kind = "BOX"


@dataclass(frozen=True)
class Cone:
    """``CONE`` block: a closed cone with its apex at ``LOC``.

    Project reading (thesis.md §5): it points along ``DIRECT`` (normalised), its
    base disc of ``RADIUS`` lies at ``LOC - HEIGHT * axis``.
    """

    loc: Vec3
    direct: Vec3
    radius: float
    height: float
    matl: str
    name: str
    id: int | None = None
    kind = "CONE"

    @property
    def axis(self) -> Vec3:
        """Unit vector from the base centre to the apex."""
        return normalized(self.direct)

    @property
    def base_centre(self) -> Vec3:
        """Centre of the base disc, ``LOC - HEIGHT * axis``."""
        a = self.axis
        return tuple(self.loc[i] - self.height * a[i] for i in range(3))  # type: ignore[return-value]


@dataclass(frozen=True)
class Cylinder:
    """``CYLINDER`` block: a closed cylinder, base disc at ``LOC``, top at ``LOC + HEIGHT * axis``."""

    loc: Vec3
    direct: Vec3
    radius: float
    height: float
    matl: str
    name: str
    id: int | None = None
    kind = "CYLINDER"

    @property
    def axis(self) -> Vec3:
        """Unit vector from the base centre to the top centre."""
        return normalized(self.direct)


@dataclass(frozen=True)
class Plane:
    """``PLANE`` block (extension, thesis ch. 2): the half-space ``A x + B y + C z + D <= 0``.

    ``coef`` is ``(A, B, C, D)`` as written; :attr:`normal` and :attr:`offset`
    are the normalised outward normal and ``D / |(A, B, C)|``.
    """

    coef: tuple[float, float, float, float]
    matl: str
    name: str
    id: int | None = None
    kind = "PLANE"

    @property
    def normal(self) -> Vec3:
        """Unit outward normal."""
        return normalized(self.coef[:3])  # type: ignore[arg-type]

    @property
    def offset(self) -> float:
        """``D`` divided by ``|(A, B, C)|``: the inside is ``normal . p + offset <= 0``."""
        return self.coef[3] / _norm(self.coef[:3])  # type: ignore[arg-type]


@dataclass(frozen=True)
class Polygon:
    """``POLYGON`` block (extension, thesis ch. 2): a planar polygon surface.

    A surface, not a solid: it may not appear in a CSG line. Inside is decided
    by the thesis's even-odd crossing test.
    """

    vertices: tuple[Vec3, ...]
    matl: str
    name: str
    id: int | None = None
    kind = "POLYGON"


Primitive = Ground | Sphere | Box | Cone | Cylinder | Plane | Polygon
SOLID_KINDS = ("GROUND", "SPHERE", "BOX", "CONE", "CYLINDER", "PLANE")

Operator = Literal["+", "*", "-"]


@dataclass(frozen=True)
class CsgLine:
    """One ``CSG`` line ``NAME1 CLASS1 NAME2 CLASS2 OP NAME3`` (thesis §4)."""

    left: str
    left_class: Literal["P", "C"]
    right: str
    right_class: Literal["P", "C"]
    op: Operator
    result: str


@dataclass(frozen=True)
class Scene:
    """A whole scene. The picture is the union of every CSG root and every
    primitive that no CSG line uses (project reading, thesis.md §4).

    ``name`` and ``path`` say where it came from and take no part in equality.
    """

    resolution: Resolution
    environment: Environment
    observer: Observer
    ambient: AmbientLight
    materials: tuple[Material, ...] = ()
    lamps: tuple[Lamp, ...] = ()
    primitives: tuple[Primitive, ...] = ()
    csg: tuple[CsgLine, ...] = ()
    name: str = field(default="scene", compare=False)
    path: str | None = field(default=None, compare=False)

    def material(self, name: str) -> Material:
        """The material whose ``TYPE`` is ``name``."""
        for m in self.materials:
            if m.type == name:
                return m
        raise KeyError(name)

    def primitive_index(self, name: str) -> int:
        """Index in :attr:`primitives` of the primitive called ``name``."""
        for i, p in enumerate(self.primitives):
            if p.name == name:
                return i
        raise KeyError(name)
