"""Trees and forests far larger than the bundled scenes (issue 9): a 1024-leaf difference
chain and a union of 5000 spheres render without a crash, at sizes whose work groups
PoCL splits differently (160 and 161 wide), in fp32 and fp64, and agree with POV-Ray
outside the one-pixel edge band. The chain needs more span storage and more code than the
bundled scenes: its span stack moves to global scratch and it runs the interpreted tracer;
the union's one-leaf solids are tables of the packet tracer (issue 25), its code no longer
than a scene of ten."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from csgcheck import scenes
from csgcheck.harness.judge.regions import edge_band
from csgcheck.harness.renderers import PovRay
from csgcheck.reference_renderer import program, render
from csgcheck.scenes.model import Box, CsgLine, Material, Observer, Sphere
from csgcheck.scenes.request import RenderRequest

SIZES = ((160, 100), (161, 100))


def _base(prims, lines=()) -> scenes.Scene:
    base = scenes.load("goruntu2")
    mat = Material("M", "DUZ", (0.2, 0.2, 0.2), (0.6, 0.5, 0.4), (0.2, 0.2, 0.2), 10.0)
    eye = Observer(3.5, (0.0, -900.0, 700.0), 0.0, 36.0)
    return dataclasses.replace(base, materials=(mat,), observer=eye, primitives=tuple(prims), csg=tuple(lines))


def chain_scene(leaves: int) -> scenes.Scene:
    """A slab minus a chain of ``leaves - 1`` spheres on a grid, each biting a dimple."""
    k = int(np.ceil(np.sqrt(leaves - 1)))
    prims = [Box((-300.0, -300.0, 0.0), (600.0, 0.0, 0.0), (0.0, 600.0, 0.0), (0.0, 0.0, 60.0), "M", "SLAB")]
    lines, prev, klass = [], "SLAB", "P"
    for i in range(leaves - 1):
        x, y = -280 + 560 * (i % k) / (k - 1), -280 + 560 * (i // k) / (k - 1)
        prims.append(Sphere((x, y, 60.0), 0.4 * 560 / (k - 1), "M", f"S{i}"))
        lines.append(CsgLine(prev, klass, f"S{i}", "P", "-", f"C{i}"))
        prev, klass = f"C{i}", "C"
    return _base(prims, lines)


def union_scene(count: int) -> scenes.Scene:
    """``count`` standalone spheres on a grid (the scene is their union)."""
    k = int(np.ceil(np.sqrt(count)))
    step = 600 / (k - 1)
    prims = [
        Sphere((-300 + step * (i % k), -300 + step * (i // k), 20.0), 0.45 * step, "M", f"S{i}") for i in range(count)
    ]
    return _base(prims)


@pytest.fixture(scope="module", params=["chain1024", "union5000"])
def big(request):
    scene = chain_scene(1024) if request.param == "chain1024" else union_scene(5000)
    povs = {size: PovRay().render(scene, RenderRequest(size=size, shaded=False)) for size in SIZES}
    return scene, povs, "GENERIC_TRACE" if request.param == "chain1024" else "PACKET"


@pytest.mark.parametrize("precision", ["fp32", "fp64"])
@pytest.mark.parametrize("size", SIZES)
def test_large_tree_renders_and_agrees_with_povray(big, size, precision):
    scene, povs, tracer = big
    r = render(scene, RenderRequest(size=size, precision=precision))
    assert tracer in r.defines
    assert np.isfinite(r.colour).all()
    pov = povs[size]
    assert pov.ok, pov.failure
    differ = r.ids != pov.ids
    off_band = differ & ~edge_band(r.ids) & ~edge_band(pov.ids)
    assert off_band.sum() == 0, f"{off_band.sum()} pixels differ from POV-Ray away from the edges"
    assert (r.ids >= 0).mean() > 0.15, "the scene should fill a good part of the picture"
    assert len(np.unique(r.ids)) > 100, "many distinct primitives should be visible"


def test_chain_spans_live_in_global_scratch():
    packed = program.pack(chain_scene(1024), RenderRequest(precision="fp64"))
    assert "SPANS_GLOBAL" in packed.defines
    assert packed.scratch_bytes > program.PRIVATE_SPAN_BYTES


@pytest.mark.parametrize("size", ["160x100", "161x100"])
def test_cli_renders_and_compares_a_deep_chain(tmp_path, size):
    """Issue 9 case 1 as a user meets it: `csgcheck render` and `compare` on a 256-leaf
    difference chain (it used to end with a segmentation fault at 160x100). At this size the
    chain's 256 dimples are mostly edges: POV-Ray's pixels compared one by one are under the
    coverage floor, so the compare says "not checked" (exit 4), not "agree" (issue 39)."""
    import subprocess
    import sys

    path = tmp_path / "chain256.rt"
    scenes.write(chain_scene(256), path)
    for args in (
        ["render", str(path), "--size", size, "-o", str(tmp_path / "c.png")],
        ["compare", str(path), "--size", size, "--renderers", "ref,pov"],
    ):
        proc = subprocess.run([sys.executable, "-m", "csgcheck", *args], capture_output=True, text=True, timeout=600)
        expected = 4 if args[0] == "compare" else 0
        assert proc.returncode == expected, (args[0], proc.returncode, proc.stderr[-2000:])
        assert "Traceback" not in proc.stderr
    assert "POV-Ray 3.7.0.10 not checked: compared classification" in proc.stdout or "not checked" in proc.stdout
    assert (tmp_path / "c.png").stat().st_size > 0


def subtracted_union_scene(leaves: int) -> scenes.Scene:
    """A slab minus one union of ``leaves - 1`` spheres (the chain's dimples, built as
    ``SLAB - (S0 + S1 + ...)``), and a sphere intersected with the slab's copy."""
    chain = chain_scene(leaves)
    spheres = chain.primitives[1:]
    lines, prev, klass = [], spheres[0].name, "P"
    for i, s in enumerate(spheres[1:]):
        lines.append(CsgLine(prev, klass, s.name, "P", "+", f"U{i}"))
        prev, klass = f"U{i}", "C"
    lines.append(CsgLine("SLAB", "P", prev, "C", "-", "ROOT"))
    return dataclasses.replace(chain, csg=tuple(lines))


def intersected_union_scene(leaves: int) -> scenes.Scene:
    """The slab intersected with one union of spheres and a tilted PLANE (an unbounded
    member of the set, whose box has no centre)."""
    from csgcheck.scenes.model import Plane

    chain = chain_scene(leaves - 1)
    prims = [*chain.primitives, Plane((0.3, 0.2, 1.0, -40.0), "M", "PL")]
    names = [p.name for p in prims[1:]]
    lines, prev, klass = [], names[0], "P"
    for i, n in enumerate(names[1:]):
        lines.append(CsgLine(prev, klass, n, "P", "+", f"U{i}"))
        prev, klass = f"U{i}", "C"
    lines.append(CsgLine("SLAB", "P", prev, "C", "*", "ROOT"))
    return dataclasses.replace(chain, primitives=tuple(prims), csg=tuple(lines))


@pytest.mark.parametrize("precision", ["fp32", "fp64"])
@pytest.mark.parametrize("make", [chain_scene, subtracted_union_scene, intersected_union_scene])
def test_operand_sets_draw_what_the_interpreter_draws_without_them(monkeypatch, make, precision):
    """Issue 13: a long union, or the subtrahends of a difference chain, traced as one
    operand set through a BVH (OP_SET) draws the same picture as the guard-per-operand
    program: the same IDs, colour within 1e-4 in fp64 (1e-3 in fp32)."""
    scene = make(200)
    request = RenderRequest(size=(160, 100), precision=precision)
    assert any(ins[0] == program.OP_SET for ins in program.pack(scene, request).program.tolist())
    with_sets = render(scene, request)
    monkeypatch.setattr(program, "SET_MIN", 10**9)
    without = render(scene, request)
    assert "GENERIC_TRACE" in with_sets.defines and len(np.unique(with_sets.ids)) > 50
    assert np.array_equal(with_sets.ids, without.ids)
    assert np.abs(with_sets.colour - without.colour).max() < (1e-4 if precision == "fp64" else 1e-3)


def test_a_difference_chain_is_one_operand_set():
    """A 1024-leaf chain compiles to a guard, one SET over 1023 members (each a block of
    its own) and one DIFF: the top-level solid's code no longer grows with the chain."""
    packed = program.pack(chain_scene(1024), RenderRequest(precision="fp64"))
    prog = packed.program.tolist()
    sets = [ins for ins in prog if ins[0] == program.OP_SET]
    assert len(sets) == 1
    main = prog[: next(k for k, ins in enumerate(prog) if ins[0] == program.OP_ROOT) + 1]
    assert len(main) < 10 and [ins[0] for ins in main].count(program.OP_DIFF) == 1
    top = packed.top
    record = top[top[program.TOP_OFFSETS["SETS_BASE"]]]
    n_nodes = top[record]
    members = top[record + 2 + 2 * n_nodes :].reshape(-1, 2)
    assert len(members) == 1023 and (members[:, 1] > members[:, 0]).all()
