"""The packet tracer (issue 13) draws what the one-ray tracer draws.

The scene's generated packet code (``trace_packet``, LANES rays a work item) against the
interpreter (``trace_scene``, one ray a work item, GENERIC_TRACE), which is the tracer
every scene used before packets and still traces large trees: on every bundled scene the
ID maps are identical outside the one-pixel edge band, where a grazing ray may round to
either side, and the colour agrees to 1e-4 there in fp64 and 5e-4 in fp32.
"""

from __future__ import annotations

import numpy as np
import pytest

import scenes
from harness.flags import edge_band
from reference_renderer import program, render
from scenes.request import RenderRequest


def _pair(monkeypatch, scene, request: RenderRequest):
    """(packet render, interpreted render) of ``scene``."""
    monkeypatch.setattr(program, "GENERATED_MAX_INSTRUCTIONS", 64)
    packet = render(scene, request)
    assert "PACKET" in packet.defines
    monkeypatch.setattr(program, "GENERATED_MAX_INSTRUCTIONS", 0)
    one_ray = render(scene, request)
    assert "GENERIC_TRACE" in one_ray.defines
    return packet, one_ray


def _agree(packet, one_ray, colour_tol: float | None) -> None:
    outside = ~(edge_band(one_ray.ids) | edge_band(packet.ids))
    assert outside.mean() > 0.8
    assert np.array_equal(packet.ids[outside], one_ray.ids[outside])
    assert np.array_equal(packet.surface[outside], one_ray.surface[outside])
    if colour_tol is not None:
        assert np.abs(packet.colour - one_ray.colour)[outside].max() <= colour_tol


@pytest.mark.parametrize("name", scenes.bundled())
@pytest.mark.parametrize("precision", ["fp64", "fp32"])
def test_packet_tracer_draws_the_bundled_scenes_as_the_one_ray_tracer(monkeypatch, name, precision):
    scene = scenes.load(name)
    packet, one_ray = _pair(monkeypatch, scene, RenderRequest(size=(160, 100), precision=precision))
    # fp32: its 2^-24 rounding, amplified by the gloss exponent in the specular power
    # (measured at most 5.8e-5 on these scenes at 160x100)
    _agree(packet, one_ray, 1e-4 if precision == "fp64" else 5e-4)
    assert len(np.unique(packet.ids)) >= 4


def test_packet_tracer_with_samples_a_ragged_window_and_pov_ray_emulation(monkeypatch):
    """A window whose pixels do not fill whole packets (rows wrap inside a packet, the last
    packet is part empty), 2 x 2 samples, and POV-Ray's tolerances and inside rules
    emulated (the feelers' self test and crossing mode, MAX_DISTANCE)."""
    scene = scenes.load("features")
    request = RenderRequest(size=(157, 97), precision="fp64", samples=2, pov_tolerances=True, pov_inside=True)
    packet, one_ray = _pair(monkeypatch, scene, request)
    _agree(packet, one_ray, 1e-4)
    assert np.count_nonzero(packet.colour.sum(axis=2)) > 0.5 * 157 * 97
