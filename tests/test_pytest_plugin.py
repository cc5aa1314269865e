"""The public API and the pytest plugin, used from a project that is not this one (issue 24):
a throwaway project declares its renderers in its own csgcheck.toml and asserts scenes in its
own test suite, with pytest finding the ``csgcheck`` fixture through the installed entry point."""

from __future__ import annotations

import os
import subprocess
import sys
from importlib.metadata import entry_points
from pathlib import Path

import pytest
from junitparser import Failure, JUnitXml

import csgcheck

from .contract import SELF_RENDER

#: ``csgcheck render`` through the renderer contract: a renderer that is the reference.
RENDER = list(SELF_RENDER)

CONFIG = f"""
[renderers.mine]
command = {RENDER!r}
colour = "linear"
label = "my renderer"

[renderers.buggy]
command = {[*RENDER, "--fault", "no-shadows"]!r}
colour = "linear"
label = "my buggy renderer"
""".replace("'", '"')

TESTS = """
import pytest
import csgcheck as api


def test_mine_is_clean(csgcheck):
    result = csgcheck.assert_clean("goruntu2", ["mine"], size=(64, 40))
    assert result.status == "agree" and result.unexplained == []


def test_buggy_is_caught(csgcheck):
    csgcheck.assert_clean("goruntu2", ["buggy"], size=(64, 40))


def test_a_bad_renderer_name_is_a_value_error():
    with pytest.raises(ValueError, match="unknown renderer 'nosuch'"):
        api.check("goruntu2", ["nosuch"], size=(64, 40))
"""


def test_the_plugin_is_an_installed_entry_point():
    (ep,) = [e for e in entry_points(group="pytest11") if e.name == "csgcheck"]
    assert ep.value == "csgcheck.pytest_plugin"


def test_a_throwaway_project_asserts_its_renderer_with_the_fixture(tmp_path):
    project = tmp_path / "their_project"
    project.mkdir()
    (project / "csgcheck.toml").write_text(CONFIG)
    (project / "test_their_renderer.py").write_text(TESTS)
    pages, junit = tmp_path / "pages", tmp_path / "junit.xml"
    env = {k: v for k, v in os.environ.items() if not k.startswith("PYTEST_")}
    proc = subprocess.run(
        [sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider", f"--junitxml={junit}"]
        + [f"--csgcheck-pages={pages}", "-o", "addopts=", "--rootdir", str(project)],
        cwd=project,
        capture_output=True,
        text=True,
        timeout=400,
        env=env,
    )
    assert proc.returncode == 1, proc.stdout + proc.stderr  # one test fails: the buggy renderer
    cases = {c.name: c for suite in JUnitXml.fromfile(str(junit)) for c in suite}
    assert set(cases) == {"test_mine_is_clean", "test_buggy_is_caught", "test_a_bad_renderer_name_is_a_value_error"}
    assert cases["test_mine_is_clean"].is_passed and cases["test_a_bad_renderer_name_is_a_value_error"].is_passed
    failure = cases["test_buggy_is_caught"].result[0]
    assert isinstance(failure, Failure)
    assert "goruntu2 at 64x40" in failure.text and "unexplained shading flag against my buggy renderer" in failure.text
    page = pages / "test_buggy_is_caught" / "goruntu2" / "index.html"
    assert page.is_file() and f"page: {page}" in failure.text


def test_check_returns_the_judges_verdict():
    result = csgcheck.check("goruntu2", ["ref"] + [_buggy()], size=(64, 40))
    assert result.status == "unexplained" and result.unexplained
    assert all(f.renderer == "buggy" for f in result.unexplained)
    with pytest.raises(csgcheck.CheckError, match="unexplained shading flag"):
        result.assert_clean()
    with pytest.raises(ValueError, match="nothing to compare the reference with"):
        csgcheck.check("goruntu2", ["ref"], size=(64, 40))


def _buggy():
    from csgcheck.harness.renderers import ExternalRenderer

    return ExternalRenderer("buggy", (*RENDER, "--fault", "no-shadows"), "linear", "buggy")


def test_the_api_is_what_the_package_says():
    assert set(csgcheck.__all__) == {"Check", "CheckError", "check", "renderers"}
    assert Path(csgcheck.__file__).parent.name == "csgcheck"


def test_a_link_planted_at_a_failing_tests_pages_folder_is_refused_not_followed(tmp_path):
    """``--csgcheck-pages DIR``: the folder of a test's pages below DIR is made by csgcheck,
    so a link planted there (pointing anywhere) is refused and nothing is written through it."""
    from csgcheck.harness.report.output_dir import OutputFolder, OutputLinkError
    from csgcheck.pytest_plugin import Checker, page_name

    elsewhere, pages = tmp_path / "elsewhere", tmp_path / "pages"
    elsewhere.mkdir()
    pages.mkdir()
    (pages / "test_buggy").symlink_to(elsewhere)
    checker = Checker(None, OutputFolder.of(pages) / "test_buggy")
    with pytest.raises(OutputLinkError, match="is a symbolic link inside the output folder"):
        checker.assert_clean("goruntu2", ["ref", _buggy()], size=(48, 30))
    assert list(elsewhere.iterdir()) == []
    assert page_name("test_x[a/b]") == "test_x[a_b]" and page_name("..") == "_.."
