"""This machine's measured arithmetic peak through the renderer's own OpenCL device.

A kernel of nothing but fused multiply-adds on vectors of the device's native width (one
register: ``float16`` / ``double8`` on AVX-512, ``float8`` / ``double4`` on AVX2; a wider
vector spills, 12 chains of ``float16`` measured 27.6 GFLOP/s on an AVX2 EPYC, as many as
of ``double8``), with :data:`CHAINS` independent chains per work item so that the FMA
units' latency is hidden, launched over many work groups on PoCL's CPU device,
as the renderer is. Its rate is the most this compiler and device deliver; the renderer's
share of it (``bench.py`` section 4) is then measured against what it could reach, not
against a clock and unit count read off a data sheet.

Usage: ``.venv/bin/python benchmarks/peak.py``.
"""

from __future__ import annotations

import statistics
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from csgcheck.reference_renderer import build

#: Independent FMA chains per work item: an FMA's latency (4 cycles on AVX-512 cores)
#: times the FMA units (2) is 8 in flight; more leaves no unit idle.
CHAINS = 12
#: Loop trips per work item and work items per launch: about 0.1 s a launch here.
ITERATIONS = 4096
WORK_ITEMS = 4096

_SOURCE = """
#define CAT_(a, b) a##b
#define CAT(a, b) CAT_(a, b)
#ifdef REAL_DOUBLE
#pragma OPENCL EXTENSION cl_khr_fp64 : enable
typedef CAT(double, WIDTH) V; typedef double S;
#else
typedef CAT(float, WIDTH) V; typedef float S;
#endif
__kernel void fma_peak(__global S *out, int iterations) {
    S seed = (S)get_global_id(0) * (S)1e-9;
    V b = (V)((S)0.9999999), c = (V)((S)1e-7);
    V a0 = (V)(seed), a1 = a0 + (S)1, a2 = a0 + (S)2, a3 = a0 + (S)3, a4 = a0 + (S)4, a5 = a0 + (S)5;
    V a6 = a0 + (S)6, a7 = a0 + (S)7, a8 = a0 + (S)8, a9 = a0 + (S)9, a10 = a0 + (S)10, a11 = a0 + (S)11;
    for (int i = 0; i < iterations; ++i) {
        a0 = fma(a0, b, c); a1 = fma(a1, b, c); a2 = fma(a2, b, c); a3 = fma(a3, b, c);
        a4 = fma(a4, b, c); a5 = fma(a5, b, c); a6 = fma(a6, b, c); a7 = fma(a7, b, c);
        a8 = fma(a8, b, c); a9 = fma(a9, b, c); a10 = fma(a10, b, c); a11 = fma(a11, b, c);
    }
    V s = a0 + a1 + a2 + a3 + a4 + a5 + a6 + a7 + a8 + a9 + a10 + a11;
    S t = (S)0;
    for (int k = 0; k < WIDTH; ++k) t += ((S *)&s)[k];
    out[get_global_id(0)] = t;
}
"""


def measured_peak_gflops(precision: str = "fp32", repeats: int = 5) -> float:
    """Median GFLOP/s of the FMA kernel (2 flops a lane an FMA) over ``repeats`` launches."""
    import pyopencl as cl

    device = build.get_device()
    d = device.device
    width = d.native_vector_width_double if precision == "fp64" else d.native_vector_width_float
    options = [f"-DWIDTH={width}", *(["-DREAL_DOUBLE"] if precision == "fp64" else [])]
    program = cl.Program(device.context, _SOURCE).build(options=options)
    kernel = cl.Kernel(program, "fma_peak")
    dtype = np.float64 if precision == "fp64" else np.float32
    out = cl.Buffer(device.context, cl.mem_flags.WRITE_ONLY, WORK_ITEMS * np.dtype(dtype).itemsize)
    kernel.set_args(out, np.int32(ITERATIONS))
    flops = 2.0 * width * CHAINS * ITERATIONS * WORK_ITEMS

    def launch() -> float:
        t0 = time.perf_counter()
        cl.enqueue_nd_range_kernel(device.queue, kernel, (WORK_ITEMS,), (16,))
        device.queue.finish()
        return time.perf_counter() - t0

    launch()  # PoCL compiles the work-group function at the first launch
    return flops / statistics.median(launch() for _ in range(repeats)) / 1e9


def main() -> int:
    for precision in ("fp32", "fp64"):
        print(f"{precision} peak, measured: {measured_peak_gflops(precision):.1f} GFLOP/s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
