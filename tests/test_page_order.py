"""A failing scene's page shows its failures first (issue 41, point 5): a summary of the
problems at the top, linked to each; the failing renderer's section first and its unexplained
flags before the explained ones (collapsed), their numbers kept; the regressions against the
baseline on the scene's page; and on the index the failing scenes first and a failures-only
view (``failures.html``)."""

from __future__ import annotations

import copy
import json
import os
import re
import shutil
import subprocess
import sys
from pathlib import Path

import lxml.html
import pytest

from csgcheck import scenes
from csgcheck.harness.errors import UsageError
from csgcheck.harness.judge.compare import compare
from csgcheck.harness.renderers import ExternalRenderer
from csgcheck.harness.report import triage
from csgcheck.harness.report.pages import rewrite_scene_blocks, write_index, write_scene
from csgcheck.scenes.request import RenderRequest

INFO = {"generated": "now", "tools": "t", "precision": "fp64", "device": "d"}
END_MARK = "<!-- /csgcheck:summary -->"


@pytest.fixture(scope="module")
def failing(tmp_path_factory) -> tuple[Path, dict]:
    """goruntu1 at 80x50 with no shadows planted in the reference, against OpenSCAD's mesh,
    OpenSCAD and POV-Ray, in that order: the mesh agrees, OpenSCAD's flag (#1) is explained,
    POV-Ray's are #2-#4 explained (coincident surfaces, the specular cut) and #5-#6
    unexplained (the missing shadows). Written into a report folder, as ``report`` does."""
    request = RenderRequest(size=(80, 50), faults=frozenset({"no-shadows"}))
    cmp = compare(scenes.load("goruntu1"), request, ["ref", "mesh", "scad", "pov"])
    folder = tmp_path_factory.mktemp("report")
    summary = write_scene(cmp, folder / "goruntu1")
    verdicts = [(f["renderer"], f["verdict"]) for f in summary["flags"]]
    assert verdicts == [("scad", "explained")] + [("pov", "explained")] * 3 + [("pov", "unexplained")] * 2, verdicts
    return folder, summary


def _page(path: Path):
    return lxml.html.fromstring(path.read_text())


def _numbers(rows) -> list[int]:
    """The flags' numbers as the rows show them (the number cell's first text)."""
    return [int(r.xpath("string(td[1]/a/text()[1])")) for r in rows]


def test_the_failing_renderer_comes_first_then_explained_then_agreeing(failing):
    folder, _ = failing
    page = _page(folder / "goruntu1" / "index.html")
    sections = page.xpath("//section[contains(@class, 'renderer')]")
    assert [s.get("id") for s in sections] == ["renderer-pov", "renderer-scad", "renderer-mesh"]
    assert [s.get("data-standing") for s in sections] == ["failing", "explained", "agrees"]
    toc = [a.get("href") for a in page.xpath("//nav[@class='toc']/a[starts-with(@href, '#renderer-')]")]
    assert toc == ["#renderer-pov", "#renderer-scad", "#renderer-mesh"]


def test_unexplained_flags_come_first_and_the_explained_are_collapsed(failing):
    folder, summary = failing
    page = _page(folder / "goruntu1" / "index.html")
    pov = page.get_element_by_id("renderer-pov")
    rows = pov.xpath(".//tr[starts-with(@id, 'flag-')]")
    assert [r.get("id") for r in rows] == ["flag-5", "flag-6", "flag-2", "flag-3", "flag-4"]
    assert _numbers(rows) == [5, 6, 2, 3, 4]  # a flag's number still names it (the picture, the console)
    for row in rows:
        k = int(row.get("id").split("-")[1])
        closed = row.xpath("ancestor::details[not(@open)]")
        assert bool(closed) == (summary["flags"][k - 1]["verdict"] == "explained"), k
    (details,) = pov.xpath(".//details")
    assert "3 explained flags" in details.xpath("string(summary)")
    scad = page.get_element_by_id("renderer-scad")
    assert [r.get("id") for r in scad.xpath(".//details//tr[starts-with(@id, 'flag-')]")] == ["flag-1"]
    assert not page.get_element_by_id("renderer-mesh").xpath(".//tr[starts-with(@id, 'flag-')]")
    assert len(page.xpath("//tr[starts-with(@id, 'flag-')]")) == len(summary["flags"])  # each flag once


def test_the_summary_at_the_top_links_to_each_problem(failing):
    folder, _ = failing
    page = _page(folder / "goruntu1" / "index.html")
    body = list(page.body.iter())
    problems = page.get_element_by_id("problems")
    first_section = page.xpath("//section[contains(@class, 'renderer')]")[0]
    assert body.index(problems) < body.index(page.get_element_by_id("pictures")) < body.index(first_section)
    links = [a.get("href") for a in problems.xpath(".//li[@class='unexplained']//a")]
    assert links == ["#renderer-pov", "#flag-5", "#flag-6"]
    assert "POV-Ray: 2 unexplained flags" in problems.text_content()
    assert "4 explained flags" in problems.text_content()  # said, not listed as a problem
    ids = set(page.xpath("//@id"))
    fragments = {h[1:] for h in page.xpath("//a/@href") if h.startswith("#")}
    assert fragments <= ids, fragments - ids  # every link on the page lands somewhere


def test_a_failed_renderer_is_first_and_linked_from_the_summary(tmp_path):
    # its stderr holds a block's end marker: shown escaped, it cannot end the block
    code = f"import sys; sys.stderr.write({END_MARK!r}); sys.exit(5)"
    broken = ExternalRenderer("broken", (sys.executable, "-c", code), "srgb", "Broken")
    cmp = compare(scenes.load("goruntu2"), RenderRequest(size=(40, 25)), ["ref", "mesh", broken])
    summary = write_scene(cmp, tmp_path / "goruntu2")
    assert "broken" in summary["failures"]
    page = _page(tmp_path / "goruntu2" / "index.html")
    (item,) = page.get_element_by_id("problems").xpath(".//li[@class='failed']")
    assert item.xpath("a/@href") == ["#failure-broken"] and "Broken failed: " in item.text_content()
    failure = page.get_element_by_id("failure-broken")
    body = list(page.body.iter())
    assert body.index(failure) < body.index(page.get_element_by_id("pictures"))
    assert "exit code 5" in failure.text_content()
    text = (tmp_path / "goruntu2" / "index.html").read_text()
    assert END_MARK in failure.text_content() and text.count(END_MARK) == 1


def _baseline_of(summary: dict) -> dict:
    """A baseline in which POV-Ray agreed on every pixel and drew no flag (so this run regresses)."""
    old = copy.deepcopy(summary)
    old["classification"]["pov"]["agreement"] = 1.0
    old["flags"] = [f for f in old["flags"] if f["renderer"] != "pov"]
    return {"scenes": [old]}


def test_the_regressions_against_the_baseline_are_on_the_scene_page(failing, tmp_path):
    folder, summary = failing
    out = tmp_path / "rep"
    shutil.copytree(folder, out)
    scene_page = out / "goruntu1" / "index.html"
    assert _page(scene_page).xpath("//section[@id='baseline']") == []  # none compared yet
    result = write_index(out, [summary], INFO, baseline=_baseline_of(summary))
    assert result.regressions and result.exit_code == 1
    page = _page(scene_page)
    block = page.get_element_by_id("baseline")
    shown = [li.text_content() for li in block.xpath(".//li[@class='regression']")]
    assert shown == result.regressions
    problems = page.get_element_by_id("problems").xpath(".//li[@class='regression']/a")
    assert [a.get("href") for a in problems] == [f"#regression-{k}" for k in range(1, len(shown) + 1)]
    assert all(page.get_element_by_id(a.get("href")[1:]) is not None for a in problems)
    # the rest of the page is as written: the blocks alone were rewritten
    before = (folder / "goruntu1" / "index.html").read_text()
    assert re.sub(r"<!-- csgcheck:(\w+) -->.*?<!-- /csgcheck:\1 -->", "", scene_page.read_text(), flags=re.S) == (
        re.sub(r"<!-- csgcheck:(\w+) -->.*?<!-- /csgcheck:\1 -->", "", before, flags=re.S)
    )
    index = _page(out / "index.html")
    assert index.xpath("//li[@class='regression' and starts-with(text(), 'regression: ')]")


def test_a_page_without_the_blocks_is_left_as_it_is():
    old = "<html><body><h1>a page of an older csgcheck</h1></body></html>"
    assert rewrite_scene_blocks(old, {"problems": [], "notes": [], "compared": True}) == old


def test_a_link_at_a_scene_page_is_refused_when_the_baseline_is_written(failing, tmp_path):
    folder, summary = failing
    out = tmp_path / "rep"
    shutil.copytree(folder, out)
    secret = tmp_path / "secret.html"
    secret.write_text("<!-- csgcheck:summary -->secret<!-- /csgcheck:summary -->")
    (out / "goruntu1" / "index.html").unlink()
    os.symlink(secret, out / "goruntu1" / "index.html")
    with pytest.raises(UsageError, match="is a symbolic link"):
        write_index(out, [summary], INFO, baseline=_baseline_of(summary))
    assert secret.read_text() == "<!-- csgcheck:summary -->secret<!-- /csgcheck:summary -->"


def _scene(name: str, status: str, flags: list[dict] = (), **extra) -> dict:
    return {
        "scene": name,
        "status": status,
        "renderers": {"ref": {"label": "reference"}, "pov": {"label": "POV-Ray"}},
        "classification": {"pov": {"agreement": 0.99}},
        "shading": {},
        "flags": list(flags),
        "failures": {},
        "timings": {"total": 1.0},
        "metamorphic": None,
        **extra,
    }


def _flag(verdict: str) -> dict:
    return {"renderer": "pov", "diagnosis": "d", "verdict": verdict, "key": f"pov/{verdict}", "area": 9}


def _rows(path: Path) -> list[str]:
    return [a.text for a in _page(path).xpath("//table[@class='index']//tr[contains(@class, 'scene')]/td[1]/a")]


def test_the_index_lists_failing_scenes_first_and_a_failures_view_only_them(tmp_path):
    summaries = [
        _scene("agrees", "agree"),
        _scene("explained", "explained", [_flag("explained")]),
        _scene("unexplained", "unexplained", [_flag("unexplained")]),
        _scene("undecided", "undecided", [_flag("undecided")]),
        _scene("failed", "renderer failed", failures={"pov": "exit code 1"}),
        _scene("metamorphic", "agree", metamorphic=[{"name": "mirror", "ok": False, "agreement": 0.9}]),
        _scene("regressed", "agree"),
    ]
    baseline = {"scenes": copy.deepcopy(summaries)}
    baseline["scenes"][-1]["classification"]["pov"]["agreement"] = 1.0
    result = write_index(tmp_path, summaries, INFO, baseline=baseline)
    failing = ["failed", "unexplained", "metamorphic", "regressed"]  # the worst status first, then the run's order
    assert result.exit_code == 1
    assert _rows(tmp_path / "index.html") == [*failing, "undecided", "explained", "agrees"]
    assert _rows(tmp_path / "failures.html") == failing
    index = _page(tmp_path / "index.html")
    assert index.xpath("//nav[@id='views']/a/@href") == ["failures.html"]
    assert "failures only (4)" in index.get_element_by_id("views").text_content()
    assert _page(tmp_path / "failures.html").xpath("//nav[@id='views']/a/@href") == ["index.html"]
    banner = _page(tmp_path / "failures.html").xpath("string(//div[contains(@class, 'banner')])")
    assert "7 scene(s)" in banner  # the run's, not the view's
    # with --fail-undecided an undecided scene fails too
    write_index(tmp_path, summaries, INFO, baseline=baseline, fail_undecided=True)
    assert "undecided" in _rows(tmp_path / "failures.html")


def test_a_run_with_no_failure_has_an_empty_failures_view(tmp_path):
    summaries = [_scene("a", "agree"), _scene("b", "explained", [_flag("explained")]), _scene("c", "agree")]
    write_index(tmp_path, summaries, INFO)
    page = _page(tmp_path / "failures.html")
    assert page.get_element_by_id("no-failures") is not None and not page.xpath("//table[@class='index']")
    assert _rows(tmp_path / "index.html") == ["b", "a", "c"]  # by status, the run's order within one


def test_renderer_standings_in_order():
    s = _scene("s", "unexplained", not_checked={"scene": None, "renderers": {"low": "compared nothing"}})
    s["flags"] = [
        {"renderer": "expl", "verdict": "explained"},
        {"renderer": "und", "verdict": "undecided"},
        {"renderer": "bad", "verdict": "explained"},
        {"renderer": "bad", "verdict": "unexplained"},
    ]
    s["failures"] = {"gone": "exit code 1"}
    order = triage.in_page_order(s, ["agree", "expl", "und", "low", "bad", "gone"])
    assert order == ["bad", "gone", "low", "und", "expl", "agree"]
    assert triage.flag_order(s["flags"]) == [4, 2, 1, 3]


def test_explained_flags_are_collapsed_in_chromium_and_a_link_opens_them(failing, tmp_path):
    exe = shutil.which("chromium")
    assert exe, "Debian package chromium is needed (make setup installs it)"
    folder, _ = failing
    args = [exe, "--headless=new", "--no-sandbox", "--disable-gpu", f"--user-data-dir={tmp_path / 'profile'}"]
    args += ["--window-size=1280,900", "--virtual-time-budget=3000", "--dump-dom"]
    page = (folder / "goruntu1" / "index.html").as_uri()
    dom = subprocess.run([*args, page + "#flag-3"], capture_output=True, text=True, timeout=120).stdout
    tags = {name: tag for tag, name in re.findall(r'(<details[^>]*id="explained-renderer-(\w+)"[^>]*>)', dom)}
    assert set(tags) == {"pov", "scad"}
    assert "open" in tags["pov"]  # the flag the link names is shown: its group opened
    assert "open" not in tags["scad"]  # the others stay collapsed


def test_json_summaries_written_before_the_order_still_index(tmp_path):
    """A summary of an older run (flags with ``explained`` only, no ``folder``) still indexes."""
    old = _scene("old", "unexplained", [{"renderer": "pov", "explained": False, "diagnosis": "d", "key": "k"}])
    write_index(tmp_path, [old], INFO)
    assert _rows(tmp_path / "failures.html") == ["old"]
    assert json.loads((tmp_path / "summary.json").read_text())["exit_code"] == 1
