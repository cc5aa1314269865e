"""Naming primitives by colour in OpenSCAD's preview (csgcheck/translators/palette.py): any number
of primitives through several preview passes, and no decode of an uncertain colour."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from csgcheck import scenes
from csgcheck.harness.judge.regions import edge_band
from csgcheck.harness.renderers import OpenScad
from csgcheck.reference_renderer import render
from csgcheck.scenes.model import Sphere
from csgcheck.scenes.request import RenderRequest
from csgcheck.translators import palette, scad


def _shade(colours, shades):
    """Pixels as OpenSCAD draws them: colour * (0.2 + |n.l|) in 8 bits."""
    return np.clip(np.rint(np.array(colours)[:, None, :] * np.array(shades)[None, :, None] * 255), 0, 255).astype(
        np.uint8
    )


@pytest.mark.parametrize(("n", "passes"), [(1, 1), (16, 1), (17, 2), (256, 2), (257, 3), (820, 3), (5000, 4)])
def test_every_index_survives_the_passes_at_every_shade(n, passes):
    ids = np.arange(n)
    shades = [0.2, 0.45, 0.8, 1.2]
    previews = [_shade(palette.pass_colours(n, k), shades) for k in range(palette.passes(n))]
    assert len(previews) == passes
    decoded = scad.decode_passes(previews, n)
    assert np.array_equal(decoded, np.repeat(ids[:, None], len(shades), axis=1))


def test_palette_digits_are_far_apart_in_chromaticity():
    c = np.array(palette.palette(palette.DIGITS) + [palette.LAMP_COLOUR])
    ch = c / c.sum(axis=1, keepdims=True)
    d = np.sqrt(((ch[:, None] - ch[None]) ** 2).sum(axis=2))
    d[np.arange(len(c)), np.arange(len(c))] = np.inf
    assert d.min() > 2 * scad.DECODE_RADIUS


def test_uncertain_colours_are_left_out():
    n = 40
    previews = [_shade(palette.pass_colours(n, k), [0.6]) for k in range(palette.passes(n))]
    # a colour half-way between two digits, and a grey that is not the lamps'
    previews[0][3, 0] = ((np.array(palette.palette(2)[0]) + np.array(palette.palette(2)[1])) / 2 * 255).astype(np.uint8)
    previews[1][5, 0] = (90, 90, 60)
    # background in one pass only
    previews[1][7, 0] = scad.BACKGROUND
    decoded = scad.decode_passes(previews, n)[:, 0]
    assert decoded[3] == scad.UNDECIDED and decoded[5] == scad.UNDECIDED and decoded[7] == scad.UNDECIDED
    keep = np.ones(n, bool)
    keep[[3, 5, 7]] = False
    assert np.array_equal(decoded[keep], np.arange(n)[keep])


def test_digits_past_the_count_are_undecided():
    n = 20  # two passes; digit pairs above 19 name no primitive
    p0 = _shade([palette.palette(16)[5]], [0.7])
    p1 = _shade([palette.palette(16)[3]], [0.7])  # index 3 * 16 + 5 = 53 >= 20
    assert scad.decode_passes([p0, p1], n)[0, 0] == scad.UNDECIDED
    with pytest.raises(ValueError, match="expected 2"):
        scad.decode_passes([p0], n)


def test_openscad_names_forty_spheres_in_two_passes():
    base = scenes.load("goruntu2")
    prims = [Sphere((-180.0 + 45 * (i % 8), -60.0 + 60 * (i // 8), 60.0), 20.0, "A3", f"S{i}") for i in range(40)]
    s = dataclasses.replace(base, primitives=(base.primitives[0], *prims), csg=())
    size = (240, 150)
    out = OpenScad().render(s, RenderRequest(size=size))
    assert out.ok, out.failure
    assert out.timings["passes"] == 2
    ref = render(s, RenderRequest(size=size, precision="fp64"))
    decided = out.ids != scad.UNDECIDED
    assert (~decided).mean() < 0.002
    off_band = ~edge_band(ref.ids)
    agree = (out.ids == ref.ids)[decided & off_band].mean()
    assert agree > 0.995, f"{100 * agree:.2f} % agree off the edges"
    assert len(np.unique(out.ids[out.ids >= 0])) == len(np.unique(ref.ids[ref.ids >= 0]))
