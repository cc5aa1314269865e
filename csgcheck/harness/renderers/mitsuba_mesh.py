"""The mesh Mitsuba shades (``renderers/mitsuba.py``), apart from the renderer so that its
limits (``mitsuba_limits.py``) measure the very mesh it draws without importing it: the
tessellation it is built to (:func:`build_tolerance`) and the exact normals at its triangles'
corners (:func:`corner_normals`)."""

from __future__ import annotations

import numpy as np

from csgcheck.scenes import Scene
from csgcheck.scenes.geometry import axial_frame, cross
from csgcheck.scenes.model import Cone, Cylinder, Sphere
from csgcheck.scenes.request import RenderRequest
from csgcheck.translators.mesh import TriangleMesh

#: A flat face (box, half-space slab, polygon, cap): its triangles' geometric normals are
#: the surface's; a triangle of a cone's or cylinder's mesh is a cap's when its normal is
#: this close to the axis (the lateral facets are never: a cylinder's are perpendicular,
#: a cone's tilted by its half-angle).
CAP_COSINE = 1.0 - 1e-9

#: The sagitta of a curved primitive's facets relative to its radius that Mitsuba's mesh is
#: tessellated to at most. Its shading normal is the corners' exact normals interpolated
#: (:func:`corner_normals`): on a sphere the normal at the ray's point on the facet, off the
#: true one by the point's distance from the surface over the radius, ``sagitta / r *
#: tan(incidence)`` radians, which moves N.L by as much. At the tolerance asked (0.25 px) a
#: sphere of 5 px radius is 0.05 of its radius off (N.L off by 0.05, against the judge's 2/255):
#: at 1e-3 the error is 1e-3 tan(incidence), under 2/255 at incidences up to 80 degrees.
SHADING_SAGITTA = 1e-3


def build_tolerance(scene: Scene, request: RenderRequest) -> float:
    """The tessellation tolerance in pixels Mitsuba's mesh is built to: the one asked, or
    finer where a curved primitive's facets would be more than :data:`SHADING_SAGITTA` of
    its radius (its radius on screen from ``tessellation.tessellate``'s own scale)."""
    from csgcheck.translators.tessellation import tessellate

    radii = []
    for p, t in zip(scene.primitives, tessellate(scene, 1.0, request.size), strict=True):
        if t is not None and t.deviation > 0:
            radii.append(p.radius * t.deviation_px / t.deviation)
    return min([request.tessellation_px, *(SHADING_SAGITTA * r for r in radii)])


def corner_normals(scene: Scene, tm: TriangleMesh) -> np.ndarray:
    """Per triangle corner ``(m, 3, 3)``, the normal Mitsuba shades with: the primitive's own
    exact outward normal at the corner on a curved surface (a sphere's, a cone's or
    cylinder's side), the triangle's geometric normal on a flat one, turned to agree with
    the triangle's facing (a difference's right operand shows its inside, thesis §4). The
    faceted normal would differ from the true one by up to the facets' angle (0.2 rad on a
    sphere 100 pixels across at 0.25 px): the interpolated one by the hit point's distance
    from the true surface over the radius only."""
    v = tm.vertices[tm.triangles]  # (m, 3, 3) world
    ng = cross(v[:, 1] - v[:, 0], v[:, 2] - v[:, 0])
    ng /= np.maximum(np.linalg.norm(ng, axis=1, keepdims=True), 1e-300)
    out = np.repeat(ng[:, None, :], 3, axis=1)
    for i, p in enumerate(scene.primitives):
        sel = np.nonzero(tm.primitive == i)[0]
        if not len(sel) or not isinstance(p, (Sphere, Cone, Cylinder)):
            continue
        corners = v[sel]
        if isinstance(p, Sphere):
            n = corners - np.array(p.loc)
            sel_ok = np.ones(len(sel), bool)
        else:
            base, _, _, w = axial_frame(p)
            sel_ok = np.abs(ng[sel] @ w) < CAP_COSINE
            rel = corners - base
            radial = rel - (rel @ w)[..., None] * w
            length = np.linalg.norm(radial, axis=2, keepdims=True)
            apex = length <= 1e-9 * max(p.radius, 1e-300)
            radial /= np.maximum(length, 1e-300)
            n = radial if isinstance(p, Cylinder) else p.height * radial + p.radius * w
            n = n / np.maximum(np.linalg.norm(n, axis=2, keepdims=True), 1e-300)
            # a cone's apex has no normal: a zero one there makes Mitsuba's interpolation
            # (the corners' normals weighted by the barycentrics, then normalised) that of the
            # other two corners, whose blend points as the true normal does
            n = np.where(apex, 0.0, n)
        if isinstance(p, Sphere):
            n = n / np.linalg.norm(n, axis=2, keepdims=True)
        facing = np.einsum("mkj,mj->m", n, ng[sel])
        n = n * np.where(facing < 0, -1.0, 1.0)[:, None, None]
        out[sel[sel_ok]] = n[sel_ok]
    return out
