"""A CI maintainer's first week (issue 41): the README's CI command on a fresh checkout (no
``reports/``), ``--update-baseline`` on some scenes (the others kept, a failing run refused
unless ``--accept-failures``, a line per scene), and a baseline file whose diff is the change:
rounded, sorted, no time stamps, the same accept twice the same bytes, small pictures beside
it and a before/after on the scene page. Real CLI runs, the reference and POV-Ray at 40x25."""

from __future__ import annotations

import difflib
import json
import re
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest
from junitparser import JUnitXml

from csgcheck import scenes
from csgcheck.harness.judge.regions import sides
from csgcheck.harness.report import baseline as bl
from csgcheck.scenes import images
from tests.conftest import run_csgcheck

ROOT = Path(__file__).resolve().parent.parent
RUN = ["--renderers", "ref,pov", "--size", "40x25"]


def _csgcheck(args: list[str], env: dict[str, str] | None = None) -> subprocess.CompletedProcess:
    return run_csgcheck(args, env, timeout=300)


def _update(tmp: Path, *scene_args: str, extra: tuple[str, ...] = (), env=None) -> subprocess.CompletedProcess:
    args = ["report", *scene_args, *RUN, "-o", str(tmp / "reports"), "--baseline", str(tmp / "ci" / "baseline.json")]
    return _csgcheck([*args, "--update-baseline", *extra], env)


def _baseline_lines(proc: subprocess.CompletedProcess) -> list[str]:
    return [line for line in proc.stdout.splitlines() if line.startswith("baseline")]


# ------------------------------------------------------------------ 1. the CI command, fresh
def test_the_ci_command_makes_the_folders_it_writes_into(tmp_path):
    """The README's command on a checkout with no ``reports/`` (git-ignored) nor ``ci/``:
    the folders of ``--junit`` and ``--baseline`` are made, as pytest makes ``--junitxml``'s."""
    junit = tmp_path / "reports" / "junit.xml"
    proc = _update(tmp_path, "goruntu2", extra=("--junit", str(junit)))
    assert proc.returncode == 0, proc.stdout + proc.stderr
    (suite,) = JUnitXml.fromfile(str(junit))
    assert suite.tests == 2 and suite.failures == 0
    assert (tmp_path / "ci" / "baseline.json").is_file()
    deeper = tmp_path / "new" / "deeper" / "junit.xml"
    args = ["report", "goruntu2", *RUN, "-o", str(tmp_path / "r2"), "--junit", str(deeper)]
    assert _csgcheck(args).returncode == 0 and deeper.is_file()


def test_a_junit_folder_that_cannot_be_made_is_one_line_before_any_work(tmp_path):
    (tmp_path / "a_file").write_text("x")
    (tmp_path / "dangling").symlink_to(tmp_path / "nowhere")
    for parent, why in (("a_file", "is not a folder"), ("dangling", "is a dangling link")):
        junit = tmp_path / parent / "sub" / "junit.xml"
        out = tmp_path / f"rep-{parent}"
        proc = _csgcheck(["report", "goruntu2", *RUN, "-o", str(out), "--junit", str(junit)])
        assert proc.returncode == 2, proc.stderr
        (line,) = proc.stderr.strip().splitlines()
        assert line.startswith("csgcheck: error: --junit ")  # the path, shortened when long (commands.shown)
        assert line.endswith(f": cannot make its folder ({tmp_path / parent} {why})")
        assert not out.exists() and not (tmp_path / "nowhere").exists()  # nothing made, no scene rendered


# ------------------------------------------------------------------ 2. updating on some scenes
def test_updating_on_one_scene_keeps_the_others_and_says_so(tmp_path):
    assert _update(tmp_path, "goruntu2").returncode == 0
    proc = _update(tmp_path, "goruntu1")
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert _baseline_lines(proc)[:2] == ["baseline: added goruntu1", "baseline: kept goruntu2 (not run)"]
    data = json.loads((tmp_path / "ci" / "baseline.json").read_text())
    assert [s["scene"] for s in data["scenes"]] == ["goruntu1", "goruntu2"]
    # the two together pass it: nothing was lost
    args = ["report", "goruntu1", "goruntu2", *RUN, "-o", str(tmp_path / "r"), "--baseline"]
    assert _csgcheck([*args, str(tmp_path / "ci" / "baseline.json")]).returncode == 0


def test_updating_with_other_renderers_keeps_the_renderers_not_run(tmp_path):
    assert _update(tmp_path, "goruntu2").returncode == 0
    base = tmp_path / "ci" / "baseline.json"
    args = ["report", "goruntu2", "--renderers", "ref,mesh", "--size", "40x25", "-o", str(tmp_path / "reports")]
    proc = _csgcheck([*args, "--baseline", str(base), "--update-baseline"])
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert "baseline: changed goruntu2 (mesh added" in proc.stdout
    (scene,) = json.loads(base.read_text())["scenes"]
    assert {"pov", "mesh"} <= set(scene["classification"]) and "pov" in scene["shading"]
    assert any(f["renderer"] == "pov" for f in scene["flags"])  # POV-Ray's accepted flag is kept
    assert (tmp_path / "ci" / "baseline" / "goruntu2" / "pov.png").is_file()


def test_a_failing_run_is_not_accepted_unless_asked(tmp_path):
    fake = tmp_path / "povray"
    fake.write_text(
        "#!/bin/sh\n[ \"$1\" = --version ] && { echo 'POV-Ray 3.7.0.10'; exit 0; }\necho boom >&2\nexit 7\n"
    )
    fake.chmod(0o755)
    env = {"CSGCHECK_POVRAY": str(fake)}
    proc = _update(tmp_path, "goruntu2", env=env)
    assert proc.returncode == 3, proc.stdout + proc.stderr
    base = tmp_path / "ci" / "baseline.json"
    assert _baseline_lines(proc) == [
        f"baseline {base} not written: this run fails (exit 3); fix what fails, or accept the run as it is "
        "with --accept-failures"
    ]
    assert not base.exists() and not (tmp_path / "ci").exists()
    proc = _update(tmp_path, "goruntu2", extra=("--accept-failures",), env=env)
    assert proc.returncode == 3 and _baseline_lines(proc)[0] == "baseline: added goruntu2"
    (scene,) = json.loads(base.read_text())["scenes"]
    assert "boom" in scene["failures"]["pov"]
    proc = _csgcheck(["report", "goruntu2", *RUN, "--accept-failures"])
    assert proc.returncode == 2 and "--accept-failures goes with --update-baseline" in proc.stderr


def test_a_scene_whose_file_is_gone_is_removed_with_its_pictures(tmp_path):
    mine = tmp_path / "mine.rt"
    shutil.copy(scenes.LIBRARY / "goruntu2.rt", mine)
    assert _update(tmp_path, str(mine), "goruntu2").returncode == 0
    pictures = tmp_path / "ci" / "baseline"
    assert sorted(p.name for p in (pictures / "mine").iterdir()) == ["pov.png", "ref.png"]
    mine.unlink()
    proc = _update(tmp_path, "goruntu2")
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert _baseline_lines(proc)[:2] == [
        "baseline: unchanged goruntu2",
        f"baseline: removed mine (its file {mine} is gone)",
    ]
    assert [s["scene"] for s in json.loads((tmp_path / "ci" / "baseline.json").read_text())["scenes"]] == ["goruntu2"]
    assert list((pictures / "mine").iterdir()) == []


# ------------------------------------------------------------------ 3. a diff that is the change
def test_the_same_accept_twice_is_the_same_bytes_and_the_page_shows_before_and_after(tmp_path):
    assert _update(tmp_path, "goruntu2").returncode == 0
    files = sorted(p for p in (tmp_path / "ci").rglob("*") if p.is_file())
    first = {p: p.read_bytes() for p in files}
    assert [p.relative_to(tmp_path).as_posix() for p in files] == [
        "ci/baseline/goruntu2/pov.png",
        "ci/baseline/goruntu2/ref.png",
        "ci/baseline.json",
    ]
    proc = _update(tmp_path, "goruntu2")
    assert proc.returncode == 0 and _baseline_lines(proc)[0] == "baseline: unchanged goruntu2"
    assert {p: p.read_bytes() for p in files} == first
    text = first[tmp_path / "ci" / "baseline.json"].decode()
    assert "generated" not in text and "timings" not in text and "exit_code" not in text
    assert '"size": [40, 25]' in text  # a short list on one line
    digits = [len(m) for m in re.findall(r"\.(\d+)", text.replace("3.7.0.10", "").replace("3.1+", ""))]
    assert digits and max(digits) <= bl.DECIMALS
    # the page of the second run shows the baseline's pictures beside this run's
    page_folder = tmp_path / "reports" / "goruntu2"
    page = (page_folder / "index.html").read_text()
    assert "Against the baseline" in page and 'src="baseline-pov.png"' in page and 'src="thumb-pov.png"' in page
    kept = first[tmp_path / "ci" / "baseline" / "goruntu2" / "pov.png"]
    assert (page_folder / "baseline-pov.png").read_bytes() == kept
    ref = images.decode((page_folder / "baseline-ref.png").read_bytes())
    assert ref.shape == (25, 40, 3) and len(np.unique(ref.reshape(-1, 3), axis=0)) > 10
    # a link planted among the baseline's pictures is refused before any work, not written through
    secret = tmp_path / "secret"
    secret.write_text("keep")
    planted = tmp_path / "ci" / "baseline" / "goruntu2" / "pov.png"
    planted.unlink()
    planted.symlink_to(secret)
    proc = _update(tmp_path, "goruntu2")
    assert proc.returncode == 2 and "is a symbolic link inside the output folder" in proc.stderr
    assert secret.read_text() == "keep" and "report: 1/1" not in proc.stderr


def test_a_size_change_is_a_short_diff(tmp_path):
    """Two scenes at another size: the numbers change, one line each, not an object of
    numbers one per line (102 lines at these sizes before, 56 now; 279 at the user's)."""
    assert _update(tmp_path, "goruntu1", "goruntu2").returncode == 0
    base = tmp_path / "ci" / "baseline.json"
    before = base.read_text().splitlines()
    args = ["report", "goruntu1", "goruntu2", "--renderers", "ref,pov", "--size", "48x30", "-o"]
    proc = _csgcheck([*args, str(tmp_path / "reports"), "--baseline", str(base), "--update-baseline"])
    assert proc.returncode == 0, proc.stdout + proc.stderr
    after = base.read_text().splitlines()
    diff = difflib.unified_diff(before, after, lineterm="", n=0)
    changed = [d for d in diff if d[:1] in "+-" and not d.startswith(("+++", "---"))]
    assert len(changed) < 70, "\n".join(changed)
    assert "baseline: changed goruntu2 (size 40x25 -> 48x30;" in proc.stdout


def test_rounding_never_makes_the_accepted_run_drift():
    """The baseline keeps 7 decimals; the run's figures are compared rounded the same way,
    so the run that was accepted is no drift of its own rounding, even at a tolerance of 0,
    and a change of one pixel in a million is still seen."""
    run = {
        "scenes": [
            {
                "scene": "s",
                "renderers": {"pov": {"label": "POV-Ray"}},
                "classification": {"pov": {"agreement": 0.99999994}},
                "shading": {"pov": {"ssim": 0.123456789, "flip": 0.3}},
            }
        ]
    }
    base = json.loads(bl.dumps(bl.updated(run, None).baseline))
    base["tolerances"] = {"agreement": 0, "ssim": 0, "flip": 0}
    assert base["scenes"][0]["classification"]["pov"]["agreement"] == 0.9999999
    assert bl.changes(run, base) == []
    run["scenes"][0]["classification"]["pov"]["agreement"] = 0.999998
    assert [c.kind for c in bl.changes(run, base)] == [bl.ChangeKind.WORSE]


def test_sides_of_as_many_pixels_come_in_the_order_of_their_ids():
    """Two pairs on as many pixels, met in either order: the same sides, the same first (the
    flag's baseline key), whichever pixel comes first."""
    scene = scenes.load("goruntu2")
    region = np.ones((1, 4), bool)
    surface = np.zeros((1, 4), np.int32)
    ref_a, other_a = np.array([[1, 1, 2, 2]]), np.array([[3, 3, 4, 4]])
    ref_b, other_b = ref_a[:, ::-1].copy(), other_a[:, ::-1].copy()
    first = sides(scene, region, ref_a, surface, other_a, "POV-Ray")
    assert first == sides(scene, region, ref_b, surface, other_b, "POV-Ray")
    assert first[0]["reference"].startswith(scene.primitives[1].name)


@pytest.mark.parametrize("bad", [{"pov": "../../etc/passwd"}, {"pov": "/abs/x.png"}, ["x"], {"pov": "a/b/c.png"}])
def test_a_baseline_picture_path_leading_out_of_its_folder_is_refused(bad):
    wrong = bl.baseline_error({"scenes": [{"scene": "s", "pictures": bad}]})
    assert wrong is not None and wrong.startswith("scenes[0].pictures")
