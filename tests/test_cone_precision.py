"""A cone's hits stay on its surface when the eye is far: a lone cone, a convex solid, casts no
shadow on its own lit side (found importing OpenSCAD's example019: the naive discriminant
``b * b - a * c`` of cone.cl lost ~1e-11 of a hit 600 units away, and shadow feelers started
inside the cone). Cones of random size and axis, seen from afar through a long lens."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from csgcheck.reference_renderer import render
from csgcheck.scenes.model import Cone, Material
from csgcheck.scenes.openscad_csg import framed
from csgcheck.scenes.request import RenderRequest, Term

#: How far the eye is, in the cone's sizes (example019: about 10), and the lens that makes
#: the cone fill the picture again from there.
DISTANCE = 12.0
SIZE = (240, 180)


def _far_cone(seed: int):
    rng = np.random.default_rng(seed)
    axis = rng.normal(size=3)
    axis /= np.linalg.norm(axis)
    height = float(rng.uniform(5.0, 80.0))
    radius = float(rng.uniform(0.08, 0.4)) * height
    apex = rng.uniform(-200, 200, size=3)
    cone = Cone(tuple(apex), tuple(axis), radius, height, "M1", "K1")
    centre = apex - axis * height / 2
    own = math.hypot(radius, height / 2)  # the cone's bounding sphere about its middle
    half = DISTANCE * own / math.sqrt(3)  # a cube DISTANCE times as wide frames the eye
    corners = np.array([centre + half * (2 * np.array(c) - 1) for c in np.ndindex(2, 2, 2)])
    mat = Material("M1", "DUZ", (0.2, 0.2, 0.2), (0.7, 0.6, 0.3), (0.2, 0.2, 0.2), 20.0)
    scene = framed((cone,), (), (mat,), f"far_cone_{seed}", points=(corners,))
    zoomed = dataclasses.replace(scene.observer, flength=scene.observer.flength * DISTANCE)
    return dataclasses.replace(scene, observer=zoomed)


@pytest.mark.parametrize("precision", ["fp64", "fp32"])
def test_a_lone_cone_seen_from_afar_does_not_shadow_itself(precision):
    shadowed = {}
    for seed in range(8):
        scene = _far_cone(seed)
        request = RenderRequest(size=SIZE, precision=precision)
        lit = render(scene, request)
        unshadowed = render(scene, request.replace(terms_off=frozenset({Term.SHADOWS})))
        on = lit.ids == 0
        assert on.sum() > 1000, (seed, int(on.sum()))  # the cone fills a good part of the picture
        shadowed[seed] = int((on & (np.abs(lit.colour - unshadowed.colour).max(axis=2) > 0)).sum())
    assert shadowed == dict.fromkeys(range(8), 0)
