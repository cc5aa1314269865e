"""Surfaces that touch, tangent, under a tessellated renderer (found by importing OpenSCAD's
example022): a sphere and a cylinder of one radius part by only s^2/2r at s from their
contact circle, so the inscribed meshes' depth deviation delta moves the boundary between
them by up to sqrt(2 r delta) along the surface, pixels where the deviation is a fraction
of one. The judge explains such a boundary where, at every pixel it counts, the primitive
the tessellated renderer shows passes within the two primitives' deviations of the
reference's visible point (``diagnose.within_deviations``), and nowhere else: a sphere drawn
larger than that, in the renderer's input or the reference's, stays flagged."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest

from csgcheck import scenes
from csgcheck.harness.cli import main
from csgcheck.harness.judge import diagnose
from csgcheck.harness.judge.compare import compare
from csgcheck.harness.judge.flags import Category, Diagnosis, Kind, Verdict
from csgcheck.harness.judge.regions import hit_points
from csgcheck.harness.renderers.mesh import MeshCaster
from csgcheck.scenes import transform
from csgcheck.scenes.inside import surface_distance
from csgcheck.scenes.model import Box, CsgLine, Cylinder, Ground, Lamp, Material, Observer, Sphere
from csgcheck.scenes.request import RenderRequest

PLAIN = Material("M", "DUZ", (0.2, 0.2, 0.2), (0.7, 0.5, 0.3), (0.2, 0.2, 0.2), 10.0)
RED = Material("R", "DUZ", (0.2, 0.05, 0.05), (0.8, 0.2, 0.15), (0.3, 0.3, 0.3), 12.0)
TEAL = Material("T", "DUZ", (0.05, 0.2, 0.2), (0.15, 0.6, 0.55), (0.2, 0.2, 0.3), 8.0)
EXAMPLE022 = Path("/usr/share/openscad/examples/Old/example022.scad")


def _scene(prims, lines, size=(320, 200), eye=(450.0, -850.0, 300.0), tilt=8.0) -> scenes.Scene:
    base = scenes.load("goruntu2")
    return dataclasses.replace(
        base,
        resolution=dataclasses.replace(base.resolution, xres=size[0], yres=size[1]),
        observer=Observer(3.5, eye, -25.0, tilt),
        materials=(PLAIN, RED, TEAL),
        lamps=(Lamp((-1000.0, -800.0, 1000.0), 30.0, (1.0, 1.0, 1.0)),),
        primitives=tuple(prims),
        csg=tuple(lines),
    )


def capsule(r: float = 60.0, size=(320, 200), **view) -> scenes.Scene:
    """A cylinder along x with a sphere of its radius at each end, united: tangent along
    the two rims."""
    prims = [
        Ground("M", "G"),
        Cylinder((-100.0, 0.0, 150.0), (1.0, 0.0, 0.0), r, 200.0, "T", "Y"),
        Sphere((-100.0, 0.0, 150.0), r, "R", "SA"),
        Sphere((100.0, 0.0, 150.0), r, "R", "SB"),
    ]
    lines = [CsgLine("Y", "P", "SA", "P", "+", "U0"), CsgLine("U0", "C", "SB", "P", "+", "U1")]
    return _scene(prims, lines, size, **view)


def rounded_box(r: float = 60.0) -> scenes.Scene:
    """example022's roundedBox at size 200: three boxes, twelve edge cylinders and eight
    corner spheres of radius ``r``, united; each sphere tangent to three cylinders."""
    s, c = 100.0, 100.0 - r
    prims = [
        Box((-c, -c, -s), (2 * c, 0, 0), (0, 2 * c, 0), (0, 0, 2 * s), "T", "B1"),
        Box((-s, -c, -c), (2 * s, 0, 0), (0, 2 * c, 0), (0, 0, 2 * c), "T", "B2"),
        Box((-c, -s, -c), (2 * c, 0, 0), (0, 2 * s, 0), (0, 0, 2 * c), "T", "B3"),
    ]
    for k, (u, v) in enumerate((u, v) for u in (-c, c) for v in (-c, c)):
        prims += [
            Cylinder((u, v, -c), (0, 0, 1), r, 2 * c, "R", f"Z{k}"),
            Cylinder((-c, u, v), (1, 0, 0), r, 2 * c, "R", f"X{k}"),
            Cylinder((u, -c, v), (0, 1, 0), r, 2 * c, "R", f"W{k}"),
        ]
    corners = [(x, y, z) for x in (-c, c) for y in (-c, c) for z in (-c, c)]
    prims += [Sphere(corner, r, "M", f"S{k}") for k, corner in enumerate(corners)]
    prims = [dataclasses.replace(p, loc=(p.loc[0], p.loc[1], p.loc[2] + 150.0)) for p in prims]
    names = [p.name for p in prims]
    lines = [CsgLine(names[0], "P", names[1], "P", "+", "U1")]
    lines += [CsgLine(f"U{k}", "C", n, "P", "+", f"U{k + 1}") for k, n in enumerate(names[2:], 1)]
    return _scene(prims, lines, eye=(450.0, -850.0, 600.0), tilt=20.0)


class LargerSpheres(MeshCaster):
    """The mesh caster given the scene with every sphere ``factor`` times larger: a
    tessellated renderer drawing a primitive at another size, with its own measured
    deviations (of the mesh of what it was given)."""

    def __init__(self, factor: float):
        self.factor = factor
        self.label = f"mesh, spheres x{factor}"

    def render(self, scene, request):
        prims = tuple(
            dataclasses.replace(p, radius=p.radius * self.factor) if isinstance(p, Sphere) else p
            for p in scene.primitives
        )
        return super().render(dataclasses.replace(scene, primitives=prims), request)


def _tessellated(cmp):
    return [name for name, out in cmp.outputs.items() if out.deviation]


def _assert_evidence(cmp) -> int:
    """Every flag explained as within the deviations is so at each of its pixels: the other
    renderer's primitive's true surface lies within the two deviations of the reference's
    visible point (recomputed here from the scene, not read from the flag). Returns how
    many such flags there are."""
    flags = [f for f in cmp.flags if f.diagnosis is Diagnosis.WITHIN_DEVIATIONS]
    points, _ = hit_points(cmp.scene, cmp.ref.ids, cmp.ref.depth)
    for f in flags:
        out = cmp.outputs[f.renderer]
        assert f.explained and f.category is Category.CLASSIFICATION
        for a, b, q in zip(cmp.ref.ids[f.mask], out.ids[f.mask], points[f.mask], strict=True):
            allowed = out.deviation.get(int(a), 0.0) + out.deviation.get(int(b), 0.0)
            assert allowed > 0
            assert surface_distance(cmp.scene.primitives[int(b)], q[None])[0] < 1.01 * allowed
        assert "within" in f.detail and "sqrt(2 r delta)" in f.detail
    return len(flags)


@pytest.mark.parametrize(
    "scale, shift", [(1.0, (0.0, 0.0, 0.0)), (1e-3, (0.0, 0.0, 0.0)), (1e3, (0.0, 0.0, 0.0)), (1.0, (1e3, -2e3, 0.0))]
)
def test_a_tangent_capsule_is_explained_at_any_scale_and_offset(scale, shift):
    """Before: each sphere's and the cylinder's edges along their contact lay 0.44-0.46 px
    off the mesh's, over the 0.37 px its deviation allows: unexplained edge shifts."""
    scene = transform.similarity(capsule(), scale, shift)
    cmp = compare(scene, RenderRequest(), ["ref", "mesh"])
    assert not cmp.unexplained, [f.detail for f in cmp.unexplained]
    assert _assert_evidence(cmp) >= 1
    assert any(f.kind is Kind.EDGE_SHIFT for f in cmp.flags if f.diagnosis is Diagnosis.WITHIN_DEVIATIONS)


def test_openscad_rounded_box_is_explained_for_openscad_and_the_mesh():
    """example022's rounded box built here (r 60 at size 200): 8 unexplained edge shifts
    for each tessellated renderer before, at the spheres' contacts with the cylinders."""
    cmp = compare(rounded_box(), RenderRequest(), ["ref", "scad", "mesh"])
    assert set(_tessellated(cmp)) == {"scad", "mesh"}
    assert not cmp.unexplained, [f.detail for f in cmp.unexplained]
    assert _assert_evidence(cmp) >= 2
    assert {f.renderer for f in cmp.flags if f.diagnosis is Diagnosis.WITHIN_DEVIATIONS} == {"scad", "mesh"}


def test_openscad_example022_imported_is_explained(tmp_path):
    """The shipped model itself, imported as meant: its 7 flags of one surface of a union
    under two names stay, and its 8 edge shifts (0.40-0.77 px, 0.37 px allowed) are now
    explained at the tangent contacts, the distances as evidence."""
    out = tmp_path / "example022.rt"
    assert main(["import", str(EXAMPLE022), "-o", str(out)]) == 0
    cmp = compare(scenes.read(out), RenderRequest(), ["ref", "scad", "mesh"])
    assert not cmp.unexplained, [f.detail for f in cmp.unexplained]
    united = [f for f in cmp.flags if f.diagnosis is Diagnosis.UNITED_SURFACES]
    # scad 6, mesh 4 since issue 44 framed imports by the solid as evaluated (5 before: the
    # camera framed the primitives as written, the model smaller in the picture)
    assert len(united) == 10 and all(f.explained for f in united)
    within = [f for f in cmp.flags if f.diagnosis is Diagnosis.WITHIN_DEVIATIONS]
    assert len(within) == 8 and {f.renderer for f in within} == {"scad", "mesh"}
    assert _assert_evidence(cmp) == 8


def test_a_boundary_moved_past_the_tessellation_band_is_explained_region_by_region():
    """Seen close (the spheres 60 px across at 640x400), the contact's boundary moves by
    more than the ceil(d) + 1 pixels of the tessellation band: ID regions, unexplained
    before ("no coincident surfaces"), explained where every pixel is within the deviations."""
    scene = capsule(size=(640, 400), eye=(150.0, -400.0, 150.0), tilt=0.0)
    cmp = compare(scene, RenderRequest(), ["ref", "mesh"])
    assert not cmp.unexplained, [f.detail for f in cmp.unexplained]
    regions = [f for f in cmp.flags if f.diagnosis is Diagnosis.WITHIN_DEVIATIONS and f.kind is Kind.REGION]
    assert regions and _assert_evidence(cmp) >= len(regions)


def test_within_deviations_counts_only_surfaces_closer_than_the_deviations():
    """The criterion itself, on the reference's picture of the capsule with a made-up other
    ID map: the cylinder's pixels renamed as a sphere count only where that sphere's surface
    passes within the two deviations of the visible point; with no deviation (an exact
    renderer) none do; the distances are returned as the evidence."""
    scene = capsule()
    ref = compare(scene, RenderRequest(), ["ref"]).ref
    y, sa, sb = 1, 2, 3
    cylinder = ref.ids == y
    other = np.where(cylinder, sb, ref.ids)
    deviation = {y: 0.6, sa: 0.6, sb: 0.6}
    within, distance = diagnose.within_deviations(scene, cylinder, ref, other, deviation)
    points, _ = hit_points(scene, ref.ids, ref.depth)
    true = surface_distance(scene.primitives[sb], points[cylinder])
    assert np.allclose(distance[cylinder], true)
    assert within.any() and not within.all()
    assert np.all(true[within[cylinder]] < 1.2 + 1e-6)
    assert not within[cylinder][true > 1.21].any()
    assert not diagnose.within_deviations(scene, cylinder, ref, other, {})[0].any()


@pytest.mark.parametrize("factor", [1.02, 1.03])
def test_a_sphere_drawn_larger_at_a_tangent_contact_is_still_flagged(factor):
    """The mesh caster given spheres 2 % and 3 % larger (deviations about 0.5 % of the
    radius each at 640x400): the spheres bulge out of the cylinder farther than the
    deviations, and their edges move on the ground too; unexplained classification flags."""
    cmp = compare(capsule(size=(640, 400)), RenderRequest(), ["ref", LargerSpheres(factor)])
    bad = [f for f in cmp.unexplained if f.category is Category.CLASSIFICATION]
    assert bad and any("sphere" in s["other"] or "sphere" in s["reference"] for f in bad for s in f.sides)
    regions = [f for f in bad if f.kind is Kind.REGION]
    assert regions and any("the rest beyond" in f.detail for f in regions)


def test_overlapping_spheres_one_drawn_larger_are_flagged():
    """Not tangent: two spheres crossing, the second 3 % larger in the mesh's input."""
    prims = [
        Ground("M", "G"),
        Sphere((-40.0, 0.0, 100.0), 70.0, "R", "S1"),
        Sphere((50.0, 0.0, 100.0), 60.0, "T", "S2"),
    ]
    scene = _scene(prims, [CsgLine("S1", "P", "S2", "P", "+", "U")])
    assert compare(scene, RenderRequest(), ["ref", "mesh"]).status == "agree"
    cmp = compare(scene, RenderRequest(), ["ref", LargerSpheres(1.03)])
    assert any(f.category is Category.CLASSIFICATION for f in cmp.unexplained)


def test_the_reference_s_spheres_one_percent_larger_stay_flagged_at_tangent_contacts():
    """The planted ``sphere-larger`` (csgcheck/reference_renderer/faults.py): at 320x200 the 1 % (0.6
    units) lies within the mesh's two deviations (0.6 + 0.6) at the contacts, so there only
    an exact renderer can witness it, and POV-Ray does; at 640x400 (0.29 each) the mesh does
    too."""
    faulty = RenderRequest(faults=frozenset({"sphere-larger"}))
    cmp = compare(capsule(), faulty, ["ref", "pov", "mesh"])
    assert any(f.renderer == "pov" and f.category is Category.CLASSIFICATION for f in cmp.unexplained)
    close = compare(capsule(size=(640, 400)), faulty, ["ref", "mesh"])
    assert any(f.renderer == "mesh" and f.verdict is Verdict.UNEXPLAINED for f in close.flags)
