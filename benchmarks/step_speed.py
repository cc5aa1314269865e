"""Time of ``csgcheck convert --to step`` per bundled scene (issue 42, item 4): the exact
B-rep built by OpenCASCADE (``translators.brep.build``), the STEP written
(``translators.step.to_bytes``), and the round-trip check ``--check`` adds (the file read
back, ``translators.step_check.check``), each the best of ``--repeat`` runs in this process
(the first build pays OCP's import and initialisation, reported apart as ``first``).

Usage: ``.venv/bin/python benchmarks/step_speed.py [--repeat 3] [--scenes features,goruntu1]``.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from benchmarks.machine import describe  # noqa: E402
from csgcheck import scenes  # noqa: E402


def _best(fn, repeat: int) -> tuple[float, object]:
    best, out = float("inf"), None
    for _ in range(repeat):
        t = time.perf_counter()
        out = fn()
        best = min(best, time.perf_counter() - t)
    return best, out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--scenes", default=",".join(scenes.bundled()))
    args = ap.parse_args(argv)
    from csgcheck.translators import brep, step, step_check

    print(f"# STEP export: {describe()}; {brep.version()}")
    names = [n for n in args.scenes.split(",") if n]
    t = time.perf_counter()
    brep.build(scenes.load(names[0]))
    print(f"first build ({names[0]}, with OCP's start): {time.perf_counter() - t:.2f} s")
    print(f"{'scene':10} {'build s':>8} {'write s':>8} {'bytes':>9} {'check s':>8}  check")
    for name in names:
        scene = scenes.load(name)
        t_build, built = _best(lambda s=scene: brep.build(s), args.repeat)
        t_write, data = _best(lambda b=built, n=name: step.to_bytes(b, n), args.repeat)
        t_check, result = _best(lambda d=data, s=scene, b=built: step_check.check(s, step.read_bytes(d), b.bounds), 1)
        print(
            f"{name:10} {t_build:8.3f} {t_write:8.3f} {len(data):9d} {t_check:8.2f}  "
            f"{'ok' if result.ok else 'FAILED: ' + result.problems()[0]}"
        )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
