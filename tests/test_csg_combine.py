"""The kernel's COMBINE agrees with a pure-Python Table 5.1 on random span pairs, and the
regularised set operations hold on shared faces (thesis ch. 5, thesis.md §4)."""

from __future__ import annotations

import math
import random

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from csgcheck.reference_renderer import program
from csgcheck.scenes.model import Box, Cone, CsgLine, Cylinder, Plane, Sphere
from csgcheck.scenes.request import RenderRequest

from . import kernels, table51
from .strategies import simple_scene

TOL = 2.0**-6
NUDGES = [0.0, 2.0**-8, -(2.0**-8), 2.0**-4, -(2.0**-4)]  # within and beyond the tolerance


def span_list(rng: random.Random, code_base: int):
    """Sorted disjoint spans on a coarse grid, nudged within and beyond the tolerance;
    between two lists this gives disjoint, overlapping, nested, touching and identical
    spans. Ends may be infinite (half-spaces)."""
    n = rng.randint(0, 4)
    grid = sorted(rng.sample(range(25), 2 * n))
    ends = [g / 2 + rng.choice(NUDGES) for g in grid]
    if n and rng.randint(0, 5) == 0:
        ends[0] = -math.inf
    if n and rng.randint(0, 5) == 0:
        ends[-1] = math.inf
    spans = []
    for i in range(n):
        t0, t1 = ends[2 * i], ends[2 * i + 1]
        if t0 < t1 and (not spans or t0 > spans[-1][2]):
            c0 = -1 if math.isinf(t0) else code_base + 32 * i
            c1 = -1 if math.isinf(t1) else code_base + 32 * i + 2
            spans.append((t0, c0, t1, c1))
    return spans


def span_pair(rng: random.Random):
    op = rng.choice("+*-")
    a = span_list(rng, 16)
    how = rng.choice(["random", "identical", "nested", "shifted"])
    if how == "identical":
        b = [(t0, c0 + 16000, t1, c1 + 16000) for t0, c0, t1, c1 in a]
    elif how == "nested" and a and all(math.isfinite(s[0]) and math.isfinite(s[2]) for s in a):
        b = [
            (t0 + (t1 - t0) / 4, 4096 + 32 * i, t1 - (t1 - t0) / 4, 4098 + 32 * i) for i, (t0, _, t1, _) in enumerate(a)
        ]
    elif how == "shifted":
        d = rng.choice(NUDGES[1:] + [0.5, 1.0])
        b = [(t0 + d, c0 + 16000, t1 + d, c1 + 16000) for t0, c0, t1, c1 in a]
    else:
        b = span_list(rng, 32768)
    return op, a, b


def _unique_ends(a, b) -> set[float]:
    ends = [e for s in a + b for e in (s[0], s[2])]
    return {e for e in ends if ends.count(e) == 1}


def _regular(spans):
    """A list as the tracer holds one: regularised (table51.combine with the empty list)."""
    return table51.combine("+", spans, [], TOL)


def _check(pairs, precision, packet: bool = False):
    if packet:  # the packet tracer's lists are regular (combine_v relies on it)
        pairs = [(op, _regular(a), _regular(b)) for op, a, b in pairs]
    got = kernels.combine_lists(pairs, precision=precision, tol=TOL, packet=packet)
    for (op, a, b), result in zip(pairs, got):
        want = table51.combine(op, a, b, TOL)
        assert [(s[0], s[2]) for s in result] == [(s[0], s[2]) for s in want], (op, a, b)
        unique = _unique_ends(a, b)
        for r, w in zip(result, want):
            for t, cr, cw in ((r[0], r[1], w[1]), (r[2], r[3], w[3])):
                if t in unique:
                    assert cr == cw, (op, a, b, result, want)


@settings(max_examples=6, deadline=None)
@given(st.integers(0, 2**32 - 1))
def test_kernel_combine_matches_python_table_5_1_fp64(seed):
    rng = random.Random(seed)
    _check([span_pair(rng) for _ in range(1000)], "fp64")


@settings(max_examples=3, deadline=None)
@given(st.integers(0, 2**32 - 1))
def test_kernel_combine_matches_python_table_5_1_fp32(seed):
    rng = random.Random(seed)
    _check([span_pair(rng) for _ in range(1000)], "fp32")


@settings(max_examples=4, deadline=None)
@given(st.integers(0, 2**32 - 1))
def test_packet_combine_matches_python_table_5_1(seed):
    """packet_csg.cl's combine_v, lane by lane, on the same pairs (regularised): fp64 and fp32."""
    rng = random.Random(seed)
    pairs = [span_pair(rng) for _ in range(1000)]
    pairs += [(op, a, []) for op, a, _ in pairs[:40]] + [(op, [], b) for op, _, b in pairs[40:80]]
    _check(pairs, "fp64", packet=True)
    _check(pairs[:400], "fp32", packet=True)


def test_a_leaf_sliver_minus_nothing_vanishes_in_both_tracers(monkeypatch):
    """A sphere's chord no longer than the tolerance, minus a box no ray meets: the packet
    tracer takes its shortcut for an operand empty in every lane (packet_csg.cl:
    list_alone), the interpreter the full merge; both drop the sliver and keep a longer
    chord."""
    ball = Sphere((0.0, 0.0, 0.0), 50.0, "M", "S")
    away = Box((500.0, 500.0, 500.0), (10.0, 0.0, 0.0), (0.0, 10.0, 0.0), (0.0, 0.0, 10.0), "M", "B")
    scene = simple_scene([ball, away], csg=[CsgLine("S", "P", "B", "P", "-", "C")])
    chords = np.linspace(0.5, 8.0, 64)  # the tolerance is 1e-3 of the scene's size
    heights = np.sqrt(50.0**2 - (chords / 2) ** 2)
    origins = np.stack([-200.0 + 0 * heights, np.zeros_like(heights), heights], axis=1)
    dirs = np.tile([1.0, 0.0, 0.0], (len(chords), 1))
    tol = program.csg_tolerance(scene, "fp64", 1e-3)
    assert chords.min() < tol < chords.max()
    for limit in (64, 0):  # the packet tracer, then the interpreter
        monkeypatch.setattr(program, "GENERATED_MAX_INSTRUCTIONS", limit)
        lists = kernels.root_spans(scene, origins, dirs, "fp64", relative_tolerance=1e-3)
        assert [len(s) for s in lists] == [int(c > tol) for c in chords], limit


def test_difference_flips_codes_of_the_right_operand():
    (res,) = kernels.combine_lists([("-", [(0.0, 16, 10.0, 18)], [(4.0, 32, 6.0, 34)])], tol=TOL)
    assert res == [(0.0, 16, 4.0, 33), (6.0, 35, 10.0, 18)]


def test_zero_tolerance_keeps_seams_and_slivers():
    pairs = [
        ("+", [(0.0, 16, 1.0, 18)], [(1.0 + 2**-10, 32, 2.0, 34)]),
        ("-", [(0.0, 16, 1.0, 18)], [(2**-10, 32, 2.0, 34)]),
    ]
    union, diff = kernels.combine_lists(pairs, tol=0.0)
    assert len(union) == 2 and len(diff) == 1
    union, diff = kernels.combine_lists(pairs, tol=TOL)
    assert union == [(0.0, 16, 2.0, 34)] and diff == []


# ---------------------------------------------------------------- shared faces in scenes
def _tilted_boxes(angle_deg: float):
    """Box A (a 100-cube) and a box B sharing A's face a_2 = 0 (the front), both turned
    by ``angle_deg`` about z so that the shared face's t values differ by rounding."""
    c, s = math.cos(math.radians(angle_deg)), math.sin(math.radians(angle_deg))

    def rot(v):
        return (c * v[0] - s * v[1], s * v[0] + c * v[1], v[2])

    a = Box((0.0, 0.0, 0.0), rot((100.0, 0.0, 0.0)), rot((0.0, 100.0, 0.0)), (0.0, 0.0, 100.0), "M", "A")
    loc_b = rot((25.0, 0.0, 0.0))
    b = Box((loc_b[0], loc_b[1], 25.0), rot((50.0, 0.0, 0.0)), rot((0.0, 50.0, 0.0)), (0.0, 0.0, 50.0), "M", "B")
    return a, b


def _front_rays(a: Box, n: int = 4000, seed: int = 7):
    """Rays from in front of A through random points of the shared face region of B."""
    rng = np.random.default_rng(seed)
    u, w = rng.uniform(0.05, 0.95, n), rng.uniform(0.05, 0.95, n)
    v1, v3 = np.array(a.v1), np.array(a.v3)
    target = np.array(a.loc) + (0.25 + 0.5 * u)[:, None] * v1 + (0.25 + 0.5 * w)[:, None] * v3
    origin = np.array([50.0, -400.0, 50.0]) + rng.uniform(-30, 30, (n, 3))
    d = target - origin
    return origin, d / np.linalg.norm(d, axis=1)[:, None]


def test_box_minus_box_sharing_a_face_leaves_no_face():
    a, b = _tilted_boxes(17.0)
    scene = simple_scene([a, b], csg=[CsgLine("A", "P", "B", "P", "-", "C")])
    origins, dirs = _front_rays(a)
    for precision in ("fp64", "fp32"):
        lists = kernels.root_spans(scene, origins, dirs, precision)
        # every ray enters through the opening: the first span starts on B's back wall (flipped)
        first_codes = [spans[0][1] for spans in lists]
        assert all(c >> 4 == 1 and c & 1 for c in first_codes), precision
        assert all(len(spans) == 1 for spans in lists), precision


def test_box_minus_box_face_speckles_without_regularisation():
    """With the tolerance off, some rays see the shared face (or a sliver of it): the
    test above is not passing by accident."""
    a, b = _tilted_boxes(17.0)
    scene = simple_scene([a, b], csg=[CsgLine("A", "P", "B", "P", "-", "C")])
    origins, dirs = _front_rays(a)
    lists = kernels.root_spans(scene, origins, dirs, "fp32", relative_tolerance=0.0)
    on_a_face = sum(1 for spans in lists if spans and spans[0][1] >> 4 == 0)
    assert on_a_face > 0


def test_box_union_box_sharing_a_face_leaves_no_seam():
    a, _ = _tilted_boxes(23.0)
    # B is A moved by its own V2: they share A's back face a_2 = 1
    b = Box(tuple(a.loc[k] + a.v2[k] for k in range(3)), a.v1, a.v2, a.v3, "M", "B")
    # (A + B) * BIG: a root that is not itself a union, so the union is evaluated per ray
    big = Box((-1000.0, -1000.0, -1000.0), (3000.0, 0.0, 0.0), (0.0, 3000.0, 0.0), (0.0, 0.0, 3000.0), "M", "BIG")
    lines = [CsgLine("A", "P", "B", "P", "+", "C"), CsgLine("C", "C", "BIG", "P", "*", "D")]
    scene = simple_scene([a, b, big], csg=lines)
    rng = np.random.default_rng(11)
    n = 3000
    frac = rng.uniform(0.05, 0.95, (n, 2))
    start = np.array(a.loc) + frac[:, :1] * np.array(a.v1) + frac[:, 1:] * np.array(a.v3) - 50 * np.array(a.v2) / 100
    end = (
        np.array(b.loc)
        + frac[:, ::-1][:, :1] * np.array(a.v1)
        + frac[:, 1:] * np.array(a.v3)
        + 150 * np.array(a.v2) / 100
    )
    d = end - start
    d /= np.linalg.norm(d, axis=1)[:, None]
    for precision in ("fp64", "fp32"):
        lists = kernels.root_spans(scene, start, d, precision)
        assert all(len(spans) == 1 for spans in lists), precision
        # it enters A's front and leaves B's back: no surface at the shared face
        assert all(sp[0][1] >> 4 == 0 and sp[0][3] >> 4 == 1 for sp in lists), precision


def _same_spans(packet, interpreted, precision: str) -> None:
    """The two tracers' lists: the same surfaces, ends equal to rounding (the packet
    tracer's dot products and fused multiply-adds are its compiler's)."""
    ulps = 8 * float(np.finfo(np.float64 if precision == "fp64" else np.float32).eps)
    assert [[(c0, c1) for _, c0, _, c1 in s] for s in packet] == [[(c0, c1) for _, c0, _, c1 in s] for s in interpreted]
    for p, q in zip(packet, interpreted, strict=True):
        for (p0, _, p1, _), (q0, _, q1, _) in zip(p, q, strict=True):
            for x, y in ((p0, q0), (p1, q1)):
                assert x == y or abs(x - y) <= ulps * max(abs(x), abs(y)), (x, y)


def test_packet_and_interpreted_tracers_give_the_same_spans(monkeypatch):
    """The kernel tests run the render's own evaluator: the scene's generated packet code
    (``trace_packet``), or the interpreter for scenes too large to compile that way. Both
    are exercised here on trees of every operator and kind, along rays that hit, graze
    and miss, and must give the same span lists."""
    a, b = _tilted_boxes(17.0)
    c = Box((10.0, 10.0, 10.0), (30.0, 0.0, 0.0), (0.0, 30.0, 0.0), (0.0, 0.0, 30.0), "M", "C3")
    ball = Sphere((40.0, 20.0, 40.0), 30.0, "M", "S")
    post = Cylinder((30.0, 30.0, -20.0), (0.3, 0.1, 1.0), 18.0, 120.0, "M", "Y")
    spike = Cone((50.0, 40.0, 90.0), (0.0, 0.2, 1.0), 25.0, 80.0, "M", "K")
    floor = Plane((0.1, 0.2, 1.0, -15.0), "M", "H")
    lines = [
        CsgLine("A", "P", "B", "P", "-", "D"),
        CsgLine("D", "C", "C3", "P", "+", "E"),
        CsgLine("S", "P", "Y", "P", "+", "F"),
        CsgLine("F", "C", "K", "P", "-", "G"),
        CsgLine("G", "C", "H", "P", "*", "I"),
        CsgLine("E", "C", "I", "C", "+", "J"),
        CsgLine("J", "C", "BIG", "P", "*", "L"),  # not a union: one top-level solid
    ]
    big = Box((-500.0, -500.0, -500.0), (1000.0, 0.0, 0.0), (0.0, 1000.0, 0.0), (0.0, 0.0, 1000.0), "M", "BIG")
    scene = simple_scene([a, b, c, ball, post, spike, floor, big], csg=lines)
    origins, dirs = _front_rays(a, n=500)
    rng = np.random.default_rng(5)
    wide = rng.normal(size=(700, 3)) * [0.4, 1.0, 0.4] + [0.0, 1.0, 0.0]
    origins = np.concatenate([origins, np.tile([40.0, -300.0, 40.0], (700, 1))])
    dirs = np.concatenate([dirs, wide / np.linalg.norm(wide, axis=1)[:, None]])
    for precision in ("fp64", "fp32"):
        monkeypatch.setattr(program, "GENERATED_MAX_INSTRUCTIONS", 64)
        assert "PACKET" in program.pack(scene, RenderRequest(precision=precision)).defines
        packet = kernels.root_spans(scene, origins, dirs, precision)
        monkeypatch.setattr(program, "GENERATED_MAX_INSTRUCTIONS", 0)
        assert "GENERIC_TRACE" in program.pack(scene, RenderRequest(precision=precision)).defines
        interpreted = kernels.root_spans(scene, origins, dirs, precision)
        _same_spans(packet, interpreted, precision)
        assert sum(1 for s in packet if s) >= 500  # the first 500 rays meet the solid
        assert sum(1 for s in packet if not s) >= 50  # and some miss it
        assert sum(1 for s in packet if len(s) >= 2) >= 20  # some cross it more than once


def test_a_shared_face_bounds_the_solid_only_where_the_csg_keeps_it():
    """``(S * small) + big`` with the small box inside the big one, sharing its top face: on
    that face inside the sphere both boxes' faces bound the solid (either name is right);
    outside the sphere the small box's face is cut away, and only the big box's bounds it
    (csgcheck.scenes.inside.bounds_at; the judge's tie of coincident names rests on it)."""
    from csgcheck.scenes.inside import bounds_at

    big = Box((0.0, 0.0, 0.0), (10.0, 0.0, 0.0), (0.0, 10.0, 0.0), (0.0, 0.0, 10.0), "M", "BIG")
    small = Box((0.0, 0.0, 5.0), (10.0, 0.0, 0.0), (0.0, 10.0, 0.0), (0.0, 0.0, 5.0), "M", "SMALL")
    ball = Sphere((2.0, 2.0, 10.0), 3.0, "M", "S")
    scene = simple_scene(
        [ball, small, big],
        csg=[CsgLine("S", "P", "SMALL", "P", "*", "C1"), CsgLine("C1", "C", "BIG", "P", "+", "C2")],
    )
    top = np.array([[2.0, 2.0, 10.0], [1.0, 3.0, 10.0], [8.0, 8.0, 10.0], [6.0, 2.0, 10.0]])
    assert bounds_at(scene, (1,), top, 1e-6).tolist() == [True, True, False, False]
    assert bounds_at(scene, (2,), top, 1e-6).tolist() == [True] * 4
    assert bounds_at(scene, (1, 2), top, 1e-6).tolist() == [True, True, False, False]  # both must bound
    # the sphere's own surface above the top face is outside the small box: it bounds nothing
    assert bounds_at(scene, (0,), np.array([[2.0, 2.0, 13.0]]), 1e-6).tolist() == [False]
    # subtracted, the small box's bottom face inside the big one bounds the hole; its top
    # face, shared with the big box, is ambiguous there and bounds it too (either way round)
    cut = simple_scene([big, small], csg=[CsgLine("BIG", "P", "SMALL", "P", "-", "C")])
    assert bounds_at(cut, (1,), np.array([[5.0, 5.0, 5.0], [5.0, 5.0, 10.0]]), 1e-6).tolist() == [True, True]
    # and a face of it outside the big box bounds nothing
    wide = Box((0.0, 0.0, 5.0), (20.0, 0.0, 0.0), (0.0, 10.0, 0.0), (0.0, 0.0, 5.0), "M", "WIDE")
    cut = simple_scene([big, wide], csg=[CsgLine("BIG", "P", "WIDE", "P", "-", "C")])
    assert bounds_at(cut, (1,), np.array([[15.0, 5.0, 5.0]]), 1e-6).tolist() == [False]
