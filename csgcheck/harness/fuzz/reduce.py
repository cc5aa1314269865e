"""Reducing a scene that shows a finding to a small one that shows the same finding, in the
manner of C-Reduce (Regehr et al., PLDI 2012) and of GraphicsFuzz's reducer: greedy passes of
shrinking edits, each kept only while the finding's signature still holds, repeated until
none applies (a fixed point) or the budget of checks is spent.

The passes, cheapest and largest first:

1. drop a primitive (a CSG node it is an operand of is replaced by the other operand);
2. replace a CSG node by one of its operands (the other operand's primitives go too);
3. drop a lamp; drop reflection (RDEPTH 1); drop the XRANGE/YRANGE window;
4. round every number to 3, then 2, then 1 significant digits;
5. halve the resolution (down to 16 x 11, SSIM's smallest window and a bit).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable, Iterator
from dataclasses import dataclass

from csgcheck.scenes import Scene, SceneError, csg
from csgcheck.scenes.model import CsgLine, Lamp, Polygon

#: Smallest resolution a reduction goes down to (SSIM needs 11 x 11).
MIN_SIZE = (16, 11)


@dataclass
class Reduction:
    """The smallest scene found and what it took."""

    scene: Scene
    checks: int
    steps: list[str]


def _lines(trees: list[csg.Tree]) -> tuple[CsgLine, ...]:
    """CSG lines of a forest (children before parents)."""
    out = []
    for tree in trees:
        for node in csg.postorder(tree):
            if isinstance(node, csg.Node):
                cls = lambda t: "P" if isinstance(t, csg.Leaf) else "C"  # noqa: E731
                out.append(
                    CsgLine(node.left.name, cls(node.left), node.right.name, cls(node.right), node.op, node.name)
                )
    return tuple(out)


def _leaves(tree: csg.Tree) -> set[int]:
    return {t.index for t in csg.postorder(tree) if isinstance(t, csg.Leaf)}


def _without(tree: csg.Tree, index: int) -> csg.Tree | None:
    """``tree`` with leaf ``index`` removed (its parent replaced by the sibling); None if the
    tree was that leaf."""
    if isinstance(tree, csg.Leaf):
        return None if tree.index == index else tree
    left, right = _without(tree.left, index), _without(tree.right, index)
    if left is None:
        return right
    if right is None:
        return left
    return tree if (left is tree.left and right is tree.right) else csg.Node(tree.op, left, right, tree.name)


def _rebuild(scene: Scene, trees: list[csg.Tree], drop: set[int]) -> Scene:
    """``scene`` with the primitives of ``drop`` removed and its CSG lines made from ``trees``."""
    keep = [i for i in range(len(scene.primitives)) if i not in drop]
    prims = tuple(scene.primitives[i] for i in keep)
    return dataclasses.replace(scene, primitives=prims, csg=_lines(trees))


def drop_primitive(scene: Scene, index: int) -> Scene:
    """``scene`` without primitive ``index``."""
    trees = [t for t in (_without(tree, index) for tree in csg.forest(scene)) if t is not None]
    return _rebuild(scene, [t for t in trees if isinstance(t, csg.Node)], {index})


def _nodes(scene: Scene) -> Iterator[csg.Node]:
    for tree in csg.forest(scene):
        for node in csg.postorder(tree):
            if isinstance(node, csg.Node):
                yield node


def collapse(scene: Scene, name: str, keep_left: bool) -> Scene:
    """``scene`` with the CSG node ``name`` replaced by one operand; the other's primitives go."""

    def walk(tree: csg.Tree) -> tuple[csg.Tree, set[int]]:
        if isinstance(tree, csg.Leaf):
            return tree, set()
        if tree.name == name:
            kept, gone = (tree.left, tree.right) if keep_left else (tree.right, tree.left)
            return kept, _leaves(gone)
        (left, a), (right, b) = walk(tree.left), walk(tree.right)
        if left is tree.left and right is tree.right:
            return tree, a | b
        return csg.Node(tree.op, left, right, tree.name), a | b

    trees, dropped = [], set()
    for tree in csg.forest(scene):
        t, gone = walk(tree)
        trees.append(t)
        dropped |= gone
    # renumbering: the trees hold indices into the old primitive list, but lines use names
    return _rebuild(scene, [t for t in trees if isinstance(t, csg.Node)], dropped)


def _round(x: float, digits: int) -> float:
    if x == 0 or not math.isfinite(x):
        return x
    return float(f"{x:.{digits}g}")


def _rounded(value, digits: int):
    if isinstance(value, float):
        return _round(value, digits)
    if isinstance(value, tuple):
        return tuple(_rounded(v, digits) for v in value)
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        changes = {f.name: _rounded(getattr(value, f.name), digits) for f in dataclasses.fields(value)}
        return dataclasses.replace(value, **changes)
    return value


def round_numbers(scene: Scene, digits: int) -> Scene:
    """Every number of the primitives, lamps and camera to ``digits`` significant digits
    (polygons keep theirs: rounding would bend them off their plane)."""
    prims = tuple(p if isinstance(p, Polygon) else _rounded(p, digits) for p in scene.primitives)
    lamps = tuple(_rounded(lp, digits) for lp in scene.lamps)
    return dataclasses.replace(scene, primitives=prims, lamps=lamps, observer=_rounded(scene.observer, digits))


def _candidates(scene: Scene) -> Iterator[tuple[str, Callable[[], Scene]]]:
    """Shrinking edits of ``scene``, largest first, each as (description, make)."""
    for i in reversed(range(len(scene.primitives))):
        yield f"drop {scene.primitives[i].name}", lambda i=i: drop_primitive(scene, i)
    for node in _nodes(scene):
        for keep_left in (True, False):
            side = node.left.name if keep_left else node.right.name
            yield f"{node.name} -> {side}", lambda n=node.name, k=keep_left: collapse(scene, n, k)
    for k in reversed(range(len(scene.lamps))):
        lamps: tuple[Lamp, ...] = scene.lamps[:k] + scene.lamps[k + 1 :]
        yield f"drop lamp {k + 1}", lambda lamps=lamps: dataclasses.replace(scene, lamps=lamps)
    if scene.environment.rdepth > 1:
        env = dataclasses.replace(scene.environment, rdepth=1)
        yield "RDEPTH 1", lambda env=env: dataclasses.replace(scene, environment=env)
    res = scene.resolution
    if (res.xrange, res.yrange) != ((0.0, 1.0), (0.0, 1.0)):
        full = dataclasses.replace(res, xrange=(0.0, 1.0), yrange=(0.0, 1.0))
        yield "no window", lambda full=full: dataclasses.replace(scene, resolution=full)
    for digits in (3, 2, 1):
        yield f"round to {digits} digits", lambda d=digits: round_numbers(scene, d)
    w, h = res.xres // 2, res.yres // 2
    if w >= MIN_SIZE[0] and h >= MIN_SIZE[1]:
        half = dataclasses.replace(res, xres=w, yres=h)
        yield f"{w}x{h}", lambda half=half: dataclasses.replace(scene, resolution=half)


def reduce(scene: Scene, holds: Callable[[Scene], bool], budget: int = 80) -> Reduction:
    """The smallest scene reachable from ``scene`` by the passes of the module docstring
    while ``holds`` (the finding's signature still shows); at most ``budget`` checks."""
    from csgcheck.harness.fuzz.generate import checked

    checks, steps = 0, []
    changed = True
    while changed and checks < budget:
        changed = False
        for what, make in _candidates(scene):
            if checks >= budget:
                break
            try:
                candidate = checked(dataclasses.replace(make(), name=scene.name))
            except (SceneError, ValueError):  # an edit the reader refuses (a degenerate polygon...)
                continue
            if candidate == scene:
                continue
            checks += 1
            if holds(candidate):
                scene, changed = candidate, True
                steps.append(what)
                break  # the candidates of the smaller scene next
    return Reduction(scene, checks, steps)
