"""Scene-to-scene transformations: similarity transforms of scene and eye together (the
metamorphic and stress studies), and the nudge that grows every subtracted or
intersected operand (the documented remedy for coincident faces).
"""

from __future__ import annotations

import dataclasses
import math

from csgcheck.scenes import csg
from csgcheck.scenes.model import Box, Cone, Cylinder, Ground, Lamp, Plane, Polygon, Primitive, Scene, Sphere


def _norm(v) -> float:
    return math.sqrt(sum(x * x for x in v))


def grow(p: Primitive, delta: float) -> Primitive:
    """``p`` with every face moved outward by ``delta`` (scene units).

    A box's face planes move along their normals (``a_i`` widened by ``delta |row_i|``);
    a cylinder grows in radius and at both caps; a cone keeps its half-angle with its
    side and base moved out; half-spaces move their boundary. Polygons are unchanged.
    """
    if isinstance(p, Sphere):
        return dataclasses.replace(p, radius=p.radius + delta)
    if isinstance(p, Box):
        import numpy as np

        m = np.array([p.v1, p.v2, p.v3], float).T
        rows = np.linalg.inv(m)
        da = delta * np.linalg.norm(rows, axis=1)
        loc = np.array(p.loc) - m @ da
        vs = [tuple(float(x) for x in (1 + 2 * da[i]) * m[:, i]) for i in range(3)]
        return dataclasses.replace(p, loc=tuple(float(x) for x in loc), v1=vs[0], v2=vs[1], v3=vs[2])
    if isinstance(p, Cylinder):
        a = p.axis
        loc = tuple(p.loc[k] - delta * a[k] for k in range(3))
        return dataclasses.replace(p, loc=loc, radius=p.radius + delta, height=p.height + 2 * delta)
    if isinstance(p, Cone):
        a = p.axis
        sin_half = p.radius / math.hypot(p.radius, p.height)
        up = delta / sin_half  # the apex moves out along the axis
        height = p.height + delta + up
        loc = tuple(p.loc[k] + up * a[k] for k in range(3))
        return dataclasses.replace(p, loc=loc, height=height, radius=height * p.radius / p.height)
    if isinstance(p, Ground):
        # z <= delta as a PLANE keeps the ground's material and name
        return Plane((0.0, 0.0, 1.0, -delta), p.matl, p.name, p.id)
    if isinstance(p, Plane):
        n = _norm(p.coef[:3])
        return dataclasses.replace(p, coef=(*p.coef[:3], p.coef[3] - delta * n))
    if isinstance(p, Polygon):
        return p
    raise TypeError(f"unknown primitive {p!r}")


def grow_one(scene: Scene, index: int, delta: float) -> Scene:
    """``scene`` with primitive ``index`` alone grown by ``delta`` (scene units; :func:`grow`)."""
    prims = list(scene.primitives)
    prims[index] = grow(prims[index], delta)
    return dataclasses.replace(scene, primitives=tuple(prims))


def nudged_operands(scene: Scene) -> set[int]:
    """Indices of primitives that are subtracted or intersected: every leaf of the right
    operand of a ``-`` or ``*`` node."""
    out: set[int] = set()
    for tree in csg.forest(scene):
        for node in csg.postorder(tree):
            if isinstance(node, csg.Node) and node.op in "-*":
                out |= {leaf.index for leaf in csg.leaves(node.right)}
    return out


def nudge(scene: Scene, eps: float, size: float) -> Scene:
    """Grow every subtracted or intersected operand by ``eps * size`` (see :func:`grow`)."""
    grown = nudged_operands(scene)
    prims = tuple(grow(p, eps * size) if i in grown else p for i, p in enumerate(scene.primitives))
    return dataclasses.replace(scene, primitives=prims)


def polarities(scene: Scene) -> dict[int, int]:
    """Per primitive in a CSG tree, +1 where growing it grows the tree's solid (it is
    subtracted an even number of times on its way to the root), -1 where it shrinks it
    (an odd number: the right operand of an odd number of ``-`` nodes). Iterative, for
    trees of any depth."""
    out: dict[int, int] = {}
    for tree in csg.forest(scene):
        stack = [(tree, 1)]
        while stack:
            node, sign = stack.pop()
            if isinstance(node, csg.Leaf):
                out[node.index] = sign
            else:
                stack.append((node.left, sign))
                stack.append((node.right, -sign if node.op == "-" else sign))
    return out


def inscribed(scene: Scene, deviation: dict[int, float], polarity: int) -> Scene:
    """The scene with each tessellated curved primitive of the given ``polarity`` (see
    :func:`polarities`; standalone primitives count as +1) drawn with its radius less its
    tessellation's ``deviation`` (scene units): a polygon inscribed in a circle of radius r
    contains the circle of radius ``r - deviation``, so a tessellated primitive lies between
    the two. With ``polarity`` +1 this is the smallest solid a tessellated renderer may
    draw, with -1 the largest (subtrahends shrunk)."""
    signs = polarities(scene)

    def shrink(i: int, p: Primitive) -> Primitive:
        if i not in deviation or signs.get(i, 1) != polarity or not isinstance(p, (Sphere, Cylinder, Cone)):
            return p
        return dataclasses.replace(p, radius=max(p.radius - deviation[i], 0.5 * p.radius))

    return dataclasses.replace(scene, primitives=tuple(shrink(i, p) for i, p in enumerate(scene.primitives)))


def _affine_point(v, scale: float, shift) -> tuple[float, float, float]:
    return tuple(scale * v[k] + shift[k] for k in range(3))  # type: ignore[return-value]


def similarity(scene: Scene, scale: float = 1.0, shift=(0.0, 0.0, 0.0)) -> Scene:
    """Scene and eye scaled by ``scale`` about the origin, then moved by ``shift``: the
    picture must not change (rays and lamps move with it)."""

    def prim(p: Primitive) -> Primitive:
        if isinstance(p, Sphere):
            return dataclasses.replace(p, loc=_affine_point(p.loc, scale, shift), radius=p.radius * scale)
        if isinstance(p, Box):
            return dataclasses.replace(
                p,
                loc=_affine_point(p.loc, scale, shift),
                v1=tuple(scale * x for x in p.v1),
                v2=tuple(scale * x for x in p.v2),
                v3=tuple(scale * x for x in p.v3),
            )
        if isinstance(p, (Cone, Cylinder)):
            return dataclasses.replace(
                p, loc=_affine_point(p.loc, scale, shift), radius=p.radius * scale, height=p.height * scale
            )
        if isinstance(p, Ground):
            if shift[2] != 0:
                return Plane((0.0, 0.0, 1.0, -shift[2]), p.matl, p.name, p.id)
            return p
        if isinstance(p, Plane):
            n = p.coef[:3]
            # n.(p - shift)/scale + D <= 0  <=>  n.p + (D scale - n.shift) <= 0
            return dataclasses.replace(p, coef=(*n, p.coef[3] * scale - sum(n[k] * shift[k] for k in range(3))))
        return dataclasses.replace(p, vertices=tuple(_affine_point(v, scale, shift) for v in p.vertices))

    lamps = tuple(Lamp(_affine_point(lp.loc, scale, shift), lp.radius * scale, lp.intens) for lp in scene.lamps)
    obs = dataclasses.replace(scene.observer, obspos=_affine_point(scene.observer.obspos, scale, shift))
    checkers = tuple(
        dataclasses.replace(m, check=dataclasses.replace(m.check, tile=m.check.tile / scale)) if m.check else m
        for m in scene.materials
    )
    return dataclasses.replace(
        scene,
        observer=obs,
        lamps=lamps,
        primitives=tuple(prim(p) for p in scene.primitives),
        materials=checkers,
    )
