"""The OpenCASCADE renderer (issue 42 item 1): the B-rep builder's solids against the scene
model's own membership (``scenes.inside``) for every primitive kind and operator, its
volumes, its face labels; the renderer against the reference (``csgcheck compare`` exits 0);
a Boolean that OpenCASCADE fails becomes a renderer failure with OpenCASCADE's status; a
sphere 3 % larger in the builder is caught by the comparison."""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import numpy as np
import pytest

import csgcheck
from csgcheck import scenes
from csgcheck.harness.renderers import builtin, occt
from csgcheck.scenes import csg, transform
from csgcheck.scenes.geometry import scene_extent
from csgcheck.scenes.inside import inside_scene, surface_distance
from csgcheck.scenes.model import Box, Cone, CsgLine, Cylinder, Ground, Plane, Sphere
from csgcheck.scenes.request import RenderRequest
from csgcheck.translators import brep

from .conftest import run_csgcheck

BASE = scenes.load("goruntu2")
M = BASE.materials[0].type

#: One of each solid kind, tilted and sheared where the kind allows (a left-handed box too).
SPHERE = Sphere((0.0, 0.0, 50.0), 40.0, M, "S")
BOX = Box((-30.0, -20.0, 20.0), (60.0, 10.0, 0.0), (-15.0, 50.0, 5.0), (0.0, -10.0, 70.0), M, "B")
LEFT_BOX = Box((-30.0, -20.0, 20.0), (0.0, 50.0, 0.0), (60.0, 0.0, 0.0), (5.0, 5.0, 70.0), M, "L")
CYLINDER = Cylinder((10.0, -10.0, 5.0), (0.3, -0.2, 1.0), 25.0, 90.0, M, "Y")
CONE = Cone((-15.0, 10.0, 110.0), (0.2, 0.1, 1.0), 45.0, 100.0, M, "K")
#: The same cone moved: PLANE + ((sphere + box) - (cylinder + cone)) then comes out of
#: OpenCASCADE invalid (occt_limits: Boolean robustness).
BAD_CONE = dataclasses.replace(CONE, loc=(-5.0, 10.0, 120.0))
GROUND = Ground(M, "G")
PLANE = Plane((0.3, -0.4, 1.0, -60.0), M, "Q")


def _scene(prims, lines=()) -> scenes.Scene:
    return dataclasses.replace(BASE, primitives=tuple(prims), csg=tuple(lines))


def _line(a: str, ka: str, b: str, kb: str, op: str, out: str) -> CsgLine:
    return CsgLine(a, ka, b, kb, op, out)  # type: ignore[arg-type]


def _agree(scene: scenes.Scene, n: int = 400, seed: int = 0) -> None:
    """OpenCASCADE's classification of points away from every surface is the scene's."""
    model = brep.build(scene)
    rng = np.random.default_rng(seed)
    pts = rng.uniform(-80.0, 160.0, (n, 3))
    near = np.min([surface_distance(p, pts) for p in scene.primitives], axis=0) < 0.5
    pts = pts[~near]
    got = brep.classify(model.shape, pts) > 0
    want = inside_scene(scene, pts)
    assert want.any() and (~want).any(), "the sample must hold points inside and outside"
    assert np.array_equal(got, want), f"{int(np.sum(got != want))} of {len(pts)} points classified differently"


@pytest.mark.parametrize("prim", [SPHERE, BOX, LEFT_BOX, CYLINDER, CONE, GROUND, PLANE], ids=lambda p: p.name)
def test_each_primitive_is_the_scenes_solid(prim):
    _agree(_scene([prim]))


@pytest.mark.parametrize("op", ["+", "*", "-"])
def test_each_operator_is_table_5_1(op):
    """Every kind as an operand of every operator: (sphere op box) op' (cylinder op cone), and
    a half-space each side (PLANE op that, ground - it)."""
    prims = [SPHERE, BOX, CYLINDER, CONE, PLANE, GROUND]
    lines = [
        _line("S", "P", "B", "P", op, "C1"),
        _line("Y", "P", "K", "P", op, "C2"),
        _line("C1", "C", "C2", "C", "+" if op != "+" else "-", "C3"),
        _line("Q", "P", "C3", "C", op, "C4"),
    ]
    _agree(_scene(prims, lines))


def test_volumes_are_exact():
    """OpenCASCADE's volumes (BRepGProp) of the bounded kinds are their formulas', to 1e-9."""
    cases = {
        SPHERE: 4 / 3 * math.pi * SPHERE.radius**3,
        BOX: abs(np.linalg.det(np.array([BOX.v1, BOX.v2, BOX.v3]))),
        LEFT_BOX: abs(np.linalg.det(np.array([LEFT_BOX.v1, LEFT_BOX.v2, LEFT_BOX.v3]))),
        CYLINDER: math.pi * CYLINDER.radius**2 * CYLINDER.height,
        CONE: math.pi * CONE.radius**2 * CONE.height / 3,
    }
    for prim, want in cases.items():
        got = brep.volume(brep.build(_scene([prim])).shape)
        assert got == pytest.approx(want, rel=1e-9), prim.name


def test_faces_keep_their_primitive_and_surface_through_the_booleans():
    """goruntu1's gate (box P9 - box P6, bitten by spheres P8 and P5): every face of the
    result names a primitive of its tree and a surface that primitive has, and a point of the
    face lies on that primitive's surface; the subtrahend P6's faces that do not lie on P9's
    survive as its surfaces."""
    scene = scenes.load("goruntu1")
    model = brep.build(scene)
    kinds = {"SPHERE": {0}, "BOX": set(range(6)), "CONE": {0, 1}, "GROUND": {0, brep.CLIP_SURFACE}}
    seen = set()
    for k, (prim, surf) in enumerate(model.face_labels.labels):
        p = scene.primitives[prim]
        assert surf in kinds[p.kind], (p.name, surf)
        seen.add((p.name, surf))
        if surf != brep.CLIP_SURFACE:
            q = brep.face_point(model.face_labels.face(k))
            assert surface_distance(p, q[None])[0] < 1e-6, (p.name, surf)
    # the opening's walls x = -50, x = 100 and its roof z = 210 are P6's faces a1 = 0, a1 = 1,
    # a3 = 1; its faces y = -70, y = 230, z = 60 lie on P9's and are gone (regularised)
    assert {("P6", s) for s in (0, 1, 5)} <= seen and not {("P6", s) for s in (2, 3, 4)} & seen
    tree_leaves = {leaf.name for tree in csg.forest(scene) for leaf in csg.leaves(tree)}
    assert {name for name, _ in seen} <= tree_leaves


def test_half_spaces_are_clipped_to_the_box():
    """A half-space ends at the clipping box: 1000 scene sizes about the scene and the eye."""
    scene = _scene([SPHERE, GROUND])
    model = brep.build(scene)
    lo, hi = np.array(model.bounds.lo), np.array(model.bounds.hi)
    margin = brep.CLIP_MARGIN * scene_extent(scene)[0]
    eye = np.array(scene.observer.obspos)
    assert np.all(lo <= eye - margin) and np.all(hi >= eye + margin)
    clipped = (hi[0] - lo[0]) * (hi[1] - lo[1]) * (0.0 - lo[2])
    assert brep.volume(model.shape) == pytest.approx(clipped + 4 / 3 * math.pi * SPHERE.radius**3, rel=1e-9)


FUZZ = Path(__file__).resolve().parent / "fuzz_cases"


def test_a_clipping_box_face_is_never_the_planes_surface():
    """tiny_scene_eye_inside_plane's PLANE cuts the clipping box's corners into right
    triangles, the middle of whose parameter range lies on the cut: a box face labelled by
    that point was the PLANE's surface 0. Every face labelled 0 lies on the plane (normal
    along it), every clipping face off it."""
    scene = scenes.read(FUZZ / "tiny_scene_eye_inside_plane.rt")
    model = brep.build(scene, fuse_roots=False)
    labels = model.local.face_labels
    plane = np.array(scene.primitives[0].normal)
    for k, (prim, surf) in enumerate(labels.labels):
        if prim != 0:
            continue
        n = occt.Caster(model.local.shape, labels, model.frame).normal(k, (0.0, 0.0))
        assert (abs(float(n @ plane)) > 1 - 1e-9) == (surf == 0), (k, surf, n)


def test_a_ray_leaving_the_clipping_box_inside_a_half_space_is_a_miss():
    """From inside PLANE - GROUND, along the wedge's recession direction, the reference's
    span never ends (halfspace.cl: BIG, NO_SURFACE): background, black. OpenCASCADE's solid
    ends at the clipping box, whose face is no surface of the scene."""
    scene = scenes.read(FUZZ / "tiny_scene_eye_inside_plane.rt")
    request = RenderRequest(size=(8, 5)).resolved(scene)
    shader = occt.Shader(scene, brep.build(scene, fuse_roots=False), request)
    eye = np.array(scene.observer.obspos)
    assert inside_scene(scene, eye[None])[0]
    d = -np.array(scene.primitives[0].normal)  # into the plane's half-space, upwards
    assert d[2] > 0
    tr = shader.trace(eye, d[None])
    assert tr.ids[0] == -1 and not tr.colour.any()


def test_feelers_from_inside_overlapping_solids_are_shadowed():
    """slab_sliver_triangle: the ground (its own top-level solid) seen from inside BOX +
    PLANE, whose half-space holds all three lamps: the reference blocks every feeler that
    starts inside a solid (csg.cl MODE_ANY), so the ground shows ambient only. The feelers
    cross no face; their ends are classified per top-level solid: on the compound of the
    overlapping solids OpenCASCADE's classifier found some outside, lighting half the
    ground."""
    scene = scenes.read(FUZZ / "slab_sliver_triangle.rt")
    size = (48, 30)
    request = RenderRequest(size=size).resolved(scene)
    shader = occt.Shader(scene, brep.build(scene, fuse_roots=False), request)
    ends = np.array([lp.loc for lp in scene.lamps]) - np.array([[3.0, 0.0, 3.0]])
    assert inside_scene(scene, ends).all()
    assert shader.inside_any(shader.frame.to_local(ends)).all()
    out = occt.render_arrays(scene, request)
    ground = out.ids == 3
    ambient = np.array(scene.ambient.intens) * np.array(scene.material("M2").ambrfl)
    assert ground.sum() > 300
    tiles = np.array([scene.material("M2").check.tile1, scene.material("M2").check.tile2])
    lit = out.colour[ground] > 0.8 * ambient * tiles.max(axis=0) + 1e-6
    assert not lit.any(axis=1).any()


def test_renderer_agrees_with_the_reference_on_a_bundled_scene():
    res = run_csgcheck(["compare", "goruntu2", "--renderers", "occt", "--size", "48x30"])
    assert res.returncode == 0, res.stdout + res.stderr
    assert "OpenCASCADE (exact B-rep)" in res.stdout and "agree" in res.stdout


def test_a_failed_boolean_is_a_renderer_failure():
    """OpenCASCADE's union of a PLANE with (sphere + box) - (cylinder + cone) is invalid for
    this cone: the render fails naming the CSG line and OpenCASCADE's alerts, draws nothing."""
    lines = [
        _line("S", "P", "B", "P", "+", "C1"),
        _line("Y", "P", "K", "P", "+", "C2"),
        _line("C1", "C", "C2", "C", "-", "C3"),
        _line("Q", "P", "C3", "C", "+", "C4"),
    ]
    scene = _scene([SPHERE, BOX, CYLINDER, BAD_CONE, PLANE], lines)
    out = builtin("occt").render(scene, RenderRequest(size=(24, 15)))
    assert not out.ok and out.colour is None and out.ids is None
    assert "CSG line 4 'Q P C3 C + C4'" in out.failure, out.failure
    assert "BRepCheck_Analyzer" in out.failure and "BOPAlgo_AlertFaceBuilderUnusedEdges" in out.failure


def test_scales_far_from_millimetres_build_the_same_solid():
    """goruntu1 scaled by 1e4 and by 1e-4 and moved by 1e7: OpenCASCADE works in a frame
    100 units across (brep.Frame), so its absolute tolerances do not break the half-space's
    clipping (in scene units, 1e4 made the ground a whole box about the eye)."""
    g1 = scenes.load("goruntu1")
    rng = np.random.default_rng(3)
    for scale, shift in ((1e4, (0.0, 0.0, 0.0)), (1e-4, (0.0, 0.0, 0.0)), (1.0, (1e7, -1e7, 0.0))):
        scene = transform.similarity(g1, scale, shift)
        model = brep.build(scene)
        lo, hi = _finite_box(scene)
        pts = lo + (hi - lo) * rng.random((300, 3))
        near = np.min([surface_distance(p, pts) for p in scene.primitives], axis=0) < 1e-3 * np.linalg.norm(hi - lo)
        pts = np.vstack([pts[~near], [scene.observer.obspos]])
        assert np.array_equal(brep.classify(model.shape, pts, 1e-9 * scale) > 0, inside_scene(scene, pts)), scale


def _finite_box(scene):
    from csgcheck.scenes.geometry import primitive_bounds

    boxes = [b for b in (primitive_bounds(p) for p in scene.primitives) if np.all(np.isfinite(b))]
    return np.min([b[:3] for b in boxes], axis=0), np.max([b[3:] for b in boxes], axis=0)


class _GrownSphere(occt.OpenCascade):
    """The renderer with sphere P1 of goruntu2 (the face) 3 % larger in its builder (1 % and
    2 % move its silhouette by under 0.3 pixel at 48x30: the judge's edge band holds them)."""

    name = "occt-grown"

    def render(self, scene, request):
        real = occt.brep.build

        def grown(s, grow=None, fuse_roots=True):
            return real(s, grow={s.primitive_index("P1"): 1.03}, fuse_roots=fuse_roots)

        occt.brep.build = grown
        try:
            return super().render(scene, request)
        finally:
            occt.brep.build = real


def test_a_planted_fault_in_the_geometry_is_caught():
    check = csgcheck.check("goruntu2", [_GrownSphere()], size=(48, 30))
    assert check.status == "unexplained", check
    assert any(f.renderer == "occt-grown" for f in check.unexplained)


def test_missing_extra_is_named():
    assert "csgcheck[occt]" in brep.MISSING
    assert brep.version().startswith("OpenCASCADE 8.0.")


def test_deep_trees_build_one_boolean_per_group():
    """A 40-deep chain of differences (one Boolean: the box minus 40 spheres) and a
    12-deep tree whose operator changes at every level (12 Booleans) are the scenes'
    solids (tools/make_occt_scenes.py's deep tree, smaller)."""
    import importlib.util
    from pathlib import Path

    spec = importlib.util.spec_from_file_location(
        "make_occt", Path(__file__).parent.parent / "tools" / "make_occt_scenes.py"
    )
    make = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(make)
    slab = Box((-100.0, -100.0, 0.0), (200.0, 0.0, 0.0), (0.0, 200.0, 0.0), (0.0, 0.0, 40.0), M, "SLAB")
    balls = [Sphere((-90.0 + 30.0 * (i % 7), -90.0 + 30.0 * (i // 7), 40.0), 9.0, M, f"S{i}") for i in range(40)]
    lines = [
        _line("SLAB" if i == 0 else f"C{i - 1}", "P" if i == 0 else "C", f"S{i}", "P", "-", f"C{i}") for i in range(40)
    ]
    chain = _scene([slab, *balls], lines)
    groups = [brep._group(node) for node in csg.postorder(csg.forest(chain)[0]) if isinstance(node, csg.Node)]
    assert max(len(g.operands) for g in groups) == 41
    _agree(chain, 600)
    mixed = make.deep_mixed(12)
    model = brep.build(mixed)
    rng = np.random.default_rng(5)
    pts = rng.uniform(-70.0, 70.0, (300, 3)) + np.array([0.0, 0.0, 70.0])
    pts = pts * 1e4 + np.array([3e7, -2e7, 0.0])
    near = np.min([surface_distance(p, pts) for p in mixed.primitives], axis=0) < 1e4 * 0.3
    pts = pts[~near]
    want = inside_scene(mixed, pts)
    assert want.sum() > 10 and (~want).sum() > 10
    assert np.array_equal(brep.classify(model.shape, pts, 1e-3) > 0, want)


def test_without_ocp_the_render_fails_saying_which_extra_to_install(monkeypatch):
    import sys

    monkeypatch.setitem(sys.modules, "OCP", None)  # as if the extra were not installed
    assert brep.version() == brep.MISSING
    out = builtin("occt").render(scenes.load("goruntu2"), RenderRequest(size=(24, 15)))
    assert not out.ok and "pip install 'csgcheck[occt]'" in out.failure
