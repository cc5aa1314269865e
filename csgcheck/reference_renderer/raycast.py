"""Rendering a scene model to arrays: the Python API the harness uses (no disk I/O).

>>> from csgcheck import scenes
>>> from csgcheck.reference_renderer import render
>>> from csgcheck.scenes.request import RenderRequest
>>> result = render(scenes.load("goruntu1"), RenderRequest(size=(64, 40)))
>>> result.colour.shape, result.ids.shape
((40, 64, 3), (40, 64))
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from enum import StrEnum

import numpy as np

from csgcheck.reference_renderer import build, program
from csgcheck.scenes import Scene
from csgcheck.scenes.request import MAX_SAMPLES, Precision, RenderRequest, Specular  # noqa: F401  (MAX_SAMPLES re-exported)


class Program(StrEnum):
    """Which kernel program renders a scene (measured in ``benchmarks/build_vs_render.py``).

    SPECIALISED: the scene's own (generated tracer, only the kinds and features it uses):
    the fastest render, but about 1 s of build for every new scene. GENERIC: one program
    for every scene with the same options (``program.pack(..., generic=True)``): built once,
    renders up to about 2.5x slower. AUTO: the specialised program when it is built already,
    else the generic one for renders of up to :data:`GENERIC_MAX_PIXELS` pixel samples,
    where its extra render time stays under a specialised build.
    """

    SPECIALISED = "specialised"
    GENERIC = "generic"
    AUTO = "auto"


#: Pixel samples up to which AUTO prefers the generic program to building a specialised one:
#: a specialised build takes about 1.0 s (0.86-1.33 s on random scenes), the interpreted
#: tracer costs at most 0.25 us more per pixel sample (goruntu1 at 320x200: 11.8 ms against
#: 27.5 ms), so the two cost the same at about 4 million pixel samples.
GENERIC_MAX_PIXELS = 4_000_000

SPECULARS = tuple(s.value for s in Specular)
#: Rows per kernel launch on long renders (for the progress callback).
BAND_ROWS = 64


#: Bytes per pixel of the host arrays: linear colour (3 float32), and with the AOVs ids,
#: surface, depth (4 bytes each) and normal (3 float32).
COLOUR_BYTES, AOV_BYTES = 12, 28
#: Most bytes of span scratch in one launch (large trees are launched in runs of pixels).
SCRATCH_BUDGET = 256 << 20
#: Bytes of everything else a render holds: the process itself (Python, numpy, PoCL: 250-300 MB
#: measured, benchmarks/memory.py), the program and its buffers.
FIXED_BYTES = 320 << 20


#: Largest ``$CSGCHECK_MAX_MEMORY`` accepted (bytes): a pebibyte.
MAX_MEMORY_SETTING = 1 << 50


def default_max_memory() -> int:
    """Half the machine's physical memory (``$CSGCHECK_MAX_MEMORY``, a whole number of bytes
    from 1 to :data:`MAX_MEMORY_SETTING`, overrides; any other value raises SettingError)."""
    import os

    from csgcheck.scenes.errors import SettingError, shown_setting

    env = os.environ.get("CSGCHECK_MAX_MEMORY")
    if env is not None and env.strip():
        text = env.strip()
        if not (text.isascii() and text.isdigit() and len(text) <= 16 and 1 <= int(text) <= MAX_MEMORY_SETTING):
            raise SettingError(
                f"{shown_setting('CSGCHECK_MAX_MEMORY', env)}: expected a whole number of bytes from 1 to "
                f"{MAX_MEMORY_SETTING} (2**50)"
            )
        return int(text)
    try:
        return os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES") // 2
    except (ValueError, OSError):  # pragma: no cover - every Linux has both
        return 4 << 30


def estimate_memory(packed: program.Packed, aovs: bool) -> int:
    """Bytes a render of ``packed`` will hold at its peak: the output arrays, the span
    scratch of one launch and a fixed margin (the kernel's inputs are tiny)."""
    w, h = packed.size
    per_pixel = COLOUR_BYTES + (AOV_BYTES if aovs else 0)
    return w * h * per_pixel + _scratch_pixels(packed, w * h) * packed.scratch_bytes + FIXED_BYTES


def _scratch_pixels(packed: program.Packed, pixels: int) -> int:
    """Pixels per launch: all of them, or as many as the span scratch budget allows."""
    if packed.scratch_bytes == 0:
        return pixels
    return max(1, min(pixels, SCRATCH_BUDGET // packed.scratch_bytes))


def _gib(n: int) -> str:
    return f"{n / (1 << 30):.2f} GiB"


def check_memory(packed: program.Packed, aovs: bool, limit: int) -> int:
    """The estimate of :func:`estimate_memory`, or :class:`program.ResourceError` when it
    exceeds ``limit``; nothing is allocated before this check."""
    need = estimate_memory(packed, aovs)
    if need > limit:
        w, h = packed.size
        raise program.ResourceError(
            f"rendering {w}x{h}{' with AOVs' if aovs else ''} needs about {_gib(need)}, more than the limit of "
            f"{_gib(limit)}; lower the size or raise --max-memory"
        )
    return need


@dataclass
class RenderResult:
    """A render and its AOVs (arrays are full-image; outside the XRANGE x YRANGE window
    colour is black and ``ids`` is -1).

    Attributes
    ----------
    colour : (H, W, 3) float32
        Linear colour, not clamped.
    ids : (H, W) int32 or None
        Index in ``Scene.primitives`` of the visible primitive; -1 background, -2 a lamp.
        None, like the other AOVs, when the render was made without them.
    surface : (H, W) int32
        Surface within the primitive (box face 2i / 2i + 1 for a_i = 0 / 1; cylinder
        side 0, base 1, top 2; cone side 0, base 1), or the lamp's index.
    depth : (H, W) float32
        Ray parameter t of the visible hit (distance from the eye); 0 for background.
    normal : (H, W, 3) float32
        Outward normal of the visible surface (flipped for a difference's right
        operand); 0 for background and lamps.
    path : (H, W) uint32
        The light-path signature of the pixel centre's ray tree (render.cl ``traceray``):
        bits 0-23 a hash of the surfaces every level meets and the lamps shadowed there,
        bits 24-31 the checker tile of each of the first 8 levels.
    """

    colour: np.ndarray
    ids: np.ndarray | None
    surface: np.ndarray | None
    depth: np.ndarray | None
    normal: np.ndarray | None
    path: np.ndarray | None
    precision: str
    samples: int
    tolerance: float
    seconds: float
    build_seconds: float
    cached: bool
    device: str
    defines: dict[str, str] = field(default_factory=dict)
    #: which program rendered it
    program: Program = Program.SPECIALISED


def kernel_source(packed: program.Packed, extra_files: tuple[str, ...] = ()) -> str:
    """The specialised OpenCL source for a packed scene: the kernel files it needs, with the
    scene's generated tracer after csg.cl and the packet tracer's files (``extra_files``:
    test kernels appended)."""
    files = program.kernel_files(packed.defines)
    cut = files.index(program.PACKET_FILES[-1] if "PACKET" in packed.defines else "csg.cl") + 1
    head = build.source(packed.defines, files[:cut])
    tail = build.source({}, [*files[cut:], *extra_files])
    return head + packed.scene_code + tail


def render(
    scene: Scene,
    request: RenderRequest | None = None,
    *,
    device: str | None = None,
    progress: Callable[[int, int], None] | None = None,
    max_memory: int | None = None,
    kind: Program = Program.SPECIALISED,
) -> RenderResult:
    """Render ``scene`` with the thesis algorithm on OpenCL.

    Parameters
    ----------
    scene : Scene
        The scene model.
    request : RenderRequest, optional
        What to render (:class:`csgcheck.scenes.request.RenderRequest`; its defaults when None): the
        size (default the scene's XRES x YRES, same framing either way), precision, N x N
        samples, specular, CSG tolerance, terms left out, planted faults (applied by
        :mod:`.faults`), POV-Ray's tolerances emulated, and whether the AOVs are written
        (without them only the colour is written and allocated; ``ids`` and the other AOVs
        are None). The nudge, timeout, tessellation and anti-aliasing are other renderers'.
    device : str, optional
        ``PLATFORM:DEVICE`` indices; default PoCL's CPU device.
    progress : callable, optional
        Called with (rows done, rows total) after each band of rows.
    max_memory : int, optional
        Bytes the render may hold (default :func:`default_max_memory`); a larger estimate
        raises :class:`program.ResourceError` before anything is allocated.
    kind : Program
        The scene's own program (default), the generic one, or the cheaper of the two.

    Returns
    -------
    RenderResult
    """
    import pyopencl as cl

    request = (request or RenderRequest()).resolved(scene)
    dev = build.get_device(device)
    packed = choose_program(dev, scene, request, Program(kind))
    aovs = request.aovs
    check_memory(packed, aovs, default_max_memory() if max_memory is None else max_memory)
    t_build = time.perf_counter()
    prog, cached = build.build(dev, kernel_source(packed), warm_up=_warm_up)
    build_seconds = time.perf_counter() - t_build
    t0 = time.perf_counter()
    out = _run(cl, dev, prog, packed, progress, aovs)
    seconds = time.perf_counter() - t0
    return RenderResult(
        *out,
        precision=request.precision.value,
        samples=request.samples,
        tolerance=packed.tolerance,
        seconds=seconds,
        build_seconds=build_seconds,
        cached=cached,
        device=dev.description,
        defines=packed.defines,
        program=Program.GENERIC if packed.generic else Program.SPECIALISED,
    )


def choose_program(dev: build.Device, scene: Scene, request: RenderRequest, kind: Program) -> program.Packed:
    """The packed scene for the program ``kind`` asks for (see :class:`Program`)."""
    if kind is Program.GENERIC:
        return program.pack(scene, request, generic=True)
    special = program.pack(scene, request)
    if kind is Program.SPECIALISED or build.is_cached(dev, kernel_source(special)):
        return special
    w, h = request.size
    if w * h * request.samples**2 <= GENERIC_MAX_PIXELS:
        return program.pack(scene, request, generic=True)
    return special


def _inputs(cl, ctx, packed: program.Packed, scratch_pixels: int) -> list:
    """The kernel's arguments before the window: scene buffers and the span scratch."""
    mf = cl.mem_flags

    def buf(a: np.ndarray):
        return cl.Buffer(ctx, mf.READ_ONLY | mf.COPY_HOST_PTR, hostbuf=np.ascontiguousarray(a))

    real = packed.params.dtype
    cap, stack = packed.span_cap, packed.max_stack
    n = scratch_pixels if packed.scratch_bytes else 1
    scratch_r = cl.Buffer(ctx, mf.READ_WRITE, max(1, n * 2 * cap) * real.itemsize)
    scratch_i = cl.Buffer(ctx, mf.READ_WRITE, max(1, n * (2 * cap + stack + 1)) * 4)
    return [
        buf(packed.params),
        buf(packed.program),
        np.int32(packed.program_length),
        buf(packed.kinds),
        buf(packed.offsets),
        buf(packed.data),
        buf(packed.bounds.reshape(-1)),
        buf(packed.polys),
        np.int32(packed.n_polys),
        buf(packed.mats.reshape(-1)),
        buf(packed.lamps.reshape(-1)),
        np.int32(packed.n_lamps),
        buf(packed.top),
        scratch_r,
        scratch_i,
    ]


def _work_items(packed: program.Packed, count: int, win_w: int) -> int:
    """Work items for a run of ``count`` pixels of a window ``win_w`` wide: one a pixel
    for the interpreter, one a tile (``packed.tile``) of the run's rows for the packet
    tracer."""
    tile_w, tile_h = packed.tile
    if tile_w * tile_h == 1:
        return count
    assert count % win_w == 0, "a packet tracer's run is whole rows"
    return -(-win_w // tile_w) * -(-(count // win_w) // tile_h)


def _global_size(items: int) -> int:
    """``items`` work items rounded up to whole work groups of :data:`program.LOCAL_SIZE`."""
    return -(-items // program.LOCAL_SIZE) * program.LOCAL_SIZE


def _warm_up(cl, device: build.Device, prog) -> None:
    """Launch the kernel once over no pixels: PoCL compiles its work-group function for a
    local size at the first launch, which belongs to the build time, not the render's."""
    ctx = device.context
    mf = cl.mem_flags
    dummy_r = cl.Buffer(ctx, mf.READ_WRITE, 64)
    kernel = cl.Kernel(prog, "render")
    args = [dummy_r, dummy_r, np.int32(0)] + [dummy_r] * 5 + [np.int32(0), dummy_r, dummy_r, np.int32(0)]
    args += [dummy_r, dummy_r, dummy_r]
    args += [np.int32(0), np.int32(0), np.int32(1), np.int32(0), np.int32(0), np.int32(1)]
    args += [dummy_r] * 6
    kernel.set_args(*args)
    cl.enqueue_nd_range_kernel(device.queue, kernel, (program.LOCAL_SIZE,), (program.LOCAL_SIZE,))
    device.queue.finish()


#: This thread's ``render`` kernel of each program: creating one costs about 0.3 ms
#: (measured, PoCL 5 on this machine), a fifth of a small render's fixed cost; a kernel's
#: arguments are its own state and clSetKernelArg is the one call that is not thread-safe
#: (OpenCL 1.2 specification, appendix A.2), so threads do not share one.
_thread_kernels = threading.local()


def _render_kernel(cl, prog):
    """The ``render`` kernel of ``prog`` for this thread, made once."""
    cache = getattr(_thread_kernels, "by_program", None)
    if cache is None:
        cache = _thread_kernels.by_program = {}
    held = cache.get(id(prog))
    if held is None or held[0] is not prog:
        held = cache[id(prog)] = (prog, cl.Kernel(prog, "render"))
    return held[1]


def _run(cl, dev: build.Device, prog, packed: program.Packed, progress, aovs: bool = True) -> tuple:
    """Launch the kernel over the window in runs of pixels; it writes straight into the
    full-image host arrays (USE_HOST_PTR: no copies on a CPU device). A run is a band of
    rows (for the progress callback), or fewer pixels when the span scratch of a large
    tree would exceed its budget."""
    ctx, queue = dev.context, dev.queue
    mf = cl.mem_flags
    w, h = packed.size
    i0, i1, j0, j1 = packed.window
    win_w = i1 - i0
    pixels = win_w * (j1 - j0)
    run = _scratch_pixels(packed, pixels)
    if progress is not None:
        run = min(run, BAND_ROWS * win_w)
    inputs = _inputs(cl, ctx, packed, run)
    # the kernel writes every pixel of the window: zeros only for pixels outside it
    colour = (np.empty if (i1 - i0, j1 - j0) == (w, h) else np.zeros)((h, w, 3), np.float32)
    if aovs:
        full = (
            colour,
            np.full((h, w), -1, np.int32),
            np.zeros((h, w), np.int32),
            np.zeros((h, w), np.float32),
            np.zeros((h, w, 3), np.float32),
            np.zeros((h, w), np.uint32),
        )
        outs = [cl.Buffer(ctx, mf.WRITE_ONLY | mf.USE_HOST_PTR, hostbuf=a) for a in full]
    else:
        full = (colour,)
        dummy = cl.Buffer(ctx, mf.WRITE_ONLY, 64)
        outs = [cl.Buffer(ctx, mf.WRITE_ONLY | mf.USE_HOST_PTR, hostbuf=colour), *([dummy] * 5)]
    kernel = _render_kernel(cl, prog)
    for first in range(0, pixels, max(run, 1)):
        count = min(run, pixels - first)
        kernel.set_args(
            *inputs, np.int32(i0), np.int32(j0), np.int32(win_w), np.int32(first), np.int32(count), np.int32(w), *outs
        )
        local = program.LOCAL_SIZE
        cl.enqueue_nd_range_kernel(queue, kernel, (_global_size(_work_items(packed, count, win_w)),), (local,))
        queue.finish()
        if progress is not None:
            progress((first + count) // win_w, j1 - j0)
    for b, a in zip(outs, full):  # make the host copies current (a no-op on PoCL's CPU device)
        cl.enqueue_map_buffer(queue, b, cl.map_flags.READ, 0, a.shape, a.dtype)[0].base.release()
    queue.finish()
    return full if aovs else (colour, None, None, None, None, None)
