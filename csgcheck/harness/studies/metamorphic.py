"""Metamorphic checks of the reference renderer: transformations of a scene that must not
change which primitive each pixel shows (GraphicsFuzz-style; validation.md).

- move: scene and eye moved together by a large offset;
- scale: scene and eye scaled together;
- union order: the operands of every union swapped;
- union grouping: ``(A + B) + C`` regrouped as ``A + (B + C)`` wherever it occurs;
- split sphere: a sphere replaced by the union of its two halves (sphere ∩ half-space);
- object behind: a sphere added behind the eye.

Each transformed scene is rendered, its primitive indices mapped back to the original
ones, and its ID map compared with the original's: they must agree everywhere but on
the one-pixel edge band, where at most :data:`BAND_SHARE` of the band may differ.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from csgcheck.harness.judge.diagnose import united_pixels
from csgcheck.harness.judge.regions import edge_band
from csgcheck.harness.renderers import Reference, RenderCache, Renderer
from csgcheck.scenes import Camera, Scene, csg, transform
from csgcheck.scenes.geometry import scene_extent
from csgcheck.scenes.ids import BACKGROUND, LAMP
from csgcheck.scenes.model import CsgLine, Plane, Sphere
from csgcheck.scenes.request import RenderRequest

#: Largest share of the edge band allowed to differ (pixel centres within rounding of an edge).
BAND_SHARE = 0.02


@dataclass
class Transformed:
    """A transformed scene and, per primitive of it, the original primitive's index."""

    scene: Scene
    origin: list[int]


@dataclass
class Result:
    name: str
    agreement: float
    outside_band: int
    band_share: float
    ok: bool
    ids: np.ndarray | None = None

    def to_json(self) -> dict[str, object]:
        return {
            "name": self.name,
            "agreement": self.agreement,
            "outside_band": self.outside_band,
            "band_share": self.band_share,
            "ok": self.ok,
        }


def _identity(scene: Scene) -> list[int]:
    return list(range(len(scene.primitives)))


def lines_from_trees(trees: list[csg.Tree]) -> tuple[CsgLine, ...]:
    """CSG lines for trees whose inner nodes may be new (fresh names ``M1``, ``M2``, ...)."""
    out: list[CsgLine] = []
    counter = [0]
    for tree in trees:

        def node(n: csg.Node, a: tuple[str, str], b: tuple[str, str]) -> tuple[str, str]:
            counter[0] += 1
            name = f"M{counter[0]}"
            out.append(CsgLine(a[0], a[1], b[0], b[1], n.op, name))  # type: ignore[arg-type]
            return name, "C"

        csg.fold(tree, lambda leaf: (leaf.name, "P"), node)
    return tuple(out)


def _with_trees(scene: Scene, trees: list[csg.Tree]) -> Scene:
    return dataclasses.replace(scene, csg=lines_from_trees([t for t in trees if isinstance(t, csg.Node)]))


def move(scene: Scene) -> Transformed:
    size, _ = scene_extent(scene)
    return Transformed(transform.similarity(scene, 1.0, (37.5 * size, -21.25 * size, 3.5 * size)), _identity(scene))


def scale(scene: Scene) -> Transformed:
    return Transformed(transform.similarity(scene, 7.25), _identity(scene))


def _rebuild(scene: Scene, fn: Callable[[csg.Node, csg.Tree, csg.Tree], csg.Tree]) -> Scene:
    trees = [
        csg.fold(t, lambda leaf: leaf, lambda n, a, b: fn(n, a, b)) if isinstance(t, csg.Node) else t
        for t in csg.forest(scene)
    ]
    return _with_trees(scene, trees)


def union_order(scene: Scene) -> Transformed:
    swapped = _rebuild(
        scene, lambda n, a, b: csg.Node(n.op, b, a, n.name) if n.op == "+" else csg.Node(n.op, a, b, n.name)
    )
    return Transformed(swapped, _identity(scene))


def union_grouping(scene: Scene) -> Transformed:
    def regroup(n: csg.Node, a: csg.Tree, b: csg.Tree) -> csg.Tree:
        if n.op == "+" and isinstance(a, csg.Node) and a.op == "+":
            return csg.Node("+", a.left, csg.Node("+", a.right, b, n.name + "r"), n.name)
        return csg.Node(n.op, a, b, n.name)

    return Transformed(_rebuild(scene, regroup), _identity(scene))


def split_sphere(scene: Scene) -> Transformed | None:
    """The first sphere replaced by the union of its halves on either side of a tilted
    plane through its centre."""
    index = next((i for i, p in enumerate(scene.primitives) if isinstance(p, Sphere)), None)
    if index is None:
        return None
    s = scene.primitives[index]
    n = np.array([0.3, -0.5, 0.8])
    n /= np.linalg.norm(n)
    d = -float(n @ np.array(s.loc))
    names = {p.name for p in scene.primitives}
    base = s.name
    while any(f"{base}_{k}" in names for k in ("h1", "h2", "cut1", "cut2")):
        base += "_"
    half2 = dataclasses.replace(s, name=f"{base}_h2", id=None)
    cut1 = Plane((*n, d), s.matl, f"{base}_cut1")
    cut2 = Plane((*(-n), -d), s.matl, f"{base}_cut2")
    prims = list(scene.primitives)
    prims[index] = dataclasses.replace(s, name=f"{base}_h1")
    new_index = {f"{base}_h2": len(prims), f"{base}_cut1": len(prims) + 1, f"{base}_cut2": len(prims) + 2}
    prims += [half2, cut1, cut2]
    origin = _identity(scene) + [index, index, index]
    halves = csg.Node(
        "+",
        csg.Node("*", csg.Leaf(index, f"{base}_h1"), csg.Leaf(new_index[f"{base}_cut1"], f"{base}_cut1"), "H1"),
        csg.Node(
            "*",
            csg.Leaf(new_index[f"{base}_h2"], f"{base}_h2"),
            csg.Leaf(new_index[f"{base}_cut2"], f"{base}_cut2"),
            "H2",
        ),
        "HALVES",
    )
    trees = [
        csg.fold(
            t, lambda leaf: halves if leaf.index == index else leaf, lambda nd, a, b: csg.Node(nd.op, a, b, nd.name)
        )
        for t in csg.forest(scene)
    ]
    out = dataclasses.replace(scene, primitives=tuple(prims))
    return Transformed(_with_trees(out, trees), origin)


def object_behind(scene: Scene) -> Transformed:
    cam = Camera.from_scene(scene)
    size, _ = scene_extent(scene)
    r = 0.05 * size
    centre = tuple(cam.eye[k] - (2 * r + 0.1 * size) * cam.forward[k] for k in range(3))
    names = {p.name for p in scene.primitives}
    name = "BEHIND"
    while name in names:
        name += "_"
    extra = Sphere(centre, r, scene.materials[0].type, name)
    return Transformed(
        dataclasses.replace(scene, primitives=(*scene.primitives, extra)), [*_identity(scene), len(scene.primitives)]
    )


TRANSFORMS: dict[str, Callable[[Scene], Transformed | None]] = {
    "move scene and eye": move,
    "scale scene and eye": scale,
    "union operands swapped": union_order,
    "(A+B)+C as A+(B+C)": union_grouping,
    "sphere split into halves": split_sphere,
    "object behind the eye": object_behind,
}


def check(
    scene: Scene,
    request: RenderRequest | None = None,
    reference: Renderer | None = None,
    cache: RenderCache | None = None,
) -> list[Result]:
    """Run every applicable transformation and compare the reference's ID maps with the
    original's (``request``: its size and precision; ``cache``: the original's render may be
    there already)."""
    request = (request or RenderRequest()).resolved(scene)
    reference = reference or Reference()
    cache = cache if cache is not None else RenderCache()
    base_out = cache.render(reference, scene, request)
    base = base_out.ids
    band = edge_band(base)
    results = []
    for name, fn in TRANSFORMS.items():
        t = fn(scene)
        if t is None:
            continue
        ids = reference.render(t.scene, request).ids
        lut = np.array(t.origin + [LAMP, BACKGROUND])  # index -2 -> lamp, -1 -> background
        mapped = np.where(ids >= 0, lut[np.maximum(ids, 0)], ids)
        differ = mapped != base
        # a surface that united primitives share may bear either name, by their order (found
        # by fuzzing: boxes sharing faces in a union, its operands swapped)
        differ &= ~united_pixels(scene, differ, base_out, mapped)
        outside = int((differ & ~band).sum())
        share = float((differ & band).sum() / max(band.sum(), 1))
        ok = outside == 0 and share <= BAND_SHARE
        results.append(Result(name, float((~differ).mean()), outside, share, ok, mapped))
    return results


def describe(results: list[Result]) -> str:
    """One line per result."""
    return "\n".join(
        f"{r.name:<28} {100 * r.agreement:8.3f} %  outside band {r.outside_band:4d}  band {100 * r.band_share:.2f} %  "
        + ("agrees" if r.ok else "DIFFERS")
        for r in results
    )


__all__ = ["BAND_SHARE", "TRANSFORMS", "Result", "check", "describe"]
