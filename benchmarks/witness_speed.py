"""The second witnesses' speed beside POV-Ray's (``make bench``, issue 42).

Per bundled scene, at one size, the median wall time of a whole render (the picture and,
where the renderer has them, its IDs: what ``compare`` asks of it) by POV-Ray, by the
exact OpenCASCADE renderer (``occt``) and by Mitsuba 3 on the manifold mesh (``mitsuba``),
printed with each one's ratio to POV-Ray's wall time in the same round (a round runs the
renderers one after the other, so a slow phase of the shared machine falls on all of
them). A witness not installed is printed with the extra that installs it.

Usage: ``.venv/bin/python benchmarks/witness_speed.py [--size 320x200] [--repeats 3]``.
"""

from __future__ import annotations

import argparse
import statistics
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from benchmarks.machine import describe  # noqa: E402
from csgcheck import scenes  # noqa: E402
from csgcheck.harness.renderers import builtin  # noqa: E402
from csgcheck.scenes.request import RenderRequest  # noqa: E402

#: What ``compare`` asks of each renderer: its picture and its IDs.
BASE = "pov"
WITNESSES = ("occt", "mitsuba")
SCENES = ("features", "goruntu1", "goruntu2", "goruntu3")


def _size(text: str) -> tuple[int, int]:
    w, _, h = text.partition("x")
    return int(w), int(h)


def rounds(scene, names: tuple[str, ...], size, repeats: int) -> dict[str, list[float] | str]:
    """``repeats`` rounds of one render per renderer (after one untimed render each, which
    starts the tool and fills its caches); a renderer that fails gives its failure."""
    request = RenderRequest(size=size, aovs=True, shaded=True)
    renderers = {n: builtin(n) for n in names}
    out: dict[str, list[float] | str] = {}
    for n, r in renderers.items():
        first = r.render(scene, request)
        out[n] = [] if first.ok else (first.failure or "failed").splitlines()[0]
    for _ in range(repeats):
        for n, r in renderers.items():
            if isinstance(out[n], list):
                out[n].append(r.render(scene, request).seconds)
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--size", type=_size, default=(320, 200))
    ap.add_argument("--repeats", type=int, default=3)
    args = ap.parse_args(argv)
    print(f"machine: {describe()}")
    names = (BASE, *WITNESSES)
    for n in names:
        print(f"{n:<8} {builtin(n).version()}")  # "missing (pip install ...)" where one is not installed
    w, h = args.size
    print(f"\nwitnesses' speed, {w}x{h}, picture and IDs (median wall seconds; ratio: POV-Ray's time over theirs)")
    print(f"{'scene':<10} {'POV-Ray':>9}" + "".join(f" {n:>9} {'ratio':>7}" for n in WITNESSES))
    for name in SCENES:
        times = rounds(scenes.load(name), names, args.size, args.repeats)
        base = times[BASE]
        row = f"{name:<10} " + (f"{statistics.median(base):9.2f}" if isinstance(base, list) else f"{'failed':>9}")
        for n in WITNESSES:
            t = times[n]
            if not isinstance(t, list):
                row += f" {'failed':>9} {'':>7}"
                continue
            ratio = statistics.median(b / x for b, x in zip(base, t)) if isinstance(base, list) else float("nan")
            row += f" {statistics.median(t):9.2f} {ratio:7.2f}"
        print(row)
        for n in names:
            if not isinstance(times[n], list):
                print(f"  {n}: {times[n]}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
