"""The harness: clean renders have no unexplained flag, the thesis scenes' coincident faces
are diagnosed, every planted fault is caught in the right category, and the report is
written, viewable and honest about failing tools and regressions."""

from __future__ import annotations

import json
import os
import re
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from csgcheck import scenes
from csgcheck.harness.cli import main
from csgcheck.harness.judge.compare import compare
from csgcheck.harness.judge.flags import Category, Diagnosis, Flag, Kind
from csgcheck.harness.renderers import Reference, RenderCache
from csgcheck.harness.studies import metamorphic, selftest
from csgcheck.reference_renderer import render
from csgcheck.reference_renderer.faults import SELF_TEST_FAULTS
from csgcheck.scenes.request import RenderRequest

SIZE = (320, 200)


@pytest.fixture(scope="module")
def outside():
    return {n: RenderCache() for n in scenes.bundled()}


@pytest.fixture(scope="module")
def clean(outside):
    return {n: compare(scenes.load(n), RenderRequest(size=SIZE), cache=outside[n]) for n in scenes.bundled()}


def test_there_are_twelve_planted_faults():
    assert len(SELF_TEST_FAULTS) == 12


@pytest.mark.parametrize("name", scenes.bundled())
def test_clean_renderer_has_no_unexplained_flag(clean, name):
    cmp = clean[name]
    assert not cmp.failures
    assert [f.to_json() for f in cmp.unexplained] == []
    assert cmp.status in ("agree", "explained")


def test_scene1_p6_in_p9_is_flagged_as_coincident_surfaces(clean):
    flags = [f for f in clean["goruntu1"].flags if f.category == "classification" and f.renderer == "pov"]
    assert flags and all(f.diagnosis == "coincident surfaces" and f.explained for f in flags)
    assert "P6 and P9 coincide" in flags[0].detail
    assert any("P6" in s["reference"] or "P6" in s["other"] for s in flags[0].sides)


def test_scene3_shared_faces_are_flagged_as_coincident_surfaces(clean):
    flags = [f for f in clean["goruntu3"].flags if f.category == "classification"]
    assert flags and all(f.diagnosis == "coincident surfaces" for f in flags)
    pairs = " ".join(f.detail for f in flags)
    for box in ("P1", "P4", "P5"):  # each shares y = -70 and y = 230 with the block P3
        assert re.search(rf"\b(P3 and {box}|{box} and P3)\b", pairs), box


def test_scenes_without_coincident_faces_have_no_classification_flag(clean):
    for name in ("goruntu2", "features"):
        assert [f for f in clean[name].flags if f.category == "classification"] == []


def test_specular_cut_is_the_explained_shading_flag(clean):
    for name in ("goruntu1", "goruntu2", "goruntu3"):
        shading = [f for f in clean[name].flags if f.category == "shading"]
        assert any(f.diagnosis == "specular cut" for f in shading)


@pytest.mark.parametrize("name", scenes.bundled())
def test_planted_faults_are_caught_wherever_they_change_the_picture(outside, name):
    """Each of the twelve faults planted in each bundled scene (csgcheck/harness/studies/selftest.py)."""
    rows = selftest.run(scenes.load(name), SELF_TEST_FAULTS, SIZE, cache=outside[name])
    assert [r.fault for r in rows] == list(SELF_TEST_FAULTS)
    assert [selftest.describe(r) for r in rows if not r.ok] == []
    # most faults show in every thesis scene: the test is not passing by seeing nothing
    assert sum(r.relevant for r in rows) >= 9


def test_every_planted_fault_changes_some_bundled_scene():
    clean = {n: render(scenes.load(n), RenderRequest(size=SIZE, precision="fp64")) for n in scenes.bundled()}
    for fault in SELF_TEST_FAULTS:
        changed = [
            selftest.changed_pixels(
                clean[n], Reference().render(scenes.load(n), RenderRequest(size=SIZE, precision="fp64", faults=[fault]))
            )
            for n in scenes.bundled()
        ]
        assert max(changed) >= 3, (fault, changed)


def test_selftest_command(capsys):
    assert main(["selftest", "goruntu2", "--faults", "no-shadows,checker-parity", "--size", "160x100"]) == 0
    out = capsys.readouterr().out
    assert "2 of 2 planted faults caught" in out and out.count("caught (shading)") == 2
    assert main(["selftest", "goruntu2", "--faults", "no-such-fault"]) == 2
    assert "expected a comma-separated list of" in capsys.readouterr().err


def test_selftest_takes_renderers_and_occt_witnesses_shadows_at_any_scale(capsys):
    """``selftest --renderers``: in a scene 1e7 across POV-Ray loses the shadows to its
    absolute tolerances, so the reference without them agrees with it (missed, exit 1);
    with OpenCASCADE's exact shadows among the renderers the fault is caught (exit 0)."""
    case = str(Path(__file__).resolve().parent / "fuzz_cases" / "pov_huge_scene_rescaled.rt")
    args = ["selftest", case, "--faults", "no-shadows", "--size", "96x60", "--renderers"]
    assert main([*args, "ref,pov"]) == 1
    assert "MISSED" in capsys.readouterr().out
    assert main([*args, "ref,pov,occt"]) == 0
    assert "1 of 1 planted faults caught" in capsys.readouterr().out


def test_metamorphic_checks_pass_and_have_teeth():
    s = scenes.load("goruntu2")
    results = metamorphic.check(s, RenderRequest(size=(160, 100)))
    assert {r.name for r in results} == set(metamorphic.TRANSFORMS)
    assert all(r.ok for r in results), metamorphic.describe(results)
    # moving the scene without its eye is not an invariant: it must be caught
    moved = metamorphic.move(s).scene
    import dataclasses

    broken = metamorphic.Transformed(dataclasses.replace(moved, observer=s.observer), list(range(len(s.primitives))))
    saved = dict(metamorphic.TRANSFORMS)
    try:
        metamorphic.TRANSFORMS.clear()
        metamorphic.TRANSFORMS["broken"] = lambda _: broken
        (bad,) = metamorphic.check(s, RenderRequest(size=(160, 100)))
    finally:
        metamorphic.TRANSFORMS.clear()
        metamorphic.TRANSFORMS.update(saved)
    assert not bad.ok and bad.outside_band > 1000


def test_metamorphic_command(capsys):
    assert main(["metamorphic", "goruntu2", "--size", "160x100"]) == 0
    out = capsys.readouterr().out
    assert out.count("agrees") == len(metamorphic.TRANSFORMS)


def test_compare_command(tmp_path, capsys):
    assert main(["compare", "goruntu1", "--out", str(tmp_path / "g1"), "--json"]) == 0
    data = json.loads(capsys.readouterr().out)
    assert data["status"] == "explained"
    assert {"pov", "mesh", "scad"} == set(data["classification"])
    assert any(f["diagnosis"] == "coincident surfaces" for f in data["flags"])
    assert (tmp_path / "g1" / "index.html").is_file() and (tmp_path / "g1" / "pov_iddiff.png").is_file()
    assert main(["compare", "goruntu2", "--renderers", "ref,mesh"]) == 0
    assert "ID agreement" in capsys.readouterr().out
    assert main(["compare", "goruntu2", "--renderers", "ref,nope"]) == 2


def _report(args, env=None, cwd=None) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "csgcheck", "report", *args],
        capture_output=True,
        text=True,
        timeout=600,
        env={**os.environ, **(env or {})},
        cwd=cwd,
    )


def _chromium(url: str, *args: str) -> subprocess.CompletedProcess:
    exe = shutil.which("chromium")
    assert exe, "Debian package chromium is needed (make setup installs it)"
    flags = [
        "--headless=new",
        "--no-sandbox",
        "--disable-gpu",
        "--disable-quic",
        "--no-first-run",
        "--disable-background-networking",
        "--disable-component-update",
        "--disable-sync",
        "--hide-scrollbars",
        "--window-size=1300,1800",
        "--virtual-time-budget=5000",
    ]
    return subprocess.run([exe, *flags, *args, url], capture_output=True, text=True, timeout=120)


def test_report_opens_in_chromium_with_every_image(tmp_path):
    out = tmp_path / "rep"
    proc = _report(["goruntu1", "goruntu2", "-o", str(out), "--jobs", "2"])
    assert proc.returncode == 0, proc.stdout + proc.stderr
    summary = json.loads((out / "summary.json").read_text())
    assert [s["scene"] for s in summary["scenes"]] == ["goruntu1", "goruntu2"] and summary["exit_code"] == 0
    for page in (out / "index.html", out / "goruntu1" / "index.html"):
        prof, shot = tmp_path / f"profile-{page.parent.name}", tmp_path / f"{page.parent.name}.png"
        # one Chromium run both dumps the DOM and takes the screenshot (headless handles each
        # command it is given, after the same virtual time budget): one start less per page
        dom = _chromium(page.as_uri(), f"--user-data-dir={prof}", "--dump-dom", f"--screenshot={shot}").stdout
        n = int(re.search(r'data-images="(\d+)"', dom).group(1))
        assert n >= 2 and 'data-broken-images="0"' in dom, page
        img = np.asarray(Image.open(shot).convert("RGB"))
        assert img.shape[0] > 500 and len(np.unique(img.reshape(-1, 3), axis=0)) > 50
    page = (out / "goruntu1" / "index.html").read_text()
    assert "coincident surfaces" in page and "specular cut" in page


def test_baseline_regressions_fail_the_run(tmp_path):
    out, base = tmp_path / "rep", tmp_path / "baseline.json"
    args = ["goruntu2", "-o", str(out), "--size", "160x100", "--renderers", "ref,pov,mesh"]
    assert _report([*args, "--baseline", str(base), "--update-baseline"]).returncode == 0
    assert _report([*args, "--baseline", str(base)]).returncode == 0
    data = json.loads(base.read_text())
    data["scenes"][0]["classification"]["mesh"]["agreement"] = 1.0 + 0.01  # pretend it used to be better
    data["scenes"][0]["flags"] = []  # and had no flags
    base.write_text(json.dumps(data))
    proc = _report([*args, "--baseline", str(base)])
    assert proc.returncode == 1
    assert "ID agreement with mesh" in proc.stdout and "new flag pov/shading/SPECULAR_CUT/" in proc.stdout
    assert "Regressions against the baseline" in (out / "index.html").read_text()
    assert _report([*args, "--baseline", str(tmp_path / "missing.json")]).returncode == 2


@pytest.mark.parametrize("failure", ["missing", "crashing", "hanging", "blank"])
def test_failing_tools_still_yield_the_report(tmp_path, failure):
    fake = tmp_path / "tool.sh"
    body = {
        "missing": None,
        "crashing": "#!/bin/sh\necho 'Segmentation fault' >&2\nexit 139\n",
        "hanging": "#!/bin/sh\nsleep 60\n",
        "blank": None,
    }[failure]
    env = {"CSGCHECK_TOOL_TIMEOUT": "3"}
    if failure == "missing":
        env["CSGCHECK_POVRAY"] = str(tmp_path / "no-povray")
    elif failure == "blank":
        # an OpenSCAD that "succeeds" with a one-colour picture
        blank = tmp_path / "blank.png"
        Image.new("RGB", (160, 100), (255, 255, 229)).save(blank)
        fake.write_text(f'#!/bin/sh\nout="$2"\ncp {blank} "$out"\nexit 0\n')
        fake.chmod(0o755)
        env["CSGCHECK_OPENSCAD"] = str(fake)
    else:
        fake.write_text(body)
        fake.chmod(0o755)
        env["CSGCHECK_POVRAY"] = str(fake)
    out = tmp_path / "rep"
    proc = _report(["goruntu2", "-o", str(out), "--size", "160x100"], env=env)
    assert proc.returncode == 3, proc.stdout + proc.stderr
    summary = json.loads((out / "summary.json").read_text())
    (scene,) = summary["scenes"]
    tool = "scad" if failure == "blank" else "pov"
    assert tool in scene["failures"]
    want = {
        "missing": "Debian package povray",
        "crashing": "exit code 139",
        "hanging": "timed out",
        "blank": "blank image",
    }
    assert want[failure] in scene["failures"][tool]
    assert "Renderers that failed" in (out / "goruntu2" / "index.html").read_text()
    assert "mesh" in scene["classification"]  # the others still ran


def test_bad_scene_is_a_usage_error_and_writes_nothing(tmp_path):
    out = tmp_path / "rep"
    bad = Path(__file__).parent / "malformed" / "negative_radius.rt"
    proc = _report([str(bad), "-o", str(out)])
    assert proc.returncode == 2 and "Traceback" not in proc.stderr
    assert "RADIUS: found '-90'" in proc.stderr and not out.exists()


def test_a_flags_baseline_key_is_its_diagnosis_code_not_its_wording():
    side = [{"reference": "P1 (sphere)", "other": "P1 (sphere)", "renderer": "POV-Ray", "pixels": 5}]
    flag = Flag(Category.SHADING, "pov", Kind.REGION, 5, (0, 0, 2, 2), side, Diagnosis.TERM, term="shadows")
    assert flag.key() == "pov/shading/TERM:shadows/P1 (sphere)|P1 (sphere)"
    assert flag.to_json()["diagnosis"] == "shadows term" and flag.to_json()["diagnosis_code"] == "TERM"
    coincident = Flag("classification", "scad", "region", 5, (0, 0, 2, 2), side, Diagnosis.COINCIDENT_SURFACES)
    assert coincident.key() == "scad/classification/COINCIDENT_SURFACES/P1 (sphere)|P1 (sphere)"
    assert coincident.category is Category.CLASSIFICATION and coincident.kind is Kind.REGION


def test_every_kind_of_explanation_names_the_faults_it_could_hide():
    """The self-test's table (issue 22): every diagnosis that explains a flag, and no other,
    has planted faults of the kind it could hide, each a fault the self-test plants."""
    deciding = set(Diagnosis) - {
        Diagnosis.UNEXPLAINED,
        Diagnosis.CANNOT_DECIDE,
        Diagnosis.TERM,
        Diagnosis.TERM_REGION,
        Diagnosis.TERM_SCALE,
        Diagnosis.LIKELY_REFERENCE_BUG,  # never explained (judge/cross.py)
        Diagnosis.CONTRADICTED,  # an explanation taken back (judge/cross.py)
    }
    assert set(selftest.GUARDS) == deciding
    for faults in selftest.GUARDS.values():
        assert faults and set(faults) <= set(selftest.ALL_FAULTS)


def test_a_guard_is_missed_where_its_fault_shows_and_passes():
    """guards() reads the rows: a fault that shows on a scene and is not caught there is a
    miss of the kind that could hide it, whether or not the kind is in use there."""
    row = selftest.Row("s", "no-offset", 40, 0.0, (), 0.0, ("coincident surfaces in shadow rays",))
    (guard,) = [g for g in selftest.guards([row]) if g.fault == "no-offset"]
    assert guard.in_use == ("s",) and guard.shown == ("s",) and not guard.ok
    assert "MISSED in s" in selftest.describe_guard(guard)
    caught = selftest.Row("s", "no-offset", 40, 0.0, ("shading",), 0.0)
    (guard,) = [g for g in selftest.guards([caught]) if g.fault == "no-offset"]
    assert guard.ok and guard.in_use == () and "caught in 1 of 1" in selftest.describe_guard(guard)


def test_shadow_and_reflection_edges_moved_a_pixel_or_two_are_caught():
    """The edge-moving faults (issue 22) in the mirror corridor, whose shadows and
    reflections lie on the light-path band: each changes the picture only along those edges,
    which an explanation by position alone hid; each must be flagged unexplained."""
    from csgcheck.reference_renderer.faults import EDGE_FAULTS

    scene = scenes.read(scenes.OWN / "mirror_corridor.rt")
    rows = selftest.run(scene, EDGE_FAULTS, SIZE, renderers=["ref", "pov"])
    assert [selftest.describe(r) for r in rows if not (r.relevant and r.caught)] == []
    table = selftest.guards(rows)
    # the kinds that could hide these faults: the light-path edge, and Mitsuba's shadow
    # terminator (selftest.GUARDS, issue 42), which guards the same shadow-edge faults
    assert {g.kind for g in table} == {Diagnosis.LIGHT_PATH_EDGE, Diagnosis.SHADOW_TERMINATOR}
    assert all(g.ok for g in table)
