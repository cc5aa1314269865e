"""Issue 44, items 1 and 5: polyhedral solids imported exactly as unions of convex PLANE cells
(``csgcheck.scenes.convex_cells``, ``openscad_meshes``): ``polyhedron()`` in both readings, any
other solid through OpenSCAD's own mesh in the meshed reading, STL/OFF/3MF meshes directly;
POV-Ray's per-face bounds of those cells change no pixel."""

from __future__ import annotations

import subprocess
from pathlib import Path

import numpy as np
import pytest
import trimesh

from csgcheck.harness.cli import main
from csgcheck.harness.renderers import openscad
from csgcheck.scenes import convex_cells, read
from csgcheck.scenes.inside import inside_scene

#: An L-shaped prism (not convex), its faces clockwise seen from outside as OpenSCAD asks.
L_POINTS = [[0, 0, 0], [2, 0, 0], [2, 1, 0], [1, 1, 0], [1, 2, 0], [0, 2, 0]]
L_POINTS = L_POINTS + [[x, y, 1] for x, y, _ in L_POINTS]
L_FACES = [[0, 1, 2, 3, 4, 5], [11, 10, 9, 8, 7, 6]] + [[i, i + 6, (i + 1) % 6 + 6, (i + 1) % 6] for i in range(6)]
CUBE_POINTS = [[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0], [0, 0, 1], [1, 0, 1], [1, 1, 1], [0, 1, 1]]
CUBE_FACES = [[0, 1, 2, 3], [4, 5, 1, 0], [7, 6, 5, 4], [5, 6, 2, 1], [6, 7, 3, 2], [7, 4, 0, 3]]
#: Sampled points per check, and the share of the model's extent within which a point counts
#: as on the surface and is not judged: OpenSCAD writes its meshes (STL, OFF) and the .csg to 6
#: significant digits (docs/openscad-csg-export.md, "Two number formats"), 5e-7 of a coordinate.
SAMPLES = 4000
ON_SURFACE = 2e-5


def _polyhedron(points, faces) -> str:
    return f"polyhedron(points = {points}, faces = {faces});\n"


def _import(tmp_path: Path, source: str, *extra: str, name: str = "model.scad") -> tuple[int, Path]:
    model = tmp_path / name
    model.write_text(source)
    out = tmp_path / (Path(name).stem + ".rt")
    return main(["import", str(model), "-o", str(out), *extra]), out


def _points(lo, hi, n: int = SAMPLES, seed: int = 7) -> np.ndarray:
    lo, hi = np.asarray(lo, float), np.asarray(hi, float)
    pad = 0.1 * (hi - lo)
    return lo - pad + (hi - lo + 2 * pad) * np.random.default_rng(seed).random((n, 3))


def _in_l(p: np.ndarray) -> np.ndarray:
    x, y, z = p.T
    box = (x >= 0) & (y >= 0) & (z >= 0) & (z <= 1)
    return box & (((x <= 2) & (y <= 1)) | ((x <= 1) & (y <= 2)))


def _decided(p: np.ndarray, truth, tol: float) -> np.ndarray:
    """The points whose answer does not change within ``tol`` along each axis (off the surface)."""
    base = truth(p)
    ok = np.ones(len(p), bool)
    for axis in range(3):
        for sign in (-1, 1):
            q = p.copy()
            q[:, axis] += sign * tol
            ok &= truth(q) == base
    return ok


@pytest.mark.parametrize("reading", ["meant", "meshed"])
def test_a_non_convex_polyhedron_is_its_exact_solid_in_both_readings(tmp_path, reading):
    code, out = _import(tmp_path, _polyhedron(L_POINTS, L_FACES), "--reading", reading)
    assert code == 0
    scene = read(out)
    assert {p.kind for p in scene.primitives} == {"PLANE"}
    assert len(scene.primitives) == 12  # two cells of six planes: the L cut once
    p = _points((0, 0, 0), (2, 2, 1))
    off = _decided(p, _in_l, 1e-9)
    assert off.sum() > SAMPLES * 0.9
    assert np.array_equal(inside_scene(scene, p[off]), _in_l(p[off]))


def test_a_convex_polyhedron_is_one_cell_wound_either_way(tmp_path):
    reversed_faces = [f[::-1] for f in CUBE_FACES]
    for faces in (CUBE_FACES, reversed_faces):  # OpenSCAD accepts a mesh turned inside out whole
        code, out = _import(tmp_path, "translate([1, 2, 3]) scale([2, 1, 1]) " + _polyhedron(CUBE_POINTS, faces))
        assert code == 0
        scene = read(out)
        assert len(scene.primitives) == 6 and all(c.op == "*" for c in scene.csg)
        p = _points((1, 2, 3), (3, 3, 4))
        truth = ((p >= (1, 2, 3)) & (p <= (3, 3, 4))).all(axis=1)
        assert np.array_equal(inside_scene(scene, p), truth)


def test_a_face_wound_against_the_others_is_refused_as_openscad_refuses_it(tmp_path, capsys):
    """OpenSCAD 2021.01 says "The given mesh is not closed!" and draws nothing of such a
    polyhedron (src/cgalutils.cc, createNefPolyhedronFromGeometry; measured, convex or not)."""
    faces = [L_FACES[0][::-1]] + L_FACES[1:]
    code, out = _import(tmp_path, "cube(1);\n" + _polyhedron(L_POINTS, faces))
    err = capsys.readouterr().err
    assert code == 2 and not out.exists()
    assert len(err.strip().splitlines()) == 1 and "Traceback" not in err
    assert "polyhedron():" in err and "not closed" in err and "walked twice the same way" in err
    assert "(OpenSCAD's CSG export):2:" in err
    rendered = subprocess.run(
        ["openscad", "-o", str(tmp_path / "x.off"), str(tmp_path / "model.scad")], capture_output=True, text=True
    )
    assert "The given mesh is not closed!" in rendered.stderr  # what the refusal says of OpenSCAD holds


def test_an_open_mesh_is_refused_with_the_edge_that_borders_nothing():
    tris = np.array([f[:3] for f in CUBE_FACES[1:]])  # no bottom face, and the quads' halves missing
    with pytest.raises(convex_cells.MeshError, match="borders no other face"):
        convex_cells.closed_triangles(np.array(CUBE_POINTS, float), tris.tolist())


def test_the_cells_of_a_torus_tile_it_exactly():
    mesh = trimesh.creation.torus(1.0, 0.35, 16, 8)
    verts = np.asarray(mesh.vertices)
    tris = convex_cells.closed_triangles(verts, np.asarray(mesh.faces).tolist())
    cells = convex_cells.convex_cells(verts, tris)
    p = _points(verts.min(axis=0), verts.max(axis=0))
    inside = np.zeros(len(p), bool)
    for cell in cells:
        inside |= (p @ cell.planes[:, :3].T + cell.planes[:, 3] <= 0).all(axis=1)
    truth = trimesh.Trimesh(verts, tris, process=False).contains
    off = _decided(p, truth, 1e-6)
    assert np.array_equal(inside[off], truth(p[off]))
    assert len(cells) < len(tris) // 2  # coplanar halves are one plane, convex runs one cell


#: Models of what only OpenSCAD's mesh holds, each against OpenSCAD's own STL of it.
MESHED = {
    "holed_extrusion": "linear_extrude(height = 2) difference() { square(4, center = true); square(1); }",
    "hull_of_spheres": "hull() { sphere(1, $fn = 12); translate([3, 0, 0]) sphere(0.5, $fn = 10); }",
    "minkowski": "minkowski() { cube([2, 1, 1]); sphere(0.3, $fn = 8); }",
    # a lone primitive's OFF repeats points (its top ring once per face): merged into one vertex
    "scaled_extrusion": "linear_extrude(height = 3, scale = 0.2) square(2, center = true);",
    "turned_extrusion": "difference() { cube(3); rotate([0, 0, 30]) linear_extrude(4, twist = 40, slices = 3) "
    "square([1, 0.5]); }",
}


@pytest.mark.parametrize("case", sorted(MESHED))
def test_a_meshed_subtree_is_openscads_own_solid_at_sampled_points(tmp_path, case):
    code, out = _import(tmp_path, MESHED[case] + "\n", "--reading", "meshed")
    assert code == 0
    _agrees_with_openscad(read(out), tmp_path / "model.scad")


#: Shipped examples (light ones: each OpenSCAD render takes seconds) checked the same way in the
#: reading ``make corpus`` imports them in: a polyhedron as meant; text and an imported DXF meshed.
CORPUS = {"Old/example011.scad": "meant", "Basics/LetterBlock.scad": "meshed", "Old/example008.scad": "meshed"}


@pytest.mark.parametrize("example", sorted(CORPUS))
def test_a_corpus_model_is_openscads_own_solid_at_sampled_points(tmp_path, example):
    model = Path("/usr/share/openscad/examples") / example
    out = tmp_path / "x.rt"
    assert main(["import", str(model), "-o", str(out), "--reading", CORPUS[example]]) == 0
    _agrees_with_openscad(read(out), model)


def _agrees_with_openscad(scene, model: Path) -> None:
    """No sampled point off the surface is inside ``scene`` and outside OpenSCAD's own STL of
    ``model``, or the other way round."""
    verts, tris = openscad.export_mesh(model)
    stl = trimesh.Trimesh(verts, tris, process=True)
    p = _points(verts.min(axis=0), verts.max(axis=0))
    off = _decided(p, stl.contains, ON_SURFACE * float(np.abs(verts).max()))
    assert off.sum() > SAMPLES * 0.8
    disagree = np.flatnonzero(inside_scene(scene, p[off]) != stl.contains(p[off]))
    assert len(disagree) == 0, f"{len(disagree)} of {off.sum()} points disagree, e.g. {p[off][disagree[:3]]}"


def test_as_meant_a_hull_is_one_line_naming_the_meshed_reading(tmp_path, capsys):
    code, out = _import(tmp_path, MESHED["hull_of_spheres"] + "\n")
    err = capsys.readouterr().err
    assert code == 2 and not out.exists() and len(err.strip().splitlines()) == 1
    assert "hull():" in err and "--reading meshed" in err


def test_a_2d_model_is_one_line_in_the_meshed_reading_and_nothing_is_written(tmp_path, capsys):
    code, out = _import(tmp_path, "square(2);\n", "--reading", "meshed")
    err = capsys.readouterr().err
    assert code == 2 and not out.exists() and len(err.strip().splitlines()) == 1 and "Traceback" not in err
    assert "square():" in err and "not a 3D object" in err


def test_stl_off_and_3mf_meshes_import_directly(tmp_path):
    mesh = trimesh.Trimesh(np.array(L_POINTS, float), convex_cells.closed_triangles(np.array(L_POINTS, float), L_FACES))
    p = _points((0, 0, 0), (2, 2, 1))
    off = _decided(p, _in_l, 1e-6)
    for suffix in ("stl", "off", "3mf"):
        path = tmp_path / f"l.{suffix}"
        mesh.export(str(path))
        out = tmp_path / f"l_{suffix}.rt"
        assert main(["import", str(path), "-o", str(out)]) == 0
        scene = read(out)
        assert np.array_equal(inside_scene(scene, p[off]), _in_l(p[off])), suffix


def test_a_mesh_file_that_is_no_solid_is_one_line_and_nothing_is_written(tmp_path, capsys):
    open_box = trimesh.creation.box()
    open_box.faces = open_box.faces[2:]
    path = tmp_path / "open.stl"
    open_box.export(str(path))
    (tmp_path / "junk.off").write_text("OFF\n3 1\n")
    for name in ("open.stl", "junk.off"):
        out = tmp_path / "x.rt"
        assert main(["import", str(tmp_path / name), "-o", str(out)]) == 2
        err = capsys.readouterr().err
        assert not out.exists() and len(err.strip().splitlines()) == 1 and "Traceback" not in err
        assert name in err


def test_pov_bounds_on_the_cells_change_no_pixel(tmp_path):
    """The star prism's cells drawn by POV-Ray with and without their ``bounded_by`` boxes
    (translators/pov.py ``cell_bounds``) are the same picture, ID for ID (boxes on each ``*``
    node of a cell, its faces' box, lost whole faces: that is why only the cells have them)."""
    from csgcheck.translators import pov

    ring = [[(1.5 if i % 2 == 0 else 0.6) * np.cos(np.radians(36 * i)), (1.5 if i % 2 == 0 else 0.6) *
             np.sin(np.radians(36 * i))] for i in range(10)]  # fmt: skip
    points = [[float(x), float(y), z] for z in (0.0, 0.8) for x, y in ring]
    faces = [list(range(9, -1, -1)), list(range(10, 20))] + [
        [i, (i + 1) % 10, (i + 1) % 10 + 10, i + 10] for i in range(10)
    ]
    code, out = _import(tmp_path, "rotate([0, 0, 20]) " + _polyhedron(points, faces))
    assert code == 0
    scene = read(out)
    text = pov.translate(scene, "id").text
    from csgcheck.translators import polyhedra

    assert text.count("bounded_by") == len(polyhedra.find(scene)) > 1  # a box per cell
    pictures = []
    for name, source in (
        ("bounded", text),
        ("unbounded", "\n".join(ln for ln in text.split("\n") if not ln.startswith("bounded_by"))),
    ):
        (tmp_path / f"{name}.pov").write_text(source)
        subprocess.run(
            ["povray", "-D", "+W120", "+H90", "-A", "File_Gamma=1.0", f"+O{name}.png", f"{name}.pov"],
            cwd=tmp_path, capture_output=True, check=True, timeout=120,
        )  # fmt: skip
        from PIL import Image

        pictures.append(np.asarray(Image.open(tmp_path / f"{name}.png")))
    assert (pictures[1].sum(axis=-1) > 0).sum() > 1000  # the star is in the picture
    assert np.array_equal(pictures[0], pictures[1])


def test_an_imported_polyhedron_is_framed_and_compared_with_its_witness(tmp_path, capsys):
    """A polyhedron away from the origin is framed by its cells' vertices (its PLANEs' overlap is
    all of space), and ``compare`` of the imported scene judges it against OpenSCAD's own mesh
    of the model: the witness's allowance for an unbounded PLANE is taken where the model is
    (before: NaN pixels and a traceback)."""
    source = f"translate([30, 40, 5]) scale(10) {_polyhedron(L_POINTS, L_FACES)}"
    code, out = _import(tmp_path, source)
    assert code == 0
    capsys.readouterr()
    assert main(["compare", str(out), "--size", "48x30", "--renderers", "ref,pov"]) == 0
    said = capsys.readouterr()
    assert " agree" in said.out.splitlines()[0] and "Traceback" not in said.err and "Warning" not in said.err
    assert np.mean(_shown(out)) > 0.1  # framed: the model fills a good part of the picture


def _shown(scene_file: Path) -> np.ndarray:
    from csgcheck.reference_renderer import render
    from csgcheck.scenes.request import RenderRequest

    return render(read(scene_file), RenderRequest(size=(48, 30))).ids >= 0
