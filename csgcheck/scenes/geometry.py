"""Geometry of the scene model shared by every renderer and translator: the robust frame
of a solid of revolution, bounding boxes, and the scene's size and magnitude."""

from __future__ import annotations

import math

import numpy as np

from csgcheck.scenes.model import Box, Cone, Cylinder, Ground, Polygon, Scene, Sphere


def frame(axis: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Robust u, v perpendicular to unit ``axis``: u = normalize(a x axis) with a the
    unit vector of the smallest |axis_i|, v = axis x u (openscad-manifold.md)."""
    a = np.zeros(3)
    a[int(np.argmin(np.abs(axis)))] = 1.0
    u = np.cross(a, axis)
    u /= np.linalg.norm(u)
    return u, np.cross(axis, u)


def axial_frame(p: Cone | Cylinder) -> tuple[np.ndarray, ...]:
    """Base centre, u, v, w (unit axis from the base towards the top or apex) of a cone or
    cylinder."""
    w = np.array(p.axis)
    base = np.array(p.base_centre if isinstance(p, Cone) else p.loc, float)
    u, v = frame(w)
    return base, u, v, w


def primitive_bounds(p) -> np.ndarray:
    """Axis-aligned bounding box ``(min xyz, max xyz)``; infinite for half-spaces."""
    inf = math.inf
    if isinstance(p, Sphere):
        c = np.array(p.loc)
        return np.concatenate([c - p.radius, c + p.radius])
    if isinstance(p, Box):
        v = np.array([p.v1, p.v2, p.v3], float)
        corners = np.array(p.loc) + np.array([[a, b, c] for a in (0, 1) for b in (0, 1) for c in (0, 1)]) @ v
        return np.concatenate([corners.min(0), corners.max(0)])
    if isinstance(p, (Cone, Cylinder)):
        base, _, _, w = axial_frame(p)
        ext = p.radius * np.sqrt(np.maximum(0.0, 1.0 - w * w))
        top = base + p.height * w
        lo = np.minimum(base - ext, top if isinstance(p, Cone) else top - ext)
        hi = np.maximum(base + ext, top if isinstance(p, Cone) else top + ext)
        return np.concatenate([lo, hi])
    if isinstance(p, Ground):
        return np.array([-inf, -inf, -inf, inf, inf, 0.0])
    if isinstance(p, Polygon):
        v = np.array(p.vertices, float)
        return np.concatenate([v.min(0), v.max(0)])
    return np.array([-inf, -inf, -inf, inf, inf, inf])


def bounding_sphere(p) -> tuple[tuple[float, float, float], float]:
    """The centre and radius of the sphere about :func:`primitive_bounds` (a bounded primitive)."""
    b = primitive_bounds(p)
    return box_sphere(b[:3], b[3:])


def box_sphere(lo, hi) -> tuple[tuple[float, float, float], float]:
    """The centre and radius of the sphere about the box ``lo``-``hi``."""
    lo, hi = np.asarray(lo, float), np.asarray(hi, float)
    return tuple(float(x) for x in (lo + hi) / 2), float(np.linalg.norm(hi - lo)) / 2  # type: ignore[return-value]


def scene_extent(scene: Scene) -> tuple[float, float]:
    """``(size, magnitude)``: the diagonal of the finite primitives' bounds, and the
    largest coordinate magnitude of them and the eye (for the rounding-noise term)."""
    boxes = [primitive_bounds(p) for p in scene.primitives]
    finite = [b for b in boxes if np.all(np.isfinite(b))]
    eye = np.abs(np.array(scene.observer.obspos))
    if not finite:
        return max(1.0, float(eye.max())), float(eye.max())
    lo = np.min([b[:3] for b in finite], axis=0)
    hi = np.max([b[3:] for b in finite], axis=0)
    size = float(np.linalg.norm(hi - lo)) or 1.0
    magnitude = max(float(eye.max()), float(np.abs(lo).max()), float(np.abs(hi).max()))
    return size, magnitude


def _axial_bounds(base: np.ndarray, w: np.ndarray, z0: float, z1: float, r0: float, r1: float) -> np.ndarray:
    """Bounds of the frustum about ``base + z w`` for z in [z0, z1], of radius ``r0`` at z0
    and ``r1`` at z1 (the convex hull of its two end discs)."""
    s = np.sqrt(np.maximum(0.0, 1.0 - w * w))
    a, b = base + z0 * w, base + z1 * w
    return np.concatenate([np.minimum(a - r0 * s, b - r1 * s), np.maximum(a + r0 * s, b + r1 * s)])


def near_surface_bounds(p, tol: float) -> np.ndarray:
    """Axis-aligned box holding every point whose :func:`csgcheck.scenes.inside.surface_distance` to
    ``p`` is below ``tol`` (infinite for half-spaces and polygons), so that a point outside
    it is known not to be on the surface without evaluating the distance. Each bound follows
    the distance's own formula: a sphere's radial distance; a box's face-plane distances
    (every one below ``tol`` puts the point in the box grown by ``tol`` along each face
    normal, a parallelepiped whose corners are bounded); a cylinder's or cone's side and cap
    distances (within a cylinder of the radius grown by ``tol`` over the height grown by
    ``tol`` at both ends; a cone's side distance is radial times cos of the half angle, so
    its radius, linear in the height, grows by ``tol / cos``: a frustum). A relative pad of 1e-9 covers rounding."""
    inf = math.inf
    if isinstance(p, Sphere):
        c = np.array(p.loc, float)
        box = np.concatenate([c - (p.radius + tol), c + (p.radius + tol)])
    elif isinstance(p, Box):
        m = np.array([p.v1, p.v2, p.v3], float)
        grow = tol * np.linalg.norm(np.linalg.inv(m.T), axis=1)  # tol in each face's abc units
        lo, hi = -grow, 1.0 + grow
        ends = np.stack([lo, hi])  # (2, 3): each axis's low and high end
        abc = np.array([[ends[a, 0], ends[b, 1], ends[c, 2]] for a in (0, 1) for b in (0, 1) for c in (0, 1)])
        corners = np.array(p.loc, float) + abc @ m
        box = np.concatenate([corners.min(0), corners.max(0)])
    elif isinstance(p, (Cone, Cylinder)):
        base, _, _, w = axial_frame(p)
        r0 = r1 = p.radius + tol
        if isinstance(p, Cone):  # the allowed radius falls linearly with z to the apex
            cos_half = p.height / math.hypot(p.radius, p.height)
            r0 = p.radius * (p.height + tol) / p.height + tol / cos_half
            r1 = max(0.0, tol / cos_half - p.radius * tol / p.height)
        box = _axial_bounds(base, w, -tol, p.height + tol, r0, r1)
    elif isinstance(p, Ground):
        return np.array([-inf, -inf, -tol, inf, inf, tol]) * (1.0 + 1e-9)
    else:
        return np.array([-inf, -inf, -inf, inf, inf, inf])
    pad = 1e-9 * (float(np.abs(box).max()) + tol)
    return box + np.array([-pad] * 3 + [pad] * 3)


def segments_meet_box(origins: np.ndarray, dirs: np.ndarray, t_max: np.ndarray, box: np.ndarray) -> np.ndarray:
    """Which of the segments ``origins + t dirs``, t in [0, t_max], meet the closed box
    ``(min xyz, max xyz)`` (the slab test, Kay and Kajiya 1986, with a direction component
    of zero handled as inside or outside its slab)."""
    lo, hi = box[:3], box[3:]
    with np.errstate(divide="ignore", invalid="ignore"):
        t1, t2 = (lo - origins) / dirs, (hi - origins) / dirs
    near, far = np.minimum(t1, t2), np.maximum(t1, t2)
    flat = dirs == 0
    inside = (origins >= lo) & (origins <= hi)
    near = np.where(flat, np.where(inside, -math.inf, math.inf), near)
    far = np.where(flat, np.where(inside, math.inf, -math.inf), far)
    t_near, t_far = near.max(axis=1), far.min(axis=1)
    return (t_near <= t_far) & (t_far >= 0) & (t_near <= t_max)


def cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Row-wise cross product of ``(..., 3)`` arrays: ``numpy.cross``'s own formula (each
    component ``a_i b_j - a_j b_i``, numpy/_core/numeric.py), so the same bits, without its
    axis handling, which costs more than the arithmetic on the small arrays of a mesh's
    pieces."""
    a, b = np.asarray(a), np.asarray(b)
    a0, a1, a2 = a[..., 0], a[..., 1], a[..., 2]
    b0, b1, b2 = b[..., 0], b[..., 1], b[..., 2]
    return np.stack([a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0], axis=-1)
