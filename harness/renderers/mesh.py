"""The mesh as a renderer: the scene's manifold3d mesh (``translators.mesh``) cast by Intel
Embree (``embreex``) from the scene camera, with the reference's AOVs (visible primitive
index, depth, normal) and no shading. Embree is float32, so vertices are moved to the eye
first (openscad-manifold.md)."""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from scenes import Camera, Scene, transform
from scenes.geometry import scene_extent
from scenes.request import RenderRequest
from translators import mesh as meshes
from translators.mesh import TriangleMesh

from .interface import RenderOutput, attempt

#: Largest half-space slab radius, in scene sizes. Embree intersects in float32, so a
#: vertex at distance R from the eye carries about R 2^-24 of error, and a slab's long
#: triangles, reaching to the horizon (thousands of scene sizes from a high eye), let rays
#: through the holes a boolean cut in them (found by fuzzing: a slab 6000 scene sizes
#: across showed its face inside a united box). At 1000 sizes the error is 6e-5 of the
#: scene; the part of the half-space beyond the slab is predicted (flags.slab_band).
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


def cast(scene: Scene, mesh: TriangleMesh, size: tuple[int, int] | None = None, lamps=True) -> MeshCast:
    """Cast one ray per pixel centre through ``mesh`` (plus the lamp spheres)."""
    from embreex import rtcore_scene as rtcs
    from embreex.mesh_construction import TriangleMesh as EmbreeMesh

    cam = Camera.from_scene(scene, size)
    eye = np.array(cam.eye)
    verts, tris, labels = mesh.vertices, mesh.triangles, mesh.primitive
    if lamps and scene.lamps:
        verts, tris, labels = _with_lamps(scene, verts, tris, labels)
    t0 = time.perf_counter()
    es = rtcs.EmbreeScene()
    EmbreeMesh(es, (verts - eye).astype(np.float32), tris.astype(np.int32))
    t1 = time.perf_counter()
    d = cam.ray_directions().reshape(-1, 3).astype(np.float32)
    o = np.zeros_like(d)
    hit = es.run(o, d, output=1)
    t2 = time.perf_counter()
    tri = hit["primID"]
    h, w = cam.yres, cam.xres
    prim = np.where(tri >= 0, labels[np.maximum(tri, 0)], -1).astype(np.int32)
    depth = np.where(tri >= 0, hit["tfar"], 0.0).astype(np.float32)
    ng = hit["Ng"].astype(np.float64)
    ng /= np.maximum(np.linalg.norm(ng, axis=1, keepdims=True), 1e-300)
    normal = np.where((tri >= 0)[:, None], ng, 0.0).astype(np.float32)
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
        ls.append(np.full(len(t), -2, np.int32))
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
    honours = frozenset({"size", "nudge", "tessellation_px"})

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
            out.deviation_px = {i: t.deviation_px for i, t in enumerate(ms.tessellation) if t is not None}
            out.slabs = dict(ms.slabs)
        return out
