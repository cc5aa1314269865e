"""The mesh cast's float64 pass over ill-conditioned triangles tries each only against the rays
that can meet it (``mesh.candidate_rays``, issue 25): the same IDs, depths and normals, bit for
bit, as trying every ray, for scenes seen from outside, from inside a box (triangles crossing
the eye's plane) and random ones."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from csgcheck import scenes
from csgcheck.harness.fuzz import generate
from csgcheck.harness.renderers import mesh
from csgcheck.scenes.geometry import scene_extent
from csgcheck.scenes.request import RenderRequest
from csgcheck.translators import mesh as meshes

REAL = mesh.candidate_rays


def _casts(scene, size, monkeypatch):
    """The cast with candidate rays, the cast with every ray, and the candidates' lists."""
    req = RenderRequest(size=size).resolved(scene)
    built = meshes.build(scene, req.tessellation_px, req.size, mesh.MAX_SLAB_RADIUS * scene_extent(scene)[0])
    tm = meshes.triangles(built, separate=True)
    seen: list = []

    def recording(*args):
        seen.append(REAL(*args))
        return seen[-1]

    monkeypatch.setattr(mesh, "candidate_rays", recording)
    fast = mesh.cast(scene, tm, req.size)
    monkeypatch.setattr(mesh, "candidate_rays", lambda *args: None)
    every = mesh.cast(scene, tm, req.size)
    return fast, every, [c for cs in seen for c in cs]


def _same(a, b) -> bool:
    return all(np.array_equal(getattr(a, k), getattr(b, k)) for k in ("ids", "depth", "normal"))


def _eye_inside_a_box(scene):
    box = next(p for p in scene.primitives if p.kind == "BOX")
    centre = tuple(box.loc[k] + 0.5 * (box.v1[k] + box.v2[k] + box.v3[k]) for k in range(3))
    return dataclasses.replace(scene, observer=dataclasses.replace(scene.observer, obspos=centre))


@pytest.mark.parametrize("name", ["goruntu1", "features"])
def test_candidate_rays_change_nothing_from_outside(name, monkeypatch):
    fast, every, candidates = _casts(scenes.load(name), (160, 100), monkeypatch)
    assert _same(fast, every)
    tried = sum(160 * 100 if c is None else len(c) for c in candidates)
    assert candidates and tried < 0.5 * 160 * 100 * len(candidates)  # far fewer rays than all


def test_candidate_rays_change_nothing_from_inside_a_box(monkeypatch):
    fast, every, candidates = _casts(_eye_inside_a_box(scenes.load("goruntu2")), (96, 60), monkeypatch)
    assert _same(fast, every)
    assert any(c is None for c in candidates)  # triangles that cross the eye's plane: every ray


def test_candidate_rays_change_nothing_on_random_scenes(monkeypatch):
    for i in range(12):
        fast, every, _ = _casts(generate.generate(31, i), (64, 40), monkeypatch)
        assert _same(fast, every), i
