"""Candidates for a tracer that uses the SIMD lanes (issue 13), measured on one loop.

The reference's span-list kernel runs one ray per work item, and PoCL's work-item loops
are not vectorised ("loop not vectorized: control flow cannot be substituted for a
select", ``POCL_VECTORIZER_REMARKS=1``), so fp32 runs no faster than fp64. This measures
the nearest-hit loop over N spheres (RT Gems ch. 7's stable test, as ``kernels/sphere.cl``)
three ways, for the rays of a 1920x1200 image from one eye:

- ``scalar``: one ray per work item with the test's early out, as the reference does;
- ``select``: one ray per work item, branch-free (``select``), for PoCL's implicit
  vectorisation of the work-item loop;
- ``packet``: a packet of 16 (fp32) or 8 (fp64) rays per work item in OpenCL vector types,
  lanes masked by ``select`` (one 512-bit AVX-512 register of either).

Prints ray-sphere tests per second and each candidate against ``scalar``; every candidate's
nearest distances must equal the scalar loop's (to 1e-5 relative) but for at most
:data:`MAX_DISAGREEING` grazing rays. Run:
``.venv/bin/python benchmarks/simd_candidates.py [--spheres 9,64] [--repeats 5]``.
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from benchmarks.machine import describe  # noqa: E402

KERNELS = r"""
#ifdef REAL_DOUBLE
#pragma OPENCL EXTENSION cl_khr_fp64 : enable
typedef double real; typedef double3 real3; typedef double8 realw; typedef long8 maskw;
#define vloadw vload8
#define vstorew vstore8
#define W 8
#else
typedef float real; typedef float3 real3; typedef float16 realw; typedef int16 maskw;
#define vloadw vload16
#define vstorew vstore16
#define W 16
#endif

__kernel void scalar(__global const real *sph, int n, __global const real *dx, __global const real *dy,
                     __global const real *dz, real ex, real ey, real ez, __global real *out) {
    int i = get_global_id(0);
    real3 d = (real3)(dx[i], dy[i], dz[i]), e = (real3)(ex, ey, ez);
    real best = INFINITY;
    for (int k = 0; k < n; ++k) {
        real3 f = e - (real3)(sph[4 * k], sph[4 * k + 1], sph[4 * k + 2]);
        real r = sph[4 * k + 3], b = dot(f, d);
        real3 l = f - b * d;
        real disc = r * r - dot(l, l);
        if (!(disc > 0)) continue;
        real c = dot(f, f) - r * r;
        real q = -(b + copysign(sqrt(disc), b));
        real t0 = fmin(c / q, q);
        if (t0 > 0 && t0 < best) best = t0;
    }
    out[i] = best;
}

__kernel void select_loop(__global const real *sph, int n, __global const real *dx, __global const real *dy,
                          __global const real *dz, real ex, real ey, real ez, __global real *out) {
    int i = get_global_id(0);
    real3 d = (real3)(dx[i], dy[i], dz[i]), e = (real3)(ex, ey, ez);
    real best = INFINITY;
    for (int k = 0; k < n; ++k) {
        real3 f = e - (real3)(sph[4 * k], sph[4 * k + 1], sph[4 * k + 2]);
        real r = sph[4 * k + 3], b = dot(f, d);
        real3 l = f - b * d;
        real disc = r * r - dot(l, l);
        real c = dot(f, f) - r * r;
        real q = -(b + copysign(sqrt(fmax(disc, (real)0)), b));
        real t0 = fmin(c / q, q);
        best = (disc > 0 && t0 > 0 && t0 < best) ? t0 : best;
    }
    out[i] = best;
}

__kernel void packet(__global const real *sph, int n, __global const real *dx, __global const real *dy,
                     __global const real *dz, real ex, real ey, real ez, __global real *out) {
    int i = get_global_id(0);
    realw x = vloadw(i, dx), y = vloadw(i, dy), z = vloadw(i, dz);
    realw best = (realw)(INFINITY);
    for (int k = 0; k < n; ++k) {
        real fx = ex - sph[4 * k], fy = ey - sph[4 * k + 1], fz = ez - sph[4 * k + 2], r = sph[4 * k + 3];
        real c = fx * fx + fy * fy + fz * fz - r * r;
        realw b = fx * x + fy * y + fz * z;
        realw lx = fx - b * x, ly = fy - b * y, lz = fz - b * z;
        realw disc = r * r - (lx * lx + ly * ly + lz * lz);
        realw q = -(b + copysign(sqrt(fmax(disc, (realw)(0))), b));
        realw t0 = fmin(c / q, q);
        maskw hit = (disc > (realw)(0)) & (t0 > (realw)(0)) & (t0 < best);
        best = select(best, t0, hit);
    }
    vstorew(best, i, out);
}
"""


#: Most rays of the 2.3 million whose hit may differ from the scalar loop's (grazing rays).
MAX_DISAGREEING = 100


def rays(size=(1920, 1200), flength=3.0):
    """Unit directions of a pinhole camera looking along +y, as three arrays."""
    w, h = size
    x = (np.arange(w) + 0.5) / w - 0.5
    y = 0.5 - (np.arange(h) + 0.5) / h
    xx, yy = np.meshgrid(x * 2 * w / h, y * 2)
    d = np.stack([xx, np.full_like(xx, flength), yy], axis=-1).reshape(-1, 3)
    return d / np.linalg.norm(d, axis=1, keepdims=True)


def spheres(n: int, seed: int = 0) -> np.ndarray:
    """``n`` spheres in front of the eye, spread over the view, as (x, y, z, r) rows."""
    rng = np.random.default_rng(seed)
    centres = np.column_stack([rng.uniform(-40, 40, n), rng.uniform(60, 140, n), rng.uniform(-25, 25, n)])
    return np.column_stack([centres, rng.uniform(3, 12, n)])


def measure(precision: str, n: int, repeats: int) -> dict[str, tuple[float, float]]:
    """Per candidate: median seconds and the rays disagreeing with ``scalar``."""
    import pyopencl as cl

    from csgcheck.reference_renderer import build

    device = build.get_device()
    ctx, queue = device.context, device.queue
    dtype = np.float64 if precision == "fp64" else np.float32
    opts = ["-DREAL_DOUBLE"] if precision == "fp64" else []
    prog = cl.Program(ctx, KERNELS).build(options=opts)
    d = rays().astype(dtype)
    m = len(d)
    mf = cl.mem_flags
    bufs = [cl.Buffer(ctx, mf.READ_ONLY | mf.COPY_HOST_PTR, hostbuf=np.ascontiguousarray(d[:, k])) for k in range(3)]
    sph = cl.Buffer(ctx, mf.READ_ONLY | mf.COPY_HOST_PTR, hostbuf=spheres(n).astype(dtype).ravel())
    out = cl.Buffer(ctx, mf.WRITE_ONLY, m * np.dtype(dtype).itemsize)
    width = 8 if precision == "fp64" else 16
    results: dict[str, tuple[float, float]] = {}
    reference = None
    for name in ("scalar", "select_loop", "packet"):
        kernel = getattr(prog, name)
        items = m // width if name == "packet" else m
        args = (sph, np.int32(n), *bufs, dtype(0), dtype(0), dtype(0), out)
        times = []
        for _ in range(repeats + 1):
            t0 = time.perf_counter()
            kernel(queue, (items,), (16,), *args)
            queue.finish()
            times.append(time.perf_counter() - t0)
        got = np.empty(m, dtype)
        cl.enqueue_copy(queue, got, out)
        if reference is None:
            reference = got
        results[name] = (statistics.median(times[1:]), disagreeing(reference, got))
    return results


def disagreeing(reference: np.ndarray, got: np.ndarray) -> int:
    """Rays whose nearest distance differs from the scalar loop's by more than 1e-5 of it,
    or that hit where it misses or the other way (a grazing ray's discriminant may round
    to either side of 0 when the arithmetic is ordered otherwise)."""
    both = np.isfinite(reference) & np.isfinite(got)
    off = np.zeros(len(got), bool)
    off[both] = np.abs(got[both] - reference[both]) > 1e-5 * np.abs(reference[both])
    return int((off | (np.isfinite(reference) != np.isfinite(got))).sum())


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--spheres", default="9,64")
    ap.add_argument("--repeats", type=int, default=5)
    args = ap.parse_args(argv)
    print(f"machine: {describe()}")
    print("\nSIMD candidates: nearest hit over N spheres for 1920x1200 rays (M tests/s; x = against scalar)")
    head = ("precision", "spheres", "scalar", "select", "packet", "select x", "packet x")
    print(f"{head[0]:<9} {head[1]:>7} " + " ".join(f"{h:>10}" for h in head[2:5]) + f" {head[5]:>9} {head[6]:>9}")
    for precision in ("fp32", "fp64"):
        for n in (int(x) for x in args.spheres.split(",")):
            r = measure(precision, n, args.repeats)
            tests = 1920 * 1200 * n / 1e6
            bad = {k: count for k, (_, count) in r.items() if count > MAX_DISAGREEING}
            if bad:
                print(f"{precision} {n}: rays disagreeing with the scalar loop: {bad}")
                return 1
            s, v, p = (r[k][0] for k in ("scalar", "select_loop", "packet"))
            rates = " ".join(f"{tests / t:10.0f}" for t in (s, v, p))
            print(f"{precision:<9} {n:>7} {rates} {s / v:8.2f}x {s / p:8.2f}x")
    return 0


if __name__ == "__main__":
    sys.exit(main())
