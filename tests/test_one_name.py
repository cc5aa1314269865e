"""One import name (issue 38): csgcheck installs one top-level package, ``csgcheck``, and works
beside a user's project that has packages of its own named ``scenes``, ``harness``,
``translators``, ``reference_renderer`` and ``tests``, as an editable install (this venv's)
and as a wheel built from the tree."""

from __future__ import annotations

import csv
import io
import os
import shutil
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
#: The names a user's own project commonly has, and csgcheck's folders once had.
GENERIC = ("scenes", "harness", "translators", "reference_renderer", "tests")


@pytest.fixture(scope="module")
def wheel(tmp_path_factory) -> Path:
    """A wheel of the tree as ``pip wheel`` builds it (from a copy of what git tracks, so the
    build leaves nothing in the tree), with the venv's pinned setuptools (no download)."""
    work = tmp_path_factory.mktemp("wheel")
    files = subprocess.run(
        ["git", "ls-files", "pyproject.toml", "README.md", "csgcheck"],
        cwd=ROOT,
        capture_output=True,
        text=True,
        check=True,
    ).stdout.split()
    for f in files:
        (work / "src" / f).parent.mkdir(parents=True, exist_ok=True)
        shutil.copy2(ROOT / f, work / "src" / f)
    cmd = [sys.executable, "-m", "pip", "wheel", "-q", "--no-deps", "--no-build-isolation", "-w", str(work / "dist")]
    subprocess.run([*cmd, str(work / "src")], check=True, capture_output=True, timeout=300)
    (found,) = (work / "dist").glob("csgcheck-*.whl")
    return found


def _record(wheel: Path) -> list[str]:
    with zipfile.ZipFile(wheel) as z:
        (record,) = [n for n in z.namelist() if n.endswith(".dist-info/RECORD")]
        return [row[0] for row in csv.reader(io.StringIO(z.read(record).decode()))]


def test_the_wheel_installs_exactly_one_top_level_package(wheel):
    paths = _record(wheel)
    tops = {p.split("/")[0] for p in paths}
    (info,) = [t for t in tops if t.endswith(".dist-info")]
    assert tops == {"csgcheck", info}
    with zipfile.ZipFile(wheel) as z:
        assert z.read(f"{info}/top_level.txt").decode().split() == ["csgcheck"]
    # the package's data travels with it: kernels, templates and the bundled scenes
    tracked = subprocess.run(
        ["git", "ls-files", "csgcheck"], cwd=ROOT, capture_output=True, text=True, check=True
    ).stdout.split()
    data = {f for f in tracked if not f.endswith(".py")}
    assert data and data <= set(paths), sorted(data - set(paths))[:5]
    assert {f for f in tracked if f.endswith(".py")} <= set(paths)


#: A user's project: packages with csgcheck's old top-level names, a tests/scenes/ folder of
#: .rt files, and a test that imports its own ``scenes`` and uses the csgcheck fixture.
USER_TEST = """
import scenes  # the user's own package, not csgcheck's
import harness


def test_my_own_packages_are_mine():
    assert scenes.OWNER == "user" and harness.OWNER == "user"


def test_the_fixture_checks_my_scene(csgcheck):
    import os
    scene = os.path.join(os.path.dirname(__file__), "scenes", "mine.rt")
    result = csgcheck.assert_clean(scene, ["mesh"], size=(32, 20))
    assert result.failures == {} and result.comparison.scene.name == "mine"
"""


def _user_project(root: Path) -> Path:
    for name in GENERIC:
        (root / name).mkdir(parents=True)
        (root / name / "__init__.py").write_text('OWNER = "user"\n')
    (root / "tests" / "scenes").mkdir()
    shutil.copy(ROOT / "csgcheck" / "scenes" / "goruntu2.rt", root / "tests" / "scenes" / "mine.rt")
    (root / "tests" / "test_mine.py").write_text(USER_TEST)
    return root


def _run(cmd: list[str], cwd: Path, env: dict[str, str]) -> subprocess.CompletedProcess:
    return subprocess.run(cmd, cwd=cwd, env=env, capture_output=True, text=True, timeout=300)


def _check_beside_a_users_packages(project: Path, env: dict[str, str], where: Path) -> None:
    """The plugin and the CLI run in the user's project, from its root and from its tests/."""
    probe = "import csgcheck, csgcheck.scenes, scenes; print(csgcheck.__file__); print(scenes.OWNER)"
    out = _run([sys.executable, "-c", probe], project, env)
    assert out.returncode == 0, out.stderr
    assert out.stdout.split() == [str(where / "csgcheck" / "__init__.py"), "user"]
    for cwd in (project / "tests", project):
        tests = _run([sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider", str(project / "tests")], cwd, env)
        assert tests.returncode == 0 and "2 passed" in tests.stdout, tests.stdout[-2000:] + tests.stderr[-2000:]
    cli = _run([sys.executable, "-m", "csgcheck", "validate", "tests/scenes/mine.rt"], project, env)
    assert cli.returncode == 0 and "mine" in cli.stdout, cli.stderr
    bundled = _run([sys.executable, "-m", "csgcheck", "scenes"], project / "tests", env)
    assert bundled.returncode == 0 and str(where / "csgcheck" / "scenes" / "goruntu1.rt") in bundled.stdout


def test_the_editable_install_works_beside_a_users_own_packages(tmp_path):
    project = _user_project(tmp_path / "project")
    env = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}
    _check_beside_a_users_packages(project, env, ROOT)


def test_the_wheel_works_beside_a_users_own_packages(tmp_path, wheel):
    """The wheel installed into a folder of its own, found before the editable install."""
    site = tmp_path / "site"
    install = [sys.executable, "-m", "pip", "install", "-q", "--no-deps", "--no-index", "--target", str(site)]
    subprocess.run([*install, str(wheel)], check=True, capture_output=True, timeout=300)
    assert sorted(p.name for p in site.iterdir() if not p.name.endswith(".dist-info")) == ["bin", "csgcheck"]
    project = _user_project(tmp_path / "project")
    env = {**os.environ, "PYTHONPATH": str(site)}
    _check_beside_a_users_packages(project, env, site)
    # the wheel's console script
    script = _run([str(site / "bin" / "csgcheck"), "validate", "tests/scenes/mine.rt"], project, env)
    assert script.returncode == 0 and "mine" in script.stdout, script.stderr
