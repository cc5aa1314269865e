"""The translators frame the scene from the .RT values by their own routes, so a fault in
the shared camera code (scenes.Camera, used by the reference) cannot hide in every
picture at once; and each picture is checked to show the scene (issue 10)."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from csgcheck import scenes
from csgcheck.harness.judge import plausibility
from csgcheck.harness.judge.compare import compare
from csgcheck.scenes import camera as camera_module
from csgcheck.scenes.request import RenderRequest
from csgcheck.translators import pov, scad


def test_translators_do_not_use_the_shared_camera(monkeypatch):
    def broken(*_args, **_kwargs):
        raise AssertionError("the translator used scenes.Camera")

    s = scenes.load("goruntu1")
    monkeypatch.setattr(camera_module.Camera, "from_scene", classmethod(broken))
    text = pov.translate(s, "id", (160, 100)).text
    assert "rotate <-8.0, 0, 0>" in text and "rotate <0, 0, 25.0>" in text
    v = scad.view(s, (160, 100))
    assert v["vpr"] == (90.0 - s.observer.tilt, 0.0, -s.observer.rotate)


@pytest.fixture
def tilt_sign_fault(monkeypatch):
    """A planted fault in the shared camera code: TILT's sign flipped."""
    original = camera_module.Camera.from_scene.__func__

    def flipped(cls, scene, size=None):
        obs = dataclasses.replace(scene.observer, tilt=-scene.observer.tilt)
        return original(cls, dataclasses.replace(scene, observer=obs), size)

    monkeypatch.setattr(camera_module.Camera, "from_scene", classmethod(flipped))


@pytest.mark.parametrize("name", ["goruntu2", "features"])
def test_camera_fault_in_shared_code_is_caught(tilt_sign_fault, name):
    cmp = compare(scenes.load(name), RenderRequest(size=(160, 100)), ("ref", "pov", "scad"))
    assert cmp.unexplained
    implausible = [f for f in cmp.flags if f.kind == "plausibility"]
    assert [f.renderer for f in implausible] == ["ref"], [f.to_json() for f in implausible]
    assert "the camera looks elsewhere" in implausible[0].detail
    assert cmp.classification["pov"].agreement < 0.9


def test_clean_pictures_are_plausible(bundled_scene):
    from csgcheck.reference_renderer import render

    size = (160, 100)
    ref = render(bundled_scene, RenderRequest(size=size, precision="fp32"))
    may, must, _ = plausibility.coverage(bundled_scene, size)
    assert plausibility.check(bundled_scene, size, ref.ids != -1, may, must) is None
    assert not np.any((ref.ids != -1) & ~may), "the reference draws outside the scene's projected bounds"


def test_a_picture_of_empty_sky_is_implausible():
    s = scenes.load("goruntu3")
    size = (160, 100)
    may, must, _ = plausibility.coverage(s, size)
    why = plausibility.check(s, size, np.zeros((100, 160), bool), may, must)
    assert why is not None and "shows 0 %" in why
