"""Issue 26, first part: OpenSCAD models imported as meant (``csgcheck import``,
``csgcheck.scenes.openscad_csg``), through the real OpenSCAD's CSG export."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from csgcheck.harness.cli import main
from csgcheck.scenes import csg, openscad_csg, read
from csgcheck.scenes.errors import SceneError
from csgcheck.scenes.inside import inside_scene

EXAMPLES = Path("/usr/share/openscad/examples")
#: The shipped examples whose CSG export holds only what .RT holds (docs/openscad-csg-export.md,
#: section 5: every example exported by OpenSCAD 2021.01 and its node names listed).
CSG_ONLY = (
    "Advanced/assert.scad",
    "Basics/CSG-modules.scad",
    "Basics/CSG.scad",
    "Basics/logo.scad",
    "Functions/functions.scad",
    "Old/example001.scad",
    "Old/example002.scad",
    "Old/example003.scad",
    "Old/example004.scad",
    "Old/example005.scad",
    "Old/example014.scad",
    "Old/example018.scad",
    "Old/example019.scad",
    "Old/example022.scad",
    "Old/example024.scad",
)


def _import(tmp_path: Path, source: str, name: str = "model.scad") -> tuple[int, Path]:
    model = tmp_path / name
    model.write_text(source)
    out = tmp_path / "model.rt"
    return main(["import", str(model), "-o", str(out)]), out


@pytest.mark.parametrize("example", CSG_ONLY)
def test_every_csg_only_example_imports_and_reads_back(tmp_path, example):
    out = tmp_path / "x.rt"
    assert main(["import", str(EXAMPLES / example), "-o", str(out)]) == 0
    scene = read(out)
    assert scene.primitives and len(scene.materials) >= 1
    assert len(csg.forest(scene)) == 1  # one solid: the model's union


def test_example001_is_a_sphere_less_three_cylinders(tmp_path):
    out = tmp_path / "e1.rt"
    assert main(["import", str(EXAMPLES / "Old/example001.scad"), "-o", str(out)]) == 0
    s = read(out)
    kinds = [p.kind for p in s.primitives]
    assert kinds == ["SPHERE", "CYLINDER", "CYLINDER", "CYLINDER"]
    assert s.primitives[0].radius == 25.0 and s.primitives[0].loc == (0.0, 0.0, 0.0)
    axes = sorted(tuple(abs(round(c, 6)) for c in p.axis) for p in s.primitives[1:])
    assert axes == [(0.0, 0.0, 1.0), (0.0, 1.0, 0.0), (1.0, 0.0, 0.0)]
    assert all(p.radius == 12.5 and p.height == 62.5 for p in s.primitives[1:])
    assert [line.op for line in s.csg] == ["-", "-", "-"]


def _points(n: int = 20000, half: float = 3.0) -> np.ndarray:
    return np.random.default_rng(26).uniform(-half, half, (n, 3))


def _frame() -> np.ndarray:
    """An affine frame of its own: a rotation about a tilted axis, a shear, an offset."""
    a = math.radians(37.0)
    rot = np.array([[math.cos(a), -math.sin(a), 0.0], [math.sin(a), math.cos(a), 0.0], [0.0, 0.0, 1.0]])
    tilt = np.array([[1.0, 0.0, 0.0], [0.0, math.cos(0.4), -math.sin(0.4)], [0.0, math.sin(0.4), math.cos(0.4)]])
    return rot @ tilt


def _multmatrix(lin: np.ndarray, t) -> str:
    rows = [[*lin[i], t[i]] for i in range(3)] + [[0, 0, 0, 1]]
    return "multmatrix([" + ", ".join("[" + ", ".join(f"{x:.17g}" for x in r) + "]" for r in rows) + "])"


def test_a_sheared_cube_is_the_box_with_the_same_points(tmp_path):
    lin = _frame() @ np.array([[1.0, 0.3, 0.0], [0.0, 1.0, 0.2], [0.0, 0.0, 0.7]])
    t = (0.3, -0.2, 0.1)
    scene = openscad_csg.read_text(f"{_multmatrix(lin, t)} {{ cube(size = [2, 1.5, 3], center = true); }}")
    pts = _points()
    local = np.linalg.solve(lin, (pts - np.array(t)).T).T
    expected = np.all(np.abs(local) <= np.array([1.0, 0.75, 1.5]), axis=1)
    assert expected.sum() > 300
    assert np.array_equal(inside_scene(scene, pts), expected)


@pytest.mark.parametrize("r1, r2", [(1.2, 1.2), (1.5, 0.5), (0.4, 1.6), (1.0, 0.0)])
def test_a_turned_cylinder_cone_or_frustum_holds_the_same_points(r1, r2):
    lin, t, h = 1.3 * _frame(), np.array([0.2, 0.1, -0.3]), 2.0
    args = f"$fn = 0, $fa = 12, $fs = 2, h = {h}, r1 = {r1}, r2 = {r2}, center = true"
    text = f"{_multmatrix(lin, t)} {{ cylinder({args}); }}"
    scene = openscad_csg.read_text(text)
    pts = _points()
    local = np.linalg.solve(lin, (pts - t).T).T
    z = local[:, 2]
    radius = r1 + (r2 - r1) * (z + h / 2) / h
    expected = (np.abs(z) <= h / 2) & (np.hypot(local[:, 0], local[:, 1]) <= radius)
    got = inside_scene(scene, pts)
    assert expected.sum() > 300
    # points within rounding of the surface may go either way; no other point may
    assert np.count_nonzero(got != expected) <= 2


def test_a_uniformly_scaled_turned_sphere_is_a_sphere():
    lin = 2.5 * _frame()
    scene = openscad_csg.read_text(f"{_multmatrix(lin, (1, 2, 3))} {{ sphere($fn = 0, $fa = 12, $fs = 2, r = 0.8); }}")
    (p,) = scene.primitives
    assert p.kind == "SPHERE" and p.radius == pytest.approx(2.0, rel=1e-12)
    assert p.loc == (1.0, 2.0, 3.0)


def test_colours_become_materials_and_difference_keeps_its_first_operand():
    text = """difference() {
	color([1, 0, 0, 1]) {
		cube(size = [2, 2, 2], center = true);
	}
	color([0, 0, 1, 1]) {
		sphere($fn = 0, $fa = 12, $fs = 2, r = 1.2);
	}
	%cube(size = [9, 9, 9], center = true);
}
"""
    scene = openscad_csg.read_text(text)
    assert [p.kind for p in scene.primitives] == ["BOX", "SPHERE"]  # the % subtree is left out
    assert [(line.left, line.op, line.right) for line in scene.csg] == [("B1", "-", "S2")]
    red, blue = (scene.material(p.matl) for p in scene.primitives)
    assert red.difrfl[0] > 0 and red.difrfl[2] == 0 and blue.difrfl[2] > 0 and blue.difrfl[0] == 0


NOT_RT = {
    "linear_extrude": "linear_extrude(height=2) square(1);",
    "rotate_extrude": "rotate_extrude() translate([2,0]) circle(1);",
    "hull": "hull() { cube(1); translate([3,0,0]) sphere(1); }",
    "minkowski": "minkowski() { cube(1); sphere(0.2); }",
    "text": 'linear_extrude(1) text("A");',
    "sphere": "scale([1, 2, 1]) sphere(3);",
    "cylinder": "multmatrix([[1, 0.5, 0, 0], [0, 1, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]]) cylinder(h=2, r=1);",
}


@pytest.mark.parametrize("node", sorted(NOT_RT))
def test_a_node_rt_cannot_hold_is_one_line_naming_it_and_nothing_is_written(tmp_path, capsys, node):
    code, out = _import(tmp_path, f"cube(1);\n{NOT_RT[node]}\n")
    err = capsys.readouterr().err
    assert code == 2 and not out.exists()
    assert len(err.strip().splitlines()) == 1 and "Traceback" not in err
    assert f"{node}():" in err or (node == "text" and "linear_extrude():" in err)
    line = 3 if node in ("sphere", "cylinder") else 2  # its line in the .csg (those two: under a multmatrix)
    assert f"(OpenSCAD's CSG export):{line}:" in err


def test_a_model_openscad_refuses_is_one_line_with_openscads_words(tmp_path, capsys):
    code, out = _import(tmp_path, "cube(1)\nsphere(2;\n")
    err = capsys.readouterr().err
    assert code == 2 and not out.exists()
    assert err.count("\n") == 1 and "syntax error" in err and "line 2" in err


@pytest.mark.parametrize(
    "text, where, what",
    [
        ("cube(size = [1, 1, 1], center = false)", "1:", "expected ';' or '{', found the end of the file"),
        ("group() {\n\tcube(size = [1, 1, 1], center = false);\n", "2:", "'}' closing group() of line 1"),
        ("cube(size = [1, 1, 1], center = @);", "1:33", "unexpected '@"),
        (
            "multmatrix([[1, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, 0], [0, 0, 1, 1]]) {\n\tcube(size = [1, 1, 1]);\n}",
            "1:1",
            "bottom row",
        ),
        ("sphere(r = -1);", "1:1", "r = -1"),
    ],
)
def test_a_broken_csg_file_names_its_line_and_column(text, where, what):
    with pytest.raises(SceneError) as err:
        openscad_csg.read_text(text, "m.csg")
    assert str(err.value).startswith(f"m.csg:{where}") and what in str(err.value)


def test_an_empty_model_is_an_error_not_an_empty_scene(tmp_path, capsys):
    code, out = _import(tmp_path, "echo(1);\n")
    assert code == 2 and not out.exists()
    assert "no solid" in capsys.readouterr().err


def test_the_camera_frames_the_model_wherever_and_however_big_it_is():
    """Models of other scales and offsets (no test was written for them) all come out framed:
    every primitive's centre projects inside the picture."""
    from csgcheck.scenes import Camera

    for scale, offset in ((1e-3, (0, 0, 0)), (1.0, (500, -200, 30)), (1e4, (-3e4, 1e4, 0))):
        frame = _multmatrix(scale * np.eye(3), offset)
        text = f"{frame} {{ cube(size = [4, 1, 2]); sphere(r = 1); }}"
        scene = openscad_csg.read_text(text)
        cam = Camera.from_scene(scene)
        for p in scene.primitives:
            c = np.array(p.loc) + (0.5 * (np.array(p.v1) + np.array(p.v2) + np.array(p.v3)) if p.kind == "BOX" else 0)
            d = c - np.array(cam.eye)
            depth = d @ np.array(cam.forward)
            x = cam.flength * (d @ np.array(cam.right)) / depth
            y = cam.flength * (d @ np.array(cam.up)) / depth
            assert depth > 0 and abs(x) < cam.width / 2 and abs(y) < cam.height / 2


def test_a_mirrored_model_renders_as_its_unmirrored_equal(tmp_path):
    """``mirror()`` makes a left-handed frame: the BOX's edges and the frustum's cut must
    still bound the same solids, with outward normals (the same picture to the last bit)."""
    import dataclasses

    from csgcheck.reference_renderer import raycast
    from csgcheck.scenes.request import RenderRequest

    mirrored = "mirror([1,0,0]) cube([3,2,1]);\nmirror([0,0,1]) translate([0,0,2]) cylinder(h=1, r1=1, r2=0.5);\n"
    plain = "translate([-3,0,0]) cube([3,2,1]);\ntranslate([0,0,-3]) cylinder(h=1, r1=0.5, r2=1);\n"
    scenes_ = []
    for k, text in enumerate((mirrored, plain)):
        code, out = _import(tmp_path, text, f"m{k}.scad")
        assert code == 0
        scenes_.append(read(out))
    a, b = scenes_
    b = dataclasses.replace(b, observer=a.observer, lamps=a.lamps)
    ra, rb = (raycast.render(s, RenderRequest(size=(160, 120))) for s in (a, b))
    assert (ra.ids >= 0).sum() > 1000
    assert np.array_equal(ra.ids, rb.ids) and np.array_equal(ra.colour, rb.colour)
