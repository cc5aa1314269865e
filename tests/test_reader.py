"""The bundled thesis scenes read as the thesis (with the repairs of thesis.md §6) says."""

from __future__ import annotations

import pytest

import scenes
from harness.cli import main
from scenes import csg
from scenes.model import Box, Cone, Ground, Sphere


def test_bundled_scenes_include_the_three_thesis_scenes():
    assert {"goruntu1", "goruntu2", "goruntu3", "features"} <= set(scenes.bundled())


def test_scene1_tree_and_standalone_primitives():
    s = scenes.load("goruntu1")
    trees = csg.forest(s)
    root = trees[0]
    assert isinstance(root, csg.Node) and root.name == "C10" and root.op == "+"
    assert [leaf.name for leaf in csg.leaves(root)] == ["P9", "P6", "P8", "P5", "P10"]
    assert csg.depth(root) == 4
    assert [t.name for t in trees[1:]] == ["P1", "P3", "P4", "P7"]
    assert all(isinstance(t, csg.Leaf) for t in trees[1:])


def test_scene1_values_from_the_ocr_repairs():
    s = scenes.load("goruntu1")
    p6 = s.primitives[s.primitive_index("P6")]
    assert isinstance(p6, Box) and p6.loc == (-50.0, -70.0, 60.0) and p6.v1 == (150.0, 0.0, 0.0)
    p3 = s.primitives[s.primitive_index("P3")]
    assert isinstance(p3, Sphere) and p3.id is None  # the OCR has no ID line for P3
    assert s.material("A3").difrfl == (0.2, 0.2, 0.5)
    assert s.material("A1").check is not None and s.material("A1").check.tile == 0.007
    assert isinstance(s.primitives[0], Ground) and s.primitives[0].name == "P10"


def test_scene2_repairs():
    s = scenes.load("goruntu2")
    p4 = s.primitives[s.primitive_index("P4")]
    p5 = s.primitives[s.primitive_index("P5")]
    p7 = s.primitives[s.primitive_index("P7")]
    assert p4.loc == (95.0, -60.0, 90.0)
    assert p5.id == 5
    assert isinstance(p7, Cone) and p7.height == 90.0
    assert p7.base_centre == (80.0, 40.0, 160.0)  # sunk into the head, whose top is at z = 180
    assert s.material("A1").check.tile2 == (0.5, 0.8, 0.8)
    assert [ln.op for ln in s.csg] == ["+", "-", "*", "+", "-", "+", "+"]


def test_scene3_shares_faces_at_y_minus_70():
    s = scenes.load("goruntu3")
    boxes = [p for p in s.primitives if isinstance(p, Box)]
    assert all(b.loc[1] == -70.0 for b in boxes)
    assert s.primitives[s.primitive_index("P4")].matl == "A3"  # OCR: AS3


def test_bundled_scene_round_trips(bundled_scene):
    text = scenes.write_text(bundled_scene)
    assert scenes.read_text(text) == bundled_scene
    assert scenes.write_text(scenes.read_text(text)) == text


def test_load_unknown_name_is_a_scene_error():
    with pytest.raises(scenes.SceneError, match="no bundled scene 'nope'"):
        scenes.load("nope")


def test_comments_and_free_spacing_are_accepted():
    text = scenes.write_text(scenes.load("goruntu1")).replace("FLENGTH = 3.5", "FLENGTH=3.5   # focal")
    assert scenes.read_text("# a comment\n\n" + text) == scenes.load("goruntu1")


def test_validate_summaries(capsys):
    paths = [str(scenes.LIBRARY / f"{n}.rt") for n in ("goruntu1", "goruntu2", "goruntu3")]
    assert main(["validate", *paths]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert len(lines) == 3
    assert lines[0] == (
        f"{paths[0]}: 9 primitives (1 ground, 5 sphere, 1 cone, 2 box); "
        "CSG root C10 depth 4 over P9, P6, P8, P5, P10; standalone P1, P3, P4, P7; "
        "3 materials (A1 checker, A2, A3); 1 lamp; "
        "camera 320x200 eye (450, -850, 300) forward (-0.4185, 0.8975, -0.1392) vfov 31.89 deg"
    )
    assert "CSG root C7 depth 6 over P1, P2, P3, P4, P5, P6, P7, P10; standalone none" in lines[1]
    assert "7 primitives (1 ground, 4 box, 2 sphere); CSG root C6 depth 6 over P3, P2, P1, P4, P5, P6, P10" in lines[2]


def test_scenes_command_lists_bundled(capsys):
    assert main(["scenes"]) == 0
    out = capsys.readouterr().out
    for name in ("goruntu1", "goruntu2", "goruntu3"):
        assert name in out


def test_usage_error_exits_2(capsys):
    assert main(["validate"]) == 2
    assert "usage" in capsys.readouterr().err
