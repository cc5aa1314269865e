"""The two studies: speed against accuracy, and stability at the extremes."""

from __future__ import annotations

import json

import numpy as np
import pytest

import scenes
from harness import stress, tradeoff
from harness.cli import main
from reference_renderer import render
from scenes import transform
from scenes.geometry import scene_extent
from scenes.request import RenderRequest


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
