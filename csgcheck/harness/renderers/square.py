"""A renderer that draws square pixels only (``square_pixels``, declared by its adapter:
OpenSCAD's ``gluPerspective(fov, W/H, ...)`` makes the width follow ``--imgsize``), asked for a
picture whose pixels are not square (issue 44: every imported scene is framed 4:3, and
``compare --size 160x100`` on it was refused).

The harness renders it at a square-pixel grid of the same framing whose pixel centres hold
the requested ones (:func:`grid`): pixels of pitch ``q`` centred on the view axis, ``q`` the
requested width's pitch or height's pitch over a small integer, so that the requested pixel
centres of one axis or both fall on rendered centres. Each requested pixel whose centre is a
rendered pixel's centre takes that pixel's values, exactly where it lies (no resampling);
every other one is :data:`~csgcheck.scenes.ids.UNDECIDED` in the ID map (left out of the
comparison and of its coverage, as OpenSCAD's undecided colours are), and the output says how
many it compared and why (``timings["square_grid"]``). The finest grid tried is bounded by
:data:`MAX_PIXEL_FACTOR`.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np

from csgcheck.harness.renderers.interface import Renderer, RenderOutput
from csgcheck.scenes import Scene
from csgcheck.scenes.ids import UNDECIDED
from csgcheck.scenes.request import RenderRequest

#: The most subdivisions of a requested pixel's width or height tried for the square grid.
MAX_SUBDIVISION = 8
#: The most pixels the square grid may have, as a multiple of the requested picture's. Basis:
#: cost: 4:3 framing at 16:10 (160x100) has its pixels on a grid 5 x 6 finer (800x601, 30 times
#: the pixels); OpenSCAD's render of the imported frustum cylinder(h=10, r1=4, r2=4.001) took
#: 2.3-2.7 s at 800x601 against 1.7-2.0 s at 160x120 (measured twice each on this shared 2-core
#: machine: its time is mostly start-up and CSG, not pixels): 36 leaves that case whole.
MAX_PIXEL_FACTOR = 36
#: How close (in rendered pixels) a requested centre must lie to a rendered one to be it: the
#: float rounding of the pitch ratios (1e-12 relative on sides of thousands of pixels).
CENTRE_TOLERANCE = 1e-6


@dataclass(frozen=True)
class SquareGrid:
    """The square-pixel picture a requested one is rendered as.

    Attributes
    ----------
    size : (int, int)
        Its width and height in pixels.
    pitch : float
        Its pixels' side on the image plane (the scene's image plane is 2 high).
    columns, rows : ndarray of int
        Per requested column (row), the rendered column (row) whose centre is its centre;
        -1 where none is.
    near_columns, near_rows : ndarray of int
        Per requested column (row), the rendered one nearest its centre (the same where
        one matches).
    """

    size: tuple[int, int]
    pitch: float
    columns: np.ndarray
    rows: np.ndarray
    near_columns: np.ndarray
    near_rows: np.ndarray

    @property
    def compared(self) -> int:
        """Requested pixels whose centre is a rendered pixel's centre."""
        return int((self.columns >= 0).sum() * (self.rows >= 0).sum())


def plane_size(scene: Scene) -> tuple[float, float]:
    """The scene's image plane, width and height (``scenes.camera``: 2 high, the width by
    XRES XPITCH over YRES YPITCH)."""
    res = scene.resolution
    return 2.0 * (res.xres * res.xpitch) / (res.yres * res.ypitch), 2.0


def stretched(scene: Scene, size: tuple[int, int]) -> bool:
    """Whether ``size`` stretches the scene's pixels: its height more than half a pixel from
    the width over the framing's aspect (``commands.common.check_aspect``'s rule)."""
    width, height = plane_size(scene)
    aspect = width / height
    w, h = size
    return abs(h - w / aspect) > 0.5 and abs(w - h * aspect) > 0.5


def _matches(n: int, pitch: float, q: float, count: int) -> tuple[np.ndarray, np.ndarray]:
    """Per requested centre of ``n`` at ``pitch``, the index among ``count`` centres at ``q``
    (both centred on the axis) that is the same point, or -1; and the nearest index."""
    k = (np.arange(n) + 0.5 - n / 2) * (pitch / q) + count / 2 - 0.5
    near = np.clip(np.rint(k), 0, count - 1)
    ok = np.abs(k - near) <= CENTRE_TOLERANCE
    return np.where(ok, near, -1).astype(np.int64), near.astype(np.int64)


def _axis(n: int, pitch: float, extent: float, q: float) -> tuple[int, np.ndarray, np.ndarray]:
    """The rendered count along one axis (covering ``extent`` at ``q``, of the parity that
    puts the most requested centres on rendered ones), the matches and the nearest."""
    least = max(1, math.ceil(extent / q - CENTRE_TOLERANCE))
    return max(
        ((count, *_matches(n, pitch, q, count)) for count in (least, least + 1)),
        key=lambda c: ((c[1] >= 0).sum(), -c[0]),
    )


def grid(scene: Scene, size: tuple[int, int]) -> SquareGrid:
    """The square-pixel grid that holds the most of ``size``'s pixel centres, of at most
    :data:`MAX_PIXEL_FACTOR` times its pixels (the fewest pixels among equals): pitch
    ``px / m`` or ``py / m``, ``m`` up to :data:`MAX_SUBDIVISION`."""
    width, height = plane_size(scene)
    w, h = size
    px, py = width / w, height / h
    best: tuple[tuple[int, int], SquareGrid] | None = None
    for q in sorted({p / m for p in (px, py) for m in range(1, MAX_SUBDIVISION + 1)}, reverse=True):
        cols, columns, near_columns = _axis(w, px, width, q)
        rows_n, rows, near_rows = _axis(h, py, height, q)
        if cols * rows_n > MAX_PIXEL_FACTOR * w * h:
            continue
        g = SquareGrid((cols, rows_n), q, columns, rows, near_columns, near_rows)
        rank = (g.compared, -cols * rows_n)
        if best is None or rank > best[0]:
            best = (rank, g)
    assert best is not None  # q = px alone has at most (1 + py / px) times the pixels
    return best[1]


def square_scene(scene: Scene, g: SquareGrid) -> Scene:
    """``scene`` framed on the grid ``g``: its pixels square (pitch 1 by 1), the same view
    axis, and FLENGTH scaled so that the image plane, 2 high, spans ``g``'s rows."""
    res = dataclasses.replace(
        scene.resolution, xres=g.size[0], yres=g.size[1], xpitch=1.0, ypitch=1.0, xrange=(0.0, 1.0), yrange=(0.0, 1.0)
    )
    flength = scene.observer.flength * 2.0 / (g.size[1] * g.pitch)
    return dataclasses.replace(scene, resolution=res, observer=dataclasses.replace(scene.observer, flength=flength))


def render(renderer: Renderer, scene: Scene, request: RenderRequest) -> RenderOutput:
    """``renderer``'s render of ``scene`` for ``request``: as it is, unless the renderer draws
    square pixels only and the requested ones are not; then on :func:`grid`'s square grid,
    taken at the requested pixels whose centres it holds (:func:`sampled`)."""
    size = request.resolved(scene).size
    if not getattr(renderer, "square_pixels", False) or not stretched(scene, size):
        return renderer.render(scene, request)
    g = grid(scene, size)
    out = renderer.render(square_scene(scene, g), request.replace(size=g.size))
    return sampled(out, g, size, getattr(renderer, "label", renderer.name))


def sampled(out: RenderOutput, g: SquareGrid, size: tuple[int, int], label: str) -> RenderOutput:
    """``out``, rendered on ``g``, at the ``size`` pixels: each one whose centre is a
    rendered centre takes its values; the others take the nearest pixel's in every picture
    but the ID map, where they are UNDECIDED (never compared)."""
    if not out.ok:
        return out
    w, h = size
    if out.ids is None and g.compared < w * h:  # nothing to leave the other pixels out by
        return dataclasses.replace(
            out,
            failure=f"{label} draws square pixels only and gives no ID map: its {g.size[0]}x{g.size[1]} grid holds "
            f"{g.compared} of the {w * h} pixel centres of {w}x{h}, and its colour elsewhere would be compared "
            "where it does not lie; give a size of the scene's aspect or a multiple of it",
        )
    exact = (g.rows >= 0)[:, None] & (g.columns >= 0)[None, :]
    near_c, near_r = g.near_columns, g.near_rows
    changes: dict[str, object] = {}
    for name in ("colour", "ids", "surface", "depth", "normal", "path"):
        a = getattr(out, name)
        if a is None or a.shape[:2] != (g.size[1], g.size[0]):
            continue
        taken = a[near_r[:, None], near_c[None, :]]
        if name == "ids":
            taken = np.where(exact, taken, UNDECIDED).astype(a.dtype)
        changes[name] = taken
    compared = g.compared
    why = (
        f"{label} draws square pixels only: rendered at {g.size[0]}x{g.size[1]} (the same framing, square pixels), "
        f"compared on the {compared} of {w * h} pixels whose centres are its pixels' centres"
    )
    timings = {
        **out.timings,
        "square_grid": {"rendered": list(g.size), "compared": compared, "pixels": w * h, "note": why},
    }
    return dataclasses.replace(out, timings=timings, **changes)
