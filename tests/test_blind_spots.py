"""Faults the harness used to pass (issue 10's blind spots), each caught now: a specular
cut at another threshold (the harness accepted any difference the blinn re-render
removed) and a camera fault in the code every renderer shared (tests/test_camera_independence.py)."""

from __future__ import annotations

import numpy as np
import pytest

import scenes
from harness import diagnose
from harness.compare import OutsideRenders, compare
from reference_renderer import render
from reference_renderer.program import BLIND_SPOT_FAULTS

SIZE = (320, 200)


@pytest.fixture(scope="module")
def outside():
    return {n: OutsideRenders(scenes.load(n), SIZE) for n in ("goruntu2", "features")}


@pytest.mark.parametrize("fault", BLIND_SPOT_FAULTS)
@pytest.mark.parametrize("name", ["goruntu2", "features"])
def test_specular_cut_at_another_threshold_is_caught(outside, fault, name):
    cmp = compare(scenes.load(name), SIZE, ("ref", "pov"), faults=[fault], outside=outside[name])
    shading = [f for f in cmp.unexplained if f.category == "shading"]
    assert shading, [f.to_json() for f in cmp.flags]
    if fault == "specular-cut-low" or name == "goruntu2":
        # the reference's own check; a higher cut in a reflective scene (features) shows
        # instead as differences from POV-Ray outside the predicted cut region
        assert any("specular cut is not the thesis's" in f.detail for f in shading)


def test_predicted_cut_terms_equal_the_reference_without_shadows():
    """The prediction is exact: blinn minus thesis, shadows off, is the predicted removed
    light at every pixel of a scene without reflection."""
    s = scenes.load("goruntu2")
    ref = render(s, size=SIZE, precision="fp64")
    thesis = render(s, size=SIZE, precision="fp64", terms_off=("shadows",)).colour
    blinn = render(s, size=SIZE, precision="fp64", specular="blinn", terms_off=("shadows",)).colour
    expected = diagnose.specular_cut_terms(s, SIZE, ref)
    assert expected.max() > 0.01
    assert np.abs((blinn - thesis) - expected).max() < 1e-4
    assert not diagnose.specular_cut_violations(s, SIZE, ref, thesis, blinn).any()


def test_cut_explains_only_inside_its_predicted_region():
    s = scenes.load("goruntu2")
    ref = render(s, size=SIZE, precision="fp64")
    region = diagnose.specular_cut_region(s, SIZE, ref)
    assert 0.01 < region.mean() < 0.6
    cmp = compare(s, SIZE, ("ref", "pov"))
    for f in cmp.flags:
        if f.diagnosis == "specular cut":
            assert not np.any(f.mask & ~region)
