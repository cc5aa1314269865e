"""One judge, renderers that know themselves (issue 21): a renderer's documented limits
travel with its adapter as predictor objects, the judge applies them by no renderer's name,
and the tessellation allowances come from the mesh a renderer was given, measured."""

from __future__ import annotations

import dataclasses
import math
import re
from pathlib import Path

import numpy as np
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
    """With the eye inside a primitive, OpenSCAD's adapter predicts its whole frame (OpenCSG
    with the camera inside, with its source), and the judge, asking its predictions and not
    its name, requires no pixel of it (a blank preview would be right)."""
    s = scenes.read(ROOT / "tests" / "fuzz_cases" / "scad_eye_in_subtrahend.rt")
    cmp = judge.compare(s, RenderRequest(size=SIZE), ["scad"])
    (inside,) = [p for p in cmp.predictions if p.limit.name == "SCAD_EYE_INSIDE"]
    assert inside.renderer == "scad" and inside.mask.all() and inside.source.startswith("OpenCSG doc/news.html")
    window = (0, SIZE[0], 0, SIZE[1])
    assert (cmp.ref.ids >= 0).any()
    assert judge._required_pixels(cmp, "scad", cmp.outputs["scad"], window) == 0
    assert not cmp.unexplained


def test_measured_deviation_is_the_mesh_s_own():
    """The tessellation allowance is measured on the mesh the renderer was given: on the
    translators' meshes it equals the sagitta of the circle (cylinders, cones: rim and side)
    and the face-plane gap of manifold3d's sphere; a mesh coarser than its tessellation
    declares (a leaf swapped for one of fewer segments) widens the allowance with it, which
    a declared allowance would not."""
    import manifold3d as m3

    s = scenes.read(ROOT / "csgcheck" / "scenes" / "features.rt")
    ms = meshes.build(s, 0.25, SIZE)
    measured = meshes.measured_deviation(s, ms)
    assert set(measured) == {i for i, t in enumerate(ms.tessellation) if t is not None}
    for i, dev in measured.items():
        p, t = s.primitives[i], ms.tessellation[i]
        if p.kind == "SPHERE":
            assert dev == pytest.approx(sphere_deviation(p.radius, t.segments), rel=1e-9)
        else:
            assert dev == pytest.approx(p.radius * (1 - math.cos(math.pi / t.segments)), rel=1e-9), p.kind
    sphere = next(i for i, p in enumerate(s.primitives) if p.kind == "SPHERE")
    p = s.primitives[sphere]
    ms.leaves[sphere] = m3.Manifold.sphere(p.radius, 8).translate(p.loc).as_original()
    coarse = meshes.measured_deviation(s, ms)[sphere]
    assert coarse == pytest.approx(sphere_deviation(p.radius, 8), rel=1e-9)
    assert coarse > 3 * ms.tessellation[sphere].deviation  # the declaration stayed where it was


@pytest.mark.parametrize("renderer", ["mesh", "scad"])
def test_tessellated_renderers_report_the_measured_deviation(renderer):
    """What the mesh caster and OpenSCAD hand the judge is the measured deviation, in scene
    units and in pixels at the primitive's nearest distance."""
    from csgcheck.harness.renderers import builtin

    s = scenes.read(ROOT / "csgcheck" / "scenes" / "features.rt")
    out = builtin(renderer).render(s, RenderRequest(size=SIZE))
    assert out.ok, out.failure
    measured = meshes.measured_deviation(s, meshes.build(s, RenderRequest().tessellation_px, SIZE))
    assert set(out.deviation) == set(measured)
    for i, dev in measured.items():
        assert out.deviation[i] == pytest.approx(dev, rel=1e-6)
        assert out.deviation_px[i] > 0 and np.isfinite(out.deviation_px[i])
