"""``csgcheck convert --to step`` (issue 42, item 4): the scene's exact B-rep written as STEP,
read back with OpenCASCADE and compared with the scene itself (``scenes.inside``), never with
the builder's output: the volume (exact or Monte Carlo with a stated bound) and a point sample
(none may disagree beyond the file's tolerance of a surface). A builder made wrong on purpose
(spheres 1 % larger) must fail the check; the CLI's failures are one line, exit 2, nothing
written."""

from __future__ import annotations

import dataclasses
import math
import re
import sys

import pytest

from csgcheck import scenes
from csgcheck.harness import cli
from csgcheck.scenes import transform
from csgcheck.scenes.model import Box, Cone, CsgLine, Cylinder, Ground, Plane, Polygon, Sphere
from csgcheck.translators import brep, step, step_check
from tests.strategies import simple_scene


def _round_trip(scene, build=brep.build):
    built = build(scene)
    data = step.to_bytes(built, scene.name)
    assert data.startswith(b"ISO-10303-21;")
    return step_check.check(scene, step.read_bytes(data), built.bounds)


def _assert_ok(result: step_check.RoundTrip) -> None:
    assert result.ok, result.problems()
    assert result.sampled >= 1000
    assert result.volumes and all(v.step > 0 for v in result.volumes)


# --- every bundled scene ------------------------------------------------------------------------


def test_bundled_scene_round_trips(bundled_scene):
    result = _round_trip(bundled_scene)
    _assert_ok(result)
    # each bundled scene stands on the ground: the volume about its objects is checked on its
    # own (the ground slab is a billion times theirs) and within 2 % (Monte Carlo, z = 5)
    near = result.volumes[1]
    assert "about the finite primitives" in near.region
    assert near.bound < 0.02 * near.scene


# --- scenes of our own: every kind on either side of + * - -------------------------------------

PARTNER = Sphere((0.45, 0.3, 0.25), 0.6, "M", "S")


def _kind(kind: str, name: str, at: tuple[float, float, float]):
    x, y, z = at
    if kind == "SPHERE":
        return Sphere((x, y, z), 0.7, "M", name)
    if kind == "BOX":  # sheared: the parallelepiped's edges not orthogonal
        return Box((x - 0.5, y - 0.5, z - 0.5), (1.0, 0.0, 0.0), (0.35, 1.0, 0.0), (0.0, -0.25, 0.9), "M", name)
    if kind == "CONE":
        return Cone((x, y, z + 0.6), (0.2, 0.1, 1.0), 0.6, 1.3, "M", name)
    if kind == "CYLINDER":
        return Cylinder((x, y, z - 0.6), (0.3, -0.2, 1.0), 0.5, 1.2, "M", name)
    if kind == "GROUND":
        return Ground("M", name)
    return Plane((0.2, -0.3, 1.0, -0.1), "M", name)


def _pair_scene(kinds: tuple[str, ...], op: str):
    """One solid per kind on each side of ``op`` with a sphere (``K op S`` and ``S op K``),
    the pairs 4 units apart so that they do not touch."""
    prims, lines = [], []
    for i, kind in enumerate(kinds):
        for side in (0, 1):
            at = (4.0 * (2 * i + side), 0.0, 1.5)
            k = _kind(kind, f"K{i}{side}", at)
            s = dataclasses.replace(PARTNER, loc=tuple(a + b for a, b in zip(PARTNER.loc, at)), name=f"S{i}{side}")
            left, right = (k, s) if side == 0 else (s, k)
            prims += [k, s]
            lines.append(CsgLine(left.name, "P", right.name, "P", op, f"C{i}{side}"))
    return dataclasses.replace(simple_scene(prims, csg=lines), name=f"pairs{op}")


def _half_space_scene(kind: str, op: str, side: int):
    """``H op sphere`` (side 0) or ``box op H`` (side 1) for a half-space ``H`` and a solid
    crossing its plane, beside a lone sphere above it."""
    h = _kind(kind, "H", (0.0, 0.0, 0.0))
    other = Sphere((0.0, 0.0, 0.2), 0.7, "M", "S") if side == 0 else _kind("BOX", "S", (0.0, 0.0, 0.1))
    lone = Sphere((3.0, 0.0, 2.0), 0.5, "M", "L")
    left, right = ("H", "S") if side == 0 else ("S", "H")
    lines = [CsgLine(left, "P", right, "P", op, "C")]
    return dataclasses.replace(simple_scene([h, other, lone], csg=lines), name=f"{kind.lower()}{op}{side}")


@pytest.mark.parametrize("op", ["+", "*", "-"])
def test_every_bounded_kind_either_side_of_op_round_trips(op):
    _assert_ok(_round_trip(_pair_scene(("SPHERE", "BOX", "CONE", "CYLINDER"), op)))


@pytest.mark.parametrize("side", [0, 1])
@pytest.mark.parametrize("kind", ["GROUND", "PLANE"])
@pytest.mark.parametrize("op", ["+", "*", "-"])
def test_every_half_space_either_side_of_op_round_trips(kind, op, side):
    _assert_ok(_round_trip(_half_space_scene(kind, op, side)))


def test_sheared_box_and_cone_volumes_are_exact():
    box = _kind("BOX", "B", (0.0, 0.0, 0.0))
    cone = _kind("CONE", "N", (5.0, 0.0, 0.0))
    result = _round_trip(simple_scene([box, cone]))
    _assert_ok(result)
    (whole,) = result.volumes
    assert whole.method == "exact"
    # |det V| + pi r^2 h / 3, to the shell the file's tolerance allows (BRepGProp integrates exactly)
    assert whole.scene == pytest.approx(0.9 + math.pi * 0.6**2 * 1.3 / 3, rel=1e-12)
    assert abs(whole.step - whole.scene) <= whole.bound


def test_scene_a_thousand_times_larger_round_trips():
    _assert_ok(_round_trip(transform.similarity(_half_space_scene("GROUND", "-", 0), 1e3)))
    _assert_ok(_round_trip(transform.similarity(_pair_scene(("BOX", "CONE", "CYLINDER"), "-"), 1e3)))


def test_scene_a_thousand_times_smaller_round_trips():
    """At 1e-3 the STEP reader's edges come back with tolerances up to 1e-5 (its healing,
    ``BRepLib::SameParameter``'s default), 0.5 % of a primitive here, within the check's 1 %.
    (At 1e-5 that is half a primitive: the check refuses it, as the next test shows.)"""
    _assert_ok(_round_trip(transform.similarity(_half_space_scene("GROUND", "-", 0), 1e-3)))
    _assert_ok(_round_trip(transform.similarity(_pair_scene(("SPHERE", "BOX", "CONE", "CYLINDER"), "-"), 1e-3)))


def test_a_tolerance_coarse_for_the_smallest_primitive_fails_the_check():
    from OCP.ShapeFix import ShapeFix_ShapeTolerance

    scene = transform.similarity(_pair_scene(("SPHERE",), "-"), 1e-3)
    shape = step.read_bytes(step.to_bytes(brep.build(scene), scene.name))
    assert step_check.check(scene, shape, None).ok
    # every vertex, edge and face given a tolerance of 5e-5, 2.5 % of a sphere 2e-3 across:
    # the shape would excuse what lies that near its surfaces, more than the check allows
    ShapeFix_ShapeTolerance().SetTolerance(shape, 5e-5)
    result = step_check.check(scene, shape, None)
    assert not result.ok and not result.resolved
    assert "coarser than the 0.01 the check resolves" in result.problems()[0]


# --- the check catches a wrong builder ----------------------------------------------------------


def _spheres_larger(scene):
    """The real builder with every sphere 1 % larger (``brep.build``'s ``grow``)."""
    grow = {i: 1.01 for i, p in enumerate(scene.primitives) if isinstance(p, Sphere)}
    return _REAL_BUILD(scene, grow=grow)


_REAL_BUILD = brep.build


def test_planted_fault_spheres_one_percent_larger_is_caught(monkeypatch):
    monkeypatch.setattr(brep, "build", _spheres_larger)
    # a lone sphere: its volume is exact, 3 % over; and the point sample sees the shell
    lone = simple_scene([Sphere((0.0, 0.0, 0.0), 1.0, "M", "S")])
    result = _round_trip(lone, brep.build)
    assert not result.ok
    assert not result.volumes[0].ok and result.volumes[0].method == "exact"
    assert result.disagreements > 0
    # a bundled scene: the spheres are small against it, the point sample still sees them
    result = _round_trip(scenes.load("goruntu2"), brep.build)
    assert result.disagreements > 0
    assert any("sampled points classified otherwise" in p for p in result.problems())


def test_planted_fault_fails_convert_check_and_writes_nothing(monkeypatch, tmp_path, capsys):
    monkeypatch.setattr(brep, "build", _spheres_larger)
    out = tmp_path / "g2.step"
    assert cli.main(["convert", "goruntu2", "--to", "step", "-o", str(out), "--check"]) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert err[-1].startswith("csgcheck: error: --check: the STEP read back is not the scene:")
    assert err[-1].endswith("nothing written")
    assert not out.exists()


# --- the file -----------------------------------------------------------------------------------


def test_header_names_the_scene_csgcheck_and_opencascade_and_the_unit():
    scene = dataclasses.replace(simple_scene([Sphere((0.0, 0.0, 0.0), 1.0, "M", "S")]), name="été's")
    data = step.to_bytes(brep.build(scene), scene.name, ["a note"])
    fields = step.header_fields(data)
    assert fields["name"] == "\\xe9t\\xe9's"  # printable ASCII only (ISO 10303-21 §7.3.3)
    assert fields["preprocessor"] == brep.version() and fields["preprocessor"].startswith("OpenCASCADE 8.")
    assert fields["originating_system"].startswith("csgcheck")
    assert "unit: millimetre" in fields["description"] and "a note" in fields["description"]
    assert data.isascii()
    assert re.search(rb"LENGTH_UNIT\(\) NAMED_UNIT\(\*\) SI_UNIT\(\.MILLI\.,\.METRE\.\)", data)
    # a sphere of radius 1 scene unit is 1 mm: its points are written unscaled
    assert step_check.shape_volume(step.read_bytes(data))[0] == pytest.approx(4 / 3 * math.pi, rel=1e-9)


def test_write_then_read_a_file_and_a_damaged_file_is_one_quiet_error(tmp_path, capfd):
    scene = simple_scene([Sphere((0.0, 0.0, 0.0), 2.0, "M", "S")])
    path = tmp_path / "s.step"
    step.write(brep.build(scene), path, "s")
    assert step_check.shape_volume(step.read(path))[0] == pytest.approx(4 / 3 * math.pi * 8, rel=1e-9)
    path.write_bytes(path.read_bytes()[:400])  # cut short in the DATA section
    with pytest.raises(step.StepError, match=r"s\.step: OpenCASCADE's STEP reader refused the file"):
        step.read(path)
    assert capfd.readouterr().out == ""


def test_time_stamp_follows_source_date_epoch(monkeypatch):
    monkeypatch.setenv("SOURCE_DATE_EPOCH", "86400")
    assert step.time_stamp() == "1970-01-02T00:00:00"


# --- the command line ---------------------------------------------------------------------------


def test_convert_to_step_stdout_holds_only_csgcheck_lines(tmp_path, capfd):
    """Captured at the file descriptors: OpenCASCADE's STEP writer and reader print their
    statistics through C++ ``std::cout``, which only fd 1 would show."""
    scene = _half_space_scene("GROUND", "-", 0)
    src = tmp_path / "cut.rt"
    scenes.write(scene, src)
    out = tmp_path / "cut.step"
    assert cli.main(["convert", str(src), "--to", "step", "-o", str(out), "--check"]) == 0
    captured = capfd.readouterr()
    lines = captured.out.splitlines()
    assert lines[0] == f"{out}: cut as step, 1 deviation(s)"
    assert len(lines) == 2 and lines[1].startswith("  check: whole solid: volume ")
    assert " 0 disagree" in lines[1]
    # one warning: the ground clipped to the builder's box, the box given
    (warning,) = captured.err.splitlines()
    assert re.fullmatch(
        r"csgcheck: warning: GROUND 'H' written clipped to the box \(\S+, \S+, \S+\) to \(\S+, \S+, \S+\) "
        r"\(STEP holds finite solids\)",
        warning,
    )
    assert out.read_bytes().startswith(b"ISO-10303-21;")


def test_strict_refuses_the_clipped_ground(tmp_path, capsys):
    out = tmp_path / "g2.step"
    assert cli.main(["convert", "goruntu2", "--to", "step", "-o", str(out), "--strict"]) == 2
    (line,) = capsys.readouterr().err.strip().splitlines()
    assert "--strict" in line and "clipped" in line
    assert not out.exists()


def test_builder_failure_is_one_line_exit_2_nothing_written(tmp_path, capsys):
    """The builder's BrepError (a failed Boolean names its CSG line and OpenCASCADE's alerts;
    here, really raised, a POLYGON whose outline crosses itself, which no B-rep face holds)."""
    bow = Polygon(((0.0, 0.0, 2.0), (3.0, 2.0, 2.0), (3.0, 0.0, 2.0), (0.0, 1.0, 2.0)), "M", "BOW")
    src = tmp_path / "bow.rt"
    scenes.write(simple_scene([Sphere((0.0, 0.0, 0.0), 1.0, "M", "S"), bow]), src)
    out = tmp_path / "bow.step"
    out.write_bytes(b"before")
    assert cli.main(["convert", str(src), "--to", "step", "-o", str(out)]) == 2
    captured = capsys.readouterr()
    assert captured.out == ""
    (line,) = captured.err.splitlines()
    assert line.startswith("csgcheck: error: bow: POLYGON BOW: its outline crosses itself")
    assert line.endswith("; nothing written")
    assert out.read_bytes() == b"before"


def test_opencascade_missing_is_one_line_naming_the_extra(tmp_path, monkeypatch, capsys):
    monkeypatch.setitem(sys.modules, "OCP", None)  # ``import OCP`` raises ImportError
    out = tmp_path / "g2.step"
    assert cli.main(["convert", "goruntu2", "--to", "step", "-o", str(out)]) == 2
    captured = capsys.readouterr()
    assert captured.out == ""
    assert captured.err == "csgcheck: error: --to step needs OpenCASCADE (pip install 'csgcheck[occt]')\n"
    assert not out.exists()


@pytest.mark.parametrize(
    "args, expected",
    [
        (["--to", "pov", "--check"], "--check reads a STEP file back"),
        (["--to", "step", "--render"], "--render: no renderer draws a STEP file"),
    ],
)
def test_options_step_does_not_take_are_one_line(args, expected, tmp_path, capsys):
    out = tmp_path / "x"
    assert cli.main(["convert", "goruntu2", *args, "-o", str(out)]) == 2
    (line,) = capsys.readouterr().err.strip().splitlines()
    assert expected in line
    assert not out.exists()


def test_help_names_step(capsys):
    assert cli.main(["convert", "--help"]) == 0
    text = capsys.readouterr().out
    assert "step" in text and "--check" in text and "csgcheck[occt]" in text and "1 mm" in text
