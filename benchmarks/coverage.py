"""What each comparison of a report compared (issue 39): per scene and renderer, the share
of the pixels showing the model that were judged pixel by pixel (``compare.Coverage``), and
the share of the picture the model shows on; the lowest of each, against the floors the
judge holds (``compare.COVERAGE_FLOOR``, ``compare.MIN_MODEL_SHARE``).

Usage: ``make report`` (or ``csgcheck report ... -o DIR``), then
``.venv/bin/python benchmarks/coverage.py [DIR/summary.json]`` (default
``reports/summary.json``). It renders nothing: it reads what the report measured.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))


def rows(summary: dict) -> list[tuple[str, str, str, float, int, bool]]:
    """(scene, renderer, category, share, shown pixels, checked) for every coverage in a
    report's summary."""
    out = []
    for s in summary["scenes"]:
        for category in ("classification", "shading"):
            for r, figures in (s.get(category) or {}).items():
                cov = figures.get("coverage")
                if cov is not None:
                    out.append((s["scene"], r, category, cov["share"], cov["shown"], cov["checked"]))
    return out


def main(argv: list[str] | None = None) -> int:
    from csgcheck.harness.judge.compare import COVERAGE_FLOOR, MIN_MODEL_SHARE

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("summary", nargs="?", default="reports/summary.json")
    args = ap.parse_args(argv)
    summary = json.loads(Path(args.summary).read_text())
    table = rows(summary)
    print(f"{'scene':<24} {'renderer':<10} {'category':<15} {'compared':>9} {'of px':>7}")
    for scene, r, category, share, shown, checked in table:
        mark = "" if checked else "  not checked"
        print(f"{scene:<24} {r:<10} {category:<15} {100 * share:8.1f} % {shown:>7}{mark}")
    for category in ("classification", "shading"):
        of = [row for row in table if row[2] == category]
        if of:
            low = min(of, key=lambda row: row[3])
            print(f"lowest {category}: {100 * low[3]:.1f} % ({low[0]}, {low[1]}); floor {100 * COVERAGE_FLOOR:.0f} %")
    size = summary["scenes"][0]["size"] if summary["scenes"] else [0, 0]
    print(f"model floor: {100 * MIN_MODEL_SHARE:.1f} % of the picture ({MIN_MODEL_SHARE * size[0] * size[1]:.0f} px)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
