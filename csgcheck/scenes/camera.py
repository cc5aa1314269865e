"""The pinhole camera derived from ``OBSERVER`` and ``RESOLUTION`` (thesis.md §5).

Project reading: the eye at ``OBSPOS`` looks along +y turned by ``ROTATE``
degrees about z (towards -x for negative values) and tilted down by ``TILT``
degrees; z is up and there is no roll. The image plane lies ``FLENGTH`` in front
of the eye, is 2 units high and ``2 (XRES XPITCH) / (YRES YPITCH)`` wide; pixel
(0, 0) is the top-left one and rays pass through pixel centres.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from csgcheck.scenes.model import Resolution, Scene, Vec3


def _cross(a: Vec3, b: Vec3) -> Vec3:
    return (a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0])


def _dot(a: Vec3, b: Vec3) -> float:
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]


def _unit(v: Vec3) -> Vec3:
    n = math.sqrt(_dot(v, v))
    return (v[0] / n, v[1] / n, v[2] / n)


@dataclass(frozen=True)
class Camera:
    """A pinhole camera with an ``xres`` by ``yres`` pixel grid.

    Attributes
    ----------
    eye : Vec3
        Centre of projection (``OBSPOS``).
    forward, right, up : Vec3
        Orthonormal frame: ``right = forward x z`` (normalised), ``up = right x forward``.
    flength : float
        Distance from the eye to the image plane.
    width, height : float
        Image-plane size; ``height`` is 2.
    xres, yres : int
        Pixel grid.
    """

    eye: Vec3
    forward: Vec3
    right: Vec3
    up: Vec3
    flength: float
    width: float
    height: float
    xres: int
    yres: int

    @classmethod
    def from_scene(cls, scene: Scene, size: tuple[int, int] | None = None) -> Camera:
        """The scene's camera, optionally on another pixel grid of the same framing."""
        res: Resolution = scene.resolution
        obs = scene.observer
        xres, yres = size if size is not None else (res.xres, res.yres)
        rot, tilt = math.radians(obs.rotate), math.radians(obs.tilt)
        forward = (math.sin(rot) * math.cos(tilt), math.cos(rot) * math.cos(tilt), -math.sin(tilt))
        right = _unit(_cross(forward, (0.0, 0.0, 1.0)))
        up = _cross(right, forward)
        width = 2.0 * (res.xres * res.xpitch) / (res.yres * res.ypitch)
        return cls(obs.obspos, forward, right, up, obs.flength, width, 2.0, xres, yres)

    def plane_point(self, px: float, py: float) -> tuple[float, float]:
        """Image-plane coordinates of continuous pixel position ``(px, py)``.

        Pixel ``(i, j)``'s centre is ``(i + 0.5, j + 0.5)``; x grows right, y up.
        """
        return ((px / self.xres - 0.5) * self.width, (0.5 - py / self.yres) * self.height)

    def pixel_position(self, x: float, y: float) -> tuple[float, float]:
        """Continuous pixel position of image-plane point ``(x, y)``: the inverse of
        :meth:`plane_point`."""
        return ((x / self.width + 0.5) * self.xres, (0.5 - y / self.height) * self.yres)

    def ray_direction(self, px: float, py: float) -> Vec3:
        """Unit direction of the ray through continuous pixel position ``(px, py)``."""
        x, y = self.plane_point(px, py)
        f, r, u = self.forward, self.right, self.up
        return _unit(tuple(self.flength * f[k] + x * r[k] + y * u[k] for k in range(3)))  # type: ignore[arg-type]

    def ray_directions(self, offset: tuple[float, float] = (0.5, 0.5)):
        """Unit directions of the rays through every pixel, an ``(yres, xres, 3)`` float64
        array; ``offset`` is the position within the pixel (the centre by default)."""
        import numpy as np

        px = np.arange(self.xres) + offset[0]
        py = np.arange(self.yres) + offset[1]
        x = (px / self.xres - 0.5) * self.width
        y = (0.5 - py / self.yres) * self.height
        d = (
            self.flength * np.array(self.forward)[None, None, :]
            + x[None, :, None] * np.array(self.right)[None, None, :]
            + y[:, None, None] * np.array(self.up)[None, None, :]
        )
        return d / np.linalg.norm(d, axis=2, keepdims=True)

    def project(self, point: Vec3) -> tuple[float, float, float]:
        """Continuous pixel position ``(px, py)`` of ``point`` and its depth along ``forward``."""
        d = tuple(point[k] - self.eye[k] for k in range(3))
        z = _dot(d, self.forward)
        x = self.flength * _dot(d, self.right) / z
        y = self.flength * _dot(d, self.up) / z
        return (*self.pixel_position(x, y), z)

    @property
    def vertical_fov_degrees(self) -> float:
        """Full vertical field of view."""
        return math.degrees(2.0 * math.atan(0.5 * self.height / self.flength))


def pixel_window(resolution: Resolution, size: tuple[int, int] | None = None) -> tuple[int, int, int, int]:
    """The traced window ``(i0, i1, j0, j1)`` (half-open) from ``XRANGE`` and ``YRANGE``.

    Columns ``floor(a W) <= i < ceil(b W)``; rows likewise from the top.
    Pixels outside the window are left black.
    """
    w, h = size if size is not None else (resolution.xres, resolution.yres)
    (xa, xb), (ya, yb) = resolution.xrange, resolution.yrange
    return (
        math.floor(xa * w),
        max(math.ceil(xb * w), math.floor(xa * w) + 1),
        math.floor(ya * h),
        max(math.ceil(yb * h), math.floor(ya * h) + 1),
    )
