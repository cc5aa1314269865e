"""Compare every reduced finding of a fuzz run again with the current code (issue 12's triage).

    .venv/bin/python tools/recheck_findings.py out/fuzz [--json out.json]

For each distinct finding of ``DIR/findings.json`` its ``reduced.rt`` is compared with the
renderers its signature names, and one line is printed: the signature, how many scenes had
it, the primitives before and after reduction, the status now (agree / explained /
unexplained / failed) and the diagnoses of its flags now. A finding that a fix or a new
prediction covers reads ``agree`` or ``explained``; the rest are the open ones.
"""

from __future__ import annotations

import argparse
import collections
import json
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))


def renderers_of(signature: list[str]) -> list[str]:
    """The renderers a signature names (``ref/pov`` or a failing ``scad``), the reference first."""
    names = ["ref"]
    for part in signature[1:3]:
        for name in str(part).split("/"):
            if name in ("pov", "scad", "mesh") and name not in names:
                names.append(name)
    return names if len(names) > 1 else ["ref", "pov", "scad", "mesh"]


def status_of(scene, signature: list[str]) -> tuple[str, collections.Counter]:
    """The finding's status now and the diagnoses (or failed transformations) behind it."""
    from csgcheck.harness.judge.compare import compare
    from csgcheck.harness.studies import metamorphic
    from csgcheck.scenes.request import RenderRequest

    if signature[0] == "metamorphic":  # the same check again, not a comparison
        failed = [r.name for r in metamorphic.check(scene) if not r.ok]
        return ("unexplained" if failed else "agree"), collections.Counter(failed)
    cmp = compare(scene, RenderRequest(), renderers_of(signature))
    return cmp.status, collections.Counter(flag.diagnosis_text for flag in cmp.flags)


def recheck(run: Path) -> list[dict]:
    from csgcheck import scenes

    rows = []
    for f in json.loads((run / "findings.json").read_text())["findings"]:
        scene = scenes.read(run / f["folder"] / "reduced.rt")
        try:
            status, diagnoses = status_of(scene, f["signature"])
        except Exception as exc:  # noqa: BLE001 - a crash is a finding of its own here
            status, diagnoses = f"crash: {type(exc).__name__}: {exc}", collections.Counter()
        rows.append(
            {
                "signature": "/".join(map(str, f["signature"])),
                "count": f["count"],
                "primitives": f"{f['primitives_before']}->{f['primitives_after']}",
                "status": status,
                "diagnoses": dict(diagnoses),
                "folder": f["folder"],
            }
        )
        print(
            f"{rows[-1]['signature']:<75} {f['count']:>3} {rows[-1]['primitives']:>6} {status:<12} "
            + ", ".join(f"{k} x{v}" for k, v in diagnoses.most_common()),
            flush=True,
        )
    return rows


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("run", type=Path, help="a fuzz run's output folder")
    parser.add_argument("--json", type=Path, help="write the rows here too")
    args = parser.parse_args(argv)
    rows = recheck(args.run)
    if args.json:
        args.json.write_text(json.dumps(rows, indent=1))
    by = collections.Counter(r["status"].split(":")[0] for r in rows)
    scenes_by = collections.Counter()
    for r in rows:
        scenes_by[r["status"].split(":")[0]] += r["count"]
    print(", ".join(f"{k}: {v} distinct / {scenes_by[k]} counted" for k, v in by.most_common()))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
