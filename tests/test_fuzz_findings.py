"""Regressions of the findings of the 2000-scene fuzz run (issue 12): each reduced scene in
tests/fuzz_cases/ with the cause that was fixed or predicted (README, "Fuzzing")."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

import scenes
from harness import limits
from harness.compare import compare
from harness.flags import Diagnosis, Kind, light_path_band
from scenes import Camera, csg
from scenes.inside import inside_tree
from scenes.request import RenderRequest

CASES = Path(__file__).resolve().parent / "fuzz_cases"


def case(name: str):
    return scenes.read(CASES / f"{name}.rt")


def unexplained(cmp, renderers) -> list[dict]:
    return [f.to_json() for f in cmp.unexplained if f.renderer in renderers]


def test_eye_inside_a_union_sees_where_the_ray_leaves_it():
    """The reference split a union at the top into separate solids, exact only for rays
    outside every solid: with the eye inside a PLANE's half-space united with a box, it
    showed the box's face where the ray enters the box, inside the union. Every visible hit
    of a solid around the eye must be where the ray leaves it (inside just before, outside
    just after), and the mesh (manifold's union) and POV-Ray (written as merge) agree."""
    from reference_renderer import raycast
    from translators import pov

    s = case("eye_in_union_with_plane")
    size = (96, 60)
    r = raycast.render(s, RenderRequest(size=size))
    cam = Camera.from_scene(s, size)
    (root,) = [t for t in csg.forest(s) if inside_tree(s, t, np.array([cam.eye]))[0]]
    at = r.ids >= 0
    d = cam.ray_directions()[at]
    t = r.depth[at].astype(float)[:, None]
    eps = 1e-6 * float(t.max())
    before = inside_tree(s, root, np.array(cam.eye) + (t - eps) * d)
    after = inside_tree(s, root, np.array(cam.eye) + (t + eps) * d)
    assert at.sum() > 1000 and before.all() and not after.any()
    assert "merge {" in pov.translate(s).text and "union {" not in pov.translate(s).text
    cmp = compare(s, RenderRequest(size=size), ["ref", "mesh"])
    assert cmp.classification["mesh"].agreement > 0.999 and unexplained(cmp, ["mesh"]) == []


def test_pov_shading_seen_from_inside_a_solid_is_predicted_and_emulated():
    """With the eye inside a PLANE's half-space, POV-Ray turns the normals towards the ray
    (trace.cpp:464-467) and lets a feeler that runs inside the solid reach the lamp
    (trace.cpp:1969-1975); the thesis's reading does neither. The reference with both rules
    agrees with POV-Ray, so every flag is explained by that limit, not left unexplained."""
    from reference_renderer import raycast

    s = case("pov_inside_solid")
    plain = raycast.render(s, RenderRequest()).colour
    emulated = raycast.render(s, RenderRequest(pov_inside=True)).colour
    assert np.abs(plain - emulated).max() > 0.3  # the rules change the picture
    cmp = compare(s, RenderRequest(), ["ref", "pov"])
    assert unexplained(cmp, ["pov"]) == []
    assert any(f.diagnosis is Diagnosis.POV_INSIDE_SOLID for f in cmp.flags)
    assert limits.Limit.POV_INSIDE_SOLID in {p.limit for p in cmp.predictions}


@pytest.mark.parametrize("name", ["light_path_reflected_sphere", "light_path_self_shadow"])
def test_edges_of_reflections_and_shadows_are_the_light_path_band(name):
    """A reflected silhouette or a shadow's edge is an edge no ID map shows: pixels on it
    differ between POV-Ray and the reference by which side their secondary ray takes. The
    reference's light-path AOV marks them, and they are explained as such."""
    s = case(name)
    cmp = compare(s, RenderRequest(), ["ref", "pov"])
    assert unexplained(cmp, ["pov"]) == []
    assert any(f.diagnosis is Diagnosis.LIGHT_PATH_EDGE for f in cmp.flags)


def test_light_path_band_is_an_edge_not_noise():
    """Two pixels wide along a step of the light path, of either part of the signature; not
    where it breaks into specks (a checkerboard of single pixels: shadow acne, the planted
    no-offset fault, must stay unexplained)."""
    ids = np.zeros((40, 40), np.int32)
    for value in (7, 1 << 24):
        step = np.zeros((40, 40), np.uint32)
        step[:, 20:] = value
        band = light_path_band(step, ids)
        assert band[:, 19:21].all() and band.sum() == 80
    specks = (np.indices((40, 40)).sum(axis=0) % 2).astype(np.uint32)
    assert not light_path_band(specks, ids).any()
    assert not light_path_band(step, step.astype(np.int32)).any()  # the silhouette band is apart


def test_openscad_tiny_polygon_keeps_its_shape():
    """OpenSCAD sanitizes every polygon() through Clipper in integers of 2^-16 units
    (GeometryEvaluator.cc:614-616, clipper-utils.h:8): a polygon 1e-4 across moved by
    pixels. Its points are now written in a power-of-two unit of their own."""
    from translators import scad
    from translators.mesh import polygon_frame

    s = case("scad_tiny_polygon")
    text = scad.translate(s).text
    assert "polygon([" in text
    _, pts = polygon_frame(s.primitives[0])
    unit = scad.polygon_unit(pts)
    span = max(max(abs(a), abs(b)) for a, b in pts) / unit
    assert np.log2(unit) == int(np.log2(unit)) and scad.POLYGON_SPAN <= span < 2 * scad.POLYGON_SPAN
    cmp = compare(s, RenderRequest(), ["ref", "scad"])
    assert cmp.classification["scad"].agreement > 0.995 and unexplained(cmp, ["scad"]) == []


@pytest.mark.parametrize(
    "name", ["mesh_solids_inside_plane", "tessellated_cut", "eye_in_union_looking_along", "scad_eye_in_subtrahend"]
)
def test_mesh_and_openscad_findings_agree_or_are_predicted(name):
    """The mesh traces each top-level solid by itself, with slabs of at most 1000 scene
    sizes (Embree is float32); a curved primitive that cuts another without showing itself
    has its tessellation band; nothing is required of a solid around the eye; OpenCSG 1.5.0
    with the eye inside a primitive is predicted over the whole preview."""
    s = case(name)
    cmp = compare(s, RenderRequest(), ["ref", "mesh", "scad"])
    assert cmp.failures == {}
    assert unexplained(cmp, ["mesh", "scad", "ref"]) == []
    assert not any(f.kind is Kind.PLAUSIBILITY for f in cmp.flags)
    if name == "scad_eye_in_subtrahend":
        assert limits.Limit.SCAD_EYE_INSIDE in {p.limit for p in cmp.predictions}
    if name == "mesh_solids_inside_plane":
        assert cmp.classification["mesh"].agreement > 0.99


def test_a_union_s_shared_face_may_bear_either_name():
    """Two boxes sharing three faces in a union: POV-Ray and the mesh name the shared faces
    after the other box. No nudge moves a union's operands, so the coincidence diagnosis
    could not test it; the other renderer's primitive is united with the reference's and its
    surface passes through the reference's visible point, which makes it one surface."""
    from harness.diagnose import united

    s = case("union_shared_faces")
    assert united(s, 0, 1)
    cmp = compare(s, RenderRequest(), ["ref", "pov", "mesh"])
    assert unexplained(cmp, ["pov", "mesh"]) == []
    assert {f.renderer for f in cmp.flags if f.diagnosis is Diagnosis.UNITED_SURFACES} == {"pov", "mesh"}


def test_united_is_false_under_a_difference_or_intersection():
    s = case("eye_in_union_looking_along")
    from harness.diagnose import united

    assert united(s, 0, 1)  # P1 + P2
    t = scenes.read_text(
        (CASES / "union_shared_faces.rt").read_text().replace("P3 P P1 P + C1", "P3 P P1 P - C1"), "minus"
    )
    assert not united(t, 0, 1)


@pytest.mark.parametrize("name", ["pov_dropped_polygon_shadow", "pov_tiny_inside_plane"])
def test_pov_shading_of_documented_limits_beyond_their_own_pixels(name):
    """A polygon POV-Ray drops (polygon.cpp Compute_Polygon) casts no shadow there either:
    the reference without it agrees. A scene 1e-4 across seen from inside a PLANE needs
    POV-Ray's tolerances and its rules inside a solid together."""
    s = case(name)
    cmp = compare(s, RenderRequest(), ["ref", "pov"])
    assert unexplained(cmp, ["pov"]) == []
    wanted = Diagnosis.POV_DROPPED_POLYGON if name == "pov_dropped_polygon_shadow" else Diagnosis.POV_TOLERANCES
    assert any(f.diagnosis is wanted for f in cmp.flags)


def test_swapping_a_union_s_operands_may_rename_shared_faces_only():
    """Swapping the operands of a union whose boxes share faces renames those faces (either
    name is right), which the metamorphic check failed; it now ignores exactly the pixels
    whose two names are united primitives through whose surfaces the visible point passes,
    and still fails where the picture's geometry changes."""
    from harness import metamorphic

    s = case("union_swap_renames_shared_faces")
    results = {r.name: r for r in metamorphic.check(s)}
    assert results["union operands swapped"].ok
    from harness.diagnose import united_pixels
    from harness.renderers import Reference

    out = Reference().render(s, RenderRequest().resolved(s))
    big = out.ids == s.primitive_index("P3")
    renamed = np.where(big, s.primitive_index("P5"), out.ids)  # P5 shares only some of P3's faces
    shared = united_pixels(s, big, out, renamed)
    assert big.sum() > 100 and 0 < shared.sum() < big.sum()


def test_a_subtrahend_flush_with_its_minuend_is_a_tie_broken_differently():
    """The most common finding of the 2000-scene run (45 scenes): a box minus a box whose far
    face lies on the minuend's near face. The reference names the face after the minuend
    throughout, the three other renderers after the subtrahend; nudged alike (the subtrahend
    grown), all agree. At the scene's 96x60 the box is all edge band, where such ties no
    longer count as moved edges; at 480x300 the regions are diagnosed as the tie."""
    s = case("flush_subtrahend_tie")
    small = compare(s, RenderRequest(), ["ref", "mesh", "pov"])
    assert small.unexplained == [] and max(c.edge_band_rate for c in small.classification.values()) <= 0.08
    big = compare(s, RenderRequest(size=(480, 300)), ["ref", "mesh", "pov"])
    assert big.unexplained == []
    ties = {f.renderer for f in big.flags if f.diagnosis is Diagnosis.COINCIDENT_TIE}
    assert ties == {"mesh", "pov"}


def test_an_edge_on_polygon_may_cover_no_pixel():
    """A polygon seen almost edge-on (its normal 89.9 degrees from the eye) falls between the
    pixel centres of every renderer; plausibility required something of its bounding box's
    outline and flagged the reference. It now asks only what the polygon itself covers."""
    from harness import plausibility

    s = case("edge_on_polygon")
    _, _, expect = plausibility.coverage(s, (96, 60))
    assert expect.sum() < 0.01 * expect.size
    cmp = compare(s, RenderRequest(), ["ref", "pov", "mesh"])
    assert cmp.status == "agree"


def test_openscad_sees_a_lone_plane_that_fills_the_view():
    """A lone PLANE 6e5 from the eye: OpenSCAD's view distance took no account of planes (9,
    so the far plane at 900 cut everything), and its picture, the plane's colour everywhere,
    was taken for a blank preview. The plane's distance now bounds the view distance, and
    only the background colour everywhere is blank."""
    from harness.renderers.openscad import is_blank
    from translators import scad

    s = case("scad_lone_plane")
    assert scad.view(s, (24, 15))["vpd"] > 1e6
    assert is_blank(np.full((4, 4, 3), scad.BACKGROUND, np.uint8)) and not is_blank(np.full((4, 4, 3), 65, np.uint8))
    cmp = compare(s, RenderRequest(), ["ref", "scad"])
    assert cmp.failures == {} and cmp.classification["scad"].agreement == 1.0


def test_pov_ray_s_absolute_lengths_are_shown_by_the_rescaled_scene():
    """A scene 3e-4 across: shadows and reflections differ beyond what the emulated tolerances
    cover. The same scene scaled to unit size (eye and lamps with it) agrees with POV-Ray,
    and the reference itself does not depend on the scale, so the cause is POV-Ray's absolute
    lengths; a scene of unit size is not given that explanation."""
    from harness import metamorphic
    from harness.compare import POV_SIZE_RANGE
    from scenes.geometry import scene_extent

    s = case("pov_tiny_scene_rescaled")
    assert scene_extent(s)[0] < POV_SIZE_RANGE[0]
    assert all(r.ok for r in metamorphic.check(s) if r.name == "scale scene and eye")
    cmp = compare(s, RenderRequest(), ["ref", "pov"])
    assert unexplained(cmp, ["pov"]) == []
    assert any(f.diagnosis is Diagnosis.POV_ABSOLUTE_SIZE for f in cmp.flags)
    from scenes import transform

    unit = transform.similarity(s, 1.0 / scene_extent(s)[0])
    assert not any(
        f.diagnosis is Diagnosis.POV_ABSOLUTE_SIZE for f in compare(unit, RenderRequest(), ["ref", "pov"]).flags
    )


def test_pov_ray_s_absolute_lengths_move_edges_of_a_huge_scene():
    """A box and a polygon 1.9e6 across: POV-Ray's edges differ from the reference's by a
    pixel (its edge-shift and edge-band checks flagged them); its render of the scene scaled
    to unit size names every pixel as the reference does, so the IDs are explained too."""
    s = case("pov_huge_scene_rescaled")
    cmp = compare(s, RenderRequest(), ["ref", "pov"])
    assert cmp.classification["pov"].agreement < 1.0
    assert unexplained(cmp, ["pov"]) == []
