"""Geometry of the scene model shared by every renderer and translator: the robust frame
of a solid of revolution, bounding boxes, and the scene's size and magnitude."""

from __future__ import annotations

import math

import numpy as np

from .model import Box, Cone, Cylinder, Ground, Polygon, Scene, Sphere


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
