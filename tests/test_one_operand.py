"""Coincident faces moved one operand at a time (issue 39, 6). A slab with a lattice of grooves,
bars along x and along y subtracted as deep as each other: at each crossing two subtrahends'
floors coincide, and POV-Ray draws a hole there (each floor is inside the other bar). The
nudge grows every subtracted operand alike, so the floors still coincide and it "resolves
only 15 %": 9 unexplained flags before. Nudging one bar alone decides which floor shows, and
POV-Ray and the reference then agree: explained, with that move as the evidence; a planted
fault stays caught on the same scene."""

from __future__ import annotations

import dataclasses
import re

import numpy as np

from csgcheck.harness.judge.compare import compare
from csgcheck.harness.judge.flags import Category, Diagnosis
from csgcheck.scenes import transform
from csgcheck.scenes.model import Box, CsgLine, Ground
from csgcheck.scenes.request import RenderRequest
from tests.test_tangent_surfaces import _scene


def grooves(depths=(30.0, 30.0)):
    """The slab and its lattice: bars along x at ``depths[0]``, along y at ``depths[1]``."""
    prims = [Ground("M", "G"), Box((-150.0, -150.0, 0.0), (300.0, 0, 0), (0, 300.0, 0), (0, 0, 60.0), "T", "SLAB")]
    names = []
    for k, c in enumerate((-75.0, 0.0, 75.0)):
        prims.append(Box((-170.0, c - 15.0, depths[0]), (340.0, 0, 0), (0, 30.0, 0), (0, 0, 40.0), "R", f"X{k}"))
        prims.append(Box((c - 15.0, -170.0, depths[1]), (30.0, 0, 0), (0, 340.0, 0), (0, 0, 40.0), "R", f"Y{k}"))
        names += [f"X{k}", f"Y{k}"]
    lines = [CsgLine(names[0], "P", names[1], "P", "+", "U1")]
    lines += [CsgLine(f"U{i}", "C", nm, "P", "+", f"U{i + 1}") for i, nm in enumerate(names[2:], 1)]
    lines.append(CsgLine("SLAB", "P", f"U{len(names) - 1}", "C", "-", "LAT"))
    return _scene(prims, lines, eye=(250.0, -420.0, 520.0), tilt=45.0)


def test_a_lattice_s_coincident_floors_are_decided_one_bar_at_a_time():
    s = grooves()
    cmp = compare(s, RenderRequest(), ["ref", "pov"])
    assert not cmp.unexplained, [f.detail for f in cmp.unexplained]
    one = [f for f in cmp.flags if f.diagnosis is Diagnosis.COINCIDENT_ONE_OPERAND]
    assert len(one) >= 5 and all(f.renderer == "pov" and f.explained for f in one)
    index = {p.name: i for i, p in enumerate(s.primitives)}
    for f in one:  # the evidence recomputed: the named bar alone moved, both renderers agree there
        name, how, step = re.search(r"with (\S+) alone (grown|shrunk) by ([0-9.e+-]+),", f.detail).groups()
        step = float(step)
        prims = list(s.primitives)
        prims[index[name]] = transform.grow(prims[index[name]], step if how == "grown" else -step)
        moved = dataclasses.replace(s, primitives=tuple(prims))
        theirs, ours = cmp.render("pov", scene=moved, shaded=False).ids, cmp.reference(scene=moved).ids
        assert (theirs[f.mask] == ours[f.mask]).mean() >= 0.9
        assert (cmp.outputs["pov"].ids[f.mask] != cmp.ref.ids[f.mask]).mean() > 0.5  # unmoved, they differ


def test_the_same_lattice_at_another_scale_and_offset_and_without_the_tie():
    """At 0.01 of the size, moved: explained the same way. Grooves of two depths (no floor
    shared): nothing to explain, no such flag."""
    small = transform.similarity(grooves(), 0.01, (40.0, -25.0, 0.0))
    cmp = compare(small, RenderRequest(size=(160, 100)), ["ref", "pov"])
    assert not cmp.unexplained and any(f.diagnosis is Diagnosis.COINCIDENT_ONE_OPERAND for f in cmp.flags)
    apart = compare(grooves((30.0, 25.0)), RenderRequest(size=(160, 100)), ["ref", "pov"])
    assert not apart.unexplained and not [f for f in apart.flags if f.diagnosis is Diagnosis.COINCIDENT_ONE_OPERAND]


def test_a_planted_fault_stays_caught_where_one_operand_is_nudged():
    """swap-union-intersection on the lattice: the bars' union read as an intersection is an
    unexplained classification flag, the one-operand nudge notwithstanding."""
    faulty = compare(grooves(), RenderRequest(size=(160, 100), faults={"swap-union-intersection"}), ["ref", "pov"])
    assert any(f.category is Category.CLASSIFICATION for f in faulty.unexplained)
    assert np.any(faulty.ref.ids != compare(grooves(), RenderRequest(size=(160, 100)), ["ref"]).ref.ids)
