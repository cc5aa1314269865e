"""A lone sphere against closed forms: its silhouette is the projected conic, and its
shading equals hand-computed colours (thesis §3 read as intended)."""

from __future__ import annotations

import numpy as np
import pytest

from csgcheck.harness.judge.regions import edge_band
from csgcheck.reference_renderer import render
from csgcheck.scenes import Camera
from csgcheck.scenes.model import Lamp, Material, Sphere
from csgcheck.scenes.request import RenderRequest

from .strategies import simple_scene

CENTRE = np.array([30.0, 0.0, 10.0])
RADIUS = 40.0
MAT = Material("M", "DUZ", (0.15, 0.1, 0.05), (0.7, 0.5, 0.3), (0.3, 0.35, 0.4), 8.0)
LAMP = Lamp((-300.0, -400.0, 300.0), 10.0, (1.0, 0.9, 0.8))
AMBIENT = np.array([0.2, 0.25, 0.3])


def _scene(size=(160, 100)):
    return simple_scene(
        [Sphere(tuple(CENTRE), RADIUS, "M", "S")],
        materials=[MAT],
        lamps=[LAMP],
        size=size,
        ambient=tuple(AMBIENT),
    )


def _exact_inside(cam: Camera) -> np.ndarray:
    """Pixel centres whose ray meets the sphere: distance from the centre to the ray < r."""
    d = cam.ray_directions()
    f = CENTRE - np.array(cam.eye)
    along = d @ f
    dist2 = f @ f - along**2
    return (dist2 < RADIUS**2) & (along > 0)


@pytest.mark.parametrize("precision", ["fp64", "fp32"])
def test_silhouette_is_the_projected_conic(precision):
    scene = _scene((320, 200))
    result = render(scene, RenderRequest(precision=precision))
    exact = _exact_inside(Camera.from_scene(scene))
    got = result.ids == 0
    wrong = got != exact
    assert exact.sum() > 2000  # the sphere covers a good part of the picture
    assert not np.any(wrong & ~edge_band(exact)), "silhouette differs outside the 1-pixel band"
    assert wrong.sum() <= 0.01 * edge_band(exact).sum()
    assert set(np.unique(result.ids)) == {-1, 0}


def _expected_colours(cam: Camera, cut: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Hand-computed colour per pixel (fp64), the N.L and N.H maps."""
    d = cam.ray_directions()
    e = np.array(cam.eye)
    f = e - CENTRE
    b = d @ f
    disc = RADIUS**2 - (f @ f - b**2)
    t = -b - np.sqrt(np.maximum(disc, 0))
    p = e + t[..., None] * d
    n = (p - CENTRE) / RADIUS
    lv = np.array(LAMP.loc) - p
    lv /= np.linalg.norm(lv, axis=2, keepdims=True)
    cos = np.sum(n * lv, axis=2)
    h = lv - d
    h /= np.linalg.norm(h, axis=2, keepdims=True)
    index = np.sum(n * h, axis=2)
    intens = np.array(LAMP.intens)
    colour = AMBIENT * np.array(MAT.ambrfl) + np.zeros_like(p)
    lit = cos > 0
    colour[lit] += cos[lit][:, None] * np.array(MAT.difrfl) * intens
    spec = lit & (index > cut)
    colour[spec] += (index[spec] ** MAT.gloss)[:, None] * np.array(MAT.spcrfl) * intens
    return colour, cos, index


@pytest.mark.parametrize("precision,tol", [("fp64", 1e-6), ("fp32", 1e-4)])
@pytest.mark.parametrize("specular,cut", [("thesis", 0.6), ("blinn", 0.0)])
def test_shading_equals_hand_computed_colours(precision, tol, specular, cut):
    scene = _scene()
    cam = Camera.from_scene(scene)
    result = render(scene, RenderRequest(precision=precision, specular=specular))
    want, cos, index = _expected_colours(cam, cut)
    inside = _exact_inside(cam) & ~edge_band(_exact_inside(cam))
    chosen = {
        "highlight": np.unravel_index(np.argmax(np.where(inside, index, -1)), index.shape),
        "below the cut": np.unravel_index(np.argmin(np.where(inside & (index > 0.45), index, 9)), index.shape),
        "unlit": np.unravel_index(np.argmin(np.where(inside, cos, 9)), cos.shape),
        "terminator": np.unravel_index(np.argmin(np.where(inside & (cos > 0), cos, 9)), cos.shape),
    }
    assert index[chosen["highlight"]] > 0.99 and index[chosen["below the cut"]] < 0.6
    assert cos[chosen["unlit"]] < 0
    for name, (j, i) in chosen.items():
        assert result.colour[j, i] == pytest.approx(want[j, i], abs=tol), name
    # and everywhere inside the silhouette
    assert np.max(np.abs(result.colour[inside] - want[inside])) < tol * 10
    assert np.all(result.colour[~_exact_inside(cam) & ~edge_band(_exact_inside(cam))] == 0)


def test_specular_cut_is_what_differs_between_thesis_and_blinn():
    scene = _scene()
    cam = Camera.from_scene(scene)
    thesis = render(scene, RenderRequest(precision="fp64", specular="thesis")).colour
    blinn = render(scene, RenderRequest(precision="fp64", specular="blinn")).colour
    _, cos, index = _expected_colours(cam, 0.0)
    inside = _exact_inside(cam) & ~edge_band(_exact_inside(cam))
    differs = np.any(np.abs(thesis - blinn) > 1e-12, axis=2)
    assert np.array_equal(differs[inside], ((index <= 0.6) & (index > 0) & (cos > 0))[inside])
    # the largest jump is SPCRFL * INTENS * 0.6^GLOSS (povray.md)
    jump = np.max(np.abs(thesis - blinn)[inside], axis=0)
    assert jump == pytest.approx(np.array(MAT.spcrfl) * np.array(LAMP.intens) * 0.6**MAT.gloss, rel=0.05)
