"""``csgcheck convert``'s output is for people as well as tools (issue 41, point 10): numbers
with the digits the scene holds, the scene's names and notes with their punctuation, OpenSCAD's
own primitives by default, a preview command a shell runs as written, and ``--render``'s
pictures of one scene's targets in two files. Real POV-Ray and OpenSCAD (under xvfb-run)."""

from __future__ import annotations

import dataclasses
import math
import re
import shlex
import subprocess

import numpy as np
import pytest

from csgcheck import scenes
from csgcheck.harness.cli import main
from csgcheck.harness.renderers import process
from csgcheck.scenes import images
from csgcheck.translators import escape, pov, scad

#: A number of 16 or 17 significant digits: float64 noise written out (``0.08000000000000002``).
LONG_NUMBER = re.compile(r"(?<![\w.])-?\d+\.\d*[1-9]\d*(?:e[-+]?\d+)?")


def _significant(token: str) -> int:
    mantissa = token.lstrip("-").split("e")[0].replace(".", "").lstrip("0")
    return len(mantissa.rstrip("0")) if "." in token else len(mantissa)


def test_a_computed_number_is_written_with_the_digits_it_holds():
    assert repr(0.2 * 0.4) == "0.08000000000000002" and escape.readable(0.2 * 0.4) == "0.08"
    assert escape.readable(0.1 * 3) == "0.3" and escape.readable(1 / 3) == repr(1 / 3)
    assert escape.readable(1e9 + 0.123456789) == "1000000000.123457"  # 1e-7 off, not 5e-4
    rng = np.random.default_rng(41)
    for v in rng.uniform(-1, 1, 2000) * 10.0 ** rng.integers(-30, 30, 2000):
        written = float(escape.readable(v))
        assert abs(written - v) <= escape.NOISE_ULPS * math.ulp(v), v


def test_what_an_adapter_hands_its_tool_is_exact_and_convert_alone_rounds():
    """The adapters' text holds the scene's floats exactly (a witness must see coincident faces
    coincident); only ``convert``, for people, writes the readable digits."""
    assert escape.number(0.2 * 0.4) == "0.08000000000000002"
    with escape.readable_numbers():
        assert escape.number(0.2 * 0.4) == "0.08"
    assert escape.number(0.2 * 0.4) == "0.08000000000000002"
    assert "0.08000000000000002" in pov.translate(scenes.load("goruntu2")).text


def test_pov_output_has_no_float_noise_and_keeps_the_notes_punctuation(tmp_path, capsys):
    out = tmp_path / "g2.pov"
    assert main(["convert", "goruntu2", "--to", "pov", "-o", str(out)]) == 0
    text = out.read_text()
    noisy = [t for t in LONG_NUMBER.findall(text) if _significant(t) >= 16]
    assert noisy == [] and "0.08000000000000002" not in text
    assert "// deviation: specular-cut: the thesis cuts the specular at N.H <= 0.6; POV-Ray adds" in text


def test_names_keep_their_punctuation_and_povray_reads_them(tmp_path):
    base = scenes.load("goruntu1")
    name = 'scene (v2), #1: a/b {c} "d" è'
    s = dataclasses.replace(base, name=name + "\nnext line\u202e")
    text = pov.translate(s).text
    assert text.splitlines()[0] == f"// csgcheck: {name}\\nnext line\\u202e as POV-Ray 3.7 SDL, mode shaded"
    assert "?" not in text.splitlines()[0]
    from csgcheck.harness.renderers import povray

    a = povray.run_povray(pov.translate(s, "id").text, (40, 25)).image
    b = povray.run_povray(pov.translate(base, "id").text, (40, 25)).image
    assert np.array_equal(a, b)


def test_scad_is_openscads_own_primitives_by_default(tmp_path, capsys):
    native, preview = tmp_path / "g2.scad", tmp_path / "g2-preview.scad"
    assert main(["convert", "goruntu2", "--to", "scad", "-o", str(native), "--size", "64x40"]) == 0
    text = native.read_text()
    assert "polyhedron(" not in text and "sphere(r = " in text and "cylinder(h = " in text
    assert len(text) < 10_000, len(text)  # the polyhedron form is over 180 KB
    body = "\n".join(ln for ln in text.splitlines() if not ln.startswith("//"))  # the camera's trigonometry aside
    assert [t for t in LONG_NUMBER.findall(body) if _significant(t) >= 16] == []
    args = ["convert", "goruntu2", "--to", "scad", "--scad-style", "preview", "-o", str(preview), "--size", "64x40"]
    assert main(args) == 0
    assert "polyhedron(" in preview.read_text()


def test_the_preview_command_runs_in_a_shell_as_written(tmp_path, capsys):
    out = tmp_path / "g2.scad"
    assert main(["convert", "goruntu2", "--to", "scad", "-o", str(out), "--size", "64x40"]) == 0
    line = next(ln for ln in out.read_text().splitlines() if ln.startswith("// preview: "))
    command = line.removeprefix("// preview: ")
    argv = shlex.split(command)
    assert argv[0] == "openscad" and argv[-1] == "g2.scad" and "--imgsize=64,40" in argv
    assert any(a.startswith("$vpt=[") and a.endswith("]") for a in argv)  # one word, not split at ", "
    xvfb = process.find("xvfb-run")
    run = subprocess.run([xvfb, "-a", "bash", "-c", command], cwd=tmp_path, capture_output=True, timeout=120)
    assert run.returncode == 0, run.stderr[-500:]
    img = images.read(tmp_path / "g2.scad.png")
    assert img.shape[:2] == (40, 64) and not np.all(img[..., :3] == np.array(scad.BACKGROUND, img.dtype))
    # the adapter's program quotes it too
    tr = scad.translate(scenes.load("goruntu2"), size=(64, 40))
    preview = next(ln for ln in tr.text.splitlines() if ln.startswith("// preview: "))
    assert shlex.split(preview.removeprefix("// preview: "))[4:6] == ["-D", tr.camera_args[1]]


def test_render_writes_a_picture_per_target(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    for fmt in ("pov", "scad"):
        assert main(["convert", "goruntu2", "--to", fmt, "--size", "64x40", "--render"]) == 0
    pov_png, scad_png = images.read(tmp_path / "goruntu2.pov.png"), images.read(tmp_path / "goruntu2.scad.png")
    assert pov_png.shape[:2] == scad_png.shape[:2] == (40, 64)
    assert not np.array_equal(pov_png[..., :3], scad_png[..., :3])  # two pictures, neither overwritten
    assert not (tmp_path / "goruntu2.png").exists()


@pytest.mark.parametrize("fmt", ["pov", "scad"])
def test_header_lines_are_comments_whatever_the_name(fmt):
    base = scenes.load("goruntu1")
    s = dataclasses.replace(base, name='a\r\nb\x00c\u2028d } cube(1000); /* "e"')
    if fmt == "pov":
        text = pov.translate(s).text
    else:
        from csgcheck.translators import scad_native

        text = scad_native.translate(s).text
    first = text.splitlines()[0]
    assert first.startswith('// csgcheck: a\\r\\nb\\x00c\\u2028d } cube(1000); /* "e"')
    assert text.splitlines()[1].startswith("//")
    if fmt == "scad":  # OpenSCAD reads the name as a comment: the same picture as the plain name's
        from csgcheck.harness.renderers import openscad
        from csgcheck.translators import scad_native

        args = ["--imgsize=40,25", *scad._camera_args(scad.view(base, (40, 25)))]
        pictures = [openscad.run_openscad(scad_native.translate(x).text, "out.png", "n", args)[0] for x in (s, base)]
        assert np.array_equal(images.decode(pictures[0]), images.decode(pictures[1]))
