"""Each primitive's span along a ray agrees with its inside test (csgcheck.scenes.inside), in any
orientation; the extra features (planes, polygons, lamps, reflection) render as the
thesis says."""

from __future__ import annotations

import dataclasses
import math
import os
import subprocess
import sys

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from csgcheck.reference_renderer import program, render
from csgcheck.scenes import Camera, csg
from csgcheck.scenes.inside import inside_primitive
from csgcheck.scenes.model import (
    Box,
    Cone,
    CsgLine,
    Cylinder,
    Environment,
    Ground,
    Lamp,
    Material,
    Plane,
    Polygon,
    Sphere,
)
from csgcheck.scenes.request import RenderRequest

from . import kernels
from .strategies import box_edges, simple_scene

unit = st.floats(-1, 1)
axis = st.tuples(unit, unit, unit).filter(lambda v: math.sqrt(sum(x * x for x in v)) > 0.1)
centre = st.tuples(st.floats(-50, 50), st.floats(-50, 50), st.floats(-50, 50))
size = st.floats(5, 60)


@st.composite
def any_primitive(draw):
    kind = draw(st.sampled_from(["SPHERE", "BOX", "CYLINDER", "CONE", "PLANE", "GROUND"]))
    if kind == "SPHERE":
        return Sphere(draw(centre), draw(size), "M", "X")
    if kind == "BOX":
        e1, e2, e3 = draw(box_edges())
        scale = draw(size) / max(e1[0], e2[1], e3[2])
        # rotate the sheared box about an arbitrary axis
        a = np.array(draw(axis))
        a /= np.linalg.norm(a)
        ang = draw(st.floats(0, math.pi))
        k = np.array([[0, -a[2], a[1]], [a[2], 0, -a[0]], [-a[1], a[0], 0]])
        rot = np.eye(3) + math.sin(ang) * k + (1 - math.cos(ang)) * k @ k
        v = [tuple(rot @ (np.array(e) * scale)) for e in (e1, e2, e3)]
        return Box(draw(centre), *v, "M", "X")
    if kind in ("CYLINDER", "CONE"):
        cls = Cylinder if kind == "CYLINDER" else Cone
        return cls(draw(centre), draw(axis), draw(size), draw(size), "M", "X")
    if kind == "PLANE":
        return Plane((*draw(axis), draw(st.floats(-20, 20))), "M", "X")
    return Ground("M", "X")


@settings(max_examples=60, deadline=None)
@given(any_primitive(), st.integers(0, 2**31))
def test_spans_agree_with_the_inside_test(prim, seed):
    rng = np.random.default_rng(seed)
    n = 256
    origins = rng.uniform(-150, 150, (n, 3))
    dirs = rng.normal(size=(n, 3))
    dirs /= np.linalg.norm(dirs, axis=1)[:, None]
    scene = simple_scene([prim])
    for precision, eps in (("fp64", 1e-7), ("fp32", 2e-2)):
        lists = kernels.root_spans(scene, origins, dirs, precision)
        ts = np.linspace(-400, 400, 801)
        for o, d, spans in zip(origins, dirs, lists):
            pts = o + ts[:, None] * d
            want = inside_primitive(prim, pts)
            got = np.zeros(len(ts), bool)
            near_end = np.zeros(len(ts), bool)
            for t0, _, t1, _ in spans:
                got |= (ts >= t0) & (ts <= t1)
                for t in (t0, t1):
                    if math.isfinite(t):
                        near_end |= np.abs(ts - t) < eps * 400
            bad = (got != want) & ~near_end
            assert not bad.any(), (precision, prim, o, d, spans, ts[bad][:5])


def test_box_slabs_are_nan_free_on_a_slab_plane():
    box = Box((0.0, 0.0, 0.0), (10.0, 0.0, 0.0), (0.0, 10.0, 0.0), (0.0, 0.0, 10.0), "M", "B")
    scene = simple_scene([box])
    # origins exactly on slab planes, directions parallel to them
    origins = np.array([[0.0, -5.0, 5.0], [10.0, -5.0, 0.0], [5.0, -5.0, 10.0], [0.0, 5.0, 5.0]])
    dirs = np.array([[0.0, 1.0, 0.0], [0.0, 1.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]])
    for precision in ("fp64", "fp32"):
        for spans in kernels.root_spans(scene, origins, dirs, precision):
            assert all(math.isfinite(t0) and math.isfinite(t1) for t0, _, t1, _ in spans)
            assert len(spans) <= 1


AMB_ONLY = (
    Material("G", "DUZ", (0.5, 0.25, 0.125), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0), 1.0),
    Material("W", "DUZ", (0.25, 0.75, 1.0), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0), 1.0),
)


def _corridor(rdepth: int, minwgt=(0.03, 0.03, 0.03)):
    """A floor between two walls, ambient-only materials: every level of the ray tree is
    a known constant colour."""
    front = Box((-1000.0, 400.0, 0.0), (2000.0, 0.0, 0.0), (0.0, 50.0, 0.0), (0.0, 0.0, 4000.0), "W", "FRONT")
    back = Box((-1000.0, -450.0, 0.0), (2000.0, 0.0, 0.0), (0.0, 50.0, 0.0), (0.0, 0.0, 4000.0), "W", "BACK")
    s = simple_scene(
        [Ground("G", "FLOOR"), front, back],
        materials=AMB_ONLY,
        obspos=(0.0, -200.0, 100.0),
        tilt=20.0,
        ambient=(1.0, 1.0, 1.0),
    )
    env = Environment((0.8, 0.8, 0.8), (0.5, 0.5, 0.5), minwgt, (1.0, 1.0, 1.0), rdepth)
    return dataclasses.replace(s, environment=env)


G, W = np.array(AMB_ONLY[0].ambrfl), np.array(AMB_ONLY[1].ambrfl)


def _floor_seeing_front_wall(scene) -> np.ndarray:
    d = Camera.from_scene(scene).ray_directions()
    return d[..., 1] > 0.3  # steep enough to reach the walls low down


@pytest.mark.parametrize("precision", ["fp64", "fp32"])
def test_mirror_reflection_follows_the_ray_tree(precision):
    one = render(_corridor(1), RenderRequest(precision=precision))
    three = render(_corridor(3), RenderRequest(precision=precision))
    floor = (one.ids == 0) & _floor_seeing_front_wall(_corridor(1))
    assert floor.sum() > 1000
    # depth 1: LOCLWGT * local only
    assert np.allclose(one.colour[one.ids == 0], 0.8 * G, atol=1e-5)
    # floor -> front wall -> back wall: 0.8 g + 0.5 (0.8 w + 0.5 (0.8 w))
    want = 0.8 * G + 0.5 * 0.8 * W + 0.25 * 0.8 * W
    assert np.mean(np.all(np.abs(three.colour[floor] - want) < 1e-4, axis=1)) > 0.95


def test_minwgt_cuts_the_ray_tree():
    # the weight is 1, 0.5, 0.25 at depths 1, 2, 3: MINWGT 0.3 stops it at depth 3 of 4
    cut = render(_corridor(4, minwgt=(0.3, 0.3, 0.3)), RenderRequest(precision="fp64"))
    three = render(_corridor(3), RenderRequest(precision="fp64"))
    four = render(_corridor(4), RenderRequest(precision="fp64"))
    floor = (cut.ids == 0) & _floor_seeing_front_wall(_corridor(4))
    assert np.array_equal(cut.colour[floor], three.colour[floor])
    assert not np.array_equal(four.colour[floor], three.colour[floor])


def test_visible_lamp_shows_loclwgt_times_intens():
    lamp = Lamp((0.0, 0.0, 0.0), 30.0, (0.9, 0.6, 0.3))
    s = simple_scene([Sphere((200.0, 300.0, 0.0), 10.0, "M", "S")], lamps=[lamp], loclwgt=(0.8, 0.8, 0.8))
    r = render(s, RenderRequest(precision="fp64"))
    lit = r.ids == -2
    assert lit.sum() > 100 and np.all(r.surface[lit] == 0)
    assert np.allclose(r.colour[lit], 0.8 * np.array(lamp.intens), atol=1e-6)


def test_plane_half_space_and_polygon_surface():
    # a PLANE y <= 100 cuts a sphere in half; a square POLYGON floats in front
    plane = Plane((0.0, 2.0, 0.0, -200.0), "M", "CUT")  # 2y - 200 <= 0, normalised to y <= 100
    sphere = Sphere((0.0, 100.0, 0.0), 60.0, "M", "S")
    square = Polygon(((-80.0, 0.0, 10.0), (-40.0, 0.0, 10.0), (-40.0, 0.0, 50.0), (-80.0, 0.0, 50.0)), "M", "Q")
    s = simple_scene([sphere, plane, square], csg=[CsgLine("S", "P", "CUT", "P", "-", "HALF")])
    r = render(s, RenderRequest(precision="fp64", size=(320, 200)))
    cam = Camera.from_scene(s, (320, 200))
    # the visible sphere surface is the back half (y > 100) seen through the cut face
    sph = r.ids == 0
    cut = r.ids == 1
    assert cut.sum() > 500 and sph.sum() == 0  # from the front only the flat cut shows
    assert np.allclose(r.normal[cut], [0.0, -1.0, 0.0], atol=1e-9)  # flipped: faces the eye
    assert np.allclose(r.depth[cut] * cam.ray_directions()[cut][:, 1], 100.0 - cam.eye[1], atol=1e-6)
    quad = r.ids == 2
    u0, v0, _ = cam.project((-80.0, 0.0, 50.0))
    u1, v1, _ = cam.project((-40.0, 0.0, 10.0))
    inside = np.zeros_like(quad)
    inside[math.ceil(v0 - 0.5) : math.floor(v1 - 0.5) + 1, math.ceil(u0 - 0.5) : math.floor(u1 - 0.5) + 1] = True
    band = np.zeros_like(quad)
    band[math.floor(v0 - 0.5) : math.ceil(v1 - 0.5) + 1, math.floor(u0 - 0.5) : math.ceil(u1 - 0.5) + 1] = True
    assert np.all(quad[inside]) and not np.any(quad & ~band)


def test_span_storage_is_sized_from_the_tree():
    """A chain of 1025 differences needs about 2 spans a leaf: more than private memory
    holds, so the span stack moves to global scratch, sized from the tree."""
    prims = [Sphere((float(i), 0.0, 0.0), 1.0, "M", f"S{i}") for i in range(1025)]
    lines, prev = [], "S0"
    for i in range(1, len(prims)):
        lines.append(CsgLine(prev, "P" if i == 1 else "C", f"S{i}", "P", "-", f"C{i}"))
        prev = f"C{i}"
    scene = simple_scene(prims, csg=lines)
    packed = program.pack(scene, RenderRequest(precision="fp64"))
    assert len(csg.forest(scene)) == 1 and csg.depth(csg.forest(scene)[0]) == len(prims) - 1
    assert packed.span_cap >= 2 * len(prims)
    assert packed.scratch_bytes == program.span_stack_bytes(packed.span_cap, packed.max_stack, "fp64")
    assert "SPANS_GLOBAL" in packed.defines and "GENERIC_TRACE" in packed.defines
    small = program.pack(simple_scene(prims[:3], csg=lines[:2]))
    assert "SPANS_GLOBAL" not in small.defines and small.scratch_bytes == 0
    # the same primitives in a union are split into bounded solids
    union = simple_scene(prims, csg=[dataclasses.replace(ln, op="+") for ln in lines])
    assert len(program.pack(union).program) > len(prims)


def test_missing_opencl_platform_says_what_to_install(tmp_path):
    env = dict(os.environ, OCL_ICD_VENDORS=str(tmp_path), OPENCL_VENDOR_PATH=str(tmp_path))
    proc = subprocess.run(
        [sys.executable, "-m", "csgcheck", "render", "goruntu1", "-o", str(tmp_path / "x.png")],
        env=env,
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert proc.returncode == 2
    assert "pocl-opencl-icd" in proc.stderr and "Traceback" not in proc.stderr
    assert not (tmp_path / "x.png").exists()
