"""Point membership of primitives and CSG trees, vectorised over points (numpy, fp64).

The reference definition of each solid, independent of any ray caster: used to check
span lists, to estimate CSG volumes by Monte Carlo and by the metamorphic checks.
Boundaries count as inside (closed solids).
"""

from __future__ import annotations

import functools
from collections.abc import Sequence

import numpy as np

from csgcheck.scenes import csg
from csgcheck.scenes.model import Box, Cone, Cylinder, Ground, Plane, Polygon, Primitive, Scene, Sphere


def _axial(p: Cone | Cylinder) -> tuple[np.ndarray, np.ndarray]:
    axis = np.array(p.axis)
    base = np.array(p.base_centre if isinstance(p, Cone) else p.loc, float)
    return base, axis


def inside_primitive(p: Primitive, pts: np.ndarray) -> np.ndarray:
    """Boolean mask of the ``(N, 3)`` points inside primitive ``p`` (polygons: none)."""
    pts = np.asarray(pts, float)
    if isinstance(p, Sphere):
        loc, r2 = _constants(p)
        return np.sum((pts - loc) ** 2, axis=1) <= r2
    if isinstance(p, Box):
        loc, box_from_world_t = _constants(p)
        abc = (pts - loc) @ box_from_world_t
        return np.all((abc >= 0) & (abc <= 1), axis=1)
    if isinstance(p, (Cone, Cylinder)):
        base, axis = _constants(p)
        rel = pts - base
        z = rel @ axis
        r2 = np.sum(rel * rel, axis=1) - z * z
        if isinstance(p, Cylinder):
            return (z >= 0) & (z <= p.height) & (r2 <= p.radius**2)
        radius = p.radius * (p.height - z) / p.height
        return (z >= 0) & (z <= p.height) & (r2 <= radius * radius)
    if isinstance(p, Ground):
        return pts[:, 2] <= 0
    if isinstance(p, Plane):
        normal, offset = _constants(p)
        return pts @ normal + offset <= 0
    if isinstance(p, Polygon):
        return np.zeros(len(pts), bool)
    raise TypeError(f"unknown primitive {p!r}")


@functools.lru_cache(maxsize=65536)
def _constants(p: Primitive) -> tuple:
    """What :func:`inside_primitive` computes of ``p`` before its points, made once per
    primitive (the judge's bisections ask the same primitive dozens of times over a few
    points: a box's inverse frame was most of each call's cost)."""
    if isinstance(p, Sphere):
        return np.array(p.loc), p.radius**2
    if isinstance(p, Box):
        return np.array(p.loc), np.linalg.inv(np.array([p.v1, p.v2, p.v3], float).T).T
    if isinstance(p, (Cone, Cylinder)):
        return _axial(p)
    if isinstance(p, Plane):
        return np.array(p.normal), p.offset
    raise TypeError(f"no constants for {p!r}")


def inside_tree(scene: Scene, tree: csg.Tree, pts: np.ndarray) -> np.ndarray:
    """Membership in a CSG tree (Table 5.1 pointwise)."""
    ops = {"+": np.logical_or, "*": np.logical_and, "-": lambda a, b: a & ~b}
    return csg.fold(
        tree,
        lambda leaf: inside_primitive(scene.primitives[leaf.index], pts),
        lambda node, a, b: ops[node.op](a, b),
    )


def inside_scene(scene: Scene, pts: np.ndarray) -> np.ndarray:
    """Membership in the scene: the union of its top-level solids."""
    pts = np.asarray(pts, float)
    out = np.zeros(len(pts), bool)
    for tree in csg.forest(scene):
        out |= inside_tree(scene, tree, pts)
    return out


def surface_distance(p: Primitive, pts: np.ndarray) -> np.ndarray:
    """Approximate distance from each point to the surface of ``p``: exact on and near a
    face (the largest signed face-plane distance, or the radial distance for spheres,
    cylinders and cones), used to tell whether two primitives' surfaces coincide."""
    pts = np.asarray(pts, float)
    if isinstance(p, Sphere):
        return np.abs(np.linalg.norm(pts - np.array(p.loc), axis=1) - p.radius)
    if isinstance(p, Box):
        m = np.array([p.v1, p.v2, p.v3], float).T
        rows = np.linalg.inv(m)
        abc = (pts - np.array(p.loc)) @ rows.T
        scale = np.linalg.norm(rows, axis=1)
        sd = np.maximum(-abc, abc - 1) / scale
        return np.abs(sd.max(axis=1))
    if isinstance(p, (Cone, Cylinder)):
        base, axis = _axial(p)
        rel = pts - base
        z = rel @ axis
        r = np.sqrt(np.maximum(np.sum(rel * rel, axis=1) - z * z, 0.0))
        if isinstance(p, Cylinder):
            side = r - p.radius
        else:
            cos_half = p.height / np.hypot(p.radius, p.height)
            side = (r - p.radius * (p.height - z) / p.height) * cos_half
        return np.abs(np.maximum.reduce([side, -z, z - p.height]))
    if isinstance(p, Ground):
        return np.abs(pts[:, 2])
    if isinstance(p, Plane):
        return np.abs(pts @ np.array(p.normal) + p.offset)
    if isinstance(p, Polygon):
        v = np.array(p.vertices, float)
        n = np.cross(v[1] - v[0], v[2] - v[0])
        n /= np.linalg.norm(n)
        return np.abs((pts - v[0]) @ n)
    raise TypeError(f"unknown primitive {p!r}")


#: Most primitives whose surfaces may pass through one point for :func:`bounds_at` to try
#: every way of counting them in or out (2**n forest evaluations); beyond it, a point counts
#: as bounded.
MAX_AMBIGUOUS = 8


def _forest_member(scene: Scene, trees: tuple[csg.Tree, ...], member: np.ndarray) -> np.ndarray:
    """The scene's membership from per-primitive membership ``member`` ``(N, P)``."""
    ops = {"+": np.logical_or, "*": np.logical_and, "-": lambda a, b: a & ~b}
    out = np.zeros(len(member), bool)
    for tree in trees:
        out |= csg.fold(tree, lambda leaf: member[:, leaf.index], lambda node, a, b: ops[node.op](a, b))
    return out


def bounds_at(scene: Scene, ks: Sequence[int], pts: np.ndarray, tol: float) -> np.ndarray:
    """Whether the surface of each primitive of ``ks``, all of which pass through each of the
    ``(N, 3)`` points, can bound the scene's solid there (Table 5.1 pointwise): whether
    counting it in or out changes the scene's membership, for some way of counting in or out
    the other primitives whose surfaces also pass within ``tol`` of the point (ambiguous
    there; the rest are taken as :func:`inside_primitive` says). A face of a box that is
    inside a sphere bounds ``box * sphere``; outside it, it does not, whatever renderer names
    it. Polygons always bound (they are surfaces outside any CSG). The memberships of every
    primitive at the points are computed once for all of ``ks``."""
    pts = np.asarray(pts, float)
    out = np.ones(len(pts), bool)
    ks = [k for k in ks if not isinstance(scene.primitives[k], Polygon)]
    if not ks or not len(pts):
        return out
    trees = csg.forest(scene)
    member = np.stack([inside_primitive(p, pts) for p in scene.primitives], axis=1)
    close = np.stack([surface_distance(p, pts) < tol for p in scene.primitives], axis=1)
    for k in ks:
        out &= _bounds(scene, trees, k, member, close)
    return out


def _bounds(scene: Scene, trees, k: int, member: np.ndarray, close: np.ndarray) -> np.ndarray:
    """:func:`bounds_at` of one primitive ``k``, from the points' memberships and which
    surfaces pass close to them."""
    out = np.ones(len(member), bool)
    near = close.copy()
    near[:, k] = False
    patterns, group = np.unique(near, axis=0, return_inverse=True)
    for g, pattern in enumerate(patterns):
        ambiguous = np.flatnonzero(pattern)
        if len(ambiguous) > MAX_AMBIGUOUS:
            continue
        sel = np.flatnonzero(group.ravel() == g)
        base = member[sel]
        found = np.zeros(len(sel), bool)
        for bits in range(1 << len(ambiguous)):
            trial = base.copy()
            trial[:, ambiguous] = [(bits >> i) & 1 == 1 for i in range(len(ambiguous))]
            trial[:, k] = True
            with_k = _forest_member(scene, trees, trial)
            trial[:, k] = False
            found |= with_k != _forest_member(scene, trees, trial)
            if found.all():
                break
        out[sel] = found
    return out


def ray_breakpoints(p: Primitive, origin: np.ndarray, dirs: np.ndarray) -> np.ndarray:
    """Distances along the rays ``origin + t dirs`` (``dirs``: ``(N, 3)``) at which a ray
    may cross the boundary of ``p``: the roots of each of its boundary's equations (a
    sphere's or a side's quadric, a box's six face planes, a cylinder's or cone's two cap
    planes), ``(N, k)``, NaN where there is none. Membership in ``p``
    (:func:`inside_primitive`) is constant between consecutive breakpoints, so a CSG tree's
    along a ray is known from its value at their midpoints. ``origin`` is one point; for a
    PLANE or the GROUND it may be one per ray, ``(N, 3)`` (``diagnose.boundary_crossings``)."""
    o = np.asarray(origin, float)
    d = np.asarray(dirs, float)
    if isinstance(p, Sphere):
        loc, r2 = _constants(p)
        return _quadratic_roots(np.sum(d * d, axis=1), 2 * d @ (o - loc), np.sum((o - loc) ** 2) - r2)
    if isinstance(p, Box):
        loc, box_from_world_t = _constants(p)
        o_abc, d_abc = (o - loc) @ box_from_world_t, d @ box_from_world_t
        with np.errstate(divide="ignore", invalid="ignore"):
            return np.concatenate([(0.0 - o_abc) / d_abc, (1.0 - o_abc) / d_abc], axis=1)
    if isinstance(p, (Cone, Cylinder)):
        base, axis = _constants(p)
        z0, dz = (o - base) @ axis, d @ axis
        o_perp, d_perp = (o - base) - z0 * axis, d - dz[:, None] * axis
        k = 0.0 if isinstance(p, Cylinder) else p.radius / p.height  # the radius is r - k z
        rim = p.radius - k * z0
        side = _quadratic_roots(
            np.sum(d_perp * d_perp, axis=1) - k * k * dz * dz,
            2 * (d_perp @ o_perp + k * dz * rim),
            np.full(len(d), o_perp @ o_perp - rim * rim),
        )
        with np.errstate(divide="ignore", invalid="ignore"):
            caps = np.stack([(0.0 - z0) / dz, (p.height - z0) / dz], axis=1)
        return np.concatenate([side, caps], axis=1)
    if isinstance(p, (Ground, Plane)):
        normal, offset = (np.array([0.0, 0.0, 1.0]), 0.0) if isinstance(p, Ground) else _constants(p)
        with np.errstate(divide="ignore", invalid="ignore"):
            return (-(o @ normal + offset) / (d @ normal))[:, None]
    return np.full((len(d), 0), np.nan)  # a polygon holds no point


def _quadratic_roots(a: np.ndarray, b: np.ndarray, c: np.ndarray) -> np.ndarray:
    """Both real roots of ``a t^2 + b t + c`` per row (``(N, 2)``; the linear root where
    ``a`` is 0; NaN where there is none)."""
    disc = b * b - 4 * a * c
    with np.errstate(divide="ignore", invalid="ignore"):
        root = np.sqrt(np.where(disc >= 0, disc, np.nan))
        quad = np.stack([(-b - root) / (2 * a), (-b + root) / (2 * a)], axis=1)
        linear = np.stack([-c / b, np.full(len(b), np.nan)], axis=1)
    return np.where((a == 0)[:, None], linear, quad)
