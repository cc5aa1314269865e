"""The two studies: speed against accuracy, and stability at the extremes."""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import numpy as np
import pytest

from csgcheck import scenes
from csgcheck.harness.cli import main
from csgcheck.harness.studies import stress, tradeoff
from csgcheck.reference_renderer import render
from csgcheck.scenes import transform
from csgcheck.scenes.geometry import scene_extent
from csgcheck.scenes.request import RenderRequest


def test_fp64_is_unchanged_across_the_whole_sweep():
    s = scenes.load("goruntu2")
    points = stress.sweep(s, (160, 100), povray=False)
    fp64 = [p for p in points if p.renderer == "fp64"]
    assert {p.magnitude for p in fp64 if p.sweep == "scale"} == set(stress.SCALES)
    assert {p.magnitude for p in fp64 if p.sweep == "translation"} == set(stress.SHIFTS)
    assert all(p.outside_band == 0 and p.agreement > 0.999 for p in fp64)
    assert sum(p.nonfinite for p in points) == 0
    # fp32 gives out somewhere in the translation sweep: the study measures something
    # where a float32 ulp of the coordinates (2^-24 of the shift) reaches a pixel's footprint
    # at the scene (the scene's extent over the picture's width) it must have broken down
    size, _ = scene_extent(s)
    predicted = size / 160 / 2.0**-24
    broke = stress.breakdown(points, "translation", "fp32")
    assert broke is not None and broke <= 10 * predicted, (broke, predicted)
    assert stress.breakdown(points, "translation", "fp64") is None


def test_extreme_scenes_stay_finite_and_robust_formula_beats_textbook():
    cases = stress.extreme_cases((160, 100), povray=False)
    assert {c["case"] for c in cases} >= {
        "grazing",
        "tangent_ground",
        "tangent_spheres",
        "thin_slab",
        "far_small_sphere",
    }
    assert all(c["nonfinite"] == 0 for c in cases)
    far = {c["renderer"]: c["agreement"] for c in cases if c["case"] == "far_small_sphere"}
    assert far["fp32"] > far["fp32 textbook sphere"]
    slab = {c["renderer"]: c["agreement"] for c in cases if c["case"] == "thin_slab"}
    assert slab["fp32"] > 0.999  # a slab 1e-6 of the scene thick is still there in fp32


def test_thin_slab_is_seen():
    s = scenes.read(stress.EXTREME / "thin_slab.rt")
    r = render(s, RenderRequest(size=(160, 100), precision="fp64"))
    assert (r.ids == 1).mean() > 0.03  # measured 3.9 %: the slab from above


def test_similarity_transform_keeps_every_primitive_in_place_on_screen():
    s = scenes.load("goruntu1")
    base = render(s, RenderRequest(size=(160, 100), precision="fp64")).ids
    for scale, shift in ((1e-6, (0, 0, 0)), (1e6, (0, 0, 0)), (1.0, (1e9, 7.5e8, 0.0))):
        moved = render(transform.similarity(s, scale, shift), RenderRequest(size=(160, 100), precision="fp64")).ids
        assert np.mean(moved == base) > 0.999, (scale, shift)


def test_tradeoff_sweep_and_budget(tmp_path, capsys):
    assert (
        main(
            ["tradeoff", "goruntu2", "--size", "80x50", "--repeats", "1", "--budget", "flip=0.05", "-o", str(tmp_path)]
        )
        == 0
    )
    folder = tmp_path / "tradeoff-goruntu2"
    data = json.loads((folder / "tradeoff.json").read_text())
    families = {s["family"] for s in data["settings"]}
    assert families == {"reference", "CSG tolerance", "POV-Ray", "mesh"}
    assert (folder / "tradeoff.png").stat().st_size > 10_000
    labels = {s["label"]: s for s in data["settings"]}
    # more samples, less error against the 16x16 truth
    assert labels["fp64 8x8"]["flip"] < labels["fp64 2x2"]["flip"] < labels["fp64 1x1"]["flip"]
    # the cheapest setting is the fastest of those within the budget, read back from the data
    within = [x for x in data["settings"] if x.get("flip") is not None and x["flip"] <= 0.05]
    assert within and data["budget"]["cheapest"] == min(within, key=lambda x: x["seconds"])["label"]
    out = capsys.readouterr().out
    assert "cheapest within flip 0.05" in out


def test_pareto_front_and_cheapest():
    setting = tradeoff.Setting
    pts = [
        setting("a", "slow good", 2.0, 0.999, 0.01, 0.0),
        setting("a", "fast bad", 0.1, 0.9, 0.1, 0.0),
        setting("a", "slow bad", 3.0, 0.8, 0.2, 0.0),
    ]
    assert [s.label for s in tradeoff.pareto(pts, "flip")] == ["fast bad", "slow good"]
    assert tradeoff.cheapest(pts, ("flip", 0.05)).label == "slow good"
    assert tradeoff.cheapest(pts, ("ssim", 0.85)).label == "fast bad"
    assert tradeoff.cheapest(pts, ("flip", 0.001)) is None


def test_stress_command_writes_plot(tmp_path, capsys):
    code = main(["stress", "goruntu2", "--size", "80x50", "--no-povray", "-o", str(tmp_path)])
    assert code == 0
    folder = tmp_path / "stress-goruntu2"
    data = json.loads((folder / "stress.json").read_text())
    # fp64 changes neither its IDs nor its colour anywhere in the sweeps (the checker left out)
    assert data["breakdown"]["fp64"] == dict.fromkeys(("scale", "translation", "scale colour", "translation colour"))
    assert data["breakdown"]["fp32"]["translation colour"] is not None  # fp32 gives out in colour too
    assert (folder / "stress.png").stat().st_size > 10_000
    assert "fp64 unchanged across the sweep: yes" in capsys.readouterr().out


@pytest.mark.parametrize("name", ["ulp_faces_m1", "ulp_faces_p4"])
def test_faces_an_ulp_apart_are_regularised_like_coincident_ones(name):
    s = scenes.read(stress.EXTREME / f"{name}.rt")
    exact = scenes.read(stress.EXTREME / "ulp_faces_m1.rt")
    r = render(s, RenderRequest(size=(160, 100), precision="fp64"))
    # the gate shows its opening: P6's front face never shows
    assert not np.any((r.ids == 2) & (r.surface == 2))
    assert np.mean(r.ids == render(exact, RenderRequest(size=(160, 100), precision="fp64")).ids) > 0.999


def test_stress_checks_every_precision_in_colour_as_well_as_ids(monkeypatch):
    """Every precision the reference ships is compared with the base fp64 render in colour
    too (issue 21): fp32 agrees in colour wherever its IDs do at unit scale, and a
    difference that leaves every ID in place (shadows left out, planted) is measured in
    colour while the ID agreement stays whole. A colour-blind study passed it."""
    s = scenes.load("goruntu2")
    monkeypatch.setitem(stress.RENDERS, "fp32 no shadows", RenderRequest(precision="fp32", faults={"no-shadows"}))
    base = stress.REFERENCE.render(s, RenderRequest(size=(160, 100), precision="fp64"))
    points = stress._measure(s, (160, 100), base, stress.edge_band(base.ids), "scale", 1.0, povray=False)
    by = {p.renderer: p for p in points}
    assert by["fp32"].colour_agreement > 0.999 and by["fp64"].colour_agreement == 1.0
    shadowless = by["fp32 no shadows"]
    assert shadowless.agreement == by["fp32"].agreement  # the IDs cannot see it
    assert shadowless.colour_agreement < stress.BREAKDOWN  # measured 0.965 on goruntu2 at 160x100
    assert stress.breakdown(points, "scale", "fp32 no shadows", colour=True) == 1.0
    assert stress.breakdown(points, "scale", "fp32 no shadows") is None


def _settings() -> list[tradeoff.Setting]:
    """Settings as a sweep gives them: two at the same place, errors of 0, timings with spread."""
    setting = tradeoff.Setting
    return [
        setting("reference", "fp32 1x1", 0.005, 0.89, 0.054, 0.0, (0.004, 0.005, 0.007)),
        setting("reference", "fp32 2x2", 0.006, 0.96, 0.028, 0.0, (0.005, 0.006, 0.008)),
        setting("CSG tolerance", "fp32 tol 0", 0.005, 0.89, 0.054, 0.0, (0.004, 0.005, 0.006)),
        setting("CSG tolerance", "fp32 tol 1e-06", 0.005, 0.89, 0.054, 0.0, (0.004, 0.005, 0.006)),
        setting("POV-Ray", "POV +A0.3 <b>", 0.7, 0.959, 0.027, 0.0, (0.65, 0.7, 0.9)),
        setting("mesh", "mesh 1 px", 0.07, None, None, 0.008, (0.06, 0.07, 0.09)),
    ]


def test_tradeoff_figure_marks_budget_choice_floor_and_spread_with_labels_apart():
    """Issue 24: the chosen setting is a marker of its own in the legend, the budget a line,
    the errors of 0 say where they are drawn, the times have bars, and no two point labels
    overlap (even for settings at the same place)."""
    from matplotlib.text import Text

    settings, budget = _settings(), ("flip", 0.03)
    best = tradeoff.cheapest(settings, budget)
    fig = tradeoff.figure(settings, "t", budget, best)
    try:
        panels, key = fig.axes[:3], fig.axes[3]
        legend = [t.get_text() for t in key.get_legend().get_texts()]
        assert f"chosen: {best.label}" in legend and "budget: flip ≤ 0.03" in legend
        assert "error 0, drawn at 1e-07" in legend
        flip_panel = panels[1]
        assert any(line.get_label() == "budget: flip ≤ 0.03" for line in flip_panel.get_lines())
        assert any("0 drawn at 1e-07" in t.get_text() for t in panels[2].texts)  # the ID panel's zeros
        fig.canvas.draw()  # places the annotations' texts
        renderer = fig.canvas.get_renderer()
        for ax in panels:
            bars = [c for c in ax.collections if c.__class__.__name__ == "LineCollection"]
            assert bars, "no time spread drawn"
            labels = [t for t in ax.texts if t.get_text().isdigit()]
            assert labels
            boxes = [Text.get_window_extent(t, renderer) for t in labels]  # the text alone, no leader line
            for i, a in enumerate(boxes):
                for b in boxes[i + 1 :]:
                    assert not a.overlaps(b), (ax.get_title(), a, b)
    finally:
        import matplotlib.pyplot as plt

        plt.close(fig)


def test_study_pages_are_templates_that_escape(tmp_path):
    """Issue 24: the stress and tradeoff pages come from Jinja2 templates (autoescaped): a
    scene's name, a setting's label and a case's name with ``<`` are text, not markup; no
    HTML is left in the studies' Python."""
    named = dataclasses.replace(scenes.load("goruntu2"), name="a<b>&c")
    best = tradeoff.write(named, (80, 50), _settings(), {}, tmp_path / "t", ("ssim", 0.95))
    page = (tmp_path / "t" / "index.html").read_text()
    assert "a&lt;b&gt;&amp;c" in page and "a<b>" not in page
    assert "POV +A0.3 &lt;b&gt;" in page and f"★ {best.label}" in page and 'class="chosen"' in page
    assert page.count("<tr") == 1 + len(_settings()) and "tradeoff.png" in page
    points = [
        stress.Point("scale", 1e-6, "fp32", 0.5, 10, 0, 0.98),
        stress.Point("translation", 1e9, "<POV>", 1.0, 0, 0),
    ]
    extremes = [{"case": "<slab>", "renderer": "fp32", "agreement": 1.0, "colour_agreement": 0.9, "nonfinite": 0}]
    stress.write(named, (80, 50), points, tmp_path / "s", extremes)
    page = (tmp_path / "s" / "index.html").read_text()
    assert "a&lt;b&gt;&amp;c" in page and "&lt;POV&gt;" in page and "&lt;slab&gt;" in page
    assert "<POV>" not in page and "<slab>" not in page
    assert '<td class="num bad">50.000 %</td>' in page  # under the breakdown, marked
    root = Path(tradeoff.__file__).parent
    for module in ("tradeoff.py", "stress.py"):
        source = (root / module).read_text()
        assert not any(tag in source for tag in ("<tr", "<td", "<p>", "<img", "<table")), module
