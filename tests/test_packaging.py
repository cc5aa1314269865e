"""pyproject.toml declares what the code imports (issue 24: a ``pip install`` pulled in
nothing): every outside package the runtime packages import is a runtime dependency, every
one the tests, tools and benchmarks import is a runtime or dev dependency, and each is pinned in
requirements.txt, the lock the project is tested with."""

from __future__ import annotations

import ast
import re
import sys
import tomllib
from importlib.metadata import distributions, packages_distributions
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
PROJECT = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]
RUNTIME = ["csgcheck"]
#: The project's own modules: its packages, and the scripts of its other folders (imported by path).
OWN = {*RUNTIME, "tests", "benchmarks", "tools", "examples"} | {
    p.stem for folder in ("tests", "tools", "benchmarks", "examples") for p in (ROOT / folder).rglob("*.py")
}


def _name(requirement: str) -> str:
    return re.split(r"[<>=!~\[ ;]", requirement, maxsplit=1)[0].lower().replace("_", "-")


def _imports(folders: list[str]) -> dict[str, str]:
    """Top-level modules imported by the .py files under ``folders``: module -> first file."""
    found: dict[str, str] = {}
    for folder in folders:
        for path in sorted((ROOT / folder).rglob("*.py")):
            for node in ast.walk(ast.parse(path.read_text(), str(path))):
                if isinstance(node, ast.Import):
                    names = [a.name for a in node.names]
                elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
                    names = [node.module]
                else:
                    continue
                for n in names:
                    found.setdefault(n.split(".")[0], str(path.relative_to(ROOT)))
    return {m: f for m, f in found.items() if m not in sys.stdlib_module_names and m not in OWN}


def _providers() -> dict[str, list[str]]:
    """Module -> distributions, extension modules too (Python 3.11's ``packages_distributions``
    infers top-level names from ``.py`` files only: ``manifold3d`` is one ``.so``)."""
    out = {k: list(v) for k, v in packages_distributions().items()}
    for dist in distributions():
        for f in dist.files or []:
            if len(f.parts) == 1 and f.suffix in (".so", ".pyd"):
                out.setdefault(f.name.split(".")[0], []).append(dist.metadata["Name"])
    return out


def _distributions(modules: dict[str, str]) -> dict[str, str]:
    dists = _providers()
    out = {}
    for module, where in modules.items():
        assert module in dists, f"{where} imports {module}, which no installed distribution provides"
        for d in dists[module]:
            out[d.lower().replace("_", "-")] = where
    return out


#: The optional extras (issue 42's second witnesses): what they import is theirs to declare.
EXTRAS = ("occt", "mitsuba")


def test_what_the_runtime_imports_is_a_runtime_dependency():
    extras = [r for extra in EXTRAS for r in PROJECT["optional-dependencies"][extra]]
    runtime = {_name(r) for r in PROJECT["dependencies"] + extras}
    used = _distributions(_imports(RUNTIME))
    used.pop("pytest", None)  # csgcheck/pytest_plugin.py: loaded by pytest only
    missing = {d: where for d, where in used.items() if d not in runtime}
    assert not missing, f"imported but not in [project] dependencies: {missing}"


def test_what_tests_and_tools_import_is_declared_and_every_dependency_is_locked():
    extras = [r for extra in (*EXTRAS, "dev") for r in PROJECT["optional-dependencies"][extra]]
    declared = {_name(r) for r in PROJECT["dependencies"] + extras}
    used = _distributions(_imports(["tests", "tools", "benchmarks", "examples"]))
    missing = {d: where for d, where in used.items() if d not in declared}
    assert not missing, f"imported but not declared (dependencies or dev): {missing}"
    locked = {_name(line) for line in (ROOT / "requirements.txt").read_text().splitlines() if line and line[0] != "#"}
    assert declared <= locked, f"declared but not pinned in requirements.txt: {declared - locked}"
