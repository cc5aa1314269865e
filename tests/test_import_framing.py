"""Issue 44, items 2-4: an empty primitive is an empty solid, as OpenSCAD leaves it out; the
camera frames the model's solid as evaluated, at full precision; any picture size on any scene,
a renderer that draws square pixels only rendered on a square grid holding the requested pixel
centres and compared on those."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from csgcheck import scenes
from csgcheck.harness.cli import main
from csgcheck.harness.judge.compare import COVERAGE_FLOOR, compare
from csgcheck.harness.judge.flags import Status
from csgcheck.harness.renderers import builtin, square
from csgcheck.harness.renderers.interface import RenderOutput
from csgcheck.harness.renderers.model import RendererModel
from csgcheck.harness.report.pages import EXIT_NOT_CHECKED
from csgcheck.scenes import Camera, openscad_csg
from csgcheck.scenes.ids import UNDECIDED
from csgcheck.scenes.request import RenderRequest

BOX = "cube(size = [1, 1, 1], center = false);"
EMPTY = {
    "cube": "cube(size = [0, 2, 2], center = false);",
    "sphere": "sphere($fn = 0, $fa = 12, $fs = 2, r = 0);",
    "cylinder": "cylinder($fn = 0, $fa = 12, $fs = 2, h = 0, r1 = 1, r2 = 1, center = false);",
}
SPHERE = "sphere($fn = 0, $fa = 12, $fs = 2, r = 1);"


# ---------------------------------------------------------------- item 2: empty primitives
@pytest.mark.parametrize("kind", sorted(EMPTY))
def test_an_empty_primitive_in_a_union_is_left_out_with_one_warning_line(kind):
    text = f"union() {{\n\t{EMPTY[kind]}\n\t{SPHERE}\n}}\n"
    m = openscad_csg.read_model(text, "m.csg")
    assert [p.kind for p in m.scene.primitives] == ["SPHERE"] and not m.scene.csg
    assert len(m.warnings) == 1 and m.warnings[0].startswith(f"m.csg:2:2: warning: {kind}(): ")
    assert "empty solid, left out" in m.warnings[0]


@pytest.mark.parametrize("kind", sorted(EMPTY))
def test_an_intersection_with_an_empty_primitive_is_empty_and_its_other_solids_go(kind):
    """The sphere was built before the intersection was found empty: as a primitive no CSG
    line uses it would have been a top-level solid of its own, shown."""
    text = f"intersection() {{\n\t{SPHERE}\n\t{EMPTY[kind]}\n}}\n{BOX}\n"
    m = openscad_csg.read_model(text, "m.csg")
    assert [p.kind for p in m.scene.primitives] == ["BOX"] and not m.scene.csg
    assert len(m.warnings) == 1 and f"{kind}():" in m.warnings[0]


def test_a_difference_goes_on_without_an_empty_subtrahend():
    m = openscad_csg.read_model(f"difference() {{\n\t{BOX}\n\t{EMPTY['sphere']}\n}}\n", "m.csg")
    assert [p.kind for p in m.scene.primitives] == ["BOX"] and len(m.warnings) == 1


def test_a_model_of_empty_primitives_only_is_one_error_at_the_first():
    with pytest.raises(scenes.SceneError) as err:
        openscad_csg.read_model(f"{EMPTY['cube']}\n{EMPTY['sphere']}\n", "m.csg")
    assert str(err.value).startswith("m.csg:1:1: cube(): size = [0, 2, 2]") and "expected" in str(err.value)


def test_import_prints_the_warning_and_writes_the_scene(tmp_path, capsys):
    model = tmp_path / "m.csg"
    model.write_text(f"union() {{\n\t{EMPTY['cube']}\n\t{SPHERE}\n}}\n")
    assert main(["import", str(model), "-o", str(tmp_path / "m.rt")]) == 0
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith(f"{model}:2:2: warning: cube(): size = [0, 2, 2]")
    assert len(scenes.resolve(str(tmp_path / "m.rt")).primitives) == 1


# ---------------------------------------------------------------- item 3: framing
def _extent_px(scene, points) -> tuple[np.ndarray, np.ndarray]:
    cam = Camera.from_scene(scene)
    xy = np.array([cam.project(tuple(p))[:2] for p in points])
    return xy.min(axis=0), xy.max(axis=0)


def _rim(centre, r, n=64):
    a = np.linspace(0, 2 * math.pi, n, endpoint=False)
    return np.stack([centre[0] + r * np.cos(a), centre[1] + r * np.sin(a), np.full(n, centre[2])], axis=1)


def test_a_thin_frustum_is_framed_by_its_own_box_not_its_cone():
    """cylinder(h=10, r1=4, r2=4.001) is the CONE 40 010 high cut by a PLANE: framed by the
    cone, the model covered 0 of 19 200 pixels."""
    scene = openscad_csg.read_text("cylinder($fn = 0, $fa = 12, $fs = 2, h = 10, r1 = 4, r2 = 4.001, center = false);")
    lo, hi = _extent_px(scene, np.concatenate([_rim((0, 0, 0), 4), _rim((0, 0, 10), 4.001)]))
    w, h = scene.resolution.xres, scene.resolution.yres
    assert lo.min() >= 0 and hi[0] <= w and hi[1] <= h  # all of it in the picture
    assert hi[1] - lo[1] > 0.5 * h  # and filling the picture's height


def test_an_intersection_is_framed_by_its_overlap():
    text = (
        "intersection() {\n\tcube(size = [100, 100, 100], center = true);\n"
        "\tmultmatrix([[1, 0, 0, 40], [0, 1, 0, 40], [0, 0, 1, 40], [0, 0, 0, 1]]) {\n"
        f"\t\t{SPHERE}\n\t}}\n}}\n"
    )
    scene = openscad_csg.read_text(text)
    lo, hi = _extent_px(scene, np.array([[39, 39, 39], [41, 41, 41], [39, 41, 40], [41, 39, 40]], float))
    assert hi[1] - lo[1] > 0.3 * scene.resolution.yres  # the 2-unit sphere, not the 100-unit cube


def test_a_tiny_model_far_from_the_origin_lies_on_the_view_axis(tmp_path):
    """A 0.01 model at (1e4, 1e4, 1e4): with its eye rounded to 6 digits (a 0.01 step there)
    it lay 55 degrees off the view axis. Read back from the written .rt, at full precision."""
    model = tmp_path / "far.csg"
    model.write_text(
        "multmatrix([[1, 0, 0, 10000], [0, 1, 0, 10000], [0, 0, 1, 10000], [0, 0, 0, 1]]) {\n"
        "\tcube(size = [0.01, 0.01, 0.01], center = true);\n}\n"
    )
    assert main(["import", str(model), "-o", str(tmp_path / "far.rt")]) == 0
    scene = scenes.resolve(str(tmp_path / "far.rt"))
    cam = Camera.from_scene(scene)
    d = np.array([1e4, 1e4, 1e4]) - np.array(cam.eye)
    off = math.degrees(math.acos(float(d @ np.array(cam.forward)) / float(np.linalg.norm(d))))
    assert off < 1e-3, off


# ---------------------------------------------------------------- item 4: any picture size
def test_the_square_grid_holds_every_requested_pixel_centre_where_it_lies():
    """4:3 framing at 160x100: a grid 5 x 6 finer (800x601) has each requested centre as one
    of its centres: the ray through it is the requested pixel's ray."""
    scene = openscad_csg.read_text(BOX)
    g = square.grid(scene, (160, 100))
    assert g.size == (800, 601) and g.compared == 16000
    want = Camera.from_scene(scene, (160, 100)).ray_directions()
    got = Camera.from_scene(square.square_scene(scene, g)).ray_directions()[np.ix_(g.rows, g.columns)]
    assert np.abs(want - got).max() < 1e-12


class SquarePixels:
    """A renderer that draws square pixels only: the reference's ID map, refused on a grid of
    stretched pixels; ``shift``: its picture moved that many pixels right (a planted fault)."""

    name, label, has_ids, waits = "sq", "square-pixel renderer", True, False
    honours = frozenset({"size"})
    model = RendererModel(shaded=False)
    square_pixels = True

    def __init__(self, shift: int = 0):
        self.shift, self.asked = shift, []

    def version(self) -> str:
        return "test"

    def render(self, scene, request) -> RenderOutput:
        size = request.resolved(scene).size
        self.asked.append(size)
        if square.stretched(scene, size):
            return RenderOutput(self.name, failure=f"asked for stretched pixels at {size}")
        ref = builtin("ref").render(scene, dataclasses.replace(request, faults=frozenset()))
        ids = np.roll(ref.ids, self.shift, axis=1)
        return RenderOutput(self.name, colour=ref.colour, ids=ids, version="test")


SCENE_TEXT = (
    "difference() {\n\tcube(size = [2, 2, 2], center = true);\n\tsphere($fn = 0, $fa = 12, $fs = 2, r = 1.3);\n}\n"
)


def test_a_stretched_size_is_compared_on_a_square_grid_and_says_how_many_pixels():
    scene = openscad_csg.read_text(SCENE_TEXT, name="holed")
    r = SquarePixels()
    cmp = compare(scene, RenderRequest(size=(80, 50)), [builtin("ref"), r])
    assert r.asked == [(400, 301)]  # the grid 5 x 6 finer, never the stretched one
    assert cmp.status is Status.AGREE, [f.diagnosis_text for f in cmp.flags]
    note = cmp.outputs["sq"].timings["square_grid"]
    assert note["compared"] == 80 * 50 and "compared on the 4000 of 4000 pixels" in note["note"]
    assert cmp.classification["sq"].coverage.share >= COVERAGE_FLOOR  # checked, not "not checked"


def test_where_the_grid_holds_some_centres_only_the_others_are_not_compared():
    """At 49x30 no grid within MAX_PIXEL_FACTOR holds every centre: those it does not hold are
    UNDECIDED, and the note counts the rest."""
    scene = openscad_csg.read_text(SCENE_TEXT, name="holed")
    g = square.grid(scene, (49, 30))
    assert 0 < g.compared < 49 * 30
    cmp = compare(scene, RenderRequest(size=(49, 30)), [builtin("ref"), SquarePixels()])
    out = cmp.outputs["sq"]
    assert int((out.ids == UNDECIDED).sum()) == 49 * 30 - g.compared
    assert out.timings["square_grid"]["compared"] == g.compared
    assert cmp.classification["sq"].undecided == 49 * 30 - g.compared


def test_a_picture_shifted_a_pixel_is_still_caught_at_a_stretched_size():
    scene = openscad_csg.read_text(SCENE_TEXT, name="holed")
    cmp = compare(scene, RenderRequest(size=(80, 50)), [builtin("ref"), SquarePixels(shift=5)])
    assert cmp.status is Status.UNEXPLAINED
    assert any(f.renderer == "sq" for f in cmp.unexplained)


# ---------------------------------------------------------------- item 3: a limit framing reveals
def _frustum(r1: float, r2: float):
    text = f"cylinder($fn = 0, $fa = 12, $fs = 2, h = 10, r1 = {r1}, r2 = {r2}, center = false);"
    return openscad_csg.read_text(text, name="frustum")


def _far_back(scene, size=(64, 48)):
    from csgcheck.harness.renderers import openscad_limits
    from csgcheck.translators import scad

    tr = scad.translate(scene, size=size)
    ref = builtin("ref").render(scene, RenderRequest(size=size))
    far = openscad_limits.SCAD_FAR * float(scad.view(scene, size)["vpd"])
    return ref, openscad_limits.far_back_faces(scene, size, ref, far, tr.slabs)


def test_a_slab_whose_back_face_lies_beyond_the_far_plane_is_predicted_on_every_pixel_it_cuts():
    """cylinder(h=10, r1=4.01, r2=4): its CONE 4010 high, cut by a PLANE whose slab is 4018
    across; every ray of the model leaves the slab beyond OpenSCAD's far plane, and OpenCSG's
    SCS resets each such pixel (OpenSCAD drew nothing: 2 unexplained flags before)."""
    ref, found = _far_back(_frustum(4.01, 4))
    mask, names = found
    assert names == ["H2 (its slab)"] and np.array_equal(mask, ref.ids >= 0)


def test_a_frustum_whose_slab_ends_within_the_far_plane_is_not_predicted():
    """The apex below (r1 < r2): the slab's back face along the model's rays lies near, and
    OpenSCAD draws it (99.4 % ID agreement at 160x120)."""
    assert _far_back(_frustum(4, 4.01))[1] is None


def test_compare_at_a_stretched_size_works_on_an_imported_frustum_openscad_draws_nothing_of(tmp_path, capsys):
    """The whole path with the real OpenSCAD: imported (framed 4:3), compared at 16:10 (was
    refused: exit 2), OpenSCAD on its square grid; the nothing it draws is predicted, so the
    run is not 'unexplained' (exit 1) but 'not checked' (exit 4): no pixel of OpenSCAD's was
    compared, and it says so."""
    model = tmp_path / "frustum.csg"
    model.write_text("cylinder($fn = 0, $fa = 12, $fs = 2, h = 10, r1 = 4.01, r2 = 4, center = false);\n")
    assert main(["import", str(model), "-o", str(tmp_path / "f.rt")]) == 0
    capsys.readouterr()
    code = main(["compare", str(tmp_path / "f.rt"), "--size", "48x30", "--renderers", "ref,scad"])
    out = capsys.readouterr().out
    assert code == EXIT_NOT_CHECKED, out
    assert "OpenSCAD draws square pixels only: rendered at 240x181" in out and "UNEXPLAINED" not in out
    assert "OpenSCAD not checked: compared classification 0.0%" in out


def test_openscad_s_own_mesh_of_a_tiny_far_model_keeps_its_triangles(tmp_path):
    """The witness's STL: ASCII writes 6 digits and drops a triangle whose vertices then read
    alike, so a 0.01 cube at 1e4 came out with no triangle (its witness flagged all of it);
    binary keeps its 12, within float32 rounding."""
    from csgcheck.harness.renderers import openscad

    model = tmp_path / "far.scad"
    model.write_text("translate([1e4, 1e4, 1e4]) cube(0.01);\n")
    verts, tris = openscad.export_mesh(model)
    assert len(tris) == 12
    assert np.abs(verts - 1e4).max() <= 0.01 + 1e4 * openscad.STL_ROUNDING


def test_a_square_pixel_renderer_without_ids_fails_where_the_grid_misses_centres():
    """Its colour at a pixel the grid does not hold would be compared where it does not lie:
    it says so, not a picture."""
    scene = openscad_csg.read_text(SCENE_TEXT, name="holed")
    g = square.grid(scene, (49, 30))
    out = square.sampled(RenderOutput("sq", colour=np.zeros((g.size[1], g.size[0], 3), np.float32)), g, (49, 30), "x")
    assert not out.ok and f"holds {g.compared} of the 1470 pixel centres" in out.failure
