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

from csgcheck import scenes
from csgcheck.harness.judge.regions import edge_band
from csgcheck.reference_renderer import program, render
from csgcheck.scenes.request import RenderRequest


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


def _crowd(n: int, seed: int) -> scenes.Scene:
    """A flat union of ``n`` primitives of every kind at random places, sizes and
    orientations, three small CSG solids among them and a ground (no scene here was
    written for it)."""
    import dataclasses

    from csgcheck.scenes.model import Box, Cone, CsgLine, Cylinder, Sphere

    rng = np.random.default_rng(seed)
    base = scenes.load("goruntu2")
    mat = base.materials[0].type
    prims, lines = [base.primitives[0]], []

    def place() -> tuple[float, float, float]:
        x, y = rng.uniform(-260, 260), rng.uniform(-180, 260)
        return (float(x), float(y), float(rng.uniform(5, 60)))

    def axis() -> tuple[float, float, float]:
        v = rng.normal(size=3)
        return tuple(float(c) for c in v / np.linalg.norm(v))

    for k in range(3):  # a box minus a sphere at its corner, three times (first: their code's constants)
        c = (-150.0 + 150 * k, 300.0, 20.0)
        prims.append(Box(c, (30.0, 0.0, 0.0), (0.0, 30.0, 0.0), (0.0, 0.0, 30.0), mat, f"HB{k}"))
        prims.append(Sphere(c, 18.0, mat, f"HS{k}"))
        lines.append(CsgLine(f"HB{k}", "P", f"HS{k}", "P", "-", f"H{k}"))
    for i in range(n):
        r = float(rng.uniform(3, 14))
        kind = i % 4
        if kind == 0:
            prims.append(Sphere(place(), r, mat, f"S{i}"))
        elif kind == 1:
            frame = np.linalg.qr(rng.normal(size=(3, 3)))[0] * rng.uniform(4, 20, size=3)
            prims.append(Box(place(), *(tuple(float(c) for c in v) for v in frame), mat, f"B{i}"))
        elif kind == 2:
            prims.append(Cylinder(place(), axis(), r, float(rng.uniform(5, 30)), mat, f"Y{i}"))
        else:
            prims.append(Cone(place(), axis(), r, float(rng.uniform(5, 30)), mat, f"K{i}"))
    return dataclasses.replace(base, primitives=tuple(prims), csg=tuple(lines))


@pytest.mark.parametrize("precision", ["fp64", "fp32"])
def test_a_flat_union_of_hundreds_takes_the_packet_tracer_and_draws_what_the_interpreter_does(monkeypatch, precision):
    """A flat union of 300 primitives of every kind (and three CSG solids) is traced by
    packets through the BVH, its one-leaf solids read from the tables (issue 25: such
    scenes ran the one-ray interpreter at 2-3x POV-Ray's speed), and draws the
    interpreter's picture."""
    scene = _crowd(300, seed=25)
    request = RenderRequest(size=(160, 100), precision=precision)
    packet, one_ray = _pair(monkeypatch, scene, request)
    _agree(packet, one_ray, 1e-4 if precision == "fp64" else 5e-4)
    assert len(np.unique(packet.ids)) > 100


def test_the_packet_code_does_not_grow_with_one_leaf_solids():
    """The generated code of a flat union is the same for 200 and 2000 primitives: the
    one-leaf solids' kinds, data and BVH are tables (only the CSG solids are code), so
    PoCL builds one program for both."""
    from csgcheck.reference_renderer import raycast

    request = RenderRequest(size=(64, 40))
    small, large = (program.pack(_crowd(n, seed=3), request) for n in (200, 2000))
    assert "PACKET" in small.defines and "PACKET" in large.defines
    assert raycast.kernel_source(small) == raycast.kernel_source(large)
    assert len(large.top) > len(small.top) > 200


def test_a_bvh_node_names_its_nearer_child_for_every_sign_of_the_direction():
    """ordered_nodes writes each inner node's order code (split axis, which child comes
    first along it) so that the packet reads its nearer child from the node, not from the
    children's boxes: for every octant of directions the child it names first has the
    smaller box centre along the axis the children are furthest apart on, times the
    direction's sign; leaves are as built; an unbounded child box still gives a code."""
    from csgcheck.reference_renderer import packet

    rng = np.random.default_rng(7)
    lo = rng.uniform(-100, 100, (60, 3))
    boxes = np.hstack([lo, lo + rng.uniform(1, 30, (60, 3))])
    boxes[5] = [-np.inf, -np.inf, -np.inf, np.inf, np.inf, 0.0]  # a half-space's box
    nodes, node_boxes, _ = program.build_bvh(boxes)
    table = packet.ordered_nodes(nodes, node_boxes)
    assert table.dtype == np.int32 and table.shape == (len(nodes), 2)
    inner = 0
    for (first, count), (tfirst, tcount) in zip(nodes, table):
        assert tfirst == first
        if count > 0:
            assert tcount == count
            continue
        inner += 1
        order = -1 - int(tcount)
        assert 0 <= order < 6
        axis = order >> 1
        with np.errstate(invalid="ignore"):
            sums = node_boxes[[first, first + 1]][:, :3] + node_boxes[[first, first + 1]][:, 3:]
            apart = np.nan_to_num(sums[1] - sums[0], nan=0.0, posinf=0.0, neginf=0.0)  # no centre: no order
        assert abs(apart[axis]) == np.abs(apart).max()
        for back in range(8):
            near = first + (((back >> axis) ^ order) & 1)
            sign = -1.0 if (back >> axis) & 1 else 1.0
            assert sign * apart[axis] * (1 if near == first else -1) >= 0  # the near child's centre first
    assert inner >= 10


def _twins(observer) -> scenes.Scene:
    """A flat union of 48 pairs of coincident solids (identical spheres, boxes and
    box-minus-sphere solids, so both the tables' one-leaf solids and the generated cases)
    in a ring, seen by ``observer`` (no scene here was written for it)."""
    import dataclasses

    from csgcheck.scenes.model import Box, CsgLine, Sphere

    base = scenes.load("goruntu2")
    mat = base.materials[0].type
    prims, lines = [base.primitives[0]], []
    for i in range(48):
        a = 2 * np.pi * i / 48
        c = (float(220 * np.cos(a)), float(40 + 220 * np.sin(a)), 30.0)
        for twin in "AB":
            if i % 3 == 0:
                prims.append(Sphere(c, 16.0, mat, f"S{i}{twin}"))
            elif i % 3 == 1:
                prims.append(Box(c, (24.0, 0.0, 0.0), (0.0, 24.0, 0.0), (0.0, 0.0, 24.0), mat, f"B{i}{twin}"))
            else:
                prims.append(Box(c, (24.0, 0.0, 0.0), (0.0, 24.0, 0.0), (0.0, 0.0, 24.0), mat, f"H{i}{twin}"))
                prims.append(Sphere(c, 14.0, mat, f"HS{i}{twin}"))
                lines.append(CsgLine(f"H{i}{twin}", "P", f"HS{i}{twin}", "P", "-", f"C{i}{twin}"))
    return dataclasses.replace(base, observer=observer, primitives=tuple(prims), csg=tuple(lines))


@pytest.mark.parametrize("rotate", [-25.0, 155.0, 65.0, -115.0])
def test_which_of_two_coincident_solids_shows_does_not_depend_on_a_packets_bvh_order(monkeypatch, rotate):
    """The packet tracer visits a BVH node's nearer child first, an order that differs
    with the packet's direction; where two coincident solids tie, the one earlier in the
    BVH's order must still win, as in the interpreter's fixed order. From four sides of a
    ring of coincident pairs (each side reverses the order of some of the BVH's
    subtrees) the two tracers' ID maps are identical wherever a pair ties."""
    import dataclasses

    base = scenes.load("goruntu2").observer
    a = np.radians(rotate - base.rotate)
    x, y, z = base.obspos
    observer = dataclasses.replace(
        base, obspos=(float(x * np.cos(a) - y * np.sin(a)), float(x * np.sin(a) + y * np.cos(a)), z), rotate=rotate
    )
    scene = _twins(observer)
    request = RenderRequest(size=(160, 100), precision="fp32")
    monkeypatch.setattr(program, "GENERATED_MAX_INSTRUCTIONS", 10**6)
    from csgcheck.reference_renderer import raycast

    assert "trace_bvh_solid" in raycast.kernel_source(program.pack(scene, request))
    packet = render(scene, request)
    monkeypatch.setattr(program, "GENERATED_MAX_INSTRUCTIONS", 0)
    one_ray = render(scene, request)
    assert "GENERIC_TRACE" in one_ray.defines
    names = [p.name for p in scene.primitives]
    interior = ~(edge_band(one_ray.ids) | edge_band(packet.ids))
    shown = interior & (packet.ids >= 0)
    assert np.count_nonzero(shown) > 500
    assert np.array_equal(packet.ids[interior], one_ray.ids[interior])
    # a pair's twins have the same box, so the BVH keeps their scene order: the first shows
    assert not any(names[i].endswith("B") for i in np.unique(packet.ids[shown]))
