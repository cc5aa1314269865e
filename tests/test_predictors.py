"""One judge, renderers that know themselves (issue 21): a renderer's documented limits
travel with its adapter as predictor objects, the judge applies them by no renderer's name,
and the tessellation allowances come from the mesh a renderer was given, measured."""

from __future__ import annotations

import dataclasses
import math
import re
from pathlib import Path

import pytest

from csgcheck import scenes
from csgcheck.harness.judge import compare as judge
from csgcheck.harness.renderers import OpenScad, PovRay
from csgcheck.harness.renderers.model import FULL
from csgcheck.harness.renderers.predictor import CoincidentShadowRays, predictors_of
from csgcheck.scenes.request import RenderRequest
from csgcheck.translators import mesh as meshes
from csgcheck.translators.tessellation import sphere_deviation

ROOT = Path(__file__).resolve().parent.parent
SIZE = (120, 75)


@dataclasses.dataclass
class Renamed:
    """POV-Ray under another name, with the predictors given (none: a renderer that
    documents nothing of itself)."""

    name: str
    predictors: tuple = ()
    inner: PovRay = dataclasses.field(default_factory=PovRay)
    label: str = "POV-Ray renamed"
    has_ids: bool = True
    waits: bool = True
    model = FULL

    @property
    def honours(self):
        return self.inner.honours

    @property
    def relative_precision(self):
        return self.inner.relative_precision

    def version(self) -> str:
        return self.inner.version()

    def render(self, scene, request):
        out = self.inner.render(scene, request)
        return dataclasses.replace(out, renderer=self.name)


def _summary(cmp, name: str) -> list[tuple]:
    return sorted(
        (f.category.value, f.kind.value, f.area, f.diagnosis_text, f.explained) for f in cmp.flags if f.renderer == name
    )


@pytest.fixture(scope="module")
def goruntu1():
    return scenes.load("goruntu1")


def test_the_judge_names_no_renderer():
    """No built-in renderer's name is a string in the judge's code: what is particular to a
    renderer comes from its adapter."""
    source = (ROOT / "csgcheck" / "harness" / "judge" / "compare.py").read_text()
    code = "\n".join(line for line in source.splitlines() if not line.lstrip().startswith("#"))
    code = re.sub(r'"""(?:.|\n)*?"""', "", code)  # docstrings may tell of the tools
    for name in ("pov", "scad", "mesh"):
        assert f'"{name}"' not in code and f"'{name}'" not in code, name


def test_a_renderer_s_predictors_travel_with_it_not_its_name(goruntu1):
    """POV-Ray under another name, carrying POV-Ray's predictors, is judged exactly as
    POV-Ray is (the same flags, the same explanations); without them, the specular cut its
    translation cannot express is no longer explained, and the run fails: the knowledge is
    the adapter's, not the judge's."""
    request = RenderRequest(size=SIZE)
    plain = judge.compare(goruntu1, request, ["pov"])
    renamed = judge.compare(goruntu1, request, [Renamed("mypov", predictors_of(PovRay()))])
    assert _summary(renamed, "mypov") == _summary(plain, "pov")
    assert any(f.diagnosis_text.startswith("specular cut") for f in renamed.flags)
    assert plain.status == renamed.status == "explained"
    bare = judge.compare(goruntu1, request, [Renamed("bare")])
    assert bare.status == "unexplained"
    assert not any(f.explained and f.diagnosis_text.startswith("specular cut") for f in bare.flags)
    assert set(plain.shading) == {"pov"} and set(renamed.shading) == {"mypov"}


def test_every_adapter_declares_what_the_judge_needs():
    """Each built-in adapter carries its model, predictors and precision; a renderer of your
    own gets the generic coincident-shadow test (it honours the nudge)."""
    from csgcheck.harness.renderers import ExternalRenderer, MeshCaster

    assert OpenScad().model.shaded is False and MeshCaster().model.shaded is False and PovRay().model == FULL
    assert OpenScad().relative_precision == 2.0**-22 and MeshCaster().relative_precision == 2.0**-23
    assert [type(p).__name__ for p in predictors_of(PovRay())][:2] == ["DocumentedRegions", "SpecularCut"]
    mine = ExternalRenderer("mine", ("true",))
    assert [type(p) for p in predictors_of(mine)] == [CoincidentShadowRays]


def test_open_scad_predictions_come_from_its_adapter():
    """With the eye inside a subtracted PLANE, OpenSCAD's adapter predicts the rays that
    PLANE decides (OpenCSG with the camera inside, with its source): the rays through the
    box it is subtracted from, not the frame (issue 39). The judge, asking its predictions
    and not its name, requires no pixel of it there (a blank preview would be right there),
    and with nearly every pixel of the model waived OpenSCAD is not checked."""
    s = scenes.read(ROOT / "tests" / "fuzz_cases" / "scad_eye_in_subtrahend.rt")
    cmp = judge.compare(s, RenderRequest(size=SIZE), ["scad"])
    (inside,) = [p for p in cmp.predictions if p.limit.name == "SCAD_EYE_INSIDE"]
    assert inside.renderer == "scad" and inside.source.startswith("OpenCSG doc/news.html")
    assert 0 < inside.mask.sum() < 0.1 * inside.mask.size  # bounded: the box's rays
    # the box P2 where P1 does not cover it: C2 = P2 - (P6 - P1), so P6 decides nothing where P1 is in
    assert inside.mask[cmp.ref.ids >= 0].mean() > 0.85
    window = (0, SIZE[0], 0, SIZE[1])
    assert (cmp.ref.ids >= 0).any()
    # what it must show is only what P6 cannot change (and it shows it: no failure, no flag)
    must = int(((cmp.ref.ids >= 0) & ~inside.mask).sum())
    assert judge._required_pixels(cmp, "scad", cmp.outputs["scad"], window) == must
    out = cmp.outputs["scad"]
    assert (
        out.ok and (out.ids[(cmp.ref.ids >= 0) & ~inside.mask] == cmp.ref.ids[(cmp.ref.ids >= 0) & ~inside.mask]).all()
    )
    assert not cmp.unexplained and "scad" in cmp.not_checked and cmp.status == "not checked"


def test_a_mesh_is_measured_against_the_true_surface():
    """The judge measures a tessellated renderer's mesh against the scene's true surface
    (judge/allowance.py): on the translators' meshes the vertices lie on it and the
    deviation equals the sagitta of the circle (cylinders, cones: rim and side) and the
    face-plane gap of manifold3d's sphere; a leaf swapped for one of fewer segments is a
    fault (coarser than asked) and its allowance stays what was asked, not what it
    measures; a sphere built 3 % larger has its vertices off the surface. A faulty mesh
    is granted no more than was asked, and less where it measures less."""
    import manifold3d as m3

    from csgcheck.harness.judge.allowance import FaultKind, granted, measure

    s = scenes.read(ROOT / "csgcheck" / "scenes" / "features.rt")
    ms = meshes.build(s, 0.25, SIZE)
    leaves = meshes.leaf_meshes(ms)
    assert set(leaves) == {i for i, t in enumerate(ms.tessellation) if t is not None}
    for i, (v, t) in leaves.items():
        p, tess = s.primitives[i], ms.tessellation[i]
        m = measure(p, v, t)
        assert m.vertex_offset < 1e-9 * p.radius
        if p.kind == "SPHERE":
            assert m.deviation == pytest.approx(sphere_deviation(p.radius, tess.segments), rel=1e-9)
        else:
            assert m.deviation == pytest.approx(p.radius * (1 - math.cos(math.pi / tess.segments)), rel=1e-9), p.kind
    clean = granted(s, SIZE, 0.25, leaves)
    assert clean.faults == () and set(clean.deviation) == set(leaves)
    sphere = next(i for i, p in enumerate(s.primitives) if p.kind == "SPHERE")
    p = s.primitives[sphere]
    for solid, kind in (
        (m3.Manifold.sphere(p.radius, 8).translate(p.loc), FaultKind.COARSER),
        (m3.Manifold.sphere(1.03 * p.radius, ms.tessellation[sphere].segments).translate(p.loc), FaultKind.OFF_SURFACE),
    ):
        ms.leaves[sphere] = solid.as_original()
        grant = granted(s, SIZE, 0.25, meshes.leaf_meshes(ms))
        assert [(f.prim, f.kind) for f in grant.faults] == [(sphere, kind)]
        measured = grant.measured[sphere].deviation
        assert grant.deviation[sphere] == min(ms.tessellation[sphere].deviation, measured)  # never above what was asked
        assert p.name in grant.faults[0].detail


@pytest.mark.parametrize("renderer", ["mesh", "scad"])
def test_tessellated_renderers_are_granted_what_the_scene_asks(renderer):
    """The mesh caster and OpenSCAD hand the judge the tolerance they were asked for and
    the meshes they drew, no deviation of their own; the comparison grants each curved
    primitive the deviation its asked tessellation leaves, in scene units and in pixels."""
    from csgcheck.harness.renderers import builtin

    s = scenes.read(ROOT / "csgcheck" / "scenes" / "features.rt")
    out = builtin(renderer).render(s, RenderRequest(size=SIZE))
    assert out.ok, out.failure
    assert out.tolerance_px == RenderRequest().tessellation_px and not out.deviation
    asked = meshes.build(s, RenderRequest().tessellation_px, SIZE).tessellation
    assert set(out.meshes) == {i for i, t in enumerate(asked) if t is not None}
    cmp = judge.compare(s, RenderRequest(size=SIZE), [renderer])
    granted = cmp.outputs[renderer]
    assert set(granted.deviation) == set(out.meshes)
    for i, dev in granted.deviation.items():
        assert dev == pytest.approx(asked[i].deviation, rel=1e-6)
        assert granted.deviation_px[i] == pytest.approx(asked[i].deviation_px, rel=1e-6)
    assert not [f for f in cmp.flags if f.kind.value == "tessellation"]
