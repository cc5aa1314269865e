"""Rendering a scene model to arrays: the Python API the harness uses (no disk I/O).

>>> import scenes
>>> from reference_renderer import render
>>> result = render(scenes.load("goruntu1"), size=(64, 40))
>>> result.colour.shape, result.prim.shape
((40, 64, 3), (40, 64))
"""

from __future__ import annotations

import time
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field

import numpy as np

from scenes import Scene

from . import build, program

PRECISIONS = ("fp32", "fp64")
SPECULARS = ("thesis", "blinn")
MAX_SAMPLES = 16
#: Rows per kernel launch on long renders (for the progress callback).
BAND_ROWS = 64


@dataclass
class RenderResult:
    """A render and its AOVs (arrays are full-image; outside the XRANGE x YRANGE window
    colour is black and ``prim`` is -1).

    Attributes
    ----------
    colour : (H, W, 3) float32
        Linear colour, not clamped.
    prim : (H, W) int32
        Index in ``Scene.primitives`` of the visible primitive; -1 background, -2 a lamp.
    surface : (H, W) int32
        Surface within the primitive (box face 2i / 2i + 1 for a_i = 0 / 1; cylinder
        side 0, base 1, top 2; cone side 0, base 1), or the lamp's index.
    depth : (H, W) float32
        Ray parameter t of the visible hit (distance from the eye); 0 for background.
    normal : (H, W, 3) float32
        Outward normal of the visible surface (flipped for a difference's right
        operand); 0 for background and lamps.
    """

    colour: np.ndarray
    prim: np.ndarray
    surface: np.ndarray
    depth: np.ndarray
    normal: np.ndarray
    precision: str
    samples: int
    tolerance: float
    seconds: float
    build_seconds: float
    cached: bool
    device: str
    defines: dict[str, str] = field(default_factory=dict)


def _check(precision: str, samples: int, specular: str) -> None:
    if precision not in PRECISIONS:
        raise ValueError(f"precision '{precision}', expected one of {', '.join(PRECISIONS)}")
    if specular not in SPECULARS:
        raise ValueError(f"specular '{specular}', expected one of {', '.join(SPECULARS)}")
    if not 1 <= samples <= MAX_SAMPLES:
        raise ValueError(f"samples {samples}, expected 1 to {MAX_SAMPLES}")


def kernel_source(packed: program.Packed, extra_files: tuple[str, ...] = ()) -> str:
    """The specialised OpenCL source for a packed scene: the kernel files it needs, with the
    scene's generated tracer after csg.cl (``extra_files``: test kernels appended)."""
    files = program.kernel_files(packed.defines)
    cut = files.index("csg.cl") + 1
    head = build.source(packed.defines, files[:cut])
    tail = build.source({}, [*files[cut:], *extra_files])
    return head + packed.scene_code + tail


def render(
    scene: Scene,
    size: tuple[int, int] | None = None,
    precision: str = "fp32",
    samples: int = 1,
    specular: str = "thesis",
    relative_tolerance: float | None = None,
    device: str | None = None,
    faults: Iterable[str] = (),
    progress: Callable[[int, int], None] | None = None,
    terms_off: Iterable[str] = (),
    aovs: bool = True,
) -> RenderResult:
    """Render ``scene`` with the thesis algorithm on OpenCL.

    Parameters
    ----------
    scene : Scene
        The scene model.
    size : (width, height), optional
        Pixel grid; default the scene's XRES x YRES (same framing either way).
    precision : {"fp32", "fp64"}
        The kernel's real type.
    samples : int
        N for N x N stratified samples per pixel (box filter); 1 is the pixel centre.
    specular : {"thesis", "blinn"}
        With the thesis's cut at N.H <= 0.6, or plain Blinn (what POV-Ray computes).
    relative_tolerance : float, optional
        CSG tolerance relative to the scene size (see :func:`program.csg_tolerance`).
    device : str, optional
        ``PLATFORM:DEVICE`` indices; default PoCL's CPU device.
    faults : iterable of str
        Planted faults for the harness's self-test (:data:`program.FAULTS`).
    progress : callable, optional
        Called with (rows done, rows total) after each band of rows.
    terms_off : iterable of str
        Shading terms left out (:data:`program.TERMS`: "shadows", "ambient"), for the
        harness's attribution of a disagreement to a term.
    aovs : bool
        Write the AOVs (default); without them only the colour is written (``prim`` is
        then all -1 and the other AOVs zero), as a picture-only renderer would.

    Returns
    -------
    RenderResult
    """
    import pyopencl as cl

    _check(precision, samples, specular)
    dev = build.get_device(device)
    packed = program.pack(
        scene, size, precision, samples, specular, relative_tolerance, frozenset(faults), frozenset(terms_off), aovs
    )
    t_build = time.perf_counter()
    prog, cached = build.build(dev, kernel_source(packed))
    build_seconds = time.perf_counter() - t_build
    t0 = time.perf_counter()
    out = _run(cl, dev, prog, packed, progress, aovs)
    seconds = time.perf_counter() - t0
    return RenderResult(
        *out,
        precision=precision,
        samples=samples,
        tolerance=packed.tolerance,
        seconds=seconds,
        build_seconds=build_seconds,
        cached=cached,
        device=dev.description,
        defines=packed.defines,
    )


def _run(cl, dev: build.Device, prog, packed: program.Packed, progress, aovs: bool = True) -> tuple[np.ndarray, ...]:
    """Launch the kernel over the window in bands of rows; it writes straight into the
    full-image host arrays (USE_HOST_PTR: no copies on a CPU device)."""
    ctx, queue = dev.context, dev.queue
    mf = cl.mem_flags
    w, h = packed.size
    i0, i1, j0, j1 = packed.window

    def buf(a: np.ndarray):
        return cl.Buffer(ctx, mf.READ_ONLY | mf.COPY_HOST_PTR, hostbuf=np.ascontiguousarray(a))

    inputs = [
        buf(packed.params),
        buf(packed.program),
        np.int32(packed.program_length),
        buf(packed.kinds),
        buf(packed.offsets),
        buf(packed.data),
        buf(packed.bounds.reshape(-1)),
        buf(packed.polys),
        np.int32(len(packed.polys) if "HAS_POLYGON" in packed.defines else 0),
        buf(packed.mats.reshape(-1)),
        buf(packed.lamps.reshape(-1)),
        np.int32(packed.n_lamps),
    ]
    aov_shape = (h, w) if aovs else (1, 1)
    full = (
        np.zeros((h, w, 3), np.float32),
        np.full(aov_shape, -1, np.int32),
        np.zeros(aov_shape, np.int32),
        np.zeros(aov_shape, np.float32),
        np.zeros((*aov_shape, 3), np.float32),
    )
    outs = [cl.Buffer(ctx, mf.WRITE_ONLY | mf.USE_HOST_PTR, hostbuf=a) for a in full]
    kernel = cl.Kernel(prog, "render")
    rows_total = j1 - j0
    band = rows_total if progress is None else BAND_ROWS
    for r0 in range(0, rows_total, band):
        rows = min(band, rows_total - r0)
        kernel.set_args(*inputs, np.int32(i0), np.int32(j0 + r0), np.int32(i1 - i0), np.int32(rows), np.int32(w), *outs)
        cl.enqueue_nd_range_kernel(queue, kernel, (i1 - i0, rows), None)
        queue.finish()
        if progress is not None:
            progress(r0 + rows, rows_total)
    for b, a in zip(outs, full):  # make the host copies current (a no-op on PoCL's CPU device)
        cl.enqueue_map_buffer(queue, b, cl.map_flags.READ, 0, a.shape, a.dtype)[0].base.release()
    queue.finish()
    if not aovs:
        full = (
            full[0],
            np.full((h, w), -1, np.int32),
            np.zeros((h, w), np.int32),
            np.zeros((h, w), np.float32),
            np.zeros((h, w, 3), np.float32),
        )
    return full
