"""The bundled thesis scenes read as the thesis (with the repairs of thesis.md §6) says."""

from __future__ import annotations

import re
import time

import pytest

from csgcheck import scenes
from csgcheck.harness.cli import main
from csgcheck.scenes import csg
from csgcheck.scenes.model import Box, Cone, Ground, Sphere
from csgcheck.scenes.rt_reader import listing, quote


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


# ------------------------------------------------------------------ issue 9: the reader's contract
BASE = scenes.write_text(scenes.load("goruntu1"))


def _error(text: str | bytes) -> scenes.SceneError:
    with pytest.raises(scenes.SceneError) as info:
        scenes.read_text(text, "t.rt")
    return info.value


def _where(text: str, needle: str) -> tuple[int, int]:
    """1-based line and column of the first ``needle`` in ``text``."""
    at = text.index(needle)
    return text.count("\n", 0, at) + 1, at - (text.rfind("\n", 0, at) + 1) + 1


def test_quote_cuts_long_values():
    assert quote("P1") == "'P1'"
    assert quote("x" * 40) == "'" + "x" * 40 + "'"
    assert quote("x" * 41) == "'" + "x" * 40 + "...' (41 characters)"
    assert quote("A" * 2**20, "") == "A" * 40 + "... (1048576 characters)"


def test_listing_cuts_long_lists():
    assert listing(["A1", "A2"]) == "A1, A2"
    assert listing([]) == ""
    many = listing([f"M{i}" for i in range(1000)])
    assert len(many) < 130 and many.endswith(", ... (1000 in all)")


def test_the_reader_quotes_every_value_through_quote():
    """No f-string of the reader puts quotes around a value itself (numbers formatted with :g aside)."""
    source = (scenes.LIBRARY / "rt_reader.py").read_text()
    assert re.findall(r"'\{(?!a:g)", source) == []


@pytest.mark.parametrize(
    ("old", "key", "bounds"),
    [
        ("XRES = 320", "XRES", "[1, 16384]"),
        ("YRES = 200", "YRES", "[1, 16384]"),
        ("RDEPTH = 1", "RDEPTH", "[1, 16]"),
        ("ID = 1", "ID", "[-2147483648, 2147483647]"),
    ],
)
@pytest.mark.parametrize(
    "digits", ["9" * 5000, "-" + "1" * 5000, "1" * 4301, "1" * 100], ids=["5000", "-5000", "4301", "100"]
)
def test_integers_of_thousands_of_digits_are_out_of_range(old, key, bounds, digits):
    text = BASE.replace(old, f"{key} = {digits}", 1)
    err = _error(text)
    assert (err.line, err.column) == _where(text, digits)
    assert err.message == f"{key}: found {quote(digits)}, expected an integer in {bounds}"
    assert len(err.message) < 150


def test_integer_with_thousands_of_leading_zeros_is_its_value():
    text = BASE.replace("XRES = 320", "XRES = " + "0" * 5000 + "320", 1).replace("ID = 1", "ID = -" + "0" * 5000 + "1")
    scene = scenes.read_text(text)
    assert scene.resolution.xres == 320 and scene.primitives[scene.primitive_index("P1")].id == -1


@pytest.mark.parametrize(
    ("number", "expected"),
    [
        ("9" * 5000, "expected a finite number of magnitude <= 1e+18"),
        ("-" + "0" * 2500 + "." + "0" * 2499 + "5", "expected a positive number"),
        ("0." + "0" * 5000 + "1", "expected a positive number"),
        ("1e" + "9" * 5000, "expected a finite number of magnitude <= 1e+18"),
        ("9" * 5000 + "x", "expected a decimal number"),
    ],
    ids=["huge", "tiny-negative", "underflow", "huge-exponent", "junk"],
)
def test_numbers_of_thousands_of_digits_give_a_short_located_error(number, expected):
    text = BASE.replace("FLENGTH = 3.5", f"FLENGTH = {number}", 1)
    err = _error(text)
    assert (err.line, err.column) == _where(text, number)
    assert err.message == f"FLENGTH: found {quote(number)}, {expected}"


def test_a_long_run_of_digits_is_refused_in_linear_time():
    """The number pattern used to backtrack quadratically: 16000 digits and a letter took 7 s."""
    number = "9" * 300_000 + "x"
    start = time.perf_counter()
    err = _error(BASE.replace("RADIUS = 90.0", f"RADIUS = {number}", 1))
    assert time.perf_counter() - start < 2.0
    assert err.message == f"RADIUS: found {quote(number)}, expected a decimal number"


MEGA = "A" * 2**20


@pytest.mark.parametrize(
    "edits",
    [
        [("RESOLUTION", f"{MEGA}\nRESOLUTION")],  # before any block
        [("GROUND", f"{MEGA}\nGROUND")],  # an unknown block
        [("XRES = 320", f"{MEGA} = 320")],  # an unknown key
        [("XRES = 320", f"{MEGA} = 320 = 5")],  # a second '='
        [("XRES = 320", f"XRES = {MEGA}")],  # not an integer
        [("TEXTURE = DUZ", f"TEXTURE = {MEGA}")],  # not a texture
        [("MATL = A2", f"MATL = {MEGA}")],  # an undefined material
        [("TYPE = A2", f"TYPE = {MEGA}"), ("TYPE = A3", f"TYPE = {MEGA}")],  # a material defined twice
        [("NAME = P3", f"NAME = {MEGA}"), ("NAME = P4", f"NAME = {MEGA}")],  # a solid's name twice
        [("LOC = 80.0 0.0 90.0", f"LOC = 80.0 {MEGA} 90.0 {MEGA}")],  # a wrong count of values
        [("\nEND", f"\n{MEGA} P P1 P + C99\nEND")],  # an undefined CSG operand
        [("\nEND", f"\nP1 {MEGA} P3 P + C99\nEND")],  # a wrong CSG class
        [("\nEND", f"\n{MEGA}\nEND")],  # a CSG line of one word
        [("\nEND", f"\nEND\n{MEGA}")],  # something after END
    ],
    ids=lambda edits: edits[0][0].split()[0].strip() or "END",
)
def test_megabyte_tokens_are_cut_in_messages(edits):
    text = BASE
    for old, new in edits:
        assert old in text
        text = text.replace(old, new, 1)
    err = _error(text)
    assert re.search(r"\.\.\.'? \(\d{7} characters\)", err.message), err.message[:400]
    assert len(err.message) < 300


def test_many_long_material_names_are_listed_short():
    materials = "".join(
        f"MATERIAL\nTYPE = {'M' * 60}{i}\nTEXTURE = DUZ\nAMBRFL = 0 0 0\nDIFRFL = 0 0 0\nSPCRFL = 0 0 0\nGLOSS = 1\n"
        for i in range(50)
    )
    err = _error(BASE.replace("LAMP\n", materials + "LAMP\n", 1).replace("MATL = A2", "MATL = A9", 1))
    assert err.message.startswith("MATL: material 'A9' is not defined, expected one of: A1, A2, A3, ")
    assert err.message.endswith("(53 in all)") and len(err.message) < 300


LINE_BREAKS = {
    "\u2028": "U+2028 (LINE SEPARATOR)",
    "\u2029": "U+2029 (PARAGRAPH SEPARATOR)",
    "\u0085": "U+0085 (NEXT LINE)",
    "\v": "U+000B (LINE TABULATION)",
    "\f": "U+000C (FORM FEED)",
    "\x1c": "U+001C (FILE SEPARATOR)",
    "\x1d": "U+001D (GROUP SEPARATOR)",
    "\x1e": "U+001E (RECORD SEPARATOR)",
}


@pytest.mark.parametrize("char", LINE_BREAKS, ids=[n.split()[0] for n in LINE_BREAKS.values()])
@pytest.mark.parametrize("where", ["comment", "value", "line start"])
def test_other_line_breaks_are_refused_at_their_real_position(char, where):
    old, new = {
        "comment": ("TILT = 8.0", f"TILT = 8.0 # tilted{char}down"),
        "value": ("OBSPOS = 450.0 -850.0 300.0", f"OBSPOS = 450.0 -850.0{char}300.0"),
        "line start": ("SPHERE\nLOC = 130.0", f"SPHERE\n{char}LOC = 130.0"),
    }[where]
    text = "# one\n# two\n" + BASE.replace(old, new, 1)
    for data in (text, text.encode("utf-8")):
        err = _error(data)
        assert (err.line, err.column) == _where(text, char)
        assert err.message == f"character {LINE_BREAKS[char]} is not allowed, expected printable ASCII"


@pytest.mark.parametrize(
    ("char", "name"),
    [
        ("\x00", "U+0000 (NULL)"),
        ("\x01", "U+0001 (a control character)"),
        ("\x1b", "U+001B (ESCAPE)"),
        ("\x7f", "U+007F (DELETE)"),
        ("\x9b", "U+009B (a control character)"),
        ("\u00a0", "U+00A0 (NO-BREAK SPACE)"),
        ("\ufeff", "U+FEFF (ZERO WIDTH NO-BREAK SPACE)"),
        ("\U0001f600", "U+1F600 (GRINNING FACE)"),
    ],
)
def test_control_and_non_ascii_characters_are_named(char, name):
    text = BASE.replace("ROTATE = -25.0", f"ROTATE = -25.0{char}", 1)
    err = _error(text)
    assert (err.line, err.column) == _where(text, char)
    assert err.message == f"character {name} is not allowed, expected printable ASCII"


def test_crlf_line_ends_read_the_same():
    assert scenes.read_text(BASE.replace("\n", "\r\n")) == scenes.load("goruntu1")
    mixed = BASE.replace("XRES = 320\n", "XRES = 320\r\n").replace("\nEND\n", "\nEND\r\n")
    assert scenes.read_text(mixed.encode()) == scenes.load("goruntu1")


@pytest.mark.parametrize(
    ("old", "new"),
    [("XRES = 320\n", "XRES = 3\r20\n"), ("XRES = 320\n", "XRES = 320\r\r\n"), ("\nEND\n", "\nEND\r")],
    ids=["mid-line", "doubled", "at-the-end"],
)
def test_a_carriage_return_not_before_a_line_feed_is_refused(old, new):
    text = BASE.replace(old, new, 1)
    err = _error(text)
    assert (err.line, err.column) == _where(text, "\r")
    assert err.message == (
        "character U+000D (CARRIAGE RETURN) not before a line feed, expected lines ending in LF or CR LF"
    )


def test_crlf_lines_are_counted_as_lines():
    text = BASE.replace("RADIUS = 90.0\n", "RADIUS = -90.0\n", 1)
    err = _error(text.replace("\n", "\r\n"))
    assert (err.line, err.column) == (_where(text, "RADIUS = -90.0")[0], 10)
    assert err.message == "RADIUS: found '-90.0', expected a positive number"


def test_invalid_utf8_is_named_by_its_byte_but_a_lone_surrogate_in_str_by_its_code_point():
    data = BASE.replace("XRES = 320", "XRES = 3?20", 1).encode().replace(b"?", b"\xed\xa0\x80")
    assert _error(data).message == "byte 0xed is not UTF-8 text, expected an ASCII .RT file"
    err = _error(BASE.replace("XRES = 320", "XRES = 3\udced20", 1))
    assert (err.line, err.column, err.message) == (3, 9, "character U+DCED is not allowed, expected printable ASCII")


def test_the_first_bad_character_is_reported_whatever_its_kind():
    data = "XRES = 3\u00b0\r2".encode() + b"\xff"
    err = _error(b"RESOLUTION\n" + data)
    assert (err.line, err.column) == (2, 9) and "U+00B0" in err.message


def test_a_line_of_too_many_words_is_refused_at_the_first_word_too_many():
    text = BASE.replace("XRES = 320", "XRES = " + "1 " * 100, 1)
    err = _error(text)
    assert (err.line, err.column) == (3, 8 + 2 * 62)
    assert err.message == "found more than 64 words on one line, expected KEY = VALUE or a CSG line"
    start = time.perf_counter()
    assert "more than 64 words" in _error(BASE.replace("XRES = 320", "= " * 2**20, 1)).message
    assert time.perf_counter() - start < 2.0


def test_a_directory_is_a_scene_error(tmp_path, monkeypatch):
    monkeypatch.chdir(scenes.LIBRARY.parent)
    for spec in ("scenes", "scenes/", str(tmp_path)):
        with pytest.raises(scenes.SceneError, match="is a directory, expected a .rt file"):
            scenes.resolve(spec)
    with pytest.raises(scenes.SceneError, match="is a directory"):
        scenes.read(tmp_path)
    (tmp_path / "goruntu1").mkdir()
    monkeypatch.chdir(tmp_path)
    assert scenes.resolve("goruntu1") == scenes.load("goruntu1")  # a bundled name wins over a directory
