"""Planted faults applied as scene transforms: the reference renders a slightly wrong
scene, and the harness must notice (its self-test, issue 10). Each is a function of the
scene alone, applied before packing, so no branch in the production geometry knows of it.
The camera is never transformed: the fault is in what the reference draws, not in where
it looks from."""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Iterable

from scenes import Scene
from scenes.model import Sphere

#: How much larger the ``sphere-larger`` fault draws every sphere (issue 10: a sphere 1 %
#: too large moved 4 % of the edge band, under the band's limit, and passed).
SPHERE_GROWTH = 1.01


def sphere_larger(scene: Scene) -> Scene:
    """Every sphere's radius 1 % larger."""
    prims = tuple(
        dataclasses.replace(p, radius=p.radius * SPHERE_GROWTH) if isinstance(p, Sphere) else p
        for p in scene.primitives
    )
    return dataclasses.replace(scene, primitives=prims)


SCENE_FAULTS: dict[str, Callable[[Scene], Scene]] = {"sphere-larger": sphere_larger}


def apply(scene: Scene, faults: Iterable[str]) -> Scene:
    """``scene`` with the scene-transform faults among ``faults`` applied (others ignored)."""
    for fault in faults:
        if fault in SCENE_FAULTS:
            scene = SCENE_FAULTS[fault](scene)
    return scene
