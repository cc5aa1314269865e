"""The other renderers' numeric limits as predicted regions (csgcheck/harness/renderers/
povray_limits.py, openscad_limits.py): each
prediction covers what its cause requires and no more, and the real tool differs from
the reference exactly there."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from csgcheck import scenes
from csgcheck.harness.judge import limits
from csgcheck.harness.judge.regions import edge_band
from csgcheck.harness.renderers import PovRay, openscad_limits, povray_limits
from csgcheck.reference_renderer import render
from csgcheck.scenes import transform
from csgcheck.scenes.request import RenderRequest

SIZE = (320, 200)


@pytest.fixture(scope="module")
def scaled_1e4():
    s = transform.similarity(scenes.load("goruntu1"), 1e4)
    return s, render(s, RenderRequest(size=SIZE, precision="fp64"))


def test_far_distance_region_is_the_pixels_beyond_the_cut_off(scaled_1e4):
    s, ref = scaled_1e4
    (pred,) = povray_limits.regions(s, ref)
    assert pred.limit is povray_limits.PovLimit.POV_MAX_DISTANCE
    beyond = (ref.depth > povray_limits.POV_MAX_DISTANCE) & (ref.ids >= 0)
    # every predicted pixel is beyond the cut-off, on a primitive POV-Ray limits (here the
    # ground and the spheres; the boxes have no limit)
    assert not np.any(pred.mask & ~beyond)
    kinds = {s.primitives[i].kind for i in np.unique(ref.ids[pred.mask])}
    assert kinds <= {"GROUND", "SPHERE", "CONE"}
    boxes = np.isin(ref.ids, [i for i, p in enumerate(s.primitives) if p.kind == "BOX"])
    assert np.array_equal(pred.mask, beyond & ~boxes)
    assert 0.2 < pred.share < 0.6
    assert "beyond POV-Ray's MAX_DISTANCE 1e+07" in pred.evidence


def test_povray_differs_exactly_in_the_predicted_far_region(scaled_1e4):
    s, ref = scaled_1e4
    (pred,) = povray_limits.regions(s, ref)
    pov = PovRay().render(s, RenderRequest(size=SIZE, shaded=False))
    assert pov.ok, pov.failure
    off_band = ~edge_band(ref.ids)
    mismatch = (ref.ids != pov.ids) & off_band
    assert not np.any(pred.mask & off_band & ~mismatch), "POV-Ray agrees somewhere the region predicts it cannot"
    # POV-Ray shows what lies behind: the background, or a box (boxes have no limit)
    seen = pov.ids[pred.mask & off_band]
    boxes = [i for i, p in enumerate(s.primitives) if p.kind == "BOX"]
    assert np.all((seen == -1) | np.isin(seen, boxes))
    assert (seen == -1).mean() > 0.9
    # what the region does not cover is scene 1's coincident faces, not more of the far field
    rest = mismatch & ~pred.mask
    assert rest.sum() < 0.05 * mismatch.sum()


def test_no_far_region_at_the_thesis_scale():
    s = scenes.load("goruntu1")
    assert povray_limits.regions(s, render(s, RenderRequest(size=SIZE, precision="fp64"))) == []


def test_openscad_float32_error_grows_with_the_offset():
    s = scenes.load("goruntu1")
    near = openscad_limits.float32_edge_error_px(s, SIZE, render(s, RenderRequest(size=SIZE, precision="fp64")))
    moved = transform.similarity(s, 1.0, (1e7, 1e7, 0.0))
    far = openscad_limits.float32_edge_error_px(moved, SIZE, render(moved, RenderRequest(size=SIZE, precision="fp64")))
    assert near < 1e-3 and far > 0.5
    assert far / near == pytest.approx(limits.coordinate_magnitude(moved) / limits.coordinate_magnitude(s), rel=1e-6)


def test_povray_misses_the_rim_its_sphere_test_drops():
    """Thesis scene 1 at 1e-6: spheres a few 1e-5 across lose the rim where r^2 - b^2 <=
    1e-10 (spheres.cpp:221). POV-Ray shows another primitive at the predicted pixels, and
    the edge displacement it causes is not flagged."""
    from csgcheck.harness.judge.compare import compare

    s = transform.similarity(scenes.load("goruntu1"), 1e-6)
    cmp = compare(s, RenderRequest(size=SIZE), ("ref", "pov"))
    (rim,) = [p for p in cmp.predictions if p.limit is povray_limits.PovLimit.POV_SPHERE_EPSILON]
    assert rim.share > 0.001
    d = _directions(s)
    for i, p in enumerate(s.primitives):
        if p.kind != "SPHERE":
            continue
        # the rim of sphere i where the reference shows sphere i: POV-Ray shows something else
        own = povray_limits._sphere_rims(dataclasses.replace(s, primitives=(p,)), d) & (cmp.ref.ids == i)
        assert (rim.mask | ~own).all()
        if own.sum() > 10:
            assert (cmp.outputs["pov"].ids[own] != i).mean() > 0.9, (p.name, int(own.sum()))
    assert not [f for f in cmp.flags if f.kind == "edge-shift"]
    # at the thesis's own scale no pixel is that close to a rim
    assert povray_limits._sphere_rims(scenes.load("goruntu1"), _directions(scenes.load("goruntu1"))).sum() == 0


def _directions(s):
    from csgcheck.scenes import Camera

    return Camera.from_scene(s, SIZE).ray_directions()


def test_povray_drops_polygons_its_absolute_epsilon_calls_degenerate():
    """Found by fuzzing (seed 1, scene 9: a scene scaled by 1e-6): POV-Ray's Compute_Polygon
    takes squared lengths under 1e-10 as zero, so a polygon a few thousandths across is never
    drawn. Reproduced with POV-Ray alone: the features scene's polygon, scaled by 1e-6, is
    missing from its ID pass, and predicted; at full size it is drawn, and not predicted."""
    from csgcheck.harness.renderers import PovRay
    from csgcheck.scenes import transform

    base = scenes.load("features")
    k = next(i for i, p in enumerate(base.primitives) if p.kind == "POLYGON")
    for scale, dropped in ((1.0, False), (1e-6, True)):
        s = transform.similarity(base, scale)
        assert povray_limits.pov_polygon_degenerate(s.primitives[k].vertices) is dropped
        ref = render(s, RenderRequest(size=SIZE))
        pov = PovRay().render(s, RenderRequest(size=SIZE, shaded=False))
        assert pov.ok, pov.failure
        shown = ref.ids == k
        assert shown.sum() > 50
        drawn = int(((pov.ids == k) & shown).sum())
        assert drawn == 0 if dropped else drawn > 0.9 * shown.sum()
        predicted = [
            p for p in povray_limits.regions(s, ref, SIZE) if p.limit is povray_limits.PovLimit.POV_POLYGON_DEGENERATE
        ]
        assert bool(predicted) is dropped
        if dropped:
            assert np.array_equal(predicted[0].mask, shown)
