"""Regressions of the findings of the 2000-scene fuzz run (issue 12): each reduced scene in
tests/fuzz_cases/ with the cause that was fixed or predicted (README, "Fuzzing")."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from csgcheck import scenes
from csgcheck.harness.judge import limits
from csgcheck.harness.judge.compare import compare
from csgcheck.harness.judge.flags import Diagnosis, Kind
from csgcheck.harness.judge.regions import edge_band, light_path_band
from csgcheck.harness.renderers import BUILTIN, Reference, openscad_limits, povray_limits
from csgcheck.harness.studies import selftest
from csgcheck.reference_renderer.raycast import Program
from csgcheck.scenes import Camera, csg
from csgcheck.scenes.inside import inside_tree
from csgcheck.scenes.request import RenderRequest

CASES = Path(__file__).resolve().parent / "fuzz_cases"
#: The reference as a fuzz run renders a scene it has not seen (``csgcheck fuzz`` takes
#: Program.AUTO, which for a new scene is the generic program: no build per scene), so that
#: each finding is judged on the pictures it was found with, and one build serves every case
#: (a scene's own program is a build of 1-3 s each; the specialised tracer is held to the
#: generic one by tests/test_packet_tracer.py and test_render_scenes.py).
REF = Reference(program=Program.GENERIC)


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
    from csgcheck.reference_renderer import raycast
    from csgcheck.translators import pov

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
    cmp = compare(s, RenderRequest(size=size), [REF, "mesh"])
    assert cmp.classification["mesh"].agreement > 0.999 and unexplained(cmp, ["mesh"]) == []


def test_pov_shading_seen_from_inside_a_solid_is_predicted_and_emulated():
    """With the eye inside a PLANE's half-space, POV-Ray turns the normals towards the ray
    (trace.cpp:464-467) and lets a feeler that runs inside the solid reach the lamp
    (trace.cpp:1969-1975); the thesis's reading does neither. The reference with both rules
    agrees with POV-Ray, so every flag is explained by that limit, not left unexplained."""
    from csgcheck.reference_renderer import raycast

    s = case("pov_inside_solid")
    plain = raycast.render(s, RenderRequest()).colour
    emulated = raycast.render(s, RenderRequest(pov_inside=True)).colour
    assert np.abs(plain - emulated).max() > 0.3  # the rules change the picture
    cmp = compare(s, RenderRequest(), [REF, "pov"])
    assert unexplained(cmp, ["pov"]) == []
    assert any(f.diagnosis is Diagnosis.POV_INSIDE_SOLID for f in cmp.flags)
    assert povray_limits.PovLimit.POV_INSIDE_SOLID in {p.limit for p in cmp.predictions}


@pytest.mark.parametrize("name", ["light_path_reflected_sphere", "light_path_self_shadow"])
def test_light_path_pixels_that_the_cut_explains_are_the_cut(name):
    """Pixels along a reflected silhouette or a shadow's edge, on the light-path band, were
    first explained as that edge: the reference at blinn agrees with POV-Ray there and,
    without reflection, the two specular models agree, so they are the thesis's cut at a
    reflected hit, the stronger evidence (a render that matches). At blinn nothing differs."""
    from csgcheck.harness.renderers.povray_limits import REFLECTED_CUT_DETAIL
    from csgcheck.scenes.request import Specular

    s = case(name)
    cmp = compare(s, RenderRequest(), [REF, "pov"])
    assert unexplained(cmp, ["pov"]) == [] and cmp.flags
    assert all(f.diagnosis is Diagnosis.SPECULAR_CUT for f in cmp.flags)
    reflected = [f for f in cmp.flags if f.detail == REFLECTED_CUT_DETAIL]
    assert reflected and any((light_path_band(cmp.ref.path, cmp.ref.ids) & f.mask).any() for f in reflected)
    assert compare(s, RenderRequest(specular=Specular.BLINN), [REF, "pov"]).status == "agree"


def test_light_path_edges_rest_on_a_moved_render_not_on_position():
    """A pixel on the light-path band is explained only where the reference re-rendered with
    its samples moved by at most LIGHT_PATH_SHIFT_PX shows the other colour (issue 22): a
    renderer whose pixel centres sit 0.1 px to the side is explained there, a shadow edge
    moved by 2 px (the planted fault) is not, though every pixel it changes is on the band."""
    from csgcheck.harness.judge.compare import LIGHT_PATH_SHIFT_PX, _light_path_edges
    from csgcheck.harness.renderers.predictor import ColourCase, differ

    s = scenes.load("goruntu1")
    cmp = compare(s, RenderRequest(size=(160, 100)), [REF])
    band = light_path_band(cmp.ref.path, cmp.ref.ids)
    assert band.sum() > 100  # the scene has shadow edges
    edges = band & ~edge_band(cmp.ref.ids)

    def explained(other):
        rest = differ(cmp.ref.colour, other.colour) & edges & (other.ids == cmp.ref.ids)
        case = ColourCase(other.colour, other.ids, rest, cmp.ref.colour)
        found, moved = _light_path_edges(cmp, case)
        assert not (found & ~rest).any()
        return rest, found, moved

    rest, found, moved = explained(cmp.reference(pixel_offset=(0.1, 0.0)))
    assert rest.sum() > 5 and (found == rest).all() and moved
    assert all(np.hypot(dx, dy) <= LIGHT_PATH_SHIFT_PX + 1e-9 for dx, dy in moved)
    faulty = cmp.reference(faults={"shadow-edge-2px"})
    assert selftest.changed_pixels(cmp.ref, faulty) >= 3
    rest, found, _ = explained(faulty)
    assert rest.sum() > 20 and (rest & ~found).sum() >= rest.sum() // 3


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
    from csgcheck.translators import scad
    from csgcheck.translators.mesh import polygon_frame

    s = case("scad_tiny_polygon")
    text = scad.translate(s).text
    assert "polygon([" in text
    _, pts = polygon_frame(s.primitives[0])
    unit = scad.polygon_unit(pts)
    span = max(max(abs(a), abs(b)) for a, b in pts) / unit
    assert np.log2(unit) == int(np.log2(unit)) and scad.POLYGON_SPAN <= span < 2 * scad.POLYGON_SPAN
    cmp = compare(s, RenderRequest(), [REF, "scad"])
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
    cmp = compare(s, RenderRequest(), [REF, "mesh", "scad"])
    assert cmp.failures == {}
    assert unexplained(cmp, ["mesh", "scad", "ref"]) == []
    assert not any(f.kind is Kind.PLAUSIBILITY for f in cmp.flags)
    if name == "scad_eye_in_subtrahend":
        assert openscad_limits.ScadLimit.SCAD_EYE_INSIDE in {p.limit for p in cmp.predictions}
    if name == "mesh_solids_inside_plane":
        assert cmp.classification["mesh"].agreement > 0.99


def test_a_union_s_shared_face_may_bear_either_name():
    """Two boxes sharing three faces in a union: POV-Ray and the mesh name the shared faces
    after the other box. No nudge moves a union's operands, so the coincidence diagnosis
    could not test it; the other renderer's primitive is united with the reference's and its
    surface passes through the reference's visible point, which makes it one surface."""
    from csgcheck.harness.judge.diagnose import united

    s = case("union_shared_faces")
    assert united(s, 0, 1)
    cmp = compare(s, RenderRequest(), [REF, "pov", "mesh"])
    assert unexplained(cmp, ["pov", "mesh"]) == []
    assert {f.renderer for f in cmp.flags if f.diagnosis is Diagnosis.UNITED_SURFACES} == {"pov", "mesh"}


@pytest.mark.parametrize(("name", "other"), [("box_in_box_mesh_edge", "mesh"), ("box_in_box_top_level", "pov")])
def test_a_box_inside_a_box_sharing_faces_is_one_surface_at_isolated_pixels_and_edges(name, other):
    """Isolated pixels and the inner box's edge, where the other renderer names the shared
    faces after either box: they are judged as the regions are (one surface of a union, two
    names), not as a moved silhouette; the same scene with a box drawn wrong still fails."""
    s = case(name)
    cmp = compare(s, RenderRequest(), [REF, other])
    assert unexplained(cmp, [other]) == []
    kinds = {f.kind for f in cmp.flags if f.diagnosis is Diagnosis.UNITED_SURFACES}
    assert Kind.SCATTERED in kinds and not any(f.kind is Kind.EDGE_SHIFT for f in cmp.flags)
    (row,) = selftest.run(s, ["box-v2-v3-swap"], (4 * s.resolution.xres, 4 * s.resolution.yres))
    assert row.relevant and row.caught, row


def test_united_is_false_under_a_difference_or_intersection():
    s = case("eye_in_union_looking_along")
    from csgcheck.harness.judge.diagnose import united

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
    cmp = compare(s, RenderRequest(), [REF, "pov"])
    assert unexplained(cmp, ["pov"]) == []
    wanted = Diagnosis.POV_DROPPED_POLYGON if name == "pov_dropped_polygon_shadow" else Diagnosis.POV_TOLERANCES
    assert any(f.diagnosis is wanted for f in cmp.flags)


def test_swapping_a_union_s_operands_may_rename_shared_faces_only():
    """Swapping the operands of a union whose boxes share faces renames those faces (either
    name is right), which the metamorphic check failed; it now ignores exactly the pixels
    whose two names are united primitives through whose surfaces the visible point passes,
    and still fails where the picture's geometry changes."""
    from csgcheck.harness.studies import metamorphic

    s = case("union_swap_renames_shared_faces")
    results = {r.name: r for r in metamorphic.check(s)}
    assert results["union operands swapped"].ok
    from csgcheck.harness.judge.diagnose import united_pixels
    from csgcheck.harness.renderers import Reference

    out = Reference().render(s, RenderRequest().resolved(s))
    p3, p5 = s.primitive_index("P3"), s.primitive_index("P5")
    # P5 lies in P3 and shows only on faces it shares with it: named P3 there, each is right
    small = out.ids == p5
    assert small.sum() > 20 and united_pixels(s, small, out, np.where(small, p3, out.ids)).sum() == small.sum()
    # where P3 shows, P5's face (shared or not) is cut away by the sphere P5 is intersected
    # with: naming it P5 is wrong, though P5's surface passes through some of those points
    big = out.ids == p3
    assert big.sum() > 100 and united_pixels(s, big, out, np.where(big, p5, out.ids)).sum() == 0
    from csgcheck.harness.judge.regions import hit_points
    from csgcheck.scenes.inside import surface_distance

    q = hit_points(s, out.ids, out.depth)[0][big]
    assert (surface_distance(s.primitives[p5], q) < 1e-6 * 36000).sum() > 20


def test_a_subtrahend_flush_with_its_minuend_is_a_tie_broken_differently():
    """The most common finding of the 2000-scene run (45 scenes): a box minus a box whose far
    face lies on the minuend's near face. The reference names the face after the minuend
    throughout, the three other renderers after the subtrahend; nudged alike (the subtrahend
    grown), all agree. At the scene's 96x60 the box is all edge band, where such ties no
    longer count as moved edges; at 480x300 the regions are diagnosed as the tie."""
    s = case("flush_subtrahend_tie")
    small = compare(s, RenderRequest(), [REF, "mesh", "pov"])
    assert small.unexplained == []
    for name in ("mesh", "pov"):  # what the others name otherwise lies in the edge band
        other = small.render(name).ids
        assert (other != small.ref.ids).any() and not ((other != small.ref.ids) & ~edge_band(small.ref.ids)).any()
    big = compare(s, RenderRequest(size=(480, 300)), [REF, "mesh", "pov"])
    assert big.unexplained == []
    ties = {f.renderer for f in big.flags if f.diagnosis is Diagnosis.COINCIDENT_TIE}
    assert ties == {"mesh", "pov"}


def test_an_edge_on_polygon_may_cover_no_pixel():
    """A polygon seen almost edge-on (its normal 89.9 degrees from the eye) falls between the
    pixel centres of every renderer; plausibility required something of its bounding box's
    outline and flagged the reference. It now asks only what the polygon itself covers: no
    flag. A model on no pixel is compared nowhere, so the scene is "not checked", not
    "agree" (issue 39)."""
    from csgcheck.harness.judge import plausibility
    from csgcheck.harness.judge.flags import Status

    s = case("edge_on_polygon")
    _, _, expect = plausibility.coverage(s, (96, 60))
    assert expect.sum() < 0.01 * expect.size
    cmp = compare(s, RenderRequest(), [REF, "pov", "mesh"])
    assert not cmp.flags and cmp.status is Status.NOT_CHECKED
    assert cmp.unchecked_reason.startswith(f"the model shows on {int((cmp.ref.ids >= 0).sum())} px")


def test_openscad_sees_a_lone_plane_that_fills_the_view():
    """A lone PLANE 6e5 from the eye: OpenSCAD's view distance took no account of planes (9,
    so the far plane at 900 cut everything), and its picture, the plane's colour everywhere,
    was taken for a blank preview. The plane's distance now bounds the view distance, and
    only the background colour everywhere is blank."""
    from csgcheck.harness.renderers.openscad import is_blank
    from csgcheck.translators import scad

    s = case("scad_lone_plane")
    assert scad.view(s, (24, 15))["vpd"] > 1e6
    assert is_blank(np.full((4, 4, 3), scad.BACKGROUND, np.uint8)) and not is_blank(np.full((4, 4, 3), 65, np.uint8))
    cmp = compare(s, RenderRequest(), [REF, "scad"])
    assert cmp.failures == {} and cmp.classification["scad"].agreement == 1.0


def test_pov_ray_s_absolute_lengths_are_shown_by_the_rescaled_scene():
    """A scene 3e-4 across: shadows and reflections differ beyond what the emulated tolerances
    cover. The same scene scaled to unit size (eye and lamps with it) agrees with POV-Ray,
    and the reference itself does not depend on the scale, so the cause is POV-Ray's absolute
    lengths; a scene of unit size is not given that explanation."""
    from csgcheck.harness.renderers.povray_limits import POV_SIZE_RANGE
    from csgcheck.harness.studies import metamorphic
    from csgcheck.scenes.geometry import scene_extent

    s = case("pov_tiny_scene_rescaled")
    assert scene_extent(s)[0] < POV_SIZE_RANGE[0]
    assert all(r.ok for r in metamorphic.check(s) if r.name == "scale scene and eye")
    cmp = compare(s, RenderRequest(), [REF, "pov"])
    assert unexplained(cmp, ["pov"]) == []
    assert any(f.diagnosis is Diagnosis.POV_ABSOLUTE_SIZE for f in cmp.flags)
    from csgcheck.scenes import transform

    unit = transform.similarity(s, 1.0 / scene_extent(s)[0])
    assert not any(
        f.diagnosis is Diagnosis.POV_ABSOLUTE_SIZE for f in compare(unit, RenderRequest(), [REF, "pov"]).flags
    )


def test_pov_ray_s_absolute_lengths_move_edges_of_a_huge_scene():
    """A box and a polygon 1.9e6 across: POV-Ray's edges differ from the reference's by a
    pixel (its edge-shift and edge-band checks flagged them); its render of the scene scaled
    to unit size names every pixel as the reference does, so the IDs are explained too."""
    s = case("pov_huge_scene_rescaled")
    cmp = compare(s, RenderRequest(), [REF, "pov"])
    assert cmp.classification["pov"].agreement < 1.0
    assert unexplained(cmp, ["pov"]) == []


def test_the_thesis_cut_at_a_reflected_hit_is_the_specular_cut():
    """A sphere mirrors the ground's highlight; the thesis's cut removes part of it at the
    reflected hit, where no AOV predicts it. The reference at blinn agrees with POV-Ray,
    and with RDEPTH 1 its thesis and blinn renders agree there: the region is the cut, not
    the shadows term a re-render at blinn happened to match."""
    import dataclasses

    from csgcheck.harness.renderers.povray_limits import REFLECTED_CUT_DETAIL
    from csgcheck.scenes.request import Specular

    s = case("reflected_specular_cut")
    cmp = compare(s, RenderRequest(), [REF, "pov"])
    assert unexplained(cmp, ["pov"]) == []
    (flag,) = [f for f in cmp.flags if f.detail == REFLECTED_CUT_DETAIL]
    assert flag.diagnosis is Diagnosis.SPECULAR_CUT and flag.area > 20
    direct = dataclasses.replace(s, environment=dataclasses.replace(s.environment, rdepth=1))
    models = (Specular.THESIS, Specular.BLINN)
    thesis, blinn = (cmp.reference(specular=k).colour[flag.mask] for k in models)
    assert np.abs(thesis - blinn).max() > 0.01  # the cut matters there with reflection
    thesis, blinn = (cmp.reference(scene=direct, specular=k).colour[flag.mask] for k in models)
    assert np.abs(thesis - blinn).max() < 1e-6  # and not without it


def test_a_tiny_scene_seen_from_inside_is_rescaled_under_pov_ray_s_inside_rules():
    """A scene 0.01 across with the eye inside a PLANE's half-space: POV-Ray's render of it
    rescaled to unit size is compared with the reference under POV-Ray's rules inside a
    solid (which no scale changes), and explains what the tolerances did not."""
    s = case("tiny_scene_eye_inside_plane")
    assert limits.solids_around_eye(s)
    cmp = compare(s, RenderRequest(), [REF, "pov"])
    assert unexplained(cmp, ["pov"]) == []
    assert any(f.diagnosis is Diagnosis.POV_ABSOLUTE_SIZE and f.category.value == "shading" for f in cmp.flags)


def test_a_tie_of_coincident_faces_in_the_edge_band_is_decided_by_the_nudge():
    """Two boxes sharing a face, intersected, a few pixels on screen: POV-Ray shows the
    ground through the shared face (its inside tests reject both), all in the edge band,
    which the edge-shift check read as the ground's silhouette moving. The rays cross two
    coincident surfaces there, and POV-Ray nudged shows a face: no edge moved."""
    from csgcheck.harness.judge import diagnose

    s = case("intersection_of_flush_boxes")
    cmp = compare(s, RenderRequest(), [REF, "pov"])
    pov, ref = cmp.render("pov"), cmp.ref
    hole = (pov.ids == 3) & (ref.ids >= 0) & (ref.ids != 3)  # the ground, P7, through the boxes
    assert hole.sum() >= 5
    nudge = diagnose.nudge_for(s, limits.precision_units(povray_limits.RELATIVE_PRECISION, s))
    assert diagnose.coincident_pixels(s, cmp.size, hole, ref.depth)[0].all()
    assert (cmp.render("pov", nudge=nudge, shaded=False).ids[hole] != 3).all()
    assert cmp.status == "agree"


def test_an_edge_a_tessellated_sphere_cuts_moves_with_its_polygons():
    """A ground face cut by a sphere: the mesh's rim is the inscribed polygon's, 0.1 px
    inside at 384x240 though neither the ground nor the polygon beyond is curved. The
    allowance follows the sphere whose surface the edge's hits lie on
    (regions.cutting_deviation); the edge is judged at two sizes."""
    from csgcheck.harness.judge.regions import cutting_deviation

    s = case("ground_face_cut_by_sphere")
    for size in ((96, 60), (384, 240)):
        cmp = compare(s, RenderRequest(size=size), [REF, "mesh"])
        assert unexplained(cmp, ["mesh"]) == [], size
    mesh = cmp.outputs["mesh"]  # with the deviations the judge granted
    rim = (cmp.ref.ids == 3) & (mesh.ids == 1)  # the ground's face shown as the polygon below
    assert rim.sum() >= 5
    assert cutting_deviation(s, rim, cmp.ref.ids, cmp.ref.depth, mesh.deviation_px) == mesh.deviation_px[0]
    assert cutting_deviation(s, cmp.ref.ids == 1, cmp.ref.ids, cmp.ref.depth, mesh.deviation_px) == 0.0


def test_embree_s_ill_conditioned_triangles_are_intersected_in_float64():
    """A PLANE's slab face cut by a united box: manifold3d triangulates it with a sliver from
    corner to corner through the hole. Embree's float32 test puts its hit at 692 instead of
    422 (the ground behind showed on 172 pixels); the error bound finds the sliver, float64
    finds 422, and the mesh now names the pixels as the reference does."""
    from embreex import rtcore_scene as rtcs
    from embreex.mesh_construction import TriangleMesh as EmbreeMesh

    from csgcheck.harness.renderers.mesh import ILL_CONDITIONED, MAX_SLAB_RADIUS, exact_hits, t_error_bound
    from csgcheck.scenes.geometry import scene_extent
    from csgcheck.translators import mesh as meshes

    s = case("slab_sliver_triangle")
    size = (96, 60)
    cam = Camera.from_scene(s, size)
    ms = meshes.build(s, RenderRequest().resolved(s).tessellation_px, size, MAX_SLAB_RADIUS * scene_extent(s)[0])
    tm = meshes.triangles(ms, separate=True)
    rel = tm.vertices - np.array(cam.eye)
    a, b, c = (rel[tm.triangles[:, k]] for k in range(3))
    d = cam.ray_directions()[51, 34][None]
    t, k = exact_hits(a, b, c, d)
    # P4, the plane, where the ray meets it: normal . (eye + t d) + offset = 0, solved exactly
    plane = s.primitives[2]
    n = np.array(plane.normal)
    exact = -(n @ np.array(cam.eye) + plane.offset) / (n @ d[0])
    assert abs(t[0] - exact) < 1e-6 * exact and tm.primitive[k[0]] == 2 and plane.kind == "PLANE"
    sliver = k[0]
    assert t_error_bound(a, b, c)[sliver] > 100 * ILL_CONDITIONED
    es = rtcs.EmbreeScene()
    EmbreeMesh(es, np.stack([a[sliver], b[sliver], c[sliver]]).astype(np.float32), np.array([[0, 1, 2]], np.int32))
    embree_t = es.run(np.zeros((1, 3), np.float32), d.astype(np.float32), output=1)["tfar"][0]
    assert abs(embree_t - t[0]) > 100  # float32 alone is far off
    assert np.median(t_error_bound(a, b, c)) < ILL_CONDITIONED  # most triangles stay with Embree
    cmp = compare(s, RenderRequest(size=size), [REF, "mesh"])
    assert cmp.status == "agree" and cmp.classification["mesh"].agreement > 0.99


def test_a_straight_edge_on_the_pixel_grid_stays_within_the_tessellation_envelope():
    """A vertical cylinder seen level: its side's silhouette runs along a pixel column, so
    the inscribed prism flips the whole column or none (0.42 px mean over the silhouette,
    beyond any fraction-of-a-pixel allowance). Those pixels match the reference with the
    cylinder's radius less its deviation; a cylinder drawn 15 % wider (about two pixels) still shows."""
    import dataclasses

    from csgcheck.scenes import transform

    s = case("cylinder_edge_on_pixel_grid")
    cmp = compare(s, RenderRequest(), [REF, "mesh"])
    # no flag; the cylinder's 220 px are mostly edge and tessellation band at 96x60, too little
    # compared pixel by pixel to say more: not checked (issue 39)
    assert not cmp.flags and cmp.status == "not checked" and "mesh" in cmp.not_checked
    mesh = cmp.outputs["mesh"]  # with the deviations the judge granted
    column = (cmp.ref.ids == 0) & (mesh.ids != 0)
    assert column.sum() >= 12
    inner = cmp.reference(scene=transform.inscribed(s, mesh.deviation, 1)).ids
    assert (inner[column] == mesh.ids[column]).all()
    # a reference drawing the cylinder 15 % wider: its extra pixels are mostly outside the envelope
    from csgcheck.reference_renderer import raycast

    prims = tuple(dataclasses.replace(p, radius=1.15 * p.radius) if p.kind == "CYLINDER" else p for p in s.primitives)
    wider = dataclasses.replace(s, primitives=prims)
    faulty = raycast.render(wider, RenderRequest()).ids
    extra = (faulty == 0) & (mesh.ids != 0)
    faulty_inner = raycast.render(transform.inscribed(wider, mesh.deviation, 1), RenderRequest()).ids
    assert extra.sum() > column.sum() and (faulty_inner[extra] == mesh.ids[extra]).mean() < 0.5


def test_polarities_and_the_inscribed_scene():
    """A primitive subtracted an odd number of times has polarity -1; ``inscribed`` shrinks
    only the curved primitives of the polarity asked for."""
    from csgcheck.scenes import transform

    s = case("notch_flush_with_box")  # (P5 - P6) + P3, with the cone P2 standalone
    names = [p.name for p in s.primitives]
    signs = {names[i]: v for i, v in transform.polarities(s).items()}
    assert signs == {"P5": 1, "P6": -1, "P3": 1, "P2": 1}
    dev = {i: 1e-5 for i, p in enumerate(s.primitives)}
    plus, minus = transform.inscribed(s, dev, 1), transform.inscribed(s, dev, -1)
    radius = {p.name: p.radius for p in plus.primitives if p.kind in ("SPHERE", "CONE")}
    assert radius["P3"] == s.primitives[names.index("P3")].radius - 1e-5  # sphere, in the tree, +1
    assert radius["P2"] == s.primitives[names.index("P2")].radius - 1e-5  # standalone counts as +1
    assert minus == s  # the only subtracted primitive is a box: nothing to shrink


def test_openscad_s_near_plane_keeps_a_lamp_near_the_eye():
    """A lamp 8000 from the eye, the primitives 34000: OpenSCAD's near plane (0.1 of the
    view distance, GLView.cc:93) was set from the primitives alone and clipped the lamp.
    The view distance now counts the lamps, and OpenSCAD shows it."""
    from csgcheck.translators import scad

    s = case("lamp_near_eye")
    (lamp,) = s.lamps
    gap = float(np.linalg.norm(np.array(s.observer.obspos) - np.array(lamp.loc))) - lamp.radius
    assert openscad_limits.SCAD_NEAR * scad.view(s)["vpd"] < gap
    cmp = compare(s, RenderRequest(), [REF, "scad"])
    assert cmp.status == "agree"
    assert (cmp.render("scad").ids == -2).sum() > 30  # the lamp's pixels


def test_openscad_s_far_plane_edge_is_predicted_within_the_rasteriser_s_precision():
    """On the horizon row the ground lies just inside OpenSCAD's far plane (100 view
    distances, GLView.cc:93) and OpenSCAD shows the background: the clipped edge is within
    1/16 px of the pixel centres, finer than the window positions OpenGL guarantees. The
    band is that row alone: the rows below, far from the edge, are still compared."""
    from csgcheck.translators import scad

    s = case("scad_far_plane_horizon")
    cmp = compare(s, RenderRequest(), [REF, "scad"])
    assert unexplained(cmp, ["scad"]) == []
    size = (s.resolution.xres, s.resolution.yres)
    far = openscad_limits.SCAD_FAR * scad.view(s)["vpd"]
    edge = openscad_limits.near_far_edge(s, size, cmp.ref, far)
    assert np.unique(np.nonzero(edge)[0]).tolist() == [3]  # the horizon row
    z = limits.eye_z(s, size, cmp.ref)
    assert np.all(z[edge] < far) and np.all(z[edge] > 0.99 * far)
    # a far plane just beyond the ground's farthest hit puts the band on that row; nothing
    # predicts the cylinder's silhouette, whose grazing tangent planes would reach any plane
    assert not (openscad_limits.near_far_edge(s, size, cmp.ref, 1.001 * z.max()) & (cmp.ref.ids == 0)).any()


def test_openscad_s_coincident_face_over_a_notch_is_decided_by_the_nudge():
    """A box minus a quarter of itself, three faces flush, a few pixels across: OpenCSG
    draws the coincident face over the notch, all in the edge band (9 % of it). The rays
    cross coincident surfaces there and OpenSCAD nudged shows the notch, so those pixels
    are a coincidence's, not edges that moved."""
    s = case("notch_flush_with_box")
    cmp = compare(s, RenderRequest(), [REF, "scad"])
    assert cmp.classification["scad"].agreement < 1.0
    assert unexplained(cmp, ["scad"]) == []


def test_a_blank_preview_is_right_where_the_inscribed_scene_shows_nothing():
    """Two spheres intersected cover one pixel in the reference; OpenSCAD's inscribed polygons
    cover none and its preview is blank. The smallest picture its tessellation may draw, the
    reference with the spheres shrunk by their deviation, shows nothing either, so the blank
    is no failure; an exact renderer's blank would still be one."""
    from csgcheck.harness.judge.compare import _required_pixels
    from csgcheck.harness.renderers.interface import RenderOutput

    s = case("scad_blank_one_pixel_lens")
    cmp = compare(s, RenderRequest(), [REF, "scad"])
    assert int((cmp.ref.ids >= 0).sum()) >= 1 and cmp.render("scad").timings.get("blank")
    # no failure; one pixel of model is too little to compare: not checked (issue 39), never "agree"
    assert cmp.failures == {} and not cmp.flags and cmp.status == "not checked"
    window = (0, cmp.size[0], 0, cmp.size[1])
    assert _required_pixels(cmp, "scad", cmp.outputs["scad"], window) == 0
    assert _required_pixels(cmp, "exact", RenderOutput("exact"), window) == int((cmp.ref.ids >= 0).sum())


#: Faults planted where a case's clean comparison uses no explanation: one per part of the
#: picture a finding is about (which surface shows, the CSG, a shadow, a primitive's size, the
#: ambient light every lit surface shows).
NEARBY_FAULTS = (
    "swap-union-intersection",
    "no-shadows",
    "sphere-larger",
    "box-v2-v3-swap",
    "camera-shift",
    "no-ambient",
)


#: Cases whose feature no planted fault changes where a renderer can see it, and why (the
#: test checks that none does). scad_tiny_polygon left it with OpenCASCADE in the pairing:
#: no-ambient changes 363 pixels there that no renderer witnessed before (explained for
#: each), and occt's colour witnesses and catches it.
NOTHING_SHOWS = {
    "edge_on_polygon": "the polygon covers no pixel centre, so no fault of it shows; the rest is sky",
}
#: Blind spots these tests found (issue 22), open: the fault shows and is not caught, and the
#: test checks that it still is not, so that a fix is noticed. Empty since OpenCASCADE
#: witnesses in colour (issue 42): the two it held, no-shadows in pov_huge_scene_rescaled and
#: pov_tiny_inside_plane, where POV-Ray loses the same shadows to its absolute tolerances so
#: that the faulty reference agreed with it, are caught by occt's exact shadows at any scale.
KNOWN_MISSES: set[tuple[str, str]] = set()
#: The pairing's renderers: the built-in ones and OpenCASCADE, the exact witness in colour.
PAIRING = [REF, *(r for r in BUILTIN if r != "ref"), "occt"]


@pytest.mark.parametrize("path", sorted(CASES.glob("*.rt")), ids=lambda p: p.stem)
def test_every_finding_keeps_a_fault_near_its_feature_caught(path):
    """Each reduced fuzz case has a test that it compares with nothing unexplained; here, in
    the same scene, the planted faults that the explanations its clean comparison uses could
    hide (csgcheck.harness.studies.selftest.GUARDS), and a few classic ones, are flagged wherever they change
    the picture, and at least one of them does (issue 22: a clean result earns nothing by
    explaining everything)."""
    from csgcheck.harness.judge.flags import Verdict
    from csgcheck.harness.renderers import RenderCache

    scene = scenes.read(path)
    cache = RenderCache()
    # up to four times the case's own size, 192 pixels wide at most: a reduced case is a few
    # dozen pixels across; the reference's generic program, as fuzzing runs it (one build
    # per fault for every case: REF)
    scale = max(1, min(4, 192 // scene.resolution.xres))
    size = (scale * scene.resolution.xres, scale * scene.resolution.yres)
    renderers = PAIRING
    clean = compare(scene, RenderRequest(size=size), renderers, cache=cache)
    kinds = {f.diagnosis for f in clean.flags if f.verdict is Verdict.EXPLAINED}
    faults = dict.fromkeys(f for kind in kinds for f in selftest.GUARDS[kind])
    faults.update(dict.fromkeys(NEARBY_FAULTS))
    rows = selftest.run(scene, list(faults), size, cache=cache, renderers=renderers)
    known = {f for c, f in KNOWN_MISSES if c == path.stem}
    assert [selftest.describe(r) for r in rows if not r.ok and r.fault not in known] == []
    assert {r.fault for r in rows if not r.ok} == known
    assert any(r.relevant for r in rows) != (path.stem in NOTHING_SHOWS)
