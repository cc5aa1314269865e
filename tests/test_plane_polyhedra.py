"""A bounded intersection of PLANEs (what ``csgcheck import --reading meshed`` makes of every
OpenSCAD sphere and cylinder) is written as that exact convex polyhedron by the OpenSCAD and
mesh translators (``csgcheck.translators.polyhedra``), not as one finite slab per PLANE: its vertices
are OpenSCAD's own mesh's, every PLANE holds a face, no slab is listed for the judge, and the
real OpenSCAD's preview and the Embree cast of the mesh then agree with the reference, where
the slabs put the eye inside them and OpenSCAD drew a blank picture."""

from __future__ import annotations

import dataclasses
import json
import re

import numpy as np
import pytest
from scipy.spatial import ConvexHull, cKDTree

from csgcheck.harness.judge.compare import compare
from csgcheck.harness.judge.flags import Verdict
from csgcheck.harness.renderers import openscad_limits
from csgcheck.scenes import openscad_csg, openscad_polyhedra
from csgcheck.scenes.model import Box, CsgLine, Ground, Material, Plane
from csgcheck.scenes.openscad_csg import Reading
from csgcheck.scenes.request import RenderRequest
from csgcheck.translators import mesh, polyhedra, scad

#: Vertices and planes agree to this share of the polyhedron's largest coordinate: they are
#: solved in float64 from planes that are themselves float64 (measured: 2e-15 of it).
RELATIVE_TOLERANCE = 1e-11


def _rotation(rx: float, ry: float, rz: float) -> np.ndarray:
    cx, sx, cy, sy, cz, sz = (f(np.radians(a)) for a in (rx, ry, rz) for f in (np.cos, np.sin))
    x = np.array([[1, 0, 0], [0, cx, -sx], [0, sx, cx]])
    y = np.array([[cy, 0, sy], [0, 1, 0], [-sy, 0, cy]])
    z = np.array([[cz, -sz, 0], [sz, cz, 0], [0, 0, 1]])
    return z @ y @ x


def _frame(linear: np.ndarray, shift=(0.0, 0.0, 0.0)) -> np.ndarray:
    m = np.eye(4)
    m[:3, :3], m[:3, 3] = linear, shift
    return m


#: OpenSCAD's meshes of a sphere, cylinder, cone and frustum (csgcheck.scenes.openscad_polyhedra) under
#: a rotation, an uneven scale and a mirror.
SHAPES = {
    "sphere-turned-uneven": (
        openscad_polyhedra.sphere(4.0, 20),
        _frame(_rotation(30, 45, 60) @ np.diag([1.0, 2.0, 0.5]), (3, -1, 2)),
    ),
    "cylinder-mirrored": (
        openscad_polyhedra.cylinder(3.0, 1.0, 1.0, True, 13),
        _frame(np.diag([-1.0, 1.0, 1.0]) @ _rotation(0, 90, 0), (-4, 0, 0)),
    ),
    "cone-turned": (openscad_polyhedra.cylinder(4.0, 2.0, 0.0, False, 16), _frame(_rotation(10, 20, 30))),
    "frustum-uneven-mirrored": (
        openscad_polyhedra.cylinder(2.0, 3.0, 1.0, False, 24),
        _frame(np.diag([1.0, 1.0, -1.0]) @ _rotation(20, -35, 50) @ np.diag([1.0, 3.0, 0.2]), (1e3, 0, 0)),
    ),
}

MATERIAL = Material("M1", "DUZ", (0.2, 0.2, 0.2), (0.7, 0.5, 0.3), (0.2, 0.2, 0.2), 20.0)


def _planes_scene(parts: list[np.ndarray], name: str = "polyhedra", extra=()):
    """A scene of the PLANEs ``parts`` (each ``(F, 4)``), each part's joined by ``*`` in a
    chain, the parts and the primitives ``extra`` side by side, framed as an import is."""
    prims, lines = [], []
    for k, planes in enumerate(parts):
        names = []
        for c in planes:
            names.append(f"F{len(prims) + 1}")
            prims.append(Plane(tuple(float(x) for x in c), "M1", names[-1]))
        acc, klass = names[0], "P"
        for n in names[1:]:
            result = f"C{k}_{len(lines) + 1}"
            lines.append(CsgLine(acc, klass, n, "P", "*", result))
            acc, klass = result, "C"
    prims += list(extra)
    return openscad_csg.framed(tuple(prims), tuple(lines), (MATERIAL,), name, _vertices(parts))


def _vertices(parts):
    out = []
    for planes in parts:
        solved = polyhedra.convex_polyhedron(planes)
        if solved is not None and len(solved[0]):
            out.append(solved[0])
    return out


def _world(shape: str):
    poly, frame = SHAPES[shape]
    world = openscad_polyhedra.transformed(poly, frame)
    return world, openscad_polyhedra.face_planes(world)


def _emitted(text: str) -> list[tuple[np.ndarray, list[list[int]]]]:
    """Every polyhedron of PLANEs of an OpenSCAD program, read back (not the lamps' spheres)."""
    found = re.findall(r": a polyhedron\npolyhedron\(points=(\[.*?\]), faces=(\[.*?\])\);", text)
    return [(np.array(json.loads(p), float).reshape(-1, 3), json.loads(f)) for p, f in found]


@pytest.mark.parametrize("shape", SHAPES)
def test_the_emitted_polyhedron_is_openscads_mesh_with_a_face_on_every_plane(shape):
    """(1) The OpenSCAD program writes the PLANEs as one ``polyhedron()`` whose vertices are
    the mesh's (each on at least three planes and inside all), each face lies in one plane,
    clockwise seen from outside as OpenSCAD wants it, and every PLANE holds a face; the
    manifold is the same solid with each face tagged by its PLANE; no PLANE has a slab."""
    world, planes = _world(shape)
    s = _planes_scene([planes], shape)
    tol = RELATIVE_TOLERANCE * float(np.abs(world.vertices).max())
    (poly,) = polyhedra.find(s).values()
    assert sorted(poly.face_plane.tolist()) == list(range(len(planes)))  # every PLANE holds one face
    tr = scad.translate(s, size=(160, 120))
    assert tr.slabs == {} and tr.slots == 1
    (points, faces), *rest = _emitted(tr.text)
    assert not rest and "cube(1)" not in tr.text
    # the vertices are OpenSCAD's mesh's vertices, no more and no fewer
    assert len(points) == len(world.vertices)
    assert cKDTree(world.vertices).query(points)[0].max() <= tol
    assert cKDTree(points).query(world.vertices)[0].max() <= tol
    height = points @ planes[:, :3].T + planes[:, 3]  # (V, F): <= 0 inside
    assert height.max() <= tol
    assert ((np.abs(height) <= tol).sum(axis=1) >= 3).all()  # each vertex on at least three planes
    for face, row in zip(faces, poly.face_plane, strict=True):
        assert np.abs(height[face, row]).max() <= tol
        p = points[face]
        newell = np.cross(p, np.roll(p, -1, axis=0)).sum(axis=0)
        assert newell @ planes[row, :3] < 0  # clockwise seen from outside: OpenSCAD's order
    # the mesh: one manifold of the same volume, every triangle in the PLANE it names
    ms = mesh.build(s, size=(160, 120))
    assert ms.slabs == {} and ms.solids[0].status().name == "NoError"
    assert ms.solids[0].volume() == pytest.approx(ConvexHull(world.vertices).volume, rel=1e-9)
    tm = mesh.triangles(ms)
    assert set(tm.primitive.tolist()) == set(range(len(planes)))
    corners = tm.vertices[tm.triangles]  # (T, 3, 3)
    off = np.einsum("tki,ti->tk", corners, planes[tm.primitive, :3]) + planes[tm.primitive, 3][:, None]
    assert np.abs(off).max() <= 1e3 * tol  # manifold3d's own arithmetic on the vertices


def test_thousands_of_planes_and_nearly_parallel_ones():
    """A sphere of 100 fragments (4902 PLANEs, as Basics/logo's) is one polyhedron of its
    5000 vertices; a cube with a PLANE 1e-7 off parallel to a face keeps a valid polyhedron
    inside every plane; an empty intersection has no vertex and writes OpenSCAD's empty
    solid; an unbounded one (a prism open along its axis) is no polyhedron."""
    big = openscad_polyhedra.sphere(25.0, 100)
    planes = openscad_polyhedra.face_planes(big)
    vertices, faces, rows = polyhedra.convex_polyhedron(planes)
    assert len(planes) == 4902 and len(faces) == 4902 and len(vertices) == 5000
    assert cKDTree(big.vertices).query(vertices)[0].max() <= RELATIVE_TOLERANCE * 25
    cube = np.array([[1, 0, 0, -1], [-1, 0, 0, 0], [0, 1, 0, -1], [0, -1, 0, 0], [0, 0, 1, -1], [0, 0, -1, 0]], float)
    tilt = np.array([[np.cos(1e-7), 0, np.sin(1e-7), 0]])
    tilt[0, 3] = -tilt[0, 2] * 0.5 - np.cos(1e-7) * 1.0  # through the face x = 1 at z = 0.5
    vertices, faces, rows = polyhedra.convex_polyhedron(np.concatenate([cube, tilt]))
    assert (vertices @ np.concatenate([cube, tilt])[:, :3].T + np.concatenate([cube, tilt])[:, 3]).max() <= 1e-12
    m = mesh.polyhedron_manifold(
        polyhedra.PlanePolyhedron(None, tuple(range(7)), vertices, faces, np.array(rows)),
        {},  # type: ignore[arg-type]
    )
    assert m.status().name == "NoError" and m.volume() == pytest.approx(1.0 - 1.25e-8, abs=1e-12)
    empty = np.concatenate([cube, [[-1, 0, 0, 2.0]]])  # x >= 2 as well
    assert len(polyhedra.convex_polyhedron(empty)[0]) == 0
    assert polyhedra.convex_polyhedron(cube[2:]) is None  # open along x
    s = _planes_scene([empty], "empty", extra=[Box((3.0, 0, 0), (1.0, 0, 0), (0, 1.0, 0), (0, 0, 1.0), "M1", "B1")])
    tr = scad.translate(s, size=(160, 120))
    assert ": a polyhedron\npolyhedron(points=[], faces=[]);" in tr.text and tr.slabs == {}
    assert mesh.build(s, size=(160, 120)).solids[0].is_empty()


def test_unbounded_and_mixed_intersections_keep_their_slabs():
    """Only a subtree of PLANEs (and the GROUND) joined by ``*`` alone qualifies: a frustum
    as meant (its CONE ``*`` one PLANE), the ground under a scene and a PLANE-only prism
    open along its axis keep their slabs, in both translations."""
    frustum = openscad_csg.read_text("cylinder($fn = 0, $fa = 12, $fs = 2, h = 4, r1 = 3, r2 = 1, center = false);")
    assert [p.kind for p in frustum.primitives] == ["CONE", "PLANE"]
    assert polyhedra.find(frustum) == {}
    assert set(scad.translate(frustum, size=(160, 120)).slabs) == {1} == set(mesh.build(frustum).slabs)
    _, planes = _world("sphere-turned-uneven")
    prism = np.array([[1, 0, 0, -1], [-1, 0, 0, -1], [0, 1, 0, -1], [0, -1, 0, -1]], float)
    s = _planes_scene([planes, prism], "mixed")
    s = dataclasses.replace(s, primitives=(*s.primitives, Ground("M1", "G")))
    tr = scad.translate(s, size=(160, 120))
    n = len(planes)
    assert set(tr.slabs) == set(range(n, n + 5)) == set(mesh.build(s, size=(160, 120)).slabs)
    assert len(_emitted(tr.text)) == 1


#: A model of OpenSCAD's CSG export (``openscad -o model.csg``) with the four shapes: a sphere
#: carved out of a cube, a turned, unevenly scaled cylinder intersected with a cube, a
#: mirrored frustum and a turned cone; read as OpenSCAD meshes it, each is a polyhedron of PLANEs.
MODEL = """
difference() {
    cube(size = [15, 15, 15], center = true);
    sphere($fn = 0, $fa = 12, $fs = 2, r = 10);
}
multmatrix([[1, 0, 0, 24], [0, 1, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]]) {
    intersection() {
        cube(size = [12, 12, 12], center = true);
        multmatrix([[0.8, -0.9, 0, 0], [0.6, 1.2, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]]) {
            cylinder($fn = 20, $fa = 12, $fs = 2, h = 16, r1 = 5, r2 = 5, center = true);
        }
    }
}
multmatrix([[-1, 0, 0, -24], [0, 1, 0, 0], [0, 0, 1, -6], [0, 0, 0, 1]]) {
    cylinder($fn = 24, $fa = 12, $fs = 2, h = 12, r1 = 7, r2 = 2, center = false);
}
multmatrix([[0.9397, 0, 0.342, 0], [0, 1, 0, -22], [-0.342, 0, 0.9397, -6], [0, 0, 0, 1]]) {
    cylinder($fn = 16, $fa = 12, $fs = 2, h = 12, r1 = 6, r2 = 0, center = false);
}
"""

#: ID agreement with the reference each renderer must reach (measured 99.99 % for OpenSCAD,
#: 100 % for the mesh; the slabs gave OpenSCAD a blank picture, 87 % "agreement" on background).
AGREEMENT = 0.998


@pytest.fixture(scope="module")
def meshed_model():
    s = openscad_csg.read_text(MODEL, "model.csg", "model", Reading.MESHED)
    cmp = compare(s, RenderRequest(size=(200, 150)), ["ref", "scad", "mesh"])
    return s, cmp


def test_the_model_is_polyhedra_of_planes(meshed_model):
    s, _ = meshed_model
    polys = list(polyhedra.find(s).values())
    assert len(polys) == 4 and [p.subtracted for p in polys] == [True, False, False, False]
    assert polyhedra.polyhedron_planes(polys) == {i for i, p in enumerate(s.primitives) if p.kind == "PLANE"}
    assert openscad_limits.solids_around_eye(s, polys) == []
    # the eye at the carved sphere's centre: inside the cube and that polyhedron, not "inside" its PLANEs
    inside = dataclasses.replace(s, observer=dataclasses.replace(s.observer, obspos=(0.0, 0.0, 0.0)))
    around = openscad_limits.solids_around_eye(inside, polys)
    assert around == ["B1", f"{polys[0].name} (a polyhedron of {len(polys[0].faces)} PLANEs)"], around


@pytest.mark.parametrize("name", ["scad", "mesh"])
def test_openscad_and_the_mesh_agree_with_the_reference_on_the_polyhedra(meshed_model, name):
    """(2), (3) The real OpenSCAD's preview and the Embree cast of the mesh name the
    reference's primitives, each PLANE's face too, on all but the edges: not blank, the
    verdict agree or explained, no prediction of the eye inside a solid, no slab reported."""
    s, cmp = meshed_model
    assert not cmp.failures, cmp.failures
    out, ref = cmp.outputs[name], cmp.ref
    c = cmp.classification[name]
    assert c.agreement >= AGREEMENT, c.agreement
    shown = ref.ids >= 0
    assert shown.mean() > 0.05 and ((out.ids >= 0) == shown).mean() >= AGREEMENT  # not blank: the solids drawn
    faces = {int(i) for i in np.unique(ref.ids[shown]) if s.primitives[i].kind == "PLANE"}
    assert len(faces) > 50 and (out.ids[shown] == ref.ids[shown]).mean() >= AGREEMENT  # the faces named
    own = [f for f in cmp.flags if f.renderer == name]
    assert all(f.verdict is Verdict.EXPLAINED for f in own), [f.to_json() for f in own]  # agree or explained
    assert not [p for p in cmp.predictions if p.renderer == name and p.share > 0.5]
    assert not [p for p in cmp.predictions if p.limit is openscad_limits.ScadLimit.SCAD_EYE_INSIDE]
    assert out.slabs == {} and not set(out.deviation) & polyhedra.polyhedron_planes(polyhedra.find(s).values())
