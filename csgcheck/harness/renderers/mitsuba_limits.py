"""Mitsuba 3's documented behaviour on the manifold mesh where it differs from the thesis's
exact reading, as predictors (``csgcheck/harness/renderers/predictor.py``) its adapter
(``mitsuba.py``) carries.

Sources (mitsuba3 tag v3.9.1):

- Shadow feelers through coincident faces: Mitsuba's mesh is float32 and its shadow rays are
  offset (as below), so of two faces that coincide in the scene it may see either; the nudged
  render decides (``predictor.CoincidentShadowRays``, which every renderer honouring
  ``nudge`` carries).
- The shadow terminator of a faceted surface. Mitsuba shades with the interpolated normal
  (the mesh's ``vertex_normals``, the primitive's exact ones at the corners: ``mitsuba.py``
  ``corner_normals``), but its shadow ray leaves from the facet, offset along the facet's
  geometric normal ``n`` on the side the ray goes (``offset_p``: ``mulsign(mag, dot(n, d))``,
  include/mitsuba/render/interaction.h:165-169). Where the lamp lies below the facet's plane
  (``n.L <= 0``) the ray starts inside the solid and meets its far side: the lamp is lost
  although the true surface faces it. The facet's normal is at most its facet angle
  ``alpha`` off the true one, so that happens only where ``0 < N.L < sin(alpha)`` (``N`` the
  true normal, the reference's): a band along the terminator, as wide as the facets are
  coarse. There the reference without that lamp is the picture Mitsuba must show
  (:class:`ShadowTerminator`).
- One-sided surfaces: the ``area`` emitter (src/emitters/area.cpp:83-87) and the ``diffuse``
  BSDF (src/bsdfs/diffuse.cpp:136) give nothing seen from behind, so a surface the
  reference shows from behind (the eye inside a solid) is black: explained where it is
  (:func:`back_faces`).
- Float32 ray tests: Mitsuba intersects the mesh in float32 (include/mitsuba/core/math.h:18),
  as Embree does for the mesh caster, which intersects the ill-conditioned triangles in
  float64 instead (``mesh.ILL_CONDITIONED``); Mitsuba cannot, so the rays that meet one are
  explained where the mesh caster on the same mesh agrees with the reference
  (:func:`sliver_cast`).
"""

from __future__ import annotations

import dataclasses
import math
from enum import Enum

import numpy as np

from csgcheck.harness.judge.flags import SHADING_THRESHOLD, Diagnosis
from csgcheck.harness.renderers.predictor import (
    CoincidentShadowRays,
    ColourCase,
    Explanation,
    Judged,
    Predictor,
    differ,
)
from csgcheck.scenes import Camera, Scene
from csgcheck.scenes.geometry import cross, scene_extent
from csgcheck.scenes.model import Cone, Cylinder, Sphere
from csgcheck.translators import mesh as meshes
from csgcheck.translators.mesh import TriangleMesh

#: Where this module's rules are documented.
SOURCE = "mitsuba3 v3.9.1 include/mitsuba/render/interaction.h:165-169 (offset_p)"


class MitsubaLimit(Enum):
    """A documented limit of Mitsuba 3 on the manifold mesh."""

    ONE_SIDED = "Mitsuba's one-sided surfaces"
    FLOAT32_SLIVERS = "Mitsuba's float32 ray test on ill-conditioned triangles"


#: Where each limit is documented.
SOURCES = {
    MitsubaLimit.ONE_SIDED: (
        "mitsuba3 v3.9.1 src/emitters/area.cpp:83-87 (emits where cos_theta(wi) > 0), "
        "src/bsdfs/diffuse.cpp:136 (zero unless cos_theta_i > 0)"
    ),
    MitsubaLimit.FLOAT32_SLIVERS: (
        "mitsuba3 v3.9.1 include/mitsuba/core/math.h:18 (float32 geometry); "
        "csgcheck/harness/renderers/mesh.py t_error_bound, ILL_CONDITIONED"
    ),
}


def back_faces(cmp: Judged) -> np.ndarray:
    """The pixels where the reference shows a surface from behind (its normal, outward or a
    difference's flipped one, along the ray: the eye inside a solid). The mesh's triangles
    face as those normals do, and Mitsuba's ``area`` emitter and ``diffuse`` BSDF are
    one-sided (:data:`SOURCES`): it draws such a surface black, ambient and diffuse alike."""
    ref = cmp.ref
    cam = Camera.from_scene(cmp.scene, cmp.size)
    facing = np.einsum("hwj,hwj->hw", ref.normal.astype(float), cam.ray_directions())
    return (ref.ids >= 0) & (facing > 0)


def sliver_cast(scene: Scene, request) -> tuple[np.ndarray, np.ndarray, int]:
    """On Mitsuba's mesh (``mitsuba_mesh.build_tolerance``), the pixels whose ray meets, in
    float64, a triangle whose hit distance a float32 test may get wrong by more than the
    mesh's precision (``mesh.t_error_bound`` over ``mesh.ILL_CONDITIONED``: slivers of a
    half-space's slab cut by a box, or a slab's far triangles seen from inside it), widened
    by a pixel; the mesh caster's IDs of that mesh (float64 for those triangles); and how
    many there are. Mitsuba intersects all in float32 (found by fuzzing:
    tests/fuzz_cases/mesh_solids_inside_plane.rt, 153 pixels of background where the mesh
    caster, on the same mesh, shows the PLANE)."""
    from csgcheck.harness.renderers import mesh as caster
    from csgcheck.harness.renderers.mitsuba_mesh import build_tolerance

    request = request.resolved(scene)
    cam = Camera.from_scene(scene, request.size)
    empty = np.zeros((cam.yres, cam.xres), bool)
    built = meshes.build(
        scene, build_tolerance(scene, request), request.size, caster.MAX_SLAB_RADIUS * scene_extent(scene)[0]
    )
    tm = meshes.triangles(built, separate=True)
    if not tm.count:
        return empty, np.full(empty.shape, -1, np.int32), 0
    rel = tm.vertices - np.array(cam.eye)
    a, b, c = rel[tm.triangles[:, 0]], rel[tm.triangles[:, 1]], rel[tm.triangles[:, 2]]
    bad = caster.t_error_bound(a, b, c) > caster.ILL_CONDITIONED
    ids = caster.cast(scene, tm, request.size).ids
    if not bad.any():
        return empty, ids, 0
    a, b, c = a[bad], b[bad], c[bad]
    d = cam.ray_directions().reshape(-1, 3)
    _, k = caster.exact_hits(a, b, c, d, rays=caster.candidate_rays(cam, a, b, c))
    met = (k >= 0).reshape(cam.yres, cam.xres)
    grown = met.copy()
    grown[1:] |= met[:-1]
    grown[:-1] |= met[1:]
    grown[:, 1:] |= grown[:, :-1].copy()
    grown[:, :-1] |= grown[:, 1:].copy()
    return grown, ids, int(bad.sum())


class DocumentedRegions(Predictor):
    """Mitsuba's documented limits (:class:`MitsubaLimit`), each explained with its evidence:
    rays that meet an ill-conditioned triangle (:func:`sliver_cast`), where the float64
    mesh cast agrees with the reference; surfaces seen from behind (:func:`back_faces`), whose
    IDs it still gives, where it draws them black as its rule says."""

    def explain_ids(self, cmp: Judged, name: str, rest: np.ndarray) -> list[Explanation]:
        """Where a ray meets an ill-conditioned triangle (:func:`sliver_cast`) and the mesh
        caster, intersecting it in float64 on the same mesh, agrees with the reference."""
        if not rest.any():
            return []
        met, ids, count = sliver_cast(cmp.scene, cmp.request)
        mask = rest & met & (ids == cmp.ref.ids)
        if not mask.any():
            return []
        detail = (
            f"{cmp.label(name)} intersects in float32 ({SOURCES[MitsubaLimit.FLOAT32_SLIVERS]}): these rays meet "
            f"{count} triangle(s) whose float32 hit distance may be off by more than {2.0**-16:.2g} of it; "
            "the mesh caster, on the same mesh in float64 there, agrees with the reference"
        )
        return [Explanation(mask, Diagnosis.FLOAT32_RAY_TEST, detail)]

    def explain_colour(self, cmp: Judged, name: str, case: ColourCase) -> list[Explanation]:
        """A surface seen from behind, drawn black as the one-sided rule says (its every
        channel under the shading threshold): what Mitsuba must show there."""
        back = back_faces(cmp) & case.rest
        mask = back & (np.abs(case.colour).max(axis=2) <= SHADING_THRESHOLD)
        if not mask.any():
            return []
        detail = (
            f"{cmp.label(name)} draws {int(mask.sum())} px of surfaces seen from behind black: its area emitter "
            f"and diffuse BSDF are one-sided ({SOURCES[MitsubaLimit.ONE_SIDED]})"
        )
        return [Explanation(mask, Diagnosis.ONE_SIDED, detail)]


def facet_angles(scene: Scene, meshes: dict[int, tuple[np.ndarray, np.ndarray]]) -> dict[int, float]:
    """Per curved primitive of ``meshes`` (its own mesh as drawn, ``RenderOutput.meshes``),
    the largest angle in radians between a facet's geometric normal and the primitive's
    exact normal at the facet's corners (``mitsuba_mesh.corner_normals``; a cone's apex, which has
    none, left out): how far a facet may face away from the surface it stands for."""
    from csgcheck.harness.renderers.mitsuba_mesh import corner_normals

    out = {}
    for i, (verts, tris) in meshes.items():
        if not len(tris) or not isinstance(scene.primitives[i], (Sphere, Cone, Cylinder)):
            continue
        verts, tris = np.asarray(verts, float), np.asarray(tris, np.int64)
        n = corner_normals(scene, TriangleMesh(verts, tris, np.full(len(tris), i, np.int32)))
        v = verts[tris]
        ng = cross(v[:, 1] - v[:, 0], v[:, 2] - v[:, 0])
        ng /= np.maximum(np.linalg.norm(ng, axis=1, keepdims=True), 1e-300)
        cos = np.einsum("mkj,mj->mk", n, ng)
        real = np.linalg.norm(n, axis=2) > 0.5
        if real.any():
            out[i] = float(np.arccos(np.clip(cos[real].min(), -1.0, 1.0)))
    return out


def grazing(cmp: Judged, lamp, angles: dict[int, float], ids: np.ndarray) -> np.ndarray:
    """The pixels where the reference shows a curved primitive ``i`` of ``angles`` lit by
    ``lamp`` at ``0 < N.L < sin(angles[i])``, the renderer showing the same primitive."""
    ref = cmp.ref
    cam = Camera.from_scene(cmp.scene, cmp.size)
    p = np.array(cam.eye) + ref.depth[..., None].astype(float) * cam.ray_directions()
    to_lamp = np.array(lamp.loc) - p
    to_lamp /= np.maximum(np.linalg.norm(to_lamp, axis=2, keepdims=True), 1e-300)
    cos = np.einsum("hwj,hwj->hw", ref.normal.astype(float), to_lamp)
    band = np.zeros(ref.ids.shape, bool)
    for i, alpha in angles.items():
        band |= (ref.ids == i) & (ids == i) & (cos > 0) & (cos < math.sin(alpha))
    return band


class ShadowTerminator(Predictor):
    """A lamp lost on the facets that face away from it (module docstring): explained where
    the pixel lies in that lamp's grazing band (:func:`grazing`) and the reference without
    that lamp agrees with Mitsuba."""

    def explain_colour(self, cmp: Judged, name: str, case: ColourCase) -> list[Explanation]:
        if not case.rest.any() or not cmp.scene.lamps:
            return []
        out = cmp.render(name)
        angles = facet_angles(cmp.scene, out.meshes) if out.ok else {}
        if not angles:
            return []
        explanations = []
        for k, lamp in enumerate(cmp.scene.lamps):
            band = grazing(cmp, lamp, angles, case.ids) & case.rest
            if not band.any():
                continue
            others = tuple(lp for j, lp in enumerate(cmp.scene.lamps) if j != k)
            without = cmp.reference(scene=dataclasses.replace(cmp.scene, lamps=others))
            mask = band & ~differ(without.colour, case.colour)
            if not mask.any():
                continue
            shown = sorted({int(i) for i in cmp.ref.ids[mask]})
            worst = max(angles[i] for i in shown)
            detail = (
                f"{cmp.label(name)}'s shadow rays leave the facet's plane ({SOURCE}): lamp {k + 1} lies below "
                f"facets up to {math.degrees(worst):.2g} degrees off the surface, at N.L under "
                f"{math.sin(worst):.2g}; the reference without lamp {k + 1} agrees"
            )
            explanations.append(Explanation(mask, Diagnosis.SHADOW_TERMINATOR, detail))
        return explanations


#: The predictors the adapter carries: its own, and the shadow feelers through coincident faces
#: that every renderer honouring ``nudge`` shares (``predictor.CoincidentShadowRays``).
PREDICTORS: tuple[Predictor, ...] = (DocumentedRegions(), CoincidentShadowRays(), ShadowTerminator())
