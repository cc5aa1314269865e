"""A tessellated renderer's allowance, checked against what it did not produce (issue 39).

A renderer that draws a curved primitive as a mesh moves its silhouette by up to the mesh's
deviation from the true surface, and the judge allows that much (the tessellation band,
``regions.tessellation_band``; the envelope and the touching surfaces of ``compare``). An
allowance measured on the renderer's own mesh and granted as measured excuses whatever the
mesh is: a sphere drawn 3 % too large measures 3 % off its surface and would widen its own
band to cover it. So the allowance is granted from the *scene* and the *request*, never from
the output it excuses:

- **what was asked**: the tessellation the scene needs at the requested tolerance
  (``csgcheck.translators.tessellation.tessellate``: the segments of each curved primitive,
  from its size on screen, and the deviation they leave, the sagitta of a circle or the
  face-plane gap of manifold3d's inscribed sphere);
- **what was drawn**, checked against the scene's true surface
  (``csgcheck.scenes.inside.surface_distance``): an inscribed mesh has its vertices on the
  surface (:data:`ON_SURFACE`), and its chords within the deviation asked for
  (:data:`CHORD_SLACK`). A mesh whose vertices lie off the surface, or that deviates more
  than the asked segments leave (fewer segments than asked), is a :class:`MeshFault`, a
  flag naming the primitive; its allowance stays what was asked.

The allowance granted is the smaller of the two (a mesh finer than asked is judged by its
own, tighter, deviation). Stage 2 of the judge (:mod:`csgcheck.harness.judge`).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from enum import StrEnum

import numpy as np

from csgcheck.scenes import Scene
from csgcheck.scenes.geometry import axial_frame, cross
from csgcheck.scenes.model import Cone, Cylinder, Primitive

#: How far a mesh's vertex may lie from its primitive's true surface, relative to the
#: primitive's reach (its centre's distance from the origin plus its size): 2^-24, a float32
#: ulp. Both tessellated renderers draw in float32 (Embree; OpenGL's fixed-function
#: transform), so nothing finer shows; the translators' frames put a cone's rim up to 7e-9
#: of its reach off (lamp_near_eye: an axis frame's rounding), every other leaf of the
#: bundled scenes within a few float64 ulps. A sphere drawn 0.1 % too large lies 1e-3 of
#: its radius off.
ON_SURFACE = 2.0**-24

#: How much more than the asked segments leave a mesh may deviate, relatively: the
#: tessellation's deviation (a formula, or manifold3d's sphere measured at its face planes)
#: and the deviation measured at the drawn mesh's edge midpoints, centroids and
#: circumcentres are the same number computed two ways in float64 (over every bundled
#: scene at 320x200 they agree within 8e-10); 1e-6 leaves a thousandfold margin, and a
#: mesh of 0.99 times the segments deviates 2 % more.
CHORD_SLACK = 1e-6

#: Triangles measured at a time (:func:`measure`): bounds the memory of a fine sphere.
CHUNK = 1 << 17


class FaultKind(StrEnum):
    """How a mesh departs from what was asked of it."""

    OFF_SURFACE = "vertices off the true surface"
    COARSER = "coarser than asked"


@dataclass(frozen=True)
class Measured:
    """One primitive's mesh measured against its true surface, in scene units."""

    #: the largest distance of a vertex from the surface (0 for an inscribed mesh)
    vertex_offset: float
    #: the largest distance of the mesh from the surface (at its chords' and faces' points)
    deviation: float


@dataclass(frozen=True)
class MeshFault:
    """A primitive whose mesh is not what the scene and the request ask for."""

    prim: int
    kind: FaultKind
    #: what was measured, and what was allowed (scene units)
    measured: float
    allowed: float
    detail: str


@dataclass(frozen=True)
class Allowance:
    """What the judge grants a tessellated renderer on one scene.

    Attributes
    ----------
    deviation, deviation_px : dict
        Per curved primitive, the deviation its silhouette may move by, in scene units and in
        pixels at its nearest distance from the eye.
    faults : tuple of MeshFault
        The primitives whose mesh, as drawn, departs from what was asked.
    measured : dict
        Per primitive with a mesh, what was measured of it.
    """

    deviation: dict[int, float]
    deviation_px: dict[int, float]
    faults: tuple[MeshFault, ...] = ()
    measured: Mapping[int, Measured] | None = None


def granted(
    scene: Scene,
    size: tuple[int, int],
    tolerance_px: float,
    meshes: Mapping[int, tuple[np.ndarray, np.ndarray]],
) -> Allowance:
    """The allowance of a renderer asked to tessellate ``scene`` to ``tolerance_px`` at
    ``size`` that drew its curved primitives as ``meshes`` (per primitive index, vertices
    ``(n, 3)`` in scene coordinates and triangles ``(m, 3)``; see the module docstring)."""
    from csgcheck.translators.tessellation import tessellate

    asked = tessellate(scene, tolerance_px, size)
    deviation, deviation_px, faults, measured = {}, {}, [], {}
    for i, t in enumerate(asked):
        if t is None:
            continue
        allowed = t.deviation
        if i in meshes:
            m = measured[i] = measure(scene.primitives[i], *meshes[i])
            faults += _faults(scene, i, m, t)
            allowed = min(allowed, m.deviation)
        deviation[i] = allowed
        deviation_px[i] = t.pixels(allowed)
    return Allowance(deviation, deviation_px, tuple(faults), measured)


def _faults(scene: Scene, i: int, m: Measured, t) -> list:
    p = scene.primitives[i]
    size = _size(p)
    on = ON_SURFACE * (float(np.linalg.norm(_centre(p))) + size)
    out = []
    if m.vertex_offset > on:
        out.append(
            MeshFault(
                i,
                FaultKind.OFF_SURFACE,
                m.vertex_offset,
                on,
                f"{p.name}'s mesh has vertices {m.vertex_offset:.4g} ({m.vertex_offset / size:.3g} of its size) off "
                f"its true surface, where an inscribed tessellation has them on it (within {on:.2g}: "
                "csgcheck/harness/judge/allowance.py ON_SURFACE): the primitive is drawn at another size or place",
            )
        )
    limit = t.deviation * (1 + CHORD_SLACK) + on
    if not out and m.deviation > limit:  # vertices off the surface say it already
        out.append(
            MeshFault(
                i,
                FaultKind.COARSER,
                m.deviation,
                t.deviation,
                f"{p.name}'s mesh lies up to {m.deviation:.4g} ({t.pixels(m.deviation):.3g} px) from its true "
                f"surface, {m.deviation / max(t.deviation, 1e-300):.3g} times the {t.deviation:.4g} "
                f"({t.deviation_px:.3g} px) that the {t.segments} segments asked for leave "
                "(csgcheck/translators/tessellation.py): coarser than asked, or not the shape asked for",
            )
        )
    return out


def _size(p: Primitive) -> float:
    """A curved primitive's size: its radius, or its height where that is larger."""
    return max(float(getattr(p, "radius", 0.0)), float(getattr(p, "height", 0.0)), 1e-300)


def _centre(p: Primitive) -> np.ndarray:
    return np.array(p.base_centre if isinstance(p, Cone) else p.loc, float)


def measure(p: Primitive, verts: np.ndarray, tris: np.ndarray) -> Measured:
    """How far the mesh ``verts, tris`` of ``p`` lies from ``p``'s true surface
    (``csgcheck.scenes.inside.surface_distance``): at its vertices, and at each triangle's
    edge midpoints, its centroid and, where it lies inside the triangle, its circumcentre
    (the point of a triangle inscribed in a sphere nearest the centre, where the gap is
    largest; a circle's chord has its largest sagitta at its midpoint, an edge or a
    diagonal of a side's quad); for a cone or a cylinder also its rims (:func:`_rim_gap`)."""
    from csgcheck.scenes.inside import surface_distance

    verts = np.asarray(verts, float)
    tris = np.asarray(tris, np.int64).reshape(-1, 3)
    offset = float(surface_distance(p, verts).max()) if len(verts) else 0.0
    worst = offset
    for start in range(0, len(tris), CHUNK):
        t = verts[tris[start : start + CHUNK]]
        points = [(t[:, 0] + t[:, 1]) / 2, (t[:, 1] + t[:, 2]) / 2, (t[:, 2] + t[:, 0]) / 2, t.mean(axis=1)]
        centre, inside = _circumcentres(t)
        points.append(centre[inside])
        worst = max(worst, float(surface_distance(p, np.concatenate(points)).max()))
    return Measured(offset, max(worst, _rim_gap(p, verts, tris)))


def _rim_gap(p: Primitive, verts: np.ndarray, tris: np.ndarray) -> float:
    """How far a cone's or cylinder's mesh draws a rim inside the true one: the largest
    radial gap between an edge of the rim (the shortest chords whose ends lie on a rim
    circle: the cap's diagonals join rim vertices too) and that circle, at the edge's
    midpoint (the midpoint lies on the cap's plane, at no distance from the true
    surface, yet the rim, a silhouette, has moved inward by the chord's sagitta; for a
    cylinder it equals the side's, for a cone it is larger than the slanted side's gap)."""
    if not isinstance(p, (Cone, Cylinder)):
        return 0.0
    base, _, _, w = axial_frame(p)
    top = p.radius if isinstance(p, Cylinder) else 0.0
    rel = verts - base
    z = rel @ w
    r = np.linalg.norm(rel - z[:, None] * w, axis=1)
    every = np.concatenate([tris[:, [0, 1]], tris[:, [1, 2]], tris[:, [2, 0]]])
    worst = 0.0
    for height, radius in ((0.0, p.radius), (p.height, top)):
        if radius <= 0.0:
            continue
        # on the rim circle: the cap's plane (1e-9 of the primitive's size) and the radius (1e-6 of it)
        on = (np.abs(z - height) <= 1e-9 * max(p.radius, p.height)) & (np.abs(r - radius) <= 1e-6 * radius)
        edges = every[on[every[:, 0]] & on[every[:, 1]]]
        if len(edges):  # the rim's own edges, not a cap's diagonals: the shortest chords
            chord = np.linalg.norm(rel[edges[:, 0]] - rel[edges[:, 1]], axis=1)
            edges = edges[chord <= (1 + 1e-6) * chord.min()]
            mid = (rel[edges[:, 0]] + rel[edges[:, 1]]) / 2
            mz = mid @ w
            gap = radius - np.linalg.norm(mid - mz[:, None] * w, axis=1)
            worst = max(worst, float(gap.max()))
    return worst


def _circumcentres(t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Each triangle's circumcentre (``t``: (N, 3, 3)) and whether it lies inside it."""
    a, b = t[:, 1] - t[:, 0], t[:, 2] - t[:, 0]
    n = cross(a, b)
    nn = np.einsum("ij,ij->i", n, n)
    with np.errstate(divide="ignore", invalid="ignore"):
        rel = (
            cross(n, a) * np.einsum("ij,ij->i", b, b)[:, None] + cross(b, n) * np.einsum("ij,ij->i", a, a)[:, None]
        ) / (2 * nn[:, None])
        # barycentric coordinates of the circumcentre: inside when all are >= 0
        u = np.einsum("ij,ij->i", cross(rel, b), n) / nn
        v = np.einsum("ij,ij->i", cross(a, rel), n) / nn
    inside = (nn > 0) & (u >= 0) & (v >= 0) & (u + v <= 1)
    return t[:, 0] + np.nan_to_num(rel), inside
