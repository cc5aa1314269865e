"""The packet tracer's sky rectangle (program.sky_rect, packet_render.cl's sees_scene): a
packet whose pixels all lie outside the picture of the scene's box and of its lamps'
spheres is written as a miss without being traced. It must hold every point a camera ray
can meet, and change no picture."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from csgcheck import scenes
from csgcheck.reference_renderer import program, render
from csgcheck.scenes import Camera
from csgcheck.scenes.model import Box, Cone, Cylinder, Lamp, Sphere
from csgcheck.scenes.request import RenderRequest


def _open_sky(seed: int, lamp_in_view: bool) -> scenes.Scene:
    """A flat union of 40 primitives of four kinds in empty space (no ground), seen from
    scene 2's eye, and a lamp either in the picture or beside it (no scene here was written
    for it)."""
    rng = np.random.default_rng(seed)
    base = scenes.load("goruntu2")
    mat = base.materials[0].type
    prims = []
    for i in range(40):
        c = (float(rng.uniform(-200, 200)), float(rng.uniform(-100, 250)), float(rng.uniform(0, 80)))
        r = float(rng.uniform(4, 20))
        axis = rng.normal(size=3)
        axis = tuple(float(v) for v in axis / np.linalg.norm(axis))
        kind = i % 4
        if kind == 0:
            prims.append(Sphere(c, r, mat, f"S{i}"))
        elif kind == 1:
            prims.append(Box(c, (2 * r, 0.0, 0.0), (0.0, r, 0.0), (0.0, 0.0, 1.5 * r), mat, f"B{i}"))
        elif kind == 2:
            prims.append(Cylinder(c, axis, r, 2 * r, mat, f"Y{i}"))
        else:
            prims.append(Cone(c, axis, r, 2 * r, mat, f"K{i}"))
    cam = Camera.from_scene(base)
    if lamp_in_view:  # on the ray through a point at the picture's upper right, 600 away
        d = cam.ray_direction(0.8 * cam.xres, 0.15 * cam.yres)
        loc = tuple(cam.eye[k] + 600.0 * d[k] for k in range(3))
    else:
        loc = base.lamps[0].loc
    lamp = Lamp(loc, 25.0, (1.0, 1.0, 1.0))
    return dataclasses.replace(base, primitives=tuple(prims), csg=(), lamps=(lamp,))


def _rect(scene: scenes.Scene, size, precision="fp32", offset=(0.0, 0.0)):
    geo = program._geometry(scene, precision, None, False, program._limits())
    return program.sky_rect(Camera.from_scene(scene, size), geo.extent, scene.lamps, offset, program.EPSILON[precision])


@pytest.mark.parametrize("lamp_in_view", [False, True])
def test_the_sky_rectangle_holds_every_point_a_camera_ray_can_meet(lamp_in_view):
    """Points inside the solids' box and on the lamp's sphere project inside the rectangle,
    and it is tight: the lamp's picture reaches to within a pixel of its edges."""
    scene = _open_sky(3, lamp_in_view)
    size = (320, 200)
    cam = Camera.from_scene(scene, size)
    x0, y0, x1, y1 = _rect(scene, size)
    assert all(math.isfinite(v) for v in (x0, y0, x1, y1)) and x1 - x0 < size[0]
    geo = program._geometry(scene, "fp32", None, False, program._limits())
    rng = np.random.default_rng(0)
    lo, hi = geo.extent[:3], geo.extent[3:]
    inside = lo + rng.uniform(size=(2000, 3)) * (hi - lo)
    lamp = scene.lamps[0]
    u = rng.normal(size=(4000, 3))
    on_lamp = np.array(lamp.loc) + lamp.radius * u / np.linalg.norm(u, axis=1, keepdims=True)
    for p in inside:
        px, py, z = cam.project(tuple(p))
        assert z > 0 and x0 <= px <= x1 and y0 <= py <= y1
    lamp_px = np.array([cam.project(tuple(p))[:2] for p in on_lamp])
    seen = (lamp_px[:, 0] > 0) & (lamp_px[:, 0] < size[0]) & (lamp_px[:, 1] > 0) & (lamp_px[:, 1] < size[1])
    assert seen.any() == lamp_in_view
    if lamp_in_view:
        assert (lamp_px[:, 0] >= x0).all() and (lamp_px[:, 0] <= x1).all()
        assert (lamp_px[:, 1] >= y0).all() and (lamp_px[:, 1] <= y1).all()
        # the lamp is at the upper right: its picture sets the rectangle's top and right
        margin = program.SKY_MARGIN_PX
        assert lamp_px[:, 0].max() + margin == pytest.approx(x1, abs=1.0)
        assert lamp_px[:, 1].min() - margin == pytest.approx(y0, abs=1.0)


def test_no_sky_where_the_eye_is_inside_or_the_scene_unbounded_or_a_kernel_fault_moves_the_rays():
    scene = _open_sky(4, False)
    size = (160, 100)
    assert _rect(scenes.load("goruntu1"), size) == program.NO_SKY  # the ground is unbounded
    eye_inside = dataclasses.replace(scene, observer=dataclasses.replace(scene.observer, obspos=(0.0, 50.0, 40.0)))
    assert _rect(eye_inside, size) == program.NO_SKY
    lamp_on_eye = dataclasses.replace(scene, lamps=(Lamp(scene.observer.obspos, 10.0, (1.0, 1.0, 1.0)),))
    assert _rect(lamp_on_eye, size) == program.NO_SKY
    behind = dataclasses.replace(
        scene, observer=dataclasses.replace(scene.observer, rotate=scene.observer.rotate + 180.0, tilt=0.0)
    )
    b = dataclasses.replace(behind, lamps=())
    x0, y0, x1, y1 = _rect(b, size)
    assert x0 > x1 and y0 > y1  # everything behind the eye: no pixel sees anything
    sky = slice(program.PARAM_OFFSETS["SKY_RECT"], program.PARAM_OFFSETS["SKY_RECT"] + 4)
    assert np.isfinite(program.pack(scene, RenderRequest(size=size)).params[sky]).all()
    faulty = program.pack(scene, RenderRequest(size=size, faults=frozenset({"flength-default"})))
    assert tuple(faulty.params[sky]) == program.NO_SKY


@pytest.mark.parametrize(
    "precision, lamp_in_view, offset",
    [("fp32", True, (0.0, 0.0)), ("fp64", False, (0.0, 0.0)), ("fp32", False, (0.37, -0.41))],
)
def test_packets_written_as_sky_are_what_tracing_them_gives(monkeypatch, precision, lamp_in_view, offset):
    """The same picture and AOVs, bit for bit, with the sky rectangle and without it (the
    same program: the rectangle is a value of the params block), on scenes where it leaves
    out most packets, with a lamp in view and with the samples moved."""
    scene = _open_sky(5 + int(lamp_in_view), lamp_in_view)
    request = RenderRequest(size=(200, 125), precision=precision, pixel_offset=offset)
    x0, y0, x1, y1 = _rect(scene, request.size, precision, offset)
    assert (x1 - x0) * (y1 - y0) < 0.8 * 200 * 125
    with_sky = render(scene, request)
    assert "PACKET" in with_sky.defines
    monkeypatch.setattr(program, "sky_rect", lambda *args: program.NO_SKY)
    traced = render(scene, request)
    assert (traced.ids >= 0).mean() > 0.02
    assert (traced.ids == -2).any() == lamp_in_view  # the lamp's sphere, seen (render.cl: write_aovs)
    for name in ("colour", "ids", "surface", "depth", "normal", "path"):
        assert np.array_equal(getattr(with_sky, name), getattr(traced, name)), name
