"""The scene's geometry against a witness of the model it was made from (issue 39).

An importer's fault (an angle read in radians, a radius read as a diameter) is drawn alike by
every renderer of the imported scene, the reference included, so no comparison between them
can see it. A witness evaluates the *original* model itself (OpenSCAD's own mesh of it:
``renderers.openscad.ModelWitness``) and says where it shows a surface and how far along
each ray. Against the reference's render of the scene:

- **silhouette**: a pixel where one shows the model and the other does not, outside a band
  of ``ceil(d) + 1`` pixels about either silhouette and the reference's ID edges, ``d`` the
  largest deviation the witness's documented tessellation allows (in pixels);
- **depth**: where both show it, off that band, the distances along the ray differ by more
  than the deviation ``d`` of the primitive the reference shows over the cosine of the ray's
  angle with a facet (the angle with the normal plus the facet's tilt, at most the chord's
  half angle ``acos(1 - d / r)``; the cosine no less than :data:`MIN_COSINE`), plus
  :data:`DEPTH_PRECISION` of the distance (the witness is cast by Embree in float32).

What is left, in regions of at least ``regions.MIN_AREA`` pixels, is an unexplained flag
naming the model's nodes the reference shows there. Stage 4 of the judge, beside
:mod:`.diagnose`.
"""

from __future__ import annotations

import math

import numpy as np
from scipy import ndimage

from csgcheck.harness.judge.flags import Category, Flag, Kind
from csgcheck.harness.judge.regions import MIN_AREA, bounding_box, edge_band, regions
from csgcheck.scenes import Camera, Scene

#: Least cosine of a ray's angle with the surface's normal in the depth allowance: a mesh
#: inside the surface by ``d`` lies up to ``d / cos`` farther along a slanted ray; beyond 75
#: degrees the pixel is an edge's, judged by the silhouette.
MIN_COSINE = 0.25
#: Relative precision of the witness's distances: Embree's float32 hit (2^-23 of the
#: distance, a few ulps) and the reference's float32 depth AOV; 2^-16 leaves 128 times that.
DEPTH_PRECISION = 2.0**-16


def compared(scene: Scene, size, ref, out) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The pixels the witness is judged at (off the band), those whose silhouette differs,
    and those whose depth differs beyond the allowance (module docstring)."""
    ref_hit = ref.ids >= 0
    width = math.ceil(max(out.deviation_px.values(), default=0.0)) + 1
    edges = edge_band(ref_hit.astype(np.int32)) | edge_band(out.hit.astype(np.int32)) | edge_band(ref.ids)
    band = ndimage.binary_dilation(edges, iterations=width)
    judged = ~band & (ref_hit | out.hit)
    silhouette = judged & (ref_hit != out.hit)
    both = judged & ref_hit & out.hit
    h, w = ref.ids.shape
    cam = Camera.from_scene(scene, (w, h))
    cosine = np.clip(np.abs(np.einsum("ijk,ijk->ij", ref.normal.astype(float), cam.ray_directions())), 0.0, 1.0)
    angle = np.arccos(cosine)
    deviation, tilt = np.zeros(ref.ids.shape), np.zeros(ref.ids.shape)
    for i, d in out.deviation.items():
        at = ref.ids == i
        deviation[at] = d
        radius = float(getattr(scene.primitives[i], "radius", 0.0))
        tilt[at] = math.acos(max(-1.0, 1.0 - d / radius)) if radius > 0 else 0.0
    # a facet inside the surface by d, tilted by up to the chord's half angle from the tangent plane
    allowed = deviation / np.maximum(np.cos(np.minimum(angle + tilt, math.pi / 2)), MIN_COSINE)
    allowed += DEPTH_PRECISION * ref.depth
    depth = both & (np.abs(out.depth - ref.depth) > allowed)
    return judged, silhouette, depth


def flags(ref, out, masks: tuple[np.ndarray, np.ndarray, np.ndarray], name: str, label: str) -> list[Flag]:
    """The unexplained flags of witness ``name`` (``label``) against the reference's render
    ``ref``, of the masks :func:`compared` gave (module docstring)."""
    _, silhouette, depth = masks
    found = []
    for mask, what in ((silhouette, "silhouette"), (depth & ~silhouette, "depth")):
        for region in regions(mask):
            if region.sum() < MIN_AREA:
                continue
            found.append(_flag(region, what, ref, out, name, label))
    return found


def _flag(region: np.ndarray, what: str, ref, out, name: str, label: str) -> Flag:
    shown = ref.ids[region]
    counts = {int(k): int((shown == k).sum()) for k in np.unique(shown)}
    ranked = sorted(counts.items(), key=lambda kv: -kv[1])[:3]
    nodes = "; ".join(f"{out.nodes.get(k, 'background') if k >= 0 else 'background'} ({n} px)" for k, n in ranked)
    if what == "silhouette":
        here = int((region & (ref.ids >= 0)).sum())
        how = f"the scene shows the model on {here} of these {int(region.sum())} px, {label} on the others"
    else:
        gap = np.abs(out.depth - ref.depth)[region]
        how = f"the distance along the ray differs by {gap.min():.4g} to {gap.max():.4g}, beyond the faceting allowed"
    sides = [
        {"reference": out.nodes.get(k, "background") if k >= 0 else "background", "other": label, "pixels": n}
        for k, n in ranked
    ]
    return Flag(
        Category.CLASSIFICATION,
        name,
        Kind.REGION,
        int(region.sum()),
        bounding_box(region),
        sides,
        detail=f"the imported scene's {what} is not the model's: {how} (the scene shows there: {nodes}); "
        "the importer misread these nodes, or the scene was edited since",
        mask=region,
    )
