"""The culling boxes of the coincidence search (csgcheck.scenes.geometry): every point whose surface
distance is below the tolerance lies in the primitive's near-surface box, and the slab test
agrees with dense sampling of each segment, for random sheared boxes, tilted cones and
cylinders and spheres at several scales and offsets."""

from __future__ import annotations

import numpy as np
import pytest

from csgcheck.scenes.geometry import near_surface_bounds, primitive_bounds, segments_meet_box
from csgcheck.scenes.inside import surface_distance
from csgcheck.scenes.model import Box, Cone, Cylinder, Sphere


def _random_primitive(rng: np.random.Generator, kind: str, scale: float, offset: float):
    loc = tuple(offset + scale * rng.normal(size=3))
    if kind == "sphere":
        return Sphere(loc, scale * rng.uniform(0.1, 2.0), "M", "S")
    if kind == "box":  # sheared: three random edge vectors, some nearly parallel
        v = scale * rng.normal(size=(3, 3))
        v[2] += rng.uniform(0, 3) * v[0]
        return Box(loc, tuple(v[0]), tuple(v[1]), tuple(v[2]), "M", "B")
    direct = tuple(rng.normal(size=3))
    cls = Cone if kind == "cone" else Cylinder
    return cls(loc, direct, scale * rng.uniform(0.05, 2.0), scale * rng.uniform(0.05, 3.0), "M", "C")


@pytest.mark.parametrize("kind", ["sphere", "box", "cone", "cylinder"])
@pytest.mark.parametrize(("scale", "offset"), [(1.0, 0.0), (1e-3, 5.0), (50.0, -1e4)])
def test_near_surface_points_lie_in_the_near_box(kind: str, scale: float, offset: float) -> None:
    rng = np.random.default_rng(7)
    for _ in range(20):
        p = _random_primitive(rng, kind, scale, offset)
        tol = scale * rng.uniform(0.02, 0.5)
        b = primitive_bounds(p)
        lo, hi = b[:3] - 0.5 * (b[3:] - b[:3]) - 2 * tol, b[3:] + 0.5 * (b[3:] - b[:3]) + 2 * tol
        pts = rng.uniform(lo, hi, size=(200000, 3))
        near = surface_distance(p, pts) < tol
        assert near.sum() > 20, "the sample must reach the surface"
        box = near_surface_bounds(p, tol)
        inside = np.all((pts >= box[:3]) & (pts <= box[3:]), axis=1)
        assert np.all(inside[near]), f"{p}: a point within {tol} of the surface outside {box}"
        # and the box is not vacuous: finite, and the primitive's own box as the tolerance goes to 0
        assert np.all(np.isfinite(box))
        np.testing.assert_allclose(near_surface_bounds(p, 0.0), b, rtol=1e-8, atol=1e-8 * np.abs(b).max())


def test_segments_meet_box_agrees_with_sampling() -> None:
    rng = np.random.default_rng(11)
    box = np.array([-2.0, -1.5, -1.0, 2.0, 1.5, 2.5])
    origins = rng.uniform(-4, 4, size=(4000, 3))
    dirs = rng.normal(size=(4000, 3))
    dirs[:300, rng.integers(0, 3, 300)] = 0.0  # directions along a slab
    dirs[300:400, :2] = 0.0
    t_max = rng.uniform(0.1, 6, size=4000)
    got = segments_meet_box(origins, dirs, t_max, box)
    ts = np.linspace(0, 1, 4001)[None, :] * t_max[:, None]
    pts = origins[:, None, :] + ts[..., None] * dirs[:, None, :]
    sampled = np.all((pts >= box[:3]) & (pts <= box[3:]), axis=2).any(axis=1)
    assert np.all(got[sampled]), "a segment with a sample in the box is said to miss it"
    # sampling may miss a corner the segment grazes; it must be rare
    assert (got & ~sampled).sum() <= 0.01 * len(got)
    assert 0.1 < got.mean() < 0.9


def test_cross_is_numpys_bit_for_bit() -> None:
    from csgcheck.scenes.geometry import cross

    rng = np.random.default_rng(3)
    for shape in [(1000, 3), (3,), (4, 5, 3)]:
        a = rng.normal(size=shape) * rng.uniform(1e-8, 1e8, size=shape)
        b = rng.normal(size=shape)
        assert np.array_equal(cross(a, b), np.cross(a, b))
    a = rng.normal(size=(50, 3))
    assert np.array_equal(cross(a, a[0]), np.cross(a, a[0]))


def test_points_in_a_box_by_sorted_search_are_those_a_scan_finds():
    """The judge finds a picture's edge points in each primitive's near-surface box by two
    binary searches along x (csgcheck.harness.judge.regions._SortedPoints): the same indices as testing every
    point, with ties on the box's faces, NaN coordinates and unbounded boxes."""
    from csgcheck.harness.judge.regions import _SortedPoints

    rng = np.random.default_rng(7)
    for _ in range(500):
        n = int(rng.integers(0, 60))
        points = rng.normal(size=(n, 3)).round(1)  # rounded: points on the box's faces
        if n and rng.random() < 0.3:
            points[rng.integers(0, n), rng.integers(0, 3)] = np.nan
        box = np.sort(rng.normal(size=(2, 3)).round(1), axis=0).reshape(-1)
        if rng.random() < 0.2:
            box[:3] = -np.inf
        if rng.random() < 0.2:
            box[3:] = np.inf
        scan = np.flatnonzero(np.all((points >= box[:3]) & (points <= box[3:]), axis=1))
        assert np.array_equal(_SortedPoints(points).in_box(box), scan)
