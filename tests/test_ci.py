"""What CI reads (issue 24): the JUnit XML parses and carries the flags, GitHub annotations
and the job summary, a baseline that fails on a lost scene, renderer or metric and honours
per-scene tolerances, and the Dask engine's dashboard."""

from __future__ import annotations

import copy
import json
import subprocess
import urllib.request
from pathlib import Path

import pytest
from junitparser import Error, Failure, JUnitXml

from csgcheck.harness.engine.runs import scene_report
from csgcheck.harness.renderers import PovRay, Reference
from csgcheck.harness.report import baseline as bl
from csgcheck.harness.report import ci
from csgcheck.harness.report.pages import EXIT_NOT_CHECKED, write_index
from csgcheck.scenes.request import RenderRequest
from tests.conftest import run_csgcheck

ROOT = Path(__file__).resolve().parent.parent
SIZE = ["--size", "64x40"]
INFO = {"generated": "now", "tools": "test", "precision": "fp64", "device": "PoCL"}


def _csgcheck(args: list[str], env: dict[str, str] | None = None) -> subprocess.CompletedProcess:
    return run_csgcheck(args, env, timeout=400)


def _cases(path: Path) -> dict[tuple[str, str], object]:
    """The JUnit file's cases by (classname, name), parsed by junitparser."""
    return {(c.classname, c.name): c for suite in JUnitXml.fromfile(str(path)) for c in suite}


@pytest.fixture(scope="module")
def accepted(tmp_path_factory) -> Path:
    """A baseline of two scenes against POV-Ray, made by ``--update-baseline``."""
    folder = tmp_path_factory.mktemp("ci")
    path = folder / "ci" / "baseline.json"  # the folder does not exist yet: it is made
    args = ["report", "goruntu1", "goruntu2", "--renderers", "ref,pov", *SIZE, "-o", str(folder / "rep")]
    proc = _csgcheck([*args, "--baseline", str(path), "--update-baseline"])
    assert proc.returncode == 0, proc.stderr
    return path


def test_the_same_run_passes_its_baseline_and_its_junit_parses(accepted, tmp_path):
    junit = tmp_path / "junit.xml"
    args = ["report", "goruntu1", "goruntu2", "--renderers", "ref,pov", *SIZE, "-o", str(tmp_path / "rep")]
    proc = _csgcheck([*args, "--baseline", str(accepted), "--junit", str(junit)])
    assert proc.returncode == 0, proc.stdout + proc.stderr
    # a CI log (stderr is not a terminal) gets a line per finished scene
    done = [line for line in proc.stderr.splitlines() if line.startswith("report: ")]
    assert [line.split(",")[0] for line in done] == ["report: 1/2 scenes", "report: 2/2 scenes"], proc.stderr
    cases = _cases(junit)
    expected = {
        (f"csgcheck.{s}", n) for s in ("goruntu1", "goruntu2") for n in ("POV-Ray", "reference (metamorphic checks)")
    }
    assert set(cases) == expected
    assert all(c.is_passed for c in cases.values())
    # the explained flags travel with their cases (goruntu1 has coincident faces)
    assert "explained" in (cases[("csgcheck.goruntu1", "POV-Ray")].system_out or "")
    suite = next(iter(JUnitXml.fromfile(str(junit))))
    assert suite.tests == 4 and suite.failures == 0 and suite.errors == 0


def test_a_lost_scene_fails_the_baseline(accepted, tmp_path):
    junit = tmp_path / "junit.xml"
    args = ["report", "goruntu2", "--renderers", "ref,pov", *SIZE, "-o", str(tmp_path / "rep")]
    proc = _csgcheck([*args, "--baseline", str(accepted), "--junit", str(junit)])
    assert proc.returncode == 1, proc.stdout + proc.stderr
    assert "regression: goruntu1: in the baseline but not in this run" in proc.stdout
    lost = _cases(junit)[("csgcheck.goruntu1", "baseline")]
    assert isinstance(lost.result[0], Failure) and "not in this run" in lost.result[0].text
    summary = json.loads((tmp_path / "rep" / "summary.json").read_text())
    assert [c["kind"] for c in summary["changes"]] == ["lost scene"]


def test_a_lost_renderer_fails_the_baseline(accepted, tmp_path):
    junit = tmp_path / "junit.xml"
    args = ["report", "goruntu1", "goruntu2", "--renderers", "ref", *SIZE, "-o", str(tmp_path / "rep")]
    proc = _csgcheck([*args, "--baseline", str(accepted), "--junit", str(junit)])
    assert proc.returncode == 1, proc.stdout + proc.stderr
    for scene in ("goruntu1", "goruntu2"):
        assert f"regression: {scene}: POV-Ray is in the baseline, not run now" in proc.stdout
        case = _cases(junit)[(f"csgcheck.{scene}", "pov")]
        assert isinstance(case.result[0], Failure)


def test_a_changed_size_fails_the_baseline(accepted, tmp_path):
    args = ["report", "goruntu1", "goruntu2", "--renderers", "ref,pov", "--size", "80x50", "-o", str(tmp_path / "r")]
    proc = _csgcheck([*args, "--baseline", str(accepted)])
    assert proc.returncode == 1 and "size 64x40 in the baseline, 80x50 now" in proc.stdout


def test_a_planted_fault_is_a_failed_case_carrying_its_flags(tmp_path):
    """The JUnit failure names each unexplained flag: its key, pixels, box and diagnosis."""
    request = RenderRequest(size=(64, 40), faults=frozenset({"no-shadows"}))
    summary = scene_report("goruntu2", tmp_path / "g2", request, [Reference(), PovRay()], with_metamorphic=False)
    result = write_index(tmp_path, [summary], INFO)
    assert result.exit_code == 1
    doc = JUnitXml.fromstring(ci.junit_xml(result.summary, result.changes))
    (case,) = [c for suite in doc for c in suite]
    assert (case.classname, case.name) == ("csgcheck.goruntu2", "POV-Ray")
    failure = case.result[0]
    assert isinstance(failure, Failure)
    flags = [f for f in summary["flags"] if f["verdict"] == "unexplained"]
    assert flags and all(f["key"] in failure.text and f["diagnosis"] in failure.text for f in flags)
    lines = ci.annotations(result.summary, result.changes)
    # on the flagged primitive's block: P10 (the ground) starts at line 75 of goruntu2.rt
    assert lines and all(
        line.startswith("::error file=csgcheck/scenes/goruntu2.rt,line=75,col=1,title=") for line in lines
    )


def test_a_failed_renderer_is_an_error_case(tmp_path):
    fake = tmp_path / "povray"
    fake.write_text(
        "#!/bin/sh\n[ \"$1\" = --version ] && { echo 'POV-Ray 3.7.0.10'; exit 0; }\necho boom >&2\nexit 7\n"
    )
    fake.chmod(0o755)
    junit = tmp_path / "junit.xml"
    args = ["report", "goruntu2", "--renderers", "ref,pov", *SIZE, "-o", str(tmp_path / "rep"), "--junit", str(junit)]
    proc = _csgcheck(args, {"CSGCHECK_POVRAY": str(fake)})
    assert proc.returncode == 3, proc.stdout + proc.stderr
    case = _cases(junit)[("csgcheck.goruntu2", "POV-Ray")]
    assert isinstance(case.result[0], Error) and "boom" in case.result[0].text


def test_github_actions_gets_annotations_and_a_job_summary(accepted, tmp_path):
    summary_md = tmp_path / "step-summary.md"
    summary_md.write_text("earlier step\n")
    args = ["report", "goruntu2", "--renderers", "ref,pov", *SIZE, "-o", str(tmp_path / "rep")]
    env = {"GITHUB_ACTIONS": "true", "GITHUB_STEP_SUMMARY": str(summary_md)}
    proc = _csgcheck([*args, "--baseline", str(accepted)], env)
    assert proc.returncode == 1
    errors = [line for line in proc.stdout.splitlines() if line.startswith("::error ")]
    assert errors == [
        "::error title=csgcheck goruntu1 / baseline::goruntu1: in the baseline but not in this run "
        "(run it; or, its file gone, accept its removal with --update-baseline)"
    ]
    text = summary_md.read_text()
    assert text.startswith("earlier step\n## csgcheck report: fail (exit 1)")  # appended, not replaced
    assert "| goruntu2 | explained |" in text and "### Problems (1)" in text


def test_workflow_commands_escape_what_github_would_misread():
    line = ci.command("error", "50% off\nnext, line", "a:b,c", "dir/x,y.rt")
    # a newline is shown as \n (log_text.printable), as in every other line csgcheck prints
    assert line == "::error file=dir/x%2Cy.rt,title=a%3Ab%2Cc::50%25 off\\nnext, line"
    many = ci._capped([f"::error::{k}" for k in range(25)], "error")
    assert len(many) == ci.MAX_ANNOTATIONS and "16 more" in many[-1]


# ------------------------------------------------------------------ the baseline's rules
def _summary(agreement=0.99, ssim=0.95, flip=0.05, flags=(), metamorphic=True) -> dict:
    scene = {
        "scene": "s",
        "size": [64, 40],
        "precision": "fp64",
        "status": "agree",
        "renderers": {"ref": {"label": "reference"}, "pov": {"label": "POV-Ray"}, "mine": {"label": "mine"}},
        "failures": {},
        "classification": {"pov": {"agreement": agreement}, "mine": {"agreement": 0.98}},
        "shading": {"pov": {"ssim": ssim, "flip": flip}},
        "flags": list(flags),
        "metamorphic": [{"name": "m", "ok": True, "agreement": 1.0, "outside_band": 0}] if metamorphic else None,
    }
    return {"scenes": [scene]}


def _kinds(now: dict, base: dict) -> list[tuple[str, str]]:
    return [(c.kind.value, c.severity.value) for c in bl.changes(now, base)]


def test_a_drop_within_tolerance_is_a_warning_and_a_scene_tolerance_tightens_it():
    base = _summary()
    just_under = _summary(agreement=0.99 - 0.9e-3)
    assert _kinds(just_under, base) == [("metric drift", "warning")]
    assert bl.regressions(just_under, base) == []
    strict = {**base, "tolerances": {"scenes": {"s": {"agreement": 0}}}}
    assert bl.baseline_error(strict) is None
    assert _kinds(just_under, strict) == [("metric worse", "regression")]
    loose = {**base, "tolerances": {"ssim": 0.5}}
    assert _kinds(_summary(ssim=0.6), loose) == [("metric drift", "warning")]
    assert _kinds(_summary(flip=0.2), base) == [("metric worse", "regression")]  # FLIP: higher is worse
    assert _kinds(_summary(agreement=1.0, ssim=1.0, flip=0.0), base) == []  # better is no change


def test_lost_metrics_and_new_flags_are_regressions():
    base = _summary()
    no_shading = copy.deepcopy(base)
    no_shading["scenes"][0]["shading"] = {}
    assert _kinds(no_shading, base) == [("lost metric", "regression")] * 2  # SSIM and FLIP
    no_meta = _summary(metamorphic=False)
    assert _kinds(no_meta, base) == [("lost metric", "regression")]
    no_mine = copy.deepcopy(base)
    del no_mine["scenes"][0]["renderers"]["mine"], no_mine["scenes"][0]["classification"]["mine"]
    assert _kinds(no_mine, base) == [("lost renderer", "regression")]
    flag = {"key": "pov/classification/x", "area": 9, "diagnosis": "unexplained", "renderer": "pov"}
    assert _kinds(_summary(flags=[flag]), base) == [("new flag", "regression")]


def test_update_keeps_the_tolerances_and_bad_tolerances_are_refused():
    old = {**_summary(), "tolerances": {"agreement": 0.01, "scenes": {"s": {"flip": 0}}}}
    assert bl.updated({**_summary(), "changes": []}, old).baseline["tolerances"] == old["tolerances"]
    for wrong, says in (
        ({"agreement": -1}, "expected a finite number >= 0"),
        ({"agreemnt": 0.1}, "is not a tolerance"),
        ({"scenes": {"s": {"ssim": "x"}}}, "tolerances.scenes.s.ssim"),
        ({"scenes": []}, "tolerances.scenes is list"),
    ):
        assert says in bl.baseline_error({**_summary(), "tolerances": wrong})


# ------------------------------------------------------------------ the engine
def test_the_engine_serves_its_dashboard_and_cleans_up(capsys):
    from csgcheck.harness.engine.cluster import engine

    with engine(None, 1) as eng:
        assert eng.workers == 1
        link = eng.dashboard
        with urllib.request.urlopen(link, timeout=30) as page:
            assert page.status == 200 and b"Dask" in page.read()
        scratch = Path(eng.scratch)
        assert scratch.is_dir()
    assert f"csgcheck: Dask dashboard: {link}" in capsys.readouterr().err
    assert not scratch.exists()


def test_the_ci_example_runs_commands_csgcheck_takes():
    """The workflow a user copies (examples/ci/github-actions.yml) is valid YAML, and each
    csgcheck command in it, the update in its comments too, parses."""
    import shlex

    import yaml

    from csgcheck.harness.cli import build_parser

    text = (ROOT / "examples" / "ci" / "github-actions.yml").read_text()
    steps = yaml.safe_load(text)["jobs"]["csgcheck"]["steps"]
    commands = [line for s in steps for line in str(s.get("run", "")).splitlines() if line.startswith("csgcheck ")]
    commands += [
        line.split("#", 1)[1].strip() for line in text.splitlines() if line.strip().startswith("#   csgcheck ")
    ]
    assert len(commands) == 2
    for command in commands:
        args = build_parser().parse_args(shlex.split(command)[1:])
        assert args.baseline == "ci/baseline.json"


def test_progress_in_a_log_is_plain_lines_at_most_every_so_often():
    import io

    from csgcheck.harness.report.progress import Progress

    log = io.StringIO()
    p = Progress(5, "fuzz", "scene", every=3600, stream=log)
    for k in range(5):
        p.advance(note=f"scene {k}")
    p.close()
    assert log.getvalue().splitlines()[0].startswith("fuzz: 5/5 scenes, scene 4 [")  # only the last: the rest too soon
    assert "\r" not in log.getvalue()
    log = io.StringIO()
    p = Progress(None, "report", "scene", stream=log)
    p.advance(2, "a")
    assert log.getvalue().startswith("report: 2 scenes, a [")


def test_report_runs_on_a_running_dask_cluster(tmp_path, capsys):
    """``report --scheduler``: the scenes as tasks of someone else's cluster, the same summary."""
    from dask.distributed import LocalCluster

    from csgcheck.harness.cli import main

    with LocalCluster(n_workers=1, threads_per_worker=1, processes=True, dashboard_address=None) as cluster:
        args = ["report", "goruntu2", "goruntu3", "--renderers", "ref", *SIZE, "-o", str(tmp_path / "rep")]
        assert main([*args, "--scheduler", cluster.scheduler_address]) == EXIT_NOT_CHECKED  # the reference alone
    summary = json.loads((tmp_path / "rep" / "summary.json").read_text())
    assert [s["scene"] for s in summary["scenes"]] == ["goruntu2", "goruntu3"]  # the order asked for
    assert "report: 2/2 scenes" in capsys.readouterr().err


def test_a_scene_change_of_a_reference_only_run_still_fails_a_case():
    """A changed size with no renderer beside the reference: the change is a case of its own."""
    base = _summary()
    for r in ("pov", "mine"):
        del base["scenes"][0]["renderers"][r]
    base["scenes"][0]["classification"], base["scenes"][0]["shading"] = {}, {}
    now = copy.deepcopy(base)
    now["scenes"][0]["size"] = [80, 50]
    found = bl.changes(now, base)
    assert [c.kind for c in found] == [bl.ChangeKind.REQUEST]
    cases = [o for o in ci.outcomes(now, found) if o.failed]
    assert [(o.renderer, o.messages) for o in cases] == [("baseline", (found[0].message,))]
