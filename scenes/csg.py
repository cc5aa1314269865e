"""The CSG tree of a scene (thesis ch. 5) built from its ``CSG`` lines.

The reader has already checked that the lines form a forest (every solid has
one parent, no cycles, every name defined); this module only builds and walks
it.
"""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass

from .model import Operator, Scene


@dataclass(frozen=True)
class Leaf:
    """A primitive, by its index in ``Scene.primitives``."""

    index: int
    name: str


@dataclass(frozen=True)
class Node:
    """An inner solid ``left op right`` named by a CSG line's ``NAME3``."""

    op: Operator
    left: Tree
    right: Tree
    name: str


Tree = Leaf | Node


def depth(tree: Tree) -> int:
    """Number of operator levels: a leaf has depth 0."""
    if isinstance(tree, Leaf):
        return 0
    return 1 + max(depth(tree.left), depth(tree.right))


def leaves(tree: Tree) -> Iterator[Leaf]:
    """The leaves left to right."""
    if isinstance(tree, Leaf):
        yield tree
    else:
        yield from leaves(tree.left)
        yield from leaves(tree.right)


def forest(scene: Scene) -> tuple[Tree, ...]:
    """The solids that make up the picture, in a fixed order.

    First every CSG root (in the order of the lines defining them), then every
    primitive that no CSG line uses (in file order): their union is the scene.
    Polygons are included as leaves; they are surfaces outside any CSG.
    """
    lines = {line.result: line for line in scene.csg}
    index = {p.name: i for i, p in enumerate(scene.primitives)}
    used = {line.left for line in scene.csg} | {line.right for line in scene.csg}

    def build(name: str, klass: str) -> Tree:
        if klass == "P":
            return Leaf(index[name], name)
        line = lines[name]
        return Node(line.op, build(line.left, line.left_class), build(line.right, line.right_class), name)

    roots: list[Tree] = [build(line.result, "C") for line in scene.csg if line.result not in used]
    roots += [Leaf(i, p.name) for i, p in enumerate(scene.primitives) if p.name not in used]
    return tuple(roots)
