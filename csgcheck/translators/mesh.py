"""``.RT`` scene to manifold3d meshes: the same CSG with the same matrices and segment
counts as the OpenSCAD translator, each primitive ``as_original()`` so that every output
triangle names its primitive (openscad-manifold.md).

An intersection of PLANEs (and the ground) that is bounded is that convex polyhedron, its
exact vertices and faces (:mod:`csgcheck.translators.polyhedra`), each face naming its PLANE. Other
half-spaces (the ground, PLANEs) become finite slabs sized to what the camera sees:
a square of half-side ``R`` about the eye's foot, where ``R`` puts everything beyond it
within 0.02 pixel of the horizon, and twice as thick as the scene is large. OpenSCAD's
far clipping plane may cut its slab shorter (``max_slab_radius``). Polygons become
thin planar prisms (a surface has no volume; they are kept out of the CSG, as in the
reference renderer).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from csgcheck.scenes import Camera, Scene, csg, images
from csgcheck.scenes.geometry import axial_frame, cross, frame, scene_extent
from csgcheck.scenes.model import Box, Cone, Cylinder, Ground, Plane, Polygon, Primitive, Sphere
from csgcheck.translators import polyhedra
from csgcheck.translators.palette import palette
from csgcheck.translators.tessellation import DEFAULT_TOLERANCE_PX, Tessellation, tessellate

EXPORT_FORMATS = ("stl", "obj", "glb", "3mf")


@dataclass(frozen=True)
class Slab:
    """A half-space made finite: the parallelepiped ``loc + a v1 + b v2 + c v3``."""

    loc: tuple[float, float, float]
    v1: tuple[float, float, float]
    v2: tuple[float, float, float]
    v3: tuple[float, float, float]


#: Everything of a half-space beyond its slab lies within this many pixels of the horizon.
HORIZON_TOLERANCE_PX = 0.02


def horizon_radius(cam: Camera, height: float, tol_px: float = HORIZON_TOLERANCE_PX) -> float:
    """Distance beyond which a plane ``height`` below the eye lies within ``tol_px`` of
    the horizon on screen."""
    pixel_angle = 2.0 * math.atan(0.5 * cam.height / cam.flength) / cam.yres
    return max(height, 1e-9) / math.tan(tol_px * pixel_angle)


def half_space_slab(scene: Scene, p: Ground | Plane, cam: Camera, max_radius: float | None = None) -> Slab:
    """The finite slab standing in for a half-space (see the module docstring)."""
    size, _ = scene_extent(scene)
    n = np.array([0.0, 0.0, 1.0]) if isinstance(p, Ground) else np.array(p.normal)
    offset = 0.0 if isinstance(p, Ground) else p.offset
    eye = np.array(cam.eye)
    height = abs(float(n @ eye + offset))
    radius = horizon_radius(cam, height) + size
    if max_radius is not None:
        radius = min(radius, max_radius)
    u, v = frame(n)
    foot = eye - (n @ eye + offset) * n  # the eye's foot on the plane
    thick = 2.0 * size
    loc = foot - radius * u - radius * v - thick * n
    return Slab(tuple(loc), tuple(2 * radius * u), tuple(2 * radius * v), tuple(thick * n))


def primitive_matrix(p: Primitive, slab: Slab | None = None) -> np.ndarray:
    """The 3x4 matrix ``[M | t]`` taking the unit primitive (``cube(1)``, a unit-height
    cylinder or cone along z from the origin) to ``p``."""
    if isinstance(p, Box) or slab is not None:
        b = slab or p
        return np.column_stack([b.v1, b.v2, b.v3, b.loc])
    if isinstance(p, (Cone, Cylinder)):
        base, u, v, w = axial_frame(p)
        return np.column_stack([u, v, w, base])
    raise TypeError(f"{p.kind} has no unit-primitive matrix")


def polygon_frame(p: Polygon) -> tuple[np.ndarray, list[tuple[float, float]]]:
    """The 3x4 matrix from the polygon's plane frame (u, v, unit normal, first vertex) and
    its vertices in that frame: a polygon becomes a thin prism extruded along z."""
    verts = np.array(p.vertices, float)
    n = np.zeros(3)
    for a, b in zip(verts, np.roll(verts, -1, axis=0), strict=True):
        n += cross(a, b)
    n /= np.linalg.norm(n)
    u, v = frame(n)
    pts = [(float((q - verts[0]) @ u), float((q - verts[0]) @ v)) for q in verts]
    return np.column_stack([u, v, n, verts[0]]), pts


def polygon_thickness(scene: Scene) -> float:
    """Thickness of the prism standing in for a polygon surface."""
    return 1e-6 * scene_extent(scene)[0]


def _polygon_prism(p: Polygon, thickness: float):
    import manifold3d as m3

    mat, pts = polygon_frame(p)
    section = m3.CrossSection([pts], m3.FillRule.EvenOdd)
    return m3.Manifold.extrude(section, thickness).translate((0.0, 0.0, -thickness / 2)).transform(mat)


@dataclass
class MeshScene:
    """The scene's solids as manifolds with provenance, ready to mesh and export."""

    solids: list = field(default_factory=list)
    original_ids: dict[int, int] = field(default_factory=dict)  # manifold original id -> primitive
    tessellation: list[Tessellation | None] = field(default_factory=list)
    #: per half-space primitive left a half-space, its finite slab (none for a polyhedron's PLANEs)
    slabs: dict[int, Slab] = field(default_factory=dict)
    #: every primitive's own manifold as built (before the CSG), by primitive index
    leaves: dict[int, object] = field(default_factory=dict)
    #: the PLANE-only intersections written as their exact polyhedra (``polyhedra.find``)
    polyhedra: list[polyhedra.PlanePolyhedron] = field(default_factory=list)

    def union(self):
        """All top-level solids as one manifold."""
        import manifold3d as m3

        return m3.Manifold.batch_boolean(self.solids, m3.OpType.Add) if self.solids else m3.Manifold()


def build(
    scene: Scene,
    tol_px: float = DEFAULT_TOLERANCE_PX,
    size: tuple[int, int] | None = None,
    max_slab_radius: float | None = None,
    trees: tuple[csg.Tree, ...] | None = None,
    polys: dict[csg.Node, polyhedra.PlanePolyhedron] | None = None,
) -> MeshScene:
    """manifold3d CSG of the scene (or of ``trees``, default its top-level solids) with
    every primitive tagged by ``as_original()``, and each bounded PLANE-only intersection
    one polyhedron whose faces are tagged by their PLANEs (:func:`polyhedron_manifold`;
    ``polys``: those of ``polyhedra.find(scene, trees)``, found when not given)."""
    import manifold3d as m3

    cam = Camera.from_scene(scene, size)
    out = MeshScene(tessellation=tessellate(scene, tol_px, size))
    leaf_cache = out.leaves
    forest = csg.forest(scene) if trees is None else trees
    polys = polyhedra.find(scene, forest) if polys is None else polys
    out.polyhedra = list(polys.values())

    def leaf(i: int):
        p = scene.primitives[i]
        tess = out.tessellation[i]
        if isinstance(p, Sphere):
            m = m3.Manifold.sphere(p.radius, tess.segments).translate(p.loc)
        elif isinstance(p, Box):
            m = m3.Manifold.cube((1.0, 1.0, 1.0)).transform(primitive_matrix(p))
        elif isinstance(p, (Cone, Cylinder)):
            top = p.radius if isinstance(p, Cylinder) else 0.0
            m = m3.Manifold.cylinder(p.height, p.radius, top, tess.segments).transform(primitive_matrix(p))
        elif isinstance(p, (Ground, Plane)):
            slab = half_space_slab(scene, p, cam, max_slab_radius)
            out.slabs[i] = slab
            m = m3.Manifold.cube((1.0, 1.0, 1.0)).transform(primitive_matrix(p, slab))
        else:
            m = _polygon_prism(p, polygon_thickness(scene))
        m = m.as_original()
        out.original_ids[m.original_id()] = i
        return m

    def make_leaf(node: csg.Leaf):
        if node.index not in leaf_cache:
            leaf_cache[node.index] = leaf(node.index)
        return leaf_cache[node.index]

    shapes = {root: polyhedron_manifold(poly, out.original_ids) for root, poly in polys.items()}
    ops = {"+": lambda a, b: a + b, "*": lambda a, b: a ^ b, "-": lambda a, b: a - b}
    for tree in forest:
        out.solids.append(csg.fold(tree, make_leaf, lambda n, a, b: ops[n.op](a, b), shapes))
    return out


def polyhedron_manifold(poly: polyhedra.PlanePolyhedron, original_ids: dict[int, int]):
    """The polyhedron as a manifold from its exact float64 vertices (empty for an empty
    intersection), one triangle run per face with an original id of its own (``reserve_ids``:
    manifold3d keeps a run's id through the booleans, as ``as_original`` does a primitive's),
    each id entered in ``original_ids`` as its face's PLANE."""
    import manifold3d as m3

    if poly.empty:
        return m3.Manifold()
    tris, owner = poly.triangles()
    starts = np.flatnonzero(np.r_[True, owner[1:] != owner[:-1]])
    first = m3.Manifold.reserve_ids(len(starts))
    ids = np.arange(first, first + len(starts), dtype=np.uint32)
    for oid, i in zip(ids.tolist(), owner[starts].tolist(), strict=True):
        original_ids[oid] = i
    mesh = m3.Mesh64(
        np.ascontiguousarray(poly.vertices, float),
        np.ascontiguousarray(tris, np.uint64),
        run_index=np.r_[starts, len(tris)].astype(np.uint64) * 3,
        run_original_id=ids,
    )
    m = m3.Manifold(mesh)
    if m.status() != m3.Error.NoError:
        raise ValueError(f"the polyhedron of {poly.name} ({len(poly.faces)} faces) is no manifold: {m.status()}")
    return m


@dataclass
class TriangleMesh:
    """Vertices (float64), triangles and the primitive index of every triangle."""

    vertices: np.ndarray
    triangles: np.ndarray
    primitive: np.ndarray

    @property
    def count(self) -> int:
        return len(self.triangles)


def triangles(ms: MeshScene, separate: bool = False) -> TriangleMesh:
    """The union's mesh with each triangle's primitive (from ``run_original_id``), or with
    ``separate`` every top-level solid's own mesh side by side: what a ray caster needs,
    since the reference traces each top-level solid by itself (its nearest surface over
    them). The two differ only for rays inside a solid (found by fuzzing: with the eye inside
    a PLANE's half-space, solids standing in it vanished inside the union)."""
    parts = [_tagged(ms, solid) for solid in ms.solids] if separate else [_tagged(ms, ms.union())]
    if not parts:
        return TriangleMesh(np.zeros((0, 3)), np.zeros((0, 3), np.int64), np.zeros(0, np.int32))
    first = np.cumsum([0] + [len(v) for v, _, _ in parts[:-1]])
    return TriangleMesh(
        np.concatenate([v for v, _, _ in parts]),
        np.concatenate([t + k for (_, t, _), k in zip(parts, first, strict=True)]),
        np.concatenate([p for _, _, p in parts]),
    )


def _tagged(ms: MeshScene, solid) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """One manifold's vertices, triangles and each triangle's primitive."""
    mesh = solid.to_mesh64()
    verts = np.asarray(mesh.vert_properties, float)[:, :3]
    tris = np.asarray(mesh.tri_verts, np.int64).reshape(-1, 3)
    prim = np.full(len(tris), -1, np.int32)
    run_index = np.asarray(mesh.run_index, np.int64) // 3
    for k, oid in enumerate(np.asarray(mesh.run_original_id)):
        prim[run_index[k] : run_index[k + 1]] = ms.original_ids.get(int(oid), -1)
    return verts, tris, prim


def export(mesh: TriangleMesh, path: str | Path, fmt: str | None = None) -> None:
    """Write the mesh as STL, OBJ, GLB or 3MF (trimesh), atomically; GLB and 3MF keep a
    per-primitive face colour."""
    import trimesh

    p = Path(path)
    fmt = (fmt or p.suffix.lstrip(".")).lower()
    if fmt not in EXPORT_FORMATS:
        raise ValueError(f"format '{fmt}', expected one of {', '.join(EXPORT_FORMATS)}")
    tm = trimesh.Trimesh(mesh.vertices, mesh.triangles, process=False)
    if fmt in ("glb", "3mf", "obj"):
        palette = _palette(int(mesh.primitive.max(initial=0)) + 1)
        tm.visual.face_colors = (palette[np.maximum(mesh.primitive, 0)] * 255).astype(np.uint8)
    data = tm.export(file_type=fmt)
    images.write_bytes_atomic(p, data if isinstance(data, bytes) else data.encode())


def _palette(n: int) -> np.ndarray:
    return np.array([(*c, 1.0) for c in palette(n)])


def leaf_meshes(ms: MeshScene) -> dict[int, tuple[np.ndarray, np.ndarray]]:
    """Per tessellated primitive (a sphere, cone or cylinder), its own mesh as built
    (``ms.leaves``, before the CSG: a result's triangles are pieces of these), vertices
    ``(n, 3)`` float64 in scene coordinates and triangles ``(m, 3)``: what a tessellated
    renderer hands the judge, which measures it against the true surface
    (``csgcheck.harness.judge.allowance``)."""
    out = {}
    for i, solid in ms.leaves.items():
        if i >= len(ms.tessellation) or ms.tessellation[i] is None:
            continue
        mesh = solid.to_mesh64()
        out[i] = (
            np.asarray(mesh.vert_properties, float)[:, :3].copy(),
            np.asarray(mesh.tri_verts, np.int64).reshape(-1, 3).copy(),
        )
    return out
