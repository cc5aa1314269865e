"""The table of the judge's thresholds (csgcheck/harness/judge/thresholds.py, issue 22): every numeric
constant of the judge's modules is in it, with its value and a source of a kind that can be
checked; a constant added without a source fails here."""

from __future__ import annotations

import ast
import importlib
import math
import re
from pathlib import Path

import pytest

from csgcheck.harness.judge import thresholds
from csgcheck.harness.judge.thresholds import Basis

ROOT = Path(__file__).resolve().parent.parent


def _numeric(node: ast.AST) -> bool:
    """Whether an assigned value is a number (or a tuple of numbers), not a name's enum,
    string or set."""
    if isinstance(node, ast.Tuple):
        return all(_numeric(e) for e in node.elts)
    if isinstance(node, ast.Constant):
        return isinstance(node.value, (int, float)) and not isinstance(node.value, bool)
    if isinstance(node, (ast.BinOp, ast.UnaryOp)):
        return all(_numeric(n) for n in ast.iter_child_nodes(node) if not isinstance(n, (ast.operator, ast.unaryop)))
    if isinstance(node, ast.Call):  # float(np.finfo(np.float32).eps)
        return isinstance(node.func, ast.Name) and node.func.id in ("float", "int")
    if isinstance(node, ast.Attribute):  # math.pi
        return isinstance(node.value, ast.Name) and node.value.id == "math"
    return False


def _constants(module: str) -> list[str]:
    """The module-level UPPER_CASE names of ``module`` bound to numbers."""
    return _constants_in(ROOT / (module.replace(".", "/") + ".py"))


def _constants_in(path: Path) -> list[str]:
    out = []
    for node in ast.parse(path.read_text()).body:
        if isinstance(node, (ast.Assign, ast.AnnAssign)) and node.value is not None:
            targets = node.targets if isinstance(node, ast.Assign) else [node.target]
            for t in targets:
                names = [t] if isinstance(t, ast.Name) else list(t.elts) if isinstance(t, ast.Tuple) else []
                values = node.value.elts if isinstance(t, ast.Tuple) and isinstance(node.value, ast.Tuple) else None
                for k, n in enumerate(names):
                    value = values[k] if values is not None else node.value
                    if isinstance(n, ast.Name) and n.id.isupper() and _numeric(value):
                        out.append(n.id)
    return out


@pytest.mark.parametrize("module", thresholds.MODULES)
def test_every_constant_of_the_judge_is_in_the_table_with_its_value(module):
    names = _constants(module)
    live = importlib.import_module(module)
    missing = [n for n in names if thresholds.lookup(module, n) is None]
    assert missing == [], f"{module}: {missing} have no source in csgcheck/harness/judge/thresholds.py"
    for name in names:
        entry = thresholds.lookup(module, name)
        value = getattr(live, name)
        if isinstance(value, tuple):
            assert all(math.isclose(a, b, rel_tol=1e-12) for a, b in zip(value, entry.value, strict=True)), name
        else:
            assert math.isclose(value, entry.value, rel_tol=1e-12), (name, value, entry.value)


def test_the_table_lists_nothing_that_is_not_there():
    for entry in thresholds.TABLE:
        assert entry.name in _constants(entry.module), f"{entry.module}.{entry.name} is in the table only"


def test_each_source_is_of_a_kind_that_can_be_checked():
    """A tool's value names a file (with a line or a function) or a specification; a
    measured one names the benchmarks/ script that reproduces it, which names the constant;
    a formula says how it is computed."""
    for entry in thresholds.TABLE:
        where = f"{entry.module}.{entry.name}"
        if entry.basis is Basis.TOOL:
            assert re.search(r"\.(h|cc|cpp):\d+|\.(h|cpp) \w+|specification|\(DBL", entry.source), where
        elif entry.basis is Basis.MEASURED:
            script = ROOT / entry.script
            assert entry.script.startswith("benchmarks/") and script.is_file(), where
            assert entry.name in script.read_text(), f"{entry.script} does not measure {entry.name}"
        elif entry.basis is Basis.THESIS:
            assert "thesis" in entry.source, where
        assert entry.source, where


def test_a_new_constant_without_a_source_fails(tmp_path):
    """The check itself: of a module's constants, a new number is found and has no entry;
    names and strings are not thresholds."""
    fake = tmp_path / "fake_judge.py"
    fake.write_text("MIN_AREA = 3\nNEW_CUT = 0.25\nNAME = 'x'\nLOW, HIGH = 0.1, 2.0**-3\nKINDS = ('A',)\n")
    assert _constants_in(fake) == ["MIN_AREA", "NEW_CUT", "LOW", "HIGH"]
    assert thresholds.lookup("harness.fake_judge", "NEW_CUT") is None
