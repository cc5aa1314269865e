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
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from csgcheck.harness.judge.flags import Diagnosis
from csgcheck.harness.renderers.predictor import (
    CoincidentShadowRays,
    ColourCase,
    Explanation,
    Judged,
    Predictor,
    differ,
)
from csgcheck.scenes import Camera, Scene
from csgcheck.scenes.geometry import cross
from csgcheck.scenes.model import Cone, Cylinder, Sphere
from csgcheck.translators.mesh import TriangleMesh

#: Where this module's rules are documented.
SOURCE = "mitsuba3 v3.9.1 include/mitsuba/render/interaction.h:165-169 (offset_p)"


def facet_angles(scene: Scene, meshes: dict[int, tuple[np.ndarray, np.ndarray]]) -> dict[int, float]:
    """Per curved primitive of ``meshes`` (its own mesh as drawn, ``RenderOutput.meshes``),
    the largest angle in radians between a facet's geometric normal and the primitive's
    exact normal at the facet's corners (``mitsuba.corner_normals``; a cone's apex, which has
    none, left out): how far a facet may face away from the surface it stands for."""
    from csgcheck.harness.renderers.mitsuba import corner_normals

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
PREDICTORS: tuple[Predictor, ...] = (CoincidentShadowRays(), ShadowTerminator())
