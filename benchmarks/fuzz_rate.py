"""Fuzzing throughput and the build-against-render trade of one-off scenes (``make bench``).

1. Build against render: for generated scenes (each one new, as in a fuzz run), the time to
   build the scene's specialised kernel program against the time to render it, and the render
   on the generic program (built once for every scene with the same options); the choice
   ``raycast.Program.AUTO`` makes from these figures.
2. Scenes per second of ``csgcheck fuzz`` (no reduction) on an embedded Dask LocalCluster of 1
   and of 2 workers, the same seed, and their ratio, POV-Ray beside the reference (each worker
   then runs ``fuzz.threads_per_worker`` scenes at once; the threads are printed).

Medians over the scenes; the machine is shared and noisy.
Usage: ``.venv/bin/python benchmarks/fuzz_rate.py [--scenes N]``.
"""

from __future__ import annotations

import argparse
import atexit
import os
import shutil
import statistics
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))
# an empty PoCL kernel cache of the run's own: every build is a real one, built as csgcheck builds
if "POCL_CACHE_DIR" not in os.environ:
    os.environ["POCL_CACHE_DIR"] = tempfile.mkdtemp(prefix="csgcheck-bench-pocl-")
    atexit.register(shutil.rmtree, os.environ["POCL_CACHE_DIR"], True)

from benchmarks.machine import describe  # noqa: E402
from csgcheck.harness.fuzz import campaign as fuzz
from csgcheck.harness.fuzz import generate
from csgcheck.harness.renderers import PovRay, Reference
from csgcheck.reference_renderer import build, program, raycast
from csgcheck.scenes.request import RenderRequest


def _build_and_render(packed, dev):
    import pyopencl as cl

    with tempfile.TemporaryDirectory() as tmp:  # an empty kernel cache: every build is a real one
        old = build.cache_dir
        build.cache_dir = lambda: Path(tmp)
        build._programs.clear()
        try:
            t0 = time.perf_counter()
            prog, _ = build.build(dev, raycast.kernel_source(packed), warm_up=raycast._warm_up)
            t1 = time.perf_counter()
            raycast._run(cl, dev, prog, packed, None, True)
            t2 = time.perf_counter()
        finally:
            build.cache_dir = old
    return t1 - t0, t2 - t1


def build_against_render(n: int, size: tuple[int, int]) -> None:
    dev = build.get_device()
    rows = []
    for i in range(n):
        s = generate.generate(1000, i, generate.GeneratorOptions(size=size))
        request = RenderRequest().resolved(s)
        special_build, special_render = _build_and_render(program.pack(s, request), dev)
        generic_build, generic_render = _build_and_render(program.pack(s, request, generic=True), dev)
        rows.append((special_build, special_render, generic_build, generic_render))
    sb, sr, gb, gr = (statistics.median(col) for col in zip(*rows))
    print(f"\n1. build against render, {n} generated scenes at {size[0]}x{size[1]} (medians, seconds)")
    print(f"   specialised: build {sb:.3f}, render {sr:.4f}  (build / render = {sb / sr:.0f})")
    print(f"   generic:     build {gb:.3f} once for every scene, render {gr:.4f}  (render x{gr / sr:.2f})")
    extra = max(gr - sr, 1e-9) / (size[0] * size[1])
    print(
        f"   the generic program pays off below {sb / extra / 1e6:.1f} Mpixel samples per scene "
        f"(raycast.GENERIC_MAX_PIXELS = {raycast.GENERIC_MAX_PIXELS / 1e6:.1f} M)"
    )


def throughput(n: int, size: tuple[int, int]) -> None:
    print(f"\n2. csgcheck fuzz, {n} scenes at {size[0]}x{size[1]}, no reduction (scenes per second)")
    for label, renderers in (
        ("reference", (Reference(program=raycast.Program.AUTO),)),
        ("reference + POV-Ray", (Reference(program=raycast.Program.AUTO), PovRay())),
    ):
        rates = {}
        for workers in (1, 2):
            options = fuzz.FuzzOptions(
                seed=7,
                count=n,
                renderers=renderers,
                generator=generate.GeneratorOptions(size=size),
                metamorphic=False,
                reduce_budget=0,
            )
            with tempfile.TemporaryDirectory() as tmp:
                result = fuzz.run(options, Path(tmp), workers=workers)
            rates[workers] = result.scenes / result.seconds
        print(
            f"   {label:<22} 1 worker {rates[1]:6.2f}, 2 workers {rates[2]:6.2f}, ratio {rates[2] / rates[1]:.2f} "
            f"({fuzz.threads_per_worker(renderers)} thread(s) a worker)"
        )


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--scenes", type=int, default=40)
    args = p.parse_args(argv)
    print(describe())
    build_against_render(min(args.scenes, 12), (96, 60))
    throughput(args.scenes, (96, 60))
    return 0


if __name__ == "__main__":
    sys.exit(main())
