"""Find regions (stage 3 of the judge): connected regions where two renderers disagree, after discounting what is
predicted.

Predicted, per pixel, for a classification (ID map) comparison:

- the one-pixel silhouette band: pixels with an 8-neighbour of another ID in the
  reference's map (an edge may fall either side of a pixel centre);
- the tessellation band of a mesh renderer: within ``ceil(d) + 1`` pixels of an edge
  of a curved primitive whose tessellation deviates by ``d`` pixels (its sagitta);
- the slab band: rays through a part of a half-space that the finite slab standing in
  for it leaves out (:func:`slab_band`; OpenSCAD's far clipping plane cuts its slabs).

Looked at in a shading (colour) comparison, beyond the silhouette band:

- the light-path band: pixels whose light path (the reference's ``path`` AOV: what each
  level of the pixel centre's ray tree meets, which lamps' feelers are blocked, which
  checker tile shows) differs from an 8-neighbour's. A reflected silhouette, a shadow's
  edge or a tile's edge crosses such a pixel: whether its centre's secondary ray lands on
  one side or the other depends on rounding no two renderers share (POV-Ray's normals,
  its feelers' start points), as a primary edge does for the silhouette band. An edge
  parts regions: only the border between two regions of a few pixels each counts. Where
  the light path breaks into specks there is no edge but noise (shadow acne: the planted
  no-offset fault), and nothing there is explained. The band says only where to look: a
  pixel on it is explained where the reference re-rendered with its samples moved by an
  eighth of a pixel shows the other renderer's colour (``csgcheck.harness.judge.compare``, issue 22), so
  an edge moved by a pixel or two (the planted edge faults) stays unexplained.

What is left is grouped into regions (8-connected after closing gaps of two pixels, so
speckles on a shared face make one region); each becomes a :class:`~.flags.Flag`. A band may
also hide a systematic error (a camera off by a pixel moves every edge), so the share
of mismatching pixels inside the plain one-pixel band is checked against
:data:`EDGE_BAND_RATE`.
"""

from __future__ import annotations

import math

import numpy as np
from scipy import ndimage

from csgcheck.harness.judge.flags import FLOAT32_EPS
from csgcheck.scenes import Scene
from csgcheck.scenes.ids import BACKGROUND, LAMP

#: Largest share of the one-pixel edge band that may disagree before a systematic edge
#: shift is flagged (clean renders measured at 0-3 %; a one-pixel camera shift gives >15 %).
EDGE_BAND_RATE = 0.08
#: Regions smaller than this many pixels are counted, not flagged, unless there are many.
MIN_AREA = 3
#: Scattered small mismatches are flagged together above this share of the image.
SCATTER_RATE = 5e-4
CURVED = ("SPHERE", "CYLINDER", "CONE")


def edge_band(ids: np.ndarray) -> np.ndarray:
    """Pixels with an 8-neighbour of another ID."""
    p = np.pad(ids, 1, mode="edge")
    h, w = ids.shape
    band = np.zeros(ids.shape, bool)
    for dy in (-1, 0, 1):
        for dx in (-1, 0, 1):
            if dx or dy:
                band |= p[1 + dy : 1 + dy + h, 1 + dx : 1 + dx + w] != ids
    return band


def light_path_band(path: np.ndarray, ids: np.ndarray) -> np.ndarray:
    """Pixels off the silhouette band on the border of two regions of different light-path
    signature (the reference's ``path`` AOV, either of its parts), each region of at least
    :data:`LIGHT_PATH_MIN_REGION` pixels: the edges a reflection, a shadow or a checker tile
    draws inside one surface, not the noise of a light path that changes everywhere."""
    out = np.zeros(path.shape, bool)
    # the two parts of the signature (render.cl traceray): what the levels meet and which
    # feelers are blocked, and the checker tiles (aliased tiles are noise, not the edge of
    # a reflection drawn over them)
    for part in (path & 0xFFFFFF, path >> 24):
        big = _component_sizes(part) >= LIGHT_PATH_MIN_REGION
        p, b = np.pad(part, 1, mode="edge"), np.pad(big, 1)
        h, w = part.shape
        for dy in (-1, 0, 1):
            for dx in (-1, 0, 1):
                if dx or dy:
                    q = p[1 + dy : 1 + dy + h, 1 + dx : 1 + dx + w]
                    out |= big & b[1 + dy : 1 + dy + h, 1 + dx : 1 + dx + w] & (q != part)
    return out & ~edge_band(ids)


#: Pixels a region of one light path must have for its border to count as an edge: shadow
#: acne (the planted no-offset fault) breaks a surface into specks of one or two pixels.
LIGHT_PATH_MIN_REGION = 4


def _component_sizes(values: np.ndarray) -> np.ndarray:
    """Per pixel, the size of its 4-connected region of equal values."""
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components

    h, w = values.shape
    idx = np.arange(h * w).reshape(h, w)
    right, down = values[:, 1:] == values[:, :-1], values[1:, :] == values[:-1, :]
    rows = np.concatenate([idx[:, :-1][right], idx[:-1, :][down]])
    cols = np.concatenate([idx[:, 1:][right], idx[1:, :][down]])
    graph = coo_matrix((np.ones(len(rows), np.int8), (rows, cols)), shape=(h * w, h * w))
    _, labels = connected_components(graph, directed=False)
    return np.bincount(labels)[labels].reshape(h, w)


def tessellation_band(
    scene: Scene,
    ref_ids: np.ndarray,
    other_ids: np.ndarray,
    deviation_px: dict[int, float],
    ref_depth: np.ndarray | None = None,
) -> np.ndarray:
    """Pixels near an edge of a tessellated curved primitive, ``ceil(d) + 1`` wide: an edge
    it shows, or (given the reference's depth) an edge whose visible hit lies within
    ``d + 1.5`` pixel footprints of its surface, where it cuts another primitive without
    showing itself (found by fuzzing: a box intersected with a sphere lost the rim of its
    face that the sphere's inscribed tessellation cuts away). Each primitive's work is done
    in the window of the pixels it can reach (:func:`_near_box_points`, :func:`_dilate_into`),
    with the same result as over the whole picture."""
    from csgcheck.scenes.inside import surface_distance

    out = np.zeros(ref_ids.shape, bool)
    edges = edge_band(ref_ids)
    shown = _pixels_by_id(ref_ids, other_ids)
    if ref_depth is not None:
        points, footprint = hit_points(scene, ref_ids, ref_depth)
        at = edges & (ref_ids >= 0)
        at_rows, at_cols = np.nonzero(at)
        at_points, at_footprint = points[at], footprint[at]
        sorted_points = _SortedPoints(at_points)
    for i, dev in deviation_px.items():
        p = scene.primitives[i]
        if p.kind not in CURVED:
            continue
        near = np.zeros(ref_ids.shape, bool)
        reach = []  # the bounds (row0, col0, row1, col1) of what near may hold
        if i in shown:  # its own or the other's pixels, and one pixel round the reference's
            r0, c0, r1, c1 = _grow(shown[i], 1, ref_ids.shape)
            own = ref_ids[r0:r1, c0:c1] == i
            near[r0:r1, c0:c1] = edges[r0:r1, c0:c1] & (
                own | (other_ids[r0:r1, c0:c1] == i) | ndimage.binary_dilation(own)
            )
            reach.append((r0, c0, r1, c1))
        if ref_depth is not None and len(at_points):
            limit = (dev + 1.5) * at_footprint
            k = _near_box_points(p, sorted_points, float(limit.max()))
            k = k[surface_distance(p, at_points[k]) <= limit[k]]
            if len(k):
                near[at_rows[k], at_cols[k]] = True
                reach.append((at_rows[k].min(), at_cols[k].min(), at_rows[k].max() + 1, at_cols[k].max() + 1))
        if reach:
            _dilate_into(out, near, reach, math.ceil(dev) + 1)
    return out


def _pixels_by_id(*id_images: np.ndarray) -> dict[int, tuple[int, int, int, int]]:
    """Per primitive index, the bounds ``(row0, col0, row1, col1)`` of the pixels any of
    the ID images names it at (one sort of each image's named pixels)."""
    out: dict[int, tuple[int, int, int, int]] = {}
    for ids in id_images:
        rows, cols = np.nonzero(ids >= 0)
        if not len(rows):
            continue
        names = ids[rows, cols]
        order = np.argsort(names, kind="stable")
        names, rows, cols = names[order], rows[order], cols[order]
        starts = np.flatnonzero(np.r_[True, names[1:] != names[:-1]])
        bounds = zip(
            names[starts].tolist(),
            np.minimum.reduceat(rows, starts).tolist(),
            np.minimum.reduceat(cols, starts).tolist(),
            (np.maximum.reduceat(rows, starts) + 1).tolist(),
            (np.maximum.reduceat(cols, starts) + 1).tolist(),
            strict=True,
        )
        for i, r0, c0, r1, c1 in bounds:
            if i in out:
                a = out[i]
                r0, c0, r1, c1 = min(a[0], r0), min(a[1], c0), max(a[2], r1), max(a[3], c1)
            out[i] = (r0, c0, r1, c1)
    return out


def _grow(bounds: tuple[int, int, int, int], margin: int, shape) -> tuple[int, int, int, int]:
    """Pixel bounds grown by ``margin``, clipped to the picture."""
    r0, c0, r1, c1 = bounds
    return max(r0 - margin, 0), max(c0 - margin, 0), min(r1 + margin, shape[0]), min(c1 + margin, shape[1])


def _dilate_into(out: np.ndarray, near: np.ndarray, reach: list, iterations: int) -> None:
    """``out |= binary_dilation(near, iterations)`` where ``near`` is False outside the
    union of the bounds ``reach``: done in those bounds grown by the dilation's reach (a
    window clipped at the picture's edge clips as the whole picture does)."""
    r0, c0 = min(b[0] for b in reach), min(b[1] for b in reach)
    r1, c1 = max(b[2] for b in reach), max(b[3] for b in reach)
    r0, c0, r1, c1 = _grow((r0, c0, r1, c1), iterations + 1, out.shape)
    window = near[r0:r1, c0:c1]
    if window.any():
        out[r0:r1, c0:c1] |= ndimage.binary_dilation(window, iterations=iterations)


class _SortedPoints:
    """``(N, 3)`` points sorted along x once, so that those in a box are found by two
    binary searches and a test of the slab between them: a picture's edge points against
    each of hundreds of primitives' boxes (a scan of them all per primitive took 3.6 s of a
    600-sphere scene's comparison)."""

    def __init__(self, points: np.ndarray):
        self.order = np.argsort(points[:, 0], kind="stable")
        self.points = points[self.order]

    def in_box(self, b: np.ndarray) -> np.ndarray:
        """Indices, ascending, of the points inside the box ``b`` (min xyz, max xyz)."""
        xs = self.points[:, 0]
        lo, hi = np.searchsorted(xs, b[0], "left"), np.searchsorted(xs, b[3], "right")
        slab = self.points[lo:hi]
        inside = np.all((slab >= b[:3]) & (slab <= b[3:]), axis=1)
        return np.sort(self.order[lo:hi][inside])


def _near_box_points(p, points: _SortedPoints, tol: float) -> np.ndarray:
    """Indices of the points inside the box that holds every point within ``tol`` of the
    surface of ``p`` (csgcheck.scenes.geometry.near_surface_bounds): the only ones whose surface
    distance can be below ``tol``."""
    from csgcheck.scenes.geometry import near_surface_bounds

    return points.in_box(near_surface_bounds(p, tol))


def cutting_deviation(
    scene: Scene,
    mask: np.ndarray,
    ref_ids: np.ndarray,
    ref_depth: np.ndarray,
    deviation_px: dict[int, float],
    hits: tuple[np.ndarray, np.ndarray] | None = None,
) -> float:
    """The largest tessellation deviation (pixels) of a curved primitive that cuts the
    surfaces shown at ``mask`` without showing itself there: the reference's hit points of
    most of those pixels lie within ``d + 1.5`` footprints of its surface, as for
    :func:`tessellation_band`. An edge it makes moves with its polygons (found by fuzzing:
    the rim of a ground face cut by a sphere lay 0.1 px inside the mesh's, a disk
    inscribed in the circle, with neither edge's own primitive curved). ``hits``: the
    reference's :func:`hit_points`, where the caller has them."""
    from csgcheck.scenes.inside import surface_distance

    curved = {i: dev for i, dev in deviation_px.items() if scene.primitives[i].kind in CURVED}
    at = mask & (ref_ids >= 0)
    if not curved or not at.any():
        return 0.0
    points, footprint = hits if hits is not None else hit_points(scene, ref_ids, ref_depth)
    points, footprint = points[at], footprint[at]
    sorted_points = _SortedPoints(points)
    out = 0.0
    for i, dev in curved.items():
        p = scene.primitives[i]
        if dev > out:
            limit = (dev + 1.5) * footprint
            k = _near_box_points(p, sorted_points, float(limit.max()))
            if 2 * len(k) < len(points):  # most of the points cannot be within the limit
                continue
            if 2 * np.sum(surface_distance(p, points[k]) <= limit[k]) >= len(points):
                out = dev
    return out


def hit_points(scene: Scene, ref_ids: np.ndarray, ref_depth: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The reference's hit point per pixel and the pixel's footprint there (scene units)."""
    from csgcheck.scenes import Camera

    h, w = ref_ids.shape
    cam = Camera.from_scene(scene, (w, h))
    depth = ref_depth.astype(float)
    points = np.array(cam.eye) + depth[..., None] * cam.ray_directions()
    return points, depth * (cam.height / cam.yres) / cam.flength


def slab_band(scene: Scene, size, ref_ids: np.ndarray, ref_depth: np.ndarray, slabs: dict) -> np.ndarray:
    """Pixels whose ray, from the eye to the reference's hit (to infinity on background),
    passes through a part of a half-space that its finite slab leaves out: there the
    stand-in and the half-space differ, whatever the CSG tree makes of them. The slab is
    the translation's own (``csgcheck.translators.mesh.half_space_slab``: a square about the eye's
    foot, twice the scene's size deep). Found by fuzzing: a subtrahend's slab ending before
    the minuend's, and rays inside a half-space beyond its slab, changed pictures (whole
    ones at times) that a band of the visible half-space's own reach did not predict."""
    from csgcheck.scenes import Camera
    from csgcheck.scenes.geometry import scene_extent

    cam = Camera.from_scene(scene, size)
    d = cam.ray_directions().reshape(-1, 3)
    eye = np.array(cam.eye)
    hit = np.where(ref_ids.reshape(-1) == BACKGROUND, np.inf, ref_depth.reshape(-1).astype(float))
    out = np.zeros(len(d), bool)
    extent = scene_extent(scene)[0]
    # the reference's depth is float32: a ray meeting the half-space just where it is hit
    # must not fall out for its rounding
    eps = 1e-9 * max(extent, float(np.abs(eye).max())) + 4 * FLOAT32_EPS * np.where(np.isfinite(hit), hit, 0.0)
    for i, slab in slabs.items():
        p = scene.primitives[i]
        n = np.array([0.0, 0.0, 1.0]) if p.kind == "GROUND" else np.array(p.normal)
        offset = 0.0 if p.kind == "GROUND" else p.offset
        s0, sd = float(n @ eye + offset), d @ n
        with np.errstate(divide="ignore", invalid="ignore"):
            cross = -s0 / sd
        lo = np.where(sd < 0, np.maximum(0.0, cross), 0.0)  # where the ray is inside the half-space
        hi = np.where(sd > 0, np.minimum(hit, cross), hit)
        inside = (lo <= hi + eps) & ~((sd == 0) & (s0 > 0)) & ~((sd > 0) & (s0 > 0))
        a, b = _box_interval(np.array(slab.loc), np.array([slab.v1, slab.v2, slab.v3]), eye, d)
        out |= inside & ((a > b) | (lo < a - eps) | (hi > b + eps))
    out = out.reshape(ref_ids.shape)
    return ndimage.binary_dilation(out, iterations=1) if out.any() else out


def _box_interval(loc: np.ndarray, edges: np.ndarray, eye: np.ndarray, d: np.ndarray):
    """The parameter interval ``[a, b]`` of rays ``eye + t d`` inside the parallelepiped
    ``loc + edges^T [0, 1]^3`` (a > b: missed)."""
    inv = np.linalg.inv(edges.T)
    o = inv @ (eye - loc)
    q = d @ inv.T
    with np.errstate(divide="ignore", invalid="ignore"):
        t0, t1 = (0.0 - o) / q, (1.0 - o) / q
    lo_t = np.where(q == 0, np.where((o >= 0) & (o <= 1), -np.inf, np.inf), np.minimum(t0, t1))
    hi_t = np.where(q == 0, np.where((o >= 0) & (o <= 1), np.inf, -np.inf), np.maximum(t0, t1))
    return lo_t.max(axis=1), hi_t.min(axis=1)


def regions(mask: np.ndarray) -> list[np.ndarray]:
    """Connected regions of ``mask`` (gaps of up to two pixels closed), largest first."""
    if not mask.any():
        return []
    labels, n = ndimage.label(ndimage.binary_dilation(mask, iterations=2), structure=np.ones((3, 3)))
    out = [mask & (labels == k) for k in range(1, n + 1)]
    return sorted((r for r in out if r.any()), key=lambda r: -int(r.sum()))


def bounding_box(mask: np.ndarray) -> tuple[int, int, int, int]:
    ys, xs = np.nonzero(mask)
    return int(xs.min()), int(ys.min()), int(xs.max()), int(ys.max())


SURFACES = {
    "BOX": lambda s: f"box face a{s // 2 + 1}={s % 2}",
    "CYLINDER": lambda s: ("cylinder side", "cylinder base", "cylinder top")[s] if s < 3 else "cylinder",
    "CONE": lambda s: ("cone side", "cone base")[s] if s < 2 else "cone",
}


def describe(scene: Scene, prim: int, surface: int | None = None) -> str:
    """``P6 (box face a2=0)``, ``P1 (sphere)``, ``background`` or ``a lamp``."""
    if prim == BACKGROUND:
        return "background"
    if prim == LAMP:
        return "a lamp"
    if not 0 <= prim < len(scene.primitives):
        return f"unknown id {prim}"
    p = scene.primitives[prim]
    what = SURFACES.get(p.kind, lambda s: p.kind.lower())(surface) if surface is not None else p.kind.lower()
    return f"{p.name} ({what})"


def sides(scene: Scene, region: np.ndarray, ref_ids, ref_surface, other_ids, label: str, top: int = 3):
    """The most common (reference surface, other renderer's primitive) pairs in a region;
    pairs of as many pixels in the order of their ids (not of the pixel first met, which a
    change elsewhere in the region reorders: the first pair names the flag's baseline key)."""
    pairs: dict[tuple[int, int, int], int] = {}
    for a, s, b in zip(ref_ids[region].tolist(), ref_surface[region].tolist(), other_ids[region].tolist(), strict=True):
        pairs[(a, s if a >= 0 else 0, b)] = pairs.get((a, s if a >= 0 else 0, b), 0) + 1
    ranked = sorted(pairs.items(), key=lambda kv: (-kv[1], kv[0]))[:top]
    return [
        {"reference": describe(scene, a, s), "other": describe(scene, b), "renderer": label, "pixels": n}
        for (a, s, b), n in ranked
    ]
