"""Record what csgcheck says, and show that two trees say the same (issue 38: a refactoring
changes no output).

``record`` runs the CLI of the ``csgcheck`` command it is given (a tree's venv) and keeps its
outputs as JSON:

- ``make report``'s run (``csgcheck report -o DIR/report``): every ``summary.json``;
- the self-test's rows (``csgcheck selftest --json`` of the bundled scenes, every fault);
- the fuzz findings of a fixed seed (``csgcheck fuzz --seed S --count N``: ``findings.json``).

``diff`` compares two recordings field by field and prints each difference, exit 1 if any.
What a run measures of itself (times, the folders it wrote) is left out: the keys in
:data:`IGNORED`; a citation of a source file that issue 38 moved reads as its new path
(:data:`MOVED`: a flag's detail names the module its reasoning is in).

Usage::

    python tools/same_outputs.py record BEFORE_TREE/.venv/bin/csgcheck /tmp/before
    python tools/same_outputs.py record .venv/bin/csgcheck /tmp/after
    python tools/same_outputs.py diff /tmp/before /tmp/after

The CLI is run from a scratch folder with the cache folders the environment names, so each
tree renders with its own code (``CSGCHECK_CACHE``, ``POCL_CACHE_DIR``).
"""

from __future__ import annotations

import argparse
import json
import os
import re
import subprocess
import sys
import tempfile
from pathlib import Path

#: Keys whose values are the run's own measurements or places, not what it found.
IGNORED = re.compile(
    r"(^|_)(seconds|second|time|times|timings|elapsed|duration|wall|started|finished|generated|date|path|paths|dir|host)$"
)
#: The scenes of the self-test's rows (the bundled ones).
SCENES = ("goruntu1", "goruntu2", "goruntu3", "features")
FUZZ_SEED, FUZZ_COUNT = 7, 24
JUDGE_MODULES = ("compare", "diagnose", "limits", "metrics", "plausibility", "silhouette", "thresholds")


def _run(cmd: list[str], cwd: Path) -> subprocess.CompletedProcess:
    print("$", " ".join(cmd), flush=True)
    return subprocess.run(cmd, cwd=cwd, capture_output=True, text=True)


def record(csgcheck: str, out: Path) -> None:
    out.mkdir(parents=True, exist_ok=True)
    work = Path(tempfile.mkdtemp(prefix="same-outputs-"))
    kept: dict[str, object] = {}
    report = _run([csgcheck, "report", "-o", str(work / "report"), "--jobs", "3"], work)
    kept["report_exit"] = report.returncode
    kept["report"] = {
        str(p.relative_to(work / "report")): json.loads(p.read_text())
        for p in sorted((work / "report").rglob("summary.json"))
    }
    selftest = _run([csgcheck, "selftest", *SCENES, "--json"], work)
    kept["selftest_exit"] = selftest.returncode
    kept["selftest"] = json.loads(selftest.stdout)
    fuzz = _run(
        [csgcheck, "fuzz", "--seed", str(FUZZ_SEED), "--count", str(FUZZ_COUNT), "-o", str(work / "fuzz")], work
    )
    kept["fuzz_exit"] = fuzz.returncode
    findings = work / "fuzz" / "findings.json"
    kept["fuzz"] = json.loads(findings.read_text()) if findings.exists() else fuzz.stderr
    log = work / "fuzz" / "scenes.jsonl"
    lines = [json.loads(line) for line in log.read_text().splitlines()] if log.exists() else []
    kept["fuzz_scenes"] = sorted(lines, key=lambda x: x.get("index", -1))  # written as they finish
    kept["tree"] = str(Path(csgcheck).resolve().parents[2])  # the tree of TREE/.venv/bin/csgcheck
    (out / "outputs.json").write_text(json.dumps(kept, indent=1, sort_keys=True))
    print(f"recorded {out / 'outputs.json'}")


#: Source files the outputs cite (a flag's detail names the module its reasoning is in) that
#: issue 38 moved under csgcheck/: a citation of the old path reads as one of the new.
MOVED = {
    **{f"harness/{m}.py": f"csgcheck/harness/judge/{m}.py" for m in JUDGE_MODULES},
    "harness/flags.py": "csgcheck/harness/judge/flags.py",
    "harness/renderers/": "csgcheck/harness/renderers/",
    "harness/": "csgcheck/harness/",
    "scenes/": "csgcheck/scenes/",
    "translators/": "csgcheck/translators/",
    "reference_renderer/": "csgcheck/reference_renderer/",
}


def _cited(text: str) -> str:
    """``text`` with its citations of moved source files as the new paths."""
    pattern = "|".join(re.escape(old) for old in sorted(MOVED, key=len, reverse=True))
    return re.sub(rf"(?<![\w/.])({pattern})", lambda m: MOVED[m.group(1)], text)


def _strip(value: object, places: tuple[str, ...]) -> object:
    if isinstance(value, dict):
        return {k: _strip(v, places) for k, v in value.items() if not IGNORED.search(str(k))}
    if isinstance(value, list):
        return [_strip(v, places) for v in value]
    if isinstance(value, str):
        for place in places:
            value = value.replace(place, "" if place.endswith("/") else "<run>")
        return _cited(re.sub(r"/tmp/same-outputs-[^/]+", "<run>", value))
    return value


def _differences(a: object, b: object, where: str = "") -> list[str]:
    if isinstance(a, dict) and isinstance(b, dict):
        out = []
        for k in sorted(set(a) | set(b)):
            if k not in a or k not in b:
                out.append(f"{where}/{k}: only in {'after' if k not in a else 'before'}")
            else:
                out.extend(_differences(a[k], b[k], f"{where}/{k}"))
        return out
    if isinstance(a, list) and isinstance(b, list) and len(a) == len(b):
        return [d for i, (x, y) in enumerate(zip(a, b)) for d in _differences(x, y, f"{where}[{i}]")]
    return [] if a == b else [f"{where}: {a!r} -> {b!r}"]


def _load(folder: Path) -> dict[str, object]:
    """A recording, its folders and its tree's root left out of every value: a bundled scene's
    ``source`` reads ``csgcheck/scenes/NAME.rt`` in either tree."""
    kept = json.loads((folder / "outputs.json").read_text())
    tree = kept.pop("tree", None)
    return _strip(kept, (str(folder),) + ((f"{tree}/",) if tree else ()))


def diff(before: Path, after: Path) -> int:
    a, b = _load(before), _load(after)
    found = _differences(a, b)
    for line in found:
        print(line)
    counts = {k: len(v) if isinstance(v, dict | list) else v for k, v in a.items()}
    print(f"{len(found)} difference(s); compared {counts}")
    return 1 if found else 0


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    sub = parser.add_subparsers(dest="command", required=True)
    r = sub.add_parser("record")
    r.add_argument("csgcheck", help="the csgcheck command of the tree to record")
    r.add_argument("out", type=Path)
    d = sub.add_parser("diff")
    d.add_argument("before", type=Path)
    d.add_argument("after", type=Path)
    args = parser.parse_args()
    if args.command == "record":
        record(os.path.abspath(args.csgcheck), args.out.resolve())
        return 0
    return diff(args.before, args.after)


if __name__ == "__main__":
    sys.exit(main())
