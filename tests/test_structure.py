"""The code's structure as docs/layout.md states it: one top-level package, ``csgcheck``;
dependencies point one way (harness -> translators and reference_renderer -> scenes), and
inside the harness from the commands down to the renderers; the judge's stages import only
downward; no module imports itself back through others; outside programs are started from
one module, POV-Ray from one renderer module."""

from __future__ import annotations

import ast
from pathlib import Path

from csgcheck.harness.judge import STAGES

ROOT = Path(__file__).resolve().parent.parent
PACKAGE = ROOT / "csgcheck"
#: What each part of csgcheck may import of the others: the library's own layers, and the
#: harness's packages (``harness.X``). ``api`` is the package's own modules (``check``, the
#: pytest plugin, ``python -m csgcheck``).
ALLOWED = {
    "scenes": set(),
    "translators": {"scenes"},
    "reference_renderer": {"scenes"},
    # the adapters implement the judge's protocol and use its lower stages' words and bands
    "harness.renderers": {"scenes", "translators", "reference_renderer", "harness.judge"},
    # the top stage runs the adapters (the nudged and term-variant renders a diagnosis asks for);
    # a tessellated renderer's allowance is the tessellation the scene asks for (judge/allowance.py)
    "harness.judge": {"scenes", "translators", "reference_renderer", "harness.renderers"},
    "harness.errors": {"harness.renderers"},
    # a link met under the output folder is a usage error (report/output_dir.py)
    "harness.report": {"scenes", "translators", "harness.errors", "harness.judge", "harness.renderers"},
    # the pipeline's self-test writes a scene as an OpenSCAD program to plant the importer's faults
    "harness.studies": {
        "scenes",
        "translators",
        "reference_renderer",
        "harness.judge",
        "harness.renderers",
        "harness.report",
    },
    "harness.engine": {
        "scenes",
        "harness.errors",
        "harness.judge",
        "harness.renderers",
        "harness.report",
        "harness.studies",
    },
    "harness.fuzz": {
        "scenes",
        "translators",
        "harness.engine",
        "harness.judge",
        "harness.renderers",
        "harness.report",
        "harness.studies",
    },
    "harness.commands": {
        "scenes",
        "translators",
        "reference_renderer",
        *(f"harness.{p}" for p in ("engine", "errors", "fuzz", "judge", "renderers", "report", "studies")),
    },
    "harness.cli": {
        "scenes",
        "reference_renderer",
        "harness.commands",
        "harness.errors",
        "harness.renderers",
        "harness.report",  # its one-line errors are log lines (report.log_text)
    },
    "harness": set(),
    "api": {
        "scenes",
        "harness.cli",
        "harness.commands",
        "harness.errors",
        "harness.judge",
        "harness.renderers",
        "harness.report",
    },
}


def _part(module: str) -> str:
    """The part of csgcheck a module belongs to (a key of :data:`ALLOWED`)."""
    parts = module.split(".")
    if len(parts) == 1 or parts[1] in ("_api", "pytest_plugin", "__main__"):
        return "api"
    if parts[1] == "harness":
        return "harness" if len(parts) == 2 else f"harness.{parts[2]}"
    return parts[1]


def _modules() -> dict[str, Path]:
    out = {}
    for path in PACKAGE.rglob("*.py"):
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
        mine = _part(name)
        for t in targets:
            other = _part(t)
            if other != mine and other != "api" and other not in ALLOWED[mine]:
                bad.append(f"{name} imports {t}")
            if other == "api" and mine != "api":
                bad.append(f"{name} imports {t}")  # the public API is on top of everything
    assert bad == []


#: The judge's package, and its modules by stage (csgcheck/harness/judge/__init__.py).
JUDGE = "csgcheck.harness.judge"


def _stage_violations(graph: dict[str, set[str]], stages: tuple[tuple[str, ...], ...]) -> list[str]:
    """Each import of a judge module from a module of a later stage (a climb back up)."""
    stage_of = {f"{JUDGE}.{m}": k for k, names in enumerate(stages) for m in names}
    bad = []
    for name, targets in graph.items():
        if name not in stage_of:
            continue
        for t in targets:
            if t in stage_of and stage_of[t] > stage_of[name]:
                bad.append(f"{name} (stage {stage_of[name]}) imports {t} (stage {stage_of[t]})")
    return bad


def test_the_judge_is_one_package_whose_stages_import_only_downward():
    graph = _graph()
    judge = {n for n in graph if n.startswith(f"{JUDGE}.")}
    staged = {f"{JUDGE}.{m}" for names in STAGES for m in names}
    assert judge == staged  # every module of the judge has its stage, and every stage its module
    assert _stage_violations(graph, STAGES) == []
    # the renderers' adapters use the judge's lower stages, never its top (that runs them)
    top = {f"{JUDGE}.{m}" for m in STAGES[-1]}
    assert not [(n, t) for n, ts in graph.items() if n.startswith("csgcheck.harness.renderers") for t in ts & top]
    # the check has teeth: a diagnosis reaching up to the verdict, a metric reaching regions
    upward = {**graph, f"{JUDGE}.diagnose": graph[f"{JUDGE}.diagnose"] | {f"{JUDGE}.compare"}}
    assert _stage_violations(upward, STAGES) == [f"{JUDGE}.diagnose (stage 4) imports {JUDGE}.compare (stage 5)"]
    upward = {**graph, f"{JUDGE}.metrics": {f"{JUDGE}.regions"}}
    assert _stage_violations(upward, STAGES) == [f"{JUDGE}.metrics (stage 2) imports {JUDGE}.regions (stage 3)"]


def test_the_judge_names_no_renderer():
    """The judge imports the renderers' protocol and registry, never one adapter's module."""
    graph = _graph()
    adapters = {
        f"csgcheck.harness.renderers.{m}"
        for m in ("povray", "povray_limits", "openscad", "openscad_limits", "mesh", "reference", "external")
    }
    assert [(n, t) for n, ts in graph.items() if n.startswith(JUDGE) for t in ts & adapters] == []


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
    assert (
        "csgcheck.translators.palette" in graph["csgcheck.translators.scad"]
        and "csgcheck.translators.palette" in graph["csgcheck.translators.mesh"]
    )
    assert "csgcheck.translators.scad" not in graph["csgcheck.translators.mesh"]


def _sources() -> dict[str, str]:
    return {name: path.read_text() for name, path in _modules().items()}


def test_outside_programs_start_in_one_module_and_povray_in_one_renderer():
    sources = _sources()
    starts = sorted(n for n, s in sources.items() if "import subprocess" in s or "Popen(" in s or "os.system" in s)
    assert starts == ["csgcheck.harness.renderers.process"]
    povray = sorted(n for n, s in sources.items() if 'find("povray")' in s or "'povray'" in s)
    assert povray == ["csgcheck.harness.renderers.povray"]
    openscad = sorted(n for n, s in sources.items() if 'find("openscad")' in s)
    assert openscad == ["csgcheck.harness.renderers.openscad"]
    translators = {n: ts for n, ts in _graph().items() if n.startswith("csgcheck.translators")}
    assert translators and not any(".renderers" in t for ts in translators.values() for t in ts)


def test_csgcheck_render_imports_neither_the_judge_nor_the_adapters(tmp_path):
    """``csgcheck render`` is what a user's renderer contract and the self-test start hundreds
    of times: it imports its own subcommand's module only (``commands.modules``), and the
    renderers' package gives its adapters on first use, so none of the judge (scipy,
    matplotlib: 0.6 CPU-seconds a process) is imported."""
    import subprocess
    import sys

    from csgcheck.harness.commands import render_cmd
    from csgcheck.harness.renderers import external

    proc = subprocess.run(
        [sys.executable, "-X", "importtime", "-m", "csgcheck", "render", "goruntu2", "--size", "16x12"]
        + ["-o", str(tmp_path / "g.png")],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert proc.returncode == 0, proc.stderr[-2000:]
    imported = {line.split("|")[-1].strip() for line in proc.stderr.splitlines() if line.startswith("import time")}
    assert "csgcheck.reference_renderer.raycast" in imported  # what it does need
    heavy = {"scipy", "matplotlib", "csgcheck.harness.judge.compare", "csgcheck.harness.renderers.povray"}
    assert not heavy & imported
    assert render_cmd.LAMP_PNG == external.LAMP_ID  # the contract's value, from scenes/ids.py for both
