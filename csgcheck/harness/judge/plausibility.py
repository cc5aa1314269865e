"""Does each picture show the scene at all? (issue 10)

Every renderer takes its camera from the ``.RT`` values, the reference through
``scenes.Camera`` and the translators by their own routes; should they all agree and
all be wrong (empty sky on every side), comparing them would say "agree". So each
picture's foreground is checked against where the scene can appear: the projection of
every finite primitive's and lamp's bounding box, and the part of the view below (or
above) the horizon of the ground, computed here from the ``.RT`` values by a third
route (thesis.md §5 written out with numpy). A picture that shows under
:data:`MIN_SHOWN` of the pixels the scene must reach, or draws more than
:data:`MAX_STRAY` of the picture where nothing can be, is implausible.
"""

from __future__ import annotations

import math

import numpy as np
from matplotlib.path import Path as PolygonPath
from scipy import ndimage

from csgcheck.harness.judge.limits import contains_eye
from csgcheck.scenes import Scene, csg
from csgcheck.scenes.geometry import primitive_bounds

#: Least share of the must-be-covered pixels a picture has to show.
MIN_SHOWN = 0.5
#: Largest share of the picture that may be foreground where the scene cannot be.
MAX_STRAY = 0.01


def _frame(scene: Scene) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Eye and unit forward/right/up of the observer."""
    obs = scene.observer
    r, t = math.radians(obs.rotate), math.radians(obs.tilt)
    forward = np.array([math.sin(r) * math.cos(t), math.cos(r) * math.cos(t), -math.sin(t)])
    right = np.array([math.cos(r), -math.sin(r), 0.0])
    return np.array(obs.obspos), forward, right, np.cross(right, forward)


def _rays(scene: Scene, size) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Eye, unit forward/right/up and the per-pixel ray directions ``(h, w, 3)``."""
    obs, res = scene.observer, scene.resolution
    eye, forward, right, up = _frame(scene)
    width = 2.0 * res.xres * res.xpitch / (res.yres * res.ypitch)
    w, h = size
    x = ((np.arange(w) + 0.5) / w - 0.5) * width
    y = (0.5 - (np.arange(h) + 0.5) / h) * 2.0
    d = obs.flength * forward + x[None, :, None] * right + y[:, None, None] * up
    return eye, forward, right, up, d / np.linalg.norm(d, axis=2, keepdims=True)


def _project(scene: Scene, size, points: np.ndarray) -> np.ndarray | None:
    """Pixel coordinates (x, y) of world points, or None if any lies behind the eye."""
    eye, forward, right, up = _frame(scene)
    res = scene.resolution
    width = 2.0 * res.xres * res.xpitch / (res.yres * res.ypitch)
    rel = points - eye
    z = rel @ forward
    if np.any(z <= 1e-12 * np.abs(rel).max()):
        return None
    u = scene.observer.flength * (rel @ right) / z
    v = scene.observer.flength * (rel @ up) / z
    return np.stack([(u / width + 0.5) * size[0], (0.5 - v / 2.0) * size[1]], axis=1)


def _box_corners(b: np.ndarray) -> np.ndarray:
    """The eight corners of a box ``(xmin, ymin, zmin, xmax, ymax, zmax)``."""
    return np.array([[b[k + 3] if (i >> k) & 1 else b[k] for k in range(3)] for i in range(8)])


def union_reachable(scene: Scene) -> set[int]:
    """Primitives that are part of the picture whatever else the scene holds: a root, or
    reached from one through unions only. A primitive under an intersection or a difference
    may be cut away entirely (``A * B`` of disjoint solids is empty; a ground subtracted from
    is no longer an endless plane), so nothing can be required of it. Nor of a solid that
    contains the eye: seen from inside, its operands' surfaces lie inside the union, and
    the ray may never leave it (found by fuzzing: the eye inside a PLANE's half-space united
    with a cone, looking along the plane)."""
    out: set[int] = set()

    def walk(tree) -> None:
        if isinstance(tree, csg.Leaf):
            out.add(tree.index)
        elif tree.op == "+":
            walk(tree.left)
            walk(tree.right)

    for tree in csg.forest(scene):
        if not contains_eye(scene, tree):
            walk(tree)
    return out


def coverage(scene: Scene, size) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(may, must, expect)``: pixels where the scene may appear (the union of the projected
    bounds, the ground's side of the horizon, everything for another half-space or a box
    reaching behind the eye); pixels it must cover (the ground's side of the horizon where
    the ground is :func:`union_reachable`: an endless plane covers it whatever stands on it);
    and where the union-reachable primitives' bounds project (some of which must show)."""
    w, h = size
    may = np.zeros((h, w), bool)
    must = np.zeros((h, w), bool)
    expect = np.zeros((h, w), bool)
    sure = union_reachable(scene)
    eye, *_, d = _rays(scene, size)
    centres = np.stack(np.meshgrid(np.arange(w) + 0.5, np.arange(h) + 0.5), axis=2)
    boxes = [primitive_bounds(p) for p in scene.primitives]
    boxes += [np.array([*(np.array(lp.loc) - lp.radius), *(np.array(lp.loc) + lp.radius)]) for lp in scene.lamps]
    n = len(scene.primitives)
    for k, (p, b) in enumerate(zip([*scene.primitives, *[None] * len(scene.lamps)], boxes, strict=True)):
        required = k >= n or k in sure  # lamps are always drawn
        if p is not None and p.kind == "GROUND":
            side = d[..., 2] < 0 if eye[2] > 0 else d[..., 2] > 0
            may |= side
            if required:
                must |= side
            continue
        if not np.all(np.isfinite(b)):
            may[:] = True
            continue
        # a polygon by its own vertices: seen edge-on it may cover no pixel centre (found by
        # fuzzing), however large its bounding box's outline
        corners = np.array(p.vertices, float) if p is not None and p.kind == "POLYGON" else _box_corners(b)
        px = _project(scene, size, corners)
        if px is None:
            may[:] = True
            continue
        window = _pixel_window(px, size, margin=3)  # the dilation's 2 pixels, and one more
        if window is None:
            continue
        ys, xs = window
        cells = centres[ys, xs]
        inside = PolygonPath(_hull(px)).contains_points(cells.reshape(-1, 2), radius=1e-9).reshape(cells.shape[:2])
        may[ys, xs] |= ndimage.binary_dilation(inside, iterations=2)
        may[_touched(px, size)] = True
        if required and k < n:
            expect[ys, xs] |= inside
    return may, must, expect


def _pixel_window(px: np.ndarray, size, margin: int) -> tuple[slice, slice] | None:
    """The rows and columns of the pixels within ``margin`` of the projected points' bounds
    (every pixel centre the hull can hold, and the dilation's reach), or None where that is
    off the picture. Work done in the window equals work done on the whole picture: a
    centre outside it is outside the hull, and the dilation of what lies inside reaches no
    further than the margin (a window clipped at the picture's edge clips as the whole
    picture does)."""
    w, h = size
    lo = np.clip(np.floor(px.min(axis=0)), -1, max(w, h) + 1).astype(int)  # clipped before the cast:
    hi = np.clip(np.ceil(px.max(axis=0)), -1, max(w, h) + 1).astype(int)  # a point near the eye's plane is far off
    x0, y0 = lo - margin
    x1, y1 = hi + margin + 1
    x0, y0, x1, y1 = max(x0, 0), max(y0, 0), min(x1, w), min(y1, h)
    if x0 >= x1 or y0 >= y1:
        return None
    return slice(y0, y1), slice(x0, x1)


def _hull(points: np.ndarray) -> np.ndarray:
    """Convex hull of 2-D points (Andrew's monotone chain)."""
    pts = sorted(map(tuple, points))
    if len(pts) < 3:
        return np.array(pts * 3)

    def cross(o, a, b):
        return (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0])

    lower, upper = [], []
    for p in pts:
        while len(lower) >= 2 and cross(lower[-2], lower[-1], p) <= 0:
            lower.pop()
        lower.append(p)
    for p in reversed(pts):
        while len(upper) >= 2 and cross(upper[-2], upper[-1], p) <= 0:
            upper.pop()
        upper.append(p)
    return np.array(lower[:-1] + upper[:-1])


def _touched(px: np.ndarray, size) -> tuple[np.ndarray, np.ndarray]:
    """The pixels (rows, columns) of the projected points themselves (a hull thinner than a
    pixel)."""
    w, h = size
    xs, ys = np.floor(px[:, 0]).astype(int), np.floor(px[:, 1]).astype(int)
    ok = (xs >= 0) & (xs < w) & (ys >= 0) & (ys < h)
    return ys[ok], xs[ok]


def check(
    scene: Scene, size, foreground: np.ndarray, may: np.ndarray, must: np.ndarray, expect: np.ndarray | None = None
) -> str | None:
    """Why a picture with this ``foreground`` does not show the scene, or None (``expect``:
    where primitives that cannot be cut away project; None: anywhere the scene may appear)."""
    window = _window(scene, size)
    must, may = must & window, may | ~window
    if must.sum() > 0.01 * must.size:
        shown = float((foreground & must).sum() / must.sum())
        if shown < MIN_SHOWN:
            return (
                f"shows {100 * shown:.0f} % of the {int(must.sum())} pixels the ground must cover "
                f"(at least {100 * MIN_SHOWN:.0f} % expected): the camera looks elsewhere"
            )
    stray = float((foreground & ~may).mean())
    if stray > MAX_STRAY:
        return (
            f"draws {100 * stray:.1f} % of the picture where no primitive's bounds project "
            f"(at most {100 * MAX_STRAY:.0f} %): the camera looks elsewhere"
        )
    expect = may if expect is None else expect & window
    if not must.any() and expect.mean() > 0.01 and not foreground.any():
        return "shows nothing although primitives no CSG operation can remove project into the picture"
    return None


def _window(scene: Scene, size) -> np.ndarray:
    """The XRANGE x YRANGE window (outside it every renderer draws black)."""
    from csgcheck.scenes import pixel_window

    i0, i1, j0, j1 = pixel_window(scene.resolution, size)
    out = np.zeros((size[1], size[0]), bool)
    out[j0:j1, i0:i1] = True
    return out
