"""A user's renderer under test through the documented contract (csgcheck/harness/renderers/external.py):
``csgcheck render`` itself, declared as the renderer ``self``, agrees with the built-in
reference to the pixel; a fault planted in it is flagged in its category; a missing, crashing,
hanging, wrong-size or blank renderer is a failed render (exit 3, the failure on the page)."""

from __future__ import annotations

import json
import pickle
import sys

import numpy as np
import pytest

from csgcheck import scenes
from csgcheck.harness.cli import main
from csgcheck.harness.judge.compare import compare
from csgcheck.harness.renderers import (
    ContractError,
    ExternalRenderer,
    declared,
    external,
    load_config,
    parse_declaration,
)
from csgcheck.scenes import images
from csgcheck.scenes.request import RenderRequest

from .contract import SELF_RENDER
from .strategies import png_declaring

SIZE = (160, 100)
SELF = SELF_RENDER


def _self(*extra: str, name: str = "self") -> ExternalRenderer:
    return ExternalRenderer(name, (*SELF, *extra), "linear", "csgcheck render")


def test_csgcheck_render_through_the_contract_agrees_with_the_reference():
    cmp = compare(scenes.load("goruntu1"), RenderRequest(size=SIZE), ["ref", _self()])
    out = cmp.outputs["self"]
    assert out.ok, out.failure
    assert cmp.classification["self"].agreement == 1.0
    assert np.array_equal(out.ids, cmp.ref.ids)
    assert np.abs(out.colour - np.clip(cmp.ref.colour, 0, 1)).max() <= 0.5 / 65535 + 1e-7  # 16-bit linear
    assert cmp.flags == [] and cmp.status == "agree"


@pytest.mark.parametrize(("fault", "category"), [("sphere-larger", "classification"), ("no-shadows", "shading")])
def test_a_fault_planted_through_the_contract_is_flagged_in_its_category(fault, category):
    cmp = compare(scenes.load("goruntu1"), RenderRequest(size=SIZE), ["ref", _self("--fault", fault)])
    assert cmp.outputs["self"].ok
    mine = [f for f in cmp.unexplained if f.renderer == "self"]
    assert category in {f.category for f in mine}, [f.to_json() for f in cmp.flags]
    if category == "shading":  # colour only: every ID agrees
        assert cmp.classification["self"].agreement == 1.0
        assert {f.category for f in mine} == {"shading"}


def test_a_renderer_without_ids_gets_shading_flags_only(tmp_path):
    script = tmp_path / "colour_only.py"
    script.write_text(
        "import subprocess, sys, pathlib\n"
        f"subprocess.run([{sys.executable!r}, '-m', 'csgcheck', 'render', sys.argv[1], '--size', sys.argv[2], "
        "'-o', sys.argv[3] + '/colour.png', '--16bit', '--fault', 'no-ambient'], check=True)\n"
    )
    r = ExternalRenderer("plain", (sys.executable, str(script), "{scene}", "{width}x{height}", "{out}"), "linear")
    cmp = compare(scenes.load("goruntu2"), RenderRequest(size=SIZE), ["ref", r])
    assert cmp.outputs["plain"].ok and cmp.outputs["plain"].ids is None
    assert "plain" not in cmp.classification
    flags = [f for f in cmp.flags if f.renderer == "plain"]
    assert flags and {f.category for f in flags} == {"shading"} and not any(f.explained for f in flags)


_GOOD_COLOUR = "images.write(out / 'colour.png', np.arange(30 * 48 * 3, dtype=np.uint8).reshape(30, 48, 3))\n"


def _lying_npy(shape: tuple[int, int]) -> str:
    """Script lines writing an ``ids.npy`` whose header claims ``shape`` (int64) over 16 bytes."""
    return (
        "from numpy.lib import format as fmt\n"
        "with open(out / 'ids.npy', 'wb') as f:\n"
        f"    fmt.write_array_header_1_0(f, {{'descr': '<i8', 'fortran_order': False, 'shape': {shape!r}}})\n"
        "    f.write(bytes(16))\n"
    )


def _script(tmp_path, name: str, body: str) -> str:
    path = tmp_path / f"{name}.py"
    path.write_text(
        "import sys, pathlib\nimport numpy as np\nfrom csgcheck.scenes import images\n"
        "out = pathlib.Path(sys.argv[1])\n" + body
    )
    return f"{sys.executable} {path} {{out}}"


@pytest.mark.parametrize(
    ("case", "expected"),
    [
        ("missing", "cannot run /no/such/renderer"),
        ("crashing", "exit code 7"),
        ("hanging", "timed out after 1 s"),
        ("wrong-size", "output is 10x10, expected 48x30"),
        ("blank", "colour.png is blank"),
        ("no-picture", "wrote no colour.png"),
        ("bad-ids", "the ID map names primitive 99"),
        # issue 23: each was read whole (a 74.5 GiB allocation for the header), or read at all
        ("ids-header-lies", "output is 100000x100000, expected 48x30"),
        ("ids-of-another-size", "output is 10x10, expected 48x30"),
        ("sparse-colour", "more than any PNG of 48x30 pixels holds"),
        ("colour-symlink", "colour.png is a symbolic link"),
        ("colour-bomb", "decompression-bomb check of Pillow"),
    ],
)
def test_a_failing_renderer_gives_exit_3_with_the_failure_on_the_page(tmp_path, monkeypatch, capsys, case, expected):
    bodies = {
        "crashing": "sys.exit(7)\n",
        "hanging": "import time\ntime.sleep(60)\n",
        "wrong-size": "images.write(out / 'colour.png', np.full((10, 10, 3), 9, np.uint8))\n",
        "blank": "images.write(out / 'colour.png', np.full((30, 48, 3), 9, np.uint8))\n",
        "no-picture": "pass\n",
        "bad-ids": "images.write(out / 'colour.png', np.arange(30 * 48 * 3, dtype=np.uint8).reshape(30, 48, 3))\n"
        "np.save(out / 'ids.npy', np.full((30, 48), 99))\n",
        "ids-header-lies": _GOOD_COLOUR + _lying_npy((100000, 100000)),
        "ids-of-another-size": _GOOD_COLOUR + "np.save(out / 'ids.npy', np.zeros((10, 10), np.int32))\n",
        "sparse-colour": "f = open(out / 'colour.png', 'wb'); f.truncate(5 << 30); f.close()\n",
        "colour-symlink": "import os\nimages.write(out.parent / 'elsewhere.png', "
        "np.arange(30 * 48 * 3, dtype=np.uint8).reshape(30, 48, 3))\nos.symlink(out.parent / 'elsewhere.png', "
        "out / 'colour.png')\n",
        "colour-bomb": f"(out / 'colour.png').write_bytes({png_declaring(30000, 30000)!r})\n",
    }
    command = "/no/such/renderer {out}" if case == "missing" else _script(tmp_path, case, bodies[case])
    argv = ", ".join(json.dumps(a) for a in command.split())
    # Only the hanging renderer gets the 1 s limit: the others start Python with numpy, which on a loaded CI
    # machine can itself take over a second.
    timeout = 1 if case == "hanging" else 120
    (tmp_path / "csgcheck.toml").write_text(
        f'[renderers.bad]\ncommand = [{argv}]\ntimeout = {timeout}\nlabel = "my {case}"\n'
    )
    monkeypatch.chdir(tmp_path)  # the commands read ./csgcheck.toml
    out = tmp_path / "page"
    code = main(["compare", "goruntu2", "--size", "48x30", "--renderers", "ref,bad", "--out", str(out)])
    assert code == 3, capsys.readouterr()
    page = (out / "index.html").read_text()
    assert expected in page and f"my {case}" in page
    summary = json.loads((out / "summary.json").read_text())
    assert expected in summary["failures"]["bad"]


def test_report_and_baseline_take_a_users_renderer(tmp_path, capsys):
    declaration = "self:linear=" + " ".join(SELF)
    out, base = tmp_path / "rep", tmp_path / "base.json"
    args = ["report", "goruntu2", "--size", "64x40", "--renderers", "ref,self", "--renderer", declaration, "-o"]
    assert main([*args, str(out), "--baseline", str(base), "--update-baseline"]) == 0
    summary = json.loads(base.read_text())
    (scene,) = summary["scenes"]
    assert scene["classification"]["self"]["agreement"] == 1.0
    assert scene["renderers"]["self"]["label"] == "self"
    assert main([*args, str(out), "--baseline", str(base)]) == 0
    assert (out / "goruntu2" / "renderer-self_ids.png").is_file()


def test_declarations_that_break_the_contract_are_one_line_usage_errors(tmp_path, monkeypatch, capsys):
    cases = {
        "mine=prog {scene} {colour}": "unknown placeholder {colour}",
        "mine=prog {scene": "argument '{scene'",
        "Mine=prog {out}": "renderer name 'Mine'",
        "mine:gamma=prog {out}": "colour 'gamma'",
        "pov=prog {out}": "is a built-in renderer's",
        "mine=": "the command is empty",
        "mine=prog {out:d}": "argument '{out:d}'",
    }
    for text, message in cases.items():
        code = main(["compare", "goruntu2", "--renderers", "ref,mine", "--renderer", text])
        err = capsys.readouterr().err.strip()
        assert code == 2 and message in err and len(err.splitlines()) == 1, (text, err)
    assert main(["compare", "goruntu2", "--renderers", "ref,other"]) == 2
    assert "unknown renderer 'other'" in capsys.readouterr().err
    config = tmp_path / "csgcheck.toml"
    config.write_text('[renderers.mine]\ncommand = ["prog", "{out}"]\n\n[renderers.bad]\ncommand = "prog"\n')
    with pytest.raises(ContractError, match=r'csgcheck.toml:5:1: command = "prog" has the wrong type'):
        load_config(config)
    config.write_text('[renderers.mine]\ncommand = ["prog"\n')
    with pytest.raises(ContractError, match=r"csgcheck.toml:\d+:\d+: "):
        load_config(config)
    monkeypatch.chdir(tmp_path)
    assert main(["compare", "goruntu2", "--renderers", "ref,mine"]) == 2
    assert "csgcheck.toml:" in capsys.readouterr().err


def test_declarations_read_and_travel():
    r = parse_declaration("mine:linear=my-renderer --in {scene} -W {width} -H {height} '{out}/x y'")
    assert r.argv == ("my-renderer", "--in", "{scene}", "-W", "{width}", "-H", "{height}", "{out}/x y")
    assert r.colour is external.ColourEncoding.LINEAR
    assert r.command("s.rt", (4, 3), "o") == ["my-renderer", "--in", "s.rt", "-W", "4", "-H", "3", "o/x y"]
    assert parse_declaration("m=p {width:04d}").command("s.rt", (64, 40), "o") == ["p", "0064"]
    assert pickle.loads(pickle.dumps(r)) == r  # to --jobs workers
    assert declared(None, ["a=x {out}", "a=y {out}"])["a"].argv == ("y", "{out}")


def test_colour_and_id_files_decode_as_declared(tmp_path):
    srgb = np.array([[[0, 128, 255]]], np.uint8).repeat(2, 0).repeat(2, 1)
    srgb[0, 0] = 10
    images.write(tmp_path / "colour.png", srgb)
    r = ExternalRenderer("x", ("x", "{out}"), "srgb")
    c = external.read_colour(tmp_path, (2, 2), r, "s", "")
    assert c[1, 1, 1] == pytest.approx(((128 / 255 + 0.055) / 1.055) ** 2.4, rel=1e-6)
    assert c[1, 1, 2] == pytest.approx(1.0) and c[0, 0, 0] == pytest.approx(10 / 255 / 12.92, rel=1e-6)
    images.write(tmp_path / "ids.png", np.array([[0, 1], [3, 65535]], np.uint16))
    ids = external.read_ids(tmp_path, (2, 2), 3, "x", "s", "")
    assert ids.tolist() == [[-1, 0], [2, -2]]
