"""The CSG tree of a scene (thesis ch. 5) built from its ``CSG`` lines.

The reader has already checked that the lines form a forest (every solid has
one parent, no cycles, every name defined); this module only builds and walks
it.
"""

from __future__ import annotations

from collections.abc import Callable, Container, Iterator, Mapping
from dataclasses import dataclass
from typing import TypeVar

from csgcheck.scenes.model import Operator, Scene


@dataclass(frozen=True)
class Leaf:
    """A primitive, by its index in ``Scene.primitives``."""

    index: int
    name: str


@dataclass(frozen=True, eq=False)
class Node:
    """An inner solid ``left op right`` named by a CSG line's ``NAME3``."""

    op: Operator
    left: Tree
    right: Tree
    name: str


Tree = Leaf | Node
T = TypeVar("T")


def postorder(tree: Tree, whole: Container[Tree] = ()) -> Iterator[Tree]:
    """Every node, children before parents, left before right (iterative: trees of
    thousands of levels are fine); a subtree in ``whole`` is yielded as one, its nodes
    not visited."""
    stack: list[tuple[Tree, bool]] = [(tree, False)]
    while stack:
        node, expanded = stack.pop()
        if isinstance(node, Leaf) or expanded or node in whole:
            yield node
        else:
            stack += [(node, True), (node.right, False), (node.left, False)]


def fold(
    tree: Tree, leaf: Callable[[Leaf], T], node: Callable[[Node, T, T], T], whole: Mapping[Tree, T] | None = None
) -> T:
    """Combine bottom-up: ``leaf(l)`` at leaves, ``node(n, left, right)`` at inner nodes;
    a subtree in ``whole`` is its value there, its nodes not visited (a polyhedron of
    PLANEs made as one solid: ``csgcheck.translators.polyhedra``)."""
    values: list[T] = []
    for n in postorder(tree, whole or ()):
        if whole and n in whole:
            values.append(whole[n])
        elif isinstance(n, Leaf):
            values.append(leaf(n))
        else:
            right = values.pop()
            values.append(node(n, values.pop(), right))
    return values[0]


def depth(tree: Tree) -> int:
    """Number of operator levels: a leaf has depth 0."""
    return fold(tree, lambda _: 0, lambda _, a, b: 1 + max(a, b))


def leaves(tree: Tree) -> Iterator[Leaf]:
    """The leaves left to right."""
    return (n for n in postorder(tree) if isinstance(n, Leaf))


def forest(scene: Scene) -> tuple[Tree, ...]:
    """The solids that make up the picture, in a fixed order.

    First every CSG root (in the order of the lines defining them), then every
    primitive that no CSG line uses (in file order): their union is the scene.
    Polygons are included as leaves; they are surfaces outside any CSG.
    """
    lines = {line.result: line for line in scene.csg}
    index = {p.name: i for i, p in enumerate(scene.primitives)}
    used = {line.left for line in scene.csg} | {line.right for line in scene.csg}
    built: dict[str, Tree] = {}

    def operand(name: str, klass: str) -> Tree:
        return Leaf(index[name], name) if klass == "P" else built[name]

    # build each complex solid after its operands (iteratively; the lines may come in any order)
    for root in (line.result for line in scene.csg if line.result not in used):
        stack = [root]
        while stack:
            name = stack[-1]
            line = lines[name]
            missing = [
                n
                for n, c in ((line.left, line.left_class), (line.right, line.right_class))
                if c == "C" and n not in built
            ]
            if missing:
                stack += missing
                continue
            stack.pop()
            built[name] = Node(
                line.op, operand(line.left, line.left_class), operand(line.right, line.right_class), name
            )
    roots: list[Tree] = [built[line.result] for line in scene.csg if line.result not in used]
    roots += [Leaf(i, p.name) for i, p in enumerate(scene.primitives) if p.name not in used]
    return tuple(roots)
