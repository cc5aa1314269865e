"""Issue 26, second part: OpenSCAD models imported as OpenSCAD meshes them (``csgcheck import
--reading meshed``, ``csgcheck.scenes.openscad_polyhedra``), checked against the real OpenSCAD's own
STL of each primitive: every STL vertex lies on the boundary of the PLANEs' intersection,
every STL triangle lies in one of the PLANEs and every PLANE holds at least 3 STL vertices,
so the PLANEs bound the very solid OpenSCAD renders."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from csgcheck.harness.cli import main
from csgcheck.harness.renderers import openscad
from csgcheck.scenes import csg, openscad_polyhedra, read

#: OpenSCAD's ASCII STL and its .csg both carry 6 significant digits (docs/openscad-csg-export.md,
#: "Two number formats"): a vertex is off by up to 5e-6 of its largest coordinate, and the frame
#: and radii the PLANEs come from by as much again. A plane's distance is allowed twice that.
RELATIVE_TOLERANCE = 2e-5

#: Spheres and cylinders of OpenSCAD programs, each with the fragment count OpenSCAD 2021.01's
#: rule gives it (src/calc.cc:39-46): $fn, $fa/$fs, tiny and large radii, rotations, uneven
#: scales, a shear and mirrors.
CASES = {
    "sphere-defaults": ("sphere(r=10);", "sphere", 30),  # min(360/12, 2 pi 10/2) = 30
    "sphere-floor-of-5": ("sphere(r=1);", "sphere", 5),  # 2 pi / 2 = 3.14, below the floor of 5
    "sphere-fn-odd": ("sphere(r=2, $fn=7);", "sphere", 7),
    "sphere-fn-even": ("sphere(r=3, $fn=8);", "sphere", 8),
    "sphere-fn-truncated": ("sphere(r=1, $fn=7.5);", "sphere", 7),
    "sphere-fn-infinite": ("sphere(r=2, $fn=1/0);", "sphere", 3),  # the .csg says $fn = inf
    "sphere-fa-fs": ("sphere(r=5, $fa=5, $fs=1);", "sphere", 32),  # min(72, 31.4) -> 32
    "sphere-below-grid-fine": ("sphere(r=1e-7, $fn=40);", "sphere", 3),  # r < 2^-20: 3 whatever $fn says
    "sphere-tiny": ("sphere(r=0.001);", "sphere", 5),
    "sphere-large": ("translate([300, -200, 100]) sphere(r=5000, $fa=6, $fs=1);", "sphere", 60),
    "sphere-turned-uneven": ("rotate([30, 45, 60]) scale([1, 2, 0.5]) sphere(r=4, $fn=20);", "sphere", 20),
    "sphere-sheared": (
        "multmatrix([[1, 0.4, 0, 1], [0, 1, 0.3, 2], [0, 0, 1, 3], [0, 0, 0, 1]]) sphere(r=2, $fn=11);",
        "sphere",
        11,
    ),
    "sphere-mirrored": ("mirror([1, 2, 3]) translate([5, 0, 0]) scale([2, 1, 1]) sphere(r=1.5, $fn=9);", "sphere", 9),
    "cylinder-default": ("cylinder(h=5, r=2);", "cylinder", 7),  # 2 pi 2 / 2 = 6.28 -> 7
    "cylinder-prism-centred": ("cylinder(h=3, r=1, $fn=3, center=true);", "cylinder", 3),
    "cylinder-fn-2": ("rotate([0, 90, 0]) cylinder(h=2, r=3, $fn=2);", "cylinder", 3),
    "cylinder-tiny": ("cylinder(h=0.001, r=0.0005, $fn=12);", "cylinder", 12),
    "cylinder-large": ("translate([300, -200, 100]) cylinder(h=3000, r=2000, $fa=4, $fs=50);", "cylinder", 90),
    "cone": ("cylinder(h=4, r1=2, r2=0, $fn=16);", "cone", 16),
    "cone-upside-down": ("rotate([10, 20, 30]) cylinder(h=4, r1=0, r2=3, $fa=10, $fs=0.5);", "cone", 36),
    "frustum-turned-uneven": (
        "rotate([20, -35, 50]) scale([1, 3, 0.2]) cylinder(h=2, r1=3, r2=1, $fn=24);",
        "cylinder",
        24,
    ),
    "frustum-mirrored": ("mirror([0, 0, 1]) cylinder(h=2, r1=1, r2=2.5, $fn=10, center=true);", "cylinder", 10),
    "cylinder-mirrored-sheared": (
        "mirror([1, 0, 0]) multmatrix([[1, 0, 0.5, 0], [0, 1, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]]) "
        "cylinder(h=3, r=1, $fn=13);",
        "cylinder",
        13,
    ),
}


def _stl(source: str) -> tuple[np.ndarray, np.ndarray]:
    """OpenSCAD's own ASCII STL of ``source``: its distinct vertices and its triangles (as
    indices into them)."""
    data, _, _ = openscad.run_openscad(source, "out.stl")
    rows = [line.split()[1:] for line in data.decode().splitlines() if line.strip().startswith("vertex")]
    verts, index = np.unique(np.array(rows, dtype=float), axis=0, return_inverse=True)
    return verts, index.reshape(-1, 3)


def _meshed_planes(tmp_path: Path, source: str) -> np.ndarray:
    """The ``(P, 4)`` PLANEs ``csgcheck import --reading meshed`` writes for ``source`` (read
    back from the ``.rt``), which must be all its primitives, joined by ``*`` into one solid."""
    model, out = tmp_path / "model.scad", tmp_path / "model.rt"
    model.write_text(source + "\n")
    assert main(["import", str(model), "-o", str(out), "--reading", "meshed"]) == 0
    scene = read(out)
    assert {p.kind for p in scene.primitives} == {"PLANE"}
    assert {line.op for line in scene.csg} == {"*"} and len(csg.forest(scene)) == 1
    return np.array([p.coef for p in scene.primitives])


def _misfit(planes: np.ndarray, verts: np.ndarray, tris: np.ndarray) -> list[str]:
    """What keeps ``planes`` from bounding the solid whose boundary is the triangles ``tris``
    of ``verts`` (empty: nothing). Within the tolerance: every vertex on the boundary of the
    planes' intersection (inside every plane, on one at least), every triangle in one plane
    (so the mesh's surface lies in the planes' boundary: with the first, the same convex
    solid) and every plane holding 3 vertices (none of them superfluous)."""
    tol = RELATIVE_TOLERANCE * float(np.abs(verts).max())
    normals = planes[:, :3] / np.linalg.norm(planes[:, :3], axis=1, keepdims=True)
    dist = verts @ normals.T + (planes[:, 3] / np.linalg.norm(planes[:, :3], axis=1))[None, :]
    worst = dist.max(axis=1)
    on = np.abs(dist) <= tol
    off_planes = ~np.any(on[tris[:, 0]] & on[tris[:, 1]] & on[tris[:, 2]], axis=1)
    lonely = on.sum(axis=0) < 3
    problems = []
    if worst.max() > tol:
        problems.append(f"a vertex {worst.max():.3g} outside a plane (tolerance {tol:.3g})")
    if worst.min() < -tol:
        problems.append(f"a vertex {-worst.min():.3g} inside every plane (tolerance {tol:.3g})")
    if off_planes.any():
        problems.append(f"{off_planes.sum()} of {len(tris)} triangles in no plane")
    if lonely.any():
        problems.append(f"{lonely.sum()} of {len(planes)} planes hold fewer than 3 vertices")
    return problems


@pytest.mark.parametrize("case", sorted(CASES))
def test_the_planes_bound_the_very_solid_openscad_meshes(tmp_path, case):
    source, kind, n = CASES[case]
    verts, tris = _stl(source)
    planes = _meshed_planes(tmp_path, source)
    assert _misfit(planes, verts, tris) == []
    # OpenSCAD's vertex and face counts for n fragments (primitives.cc:411-536)
    vertices = {"sphere": n * ((n + 1) // 2), "cylinder": 2 * n, "cone": n + 1}[kind]
    faces = {"sphere": n * ((n + 1) // 2 - 1) + 2, "cylinder": n + 2, "cone": n + 1}[kind]
    assert (len(verts), len(planes)) == (vertices, faces)


@pytest.mark.parametrize(
    "source, kind, n", [("sphere(r=10);", "sphere", 30), ("cylinder(h=4, r1=2, r2=0, $fn=16);", "cone", 16)]
)
def test_the_check_tells_a_fragment_too_many_a_ring_too_many_or_a_half_step_turn(source, kind, n):
    """The check has teeth at the tolerance used: the planes of the same sphere or cone with
    one fragment more, one ring more, or turned half a fragment about its axis, do not pass."""
    verts, tris = _stl(source)
    assert _misfit(_planes(kind, n), verts, tris) == []
    assert _misfit(_planes(kind, n + 1), verts, tris)
    assert _misfit(_planes(kind, n, turn=math.pi / n), verts, tris)
    if kind == "sphere":
        assert _misfit(_planes(kind, n, rings=(n + 1) // 2 + 1), verts, tris)


def _planes(kind: str, n: int, turn: float = 0.0, rings: int | None = None) -> np.ndarray:
    """The face planes of ``sphere(r=10)`` or ``cylinder(h=4, r1=2, r2=0)`` with ``n``
    fragments (and ``rings`` rings), turned by ``turn`` radians about z."""
    if kind == "sphere":
        poly = openscad_polyhedra.sphere(10.0, n) if rings is None else _sphere_rings(10.0, n, rings)
    else:
        poly = openscad_polyhedra.cylinder(4.0, 2.0, 0.0, False, n)
    c, s = math.cos(turn), math.sin(turn)
    rz = np.array([[c, -s, 0, 0], [s, c, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1.0]])
    return openscad_polyhedra.face_planes(openscad_polyhedra.transformed(poly, rz))


def _sphere_rings(r: float, n: int, rings: int) -> openscad_polyhedra.Polyhedron:
    """A sphere of ``n`` fragments with ``rings`` rings (not OpenSCAD's count)."""
    verts = []
    for i in range(rings):
        phi = math.radians(180.0 * (i + 0.5) / rings)
        ring = openscad_polyhedra.circle(r * math.sin(phi), n)
        verts.append(np.column_stack([ring, np.full(n, r * math.cos(phi))]))
    faces = [tuple(range(n))]
    faces += [
        (i * n + j, i * n + (j + 1) % n, (i + 1) * n + (j + 1) % n, (i + 1) * n + j)
        for i in range(rings - 1)
        for j in range(n)
    ]
    faces.append(tuple((rings - 1) * n + j for j in range(n)))
    return openscad_polyhedra.Polyhedron(np.concatenate(verts), tuple(faces))


UNEVEN = "difference() {\n  cube(4, center=true);\n  scale([1, 2, 0.5]) sphere(r=2.5, $fn=24);\n}\n"


def test_an_unevenly_scaled_sphere_imports_meshed_and_is_refused_as_meant(tmp_path, capsys):
    model = tmp_path / "uneven.scad"
    model.write_text(UNEVEN)
    meant, meshed = tmp_path / "meant.rt", tmp_path / "meshed.rt"
    assert main(["import", str(model), "-o", str(meant)]) == 2
    err = capsys.readouterr().err
    assert not meant.exists() and len(err.strip().splitlines()) == 1 and "Traceback" not in err
    assert "sphere():" in err and "the meshed reading takes it" in err
    assert "(OpenSCAD's CSG export):4:" in err  # its line, under difference and multmatrix
    assert main(["import", str(model), "-o", str(meshed), "--reading", "meshed"]) == 0
    assert "as OpenSCAD meshes them" in meshed.read_text().splitlines()[0]
    scene = read(meshed)
    kinds = [p.kind for p in scene.primitives]
    faces = openscad_polyhedra.face_count("sphere", 24)
    assert kinds == ["BOX"] + ["PLANE"] * faces  # the cube stays a BOX
    (tree,) = csg.forest(scene)
    assert tree.op == "-" and _depth(tree.right) <= math.ceil(math.log2(faces))  # a balanced tree, not a chain


def _depth(tree) -> int:
    return 0 if getattr(tree, "op", None) is None else 1 + max(_depth(tree.left), _depth(tree.right))


def test_the_meant_reading_says_so_in_its_header_and_keeps_its_quadrics(tmp_path):
    model, out = tmp_path / "round.scad", tmp_path / "round.rt"
    model.write_text("sphere(r=2); translate([5, 0, 0]) cylinder(h=2, r=1);\n")
    assert main(["import", str(model), "-o", str(out), "--reading", "meant"]) == 0
    assert out.read_text().splitlines()[0].endswith("its primitives as meant")
    assert [p.kind for p in read(out).primitives] == ["SPHERE", "CYLINDER"]


def test_a_sphere_of_too_many_faces_is_one_line(tmp_path, capsys):
    model, out = tmp_path / "fine.scad", tmp_path / "fine.rt"
    model.write_text("sphere(r=1, $fn=1000);\n")
    assert main(["import", str(model), "-o", str(out), "--reading", "meshed"]) == 2
    err = capsys.readouterr().err
    assert not out.exists() and len(err.strip().splitlines()) == 1 and "1000 fragments" in err


@pytest.mark.parametrize(
    "r, fn, fs, fa, n",
    [(1.0, 7.5, 2, 12, 7), (1.0, 2, 2, 12, 3), (1.0, -3, 2, 12, 5), (1e-7, 50, 2, 12, 3), (1.0, math.inf, 2, 12, 3)],
)
def test_the_fragment_rule_is_openscads(r, fn, fs, fa, n):
    """docs/openscad-csg-export.md 1a, as confirmed there against OpenSCAD's STL."""
    assert openscad_polyhedra.fragments(r, fn, fs, fa) == n
