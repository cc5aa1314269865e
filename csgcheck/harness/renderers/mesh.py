"""The mesh as a renderer: the scene's manifold3d mesh (``csgcheck.translators.mesh``) cast by Intel
Embree (``embreex``) from the scene camera, with the reference's AOVs (visible primitive
index, depth, normal) and no shading. Embree is float32, so vertices are moved to the eye
first (openscad-manifold.md)."""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from csgcheck.harness.renderers.interface import RenderOutput, attempt
from csgcheck.harness.renderers.model import RendererModel
from csgcheck.scenes import Camera, Scene, transform
from csgcheck.scenes.geometry import cross, scene_extent
from csgcheck.scenes.ids import LAMP
from csgcheck.scenes.request import RenderRequest
from csgcheck.translators import mesh as meshes
from csgcheck.translators.mesh import TriangleMesh

#: Largest half-space slab radius, in scene sizes. Embree intersects in float32, so a
#: vertex at distance R from the eye carries about R 2^-24 of error, and a slab's long
#: triangles, reaching to the horizon (thousands of scene sizes from a high eye), let rays
#: through the holes a boolean cut in them (found by fuzzing: a slab 6000 scene sizes
#: across showed its face inside a united box). At 1000 sizes the error is 6e-5 of the
#: scene; the part of the half-space beyond the slab is predicted (regions.slab_band).
MAX_SLAB_RADIUS = 1000.0


@dataclass
class MeshCast:
    """AOVs of a mesh cast (arrays as in ``reference_renderer.RenderResult``)."""

    ids: np.ndarray
    depth: np.ndarray
    normal: np.ndarray
    build_seconds: float
    trace_seconds: float
    triangles: int


#: Relative precision of the mesh's geometry at large coordinates: float32 vertices
#: (manifold3d to_mesh) cast by Embree in float32 (ulp 2^-23).
RELATIVE_PRECISION = 2.0**-23

#: Triangles whose distance along a ray Embree's float32 test may get wrong by more than
#: this share of it (:func:`t_error_bound`, 128 float32 ulps; a well-shaped triangle seen
#: square reads about 4) are intersected in float64 instead: the rest stay within the
#: float32 precision the harness allows the mesh (RELATIVE_PRECISION). Found by
#: fuzzing: a half-space slab's face,
#: cut by a united box, was triangulated by manifold3d into a sliver from corner to corner
#: through the hole (edges 6.7e5 long, 1.3e7 of doubled area); Embree put its hit 692 from
#: the eye instead of 422 and showed the ground behind it on 172 pixels.
ILL_CONDITIONED = 2.0**-16
_EPS32 = float(np.finfo(np.float32).eps)


def t_error_bound(a: np.ndarray, b: np.ndarray, c: np.ndarray) -> np.ndarray:
    """Per triangle (vertices ``(n, 3)`` relative to the ray origin, float64), a first-order
    bound on the relative error of the hit distance a float32 test computes: the geometric
    normal ``Ng = e1 x e2`` carries ``eps |e1| |e2|`` of error, the distance ``Ng.v0 / Ng.d``
    then ``eps |v0| |e1| |e2| / (|Ng| h)`` relative to itself, ``h`` the origin's distance
    from the triangle's plane (large for slivers, far vertices and planes seen edge-on)."""
    e1, e2 = b - a, c - a
    ng = cross(e1, e2)
    area2 = np.linalg.norm(ng, axis=1)
    reach = np.max([np.linalg.norm(v, axis=1) for v in (a, b, c)], axis=0)
    with np.errstate(divide="ignore", invalid="ignore"):
        height = np.abs(np.einsum("ij,ij->i", ng, a)) / area2
        bound = 4 * _EPS32 * reach * np.linalg.norm(e1, axis=1) * np.linalg.norm(e2, axis=1) / (area2 * height)
    return np.where(np.isfinite(bound), bound, np.inf)


def exact_hits(
    a: np.ndarray,
    b: np.ndarray,
    c: np.ndarray,
    d: np.ndarray,
    chunk: int = 1 << 20,
    rays: list[np.ndarray | None] | None = None,
):
    """Nearest hit (distance, triangle index; inf and -1 for none) of rays from the origin
    along ``d`` ``(m, 3)`` with the triangles ``a, b, c`` in float64 (Moller-Trumbore), one
    triangle at a time: for the few ill-conditioned triangles. ``rays[k]``: the indices of
    the rays triangle ``k`` can meet (:func:`candidate_rays`; None: every ray)."""
    best_t = np.full(len(d), np.inf)
    best = np.full(len(d), -1, np.int64)
    for k in range(len(a)):
        idx = None if rays is None else rays[k]
        if idx is not None and not len(idx):
            continue
        e1, e2 = b[k] - a[k], c[k] - a[k]
        s = -a[k]
        q = cross(s, e1)
        n = len(d) if idx is None else len(idx)
        for lo in range(0, n, chunk):
            sel = slice(lo, lo + chunk) if idx is None else idx[lo : lo + chunk]
            dd = d[sel]
            p = cross(dd, e2)
            det = p @ e1
            with np.errstate(divide="ignore", invalid="ignore"):
                inv = 1.0 / det
                u = (p @ s) * inv
                v = (dd @ q) * inv
                t = (q @ e2) * inv
            hit = (det != 0) & (u >= 0) & (v >= 0) & (u + v <= 1) & (t > 0) & (t < best_t[sel])
            best_t[sel] = np.where(hit, t, best_t[sel])
            best[sel] = np.where(hit, k, best[sel])
    return best_t, best


#: Pixels added around a triangle's projected bounding box (:func:`candidate_rays`): the
#: projection is float64, the rays' own directions too; one pixel covers their rounding.
BOX_MARGIN = 1


def candidate_rays(cam: Camera, a: np.ndarray, b: np.ndarray, c: np.ndarray) -> list[np.ndarray | None]:
    """Per triangle (vertices relative to the eye), the indices (row-major, as
    ``cam.ray_directions()``) of the pixel rays that can meet it: every ray goes forward
    (``d . forward > 0``), so a triangle wholly in front of the eye is met only by rays whose
    pixel centre lies in its projection, inside its projected bounding box (plus
    :data:`BOX_MARGIN`); one wholly behind the eye's plane by none; one that crosses that plane
    may be met anywhere (None: every ray)."""
    f, r, u = (np.array(v) for v in (cam.forward, cam.right, cam.up))
    verts = np.stack([a, b, c], axis=1)  # (n, 3 vertices, 3)
    z = verts @ f
    with np.errstate(divide="ignore", invalid="ignore"):
        px = (cam.flength * (verts @ r) / z / cam.width + 0.5) * cam.xres
        py = (0.5 - cam.flength * (verts @ u) / z / cam.height) * cam.yres
    out: list[np.ndarray | None] = []
    for k in range(len(a)):
        if (z[k] <= 0).all():
            out.append(np.empty(0, np.int64))
            continue
        if (z[k] <= 0).any() or not (np.isfinite(px[k]).all() and np.isfinite(py[k]).all()):
            out.append(None)
            continue
        # pixel i's centre is i + 0.5: the columns whose centre can lie in [min, max]
        i0 = max(int(np.floor(px[k].min() - 0.5)) - BOX_MARGIN, 0)
        i1 = min(int(np.ceil(px[k].max() - 0.5)) + BOX_MARGIN, cam.xres - 1)
        j0 = max(int(np.floor(py[k].min() - 0.5)) - BOX_MARGIN, 0)
        j1 = min(int(np.ceil(py[k].max() - 0.5)) + BOX_MARGIN, cam.yres - 1)
        if i0 > i1 or j0 > j1:
            out.append(np.empty(0, np.int64))
            continue
        jj, ii = np.meshgrid(np.arange(j0, j1 + 1), np.arange(i0, i1 + 1), indexing="ij")
        out.append((jj * cam.xres + ii).ravel())
    return out


def cast(scene: Scene, mesh: TriangleMesh, size: tuple[int, int] | None = None, lamps=True) -> MeshCast:
    """Cast one ray per pixel centre through ``mesh`` (plus the lamp spheres): Embree over
    the well-conditioned triangles, float64 over the others (:data:`ILL_CONDITIONED`), the
    nearer hit kept, its distance and normal computed in float64."""
    from embreex import rtcore_scene as rtcs
    from embreex.mesh_construction import TriangleMesh as EmbreeMesh

    cam = Camera.from_scene(scene, size)
    eye = np.array(cam.eye)
    verts, tris, labels = mesh.vertices, mesh.triangles, mesh.primitive
    if lamps and scene.lamps:
        verts, tris, labels = _with_lamps(scene, verts, tris, labels)
    rel = np.asarray(verts, float) - eye
    a, b, c = rel[tris[:, 0]], rel[tris[:, 1]], rel[tris[:, 2]]
    bad = t_error_bound(a, b, c) > ILL_CONDITIONED
    good_idx, bad_idx = np.nonzero(~bad)[0], np.nonzero(bad)[0]
    d = cam.ray_directions().reshape(-1, 3)
    h, w = cam.yres, cam.xres
    if not len(tris):  # an empty CSG result and no lamp: a picture of nothing, not a failure
        empty = np.full((h, w), -1, np.int32), np.zeros((h, w), np.float32), np.zeros((h, w, 3), np.float32)
        return MeshCast(*empty, 0.0, 0.0, 0)
    t0 = time.perf_counter()
    tri = np.full(len(d), -1, np.int64)
    if len(good_idx):
        es = rtcs.EmbreeScene()
        EmbreeMesh(es, rel.astype(np.float32), tris[good_idx].astype(np.int32))
        t1 = time.perf_counter()
        found = es.run(np.zeros((len(d), 3), np.float32), d.astype(np.float32), output=1)["primID"]
        tri = np.where(found >= 0, good_idx[np.maximum(found, 0)], -1)
    else:
        t1 = time.perf_counter()
    ng = cross(b - a, c - a)
    with np.errstate(divide="ignore", invalid="ignore"):
        t = np.where(tri >= 0, np.einsum("ij,ij->i", ng[tri], a[tri]) / np.einsum("ij,ij->i", ng[tri], d), np.inf)
    if len(bad_idx):
        ab, bb, cb = a[bad_idx], b[bad_idx], c[bad_idx]
        t_bad, k = exact_hits(ab, bb, cb, d, rays=candidate_rays(cam, ab, bb, cb))
        nearer = (k >= 0) & (t_bad < t)
        tri = np.where(nearer, bad_idx[np.maximum(k, 0)], tri)
        t = np.where(nearer, t_bad, t)
    t2 = time.perf_counter()
    prim = np.where(tri >= 0, labels[np.maximum(tri, 0)], -1).astype(np.int32)
    depth = np.where(tri >= 0, t, 0.0).astype(np.float32)
    n = ng[np.maximum(tri, 0)]
    n /= np.maximum(np.linalg.norm(n, axis=1, keepdims=True), 1e-300)
    normal = np.where((tri >= 0)[:, None], n, 0.0).astype(np.float32)
    return MeshCast(prim.reshape(h, w), depth.reshape(h, w), normal.reshape(h, w, 3), t1 - t0, t2 - t1, len(tris))


def _with_lamps(scene: Scene, verts, tris, labels):
    import manifold3d as m3

    vs, ts, ls = [verts], [tris], [labels]
    offset = len(verts)
    for lp in scene.lamps:
        m = m3.Manifold.sphere(lp.radius, 64).translate(lp.loc).to_mesh64()
        v = np.asarray(m.vert_properties, float)[:, :3]
        t = np.asarray(m.tri_verts, np.int64).reshape(-1, 3) + offset
        vs.append(v)
        ts.append(t)
        ls.append(np.full(len(t), LAMP, np.int32))
        offset += len(v)
    return np.concatenate(vs), np.concatenate(ts), np.concatenate(ls)


def version() -> str:
    """``manifold3d X + Embree (embreex Y)``."""
    from importlib.metadata import PackageNotFoundError
    from importlib.metadata import version as package_version

    try:
        return f"manifold3d {package_version('manifold3d')} + Embree (embreex {package_version('embreex')})"
    except PackageNotFoundError as exc:
        return f"mesh caster missing ({exc.name})"


class MeshCaster:
    """The manifold3d mesh of the scene, tessellated to ``request.tessellation_px`` on screen
    and nudged by ``request.nudge``, cast by Embree (IDs, depth and normal; no colour)."""

    name = "mesh"
    label = "mesh (manifold3d + Embree)"
    has_ids = True
    waits = False
    honours = frozenset({"size", "nudge", "tessellation_px"})
    #: IDs only: nothing of the shading is drawn
    model = RendererModel(shaded=False)
    relative_precision = RELATIVE_PRECISION
    #: what it shares with other renderers (interface.Renderer): the manifold3d mesh
    #: (``csgcheck.translators.mesh``), which any renderer of that mesh shares too
    lineage = frozenset({"manifold-mesh"})

    def version(self) -> str:
        return version()

    def render(self, scene: Scene, request: RenderRequest) -> RenderOutput:
        request = request.resolved(scene)
        # manifold or Embree failing on a scene is a renderer failure
        with attempt(self, Exception, lambda exc: f"mesh failed on {scene.name}: {exc}") as out:
            s = transform.nudge(scene, request.nudge, scene_extent(scene)[0]) if request.nudge else scene
            ms = meshes.build(s, request.tessellation_px, request.size, MAX_SLAB_RADIUS * scene_extent(s)[0])
            tm = meshes.triangles(ms, separate=True)
            hits = cast(s, tm, request.size)
            out.ids, out.depth, out.normal = hits.ids, hits.depth, hits.normal
            out.timings = {
                "triangles": tm.count,
                "bvh_seconds": hits.build_seconds,
                "trace_seconds": hits.trace_seconds,
            }
            # what was asked and what was drawn: the judge grants the allowance (judge/allowance.py)
            out.tolerance_px = request.tessellation_px
            out.meshes = meshes.leaf_meshes(ms)
            out.slabs = dict(ms.slabs)
        return out
