"""A renderer's declared model (csgcheck/harness/renderers/model.py): each key read from csgcheck.toml
and the CLI, bad declarations refused with file:line:column, the reference rendering each key
exactly, and the numpy caster of examples/ (written outside the harness's geometry, leaving
terms out) compared like for like: honest, it agrees; its planted bugs are caught and named;
the suggestion finds its model; the contract's traps (declared renderers run by default,
relative paths, the stderr tail, the nudge) hold."""

from __future__ import annotations

import dataclasses
import sys
from pathlib import Path

import numpy as np
import pytest

from csgcheck import scenes
from csgcheck.harness.cli import main
from csgcheck.harness.judge.compare import compare
from csgcheck.harness.judge.flags import Diagnosis
from csgcheck.harness.renderers import (
    FULL,
    ContractError,
    ExternalRenderer,
    RendererModel,
    SpecularModel,
    load_config,
    parse_model,
)
from csgcheck.harness.studies.suggest import suggest
from csgcheck.reference_renderer import raycast
from csgcheck.scenes import transform
from csgcheck.scenes.geometry import scene_extent
from csgcheck.scenes.request import RenderRequest, Specular, Term

ROOT = Path(__file__).resolve().parents[1]
CASTER = ROOT / "examples" / "numpy_caster"
SIZE = (160, 100)
#: What the numpy caster models by default, declared honestly.
HONEST = RendererModel(
    shadows=False, specular=SpecularModel.NONE, reflection=0, local_weight=False, lamps_visible=False
)


def caster(*options: str, model: RendererModel = HONEST) -> ExternalRenderer:
    argv = (sys.executable, "render.py", "{scene}", "{width}", "{height}", "{out}", *options)
    return ExternalRenderer("numpy", argv, "srgb", "numpy caster", model=model, folder=str(CASTER))


def _write(tmp_path: Path, text: str) -> Path:
    path = tmp_path / "csgcheck.toml"
    path.write_text(text)
    return path


# -- declarations ---------------------------------------------------------------------------


def test_every_key_is_read_from_the_config_table(tmp_path):
    path = _write(
        tmp_path,
        '[renderers.mine]\ncommand = ["mine", "{scene}", "{out}"]\n[renderers.mine.model]\n'
        'shadows = false\nspecular = "blinn"\nreflection = 2\nlocal_weight = false\nlamps_visible = false\n'
        "ambient = false\nchecker = false\nsamples = 3\nshaded = false\n",
    )
    m = load_config(path)["mine"].model
    assert m == RendererModel(False, SpecularModel.BLINN, 2, False, False, False, False, 3, False)
    assert load_config(_write(tmp_path, '[renderers.mine]\ncommand = ["mine"]\n'))["mine"].model == FULL


def test_an_inline_model_table_and_the_cli_form_read_the_same():
    text = "shadows=false,specular=none,reflection=0,local_weight=false,lamps_visible=false"
    assert parse_model(f"mine:{text}") == ("mine", HONEST)
    assert RendererModel.from_mapping({"samples": 4}).samples == 4


@pytest.mark.parametrize(
    ("line", "column", "needle"),
    [
        ("shadow = false", 1, "unknown model key 'shadow'"),
        ("shadows = 1", 1, "shadows = 1: expected true or false"),
        ('specular = "phong"', 1, "expected one of thesis|blinn|none"),
        ("reflection = -1", 1, "out of range"),
        ("reflection = 1.5", 1, "expected an integer"),
        ("samples = 17", 1, "out of range, expected int 1..16"),
        ('lamps_visible = "no"', 1, "expected true or false"),
        ("  ambient = 0", 3, "ambient = 0: expected true or false"),
    ],
)
def test_a_bad_model_key_is_one_line_with_its_file_line_and_column(tmp_path, line, column, needle):
    path = _write(tmp_path, f'[renderers.mine]\ncommand = ["mine"]\n\n[renderers.mine.model]\nchecker = true\n{line}\n')
    with pytest.raises(ContractError) as err:
        load_config(path)
    message = str(err.value)
    assert message.startswith(f"{path}:6:{column}: ") and needle in message and "\n" not in message


def test_a_bad_inline_model_names_the_column_of_its_key(tmp_path):
    path = _write(tmp_path, '[renderers.mine]\ncommand = ["mine"]\nmodel = { shadows = false, gloss = 2 }\n')
    with pytest.raises(ContractError, match=rf"^{path}:3:28: unknown model key 'gloss'"):
        load_config(path)


def test_bad_model_declarations_on_the_command_line_exit_2(capsys):
    assert main(["compare", "goruntu1", "--renderer", "mine=true", "--model", "mine:shadows=maybe"]) == 2
    assert "shadows = 'maybe': expected true or false" in capsys.readouterr().err
    assert main(["compare", "goruntu1", "--model", "ghost:shadows=false"]) == 2
    assert "no renderer of your own is called 'ghost'" in capsys.readouterr().err


def test_a_config_that_is_not_renderer_tables_is_one_line(tmp_path):
    with pytest.raises(ContractError, match=r":1:1: renderers = 5: expected \[renderers.NAME\] tables"):
        load_config(_write(tmp_path, "renderers = 5\n"))
    with pytest.raises(ContractError, match=r":1:1: nested too deeply"):
        load_config(_write(tmp_path, "x = " + "[" * 5000 + "]" * 5000 + "\n"))


# -- the reference renders each key ----------------------------------------------------------


def test_each_key_becomes_the_scene_and_request_the_reference_renders():
    scene = scenes.load("goruntu2")  # CHECKER ground, specular materials, lamps
    request = RenderRequest(size=SIZE, terms_off={Term.AMBIENT})
    checks = {
        "shadows": (False, lambda s, r: Term.SHADOWS in r.terms_off),
        "ambient": (False, lambda s, r: Term.AMBIENT in r.terms_off),
        "lamps_visible": (False, lambda s, r: Term.LAMPS in r.terms_off),
        "specular": (SpecularModel.BLINN, lambda s, r: r.specular is Specular.BLINN),
        "local_weight": (False, lambda s, r: s.environment.loclwgt == (1.0, 1.0, 1.0)),
        "checker": (False, lambda s, r: all(m.check is None and m.texture == "DUZ" for m in s.materials)),
        "samples": (3, lambda s, r: r.samples == 3),
        "reflection": (0, lambda s, r: s.environment.rdepth == 1),
    }
    for key, (value, holds) in checks.items():
        s, r = dataclasses.replace(FULL, **{key: value}).apply(scene, request)
        assert holds(s, r), key
        assert Term.AMBIENT in r.terms_off  # what the request left out stays out
    s, _ = RendererModel(specular=SpecularModel.NONE).apply(scene, request)
    assert all(m.spcrfl == (0.0, 0.0, 0.0) for m in s.materials)
    deep = dataclasses.replace(scene, environment=dataclasses.replace(scene.environment, rdepth=4))
    assert RendererModel(reflection=1).apply(deep, request)[0].environment.rdepth == 2
    assert FULL.apply(scene, request) == (scene, request)


def test_lamps_not_drawn_show_what_lies_behind_them_and_still_light():
    scene = scenes.resolve(str(ROOT / "csgcheck" / "scenes" / "own" / "mirror_corridor.rt"))
    drawn = raycast.render(scene, RenderRequest(size=SIZE))
    hidden = raycast.render(scene, RenderRequest(size=SIZE, terms_off={Term.LAMPS}))
    lamp = drawn.ids == -2
    assert lamp.any() and not (hidden.ids == -2).any()
    assert np.array_equal(drawn.ids[~lamp], hidden.ids[~lamp])  # nothing else changes
    assert (hidden.ids[lamp] != -2).all()
    lit = ~lamp & (drawn.ids >= 0)
    changed = np.abs(drawn.colour[lit] - hidden.colour[lit]).max(axis=1) > 0
    assert 0 < changed.mean() < 0.05  # a lamp seen in a mirror is gone, nothing else
    dark = raycast.render(dataclasses.replace(scene, lamps=()), RenderRequest(size=SIZE, aovs=False))
    assert np.abs(dark.colour - hidden.colour).max() > 0.1  # the lamps still light


# -- a renderer written outside the harness, compared like for like --------------------------


@pytest.mark.parametrize("name", ["goruntu1", "features", str(ROOT / "csgcheck" / "scenes" / "own" / "operators.rt")])
def test_an_honest_declaration_of_a_correct_renderer_agrees(name):
    cmp = compare(scenes.resolve(name), RenderRequest(size=SIZE), ["ref", caster()])
    assert cmp.outputs["numpy"].ok, cmp.outputs["numpy"].failure
    assert cmp.classification["numpy"].agreement == 1.0
    assert cmp.status == "agree", [f.to_json() for f in cmp.flags]


def test_declared_shadows_and_specular_agree_and_a_dishonest_declaration_does_not():
    scene = scenes.load("goruntu3")
    full = caster("--shadows", "--specular", "thesis", "--local-weight", model=RendererModel(lamps_visible=False))
    assert compare(scene, RenderRequest(size=SIZE), ["ref", full]).status == "agree"
    lying = compare(scene, RenderRequest(size=SIZE), ["ref", caster(model=FULL)])
    assert lying.status == "unexplained"


def test_a_bug_in_a_claimed_term_is_caught_and_named_by_term():
    cmp = compare(scenes.load("goruntu1"), RenderRequest(size=SIZE), ["ref", caster("--bug", "ambient-twice")])
    flags = [f for f in cmp.unexplained if f.renderer == "numpy"]
    assert flags and all(f.category.value == "shading" for f in flags)
    assert flags[0].diagnosis is Diagnosis.TERM_SCALE and flags[0].term == "ambient"
    assert "times 2" in flags[0].detail


def test_a_shading_only_bug_is_flagged_on_the_primitive_it_is_on():
    cmp = compare(scenes.load("goruntu3"), RenderRequest(size=SIZE), ["ref", caster("--bug", "difference-normal")])
    assert cmp.classification["numpy"].agreement == 1.0
    flags = [f for f in cmp.unexplained if f.renderer == "numpy"]
    assert {f.category.value for f in flags} == {"shading"}
    carved = {f.sides[0]["reference"].split()[0] for f in flags}
    assert carved & {"P1", "P4", "P5"}  # the boxes goruntu3 subtracts


def test_a_geometry_bug_is_a_classification_flag():
    cmp = compare(scenes.load("goruntu1"), RenderRequest(size=SIZE), ["ref", caster("--bug", "sphere-larger")])
    assert "classification" in {f.category.value for f in cmp.unexplained if f.renderer == "numpy"}


def test_the_suggestion_finds_the_model_the_pictures_match():
    fits = suggest([scenes.load("goruntu1")], caster(model=FULL), RenderRequest(size=(96, 60)))
    best = fits[0].model
    assert (best.shadows, best.specular, best.local_weight) == (False, SpecularModel.NONE, False)
    assert fits[0].disagree < 0.001 < fits[-1].disagree


# -- the contract's traps --------------------------------------------------------------------


def test_declared_renderers_run_by_default_with_relative_paths_from_the_config(monkeypatch, tmp_path, capsys):
    monkeypatch.chdir(tmp_path)  # the command's ../../.venv/bin/python is the config's, not ours
    code = main(["compare", "goruntu2", "--size", "96x60", "--config", str(CASTER / "csgcheck.toml"), "--json"])
    out = capsys.readouterr().out
    assert '"numpy"' in out and '"pov"' in out and "models: " not in out
    assert '"model": "shadows = false, specular = \\"none\\"' in out
    assert code in (0, 3)  # 3 only where a built-in tool is missing; the caster itself ran
    assert '"numpy": "' not in out.split('"failures"')[1].split("}")[0]


def test_a_failed_render_shows_the_tail_of_its_stderr(capsys):
    boom = "import sys; sys.stderr.write('line one\\nthe real reason\\n'); sys.exit(4)"
    code = main(
        [
            "compare",
            "goruntu2",
            "--size",
            "32x20",
            "--renderers",
            "ref,boom",
            "--renderer",
            f'boom={sys.executable} -c "{boom}"',
        ]
    )
    out = capsys.readouterr().out
    assert code == 3 and "boom FAILED: boom failed on goruntu2: exit code 4" in out
    assert "    | the real reason" in out


def test_a_nudged_render_is_asked_for_the_nudged_scene(tmp_path):
    script = tmp_path / "keep.py"
    script.write_text(
        "import shutil, subprocess, sys\n"
        f"shutil.copy(sys.argv[1], {str(tmp_path)!r} + '/seen.rt')\n"
        f"open({str(tmp_path)!r} + '/nudge.txt', 'w').write(sys.argv[2])\n"
        f"subprocess.run([{sys.executable!r}, {str(CASTER / 'render.py')!r}, sys.argv[1], '48', '30', sys.argv[3]], "
        "check=True)\n"
    )
    r = ExternalRenderer("keep", (sys.executable, str(script), "{scene}", "{nudge}", "{out}"), model=HONEST)
    scene = scenes.load("goruntu1")
    out = r.render(scene, RenderRequest(size=(48, 30), nudge=1e-4))
    assert out.ok, out.failure
    assert float((tmp_path / "nudge.txt").read_text()) == 1e-4
    assert scenes.read(tmp_path / "seen.rt") == transform.nudge(scene, 1e-4, scene_extent(scene)[0])
    assert scenes.read(tmp_path / "seen.rt") != scene
