"""Every verdict says what it checked (issue 39, 2 and 3): a comparison reports, per renderer
and category, the share of the model's pixels it judged pixel by pixel; a renderer under the
floor is "not checked", a scene whose model shows on too few pixels or on which no renderer
was checked is "not checked" (exit 4), never "agree"; and OpenSCAD's "eye inside a solid"
waiver covers only the rays the primitive around the eye decides, not the frame. The scenes
are this file's own: a bowl with the eye in its cavity (OpenSCAD draws it solid), a camera
turned away from its model, a box dented by a sphere around the eye."""

from __future__ import annotations

import dataclasses
import json

import numpy as np
import pytest

from csgcheck import scenes
from csgcheck.harness.cli import main
from csgcheck.harness.judge.compare import COVERAGE_FLOOR, compare
from csgcheck.harness.judge.flags import Category, Status
from csgcheck.harness.renderers import openscad_limits
from csgcheck.harness.renderers.reference import Reference
from csgcheck.harness.report.pages import EXIT_NOT_CHECKED
from csgcheck.scenes import Camera
from csgcheck.scenes.inside import inside_primitive, ray_breakpoints
from csgcheck.scenes.model import Box, Cone, CsgLine, Cylinder, Ground, Plane, Sphere
from csgcheck.scenes.request import RenderRequest
from tests.test_tangent_surfaces import _scene


def bowl() -> scenes.Scene:
    """A cylinder minus a narrower one open at the top, the eye in the cavity looking down
    at its wall and floor (the eye is inside both cylinders)."""
    prims = [
        Ground("M", "G"),
        Cylinder((0.0, 0.0, 0.0), (0.0, 0.0, 1.0), 100.0, 120.0, "T", "OUT"),
        Cylinder((0.0, 0.0, 20.0), (0.0, 0.0, 1.0), 80.0, 200.0, "R", "IN"),
    ]
    s = _scene(prims, [CsgLine("OUT", "P", "IN", "P", "-", "BOWL")], eye=(0.0, -50.0, 110.0), tilt=35.0)
    return dataclasses.replace(s, observer=dataclasses.replace(s.observer, rotate=0.0))


def turned_away() -> scenes.Scene:
    """goruntu2's model with the camera turned half round: it shows nothing."""
    s = scenes.load("goruntu2")
    return dataclasses.replace(
        s, observer=dataclasses.replace(s.observer, rotate=s.observer.rotate + 180.0, tilt=-30.0)
    )


def test_every_bundled_scene_reports_coverage_for_every_renderer():
    """Coverage in the summary (``classification.NAME.coverage``, the same for shading): at
    least half of the model's pixels compared on goruntu1 at 320x200 by each renderer."""
    cmp = compare(scenes.load("goruntu1"), RenderRequest(), ["ref", "pov", "mesh"])
    summary = json.loads(json.dumps(cmp.to_json()))
    for name in ("pov", "mesh"):
        cov = summary["classification"][name]["coverage"]
        assert cov["checked"] and cov["share"] >= 0.5 and 0 < cov["compared"] <= cov["shown"]
    shading = summary["shading"]["pov"]["coverage"]
    assert shading["share"] >= 0.5 and shading["checked"]
    assert summary["not_checked"] == {"scene": None, "renderers": {}}
    assert cmp.status in (Status.AGREE, Status.EXPLAINED)


def test_a_camera_that_missed_the_model_is_never_agree(tmp_path, capsys):
    """Nothing shows: before, "agree" and exit 0. Now "not checked", exit 4, and the report's
    JUnit case fails saying so."""
    s = turned_away()
    cmp = compare(s, RenderRequest(size=(160, 100)), ["ref", "mesh"])
    assert int((cmp.ref.ids >= 0).sum()) == 0 and not cmp.flags
    assert cmp.status is Status.NOT_CHECKED and "the model shows on 0 px" in cmp.unchecked_reason
    path = tmp_path / "away.rt"
    scenes.write(s, path)
    assert main(["compare", str(path), "--renderers", "mesh", "--size", "160x100"]) == EXIT_NOT_CHECKED
    assert "not checked: the model shows on 0 px" in capsys.readouterr().out
    junit = tmp_path / "junit.xml"
    code = main(
        [
            "report",
            str(path),
            "--renderers",
            "mesh",
            "--size",
            "160x100",
            "-o",
            str(tmp_path / "r"),
            "--junit",
            str(junit),
        ]
    )
    assert code == EXIT_NOT_CHECKED
    xml = junit.read_text()
    assert "<failure" in xml and "not checked: the model shows on 0 px" in xml
    summary = json.loads((tmp_path / "r" / "summary.json").read_text())
    assert summary["scenes"][0]["status"] == "not checked" and summary["exit_code"] == EXIT_NOT_CHECKED


def test_openscad_with_the_eye_in_a_bowl_s_cavity_is_not_checked():
    """The eye inside both cylinders of a bowl: OpenSCAD draws it solid (another primitive on
    nearly every pixel). Every ray passes through the cavity, which both decide, so the
    waiver covers the frame: OpenSCAD compared nothing and is not checked, and with no other
    renderer checked the scene is not checked either (before: "agree")."""
    cmp = compare(bowl(), RenderRequest(), ["ref", "scad"])
    c = cmp.classification["scad"]
    assert c.agreement < 0.5  # OpenSCAD's picture is wrong
    assert c.coverage.share < COVERAGE_FLOOR and "scad" in cmp.not_checked
    assert cmp.status is Status.NOT_CHECKED and cmp.unchecked_reason.startswith("no renderer but the reference")
    # the mesh, exact about the eye, is checked on the same scene and agrees
    both = compare(bowl(), RenderRequest(), ["ref", "scad", "mesh"], cache=cmp.cache)
    assert "mesh" not in both.not_checked and both.status in (Status.AGREE, Status.EXPLAINED)
    assert both.coverage("mesh")[Category.CLASSIFICATION].share >= 0.5


def test_the_eye_inside_waiver_covers_only_the_rays_the_primitive_decides():
    """A box minus a sphere around the eye, a ball and the ground beside it: the waiver is
    the rays through the box (where the sphere decides the result), not the ground's or the
    ball's; the same pixels as the reference's render of the box alone shows."""
    prims = [
        Ground("M", "G"),
        Box((-100.0, 0.0, 0.0), (200.0, 0, 0), (0, 200.0, 0), (0, 0, 150.0), "T", "B"),
        Sphere((0.0, -60.0, 170.0), 120.0, "R", "S"),
        Sphere((-260.0, 380.0, 60.0), 60.0, "M", "BALL"),
    ]
    s = _scene(prims, [CsgLine("B", "P", "S", "P", "-", "D")], eye=(0.0, -140.0, 200.0), tilt=25.0)
    s = dataclasses.replace(s, observer=dataclasses.replace(s.observer, rotate=0.0, flength=2.0))
    cmp = compare(s, RenderRequest(size=(160, 100)), ["ref"])
    around = openscad_limits.eye_inside_indices(s)
    assert around == [2]
    mask = openscad_limits.eye_inside_rays(s, cmp.size, cmp.ref, around)
    box_alone = dataclasses.replace(s, primitives=(prims[1],), csg=())
    through_box = compare(box_alone, RenderRequest(size=(160, 100)), ["ref"]).ref.ids >= 0
    assert 0.1 < mask.mean() < 0.9
    assert (mask == through_box).mean() > 0.995
    # a united sphere around the eye decides every ray that leaves the box: the whole frame
    united = dataclasses.replace(s, csg=(CsgLine("B", "P", "S", "P", "+", "D"),))
    ref = compare(united, RenderRequest(size=(160, 100)), ["ref"]).ref
    assert openscad_limits.eye_inside_rays(united, (160, 100), ref, around).all()


@pytest.mark.parametrize(
    "prim",
    [
        Sphere((1.0, 2.0, 3.0), 2.5, "M", "S"),
        Box((-1.0, 0.5, 0.0), (2.0, 0.3, 0.0), (-0.4, 1.5, 0.2), (0.1, 0.0, 3.0), "M", "B"),
        Cylinder((0.5, -1.0, 0.0), (0.3, 0.2, 0.93), 1.2, 4.0, "M", "Y"),
        Cone((0.0, 1.0, 4.0), (0.1, -0.2, -0.97), 2.0, 3.5, "M", "K"),
        Plane((0.2, -0.5, 0.84, 1.5), "M", "P"),
        Ground("M", "G"),
    ],
)
def test_membership_is_constant_between_a_ray_s_breakpoints(prim):
    """ray_breakpoints against inside_primitive on 2000 random rays: at dense samples along
    each ray, membership changes only across a breakpoint."""
    rng = np.random.default_rng(39)
    origin = np.array([0.3, -6.0, 2.0])
    dirs = rng.normal(size=(2000, 3)) + np.array([0.0, 3.0, 0.0])
    dirs /= np.linalg.norm(dirs, axis=1)[:, None]
    cuts = ray_breakpoints(prim, origin, dirs)
    t = np.linspace(0.0, 20.0, 801)
    inside = inside_primitive(prim, (origin + t[None, :, None] * dirs[:, None, :]).reshape(-1, 3)).reshape(
        len(dirs), -1
    )
    changes = np.nonzero(inside[:, 1:] != inside[:, :-1])
    assert len(changes[0]) > 100  # the rays do cross it
    for ray, k in zip(*changes, strict=True):
        lo, hi = t[k], t[k + 1]
        assert np.any((cuts[ray] >= lo - 1e-9) & (cuts[ray] <= hi + 1e-9)), (ray, lo, hi, cuts[ray])


class _Moved(Reference):
    """An exact renderer of its own: the reference with one primitive changed first (moved
    sideways by a fraction of a pixel, or shrunk to nothing), its ID map only."""

    def __init__(self, name: str, change):
        super().__init__()
        self.name, self.label, self.change = name, f"reference, {name}", change

    def render(self, scene, request):
        prims = tuple(self.change(p) for p in scene.primitives)
        return super().render(dataclasses.replace(scene, primitives=prims), request)


def _spheres(tiny_radius: float = 2.2) -> scenes.Scene:
    prims = [
        Ground("M", "G"),
        Sphere((0.0, 0.0, 100.0), 80.0, "R", "BIG"),
        Sphere((-150.0, 60.0, 250.0), tiny_radius, "T", "TINY"),
    ]
    return _scene(prims, [CsgLine("BIG", "P", "TINY", "P", "+", "U")])


def test_a_sphere_moved_sideways_by_a_third_of_a_pixel_is_caught_by_the_unsigned_measure():
    """The sphere's silhouette grows on one side and shrinks on the other: its signed mean
    shift is near zero, and before it passed; its unsigned mean (symmetric difference over
    the silhouette's length) is about 0.64 of the move, beyond the exact renderers' 0.05 px."""
    s = _spheres()
    cam = Camera.from_scene(s)
    footprint = (
        float(np.linalg.norm(np.array(cam.eye) - np.array((0.0, 0.0, 100.0)))) * cam.height / cam.yres / cam.flength
    )
    shift = 0.33 * footprint
    moved = _Moved(
        "moved",
        lambda p: (
            dataclasses.replace(p, loc=(p.loc[0] + shift * cam.right[0], p.loc[1] + shift * cam.right[1], p.loc[2]))
            if p.name == "BIG"
            else p
        ),
    )
    cmp = compare(s, RenderRequest(), ["ref", moved])
    flags = [f for f in cmp.unexplained if f.kind.value == "edge-shift"]
    # the sphere's own edge, and the ground's along it, moved both ways
    assert any(f.detail.startswith("BIG's silhouette") and "whichever way" in f.detail for f in flags), flags
    same = compare(s, RenderRequest(), ["ref", _Moved("same", lambda p: p)])
    assert same.status is Status.AGREE


def test_a_union_member_that_vanishes_on_two_pixels_is_flagged():
    """A sphere covering 2-3 px of a union, left out by a renderer: under the regions'
    3-pixel minimum it passed. Now a presence flag names it, for an exact renderer and for
    the mesh caster (whose inscribed mesh of it still covers a pixel centre)."""
    s = _spheres()
    cmp = compare(s, RenderRequest(), ["ref"])
    assert 1 <= int((cmp.ref.ids == 2).sum()) <= 3
    gone = _Moved("gone", lambda p: dataclasses.replace(p, radius=1e-6) if p.name == "TINY" else p)
    bad = compare(s, RenderRequest(), ["ref", gone], cache=cmp.cache)
    (flag,) = [f for f in bad.flags if f.kind.value == "presence"]
    assert flag.verdict.value == "unexplained" and flag.detail.startswith("TINY shows on") and "vanished" in flag.detail
    clean = compare(s, RenderRequest(), ["ref", "pov", "mesh"], cache=cmp.cache)
    assert not [f for f in clean.flags if f.kind.value == "presence"], [f.detail for f in clean.flags]
