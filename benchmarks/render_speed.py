"""Reference renderer speed: Mpixel/s at 1920x1200 per thesis scene, fp32 and fp64.

The program is built (and cached) by a warm-up render first; each figure is the median
of repeated render calls, transfers included. Run: ``make bench`` or
``.venv/bin/python benchmarks/render_speed.py [--repeats N] [--size WxH]``.
"""

from __future__ import annotations

import argparse
import statistics
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from benchmarks.machine import describe  # noqa: E402
from csgcheck import scenes
from csgcheck.reference_renderer import render
from csgcheck.scenes.request import RenderRequest


def measure(scene, size, precision: str, repeats: int) -> tuple[float, object]:
    """Median seconds of ``repeats`` renders after one warm-up."""
    result = render(scene, RenderRequest(size=size, precision=precision))
    times = []
    for _ in range(repeats):
        result = render(scene, RenderRequest(size=size, precision=precision))
        times.append(result.seconds)
    return statistics.median(times), result


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--size", default="1920x1200")
    args = ap.parse_args(argv)
    w, h = (int(x) for x in args.size.split("x"))
    first = None
    rows = []
    for name in ("goruntu1", "goruntu2", "goruntu3"):
        scene = scenes.load(name)
        for precision in ("fp32", "fp64"):
            seconds, result = measure(scene, (w, h), precision, args.repeats)
            first = first or result
            rows.append((name, precision, seconds, w * h / seconds / 1e6))
    print(f"machine: {describe()}")
    print(f"OpenCL device: {first.device}")
    print(f"reference renderer at {w}x{h}, median of {args.repeats} (program cached, transfers included)")
    print(f"{'scene':<10} {'precision':<9} {'seconds':>8} {'Mpixel/s':>9}")
    for name, precision, seconds, rate in rows:
        print(f"{name:<10} {precision:<9} {seconds:8.3f} {rate:9.2f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
