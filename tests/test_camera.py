"""The camera of thesis.md §5 (project reading)."""

from __future__ import annotations

import math

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from csgcheck import scenes
from csgcheck.scenes import Camera, pixel_window
from csgcheck.scenes.model import Resolution


def _cam(rotate=-25.0, tilt=8.0, size=None):
    s = scenes.load("goruntu1")
    obs = s.observer
    s = type(s)(s.resolution, s.environment, type(obs)(obs.flength, obs.obspos, rotate, tilt), s.ambient)
    return Camera.from_scene(s, size)


def test_forward_for_rotate_minus_25_tilt_8():
    cam = _cam()
    r, t = math.radians(-25), math.radians(8)
    expected = (math.sin(r) * math.cos(t), math.cos(r) * math.cos(t), -math.sin(t))
    assert cam.forward == pytest.approx(expected, abs=1e-15)


def test_right_is_forward_cross_z_and_frame_is_orthonormal():
    cam = _cam()
    f = cam.forward
    cross = (f[1] * 1 - 0, 0 - f[0] * 1, 0.0)
    n = math.hypot(*cross)
    assert cam.right == pytest.approx(tuple(c / n for c in cross), abs=1e-15)
    for a, b in ((cam.forward, cam.right), (cam.forward, cam.up), (cam.right, cam.up)):
        assert abs(sum(x * y for x, y in zip(a, b))) < 1e-15
    assert cam.up[2] > 0  # z is up, no roll


def test_point_on_view_axis_projects_to_image_centre():
    cam = _cam()
    p = tuple(cam.eye[k] + 1234.5 * cam.forward[k] for k in range(3))
    px, py, depth = cam.project(p)
    assert (px, py) == pytest.approx((cam.xres / 2, cam.yres / 2), abs=1e-9)
    assert depth == pytest.approx(1234.5)


def test_image_plane_size_from_resolution_and_pitch():
    cam = _cam()
    assert cam.height == 2.0
    assert cam.width == pytest.approx(2.0 * 320 / 200)
    assert cam.vertical_fov_degrees == pytest.approx(math.degrees(2 * math.atan(1 / 3.5)))


def test_top_left_pixel_looks_up_and_left():
    cam = _cam(rotate=0.0, tilt=0.0)
    d = cam.ray_direction(0.5, 0.5)
    assert d[0] < 0 and d[2] > 0 and d[1] > 0


@settings(max_examples=200, deadline=None)
@given(
    st.floats(-180, 180),
    st.floats(-80, 80),
    st.floats(0.0, 320.0),
    st.floats(0.0, 200.0),
)
def test_project_inverts_ray_direction(rotate, tilt, px, py):
    cam = _cam(rotate, tilt)
    d = cam.ray_direction(px, py)
    p = tuple(cam.eye[k] + 500.0 * d[k] for k in range(3))
    qx, qy, _ = cam.project(p)
    assert (qx, qy) == pytest.approx((px, py), abs=1e-7)


def test_other_size_keeps_the_framing():
    a, b = _cam(), _cam(size=(640, 400))
    assert a.ray_direction(160, 100) == pytest.approx(b.ray_direction(320, 200))
    assert b.width == a.width


def test_pixel_window():
    res = Resolution(320, 200, xrange=(0.25, 0.5), yrange=(0.0, 1.0))
    assert pixel_window(res) == (80, 160, 0, 200)
    assert pixel_window(Resolution(10, 10, xrange=(0.31, 0.33))) == (3, 4, 0, 10)


def test_pixel_offset_moves_every_sample_and_is_bounded():
    """``pixel_offset`` (the light-path evidence's moved renders) moves each sample by that
    many pixels: a whole pixel right is the picture one column over, exactly; beyond a pixel
    it is refused."""
    import numpy as np

    from csgcheck.reference_renderer import render
    from csgcheck.scenes.request import RenderRequest

    s = scenes.load("goruntu2")
    plain = render(s, RenderRequest(size=(64, 40)))
    moved = render(s, RenderRequest(size=(64, 40), pixel_offset=(1.0, 0.0)))
    assert (plain.ids[:, 1:] != plain.ids[:, :-1]).any()
    assert np.array_equal(moved.ids[:, :-1], plain.ids[:, 1:])
    assert np.allclose(moved.colour[:, :-1], plain.colour[:, 1:], atol=1e-9)
    with pytest.raises(ValueError, match="pixel_offset"):
        RenderRequest(pixel_offset=(1.5, 0.0))
