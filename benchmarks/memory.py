"""Peak memory of ``csgcheck render`` against the estimate it checks (issue 9).

Renders thesis scene 1 at 16384x16384 (colour only, then asks for the AOVs under a limit
they exceed) through the CLI in a child process, and prints the child's peak resident
set (``ru_maxrss``) beside the renderer's estimate and the limit in force. The colour of
a 16384^2 render is 3 GiB; the PNG is quantised and compressed a band of rows at a time,
so the peak stays close to it.

With ``--compare``, instead: the peak that ``csgcheck.harness.judge.compare.compare`` of thesis scene 1 with
every renderer holds per pixel (``tracemalloc``), at 320x200 and 640x400, beside the
``COMPARE_BYTES_PER_PIXEL`` the comparison refuses by.

Usage: ``.venv/bin/python benchmarks/memory.py [--size 16384x16384 | --compare]``.
"""

from __future__ import annotations

import argparse
import os
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from csgcheck.scenes.request import RenderRequest

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))


def run(args: list[str]) -> tuple[int, float, float, str]:
    """Exit code, wall seconds, peak RSS (GiB) of the child, and its last stderr line."""
    before = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss
    t0 = time.perf_counter()
    proc = subprocess.run([sys.executable, "-m", "csgcheck", *args], capture_output=True, text=True, cwd=ROOT)
    wall = time.perf_counter() - t0
    peak = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss
    if peak <= before:  # ru_maxrss of children is the largest so far: run this first
        peak = before
    tail = (proc.stderr.strip().splitlines() or proc.stdout.strip().splitlines() or [""])[-1]
    return proc.returncode, wall, peak / 2**20, tail


def compare_bytes_per_pixel(sizes=((320, 200), (640, 400))) -> int:
    """Print compare's traced peak per pixel against ``COMPARE_BYTES_PER_PIXEL``."""
    import tracemalloc

    from csgcheck import scenes
    from csgcheck.harness.judge.compare import COMPARE_BYTES_PER_PIXEL, compare

    s = scenes.load("goruntu1")
    for w, h in sizes:
        compare(s, RenderRequest(size=(w, h)))  # kernels built and tools warm: the peak is the comparison's
        tracemalloc.start()
        compare(s, RenderRequest(size=(w, h)))
        peak = tracemalloc.get_traced_memory()[1]
        tracemalloc.stop()
        print(
            f"compare goruntu1 at {w}x{h}: {peak / (w * h):.0f} bytes a pixel "
            f"(COMPARE_BYTES_PER_PIXEL {COMPARE_BYTES_PER_PIXEL})"
        )
    return 0


def main(argv=None) -> int:
    from csgcheck import scenes
    from csgcheck.reference_renderer import program, raycast

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--size", default="16384x16384")
    ap.add_argument("--compare", action="store_true", help="measure compare's bytes per pixel instead")
    opts = ap.parse_args(argv)
    if opts.compare:
        return compare_bytes_per_pixel()
    w, h = (int(x) for x in opts.size.split("x"))
    s = scenes.load("goruntu1")
    packed = program.pack(s, RenderRequest(size=(w, h)))
    limit = raycast.default_max_memory()
    est = raycast.estimate_memory(packed, aovs=False)
    est_aov = raycast.estimate_memory(packed, aovs=True)
    print(f"render goruntu1 at {w}x{h}: limit {limit / 2**30:.1f} GiB (half of this machine's memory)")
    with tempfile.TemporaryDirectory(prefix="csgcheck-mem-") as tmp:
        out = os.path.join(tmp, "big.png")
        rc, wall, peak, tail = run(["render", "goruntu1", "--size", opts.size, "-o", out])
        size = os.path.getsize(out) / 2**20 if os.path.exists(out) else 0
        print(
            f"  colour only: exit {rc}, {wall:.0f} s, peak RSS {peak:.2f} GiB, estimate {est / 2**30:.2f} GiB, "
            f"PNG {size:.0f} MiB"
        )
        limit_arg = f"{max(1, int(est_aov / 2**30) - 1)}G"
        rc, wall, _, tail = run(
            [
                "render",
                "goruntu1",
                "--size",
                opts.size,
                "-o",
                out + "2",
                "--aov",
                out + ".npz",
                "--max-memory",
                limit_arg,
            ]
        )
        print(f"  with AOVs under --max-memory {limit_arg}: exit {rc} in {wall:.1f} s: {tail}")
        print(
            f"  (estimate with AOVs {est_aov / 2**30:.2f} GiB; nothing was allocated: {not os.path.exists(out + '2')})"
        )
    return 0


if __name__ == "__main__":
    sys.exit(main())
