"""Speed side by side, printed as ratios (``make bench``).

1. The reference renderer against POV-Ray on every thesis scene at 1920x1200: pixel rates
   from POV-Ray's own trace time (its start-up does not count) and from its wall time; ours
   from the render call with the program built and cached, transfers included (colour
   only, as POV-Ray, and with the AOVs).
2. manifold3d + Embree against OpenSCAD's CGAL render at the same tessellation.
3. Cost against primitive count (10, 100, 1000 in a deep CSG tree and in a flat union, at
   640x400 and 1920x1200) and against resolution, POV-Ray beside it.
4. The kernel's arithmetic rate (a static count of floating-point operations per pixel)
   against this machine's peak as measured by an FMA kernel on the same OpenCL device
   (``benchmarks/peak.py``).

Every figure is a median of repeated runs; the machine is shared and noisy.
Usage: ``.venv/bin/python benchmarks/bench.py [--quick]``.
"""

from __future__ import annotations

import argparse
import dataclasses
import re
import statistics
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from benchmarks.machine import describe  # noqa: E402
from benchmarks.peak import measured_peak_gflops  # noqa: E402
from csgcheck import scenes
from csgcheck.harness.renderers import mesh as meshcast
from csgcheck.harness.renderers import openscad
from csgcheck.harness.renderers import povray as povray_tool
from csgcheck.reference_renderer import render
from csgcheck.scenes.model import Box, CsgLine, Material, Sphere
from csgcheck.scenes.request import RenderRequest
from csgcheck.translators import mesh, pov, scad


def median_time(fn, repeats: int) -> float:
    return statistics.median(fn() for _ in range(repeats))


#: Seconds of renders a figure of ours is the median of, at least: a render of a few
#: milliseconds is timed over enough renders (at most :data:`MOST_RENDERS`) that the shared
#: machine's hiccups stay out of the median (a 1000-sphere union at 640x400 rendered in
#: 3.8 ms or, when one of the two cores was away, in 7.3 ms, its time on one thread).
LEAST_SECONDS, MOST_RENDERS = 0.25, 100
#: Renders after the build that are not timed: the first ones after a build run slower
#: (8.4, 8.0, 5.9, then 3.1 ms for a 100-sphere union at 640x400).
WARM_RENDERS = 3
#: POV-Ray runs a figure is the median of, at least, where its trace takes under a tenth
#: of a second (its trace time then has the same hiccups).
LEAST_POVRAY_RUNS = 7


def _request(size, precision: str, aovs: bool = False) -> RenderRequest:
    return RenderRequest(size=size, precision=precision, aovs=aovs)


def _renders_for(seconds: float, least: int) -> int:
    """Renders of ``seconds`` each that make :data:`LEAST_SECONDS` (at least ``least``, at
    most :data:`MOST_RENDERS`)."""
    return max(least, min(MOST_RENDERS, int(LEAST_SECONDS / max(seconds, 1e-4))))


def _warm(scene, request: RenderRequest) -> float:
    """Build, cache and warm PoCL: the fastest of :data:`WARM_RENDERS` untimed renders."""
    return min(render(scene, request).seconds for _ in range(WARM_RENDERS))


def ours(scene, size, precision: str, repeats: int, aovs: bool = False) -> float:
    request = _request(size, precision, aovs)
    n = _renders_for(_warm(scene, request), repeats)
    return median_time(lambda: render(scene, request).seconds, n)


def povray(scene, size, repeats: int) -> tuple[float, float]:
    src = pov.translate(scene, "shaded", size).text
    runs = [povray_tool.run_povray(src, size, scene.name) for _ in range(repeats)]
    while len(runs) < LEAST_POVRAY_RUNS and statistics.median(r.trace_seconds for r in runs) < 0.1:
        runs.append(povray_tool.run_povray(src, size, scene.name))
    return statistics.median(r.trace_seconds for r in runs), statistics.median(r.wall_seconds for r in runs)


@dataclasses.dataclass(frozen=True)
class SideBySide:
    """POV-Ray and ours timed in turns (:func:`side_by_side`); seconds are medians.

    ``ratio`` is the median over the rounds of POV-Ray's trace over our render in that
    round: a phase of the shared machine that slows both (a core taken by another tenant:
    the 1000-sphere union at 640x400 renders in 3.8 ms, or 7.3 ms on one thread) falls on
    both sides of a round, not on one whole side of the table.
    """

    trace: float
    wall: float
    ours: dict[str, float]
    ratio: dict[str, float]


def side_by_side(scene, size, precisions: tuple[str, ...], repeats: int, aovs: bool = False) -> SideBySide:
    """Rounds of one POV-Ray run then, per precision, a batch of our renders (together as
    many as make :data:`LEAST_SECONDS`): ``repeats`` rounds, or :data:`LEAST_POVRAY_RUNS`
    where POV-Ray's first trace takes under a tenth of a second."""
    src = pov.translate(scene, "shaded", size).text
    requests = {p: _request(size, p, aovs) for p in precisions}
    warm = {p: _warm(scene, r) for p, r in requests.items()}
    runs = [povray_tool.run_povray(src, size, scene.name)]
    rounds = repeats if runs[0].trace_seconds >= 0.1 else max(repeats, LEAST_POVRAY_RUNS)
    batches: dict[str, list[list[float]]] = {p: [] for p in precisions}
    for k in range(rounds):
        if k:
            runs.append(povray_tool.run_povray(src, size, scene.name))
        for p, r in requests.items():
            n = -(-_renders_for(warm[p], rounds) // rounds)
            batches[p].append([render(scene, r).seconds for _ in range(n)])
    return SideBySide(
        trace=statistics.median(r.trace_seconds for r in runs),
        wall=statistics.median(r.wall_seconds for r in runs),
        ours={p: statistics.median(t for b in bs for t in b) for p, bs in batches.items()},
        ratio={
            p: statistics.median(r.trace_seconds / statistics.median(b) for r, b in zip(runs, bs))
            for p, bs in batches.items()
        },
    )


def section_povray(repeats: int, size=(1920, 1200)) -> None:
    px = size[0] * size[1]
    print(
        f"\n1. reference renderer vs {povray_tool.version()} at {size[0]}x{size[1]} (Mpixel/s; ratio = ours / POV-Ray; "
        "/trace: the median over rounds timed in turns)"
    )
    print(
        f"{'scene':<10} {'POV trace':>10} {'POV wall':>9} {'fp32':>8} {'fp64':>8} {'fp32+AOV':>9} "
        f"{'fp32/trace':>11} {'fp64/trace':>11} {'fp32/wall':>10} {'fp32/fp64':>10} {'fp32 peak':>10}"
    )
    for name in ("goruntu1", "goruntu2", "goruntu3"):
        s = scenes.load(name)
        both = side_by_side(s, size, ("fp32", "fp64"), repeats)
        trace, wall, (f32, f64) = both.trace, both.wall, (both.ours["fp32"], both.ours["fp64"])
        f32a = ours(s, size, "fp32", repeats, aovs=True)
        rate = lambda t: px / t / 1e6  # noqa: E731
        share = flops_per_pixel(s) * px / f32 / 1e9 / peak_gflops("fp32")
        print(
            f"{name:<10} {rate(trace):10.2f} {rate(wall):9.2f} {rate(f32):8.2f} {rate(f64):8.2f} {rate(f32a):9.2f} "
            f"{both.ratio['fp32']:10.1f}x {both.ratio['fp64']:10.1f}x {wall / f32:9.1f}x {f64 / f32:9.2f}x "
            f"{100 * share:9.2f}%"
        )
    print(
        "(fp32/fp64: the fp32 rate over the fp64 rate; fp32 peak: the static flop count of section 4 at the "
        "fp32 rate, as a share of the fp32 peak measured on this device by benchmarks/peak.py)"
    )


_CGAL_TIME = re.compile(r"Total rendering time:\s*(\d+):(\d+):([0-9.]+)")


def _mesh_once(s: scenes.Scene, tol_px: float, size) -> tuple[float, float, int]:
    """Seconds of manifold3d's mesh, of the mesh and Embree's cast, and the triangles."""
    t0 = time.perf_counter()
    ms = mesh.build(s, tol_px, size)
    tm = mesh.triangles(ms)
    t1 = time.perf_counter()
    cast = meshcast.cast(s, tm, size)
    return t1 - t0, t1 - t0 + cast.build_seconds + cast.trace_seconds, tm.count


def section_mesh(tol_px: float, size=(320, 200), repeats: int = 3) -> None:
    print(
        f"\n2. manifold3d + Embree vs {openscad.version()} CGAL render, same tessellation ({tol_px} px at "
        f"{size[0]}x{size[1]}); CGAL time as OpenSCAD reports it, once; ours the median of {repeats}"
    )
    print(
        f"{'scene':<10} {'triangles':>9} {'manifold':>9} {'+Embree':>8} {'CGAL':>8} {'CGAL/manifold':>14} {'CGAL/(m+E)':>11}"
    )
    for name in ("goruntu1", "goruntu2", "goruntu3", "features"):
        s = scenes.load(name)
        runs = [_mesh_once(s, tol_px, size) for _ in range(repeats)]
        manifold, t2 = statistics.median(r[0] for r in runs), statistics.median(r[1] for r in runs)
        count = runs[0][2]
        tr = scad.translate(s, tol_px, size)
        _, wall, err = openscad.run_openscad(tr.text, "out.stl", name, ["--export-format", "binstl"], timeout=900)
        m = _CGAL_TIME.search(err)
        cgal = int(m.group(1)) * 3600 + int(m.group(2)) * 60 + float(m.group(3)) if m else wall
        print(
            f"{name:<10} {count:9d} {manifold:8.3f}s {t2:7.3f}s {cgal:7.2f}s {cgal / manifold:13.0f}x {cgal / t2:10.0f}x"
        )


def _many(n: int, deep: bool) -> scenes.Scene:
    """n spheres: a flat union (standalone), or a deep tree (a slab minus a chain of spheres)."""
    base = scenes.load("goruntu2")
    mat = Material("M", "DUZ", (0.1, 0.1, 0.1), (0.6, 0.5, 0.4), (0.2, 0.2, 0.2), 10.0)
    k = int(round(n**0.5)) + 1
    prims = []
    for i in range(n - (1 if deep else 0)):
        x, y = i % k, i // k
        prims.append(Sphere((-200 + 400 * x / k, -100 + 400 * y / k, 40.0), 160 / k, "M", f"S{i}"))
    lines = []
    if deep:
        prims.insert(0, Box((-250.0, -150.0, 0.0), (500.0, 0.0, 0.0), (0.0, 500.0, 0.0), (0.0, 0.0, 60.0), "M", "SLAB"))
        prev, pc = "SLAB", "P"
        for i in range(n - 1):
            lines.append(CsgLine(prev, pc, f"S{i}", "P", "-", f"C{i}"))
            prev, pc = f"C{i}", "C"
    return dataclasses.replace(base, materials=(mat,), primitives=tuple(prims), csg=tuple(lines))


def section_scaling(repeats: int) -> None:
    print(
        "\n3a. cost against primitive count (seconds; ratio = POV trace / ours fp32, and / ours fp64, "
        "the median over rounds timed in turns)"
    )
    print(
        f"{'size':>10} {'primitives':>10} {'tree':<6} {'fp32':>8} {'fp64':>8} {'POV trace':>10} {'fp32':>7} {'fp64':>7}"
    )
    for w, h in ((640, 400), (1920, 1200)):
        for n in (10, 100, 1000):
            for deep in (False, True):
                s = _many(n, deep)
                both = side_by_side(s, (w, h), ("fp32", "fp64"), repeats)
                print(
                    f"{w}x{h:<5} {n:>10} {'deep' if deep else 'flat':<6} {both.ours['fp32']:8.4f} "
                    f"{both.ours['fp64']:8.4f} {both.trace:10.3f} {both.ratio['fp32']:6.1f}x {both.ratio['fp64']:6.1f}x"
                )
    s = scenes.load("goruntu1")
    print("\n3b. cost against resolution, thesis scene 1 (Mpixel/s)")
    print(f"{'size':>10} {'fp32':>8} {'fp64':>8} {'POV trace':>10}")
    for w, h in ((320, 200), (640, 400), (1280, 800), (1920, 1200), (3840, 2400)):
        f32, f64 = ours(s, (w, h), "fp32", repeats), ours(s, (w, h), "fp64", repeats)
        trace, _ = povray(s, (w, h), 1)
        print(f"{w}x{h:<5} {w * h / f32 / 1e6:8.2f} {w * h / f64 / 1e6:8.2f} {w * h / max(trace, 1e-3) / 1e6:10.2f}")


#: Floating-point operations of one span test per kind, counted from kernels/*.cl, and of a
#: bounding-box guard; shading of one lamp term; camera ray.
FLOPS = {
    "SPHERE": 22,
    "BOX": 45,
    "CYLINDER": 70,
    "CONE": 85,
    "GROUND": 8,
    "PLANE": 8,
    "bounds": 24,
    "shade": 60,
    "ray": 15,
}


def flops_per_pixel(s: scenes.Scene) -> int:
    """Static flop count of one pixel: every top-level solid tested by the primary ray and by
    one shadow feeler, each primitive once, four guards each, and the lamps' shading."""
    per_trace = sum(FLOPS[p.kind] for p in s.primitives) + 4 * FLOPS["bounds"]
    return FLOPS["ray"] + 2 * per_trace + FLOPS["shade"] * len(s.lamps)


_PEAK: dict[str, float] = {}


def peak_gflops(precision: str = "fp32") -> float:
    """This machine's peak through the renderer's OpenCL device, measured once a run
    (benchmarks/peak.py: FMA chains on one vector register's width)."""
    if precision not in _PEAK:
        _PEAK[precision] = measured_peak_gflops(precision)
    return _PEAK[precision]


def section_flops(repeats: int, size=(1920, 1200)) -> None:
    print(
        f"\n4. arithmetic rate at {size[0]}x{size[1]}: the static count of a pixel's work (every primitive tested "
        "by the camera ray and one feeler, no bounding culls, so an upper bound on the flops done) at the measured "
        "pixel rate, against the peak measured by benchmarks/peak.py on the same device"
    )
    print(f"{'scene':<10} {'precision':<9} {'flop/px':>8} {'GFLOP/s':>8} {'peak':>8} {'share':>7}")
    for name in ("goruntu1", "goruntu2", "goruntu3"):
        s = scenes.load(name)
        per_pixel = flops_per_pixel(s)
        for precision in ("fp32", "fp64"):
            t = ours(s, size, precision, repeats)
            achieved = per_pixel * size[0] * size[1] / t / 1e9
            peak = peak_gflops(precision)
            print(f"{name:<10} {precision:<9} {per_pixel:8d} {achieved:8.2f} {peak:8.1f} {100 * achieved / peak:6.2f}%")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="fewer repeats, smaller sweeps")
    ap.add_argument("--tolerance-px", type=float, default=0.25, help="tessellation for the CGAL comparison")
    args = ap.parse_args(argv)
    repeats = 3 if args.quick else 5
    print(f"machine: {describe()}")
    from csgcheck.reference_renderer import build

    print(f"OpenCL device: {build.get_device().description}")
    section_povray(repeats)
    section_mesh(args.tolerance_px, repeats=repeats)
    section_scaling(repeats)
    section_flops(repeats)
    return 0


if __name__ == "__main__":
    sys.exit(main())
