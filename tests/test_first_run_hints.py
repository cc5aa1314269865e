"""A renderer author's first hour (issue 41): the hints beside an unexplained flag that point
at a wrong declaration (csgcheck/harness/renderers/hints.py), an unknown renderer's error that
says where csgcheck.toml was looked for, TOML errors spelled as TOML, the fixture's default.

The renderer under test is one of our own (tests/renderers/altered.py): the reference's
faithful picture of a model, altered as an author's mistake alters it."""

from __future__ import annotations

import sys
from pathlib import Path

import pytest

from csgcheck.harness.cli import main
from csgcheck.harness.judge.compare import compare
from csgcheck.harness.judge.flags import Verdict
from csgcheck.harness.renderers import ContractError, ExternalRenderer, RendererModel, load_config
from csgcheck.pytest_plugin import Checker
from csgcheck.scenes import resolve
from csgcheck.scenes.request import RenderRequest

ALTERED = Path(__file__).resolve().parent / "renderers" / "altered.py"
SIZE = (160, 100)


def altered(*options: str, colour: str = "srgb", model: RendererModel | None = None) -> ExternalRenderer:
    argv = (sys.executable, str(ALTERED), "{scene}", "{width}", "{height}", "{out}", *options)
    return ExternalRenderer("client", argv, colour, model=model or RendererModel())


def _judge(renderer: ExternalRenderer, scene: str = "goruntu1"):
    cmp = compare(resolve(scene), RenderRequest(size=SIZE), ["ref", renderer])
    return cmp, [f for f in cmp.flags if f.renderer == "client"]


def test_linear_colour_declared_srgb_gets_the_encoding_hint_and_stays_unexplained():
    cmp, flags = _judge(altered("--linear-out"))
    hinted = [f for f in flags if f.hints]
    assert len(hinted) == 1 and hinted[0].verdict is Verdict.UNEXPLAINED  # advice, not an explanation
    assert 'its colour looks linear: declare colour = "linear"' in hinted[0].hints[0]
    assert cmp.unexplained and hinted[0].to_json()["hints"] == hinted[0].hints
    assert "suggest" not in " ".join(hinted[0].hints)  # the encoding, not a model
    # declared as it writes, it agrees: the hint was right
    assert _judge(altered("--linear-out", colour="linear"))[0].unexplained == []


def test_the_hint_is_on_the_report_console_and_the_scene_page(tmp_path, capsys):
    cmd = f"client={sys.executable} {ALTERED} {{scene}} {{width}} {{height}} {{out}} --linear-out"
    args = ["report", "goruntu1", "--size", "160x100", "--renderers", "ref,client", "--renderer", cmd]
    assert main([*args, "-o", str(tmp_path / "r")]) == 1  # the verdict stays: unexplained
    assert 'hint for client: its colour looks linear: declare colour = "linear"' in capsys.readouterr().out
    page = (tmp_path / "r" / "goruntu1" / "index.html").read_text()
    assert "hint: its colour looks linear: declare colour = &#34;linear&#34;" in page


def test_srgb_colour_declared_linear_gets_the_reverse_hint():
    _, flags = _judge(altered(colour="linear"))
    assert any('looks sRGB: declare colour = "srgb"' in h for f in flags for h in f.hints)


def test_a_renderer_that_models_less_and_declares_nothing_is_pointed_at_suggest(capsys):
    cmd = (
        f"client={sys.executable} {ALTERED} {{scene}} {{width}} {{height}} {{out}} --model shadows=false,specular=blinn"
    )
    assert main(["compare", "goruntu1", "--size", "160x100", "--renderers", "ref,client", "--renderer", cmd]) == 1
    out = capsys.readouterr().out
    hints = [line for line in out.splitlines() if line.startswith("    hint: ")]
    assert len(hints) == 1 and "run `csgcheck suggest client`" in hints[0] and "declares no model" in hints[0]
    assert "(UNEXPLAINED)" in out


def test_no_hint_for_an_honest_declaration_or_a_real_bug():
    cmp, flags = _judge(altered())
    assert cmp.unexplained == [] and not any(f.hints for f in flags)
    # declared with a model, a model hint is not given (the declaration is the user's)
    model = RendererModel(shadows=False)
    _, flags = _judge(altered("--model", "shadows=false,ambient=false", model=model))
    assert flags and not any("suggest" in h for f in flags for h in f.hints)


def test_an_unknown_renderer_says_no_config_was_found_and_how_to_declare_it(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    assert main(["compare", "goruntu1", "--size", "40x25", "--renderers", "ref,client"]) == 2
    err = capsys.readouterr().err.strip()
    assert f"no csgcheck.toml was found ({tmp_path / 'csgcheck.toml'} does not exist)" in err
    assert "[renderers.client]" in err and "--config FILE" in err and "--renderer 'client=COMMAND'" in err
    assert "\n" not in err
    (tmp_path / "csgcheck.toml").write_text('[renderers.other]\ncommand = ["x"]\n')
    assert main(["compare", "goruntu1", "--size", "40x25", "--renderers", "ref,client"]) == 2
    assert f"{tmp_path / 'csgcheck.toml'} declares other" in capsys.readouterr().err


@pytest.mark.parametrize(
    ("text", "needle"),
    [
        ('[renderers.m]\ncommand = ["x"]\ntimeout = false\n', "timeout = false has the wrong type"),
        ('[renderers.m]\ncommand = ["x"]\nlabel = [1, true]\n', "label = [1, true] has the wrong type"),
        ('[renderers.m]\ncommand = ["x"]\n[renderers.m.model]\nsamples = true\n', "samples = true: expected"),
        ("renderers = false\n", "renderers = false: expected"),
    ],
)
def test_toml_errors_spell_values_as_toml(tmp_path, text, needle):
    path = tmp_path / "csgcheck.toml"
    path.write_text(text)
    with pytest.raises(ContractError) as err:
        load_config(path)
    assert needle in str(err.value) and "False" not in str(err.value) and "True" not in str(err.value)


def test_the_fixture_checks_the_declared_renderers_by_default(tmp_path, monkeypatch):
    config = tmp_path / "csgcheck.toml"
    argv = [sys.executable, str(ALTERED), "{scene}", "{width}", "{height}", "{out}"]
    config.write_text("[renderers.client]\ncommand = [" + ", ".join(f'"{a}"' for a in argv) + "]\n")
    result = Checker(str(config), tmp_path / "pages").check("goruntu2", size=(40, 25))
    assert set(result.comparison.renderers) == {"ref", "client"}  # the user's, not POV-Ray
    empty = tmp_path / "empty"
    empty.mkdir()
    monkeypatch.chdir(empty)
    with pytest.raises(ValueError, match=r"checks your declared renderers when none is named, and no csgcheck.toml"):
        Checker(None, tmp_path / "pages").check("goruntu2", size=(40, 25))


# -- suggest and the judge on lamps; term names that say what differs (issue 41, point 8) ----------

OPERATORS = str(Path(__file__).resolve().parents[1] / "csgcheck" / "scenes" / "own" / "operators.rt")


def _suggest(capsys, *scenes: str, options: str = "--model lamps_visible=false") -> str:
    cmd = f"client={sys.executable} {ALTERED} {{scene}} {{width}} {{height}} {{out}} {options}"
    assert main(["suggest", "client", *scenes, "--renderer", cmd]) == 0
    return capsys.readouterr().out


def test_suggest_says_cannot_tell_for_lamps_where_no_lamp_shows(capsys):
    out = _suggest(capsys, "goruntu1")  # its lamp is out of the frame
    assert "lamps_visible: cannot tell (true and false fit these scenes alike" in out
    table = out[out.index("[renderers.client.model]") :]
    assert "# lamps_visible = ?" in table and "\nlamps_visible" not in table  # nothing suggested for it
    assert "False" not in out and "True" not in out


def test_suggest_tells_a_renderer_that_draws_no_lamps_on_a_scene_whose_lamp_is_in_the_edge_band(capsys):
    out = _suggest(capsys, OPERATORS)  # a 6-px lamp, all of it in the edge band
    assert "\nlamps_visible = false\n" in out and "lamps_visible: cannot tell" not in out
    from csgcheck.harness.commands.suggest_cmd import DEFAULT_SCENES

    assert OPERATORS in DEFAULT_SCENES  # the defaults include a scene that shows a lamp


def test_a_false_lamps_visible_true_is_caught_at_160x100():
    cmp, flags = _judge(altered("--model", "lamps_visible=false"), OPERATORS)  # declares the full model
    lamp = [f for f in flags if "lamps vanished" in f.detail]
    assert len(lamp) == 1 and lamp[0].verdict is Verdict.UNEXPLAINED and lamp[0].area == 6
    assert "declares lamps_visible = false" in lamp[0].detail
    honest = altered("--model", "lamps_visible=false", model=RendererModel(lamps_visible=False))
    assert _judge(honest, OPERATORS)[0].status == "agree"
    # and the reverse (it draws the lamp, its declaration says it does not): off the reference's
    # edge band, a region flag already
    _, flags = _judge(altered(model=RendererModel(lamps_visible=False)), OPERATORS)
    assert [(f.category.value, f.area, f.verdict) for f in flags] == [("classification", 6, Verdict.UNEXPLAINED)]


def test_a_missing_clamp_of_n_dot_l_is_named_the_diffuse_terms_sign_not_ambient():
    declared = "shadows=false,specular=none,reflection=0"
    model = RendererModel.parse(declared)
    for scene in ("goruntu1", "goruntu2"):
        _, flags = _judge(altered("--model", declared, "--unclamped", model=model), scene)
        unexplained = [f for f in flags if f.verdict is Verdict.UNEXPLAINED]
        assert unexplained and {f.term for f in unexplained} == {"diffuse sign"}
        assert "N.L not clamped at 0" in unexplained[0].detail
        assert all("ambient" not in f.diagnosis_text for f in unexplained)


def test_a_local_weight_declared_wrongly_is_named_local_weight():
    _, flags = _judge(altered("--model", "local_weight=false"), "goruntu2")  # declares LOCLWGT, renders none
    unexplained = [f for f in flags if f.verdict is Verdict.UNEXPLAINED]
    assert unexplained and {f.term for f in unexplained} == {"local weight"}
    assert "LOCLWGT" in unexplained[0].detail and "diffuse" not in unexplained[0].diagnosis_text
