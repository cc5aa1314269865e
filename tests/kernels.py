"""Host side of the test-only kernels in csgcheck/reference_renderer/kernels/debug.cl and debug_spans.cl."""

from __future__ import annotations

import numpy as np
import pyopencl as cl

from csgcheck.reference_renderer import build, layout, program, raycast
from csgcheck.scenes import Scene
from csgcheck.scenes.request import RenderRequest

PAIR_SPANS = 8
OP_CODES = {"+": program.OP_UNION, "*": program.OP_INTER, "-": program.OP_DIFF}


def _dtype(precision: str):
    return np.float64 if precision == "fp64" else np.float32


def _launch(dev, prog, name: str, n: int, args: list, cap: int, dt, items: int | None = None):
    """Run kernel ``name`` for ``n`` rays or pairs (in ``items`` work items, default ``n``)
    with ``args``, then three outputs (a count, span ends and surface codes of up to ``cap``
    spans per ray); returns the span lists."""
    ctx, q, mf = dev.context, dev.queue, cl.mem_flags
    n_out = np.zeros(n, np.int32)
    o_t = np.zeros((n, cap, 2), dt)
    o_c = np.zeros((n, cap, 2), np.int32)
    outs = [cl.Buffer(ctx, mf.WRITE_ONLY, x.nbytes) for x in (n_out, o_t, o_c)]
    kern = cl.Kernel(prog, name)
    kern.set_args(*args, *outs)  # the input buffers in args stay alive until finish()
    cl.enqueue_nd_range_kernel(q, kern, (items or n,), None)
    for host, dev_buf in zip((n_out, o_t, o_c), outs, strict=True):
        cl.enqueue_copy(q, host, dev_buf)
    q.finish()
    return [
        [(float(o_t[k, i, 0]), int(o_c[k, i, 0]), float(o_t[k, i, 1]), int(o_c[k, i, 1])) for i in range(n_out[k])]
        for k in range(n)
    ]


def _buffer(dev, x: np.ndarray):
    return cl.Buffer(dev.context, cl.mem_flags.READ_ONLY | cl.mem_flags.COPY_HOST_PTR, hostbuf=np.ascontiguousarray(x))


def _program(defines: dict[str, str], files: list[str]):
    dev = build.get_device()
    prog, _ = build.build(dev, build.source(defines, files))
    return dev, prog


def combine_lists(pairs, precision: str = "fp64", tol: float = 1e-9, packet: bool = False):
    """Run the kernel's COMBINE on ``pairs`` of (op, A, B) with A, B lists of
    (t0, c0, t1, c1); returns the result lists in the same form. ``packet``: the packet
    tracer's (packet_csg.cl, LANES pairs a work item; the lists must be regular, as the
    tracer's are), else csg.cl's."""
    defines = {"MAX_STACK": "2", "SPAN_CAP": str(4 * PAIR_SPANS), "PAIR_SPANS": str(PAIR_SPANS)}
    defines.update(layout.defines())
    if precision == "fp64":
        defines["REAL_DOUBLE"] = "1"
    files = ["real.h", "csg.cl", "debug.cl"]
    if packet:
        defines["PACKET_SPANS"] = str(2 * PAIR_SPANS)
        files = ["real.h", "csg.cl", "packet.h", "packet_csg.cl", "debug.cl"]
    dev, prog = _program(defines, files)
    n = len(pairs)
    dt = _dtype(precision)
    ops = np.array([OP_CODES[op] for op, _, _ in pairs], np.int32)
    na = np.array([len(a) for _, a, _ in pairs], np.int32)
    nb = np.array([len(b) for _, _, b in pairs], np.int32)
    a_t = np.zeros((n, PAIR_SPANS, 2), dt)
    b_t = np.zeros((n, PAIR_SPANS, 2), dt)
    a_c = np.zeros((n, PAIR_SPANS, 2), np.int32)
    b_c = np.zeros((n, PAIR_SPANS, 2), np.int32)
    for k, (_, a, b) in enumerate(pairs):
        for arr_t, arr_c, lst in ((a_t, a_c, a), (b_t, b_c, b)):
            for i, (t0, c0, t1, c1) in enumerate(lst):
                arr_t[k, i] = (t0, t1)
                arr_c[k, i] = (c0, c1)
    inputs = [_buffer(dev, x) for x in (ops, na, nb, a_t, a_c, b_t, b_c)]
    if not packet:
        return _launch(dev, prog, "combine_pairs", n, [*inputs, dt(tol)], 2 * PAIR_SPANS, dt)
    lanes = program.packet_lanes(precision)
    args = [*inputs, dt(tol), np.int32(n)]
    return _launch(dev, prog, "combine_pairs_packet", n, args, 2 * PAIR_SPANS, dt, items=-(-n // lanes))


def root_spans(
    scene: Scene,
    origins: np.ndarray,
    directions: np.ndarray,
    precision: str = "fp64",
    tmin: float = -np.inf,
    relative_tolerance: float | None = None,
):
    """The span list of the scene's first top-level solid along each ray (t0, c0, t1, c1), as
    the render computes it (the scene's generated ``trace_packet``, or the interpreter's
    ``trace_scene`` when the scene is packed for it)."""
    packed = program.pack(scene, RenderRequest(precision=precision, csg_tolerance=relative_tolerance))
    packed.defines["PAIR_SPANS"] = str(PAIR_SPANS)
    dev = build.get_device()
    prog, _ = build.build(dev, raycast.kernel_source(packed, ("debug_spans.cl",)))
    dt = _dtype(precision)
    rays = np.concatenate([origins, directions], axis=1).astype(dt)
    n = len(rays)
    cap = int(packed.defines["SPAN_CAP"])
    inputs = [_buffer(dev, x) for x in (packed.params, packed.program)]
    inputs += [np.int32(packed.program_length)]
    inputs += [_buffer(dev, x) for x in (packed.kinds, packed.offsets, packed.data, packed.bounds.reshape(-1))]
    inputs += [_buffer(dev, x) for x in (packed.polys, packed.top)]
    inputs += [_buffer(dev, rays.reshape(-1)), dt(tmin), np.int32(n)]
    lanes = program.packet_lanes(precision) if "PACKET" in packed.defines else 1
    return _launch(dev, prog, "root_spans", n, inputs, cap, dt, items=-(-n // lanes))
