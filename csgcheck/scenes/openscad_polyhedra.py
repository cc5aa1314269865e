"""OpenSCAD 2021.01's spheres and cylinders as the convex polyhedra it meshes them into, and
each polyhedron as the planes of its faces (issue 26, the reading *as OpenSCAD meshes it*).

OpenSCAD never renders a true sphere or cylinder: ``PrimitiveNode::createGeometry`` makes
a mesh whose vertices lie on circles of ``get_fragments_from_r`` vertices each. The meshes
are convex, and a convex polyhedron is the intersection of the half-spaces bounded by its
face planes, so ``.RT`` holds it exactly as ``PLANE``s joined by ``*``. Under any affine
frame (``multmatrix``: a non-uniform scale, a shear, a mirror) the image of a convex
polyhedron is again one, whose faces are the images of the faces, so the frame is applied
to the vertices, as OpenSCAD applies it (src/polyset.cc:157 ``PolySet::transform``), and the
planes are found from the mapped vertices.

Every rule here is OpenSCAD's at tag ``openscad-2021.01``, recorded with its source in
docs/openscad-csg-export.md (sections 1a and 1b).

References
----------
.. [1] OpenSCAD 2021.01, src/calc.cc:39-46 (``Calc::get_fragments_from_r``), src/grid.h:20
   (``GRID_FINE``), src/degree_trig.cc:49-122 (``sin_degrees``, ``cos_degrees``),
   src/primitives.cc:335-342 (``generate_circle``), 411-474 (sphere), 477-536 (cylinder),
   179-188 (``$fs`` and ``$fa`` clamped to ``F_MINIMUM`` = 0.01, line 45).
.. [2] M. E. Newell's method for a polygon's normal: I. Sutherland, R. Sproull,
   R. Schumacker, "A Characterization of Ten Hidden-Surface Algorithms", ACM Computing
   Surveys 6(1), 1974, p. 15 (doi:10.1145/356625.356626).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

#: Below this radius OpenSCAD gives a circle 3 fragments whatever ``$fn`` says
#: (src/grid.h:20, 2^-20; src/calc.cc:43).
GRID_FINE = 0.00000095367431640625
#: ``M_SQRT1_2`` and ``M_SQRT3_4`` of src/degree_trig.h:33 and <cmath>: the values
#: ``sin_degrees`` and ``cos_degrees`` return exactly at 30, 45 and 60 degrees.
SQRT1_2 = 0.70710678118654752440
SQRT3_4 = 0.86602540378443859659
#: ``M_DEG2RAD`` of src/degree_trig.h:36.
DEG2RAD = 0.017453292519943295769


@dataclass(frozen=True)
class Polyhedron:
    """A convex polyhedron as OpenSCAD meshes a primitive: its vertices and its faces.

    Attributes
    ----------
    vertices : numpy.ndarray
        ``(V, 3)`` float64 points.
    faces : tuple of tuple of int
        Each face's vertex indices in order around it (a planar convex polygon; OpenSCAD
        writes a quad between sphere rings as two triangles, primitives.cc:441-466, which
        lie in one plane, so here it is one face).
    """

    vertices: np.ndarray
    faces: tuple[tuple[int, ...], ...]


def fragments(r: float, fn: float, fs: float, fa: float) -> int:
    """The number of vertices OpenSCAD puts on a circle of radius ``r``.

    Parameters
    ----------
    r : float
        The radius (a cylinder's larger one, primitives.cc:483).
    fn, fs, fa : float
        ``$fn``, ``$fs`` and ``$fa`` as the ``.csg`` writes them (``$fs`` and ``$fa``
        already clamped to at least 0.01, primitives.cc:179-188).

    Returns
    -------
    int
        3 below :data:`GRID_FINE` or for an infinite or NaN ``$fn``; ``max(3, trunc($fn))``
        for ``$fn > 0``; else ``ceil(max(min(360 / $fa, 2 pi r / $fs), 5))``.

    Notes
    -----
    src/calc.cc:39-46, line for line. ``$fa`` and ``$fs`` must be above 0 (OpenSCAD never
    writes other values, and C's division by zero has no Python equal).
    """
    if r < GRID_FINE or math.isinf(fn) or math.isnan(fn):
        return 3
    if fn > 0.0:
        return int(fn if fn >= 3 else 3)
    if not (fa > 0 and fs > 0):
        raise ValueError(f"$fa = {fa:g}, $fs = {fs:g}, expected both above 0 (OpenSCAD clamps them to 0.01)")
    return int(math.ceil(max(min(360.0 / fa, r * 2 * math.pi / fs), 5)))


def face_count(kind: str, n: int) -> int:
    """How many faces OpenSCAD's ``kind`` (``"sphere"`` or ``"cylinder"``) of ``n``
    fragments has: a sphere's two caps and ``n`` faces between each two of its
    ``(n + 1) // 2`` rings, a cylinder's ``n`` sides and two caps (a cone's one cap counts
    as two: an upper bound)."""
    return n * ((n + 1) // 2 - 1) + 2 if kind == "sphere" else n + 2


def _reduced(x: float) -> float:
    """``x`` reduced to [0, 360) as src/degree_trig.cc:52-61 does (every angle here is
    already in it but for a sphere's last ring's polar angle, which is below 180)."""
    if 0.0 <= x < 360.0:
        return x
    return x - 360.0 * math.floor(x / 360.0)


def sin_degrees(x: float) -> float:
    """OpenSCAD's sine of ``x`` degrees, exact at multiples of 30 and 45 (src/degree_trig.cc:49-83)."""
    x = _reduced(x)
    oppose = x >= 180.0
    if oppose:
        x -= 180.0
    if x > 90.0:
        x = 180.0 - x
    if x < 45.0:
        s = 0.5 if x == 30.0 else math.sin(x * DEG2RAD)
    elif x == 45.0:
        s = SQRT1_2
    elif x == 60.0:
        s = SQRT3_4
    else:
        s = math.cos((90.0 - x) * DEG2RAD)
    return -s if oppose else s


def cos_degrees(x: float) -> float:
    """OpenSCAD's cosine of ``x`` degrees, exact at multiples of 30 and 45 (src/degree_trig.cc:85-122)."""
    x = _reduced(x)
    oppose = x >= 180.0
    if oppose:
        x -= 180.0
    if x > 90.0:
        x = 180.0 - x
        oppose = not oppose
    if x > 45.0:
        c = 0.5 if x == 60.0 else math.sin((90.0 - x) * DEG2RAD)
    elif x == 45.0:
        c = SQRT1_2
    elif x == 30.0:
        c = SQRT3_4
    else:
        c = math.cos(x * DEG2RAD)
    return -c if oppose else c


def circle(r: float, n: int) -> np.ndarray:
    """The ``(n, 2)`` vertices of OpenSCAD's circle: vertex i at azimuth ``360 i / n``
    degrees, vertex 0 at ``(r, 0)`` (src/primitives.cc:335-342, ``generate_circle``)."""
    phi = [(360.0 * i) / n for i in range(n)]
    return np.array([[r * cos_degrees(p), r * sin_degrees(p)] for p in phi], dtype=float)


def sphere(r: float, n: int) -> Polyhedron:
    """OpenSCAD's sphere of radius ``r`` meshed with ``n`` fragments.

    Notes
    -----
    src/primitives.cc:411-474: ``rings = (n + 1) / 2`` (integer division, line 421); ring i
    at the polar angle ``180 (i + 0.5) / rings`` degrees from +z (line 430), a circle of
    radius ``r sin`` of it at height ``r cos`` of it (lines 431-434), its n vertices at the
    azimuths of :func:`circle`. No vertex at the poles: the faces are the top ring's
    polygon (line 437), the band between each two rings split at the shared azimuths (the
    triangle pairs of lines 441-466, each pair one planar isosceles trapezoid) and the
    bottom ring's polygon (line 468).
    """
    rings = (n + 1) // 2
    verts = []
    for i in range(rings):
        phi = (180.0 * (i + 0.5)) / rings
        ring = circle(r * sin_degrees(phi), n)
        verts.append(np.column_stack([ring, np.full(n, r * cos_degrees(phi))]))
    faces = [tuple(range(n))]
    for i in range(rings - 1):
        a, b = i * n, (i + 1) * n
        faces += [(a + j, a + (j + 1) % n, b + (j + 1) % n, b + j) for j in range(n)]
    faces.append(tuple((rings - 1) * n + j for j in range(n)))
    return Polyhedron(np.concatenate(verts), tuple(faces))


def cylinder(h: float, r1: float, r2: float, center: bool, n: int) -> Polyhedron:
    """OpenSCAD's cylinder (a cone or a frustum when ``r1 != r2``) meshed with ``n`` fragments.

    Notes
    -----
    src/primitives.cc:477-536: the base circle of radius ``r1`` at ``z1`` and the top
    circle of radius ``r2`` at ``z2`` (0 and h, or -h/2 and h/2 when centred, lines
    485-492), both from :func:`circle` (lines 494-498); a side face between the same
    azimuths of the two (a rectangle, or the triangle pair of lines 508-521, which lie in
    one plane: an isosceles trapezoid), and a cap for each radius above 0 (lines 524-534).
    A radius of 0 is one apex vertex: the cone is a pyramid. ``n`` comes from the larger
    radius (line 483).
    """
    z1, z2 = (-h / 2, h / 2) if center else (0.0, h)
    base, top = _ring(r1, z1, n), _ring(r2, z2, n)
    b = len(base)  # the top's first vertex

    def side(start: int, count: int, j: int) -> int:
        return start + j % count  # an apex (count 1) is every azimuth's vertex

    faces = []
    for j in range(n):
        quad = (side(0, b, j), side(0, b, j + 1), side(b, len(top), j + 1), side(b, len(top), j))
        faces.append(tuple(dict.fromkeys(quad)))  # with an apex: a triangle
    faces += [tuple(s + j for j in range(n)) for s, ring in ((0, base), (b, top)) if len(ring) == n]
    return Polyhedron(np.concatenate([base, top]), tuple(faces))


def _ring(r: float, z: float, n: int) -> np.ndarray:
    """A cylinder's circle of radius ``r`` at height ``z`` as ``(n, 3)`` points, or its apex
    ``(1, 3)`` when ``r`` is 0."""
    pts = circle(r, n) if r > 0 else np.zeros((1, 2))
    return np.column_stack([pts, np.full(len(pts), z)])


def transformed(poly: Polyhedron, world_from_local: np.ndarray) -> Polyhedron:
    """``poly`` under the affine 4x4 ``world_from_local`` (its bottom row ``[0, 0, 0, 1]``),
    applied to the vertices as src/polyset.cc:157 ``PolySet::transform`` does."""
    m = np.asarray(world_from_local, float)
    return Polyhedron(poly.vertices @ m[:3, :3].T + m[:3, 3], poly.faces)


def face_planes(poly: Polyhedron) -> np.ndarray:
    """The ``(F, 4)`` planes ``(A, B, C, D)`` of ``poly``'s faces, ``A x + B y + C z + D <= 0``
    inside, ``(A, B, C)`` the unit outward normal.

    Each normal is Newell's [2]_ over the face's vertices taken about their centroid (exact
    for a planar polygon, and an average of its edges' cross products otherwise, with no
    choice of three vertices to go wrong), and the plane passes through that centroid. It is
    made to point away from the polyhedron's vertex centroid, an inner point of a convex
    polyhedron: so a left-handed frame (a mirror) or a face written the other way round
    comes out outward all the same.

    Raises
    ------
    ValueError
        A face with no area (a frame that flattens the polyhedron).
    """
    centre = poly.vertices.mean(axis=0)
    out = np.empty((len(poly.faces), 4))
    for k, face in enumerate(poly.faces):
        pts = poly.vertices[list(face)]
        mid = pts.mean(axis=0)
        normal = _newell(pts - mid)
        length = float(np.linalg.norm(normal))
        if not length > 0.0:
            raise ValueError(f"face {k} of {len(poly.faces)} has no area (a frame that flattens the solid)")
        normal /= length
        if normal @ (centre - mid) > 0.0:
            normal = -normal
        out[k, :3], out[k, 3] = normal, -float(normal @ mid)
    return out


def _newell(pts: np.ndarray) -> np.ndarray:
    """Newell's normal of the polygon ``pts`` (``(k, 3)``, in order), twice its area long."""
    nxt = np.roll(pts, -1, axis=0)
    return np.cross(pts, nxt).sum(axis=0)
