"""Mitsuba 3 as a renderer (``csgcheck/harness/renderers/mitsuba.py``): its IDs are the mesh
caster's on the same mesh, a bundled scene agrees with the reference under its declared
model, and a planted shading fault and a planted geometry fault are each caught."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest

from csgcheck import scenes
from csgcheck.harness.commands.common import check_aspect
from csgcheck.harness.errors import UsageError
from csgcheck.harness.judge.compare import compare
from csgcheck.harness.judge.flags import Diagnosis
from csgcheck.harness.renderers import RenderCache, builtin, mitsuba
from csgcheck.harness.renderers.mesh import MeshCaster
from csgcheck.scenes.model import Sphere
from csgcheck.scenes.request import RenderRequest

ROOT = Path(__file__).resolve().parents[1]
SIZE = (48, 30)
#: Pixels where Mitsuba's float32 ray test and Embree's may take the other side of an edge
#: of the same mesh (measured: 0 on every bundled scene at 48x30, 96x60 and 320x200).
FEW = 3


def test_ids_are_the_mesh_casters_on_the_same_mesh():
    scene = scenes.load("features")  # every kind of primitive
    request = RenderRequest(size=SIZE).resolved(scene)
    out = mitsuba.Mitsuba().render(scene, request)
    assert out.ok, out.failure
    same_mesh = request.replace(tessellation_px=mitsuba.build_tolerance(scene, request))
    cast = MeshCaster().render(scene, same_mesh)
    assert (out.ids >= 0).sum() > 0.5 * out.ids.size  # the scene is there, not a blank
    assert (out.ids != cast.ids).sum() <= FEW


def _compare(name: str):
    return compare(scenes.load(name), RenderRequest(size=SIZE), ["mitsuba"])


def test_a_bundled_scene_agrees_under_its_model():
    cmp = _compare("goruntu1")
    assert not cmp.failures
    assert [f.to_json() for f in cmp.unexplained] == []
    assert cmp.status == "agree"
    coverage = cmp.shading["mitsuba"].coverage
    assert coverage.share > 0.5  # its colour was compared, not left out


def _unexplained(cmp, category: str):
    return [f for f in cmp.unexplained if f.renderer == "mitsuba" and f.category == category]


def test_a_diffuse_reflectance_ten_percent_high_is_a_shading_flag(monkeypatch):
    real = mitsuba.diffuse_reflectance
    monkeypatch.setattr(mitsuba, "diffuse_reflectance", lambda scene, i: 1.1 * real(scene, i))
    cmp = _compare("goruntu1")
    assert _unexplained(cmp, "shading")
    assert not _unexplained(cmp, "classification")


def test_a_sphere_drawn_larger_is_a_classification_flag(monkeypatch):
    real = mitsuba.geometry

    def grown(scene, tm):
        g = real(scene, tm)
        for name, (label, corners, normals) in g.parts.items():
            p = scene.primitives[label] if label >= 0 else None
            if isinstance(p, Sphere):
                centre = g.frame.local(p.loc)
                g.parts[name] = (label, centre + 1.15 * (corners - centre), normals)
        return g

    monkeypatch.setattr(mitsuba, "geometry", grown)
    cmp = _compare("features")
    assert _unexplained(cmp, "classification")


def test_square_pixels_only():
    scene = scenes.load("goruntu1")
    check_aspect(scene, (96, 60), [mitsuba.Mitsuba()])
    with pytest.raises(UsageError, match="draws square pixels only"):
        check_aspect(scene, (96, 30), [mitsuba.Mitsuba()])


@pytest.fixture
def no_mitsuba(monkeypatch):
    monkeypatch.setitem(sys.modules, "mitsuba", None)
    mitsuba.variant.cache_clear()
    mitsuba.version.cache_clear()
    yield
    mitsuba.variant.cache_clear()
    mitsuba.version.cache_clear()


def test_missing_mitsuba_names_the_extra(no_mitsuba):
    out = builtin("mitsuba").render(scenes.load("goruntu1"), RenderRequest(size=SIZE))
    assert not out.ok and "pip install 'csgcheck[mitsuba]'" in out.failure
    assert "pip install 'csgcheck[mitsuba]'" in mitsuba.version()
    assert out.colour is None and out.ids is None


def test_lit_passes_times_r_squared_are_the_thesis_diffuse():
    """A flat face lit by one lamp: Mitsuba's colour is DIFRFL INTENS N.L (no fall-off) plus
    the ambient, as the thesis computes it, to float32 precision."""
    scene = scenes.load("goruntu1")
    request = RenderRequest(size=SIZE).resolved(scene)
    s, r = mitsuba.Mitsuba.model.apply(scene, request)
    ref = builtin("ref").render(s, r)
    out = mitsuba.Mitsuba().render(scene, request)
    flat = np.isin(ref.ids, [i for i, p in enumerate(scene.primitives) if p.kind in ("BOX", "GROUND")])
    inner = flat & (ref.ids == out.ids)
    inner[1:-1, 1:-1] &= (ref.ids[:-2, 1:-1] == ref.ids[2:, 1:-1]) & (ref.ids[1:-1, :-2] == ref.ids[1:-1, 2:])
    diff = np.abs(ref.colour - out.colour).max(axis=2)[inner]
    assert inner.sum() > 300
    assert np.quantile(diff, 0.9) < 1e-5  # shadow edges aside, the same numbers


#: A cylinder seen broadside with its terminator (lamp at 5.4 degrees off its x axis) inside a
#: facet past the facet's middle: that facet faces away from the lamp where the true surface
#: faces it, and Mitsuba's shadow rays leave the facet's plane (mitsuba_limits.py).
TERMINATOR = """RESOLUTION
XRES = 320
YRES = 200
ENVIRONMENT
LOCLWGT = 1 1 1
REFLWGT = 0 0 0
MINWGT = 0.03 0.03 0.03
MAXWGT = 1 1 1
RDEPTH = 1
OBSERVER
FLENGTH = 2
OBSPOS = 0 -700 150
ROTATE = 0
TILT = 0
AMBIENTLIGHT
INTENS = 0.2 0.2 0.2
MATERIAL
TYPE = M
TEXTURE = DUZ
AMBRFL = 0.2 0.2 0.2
DIFRFL = 0.9 0.9 0.9
SPCRFL = 0 0 0
GLOSS = 1
GROUND
MATL = M
NAME = G
LAMP
LOC = 5000 470 150
RADIUS = 10
INTENS = 1 1 1
CYLINDER
LOC = 0 0 0
DIRECT = 0 0 1
RADIUS = 200
HEIGHT = 300
MATL = M
NAME = Z
END
"""


def test_a_lamp_lost_on_facets_facing_away_is_the_shadow_terminator(tmp_path, monkeypatch):
    path = tmp_path / "terminator.rt"
    path.write_text(TERMINATOR)
    scene, cache = scenes.resolve(str(path)), RenderCache()
    cmp = compare(scene, RenderRequest(size=(96, 60)), ["mitsuba"], cache=cache)
    flags = [f for f in cmp.flags if f.renderer == "mitsuba" and f.category == "shading"]
    assert flags and all(f.diagnosis == "a faceted surface's shadow terminator" and f.explained for f in flags)
    assert "the reference without lamp 1 agrees" in flags[0].detail
    assert cmp.status == "explained"
    monkeypatch.setattr(mitsuba.Mitsuba, "predictors", ())  # without the prediction: flagged
    assert _unexplained(compare(scene, RenderRequest(size=(96, 60)), ["mitsuba"], cache=cache), "shading")


def test_the_eye_inside_a_solid_is_explained_by_its_documented_limits(monkeypatch):
    """The eye inside a PLANE's half-space united with a box (a fuzz finding): Mitsuba draws
    the slab seen from behind black (one-sided emitter and BSDF) and misses some far slab
    triangles in float32 where the float64 mesh cast of the same mesh shows them; both
    explained with that evidence, and flagged without it."""
    scene, cache = scenes.resolve(str(ROOT / "tests/fuzz_cases/eye_in_union_with_plane.rt")), RenderCache()
    cmp = compare(scene, RenderRequest(size=(96, 60)), ["mitsuba"], cache=cache)
    found = {f.diagnosis for f in cmp.flags if f.renderer == "mitsuba"}
    assert found == {Diagnosis.ONE_SIDED, Diagnosis.FLOAT32_RAY_TEST}
    assert cmp.status == "explained"
    monkeypatch.setattr(mitsuba.Mitsuba, "predictors", ())
    bare = compare(scene, RenderRequest(size=(96, 60)), ["mitsuba"], cache=cache)
    assert _unexplained(bare, "shading") and _unexplained(bare, "classification")
