"""The packet tracer's generated code (issue 13): ``trace_packet`` for one scene.

The CSG program of each top-level solid (postfix, with BEGIN guards: ``program.py``) is
parsed back into its tree of leaves, guards and operators, and written out as OpenCL C
over packets of rays (``kernels/packet_csg.cl``): each leaf calls its kind's packet span
function with its data offset as a constant, each guard tests its box for the packet's
lanes and skips its subtree when no lane meets it, and each operator merges its operands'
lists, whose capacities (their leaves) are constants, so the lists live in registers.
Same semantics as the interpreter of ``csg.cl`` (GENERIC_TRACE), lane by lane; the
kernel tests compare the two (tests/test_csg_combine.py).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from csgcheck.reference_renderer.layout import (
    OP_BEGIN,
    OP_DIFF,
    OP_INTER,
    OP_LEAF,
    OP_ROOT,
    OP_UNION,
    TOP_HEADER,
    TOP_OFFSETS,
)

#: Most spans a top-level solid's list may hold in the packet tracer (its leaves): a
#: merge costs the square of its lists' capacities, so larger trees go to the
#: interpreter (program.pack).
PACKET_MAX_SPANS = 16


@dataclass(frozen=True)
class Leaf:
    """A primitive's span."""

    prim: int


@dataclass(frozen=True)
class Guard:
    """BEGIN: the body where the ray meets box ``bound`` (and, with ``skip``, where the
    left operand's list is not empty), else the empty list."""

    bound: int
    skip: bool
    body: Leaf | Guard | Combine


@dataclass(frozen=True)
class Combine:
    """COMBINE of two operands by ``op`` (OP_UNION, OP_INTER, OP_DIFF)."""

    op: int
    left: Leaf | Guard | Combine
    right: Leaf | Guard | Combine


Node = Leaf | Guard | Combine


def parse(instructions: list[tuple[int, int, int, int]]) -> Node:
    """The tree of one top-level solid from its instructions (ending in ROOT, BEGIN jumps
    relative to its first instruction)."""
    values: list[Node] = []
    guards: list[tuple[int, int, bool, int]] = []  # (after, bound, skip, values below it)
    for k, (op, a, b, c) in enumerate(instructions):
        while guards and guards[-1][0] == k:
            _, bound, skip, depth = guards.pop()
            body = values.pop()
            assert len(values) == depth, "a guard's block pushes one list"
            values.append(Guard(bound, skip, body))
        if op == OP_ROOT:
            break
        if op == OP_LEAF:
            values.append(Leaf(a))
        elif op == OP_BEGIN:
            guards.append((b, a, bool(c), len(values)))
        elif op in (OP_UNION, OP_INTER, OP_DIFF):
            right, left = values.pop(), values.pop()
            values.append(Combine(op, left, right))
        else:
            raise ValueError(f"opcode {op} has no packet form")
    assert len(values) == 1 and not guards, "one solid per ROOT"
    return values[0]


def capacity(node: Node) -> int:
    """Most spans the node's list holds: its leaves."""
    if isinstance(node, Leaf):
        return 1
    if isinstance(node, Guard):
        return capacity(node.body)
    return capacity(node.left) + capacity(node.right)


_SPAN_CALLS = {
    0: "maskV hit = sphere_span_v(g->data + {off}, o, d, &t0, &t1);",
    1: "maskV hit = box_span_v(g->data + {off}, o, d, &t0, &t1, &f0, &f1);",
    2: "maskV hit = cylinder_span_v(g->data + {off}, o, d, &t0, &t1, &f0, &f1);",
    3: "maskV hit = cone_span_v(g->data + {off}, o, d, &t0, &t1, &f0, &f1);",
    4: "maskV hit = halfspace_span_v(g->data + {off}, o, d, &t0, &t1);",
}


class _Writer:
    """Writes the code of one solid's tree, naming its lists and masks uniquely."""

    def __init__(self, kinds: np.ndarray, offsets: np.ndarray) -> None:
        self.kinds, self.offsets = kinds, offsets
        self.lines: list[str] = []
        self.count = 0

    def fresh(self, prefix: str) -> str:
        self.count += 1
        return f"{prefix}{self.count}"

    def node(self, node: Node, live: str, target: str, left: str | None = None) -> None:
        """Code that writes ``node``'s list for the lanes of mask ``live`` into ListV
        ``target`` (``left``: the list of the left operand, for a skipping guard)."""
        if isinstance(node, Leaf):
            kind, off = int(self.kinds[node.prim]), int(self.offsets[node.prim])
            call = _SPAN_CALLS[kind].format(off=off)
            self.lines.append(f"{{ realV t0, t1; intV f0 = 0, f1 = 0; {call}")
            self.lines.append(f"  list_leaf(&{target}, {live} & hit, t0, t1, f0, f1, {node.prim}); }}")
        elif isinstance(node, Guard):
            mask = self.fresh("m")
            cond = f"{live} & hits_bounds_v(g->bounds + {6 * node.bound}, o, d, inv, tmin, *best)"
            if node.skip:
                assert left is not None, "a skipping guard guards a right operand"
                cond += f" & RM({left}.n > 0)"
            self.lines.append(f"{{ maskV {mask} = {cond}; {target}.n = 0; if (any({mask})) {{")
            self.node(node.body, mask, target)
            self.lines.append("} }")
        else:
            a, b = self.fresh("A"), self.fresh("B")
            self.lines.append(f"{{ ListV {a}, {b};")
            self.node(node.left, live, a)
            self.node(node.right, live, b, left=a)
            ka, kb = capacity(node.left), capacity(node.right)
            self.lines.append(f"  combine_v({node.op}, &{a}, {ka}, &{b}, {kb}, &{target}, g->tol); }}")

    def solid(self, tree: Node, box: int | None, spans_exit: str, after: str, ties: str = "(maskV)(0)") -> None:
        """Code for one top-level solid: its list, then csg.cl's root_done for the lanes
        of ``live``; ``box``: a bound whose test lets the packet skip a one-leaf solid;
        ``ties``: the lanes where an end equal to the best so far is taken."""
        test = "any(live)"
        if box is not None:
            test = f"any(live & hits_bounds_v(g->bounds + {6 * box}, o, d, inv, tmin, *best))"
        cap = capacity(tree)
        self.lines.append(f"if ({test}) {{ ListV R;")
        self.node(tree, "live", "R")
        self.lines.append(f"  if (mode == MODE_SPANS) {{ list_copy(spans, &R, {cap}, live); {spans_exit} }}")
        self.lines.append(f"  maskV rh = root_list_v(&R, {cap}, tmin, best, best_code, mode, live, {ties}); {after} }}")


_SIGNATURE = (
    "(const Geometry *g, V3 o, V3 d, realV tmin, realV *best, intV *best_code, int mode, maskV live, ListV *spans)"
)


#: The packet span call of each kind for a primitive whose data offset is read at run
#: time (a one-leaf solid in the BVH: :func:`packet_code`).
_DATA_SPAN_CALLS = {kind: call.replace("{off}", "g->offsets[prim]") for kind, call in _SPAN_CALLS.items()}


def _leaf_solid_code(kinds_used: list[int]) -> str:
    """``trace_leaf_solid``: a one-leaf top-level solid ``prim`` whose kind and data are
    read from the scene's tables at run time, so that the code does not grow with the
    number of such solids (a flat union of a thousand spheres compiles as one of ten)."""
    cases = "\n".join(
        f"    case {kind}: {{ {_DATA_SPAN_CALLS[kind]} list_leaf(&R, live & hit, t0, t1, f0, f1, prim); break; }}"
        for kind in kinds_used
    )
    return (
        f"PACKET_INLINE maskV trace_leaf_solid(int prim, V3 inv, maskV ties, {_SIGNATURE[1:]} {{\n"
        "    ListV R; R.n = 0;\n    realV t0, t1; intV f0 = 0, f1 = 0;\n"
        f"    switch (g->kinds[prim]) {{\n{cases}\n    default: break;\n    }}\n"
        "    if (mode == MODE_SPANS) { list_copy(spans, &R, 1, live); return live; }\n"
        "    return root_list_v(&R, 1, tmin, best, best_code, mode, live, ties);\n}"
    )


def data_driven(root: list[tuple[int, int, int, int]]) -> bool:
    """Whether a top-level solid in the BVH is traced from the tables, not by generated
    code: a solid of one primitive (its instructions LEAF, ROOT)."""
    return len(root) == 2 and root[0][0] == OP_LEAF


#: The BVH's node stack per packet (a median-split BVH over n solids is about
#: log2(n / leaf size) deep: 64 holds any scene of program.MAX_PRIMITIVES).
BVH_STACK = 64


def ordered_nodes(nodes: list[tuple[int, int]], node_boxes: np.ndarray) -> np.ndarray:
    """The BVH's nodes as the packet tracer reads them, ``(n, 2)`` int32: a leaf's
    ``(first, count)`` as built; an inner node's ``(first, -1 - order)`` with order ``2 *
    axis + flip``: ``axis`` the one along which its children's box centres lie furthest
    apart (0 where they coincide), ``flip`` 1 where child ``first + 1`` comes before child
    ``first`` along it. The packet visits child ``first + (back[axis] ^ flip)`` first,
    ``back`` the sign bits of its first lane's direction."""
    out = np.array(nodes, np.int64).reshape(-1, 2)
    for k, (first, count) in enumerate(nodes):
        if count == 0:
            a, b = node_boxes[first], node_boxes[first + 1]
            with np.errstate(invalid="ignore"):  # an unbounded box has no centre: no order
                apart = np.nan_to_num((b[:3] + b[3:]) - (a[:3] + a[3:]), nan=0.0, posinf=0.0, neginf=0.0)
            axis = int(np.argmax(np.abs(apart)))
            out[k, 1] = -1 - (2 * axis + int(apart[axis] < 0))
    return out.astype(np.int32)


def packet_code(
    roots: list[list[tuple[int, int, int, int]]],
    kinds: np.ndarray,
    offsets: np.ndarray,
    root_boxes: np.ndarray,
    bounds_base: int,
    bvh: tuple[list[int], list[tuple[int, int]], np.ndarray, list[int]] | None,
) -> tuple[str, np.ndarray, np.ndarray]:
    """OpenCL C for ``trace_packet`` (packet_csg.cl's interface): the top-level solids
    ``roots`` (each one's instructions), those in ``bvh`` (``(solids, nodes, node boxes,
    order)`` from program.build_bvh) traversed through it per packet, the others in turn,
    then the polygons.

    The BVH lives in a table, not in the code (TOP_LAYOUT's header, then the nodes'
    ``(first, count)``, then one item per solid in the BVH's order: a one-leaf solid's
    primitive, traced by ``trace_leaf_solid``, or ``-1 - case`` for a solid of generated
    code), so the code grows with the scene's distinct CSG, not with its primitives.

    The packet visits a node's nearer child first, so that a near hit narrows ``best`` and
    the far child's box test culls it: an ordered traversal (Wald, Slusallek, Benthin,
    Wagner, "Interactive rendering with coherent ray tracing", Eurographics 2001). Which
    child is nearer is read from the node's entry, written here (:func:`ordered_nodes`):
    the axis along which the children's box centres lie furthest apart and which of them
    comes first along it, against the sign of the packet's first lane's direction on that
    axis, as in Wald et al.'s kd-tree, without loading either child's box.
    The order differs from packet to packet, but the pictures do not depend on it: where
    two solids' ends are equal, the one earlier in the BVH's order wins (``rank``: the
    position of the solid that gave each lane its best), the first of them that the
    fixed left-first order of csg.cl's interpreter meets.

    Returns the source, the boxes to append to the bounds at ``bounds_base`` (each
    one-leaf solid's box outside the BVH, then the BVH's nodes) and the table."""
    in_bvh = set(bvh[0]) if bvh else set()
    boxes: list[np.ndarray] = []
    box_of: dict[int, int] = {}
    trees = [parse(r) for r in roots]
    for k, tree in enumerate(trees):
        if k not in in_bvh and isinstance(tree, Leaf) and k < len(root_boxes) and np.all(np.isfinite(root_boxes[k])):
            box_of[k] = bounds_base + len(boxes)
            boxes.append(root_boxes[k])
    out = ["/* generated by csgcheck/reference_renderer/packet.py: packet_code() */"]
    body = _Writer(kinds, offsets)
    for k, tree in enumerate(trees):
        if k not in in_bvh:
            body.solid(tree, box_of.get(k), "return live;", "hit |= rh; live &= ~rh; if (!any(live)) return hit;")
    table = np.zeros(TOP_HEADER, np.int32)
    if bvh:
        solids, nodes, node_boxes, order = bvh
        table[TOP_OFFSETS["N_NODES"]] = len(nodes)
        table[TOP_OFFSETS["BVH_BASE"]] = bounds_base + len(boxes)
        boxes += list(node_boxes)
        cases = _Writer(kinds, offsets)
        items: list[int] = []
        leaf_kinds: set[int] = set()
        n_cases = 0
        for local in order:
            k = solids[local]
            if data_driven(roots[k]):
                items.append(roots[k][0][1])
                leaf_kinds.add(int(kinds[roots[k][0][1]]))
                continue
            items.append(-1 - n_cases)
            cases.lines.append(f"case {n_cases}: {{")
            n_cases += 1
            cases.solid(trees[k], None, "return live;", "return rh;", "ties")
            cases.lines.append("  return (maskV)(0); }")
        table = np.concatenate([table, ordered_nodes(nodes, node_boxes).ravel(), np.array(items, np.int32)])
        out.append(_leaf_solid_code(sorted(leaf_kinds)))
        out.append(
            f"PACKET_INLINE maskV trace_bvh_solid(int which, V3 inv, maskV ties, {_SIGNATURE[1:]} {{\n"
            "    switch (which) {\n"
            + "\n".join("    " + line for line in cases.lines)
            + "\n    default: break;\n    }\n    return (maskV)(0);\n}"
        )
        body.lines += [
            "{ __global const int *nodes = g->top + TOP_HEADER;",
            "  int n_nodes = g->top[TOP_N_NODES], bvh_base = g->top[TOP_BVH_BASE];",
            "  __global const int *items = nodes + 2 * n_nodes;",
            f"  int todo[{BVH_STACK}]; int sp = 0; todo[sp++] = 0;",
            "  int back = (d.x.s0 < R(0.0)) | (d.y.s0 < R(0.0)) << 1 | (d.z.s0 < R(0.0)) << 2;",
            "  intV rank = -1;",
            "  while (sp > 0) {",
            "    int n = todo[--sp];",
            "    maskV m = live & hits_bounds_v(g->bounds + 6 * (bvh_base + n), o, d, inv, tmin, *best);",
            "    if (!any(m)) continue;",
            "    int first = nodes[2 * n], count = nodes[2 * n + 1];",
            "    if (count < 0) { /* children first, first + 1: the order code -1 - count (ordered_nodes) */",
            "      int order = -1 - count, near = first + (((back >> (order >> 1)) ^ order) & 1);",
            "      todo[sp++] = 2 * first + 1 - near; todo[sp++] = near; continue;",
            "    }",
            "    for (int k = first; k < first + count; ++k) {",
            "      int item = items[k];",
            "      maskV ties = RM(k < rank);",
            "      realV was = *best; intV was_code = *best_code;",
            "      maskV rh = item >= 0",
            "          ? trace_leaf_solid(item, inv, ties, g, o, d, tmin, best, best_code, mode, m, spans)",
            "          : trace_bvh_solid(-1 - item, inv, ties, g, o, d, tmin, best, best_code, mode, m, spans);",
            "      rank = select(rank, (intV)(k), IM(*best != was) | (*best_code != was_code));",
            "      if (mode == MODE_SPANS) return rh;",
            "      hit |= rh; live &= ~rh; m &= ~rh;",
            "      if (!any(live)) return hit;",
            "    }",
            "  } }",
        ]
    code = "\n".join("    " + line for line in body.lines)
    out.append(
        f"maskV trace_packet{_SIGNATURE} {{\n    maskV hit = 0;\n"
        "    V3 inv = v3((realV)(R(1.0)) / d.x, (realV)(R(1.0)) / d.y, (realV)(R(1.0)) / d.z);\n"
        f"{code}\n"
        "    return hit | polygons_hit_v(g, o, d, tmin, best, best_code, mode, live & ~hit);\n}\n"
    )
    return "\n".join(out) + "\n", np.array(boxes).reshape(-1, 6), table
