"""The checker texture (thesis §3, project reading): cubes of side 1/TILE, and one colour
per hit even where a face lies exactly on a cube boundary (issue 10)."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from csgcheck import scenes
from csgcheck.harness.judge.regions import edge_band
from csgcheck.harness.renderers import PovRay
from csgcheck.reference_renderer import render
from csgcheck.scenes.model import Box, Checker, Lamp, Material, Observer, Sphere
from csgcheck.scenes.request import RenderRequest

RED, BLUE = (1.0, 0.15, 0.15), (0.15, 0.15, 1.0)


def boundary_box_scene(tile: float = 0.04) -> scenes.Scene:
    """A box whose six faces lie on multiples of 1/TILE (25 units at TILE 0.04), and a
    sphere resting on its top face, both checkered."""
    base = scenes.load("goruntu1")
    side = 1.0 / tile
    mat = Material("CH", "CHECKER", (0.3, 0.3, 0.3), (0.7, 0.7, 0.7), (0.0, 0.0, 0.0), 10.0, Checker(RED, BLUE, tile))
    box = Box((-6 * side, -4 * side, 0.0), (12 * side, 0.0, 0.0), (0.0, 8 * side, 0.0), (0.0, 0.0, 4 * side), "CH", "B")
    ball = Sphere((0.0, 0.0, 4 * side + 1.5 * side), 1.5 * side, "CH", "S")
    eye = Observer(6.0, (-9 * side, -30 * side, 22 * side), 16.7, 32.6)
    lamp = Lamp((-20 * side, -40 * side, 60 * side), 1.0, (0.8, 0.8, 0.8))
    return dataclasses.replace(base, materials=(mat,), observer=eye, lamps=(lamp,), primitives=(box, ball), csg=())


def tile_class(colour: np.ndarray) -> np.ndarray:
    """1 where a pixel shows the red tile, 2 the blue one (their hues differ), 0 dark."""
    r, b = colour[..., 0], colour[..., 2]
    out = np.where(r > b, 1, 2)
    out[np.maximum(r, b) < 1e-3] = 0
    return out


def isolated(cls: np.ndarray, ids: np.ndarray, surf: np.ndarray) -> np.ndarray:
    """Pixels none of whose 8 neighbours on the same surface shows the same tile (a tile
    seen at a grazing angle is a thin line, still connected along the line)."""
    h, w = cls.shape
    pad = lambda a, v: np.pad(a, 1, constant_values=v)  # noqa: E731
    c, i, s = pad(cls, -1), pad(ids, -9), pad(surf, -9)
    has_surface_neighbour = np.zeros((h, w), bool)
    has_same_tile = np.zeros((h, w), bool)
    for dy in (-1, 0, 1):
        for dx in (-1, 0, 1):
            if dx or dy:
                same_surface = (i[1 + dy : 1 + dy + h, 1 + dx : 1 + dx + w] == ids) & (
                    s[1 + dy : 1 + dy + h, 1 + dx : 1 + dx + w] == surf
                )
                has_surface_neighbour |= same_surface
                has_same_tile |= same_surface & (c[1 + dy : 1 + dy + h, 1 + dx : 1 + dx + w] == cls)
    return has_surface_neighbour & ~has_same_tile & (ids >= 0)


def hand_box_tiles(s: scenes.Scene, size, tile: float) -> tuple[np.ndarray, np.ndarray]:
    """Per pixel, the tile (1, 2) of the box's visible hit computed here in float64 from the
    .RT values: slab test, the hit face's coordinate set exactly to the face, cube index
    floor(c * TILE) (a coordinate on a boundary takes the + side, the stated rule); 0 where
    the ray misses. Also a mask of hits too near an in-face tile edge to call."""
    eye, ray = _thesis_camera(s, size)
    box = s.primitives[0]
    lo = np.array(box.loc)
    hi = lo + np.array(box.v1) + np.array(box.v2) + np.array(box.v3)
    tiles = np.zeros((size[1], size[0]), int)
    near_edge = np.zeros((size[1], size[0]), bool)
    for j in range(size[1]):
        for i in range(size[0]):
            d = ray(i + 0.5, j + 0.5)
            with np.errstate(divide="ignore"):
                ta, tb = (lo - eye) / d, (hi - eye) / d
            t_near = np.minimum(ta, tb)
            axis = int(np.argmax(t_near))
            t0, t1 = t_near[axis], np.maximum(ta, tb).min()
            if not t0 < t1 or t0 <= 0:
                continue
            p = eye + t0 * d
            p[axis] = lo[axis] if d[axis] > 0 else hi[axis]
            c = p * tile
            q = np.floor(c)
            frac = np.delete(c - q, axis)
            near_edge[j, i] = bool(np.any(np.minimum(frac, 1 - frac) < 2e-3))
            tiles[j, i] = 1 if int(q.sum()) % 2 == 0 else 2
    return tiles, near_edge


@pytest.mark.parametrize("precision", ["fp32", "fp64"])
def test_faces_on_cube_boundaries_have_one_tile(precision):
    s = boundary_box_scene()
    size = (200, 125)
    r = render(s, RenderRequest(size=size, precision=precision))
    cls = tile_class(r.colour)
    box = r.ids == 0
    assert box.mean() > 0.2 and (r.ids == 1).sum() > 200
    # every box pixel shows the tile the rule gives at its exact hit point
    tiles, near_edge = hand_box_tiles(s, size, s.materials[0].check.tile)
    check = box & (tiles > 0) & ~near_edge & ~edge_band(r.ids)
    wrong = check & (cls != tiles)
    assert check.sum() > 5000
    assert wrong.sum() == 0, f"{wrong.sum()} of {check.sum()} box pixels show the other tile"
    # and no isolated pixel of another tile than the rule gives, even at the tiles' edges
    lone = isolated(cls, r.ids, r.surface) & box & (tiles > 0) & (cls != tiles) & ~edge_band(r.ids)
    assert lone.sum() == 0, f"{lone.sum()} isolated pixels of the other tile"
    for face in np.unique(r.surface[box]):
        on_face = box & (r.surface == face)
        if on_face.sum() > 1500:
            share = (cls[on_face] == 1).mean()
            assert 0.2 < share < 0.8, f"face {face}: red share {share:.2f}"


def test_boundary_rule_matches_povray():
    """POV-Ray's checker takes the + side of a boundary (floor(x + 1e-10)); so does ours."""
    s = boundary_box_scene()
    r = render(s, RenderRequest(size=(320, 200), precision="fp32", specular="blinn"))
    pov = PovRay().render(s, RenderRequest(size=(320, 200)))
    assert pov.ok, pov.failure
    same_prim = (r.ids == pov.ids) & (r.ids >= 0)
    differ = (tile_class(r.colour) != tile_class(pov.colour)) & same_prim
    assert differ.sum() <= 0.002 * same_prim.sum(), f"{differ.sum()} pixels show the other tile than POV-Ray"


def _thesis_camera(s: scenes.Scene, size):
    """The camera of thesis.md §5 written out here by hand (not scenes.Camera): forward
    (sin R cos T, cos R cos T, -sin T), right = forward x z, a plane FLENGTH ahead, 2 high."""
    rot, tilt = np.radians(s.observer.rotate), np.radians(s.observer.tilt)
    f = np.array([np.sin(rot) * np.cos(tilt), np.cos(rot) * np.cos(tilt), -np.sin(tilt)])
    right = np.cross(f, [0.0, 0.0, 1.0])
    right /= np.linalg.norm(right)
    up = np.cross(right, f)
    res = s.resolution
    width = 2.0 * res.xres * res.xpitch / (res.yres * res.ypitch)

    def ray(px: float, py: float) -> np.ndarray:
        d = s.observer.flength * f + (px / size[0] - 0.5) * width * right + (0.5 - py / size[1]) * 2.0 * up
        return d / np.linalg.norm(d)

    return np.array(s.observer.obspos), ray


@pytest.mark.parametrize("tile", [0.04, 0.5, 3.0])
def test_checker_cube_size_is_one_over_tile(tile):
    """Along a ray grazing the ground the tile changes exactly at multiples of 1/TILE:
    hand-computed cube indices at the ground hit points of chosen pixels."""
    base = scenes.load("goruntu1")
    mat = Material("CH", "CHECKER", (1.0, 1.0, 1.0), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0), 1.0, Checker(RED, BLUE, tile))
    g = dataclasses.replace(base.primitives[0], matl="CH")
    s = dataclasses.replace(base, materials=(mat,), lamps=(), primitives=(g,), csg=())
    size = (160, 100)
    r = render(s, RenderRequest(size=size, precision="fp64"))
    eye, ray = _thesis_camera(s, size)
    on_ground = np.argwhere(r.ids == 0)
    assert len(on_ground) > 1000
    rng = np.random.default_rng(7)
    checked = 0
    for j, i in on_ground[rng.choice(len(on_ground), 200, replace=False)]:
        d = ray(i + 0.5, j + 0.5)
        p = eye + (-eye[2] / d[2]) * d
        q = np.floor(p[:2] * tile)
        frac = p[:2] * tile - q
        if np.any(np.minimum(frac, 1 - frac) < 1e-3):
            continue  # too near a tile edge for a clean hand computation
        expected = 1 if int(q.sum()) % 2 == 0 else 2  # z = 0 lies in cube 0: TILE1 when x + y is even
        assert tile_class(r.colour[j, i][None, None])[0, 0] == expected, (i, j, p, tile)
        checked += 1
    assert checked > 150
