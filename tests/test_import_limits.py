"""Issue 40: ``csgcheck import`` of models at the edges of what ``.RT`` holds: numbers beyond
``rt_reader.MAX_MAGNITUDE`` (or whose products overflow), paths that are not ASCII, and models
too large to import (``openscad_csg.MAX_MODEL_BYTES``, ``MAX_PRIMITIVES``). Each is one line
naming the model's file:line:column, exit 2 and no output; or, for a path, a scene that reads
back. Driven by ``.csg`` text (the importer reads it as OpenSCAD exports it); one path case
runs the real OpenSCAD."""

from __future__ import annotations

import os
import shutil
from pathlib import Path

import pytest

from csgcheck.harness.cli import main
from csgcheck.harness.renderers import openscad
from csgcheck.reference_renderer import program
from csgcheck.scenes import openscad_csg, read, rt_reader, rt_writer
from csgcheck.scenes.model import Box, Scene

HUGE = "multmatrix([[1e308, 0, 0, 0], [0, 1e308, 0, 0], [0, 0, 1e308, 0], [0, 0, 0, 1]]) {\n"
SCALE = "multmatrix([[1e200, 0, 0, 0], [0, 1e200, 0, 0], [0, 0, 1e200, 0], [0, 0, 0, 1]]) {\n"
SPHERE = "sphere($fn = 0, $fa = 12, $fs = 2, r = 1);\n"


def _import(tmp_path: Path, text: str, *extra: str, name: str = "m.csg") -> tuple[int, Path, Path]:
    model = tmp_path / name
    model.write_text(text)
    out = tmp_path / "m.rt"
    return main(["import", str(model), "-o", str(out), *extra]), model, out


def _one_error_line(capsys) -> str:
    err = capsys.readouterr().err
    assert err.count("\n") == 1, err
    assert "Warning" not in err and "Traceback" not in err
    return err.strip()


# ---------------------------------------------------------------- numbers
@pytest.mark.filterwarnings("error")  # a numpy overflow warning fails the test
@pytest.mark.parametrize(
    ("text", "reading", "at", "found"),
    [
        ("cube(size = 1e200, center = false);\n", "meant", "1:1", "V1 would be 1e+200"),
        ("cube(size = [1e999, 1, 1], center = false);\n", "meant", "1:1", "size = [inf, 1, 1], a side not above 0"),
        (HUGE + "\t" + HUGE + "\t\tcube(size = [1, 1, 1], center = false);\n\t}\n}\n", "meant", "2:2", "overflows"),
        (SCALE + "\t" + SPHERE + "}\n", "meant", "2:2", "RADIUS would be 1e+200"),
        (SCALE + "\t" + SPHERE + "}\n", "meshed", "2:2", "reaches 1e+200"),
        (
            "cylinder($fn = 0, $fa = 12, $fs = 2, h = 1e300, r1 = 1, r2 = 1, center = false);\n",
            "meant",
            "1:1",
            "1e+300",
        ),
        (
            "color([nan, 0, 0, 1]) {\n\tcube(size = [1, 1, 1], center = false);\n}\n",
            "meant",
            "1:1",
            "c = [nan, 0.0, 0.0, 1.0], expected [r, g, b, a], four numbers",
        ),
        # a frame the reader calls degenerate (|det| < 1e-9 |V1||V2||V3|), though not singular
        (
            "multmatrix([[1, 1, 0, 0], [0, 1e-10, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]]) {\n"
            "\tcube(size = [1, 1, 1], center = false);\n}\n",
            "meant",
            "2:2",
            "flattens it",
        ),
        # every number within 1e18, but the camera framing it stands some ten times further out:
        # the error names the node that reaches farthest
        (
            "group() {\n\tcube(size = 1, center = false);\n\tcube(size = 1e18, center = true);\n}\n",
            "meant",
            "3:2",
            "it reaches 5e+17 from the origin, and the camera framing the model would have OBSPOS",
        ),
    ],
)
def test_a_number_rt_cannot_hold_is_one_line_at_its_node_and_nothing_is_written(
    tmp_path, capsys, text, reading, at, found
):
    code, model, out = _import(tmp_path, text, "--reading", reading)
    line = _one_error_line(capsys)
    assert code == 2 and not out.exists()
    assert line.startswith(f"{model}:{at}: error: ") and found in line and "expected" in line, line


def test_a_model_whose_camera_fits_imports_and_validates(tmp_path, capsys):
    code, _, out = _import(tmp_path, "cube(size = 1e17, center = true);\n")
    assert code == 0
    assert main(["validate", str(out)]) == 0  # its camera's OBSPOS and its lamp within 1e18 too


# ---------------------------------------------------------------- paths
NAMES = {
    "non-ascii": "modèle.csg",
    "escape": "a\x1bb.csg",
    "line-feed": "two\nlines.csg",
    "space-percent": " 100% sure.csg",
    "not-utf8": os.fsdecode(b"caf\xe9.csg"),
}


@pytest.mark.parametrize("name", NAMES.values(), ids=NAMES.keys())
def test_any_model_path_round_trips_through_the_header(tmp_path, capsys, name):
    code, model, out = _import(tmp_path, "cube(size = [1, 1, 1], center = false);\n", name=name)
    assert code == 0, capsys.readouterr().err
    printed = capsys.readouterr().out
    assert printed.count("\n") == 1  # the summary line stays one line
    assert main(["validate", str(out)]) == 0
    read(out)  # the strict reader takes it
    assert openscad._model_of(str(out)) == (model, "meant")  # compare's witness finds the model


@pytest.mark.skipif(shutil.which("openscad") is None, reason="needs OpenSCAD")
def test_a_scad_model_of_a_non_ascii_name_imports_through_openscad(tmp_path):
    model = tmp_path / "pièce.scad"
    model.write_text("cube(2);\n")
    out = tmp_path / "pièce.rt"
    assert main(["import", str(model), "-o", str(out)]) == 0
    assert main(["validate", str(out)]) == 0
    assert openscad._model_of(str(out)) == (model, "meant")


def test_the_header_writer_escapes_what_the_reader_refuses():
    scene = openscad_csg.read_text("cube(size = [1, 1, 1], center = false);\n")
    header = "from a\x1bb\x0c\u2028\udce9 é\nsecond line"
    text = rt_writer.write_text(scene, header)
    assert text.startswith("# from a\\x1bb\\x0c\\u2028\\udce9 \\xe9\n# second line\n")
    assert rt_reader.read_text(text) == rt_reader.read_text(rt_writer.write_text(scene))


# ---------------------------------------------------------------- sizes
def test_a_model_over_the_byte_limit_is_refused_unread(tmp_path, capsys):
    model = tmp_path / "big.csg"
    with open(model, "wb") as f:  # sparse: nothing of it is written or read
        f.truncate(openscad_csg.MAX_MODEL_BYTES + 1)
    out = tmp_path / "big.rt"
    assert main(["import", str(model), "-o", str(out)]) == 2
    line = _one_error_line(capsys)
    assert line.startswith(f"{model}:1:1: error: the file is {openscad_csg.MAX_MODEL_BYTES + 1} bytes")
    assert "at most 32 MiB" in line and not out.exists()


def test_a_model_of_too_many_primitives_is_refused_at_the_first_too_many(tmp_path, capsys, monkeypatch):
    monkeypatch.setattr(openscad_csg, "MAX_PRIMITIVES", 40)  # the real limit takes 112 000 cubes
    cube = "\tcube(size = [1, 1, 1], center = false);\n"
    text = "group() {\n" + "\t%cube(size = [1, 1, 1], center = false);\n" * 5 + cube * 41 + "}\n"
    code, model, out = _import(tmp_path, text)
    line = _one_error_line(capsys)
    assert code == 2 and not out.exists()
    # the 41st cube not left out by '%', on line 1 + 5 + 41
    assert line.startswith(f"{model}:47:2: error: cube(): the model's primitive number 41, expected at most 40")


def test_the_meshed_reading_counts_each_face_against_the_limit(tmp_path, capsys, monkeypatch):
    monkeypatch.setattr(openscad_csg, "MAX_PRIMITIVES", 100)
    code, model, out = _import(tmp_path, "sphere($fn = 30, $fa = 12, $fs = 2, r = 1);\n", "--reading", "meshed")
    assert code == 2 and not out.exists()
    assert _one_error_line(capsys).startswith(f"{model}:1:1: error: sphere(): the model's primitive number 101")


def test_the_primitive_limit_is_what_a_rt_file_and_the_reference_renderer_hold():
    assert openscad_csg.MAX_PRIMITIVES <= program.MAX_PRIMITIVES
    # the longest block a primitive can add: 24-character numbers, the longest names
    n = openscad_csg.MAX_PRIMITIVES
    x = -1.2345678901234567e-100
    box = Box((x, x, x), (x, x, x), (x, x, x), (x, x, x), f"M{n}", f"B{n}")
    material = openscad_csg._material(f"M{n}", (0.123457, 0.234568, 0.345679))
    base = openscad_csg.read_text("cube(size = [1, 1, 1], center = false);\n")
    bare = Scene(base.resolution, base.environment, base.observer, base.ambient, (), (), (), ())
    one = Scene(base.resolution, base.environment, base.observer, base.ambient, (material,), (), (box,), ())
    block = len(rt_writer.write_text(one)) - len(rt_writer.write_text(bare))
    csg_line = len(f"C{n - 1} C B{n} P + C{n}\n")
    assert block + csg_line <= openscad_csg.PRIMITIVE_BYTES
    assert openscad_csg.MAX_PRIMITIVES * openscad_csg.PRIMITIVE_BYTES <= rt_reader.MAX_FILE_BYTES
