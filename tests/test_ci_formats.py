"""What a CI maintainer's first week found (issue 41, points 4 and 6): one count of problems
in the console, JUnit, the annotations and the job summary (a flag new since the baseline and
unexplained is one problem; a renderer new since the baseline is one warning); JUnit valid
against the Jenkins xUnit plugin's schema; annotations on the flagged primitive's line with
paths GitHub maps; a job summary that lists the problems and why a renderer failed with no
baseline; and an example workflow that caches, installs the lock and publishes the JUnit."""

from __future__ import annotations

import os
import re
import shutil
import subprocess
import sys
from pathlib import Path

import pytest
import xmlschema
import yaml
from junitparser import Failure, JUnitXml

from csgcheck.harness.report import baseline as bl
from csgcheck.harness.report import ci
from tests.conftest import run_csgcheck

ROOT = Path(__file__).resolve().parent.parent
#: the Jenkins xUnit plugin's JUnit schema, vendored (its header says from where)
SCHEMA = Path(__file__).parent / "schemas" / "junit-10.xsd"
WORKFLOW = ROOT / "examples" / "ci" / "github-actions.yml"
SIZE = ["--size", "64x40"]
#: csgcheck's own reference renderer as a renderer under test (tools/self-renderer.toml's command)
MINE = "mine:linear=csgcheck render {scene} --size {width}x{height} -o {out}/colour.png --16bit --ids {out}/ids.png"


def _csgcheck(args: list[str], env: dict[str, str] | None = None) -> subprocess.CompletedProcess:
    path = f"{Path(sys.executable).parent}{os.pathsep}{os.environ.get('PATH', '')}"  # `csgcheck` for MINE
    return run_csgcheck(args, {"PATH": path, **(env or {})})


# ------------------------------------------------------------------ point 4: one count
@pytest.fixture(scope="module")
def faulty_run(tmp_path_factory) -> dict[str, object]:
    """goruntu2 against a baseline where ``mine`` agreed, ``mine`` now missing its shadows (a
    planted fault): its unexplained shadows flag is new since the baseline too."""
    folder = tmp_path_factory.mktemp("count")
    base = folder / "baseline.json"
    common = ["report", "goruntu2", "--renderers", "ref,mine", *SIZE]
    made = _csgcheck(
        [*common, "--renderer", MINE, "-o", str(folder / "r0"), "--baseline", str(base), "--update-baseline"]
    )
    assert made.returncode == 0, made.stdout + made.stderr
    summary_md = folder / "summary.md"
    summary_md.write_text("")
    env = {"GITHUB_ACTIONS": "true", "GITHUB_STEP_SUMMARY": str(summary_md), "GITHUB_WORKSPACE": str(ROOT)}
    junit = folder / "junit.xml"
    faulty = f"{MINE} --fault no-shadows"
    args = [*common, "--renderer", faulty, "-o", str(folder / "r1"), "--baseline", str(base), "--junit", str(junit)]
    proc = _csgcheck(args, env)
    assert proc.returncode == 1, proc.stdout + proc.stderr
    return {"proc": proc, "junit": junit, "summary": summary_md.read_text()}


def test_an_unexplained_flag_new_since_the_baseline_is_one_problem_everywhere(faulty_run):
    proc, junit = faulty_run["proc"], faulty_run["junit"]
    (case,) = [c for s in JUnitXml.fromfile(str(junit)) for c in s if c.name == "mine"]
    failure = case.result[0]
    assert isinstance(failure, Failure)
    problems = failure.text.splitlines()
    n = int(failure.message.split(" ", 1)[0])
    assert n == len(problems)
    # the shadows flag: one problem that says both facts, no "new flag" problem beside it
    shadows = [p for p in problems if "TERM:shadows" in p]
    assert len(shadows) == 1, problems
    assert shadows[0].startswith("unexplained ") and shadows[0].endswith("; new since the baseline")
    # the console, the annotations and the job summary count the same problems
    assert f"report: {n} problem(s) (1 unexplained flag(s), 1 of them new since the baseline;" in proc.stdout
    errors = [line for line in proc.stdout.splitlines() if line.startswith("::error ")]
    assert len(errors) == n, errors
    assert f"exit 1), {n} problem(s)" in faulty_run["summary"]
    assert f"### Problems ({n})" in faulty_run["summary"]
    # the console's change line for that flag says it is one problem
    assert re.search(r"regression: goruntu2: new flag mine/shading/TERM:shadows\S* .*one problem\)", proc.stdout)


def test_annotations_point_at_the_flagged_primitive_in_the_workspace(faulty_run):
    errors = [line for line in faulty_run["proc"].stdout.splitlines() if line.startswith("::error ")]
    (shadows,) = [line for line in errors if "TERM%3Ashadows" in line or "TERM:shadows" in line]
    # P10, the ground, whose block starts at line 75 column 1 of goruntu2.rt
    assert shadows.startswith("::error file=csgcheck/scenes/goruntu2.rt,line=75,col=1,title=csgcheck goruntu2 / mine::")


def test_a_renderer_new_since_the_baseline_is_one_warning_not_a_regression_per_flag():
    scene = {
        "scene": "s",
        "renderers": {"ref": {"label": "reference"}, "pov": {"label": "POV-Ray"}},
        "classification": {"pov": {"agreement": 0.99}},
        "failures": {},
        "flags": [],
        "status": "explained",
    }
    base = {"scenes": [scene]}
    flag = {"key": "mine/shading/TERM:shadows/P1|P1", "area": 9, "diagnosis": "shadows term", "renderer": "mine"}
    unexplained = {**flag, "key": "mine/classification/UNEXPLAINED/P2|P2", "verdict": "unexplained"}
    now_scene = {
        **scene,
        "renderers": {**scene["renderers"], "mine": {"label": "mine"}},
        "classification": {**scene["classification"], "mine": {"agreement": 0.9}},
        "flags": [{**flag, "verdict": "explained"}, unexplained],
    }
    found = bl.changes({"scenes": [now_scene]}, base)
    assert [(c.kind.value, c.severity.value) for c in found] == [("new renderer", "warning")]
    box = {"box": [0, 0, 1, 1], "category": "shading", "sides": []}
    now = {"scenes": [{**now_scene, "flags": [{**f, **box} for f in now_scene["flags"]]}]}
    outs = ci.outcomes(now, found)
    (mine,) = [o for o in outs if o.renderer == "mine"]
    # its unexplained flag fails as a flag (not as new); the explained one is a note
    assert len(mine.problems) == 1 and mine.problems[0].message.startswith("unexplained ")
    assert "new since the baseline" in mine.warnings[0].message
    assert str(ci.count(outs)).startswith("1 problem(s) (1 unexplained flag(s))")


def test_a_renderer_that_newly_failed_is_one_error_not_two():
    scene = {"scene": "s", "renderers": {"pov": {"label": "POV-Ray"}}, "failures": {}, "flags": [], "status": "agree"}
    now_scene = {**scene, "failures": {"pov": "pov failed on s: exit 7\nboom"}, "status": "renderer failed"}
    found = bl.changes({"scenes": [now_scene]}, {"scenes": [scene]})
    assert [c.kind for c in found] == [bl.ChangeKind.FAILED]
    now = {"scenes": [{**now_scene, "classification": {}}]}
    errors = ci.annotations(now, found)
    assert len(errors) == 1 and "POV-Ray failed (new since the baseline): pov failed on s: exit 7" in errors[0]
    assert ci.count(ci.outcomes(now, found)).total == 1


# ------------------------------------------------------------------ point 6: the formats
def _summary_of_every_kind() -> dict:
    """A run with a failed case, an error, a skipped case and a passed one."""
    flag = {
        "key": "pov/classification/UNEXPLAINED/P1 (sphere)|P2 (box)",
        "renderer": "pov",
        "verdict": "unexplained",
        "category": "classification",
        "area": 12,
        "box": [1, 2, 3, 4],
        "sides": [{"reference": "P1 (sphere)", "other": "P2 (box)", "pixels": 12}],
        "diagnosis": "unexplained",
    }
    return {
        "generated": "2026-12-25 10:00 UTC",
        "tools": "POV-Ray 3.7",
        "exit_code": 1,
        "scenes": [
            {
                "scene": "a",
                "status": "unexplained",
                "renderers": {"pov": {"label": "POV-Ray"}, "scad": {"label": "OpenSCAD"}, "mine": {"label": "mine"}},
                "classification": {"pov": {"agreement": 0.97}, "mine": {"agreement": 1.0}},
                "failures": {"scad": "scad failed on a: exit 1\nstderr:\nERROR: Parser error in line 3"},
                "not_checked": {"renderers": {"mine": "compared 2 % of the model"}},
                "flags": [{**flag, "key": f"{flag['key']}{k}"} for k in range(25)],
                "timings": {"pov": 1.0387768439995853, "scad": 0.1, "mine": 2.0000001},
                "metamorphic": [{"name": "m", "ok": True, "outside_band": 0}],
            }
        ],
    }


def test_junit_is_valid_against_the_jenkins_xunit_schema():
    schema = xmlschema.XMLSchema(str(SCHEMA))
    xml = ci.junit_xml(_summary_of_every_kind(), [])
    schema.validate(xml.decode())  # raises, naming the attribute, where it is not
    doc = JUnitXml.fromstring(xml)
    (suite,) = list(doc)
    assert re.fullmatch(r"\d{4}-\d\d-\d\dT\d\d:\d\d:\d\d", suite.timestamp) and suite.hostname
    times = re.findall(rb'time="([^"]*)"', xml)
    assert times and all(re.fullmatch(rb"\d+\.\d{3}", t) for t in times), times
    assert b'time="1.039"' in xml
    kinds = {c.name: type(c.result[0]).__name__ if c.result else "passed" for c in suite}
    assert kinds == {
        "POV-Ray": "Failure",
        "OpenSCAD": "Error",
        "mine": "Skipped",
        "reference (metamorphic checks)": "passed",
    }


def test_the_real_runs_junit_is_valid_too(faulty_run):
    xmlschema.XMLSchema(str(SCHEMA)).validate(str(faulty_run["junit"]))


def test_the_job_summary_lists_the_problems_and_why_a_renderer_failed_without_a_baseline():
    text = ci.step_summary(_summary_of_every_kind(), [], "reports/index.html")
    assert "### Failed renderers" in text
    assert "- a / OpenSCAD: scad failed on a: exit 1 … ERROR: Parser error in line 3" in text
    assert "### Problems (25)" in text
    listed = [line for line in text.splitlines() if line.startswith("- a / POV-Ray: unexplained classification flag")]
    assert len(listed) == ci.MAX_SUMMARY_PROBLEMS
    assert f"- and {25 - ci.MAX_SUMMARY_PROBLEMS} more: see the report" in text
    assert text.startswith(
        "## csgcheck report: fail (exit 1), 26 problem(s) (25 unexplained flag(s); 1 failed renderer(s))"
    )


def test_annotation_paths_are_relative_to_the_workspace(tmp_path, monkeypatch):
    workspace = tmp_path / "ws"
    (workspace / "scenes").mkdir(parents=True)
    scene = workspace / "scenes" / "a.rt"
    shutil.copy(ROOT / "csgcheck" / "scenes" / "goruntu2.rt", scene)
    summary = _summary_of_every_kind()
    summary["scenes"][0]["source"] = str(scene)  # absolute: the report ran outside the workspace
    monkeypatch.setenv("GITHUB_WORKSPACE", str(workspace))
    monkeypatch.chdir(tmp_path)
    lines = ci.annotations(summary, [])
    assert lines[0].startswith("::error file=scenes/a.rt,title=csgcheck a / OpenSCAD::OpenSCAD failed: ")
    # goruntu2's P1 (a sphere) starts at line 84, column 1
    assert lines[1].startswith("::error file=scenes/a.rt,line=84,col=1,title=csgcheck a / POV-Ray::unexplained ")
    monkeypatch.setenv("GITHUB_WORKSPACE", str(tmp_path / "elsewhere"))
    assert all("file=" not in line for line in ci.annotations(summary, []))  # outside it: GitHub maps no file


def test_the_example_workflow_caches_installs_the_lock_and_publishes_the_junit():
    """actionlint passes it, and it has what a first week missed: pip's and the kernels' caches,
    the lock installed, the report folder made, the JUnit published."""
    actionlint = shutil.which("actionlint", path=f"{Path(sys.executable).parent}{os.pathsep}{os.environ['PATH']}")
    assert actionlint, "actionlint is missing: `make setup` builds it (Makefile, ACTIONLINT_VERSION)"
    lint = subprocess.run([actionlint, "-no-color", str(WORKFLOW)], capture_output=True, text=True, timeout=60)
    assert lint.returncode == 0, lint.stdout + lint.stderr
    flow = yaml.safe_load(WORKFLOW.read_text())
    job = flow["jobs"]["csgcheck"]
    steps = job["steps"]
    uses = {s.get("uses", "").split("@")[0]: s for s in steps}
    runs = "\n".join(str(s.get("run", "")) for s in steps)
    assert uses["actions/setup-python"]["with"]["cache"] == "pip"
    assert uses["actions/cache"]["with"]["path"] == "${{ env.CSGCHECK_CACHE }}" and "CSGCHECK_CACHE" in job["env"]
    assert re.search(r"pip install -r \S*requirements\.txt", runs)
    report = runs.index("csgcheck report")
    assert "mkdir -p reports" in runs[:report]
    assert "junit.xml" in uses["dorny/test-reporter"]["with"]["path"]
    assert uses["actions/upload-artifact"]["with"]["path"] == "reports/"
    assert flow["permissions"]["checks"] == "write"


def test_a_scenes_own_problem_fails_each_case_and_is_counted_once():
    scene = {
        "scene": "s",
        "size": [64, 40],
        "renderers": {"pov": {"label": "POV-Ray"}, "mine": {"label": "mine"}},
        "classification": {"pov": {"agreement": 1.0}, "mine": {"agreement": 1.0}},
        "failures": {},
        "flags": [],
        "status": "agree",
    }
    now = {"scenes": [{**scene, "size": [80, 50]}]}
    found = bl.changes(now, {"scenes": [scene]})
    assert [c.kind for c in found] == [bl.ChangeKind.REQUEST]
    outs = ci.outcomes(now, found)
    assert [o.renderer for o in outs if o.failed] == ["pov", "mine"]  # each case of the scene fails
    errors = ci.annotations(now, found)
    assert len(errors) == 1 and errors[0].endswith("::s: size 64x40 in the baseline, 80x50 now"), errors
    assert ci.count(outs).total == 1
