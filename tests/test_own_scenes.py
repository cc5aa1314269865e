"""The project's own scenes of csgcheck/scenes/own/ (issue 10; tests and checks were developed on
them, issue 22, so they are examples, not a validation set, which is ``make validate``): every one
compares without an unexplained flag, each limit of the other tools showing as what it is
(a predicted region, or "cannot decide here"), never as a false alarm."""

from __future__ import annotations

from pathlib import Path

import pytest

from csgcheck import scenes
from csgcheck.harness.judge.compare import compare
from csgcheck.harness.judge.flags import Diagnosis
from csgcheck.harness.renderers import povray_limits
from csgcheck.scenes.request import RenderRequest

SIZE = (320, 200)
OWN = sorted(scenes.OWN.glob("*.rt"))


def test_there_are_the_scenes_of_the_issue():
    names = {p.stem for p in OWN}
    assert {"g1_scaled_1e4", "g1_scaled_1e-4", "g1_shifted_1e7", "holes_box", "flake_flat", "flake_chain"} <= names
    assert len(names) >= 8
    assert [str(p) for p in OWN] == scenes.report_scenes()[len(scenes.bundled()) :]


#: Faults planted near every scene's features after those the explanations its clean
#: comparison uses could hide (csgcheck.harness.studies.selftest.GUARDS): a primitive's size, shadows, a box's
#: faces, the CSG, the camera.
NEARBY_FAULTS = ("sphere-larger", "no-shadows", "box-v2-v3-swap", "swap-union-intersection", "camera-shift")
#: In a scene of more primitives than :data:`LARGE`, the faults near its features that change
#: its colour only: one that moves hundreds of silhouettes (every sphere drawn larger in a
#: 602-primitive chain) costs over ten minutes of diagnosis (issue 25: the judge's cost per
#: region), where these take under a minute.
LARGE, LARGE_SCENE_FAULTS = 100, ("no-shadows", "no-ambient")
#: Faults judged per scene: the first of those lists that change its picture.
FAULTS_PER_SCENE = 2


@pytest.mark.parametrize("path", OWN, ids=[p.stem for p in OWN])
def test_own_scene_has_no_unexplained_flag(path: Path):
    """Clean, and not by explaining everything (issue 22): in the same comparison, the
    faults that the explanations it uses could hide (csgcheck.harness.studies.selftest.GUARDS), then faults
    near its features, are caught where they change the picture; the first
    :data:`FAULTS_PER_SCENE` that do are judged."""
    from csgcheck.harness.judge.flags import Verdict
    from csgcheck.harness.renderers import RenderCache
    from csgcheck.harness.studies import selftest

    scene, cache = scenes.read(path), RenderCache()
    cmp = compare(scene, RenderRequest(size=SIZE), cache=cache)
    assert not cmp.failures, cmp.failures
    assert [f.to_json() for f in cmp.unexplained] == []
    kinds = sorted({f.diagnosis for f in cmp.flags if f.verdict is Verdict.EXPLAINED}, key=lambda d: d.name)
    faults = dict.fromkeys(f for kind in kinds for f in selftest.GUARDS[kind])
    faults.update(dict.fromkeys(LARGE_SCENE_FAULTS if len(scene.primitives) > LARGE else NEARBY_FAULTS))
    rows = selftest.run(scene, list(faults), SIZE, cache=cache, enough=FAULTS_PER_SCENE, clean=cmp)
    assert sum(r.relevant for r in rows) == FAULTS_PER_SCENE
    assert [selftest.describe(r) for r in rows if not r.ok] == []
    if path.stem == "g1_scaled_1e4":
        (far,) = [p for p in cmp.predictions if p.limit is povray_limits.PovLimit.POV_MAX_DISTANCE]
        assert far.share > 0.2
    if path.stem == "g1_shifted_1e7":
        undecided = [f for f in cmp.flags if f.diagnosis is Diagnosis.CANNOT_DECIDE]
        assert undecided and {f.renderer for f in undecided} == {"scad"}
        assert all("cannot decide which surface is in front" in f.detail for f in undecided)
        # undecided is its own verdict, neither explained nor a failure (issue 22)
        assert cmp.undecided == undecided and not any(f.explained for f in undecided)
        assert cmp.status == "undecided"
    if path.stem == "g1_scaled_1e-5":
        # POV-Ray's absolute tolerances (1e-3 of a scene 6e-3 across) lose contact shadows:
        # predicted by the reference re-rendered with them, and explained only inside that
        (tol,) = [p for p in cmp.predictions if p.limit is povray_limits.PovLimit.POV_TOLERANCES]
        assert 0.001 < tol.share < 0.05
        explained = [f for f in cmp.flags if f.diagnosis == povray_limits.PovLimit.POV_TOLERANCES.value]
        assert explained and all(not (f.mask & ~tol.mask).any() for f in explained)
    if path.stem == "flake_flat":
        assert cmp.outputs["scad"].timings["passes"] == 3
        assert cmp.classification["scad"].undecided < 0.002 * SIZE[0] * SIZE[1]


def test_thesis_scale_coincident_faces_are_still_resolved_by_the_nudge():
    cmp = compare(scenes.load("goruntu1"), RenderRequest(size=SIZE), ("ref", "scad"))
    flags = [f for f in cmp.flags if f.category == "classification"]
    assert flags and all(f.diagnosis == "coincident surfaces" for f in flags)


def test_undecided_regions_are_shown_apart_and_exit_by_policy(capsys, tmp_path):
    """At a 1e7 offset OpenSCAD's float32 geometry cannot decide which of the shared faces is
    in front: `compare` shows those flags as UNDECIDED, apart from the explained ones, exits 0
    by default and 1 with --fail-undecided; the page and summary carry the verdict."""
    import json

    from csgcheck.harness.cli import main

    path = str(scenes.OWN / "g1_shifted_1e7.rt")
    args = ["compare", path, "--size", "320x200", "--renderers", "ref,scad"]
    assert main([*args, "--out", str(tmp_path / "page")]) == 0
    out = capsys.readouterr().out
    assert ": undecided" in out.splitlines()[0]
    undecided = [line for line in out.splitlines() if line.endswith("(UNDECIDED)")]
    assert undecided and all("cannot decide here" in line for line in undecided)
    assert "(UNEXPLAINED)" not in out
    summary = json.loads((tmp_path / "page" / "summary.json").read_text())
    assert {f["verdict"] for f in summary["flags"] if f["diagnosis_code"] == "CANNOT_DECIDE"} == {"undecided"}
    assert 'class="undecided"' in (tmp_path / "page" / "index.html").read_text()
    assert main([*args, "--fail-undecided"]) == 1
