"""``.RT`` scene to an OpenSCAD 2021.01 program of its solids *as meant*, in OpenSCAD's own
primitives: the inverse of ``csgcheck.scenes.openscad_csg`` (``csgcheck import``), for the round trip
of issue 26 (scene, this program, OpenSCAD's CSG export, the import: the same solids).

Not for pictures (``csgcheck.translators.scad`` is: it writes spheres as polyhedra and a colour per
primitive for the preview). Here each primitive is the one OpenSCAD node the import reads
back as it:

- SPHERE: ``multmatrix(translation) sphere(r = RADIUS)``;
- CYLINDER: ``multmatrix([u, v, axis, LOC]) cylinder(h = HEIGHT, r1 = RADIUS, r2 = RADIUS)``;
- CONE: the same from its base centre ``LOC - HEIGHT * axis``, ``r2 = 0`` at the apex;
- BOX: ``multmatrix([V1, V2, V3, LOC]) cube([1, 1, 1])`` (any affine frame);
- GROUND, PLANE: a half-space has no OpenSCAD primitive; it is a finite slab, a ``cube``
  that comes back as a BOX: its inner face on the plane, reaching :data:`SLAB_MARGIN` of the
  scene's size beyond the bounds of the scene's bounded solids on every side and below
  (:func:`slab`). Within those bounds the slab and the half-space hold the same points, so
  every CSG result does; beyond them the half-space's infinity does not survive;
- POLYGON: a surface, no solid: left out (OpenSCAD's ``polygon()`` is 2D, and the import
  refuses the ``linear_extrude`` a prism of it would need); so are the lamps and the camera,
  which OpenSCAD's CSG tree does not hold (:attr:`NativeProgram.notes` says so);
- the CSG tree: ``+ * -`` as ``union() / intersection() / difference()`` of its two operands,
  the scene's solids (``csgcheck.scenes.csg.forest``) side by side at the top, which the import folds
  left by ``+`` in the order written;
- MATERIAL: ``color([r, g, b])`` = DIFRFL / :data:`IMPORT_DIFFUSE`, which the import reads
  back as DIFRFL (``csgcheck.scenes.openscad_csg._material``: DIFRFL = 0.7 colour). What does not
  survive: a DIFRFL channel above 0.7 (the colour is clipped to 1, OpenSCAD's range), AMBRFL,
  SPCRFL, GLOSS, the CHECKER texture (the import writes its own: 0.2 colour, 0.2 grey, 20,
  DUZ), names of materials and primitives, and two materials of one colour become one.

OpenSCAD writes every number of its CSG export to 6 significant digits (src/value.cc:52-65,
docs/openscad-csg-export.md), each within 5e-6 of itself: a coordinate of 10000450 comes
back as 10000500. So every solid is written about an :attr:`NativeProgram.origin` in one
``multmatrix`` over them all: the bounds' centre rounded to 6 significant digits, which
OpenSCAD writes exactly; each primitive's own numbers are then no larger than the scene (a
slab's twice as large), and come back within a few 1e-6 of the scene's size.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field

import numpy as np

from csgcheck.scenes import Scene, csg
from csgcheck.scenes.geometry import axial_frame, frame, primitive_bounds
from csgcheck.scenes.model import Box, Cone, Cylinder, Ground, Material, Plane, Polygon, Sphere
from csgcheck.translators.escape import array, comment_text, number
from csgcheck.translators.scad import operator_lines

#: How the import reads a colour c: DIFRFL = 0.7 c (``csgcheck.scenes.openscad_csg._material``); the
#: colour written is DIFRFL over it.
IMPORT_DIFFUSE = 0.7
#: How far a half-space's slab reaches beyond the bounds of the scene's bounded solids, on
#: every side and below its plane, in the bounds' diagonals.
SLAB_MARGIN = 0.5
#: Significant digits of OpenSCAD's CSG export (src/value.cc:52-65 ``ToPrecision(6)``).
EXPORT_DIGITS = 6


@dataclass(frozen=True)
class Slab:
    """A half-space made finite: the parallelepiped ``loc + a v1 + b v2 + c v3`` for a, b, c
    in [0, 1], whose face ``c = 1`` lies on the plane (``v3`` along its outward normal)."""

    loc: tuple[float, float, float]
    v1: tuple[float, float, float]
    v2: tuple[float, float, float]
    v3: tuple[float, float, float]


@dataclass(frozen=True)
class NativeProgram:
    """The program, what it writes about, and what it does not hold."""

    text: str
    #: the translation of the ``multmatrix`` over every solid (see the module docstring)
    origin: tuple[float, float, float]
    #: the bounds of the scene's bounded solids (min xyz, max xyz) that every slab covers
    bounds: tuple[float, ...]
    #: the primitives' indices in the order written: the import's primitives, in its order
    order: tuple[int, ...]
    #: per half-space primitive (by index), the slab standing in for it
    slabs: dict[int, Slab] = field(default_factory=dict)
    #: what the program does not hold as the scene does, one line each (also in its header)
    notes: tuple[str, ...] = ()


def bounds(scene: Scene) -> np.ndarray:
    """``(min xyz, max xyz)`` of the scene's bounded solids (not its polygons, which are left
    out); of its eye and lamps when it has none (a scene of half-spaces only)."""
    boxes = [primitive_bounds(p) for p in scene.primitives if not isinstance(p, Polygon)]
    finite = [b for b in boxes if np.all(np.isfinite(b))]
    if not finite:
        pts = np.array([scene.observer.obspos, *(lamp.loc for lamp in scene.lamps)], float)
        finite = [np.concatenate([pts.min(0) - 1.0, pts.max(0) + 1.0])]
    b = np.array(finite)
    return np.concatenate([b[:, :3].min(0), b[:, 3:].max(0)])


def half_space(p: Ground | Plane) -> tuple[np.ndarray, float]:
    """The unit outward normal n and offset d of a half-space ``n . x + d <= 0``."""
    if isinstance(p, Ground):
        return np.array([0.0, 0.0, 1.0]), 0.0
    return np.array(p.normal), p.offset


def slab(p: Ground | Plane, box: np.ndarray) -> Slab:
    """The finite slab of half-space ``p`` over ``box`` (min xyz, max xyz): in the plane's
    frame (u, v, n; ``csgcheck.scenes.geometry.frame``), from ``SLAB_MARGIN`` diagonals beyond the
    box's corners to the plane, so that the slab and the half-space hold the same points of
    the box."""
    n, d = half_space(p)
    u, v = frame(n)
    lo, hi = box[:3], box[3:]
    corners = np.array([[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for z in (lo[2], hi[2])])
    margin = SLAB_MARGIN * max(float(np.linalg.norm(hi - lo)), 1e-300)
    a, b, c = corners @ u, corners @ v, corners @ n + d
    a0, a1 = a.min() - margin, a.max() + margin
    b0, b1 = b.min() - margin, b.max() + margin
    c0 = min(float(c.min()), 0.0) - margin
    loc = a0 * u + b0 * v + (c0 - d) * n  # the point of plane coordinates (a0, b0, c0)
    return Slab(_v(loc), _v((a1 - a0) * u), _v((b1 - b0) * v), _v(-c0 * n))


def colour(m: Material) -> tuple[float, float, float]:
    """The ``color()`` of material ``m``: DIFRFL / IMPORT_DIFFUSE, clipped to [0, 1]."""
    return tuple(min(max(x / IMPORT_DIFFUSE, 0.0), 1.0) for x in m.difrfl)  # type: ignore[return-value]


def rounded(x: float, digits: int = EXPORT_DIGITS) -> float:
    """``x`` to ``digits`` significant digits: a number OpenSCAD's export writes exactly."""
    return float(f"{x:.{digits}g}")


def translate(scene: Scene, fragments: Mapping[int, int] | None = None, header: Sequence[str] = ()) -> NativeProgram:
    """The OpenSCAD program of ``scene``'s solids in native primitives (module docstring).

    Parameters
    ----------
    fragments : mapping of primitive index to ``$fn``, optional
        The fragments of each sphere, cylinder and cone (``csgcheck convert``: its
        tessellation for the picture's size); None leaves OpenSCAD's ``$fa``/``$fs`` default,
        which the import does not read (the round trip writes none).
    header : lines
        Comment lines (without ``//``) written after the first, e.g. the preview command.
    """
    box = bounds(scene)
    origin = np.array([rounded(x) for x in (box[:3] + box[3:]) / 2])
    slabs = {i: slab(p, box) for i, p in enumerate(scene.primitives) if isinstance(p, (Ground, Plane))}
    notes = [
        f"POLYGON {comment_text(p.name)}: a surface, no solid of OpenSCAD's CSG"
        for p in scene.primitives
        if isinstance(p, Polygon)
    ]
    notes += [f"{len(scene.lamps)} lamp(s) and the camera: not in OpenSCAD's CSG tree"]
    notes += [
        f"{p.kind} {comment_text(p.name)}: a slab {_extent(s):.6g} across (the half-space within the solids' bounds)"
        for i, s in slabs.items()
        for p in (scene.primitives[i],)
    ]
    trees = [t for t in csg.forest(scene) if not _polygon(scene, t)]
    order: list[int] = []
    lines = [
        f"// csgcheck: {comment_text(scene.name)}, its solids as meant in OpenSCAD's own primitives",
        *(f"// {comment_text(line)}" for line in header),
        *(f"// note: {line}" for line in notes),
        f"multmatrix({_matrix(np.eye(3), origin)}) {{ // the origin",
    ]
    for tree in trees:
        lines += _tree(scene, tree, origin, slabs, order, fragments or {})
    lines.append("}")
    return NativeProgram(
        "\n".join(lines) + "\n", _v(origin), tuple(float(x) for x in box), tuple(order), slabs, tuple(notes)
    )


def _polygon(scene: Scene, tree: csg.Tree) -> bool:
    return isinstance(tree, csg.Leaf) and isinstance(scene.primitives[tree.index], Polygon)


def _extent(s: Slab) -> float:
    return max(float(np.linalg.norm(s.v1)), float(np.linalg.norm(s.v2)))


def _tree(
    scene: Scene,
    tree: csg.Tree,
    origin: np.ndarray,
    slabs: dict[int, Slab],
    order: list[int],
    fragments: Mapping[int, int],
) -> list[str]:
    """The tree's lines (``csgcheck.translators.scad.operator_lines``); leaves appended to ``order``
    in the order written."""

    def solid(item: csg.Tree) -> str | None:
        if not isinstance(item, csg.Leaf):
            return None
        order.append(item.index)
        return _leaf(scene, item.index, origin, slabs.get(item.index), fragments.get(item.index))

    return operator_lines(tree, solid)


def _leaf(scene: Scene, i: int, origin: np.ndarray, half: Slab | None, fn: int | None = None) -> str:
    """Primitive ``i`` as ``color(c) multmatrix(M) primitive;`` about ``origin`` (``fn``: its
    ``$fn``, for a sphere, cylinder or cone)."""
    p = scene.primitives[i]
    fn_arg = f", $fn = {int(fn)}" if fn else ""
    c = f"color({array(colour(scene.material(p.matl)))}) "
    name = f" // {p.kind} {comment_text(p.name)}"
    if isinstance(p, Sphere):
        return (
            c
            + f"multmatrix({_matrix(np.eye(3), np.array(p.loc) - origin)}) sphere(r = {number(p.radius)}{fn_arg});"
            + name
        )
    if isinstance(p, (Cone, Cylinder)):
        base, u, v, w = axial_frame(p)
        top = p.radius if isinstance(p, Cylinder) else 0.0
        shape = f"cylinder(h = {number(p.height)}, r1 = {number(p.radius)}, r2 = {number(top)}{fn_arg});"
        return c + f"multmatrix({_matrix(np.column_stack([u, v, w]), base - origin)}) {shape}" + name
    b = half if half is not None else p
    assert isinstance(b, (Box, Slab)), p
    lin = np.column_stack([b.v1, b.v2, b.v3])
    return c + f"multmatrix({_matrix(lin, np.array(b.loc) - origin)}) cube([1, 1, 1]);" + name


def _matrix(lin: np.ndarray, t: np.ndarray) -> str:
    rows = [[*lin[k], t[k]] for k in range(3)] + [[0.0, 0.0, 0.0, 1.0]]
    return "[" + ", ".join(array(r) for r in rows) + "]"


def _v(a) -> tuple[float, float, float]:
    out = tuple(float(x) for x in a)
    if not all(math.isfinite(x) for x in out):
        raise ValueError(f"non-finite vector {out!r}")
    return out  # type: ignore[return-value]
