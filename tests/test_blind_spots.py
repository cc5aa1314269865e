"""Faults the harness used to pass (issue 10's blind spots), each caught now: a specular
cut at another threshold (the harness accepted any difference the blinn re-render
removed), faults inside regions explained as coincident surfaces, a sphere 1 % too
large (edges moved less than the band's share reveals), a fault in each feature no
thesis scene has, and a camera fault in the code every renderer shared
(tests/test_camera_independence.py)."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from csgcheck import scenes
from csgcheck.harness.judge import diagnose, silhouette
from csgcheck.harness.judge.compare import compare
from csgcheck.harness.judge.regions import MIN_AREA, edge_band
from csgcheck.harness.renderers import PovRay, Reference, RenderCache
from csgcheck.harness.studies import selftest
from csgcheck.reference_renderer import render
from csgcheck.reference_renderer.faults import BLIND_SPOT_FAULTS
from csgcheck.scenes.request import RenderRequest

SIZE = (320, 200)
#: Where each feature fault must show: the scenes that have the feature.
FEATURE_SCENES = {
    "lamp-grey": ("mirror_corridor", "operators"),  # coloured lamps
    "rdepth-three": ("mirror_corridor",),  # RDEPTH 4
    "flength-default": ("features", "operators"),  # FLENGTH 3 and 5
    "shadow-past-lamp": ("operators",),  # a solid just beyond a lamp
    "checker-size": ("goruntu1", "holes_box"),  # checker sizes
    "cone-exit-surface": ("operators",),  # a cone as the right operand of a difference
    "sphere-larger": ("goruntu1", "goruntu2", "goruntu3", "features", "tangent"),
}


def _scene(name: str) -> scenes.Scene:
    return scenes.load(name) if name in scenes.bundled() else scenes.read(scenes.OWN / f"{name}.rt")


@pytest.fixture(scope="module")
def others():
    """The other renderers' outputs per scene, rendered once for the module."""
    cache: dict[str, RenderCache] = {}

    def get(name: str) -> RenderCache:
        if name not in cache:
            cache[name] = RenderCache()
        return cache[name]

    return get


def test_every_blind_spot_fault_is_tested():
    assert set(BLIND_SPOT_FAULTS) == {"specular-cut-low", "specular-cut-high", *FEATURE_SCENES}


@pytest.mark.parametrize("fault", sorted(FEATURE_SCENES))
def test_feature_fault_is_caught_where_the_feature_is(others, fault):
    for name in FEATURE_SCENES[fault]:
        (row,) = selftest.run(_scene(name), [fault], SIZE, cache=others(name))
        assert row.relevant, (name, fault, row.changed)  # the scene shows the feature
        assert row.caught, selftest.describe(row)


def test_a_larger_sphere_is_caught_by_its_edge_displacement(others):
    for name in ("goruntu2", "goruntu3"):  # no shading flag catches it on goruntu3
        cmp = compare(
            _scene(name), RenderRequest(size=SIZE, faults={"sphere-larger"}), ("ref", "pov"), cache=others(name)
        )
        shifts = [f for f in cmp.unexplained if f.kind == "edge-shift"]
        assert any("px outside POV-Ray's" in f.detail for f in shifts), [f.to_json() for f in cmp.flags]


def test_silhouette_shift_of_a_disc_is_its_radius_change():
    yy, xx = np.mgrid[0:200, 0:200] + 0.5
    r = np.hypot(xx - 100.3, yy - 99.6)
    ids = lambda radius: np.where(r <= radius, 0, -1)  # noqa: E731
    (grown,) = silhouette.shifts(ids(50.5), ids(50.0), np.zeros(r.shape, bool))
    assert abs(grown.pixels - 0.5) < 0.06 and grown.area > 0
    (same,) = silhouette.shifts(ids(50.0), ids(50.0), np.zeros(r.shape, bool))
    assert same.pixels == 0
    (shrunk,) = silhouette.shifts(ids(49.8), ids(50.0), np.zeros(r.shape, bool))
    assert abs(shrunk.pixels + 0.2) < 0.06


def test_faults_inside_explained_regions_are_caught(others):
    """On thesis scene 1 these faults change pixels only inside regions explained as
    coincident surfaces or where the nudge changes POV-Ray's picture (and in the edge
    band): those pixels are compared again with the nudged render."""
    s = scenes.load("goruntu1")
    clean_cmp = compare(s, RenderRequest(size=SIZE), cache=others("goruntu1"))
    explained = np.zeros(SIZE[::-1], bool)
    for f in clean_cmp.flags:
        if f.diagnosis == "coincident surfaces":
            explained |= f.mask
    clean = render(s, RenderRequest(size=SIZE, precision="fp64"))
    for fault, category in (("no-difference-flip", "shading"), ("csg-tolerance-zero", "classification")):
        faulty = Reference().render(s, RenderRequest(size=SIZE, precision="fp64", faults=[fault]))
        changed = (faulty.ids != clean.ids) | (np.abs(faulty.colour - clean.colour).max(axis=2) > 2 / 255)
        elsewhere = changed & ~explained & ~edge_band(clean.ids) & ~_nudge_zone(others)
        assert changed.any() and elsewhere.sum() < MIN_AREA  # too little to flag outside them
        cmp = compare(s, RenderRequest(size=SIZE, faults={fault}), cache=others("goruntu1"))
        assert category in {f.category for f in cmp.unexplained}, (fault, [f.to_json() for f in cmp.flags])


def _nudge_zone(others) -> np.ndarray:
    """Where POV-Ray's nudged render of scene 1 differs from its plain one."""
    o, s, pov = others("goruntu1"), _scene("goruntu1"), PovRay()
    plain = RenderRequest(size=SIZE, shaded=False)
    return o.render(pov, s, plain.replace(nudge=diagnose.NUDGE)).ids != o.render(pov, s, plain).ids


@pytest.mark.parametrize("fault", ["specular-cut-low", "specular-cut-high"])
@pytest.mark.parametrize("name", ["goruntu2", "features", "mirror_corridor"])
def test_specular_cut_at_another_threshold_is_caught(others, fault, name):
    """By the reference's own check, in scenes with reflection too (features, and the
    RDEPTH 4 corridor, where a higher cut hid behind the reflected cut's explanation)."""
    cmp = compare(_scene(name), RenderRequest(size=SIZE, faults={fault}), ("ref", "pov"), cache=others(name))
    shading = [f for f in cmp.unexplained if f.category == "shading"]
    assert any("specular cut is not the thesis's" in f.detail for f in shading), [f.to_json() for f in cmp.flags]


@pytest.mark.parametrize("name", ["goruntu2", "mirror_corridor"])
def test_predicted_cut_terms_equal_the_reference_without_shadows(name):
    """The prediction is exact: blinn minus thesis, shadows and reflection off, is the
    predicted removed light at every pixel; with reflection the check refuses."""
    s = _scene(name)
    if s.environment.rdepth > 1:
        with pytest.raises(ValueError, match="RDEPTH 1"):
            diagnose.specular_cut_violations(s, SIZE, None, None, None)
        s = dataclasses.replace(s, environment=dataclasses.replace(s.environment, rdepth=1))
    ref = render(s, RenderRequest(size=SIZE, precision="fp64"))
    thesis = render(s, RenderRequest(size=SIZE, precision="fp64", terms_off=("shadows",))).colour
    blinn = render(s, RenderRequest(size=SIZE, precision="fp64", specular="blinn", terms_off=("shadows",))).colour
    expected = diagnose.specular_cut_terms(s, SIZE, ref)
    assert expected.max() > diagnose.CUT_CHECK_TOLERANCE  # the scene shows the cut
    assert np.abs((blinn - thesis) - expected).max() < 1e-4
    assert not diagnose.specular_cut_violations(s, SIZE, ref, thesis, blinn).any()


def test_cut_explains_only_inside_its_predicted_region():
    s = scenes.load("goruntu2")
    ref = render(s, RenderRequest(size=SIZE, precision="fp64"))
    region = diagnose.specular_cut_region(s, SIZE, ref)
    assert 0.01 < region.mean() < 0.6
    cmp = compare(s, RenderRequest(size=SIZE), ("ref", "pov"))
    for f in cmp.flags:
        if f.diagnosis == "specular cut":
            assert not np.any(f.mask & ~region)
