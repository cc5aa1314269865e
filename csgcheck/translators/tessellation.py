"""Tessellation chosen from a primitive's size on screen: model only what the scene needs.

Each curved primitive gets the fewest segments whose surface deviation, projected to
the screen at the primitive's nearest distance from the eye, stays under a tolerance
in pixels. The same segment counts and frames are used by the OpenSCAD and manifold3d
translators, so both tools tessellate identically; the deviations (sagittas) are
recorded for the harness, which discounts that band.

Circle (cylinder, cone): vertices on the circle, deviation ``r (1 - cos(pi / n))``, so
``n = ceil(pi / acos(1 - tol / r))`` (openscad-manifold.md). Sphere: manifold3d's
subdivided octahedron (every vertex on the sphere); its deviation is measured on the
mesh itself and ``n`` doubled until it meets the tolerance.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import numpy as np

from csgcheck.scenes import Camera, Scene
from csgcheck.scenes.geometry import cross
from csgcheck.scenes.model import Box, Cone, Cylinder, Primitive, Sphere

MIN_SEGMENTS = 8
MAX_SEGMENTS = 2048
DEFAULT_TOLERANCE_PX = 0.25


@dataclass(frozen=True)
class Tessellation:
    """Segments of one primitive and the deviation they leave, in scene units and pixels."""

    segments: int
    deviation: float
    deviation_px: float

    def pixels(self, deviation: float) -> float:
        """``deviation`` (scene units, a measured one) in pixels at this primitive's nearest
        distance from the eye, as :attr:`deviation_px` is :attr:`deviation`."""
        return deviation * self.deviation_px / self.deviation if self.deviation > 0 else 0.0


def pixels_per_unit(cam: Camera, distance: float) -> float:
    """Screen pixels covered by one scene unit at ``distance`` from the eye."""
    return cam.flength * cam.yres / cam.height / max(distance, 1e-300)


def nearest_distance(cam: Camera, centre, radius: float) -> float:
    """Distance from the eye to the nearest point of a bounding sphere (at least a
    hundredth of its radius, so an eye inside it still gives a finite scale)."""
    d = math.dist(cam.eye, centre) - radius
    return max(d, 0.01 * radius)


def circle_segments(radius_px: float, tol_px: float) -> int:
    """Fewest segments of a circle of ``radius_px`` whose sagitta is at most ``tol_px``."""
    if radius_px <= tol_px:
        return MIN_SEGMENTS
    n = math.ceil(math.pi / math.acos(1.0 - tol_px / radius_px))
    return int(min(max(n, MIN_SEGMENTS), MAX_SEGMENTS))


@functools.lru_cache(maxsize=4096)
def sphere_deviation(radius: float, segments: int) -> float:
    """Largest distance between manifold3d's sphere mesh and the true sphere: ``r`` minus
    the smallest distance from the centre to a face plane (a convex inscribed mesh).
    Remembered: a pure function of its arguments, asked again for each mesh built of a
    scene (the comparison's, the nudged scene's, the translation's)."""
    import manifold3d as m3

    mesh = m3.Manifold.sphere(radius, segments).to_mesh64()
    v = np.asarray(mesh.vert_properties)[:, :3]
    tri = v[np.asarray(mesh.tri_verts)]
    n = cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    n /= np.linalg.norm(n, axis=1)[:, None]
    dist = np.abs(np.sum(n * tri[:, 0], axis=1))
    return float(radius - dist.min())


def sphere_segments(radius: float, px_per_unit: float, tol_px: float) -> tuple[int, float]:
    """Fewest segments (a multiple of 4) of manifold3d's sphere meeting ``tol_px``."""
    n = MIN_SEGMENTS
    while True:
        dev = sphere_deviation(radius, n)
        if dev * px_per_unit <= tol_px or n >= MAX_SEGMENTS:
            return n, dev
        # the deviation falls as 1/n^2: jump close to the answer, then step
        n = min(MAX_SEGMENTS, max(n + 4, 4 * math.ceil(n * math.sqrt(dev * px_per_unit / tol_px) / 4)))


def tessellate(
    scene: Scene, tol_px: float = DEFAULT_TOLERANCE_PX, size: tuple[int, int] | None = None
) -> list[Tessellation | None]:
    """Per primitive its tessellation (None for exact flat primitives: boxes, planes)."""
    cam = Camera.from_scene(scene, size)
    out: list[Tessellation | None] = []
    for p in scene.primitives:
        out.append(_one(cam, p, tol_px))
    return out


def _one(cam: Camera, p: Primitive, tol_px: float) -> Tessellation | None:
    if isinstance(p, Sphere):
        ppu = pixels_per_unit(cam, nearest_distance(cam, p.loc, p.radius))
        n, dev = sphere_segments(p.radius, ppu, tol_px)
        return Tessellation(n, dev, dev * ppu)
    if isinstance(p, (Cone, Cylinder)):
        axis = np.array(p.axis)
        base = np.array(p.base_centre if isinstance(p, Cone) else p.loc)
        centre = base + 0.5 * p.height * axis
        bound = math.hypot(p.radius, 0.5 * p.height)
        ppu = pixels_per_unit(cam, nearest_distance(cam, tuple(centre), bound))
        n = circle_segments(p.radius * ppu, tol_px)
        dev = p.radius * (1.0 - math.cos(math.pi / n))
        return Tessellation(n, dev, dev * ppu)
    if isinstance(p, Box):
        return None
    return None
