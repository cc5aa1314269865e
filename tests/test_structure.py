"""The code's structure as the README states it: dependencies point one way (harness ->
translators and reference_renderer -> scenes), no module imports itself back through
others, outside programs are started from one module, POV-Ray from one renderer module."""

from __future__ import annotations

import ast
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
PACKAGES = ("scenes", "translators", "reference_renderer", "harness")
#: What each package may import of the others.
ALLOWED = {
    "scenes": set(),
    "translators": {"scenes"},
    "reference_renderer": {"scenes"},
    "harness": {"scenes", "translators", "reference_renderer"},
}


def _modules() -> dict[str, Path]:
    out = {}
    for package in PACKAGES:
        for path in (ROOT / package).rglob("*.py"):
            parts = path.relative_to(ROOT).with_suffix("").parts
            name = ".".join(parts[:-1] if parts[-1] == "__init__" else parts)
            out[name] = path
    return out


def _imports(name: str, path: Path, modules: dict[str, Path]) -> set[str]:
    """The project modules ``name`` imports (anywhere in it, functions included)."""
    package = name if path.name == "__init__.py" else name.rpartition(".")[0]
    found = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            targets = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                up = package.split(".")
                up = up[: len(up) - (node.level - 1)]
                base = ".".join([*up, base] if base else up)
            targets = [f"{base}.{a.name}" if f"{base}.{a.name}" in modules else base for a in node.names]
        else:
            continue
        for t in targets:
            while t and t not in modules:
                t = t.rpartition(".")[0]
            if t and t != name:
                found.add(t)
    return found


def _graph() -> dict[str, set[str]]:
    modules = _modules()
    return {name: _imports(name, path, modules) for name, path in modules.items()}


def test_dependencies_point_one_way():
    bad = []
    for name, targets in _graph().items():
        mine = name.split(".")[0]
        for t in targets:
            other = t.split(".")[0]
            if other != mine and other not in ALLOWED[mine]:
                bad.append(f"{name} imports {t}")
    assert bad == []


def _cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """Strongly connected components of more than one module (Tarjan's algorithm)."""
    index, low, stack, on, out = {}, {}, [], set(), []

    def visit(v: str) -> None:
        index[v] = low[v] = len(index)
        stack.append(v)
        on.add(v)
        for w in graph.get(v, ()):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                out.append(sorted(comp))

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return out


def test_no_import_circle():
    assert _cycles(_graph()) == []  # packages included: an __init__ re-exporting its modules counts too
    assert _cycles({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}) == [["a", "b", "c"]]  # the check has teeth


def test_the_translators_import_the_palette_not_each_other():
    graph = _graph()
    assert "translators.palette" in graph["translators.scad"] and "translators.palette" in graph["translators.mesh"]
    assert "translators.scad" not in graph["translators.mesh"]


def _sources() -> dict[str, str]:
    return {name: path.read_text() for name, path in _modules().items()}


def test_outside_programs_start_in_one_module_and_povray_in_one_renderer():
    sources = _sources()
    starts = sorted(n for n, s in sources.items() if "import subprocess" in s or "Popen(" in s or "os.system" in s)
    assert starts == ["harness.renderers.process"]
    povray = sorted(n for n, s in sources.items() if 'find("povray")' in s or "'povray'" in s)
    assert povray == ["harness.renderers.povray"]
    openscad = sorted(n for n, s in sources.items() if 'find("openscad")' in s)
    assert openscad == ["harness.renderers.openscad"]
    assert not any(".renderers" in t for n, ts in _graph().items() if n.startswith("translators") for t in ts)
