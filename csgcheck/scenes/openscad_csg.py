"""OpenSCAD's CSG export read into a scene, *as meant* (issue 26): the flattened tree that
``openscad -o model.csg model.scad`` writes (OpenSCAD's own evaluator has run every module,
loop and variable; src/nodedumper.cc writes one node a line), mapped onto the thesis's solids.

The format and every rule below are OpenSCAD 2021.01's, with their sources, in
docs/openscad-csg-export.md. The mapping:

- ``multmatrix(M)`` composes the affine frame (its bottom row must be ``[0, 0, 0, 1]``);
- ``cube(size, center)`` is a BOX whose edges V1-V3 are the frame's columns times the size
  (any affine frame: the BOX's edges need not be orthogonal);
- ``sphere(r)`` under a similarity (the frame's columns orthogonal and of one length) is a
  SPHERE; under any other frame it is an ellipsoid, which ``.RT`` cannot hold;
- ``cylinder(h, r1, r2, center)`` whose frame maps its base circle to a circle and its axis
  square to it is a CYLINDER (``r1 = r2``), a CONE (one radius 0), or a frustum: the CONE it
  is cut from, intersected with the PLANE of its narrow end;
- ``color([r, g, b, a])`` gives the primitives under it a MATERIAL of that colour (alpha is
  ignored); ``group``, ``union`` and ``render`` are ``+`` of their children; ``difference``
  is its first child ``-`` each of the others; ``intersection`` is ``*``;
- the ``%`` modifier's subtree is left out (OpenSCAD's render and export leave it out too),
  ``#`` is kept (it only highlights).

- ``polyhedron(points, faces)`` is the union (``+``) of its convex cells, each the PLANEs of
  its faces joined by ``*``, exactly, in both readings (issue 44,
  :mod:`csgcheck.scenes.convex_cells`; its winding checked as OpenSCAD checks it).

Anything else (``linear_extrude``, ``rotate_extrude``, ``hull``, ``minkowski``, ``import``,
``text``, ``surface``, ``projection``, 2D nodes, ``resize``, as meant a sphere or cylinder under
a frame that deforms it) is, as meant, a :class:`SceneError` naming the node and its line and
column in the ``.csg``; in the meshed reading with a mesher at hand (``csgcheck import``), its
subtree is OpenSCAD's own mesh of it, as convex PLANE cells (:mod:`csgcheck.scenes.openscad_meshes`).

That is the reading *as meant* (:attr:`Reading.MEANT`). The reading *as OpenSCAD meshes it*
(:attr:`Reading.MESHED`, ``csgcheck import --reading meshed``) differs only in spheres and
cylinders: each is the convex polyhedron OpenSCAD makes of it (its ``$fn``/``$fa``/``$fs``
fragment count, its vertices; :mod:`csgcheck.scenes.openscad_polyhedra`), written as the PLANEs of its
faces joined by ``*``, under any affine frame (an unevenly scaled sphere is still a convex
polyhedron), so the reference renders the very solid OpenSCAD renders. Cubes are BOXes in both.

What ``.RT`` cannot hold is refused at the node, before anything is written (issue 40): a number
the ``.RT`` reader would refuse (inf, nan, a magnitude over ``rt_reader.MAX_MAGNITUDE``, also one
a product of frames overflows to, or the framing camera's), a BOX it calls degenerate, a model of
more than :data:`MAX_PRIMITIVES` primitives or a file of more than :data:`MAX_MODEL_BYTES`. The
text is parsed as a stream of tokens and the tree let go as it is walked, so memory stays some
thirty times the text at most.
"""

from __future__ import annotations

import collections
import enum
import math
import os
import re
from collections.abc import Iterator
from dataclasses import dataclass, field
from typing import NamedTuple

import numpy as np

from csgcheck.scenes import openscad_meshes as meshes
from csgcheck.scenes import openscad_polyhedra as polyhedra
from csgcheck.scenes import rt_reader
from csgcheck.scenes.errors import SceneError
from csgcheck.scenes.geometry import primitive_bounds
from csgcheck.scenes.model import (
    AmbientLight,
    Box,
    Cone,
    CsgLine,
    Cylinder,
    Environment,
    Lamp,
    Material,
    Observer,
    Plane,
    Resolution,
    Scene,
    Sphere,
)

#: Relative tolerance of the similarity and square-axis tests: OpenSCAD writes every matrix
#: entry to 6 significant digits (src/value.cc:52-65), and composed rotations come out
#: non-orthogonal by a few 1e-6 (example021 failed a test at 1e-6).
FRAME_TOLERANCE = 1e-5
#: Nodes that are the union of their children.
UNIONS = frozenset({"group", "union", "render"})
#: The primitives of the tree (each one primitive of the scene as meant, a frustum two).
PRIMITIVES = frozenset({"cube", "sphere", "cylinder"})
#: Nodes that are CSG geometry or structure, mapped by :func:`_solid`.
SUPPORTED = UNIONS | {"difference", "intersection", "multmatrix", "color"} | PRIMITIVES
#: Polyhedral nodes read as unions of convex PLANE cells (:mod:`csgcheck.scenes.openscad_meshes`):
#: ``polyhedron`` in both readings, exactly.
POLYHEDRA = frozenset({"polyhedron"})
#: The default colour of OpenSCAD's CGAL faces (#f9d72c, src/colormap.cc "Cornfield"),
#: for primitives under no ``color()``.
DEFAULT_COLOUR = (0.976, 0.843, 0.173)

_TOKEN = re.compile(
    r"""(?P<space>[ \t\r]+)|(?P<newline>\n)|(?P<comment>//[^\n]*)
    |(?P<number>[-+]?(?:(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?|inf|nan)(?![A-Za-z0-9_]))
    |(?P<name>\$?[A-Za-z_][A-Za-z0-9_]*)
    |(?P<string>"(?:[^"\\\n]|\\.)*")
    |(?P<punct>[()\[\]{},;=:%#!*])
    |(?P<bad>.)""",
    re.X | re.S,
)


class _Token(NamedTuple):
    """One token: a tuple, the cheapest object to make a million of (a frozen dataclass's
    ``__init__`` sets each field through ``object.__setattr__``)."""

    kind: str
    text: str
    line: int
    column: int


@dataclass(slots=True)
class Node:
    """One node of the ``.csg`` tree: its name, named arguments, children, position and the
    modifier characters before it (``%``, ``#``, ``!``, ``*``)."""

    name: str
    args: dict[str | int, object]
    children: list[Node] = field(default_factory=list)
    line: int = 1
    column: int = 1
    modifiers: str = ""


def _tokens(text: str, path: str) -> Iterator[_Token]:
    """The tokens of ``text``, one at a time: a list of them would hold some 250 bytes a token,
    twenty times the text (a 5 MB model took 0.5 GB)."""
    line, start = 1, 0
    for m in _TOKEN.finditer(text):
        kind = m.lastgroup
        if kind == "newline":
            line, start = line + 1, m.end()
        elif kind == "bad":
            pos = m.start()
            shown = text[pos : pos + 12].split("\n")[0]
            raise SceneError(f"unexpected {shown!r} in OpenSCAD CSG text", path, line, pos - start + 1)
        elif kind not in ("space", "comment"):
            yield _Token(kind, m.group(), line, m.start() - start + 1)


class _Parser:
    """Recursive descent over the statements of a ``.csg`` file (docs/openscad-csg-export.md,
    "Grammar"), with an explicit stack for the nesting (a deep tree has no recursion limit)."""

    def __init__(self, tokens: Iterator[_Token], path: str):
        self.stream, self.path = tokens, path
        self.ahead: collections.deque[_Token] = collections.deque()  # read, not yet taken
        self.last = _Token("", "", 1, 1)  # the last token read, for an error at the end

    def error(self, token: _Token | None, message: str) -> SceneError:
        if token is None:
            last = self.last
            return SceneError(f"expected {message}, found the end of the file", self.path, last.line, last.column)
        return SceneError(f"found {token.text!r}, expected {message}", self.path, token.line, token.column)

    def peek(self, k: int = 0) -> _Token | None:
        """The token ``k`` after the next one (None past the end), read from the stream as needed."""
        ahead = self.ahead
        if len(ahead) > k:  # the common case, first
            return ahead[k]
        while len(ahead) <= k:
            t = next(self.stream, None)
            if t is None:
                return None
            self.ahead.append(t)
            self.last = t
        return self.ahead[k]

    def skip(self, n: int = 1) -> None:
        self.ahead.popleft()
        if n == 2:
            self.ahead.popleft()

    def take(self, expected: str | None = None, kind: str | None = None) -> _Token:
        t = self.peek()
        if t is None or (expected is not None and t.text != expected) or (kind is not None and t.kind != kind):
            raise self.error(t, repr(expected) if expected else (kind or "more"))
        self.skip()
        return t

    def statements(self) -> list[Node]:
        """The top-level nodes. A primitive beyond :data:`MAX_PRIMITIVES` (one not left out by
        ``%`` or ``*``) is refused where it stands, before the rest of the tree is built."""
        top: list[Node] = []
        open_nodes: list[Node] = []  # nodes whose ``{`` block is open
        left_out = [False]  # per open node (and the top), whether its subtree is left out
        primitives = 0
        while True:
            t = self.peek()
            if t is None:
                if open_nodes:
                    raise self.error(None, f"'}}' closing {open_nodes[-1].name}() of line {open_nodes[-1].line}")
                return top
            if t.text == "}":
                if not open_nodes:
                    raise self.error(t, "a node name")
                self.skip()
                open_nodes.pop()
                left_out.pop()
                continue
            node, has_block = self.node()
            (open_nodes[-1].children if open_nodes else top).append(node)
            out = left_out[-1] or "%" in node.modifiers or "*" in node.modifiers
            if node.name in PRIMITIVES and not out:
                primitives += 1
                if primitives > MAX_PRIMITIVES:
                    raise SceneError(f"{node.name}(): {_too_many(primitives)}", self.path, node.line, node.column)
            if has_block:
                open_nodes.append(node)
                left_out.append(out)

    def node(self) -> tuple[Node, bool]:
        modifiers = ""
        while (t := self.peek()) is not None and t.text in "%#!*" and t.kind == "punct":
            modifiers += t.text
            self.skip()
        name = self.take(kind="name")
        self.take("(")
        args: dict[str | int, object] = {}
        while (t := self.peek()) is not None and t.text != ")":
            if args:
                self.take(",")
                t = self.peek()
            following = self.peek(1)
            if t is not None and t.kind == "name" and following is not None and following.text == "=":
                self.skip(2)
                args[t.text] = self.value()
            else:  # a positional argument (multmatrix's matrix, color's vector): by its place
                args[len(args)] = self.value()
        self.take(")")
        end = self.peek()
        if end is not None and end.text in (";", "{"):
            self.skip()
            return Node(name.text, args, [], name.line, name.column, modifiers), end.text == "{"
        raise self.error(end, "';' or '{'")

    def value(self) -> object:
        t = self.peek()
        if t is None:
            raise self.error(None, "a value")
        if t.kind == "number":
            self.skip()
            return float(t.text)
        if t.kind == "string":
            self.skip()
            return t.text[1:-1]
        if t.kind == "name" and t.text in ("true", "false", "undef"):
            self.skip()
            return {"true": True, "false": False, "undef": None}[t.text]
        if t.text == "[":
            self.skip()
            items: list[object] = []
            while (u := self.peek()) is not None and u.text != "]":
                if items:
                    self.take(":" if u.text == ":" else ",")
                items.append(self.value())
            self.take("]")
            return items
        raise self.error(t, "a number, a string, a vector, true, false or undef")


def read_file(path: str | os.PathLike, where: str) -> str:
    """The text of the ``.csg`` file ``path`` (``where``: its name in messages), refused unread
    when it is larger than :data:`MAX_MODEL_BYTES` and read no further than that (a file's
    stated size may be 0 or wrong: a FIFO, /proc). Bytes that are not UTF-8 become U+FFFD
    (OpenSCAD writes UTF-8; a string argument is all they can be in)."""
    limit = f"expected an OpenSCAD CSG file of at most {MAX_MODEL_BYTES >> 20} MiB (openscad_csg.MAX_MODEL_BYTES)"
    try:
        with open(path, "rb") as f:
            if os.fstat(f.fileno()).st_size > MAX_MODEL_BYTES:
                raise SceneError(f"the file is {os.fstat(f.fileno()).st_size} bytes, {limit}", where)
            data = f.read(MAX_MODEL_BYTES + 1)
    except OSError as exc:
        raise SceneError(f"cannot read the model ({exc.strerror}), expected a readable .csg file", where) from None
    if len(data) > MAX_MODEL_BYTES:
        raise SceneError(f"the file is larger than {MAX_MODEL_BYTES} bytes, {limit}", where)
    return data.decode("utf-8", errors="replace")


def parse(text: str, path: str = "<string>") -> list[Node]:
    """The top-level nodes of OpenSCAD CSG ``text`` (SceneError on text that is not one)."""
    return _Parser(_tokens(text, path), path).statements()


# ------------------------------------------------------------------ the mapping
class Reading(enum.Enum):
    """How spheres and cylinders are read: as meant (true quadrics) or as OpenSCAD meshes them
    (the convex polyhedra of its fragments, as PLANEs; see the module docstring)."""

    MEANT = "meant"
    MESHED = "meshed"

    @property
    def described(self) -> str:
        """What the reading makes of the primitives, for the ``.rt`` file's header."""
        if self is Reading.MEANT:
            return "its primitives as meant"
        return (
            "its spheres and cylinders as OpenSCAD meshes them (convex polyhedra of PLANEs), a polyhedron "
            "and every other solid as convex cells of PLANEs (the others' from OpenSCAD's mesh)"
        )


#: Faults the self-test and ``compare --import-fault`` plant in the importer (issue 39): every
#: renderer of the imported scene draws them alike, so only a witness of the model itself
#: (``renderers.openscad.ModelWitness``) can catch them.
IMPORT_FAULTS = {
    "import-angles": "each multmatrix's rotation read the other way (transposed)",
    "import-radius": "a sphere's r read as its diameter (the radius halved)",
}

#: The most faces the meshed reading writes for one sphere or cylinder (a PLANE each): a sphere
#: of 200 fragments has 200 * 99 + 2 = 19 802.
MAX_FACES = 20000

#: The most bytes one primitive adds to the ``.RT`` the importer writes. Basis: formula (the
#: writer's format, rt_writer._primitive_lines): a BOX of four 3-vectors of 24-character numbers
#: (Python's longest float ``repr``, ``-1.2345678901234567e-100``) with its MATL and NAME (about
#: 320 bytes), its CSG line (31) and, each in a colour of its own, its MATERIAL block (about 140
#: bytes of six-digit colours): 600, rounded up (tests/test_import_limits.py writes that block).
PRIMITIVE_BYTES = 600
#: The most primitives an imported model may hold (111 848). Basis: formula, the largest ``.RT``
#: file the reader reads (``rt_reader.MAX_FILE_BYTES``, 64 MiB) over :data:`PRIMITIVE_BYTES`: a
#: scene of more could be written but not read back; well within the reference renderer's
#: ``program.MAX_PRIMITIVES`` (1 << 20). Counted as the ``.csg`` is parsed (a primitive under
#: ``%`` or ``*`` is not one) and again as the scene is built (a frustum is two, a meshed sphere
#: one a face): a model of more is refused at the node of the first one too many.
MAX_PRIMITIVES = rt_reader.MAX_FILE_BYTES // PRIMITIVE_BYTES
#: The largest ``.csg`` file read (bytes). Basis: formula, :data:`MAX_PRIMITIVES` primitives at
#: about 300 bytes of OpenSCAD's export each (a ``multmatrix`` line of sixteen six-digit
#: entries, src/value.cc:52-65, its node's line and their indentation) is 33.5 MB: 32 MiB. A
#: larger file is refused unread. Measured (/usr/bin/time -v, generated cubes under
#: ``multmatrix``): 111 848 cubes (13.5 MB) import in 436 MB (425 MB before the operands' boxes of
#: issue 44); 262 000 (32.9 MB) are refused at the
#: 111 849th in 351 MB.
MAX_MODEL_BYTES = 32 << 20


@dataclass
class _Build:
    """What the walk collects: primitives, CSG lines, materials by colour; in the meshed
    reading, the polyhedra's vertices too (their PLANEs have no bounds to frame)."""

    path: str
    primitives: list = field(default_factory=list)
    csg: list[CsgLine] = field(default_factory=list)
    colours: dict[tuple[float, float, float], str] = field(default_factory=dict)
    reading: Reading = Reading.MEANT
    points: list[np.ndarray] = field(default_factory=list)
    #: per primitive name, the ``(line, column)`` of the node it came from
    origins: dict[str, tuple[int, int]] = field(default_factory=dict)
    #: per curved primitive name (as meant), how far OpenSCAD's own mesh of its node lies from
    #: it: the fragments' sagitta (:func:`facet_deviation`)
    deviations: dict[str, float] = field(default_factory=dict)

    def material(self, colour: tuple[float, float, float]) -> str:
        if colour not in self.colours:
            self.colours[colour] = f"M{len(self.colours) + 1}"
        return self.colours[colour]

    def add(self, make, kind: str) -> tuple[str, str]:
        """Add a primitive made by ``make(name)``, checked to be one ``.RT`` holds
        (:func:`_check_primitive`); its operand (name, class ``P``)."""
        if len(self.primitives) >= MAX_PRIMITIVES:  # a frustum's PLANE, a meshed sphere's faces
            raise self.refused(_too_many(len(self.primitives) + 1))
        name = f"{kind}{len(self.primitives) + 1}"
        primitive = make(name)
        _check_primitive(primitive, self)
        self.primitives.append(primitive)
        self.origins[name] = (self.node.line, self.node.column)
        self.bounds[name] = primitive_bounds(primitive)  # (lo, hi) as one array; a PLANE's: all of space
        return name, "P"

    def refused(self, why: str) -> SceneError:
        """The error of the node being read: ``why`` after its name, at its line and column."""
        return SceneError(f"{self.node.name}(): {why}", self.path, self.node.line, self.node.column)

    #: the node being read (set by the walk)
    node: Node = field(default_factory=lambda: Node("group", {}))
    #: per array of ``points``, the ``(line, column)`` of its node
    point_origins: list[tuple[int, int]] = field(default_factory=list)
    #: planted faults (:data:`IMPORT_FAULTS`)
    faults: frozenset[str] = frozenset()
    #: per operand name, the box ``(lo, hi)`` its solid lies in as evaluated (:meth:`combine`):
    #: a union the hull of its operands' boxes, an intersection their overlap, a difference
    #: its first operand's, a frustum its own (not its cone's), a meshed polyhedron its
    #: vertices'; what the camera frames (:func:`framed`)
    bounds: dict[str, np.ndarray] = field(default_factory=dict)
    #: one line per empty primitive left out (:func:`_empty`), for the command to print
    warnings: list[str] = field(default_factory=list)
    #: the first empty primitive's node, where a model of nothing else is refused
    first_empty: Node | None = None
    #: in the meshed reading, what meshes a subtree through OpenSCAD (``openscad_meshes.Mesher``;
    #: None: such a subtree is refused)
    mesher: object = None
    #: the folder the model's relative file names resolve in (``import``, ``surface``)
    folder: str | None = None

    def combine(self, op: str, operands: list[tuple[str, str]]) -> tuple[str, str] | None:
        """``operands`` folded left by ``op`` into CSG lines; the last result (None: none)."""
        if not operands:
            return None
        acc = operands[0]
        for right in operands[1:]:
            result = f"C{len(self.csg) + 1}"
            self.csg.append(CsgLine(acc[0], acc[1], right[0], right[1], op, result))  # type: ignore[arg-type]
            # each operand is used once (a tree): its box is let go as it is combined (memory)
            a, b = self.bounds.pop(acc[0]), self.bounds.pop(right[0])
            if op == "+":
                self.bounds[result] = np.concatenate([np.minimum(a[:3], b[:3]), np.maximum(a[3:], b[3:])])
            elif op == "*":
                self.bounds[result] = np.concatenate([np.maximum(a[:3], b[:3]), np.minimum(a[3:], b[3:])])
            else:  # a difference lies within what it is subtracted from
                self.bounds[result] = a
            acc = (result, "C")
        return acc

    def bound(self, operand: tuple[str, str], lo, hi) -> tuple[str, str]:
        """``operand`` with the box ``(lo, hi)`` its solid is known to lie in (tighter than
        its operands' overlap: a frustum's, a polyhedron's)."""
        self.bounds[operand[0]] = np.concatenate([np.asarray(lo, float), np.asarray(hi, float)])
        return operand


#: What .RT holds of a number, for messages.
_HOLDS = f"a finite number of magnitude <= {rt_reader.MAX_MAGNITUDE:g} (what .RT holds)"


#: A primitive's numbers by the ``.RT`` key they are written as (rt_writer._primitive_lines).
_KEYS = (("LOC", "loc"), ("V1", "v1"), ("V2", "v2"), ("V3", "v3"), ("DIRECT", "direct"), ("COEF", "coef"))
_LENGTHS = (("RADIUS", "radius"), ("HEIGHT", "height"))


def _check_primitive(p, build: _Build) -> None:
    """Refuse a primitive whose numbers ``rt_reader`` would refuse (a magnitude above
    ``MAX_MAGNITUDE``, inf, nan: a frame of 1e308 entries composed twice), a radius or height
    that is no longer positive, or a BOX ``rt_reader`` calls degenerate (``BOX_DEGENERACY``,
    by its own formula). Plain floats: numpy's per-call cost doubled the import's time."""
    top = rt_reader.MAX_MAGNITUDE
    for key, attr in _KEYS:
        for x in getattr(p, attr, ()):
            if not -top <= x <= top:  # nan and inf fail too
                raise build.refused(f"its {p.kind}'s {key} would be {x:g}, expected {_HOLDS}")
    for key, attr in _LENGTHS:
        x = getattr(p, attr, 1.0)
        if not 0 < x <= top:
            expected = "a positive number" if x <= 0 else _HOLDS
            raise build.refused(f"its {p.kind}'s {key} would be {x:g}, expected {expected}")
    if isinstance(p, Box):
        (a, b, c), (d, e, f), (g, h, i) = p.v1, p.v2, p.v3
        det = a * (e * i - f * h) - b * (d * i - f * g) + c * (d * h - e * g)
        lengths = math.hypot(a, b, c) * math.hypot(d, e, f) * math.hypot(g, h, i)
        if not abs(det) >= rt_reader.BOX_DEGENERACY * lengths > 0:
            raise build.refused(
                f"its frame flattens it (|det| of its edges under {rt_reader.BOX_DEGENERACY:g} times their "
                "lengths' product, rt_reader.BOX_DEGENERACY), expected a solid box"
            )


def _check_vertices(points: np.ndarray, build: _Build) -> None:
    """Refuse a polyhedron whose vertices reach beyond what ``.RT`` holds (before its planes
    are computed: their products would overflow)."""
    reach = float(np.max(np.abs(points)))
    if not reach <= rt_reader.MAX_MAGNITUDE:
        raise build.refused(f"its polyhedron reaches {reach:g} from the origin, expected {_HOLDS}")


def _check_framing(scene: Scene, build: _Build) -> None:
    """Refuse a model whose framing camera or lamp (:func:`framed`: some ten times the model's
    reach from the origin) would stand beyond what ``.RT`` holds, at the node of the primitive
    (or polyhedron) that reaches farthest."""
    from csgcheck.scenes.geometry import primitive_bounds

    lamp = scene.lamps[0]
    for key, value in (("OBSPOS", scene.observer.obspos), ("lamp LOC", lamp.loc), ("lamp RADIUS", (lamp.radius,))):
        worst = max(value, key=abs)
        if abs(worst) <= rt_reader.MAX_MAGNITUDE:
            continue
        reaches = [(float(np.max(np.abs(primitive_bounds(p)))), build.origins[p.name]) for p in scene.primitives]
        reaches += [(float(np.max(np.abs(v))), at) for v, at in zip(build.points, build.point_origins)]
        reach, (line, column) = max((r for r in reaches if math.isfinite(r[0])), key=lambda r: r[0])
        raise SceneError(
            f"it reaches {reach:g} from the origin, and the camera framing the model would have {key} "
            f"{worst:g}, expected {_HOLDS}",
            build.path,
            line,
            column,
        )


def _too_many(count: int) -> str:
    return (
        f"the model's primitive number {count}, expected at most {MAX_PRIMITIVES} (as many as a .RT file "
        f"of {rt_reader.MAX_FILE_BYTES >> 20} MiB holds, openscad_csg.MAX_PRIMITIVES)"
    )


def _number(node: Node, build: _Build, key: str, default: float | None = None) -> float:
    value = node.args.get(key, default)
    if isinstance(value, bool) or not isinstance(value, float) or not math.isfinite(value):
        raise SceneError(
            f"{node.name}(): {key} = {value!r}, expected a finite number", build.path, node.line, node.column
        )
    return value


def _frame(node: Node, build: _Build) -> np.ndarray:
    m = node.args.get("m", node.args.get(0))
    rows = m if isinstance(m, list) and len(m) == 4 else None
    if rows is None or any(not isinstance(r, list) or len(r) != 4 for r in rows):
        raise SceneError(f"multmatrix(): m = {m!r}, expected a 4x4 matrix", build.path, node.line, node.column)
    a = np.array(rows, dtype=object)
    if any(isinstance(x, bool) or not isinstance(x, float) or not math.isfinite(x) for x in a.ravel()):
        raise SceneError("multmatrix(): a matrix entry that is not a finite number", build.path, node.line, node.column)
    mat = a.astype(float)
    if not np.allclose(mat[3], (0.0, 0.0, 0.0, 1.0), rtol=0.0, atol=FRAME_TOLERANCE):
        raise SceneError(
            f"multmatrix(): bottom row {mat[3].tolist()}, expected [0, 0, 0, 1] (a projective matrix is no "
            "solid .RT can hold)",
            build.path,
            node.line,
            node.column,
        )
    if "import-angles" in build.faults:  # the planted fault: each rotation read the other way
        scale = np.linalg.norm(mat[:3, :3], axis=0)
        rotation = mat[:3, :3] / np.where(scale > 0, scale, 1.0)
        mat[:3, :3] = rotation.T * scale
    return mat


def _similarity(lin: np.ndarray) -> float | None:
    """The scale of ``lin`` if it is a similarity (orthogonal columns of one length), else None."""
    big = float(np.max(np.abs(lin)))
    if not 0.0 < big < math.inf:
        return None
    lengths = np.linalg.norm(lin / big, axis=0)  # scaled first: the norm of a 1e200 column overflows
    unit = lin / (big * float(lengths.mean()))
    gram = unit.T @ unit
    s = big * float(lengths.mean())
    return s if np.allclose(gram, np.eye(3), rtol=0.0, atol=FRAME_TOLERANCE * 10) else None


def _unsupported(node: Node, build: _Build, why: str) -> SceneError:
    return SceneError(f"{node.name}(): {why}", build.path, node.line, node.column)


def _empty_reason(node: Node) -> str | None:
    """Why OpenSCAD makes no geometry of primitive ``node`` (None: it makes some), by its own
    tests (src/primitives.cc, 2021.01, ``PrimitiveNode::createGeometry``; docs/openscad-csg-export.md
    §1b): a cube needs every side ``> 0`` and not inf (lines 353-409), a sphere ``r > 0`` and not
    inf (411-474), a cylinder ``h > 0``, ``r1, r2 >= 0``, not both 0, none inf (477-536). A nan
    fails each of these comparisons, so it is empty too. Values of another type (a string, a
    boolean) are left to the readers, which refuse them."""
    if node.name == "cube":
        size = node.args.get("size")
        sides = [size] * 3 if isinstance(size, float) else size
        if not (isinstance(sides, list) and len(sides) == 3 and all(_is_number(x) for x in sides)):
            return None
        if all(0 < x < math.inf for x in sides):  # type: ignore[operator]
            return None
        return f"size = [{', '.join(f'{x:g}' for x in sides)}], a side not above 0 (or infinite)"  # type: ignore[union-attr]
    if node.name == "sphere":
        r = node.args.get("r", 1.0)
        if not _is_number(r) or 0 < r < math.inf:  # type: ignore[operator]
            return None
        return f"r = {r:g}, not above 0 (or infinite)"
    h, r1, r2 = (node.args.get(k, 1.0) for k in ("h", "r1", "r2"))
    if not all(_is_number(x) for x in (h, r1, r2)):
        return None
    radii = r1 >= 0 and r2 >= 0 and (r1 > 0 or r2 > 0) and r1 < math.inf and r2 < math.inf  # type: ignore[operator]
    if 0 < h < math.inf and radii:  # type: ignore[operator]
        return None
    tall = 0 < h < math.inf  # type: ignore[operator]
    what = "no radius above 0 (or one negative or infinite)" if tall else "a height not above 0 (or infinite)"
    return f"h = {h:g}, r1 = {r1:g}, r2 = {r2:g}, {what}"


def _is_number(x: object) -> bool:
    return isinstance(x, float) and not isinstance(x, bool)


def _empty(node: Node, build: _Build, why: str) -> None:
    """Leave out an empty primitive as OpenSCAD does: an empty solid (a union or difference
    goes on without it, an intersection with it is empty: :func:`_operator`), and one warning
    line naming it (``path:line:column: cube(): ...``) for the command to print."""
    build.warnings.append(
        f"{build.path}:{node.line}:{node.column}: warning: {node.name}(): {why}: an empty solid, left out "
        "(OpenSCAD makes no geometry of it, src/primitives.cc)"
    )
    if build.first_empty is None:
        build.first_empty = node


def _cube(node: Node, build: _Build, mat: np.ndarray, colour) -> tuple[str, str]:
    size = node.args.get("size")
    if isinstance(size, float):
        size = [size] * 3
    finite = isinstance(size, list) and all(isinstance(x, float) and math.isfinite(x) for x in size)
    if not (finite and len(size) == 3 and all(x > 0 for x in size)):
        raise _unsupported(node, build, f"size = {size!r}, expected three finite sizes above 0")
    centre = node.args.get("center") is True
    lin, t = mat[:3, :3], mat[:3, 3]
    corner = -0.5 * np.array(size) if centre else np.zeros(3)
    loc = lin @ corner + t
    edges = [lin[:, k] * size[k] for k in range(3)]
    if abs(np.linalg.det(np.array(edges))) == 0.0:
        raise _unsupported(node, build, "its frame flattens it (a singular matrix)")
    matl = build.material(colour)
    return build.add(lambda name: Box(_v(loc), _v(edges[0]), _v(edges[1]), _v(edges[2]), matl, name), "B")


def _sphere(node: Node, build: _Build, mat: np.ndarray, colour) -> tuple[str, str]:
    if build.reading is Reading.MESHED:
        return _meshed(node, build, mat, colour)
    r = _number(node, build, "r", 1.0) * (0.5 if "import-radius" in build.faults else 1.0)
    scale = _similarity(mat[:3, :3])
    if scale is None:
        raise _unsupported(
            node,
            build,
            "under a scale that is not the same along every axis (an ellipsoid: .RT's SPHERE is round; "
            "the meshed reading takes it)",
        )
    matl = build.material(colour)
    centre = mat[:3, 3]
    out = build.add(lambda name: Sphere(_v(centre), r * scale, matl, name), "S")
    build.deviations[out[0]] = facet_deviation("sphere", r * scale, _fragments(node, build, r))
    return out


def _cylinder(node: Node, build: _Build, mat: np.ndarray, colour) -> tuple[str, str]:
    h = _number(node, build, "h", 1.0)
    r1, r2 = _number(node, build, "r1", 1.0), _number(node, build, "r2", 1.0)
    if build.reading is Reading.MESHED:
        return _meshed(node, build, mat, colour)
    lin, t = mat[:3, :3], mat[:3, 3]
    ex, ey, ez = lin[:, 0], lin[:, 1], lin[:, 2]
    s = float(np.linalg.norm(ex))
    axis_len = float(np.linalg.norm(ez))
    round_base = (
        s > 0 and abs(np.linalg.norm(ey) - s) <= FRAME_TOLERANCE * s and abs(ex @ ey) <= FRAME_TOLERANCE * s * s
    )
    square = (
        axis_len > 0
        and abs(ex @ ez) <= FRAME_TOLERANCE * s * axis_len
        and abs(ey @ ez) <= FRAME_TOLERANCE * s * axis_len
    )
    if not (round_base and square):
        raise _unsupported(
            node,
            build,
            "under a frame that makes its circles ellipses or slants its axis "
            "(.RT's CYLINDER and CONE are right circular; the meshed reading takes it)",
        )
    z0 = -h / 2 if node.args.get("center") is True else 0.0
    direct = ez / axis_len
    height = h * axis_len
    base = lin @ np.array([0.0, 0.0, z0]) + t
    top = base + direct * height
    ra, rb = r1 * s, r2 * s
    matl = build.material(colour)
    deviation = facet_deviation("cylinder", max(ra, rb), _fragments(node, build, max(r1, r2)))
    if ra == rb:
        out = build.add(lambda name: Cylinder(_v(base), _v(direct), ra, height, matl, name), "Y")
        build.deviations[out[0]] = deviation
        return out
    # a cone (thesis: apex at LOC, base disc RADIUS at LOC - HEIGHT * axis), pointing to the narrow end
    wide, narrow, rw, rn, up = (base, top, ra, rb, direct) if ra > rb else (top, base, rb, ra, -direct)
    full = height * rw / (rw - rn)  # from the wide end to the apex
    apex = wide + up * full
    cone = build.add(lambda name: Cone(_v(apex), _v(up), rw, full, matl, name), "K")
    build.deviations[cone[0]] = deviation
    if rn == 0.0:
        return cone
    # cut at the narrow end: the half-space n . p + d <= 0 below it, n along the axis
    d = -float(up @ narrow)
    cut = build.add(lambda name: Plane((*_v(up), d), matl, name), "H")
    # the frustum's own box, the hull of its two end discs (its cone reaches to the apex:
    # 4000 times as far for r1 = 4, r2 = 4.001)
    sides = np.sqrt(np.maximum(0.0, 1.0 - direct * direct))
    lo = np.minimum(base - ra * sides, top - rb * sides)
    hi = np.maximum(base + ra * sides, top + rb * sides)
    return build.bound(build.combine("*", [cone, cut]), lo, hi)  # type: ignore[arg-type]


def _fragments(node: Node, build: _Build, r: float) -> int:
    """The fragments OpenSCAD gives a circle of radius ``r`` of ``node`` (its ``$fn``, ``$fa``
    and ``$fs``; ``polyhedra.fragments``, src/calc.cc:39-46)."""
    fn = node.args.get("$fn", 0.0)
    if isinstance(fn, bool) or not isinstance(fn, float):
        raise _unsupported(node, build, f"$fn = {fn!r}, expected a number")
    return polyhedra.fragments(r, fn, _number(node, build, "$fs", 2.0), _number(node, build, "$fa", 12.0))


def facet_deviation(kind: str, r: float, n: int) -> float:
    """How far OpenSCAD's mesh of a sphere or a cylinder (or cone) of radius ``r`` (its larger
    one) in ``n`` fragments lies inside the true surface at most: a circle's chord's sagitta
    ``r (1 - cos(pi / n))``; for a sphere, whose ``(n + 1) // 2`` rings of ``n`` vertices each lie
    on it (primitives.cc, sphere), a face's centre ``r (1 - cos(pi / n) cos(pi / (2 rings)))``,
    the caps' gap at the poles too."""
    if kind == "sphere":
        rings = (n + 1) // 2
        return r * (1.0 - math.cos(math.pi / n) * math.cos(math.pi / (2 * rings)))
    return r * (1.0 - math.cos(math.pi / n))


def _meshed(node: Node, build: _Build, mat: np.ndarray, colour) -> tuple[str, str]:
    """A sphere or cylinder as OpenSCAD meshes it (:mod:`csgcheck.scenes.openscad_polyhedra`): the
    PLANEs of its convex polyhedron's faces under the frame ``mat``, joined by ``*``."""
    fn = node.args.get("$fn", 0.0)  # inf or nan is 3 fragments (calc.cc:43): no _number
    if isinstance(fn, bool) or not isinstance(fn, float):
        raise _unsupported(node, build, f"$fn = {fn!r}, expected a number")
    fa, fs = _number(node, build, "$fa", 12.0), _number(node, build, "$fs", 2.0)
    if node.name == "sphere":
        r = _number(node, build, "r", 1.0)  # above 0: an empty one is left out first (_empty_reason)
    else:
        h, r1, r2 = (_number(node, build, k, 1.0) for k in ("h", "r1", "r2"))
        r = max(r1, r2)
    if np.linalg.det(mat[:3, :3]) == 0.0:
        raise _unsupported(node, build, "its frame flattens it (a singular matrix)")
    try:
        n = polyhedra.fragments(r, fn, fs, fa)
        faces = polyhedra.face_count(node.name, n)
        if faces > MAX_FACES:
            raise ValueError(f"{n} fragments make {faces} faces, more than the {MAX_FACES} PLANEs allowed")
        if node.name == "sphere":
            local = polyhedra.sphere(r, n)
        else:
            local = polyhedra.cylinder(h, r1, r2, node.args.get("center") is True, n)
        poly = polyhedra.transformed(local, mat)
    except ValueError as exc:
        raise _unsupported(node, build, str(exc)) from None
    _check_vertices(poly.vertices, build)
    try:
        planes = polyhedra.face_planes(poly)
    except ValueError as exc:
        raise _unsupported(node, build, str(exc)) from None
    build.points.append(poly.vertices)
    build.point_origins.append((node.line, node.column))
    matl = build.material(colour)
    cuts = [build.add(lambda name, c=c: Plane(tuple(float(x) for x in c), matl, name), "F") for c in planes]
    return build.bound(_balanced(build, "*", cuts), poly.vertices.min(axis=0), poly.vertices.max(axis=0))


def _balanced(build: _Build, op: str, operands: list[tuple[str, str]]) -> tuple[str, str]:
    """``operands`` joined by ``op`` pairwise, level by level: a tree of depth log2 of their
    number, not a chain as long as they are (thousands of PLANEs for one sphere)."""
    while len(operands) > 1:
        pairs = [build.combine(op, operands[k : k + 2]) for k in range(0, len(operands) - 1, 2)]
        operands = pairs + operands[len(pairs) * 2 :]  # type: ignore[operator]
    return operands[0]


def _v(a) -> tuple[float, float, float]:
    return tuple(float(x) for x in a)  # type: ignore[return-value]


def _colour(node: Node, build: _Build, current):
    c = node.args.get("c", node.args.get(0))
    if not (isinstance(c, list) and len(c) == 4 and all(isinstance(x, float) and x == x for x in c)):
        # nan (x != x) clamps to nan, a DIFRFL the .RT reader refuses; inf clamps to 1
        raise _unsupported(node, build, f"c = {c!r}, expected [r, g, b, a], four numbers")
    if c[:3] == [-1.0, -1.0, -1.0]:  # color() without a colour, or an unknown name
        return current
    return tuple(min(max(x, 0.0), 1.0) for x in c[:3])


def _solid(root: Node, build: _Build) -> tuple[str, str] | None:
    """The operand of ``root``'s subtree (None: it is empty), walked with an explicit stack
    (no recursion limit): each structural node's operands fill one slot per child, in the
    children's order, and it is combined once its children are. The walk takes the subtree:
    each node's children are let go as they are read (the tree of a model is some fifteen
    times its text; held whole beside the scene it doubled the peak)."""
    top: list = [None]
    frames: list[tuple[Node, list, list, int]] = []  # in the order visited: parents before children
    todo: list[tuple[Node, np.ndarray, object, list, int]] = [(root, np.eye(4), DEFAULT_COLOUR, top, 0)]
    while todo:
        node, mat, colour, slots, k = todo.pop()
        if "%" in node.modifiers or "*" in node.modifiers:
            continue
        build.node = node
        if node.name in POLYHEDRA:
            slots[k] = _polyhedral(build, *meshes.polyhedron(node, build, mat), colour)
            continue
        if node.name not in SUPPORTED:
            if build.reading is Reading.MESHED and build.mesher is not None:
                mesh = meshes.meshed(node, build, mat)
                slots[k] = None if mesh is None else _polyhedral(build, *mesh, colour)
                continue
            raise _unsupported(node, build, _NOT_HELD[build.reading is Reading.MESHED])
        if node.name in PRIMITIVES:
            if node.children:
                raise _unsupported(node, build, "a primitive with children")
            why = _empty_reason(node)
            if why is not None:
                _empty(node, build, why)  # its slot stays None: an empty operand
                continue
            slots[k] = {"cube": _cube, "sphere": _sphere, "cylinder": _cylinder}[node.name](node, build, mat, colour)
            continue
        if node.name == "multmatrix":
            mat = mat @ _frame(node, build)
            if not np.isfinite(mat).all():
                raise _unsupported(
                    node, build, f"its matrix composed with the frames around it overflows (to inf), expected {_HOLDS}"
                )
        elif node.name == "color":
            colour = _colour(node, build, colour)
        own: list = [None] * len(node.children)
        frames.append((node, own, slots, k))
        todo.extend((child, mat, colour, own, i) for i, child in reversed(list(enumerate(node.children))))
        node.children = []  # each child is held by the stack alone, and let go once read (memory)
    for node, own, slots, k in reversed(frames):
        slots[k] = _operator(node, own, build)
    return top[0]


def _polyhedral(build: _Build, verts: np.ndarray, faces, what: str, colour) -> tuple[str, str] | None:
    """A closed polyhedral mesh (a ``polyhedron()``, OpenSCAD's mesh of a subtree) as the union
    (``+``) of its convex cells (:mod:`csgcheck.scenes.convex_cells`), each the PLANEs of its
    faces joined by ``*`` (balanced trees); None for no cell. ``what`` names the mesh in a
    refusal (one that is not closed, at the node being read)."""
    from csgcheck.scenes import convex_cells

    _check_vertices(verts, build)
    try:
        tris = convex_cells.closed_triangles(verts, faces, what)
        cells = convex_cells.convex_cells(verts, tris, what)
    except convex_cells.MeshError as exc:
        raise build.refused(str(exc)) from None
    matl = build.material(colour)
    operands = []
    for cell in cells:
        cuts = [build.add(lambda name, c=c: Plane(tuple(float(x) for x in c), matl, name), "F") for c in cell.planes]
        # the cell lies in its vertices' box (its PLANEs' overlap is all of space): what the camera frames
        lo, hi = np.min(cell.vertices, axis=0), np.max(cell.vertices, axis=0)
        operands.append(build.bound(_balanced(build, "*", cuts), lo, hi))
        build.points.append(cell.vertices)
        build.point_origins.append((build.node.line, build.node.column))
    return _balanced(build, "+", operands) if operands else None


def read_mesh(verts: np.ndarray, faces, path: str, name: str = "mesh") -> Scene:
    """The scene of one closed mesh (a mesh file's: ``openscad_meshes.load_mesh``) as its convex
    PLANE cells, framed as an imported model is (:func:`framed`). Raises SceneError (one line at
    ``path``) for a mesh that is no closed solid or that ``.RT`` cannot hold."""
    build = _Build(path)
    build.node = Node("mesh", {})
    with np.errstate(all="ignore"):
        verts, faces = meshes.merged(np.asarray(verts, float), faces)
        _polyhedral(build, verts, faces, "the mesh", DEFAULT_COLOUR)
    if not build.primitives:
        raise SceneError("the mesh has no solid", path, 1, 1)
    materials = tuple(_material(n, c) for c, n in build.colours.items())
    scene = framed(tuple(build.primitives), tuple(build.csg), materials, name, build.points)
    _check_framing(scene, build)
    return scene


#: The refusal of a node neither reading holds: as meant, and meshed without OpenSCAD at hand.
_NOT_HELD = (
    "not a solid .RT can hold as meant (its CSG holds boxes, spheres, cylinders, cones and planes; "
    "--reading meshed takes it through OpenSCAD's mesh of it)",
    "not a solid .RT can hold without OpenSCAD's mesh of it (read a .scad or .csg through csgcheck import)",
)


def _operator(node: Node, operands: list, build: _Build) -> tuple[str, str] | None:
    """A structural node's operand from its children's (None: an empty child, dropped; a
    difference of an empty first child, and an intersection with an empty child, are empty)."""
    if node.name == "difference":
        if not operands or operands[0] is None:
            return None
        return build.combine("-", [o for o in operands if o is not None])
    if node.name == "intersection":
        return None if any(o is None for o in operands) else build.combine("*", operands)
    return build.combine("+", [o for o in operands if o is not None])  # group, union, render, multmatrix, color


@dataclass(frozen=True)
class Imported:
    """An imported model: its scene and where each primitive came from.

    Attributes
    ----------
    scene : Scene
    origins : dict
        Per primitive name, the ``(line, column)`` in the ``.csg`` of the node it came from.
    deviations : dict
        Per curved primitive name (as meant), how far OpenSCAD's own mesh of its node lies
        inside it at most (:func:`facet_deviation`, scene units).
    path : str
        The ``.csg`` text's name (for messages).
    warnings : tuple of str
        One line per empty primitive left out, as OpenSCAD leaves it out (``path:line:column:
        warning: cube(): ...``): the importer prints nothing, the command prints these.
    """

    scene: Scene
    origins: dict[str, tuple[int, int]]
    deviations: dict[str, float]
    path: str = "<string>"
    warnings: tuple[str, ...] = ()

    def node(self, name: str) -> str:
        """Primitive ``name`` with the node it came from (``S3 (model.csg:12:5)``)."""
        line, column = self.origins.get(name, (0, 0))
        return f"{name} ({self.path}:{line}:{column})" if line else name


def read_text(
    text: str, path: str = "<string>", name: str | None = None, reading: Reading = Reading.MEANT, **kwargs
) -> Scene:
    """The scene of OpenSCAD CSG ``text`` in ``reading`` (see the module docstring), with a
    camera, a lamp and materials that frame it (:func:`framed`). Raises SceneError
    (path:line:column) for text that is no ``.csg`` and for a node ``.RT`` cannot hold."""
    return read_model(text, path, name, reading, **kwargs).scene


def read_model(
    text: str,
    path: str = "<string>",
    name: str | None = None,
    reading: Reading = Reading.MEANT,
    faults: frozenset[str] = frozenset(),
    mesher=None,
    folder: str | None = None,
) -> Imported:
    """:func:`read_text`'s scene with each primitive's node and OpenSCAD's own deviation;
    ``faults`` planted (:data:`IMPORT_FAULTS`). ``mesher`` (``openscad_meshes.Mesher``): in the
    meshed reading, how a subtree no other node reading holds is meshed by OpenSCAD, its
    relative file names resolved in ``folder``."""
    unknown = set(faults) - set(IMPORT_FAULTS)
    if unknown:
        raise ValueError(f"import faults {sorted(unknown)}, expected some of {sorted(IMPORT_FAULTS)}")
    nodes = parse(text, path)
    if any("!" in n.modifiers for n in nodes):
        nodes = [n for n in nodes if "!" in n.modifiers]
    build = _Build(path, reading=reading, faults=frozenset(faults), mesher=mesher, folder=folder)
    with np.errstate(all="ignore"):  # overflows are found by the checks (_check_primitive), not warned of
        top = [op for n in nodes if (op := _solid(n, build)) is not None]
    root = build.combine("+", top)
    _keep_reached(build, root)
    if not build.primitives:
        if build.first_empty is not None:  # nothing but empty primitives: refused at the first
            node = build.first_empty
            why = build.warnings[0].split(f"{node.name}(): ", 1)[1].split(": an empty solid")[0]
            raise SceneError(
                f"{node.name}(): {why}: an empty primitive, which OpenSCAD leaves out, "
                "expected a model with another solid",
                path,
                node.line,
                node.column,
            )
        raise SceneError("the model has no solid (an empty OpenSCAD CSG tree)", path, 1, 1)
    materials = tuple(_material(name_, colour) for colour, name_ in build.colours.items())
    box = build.bounds[root[0]] if root is not None else None
    solid = (box[:3], box[3:]) if box is not None else None
    scene = framed(tuple(build.primitives), tuple(build.csg), materials, name or "model", build.points, solid)
    _check_framing(scene, build)
    return Imported(scene, dict(build.origins), dict(build.deviations), path, tuple(build.warnings))


def _keep_reached(build: _Build, root: tuple[str, str] | None) -> None:
    """Keep only the primitives and CSG lines the model's solid ``root`` is made of: an
    intersection with an empty operand (or a difference of an empty first one) is empty, and
    the solids of its other operands, built already, must go with it (a primitive no CSG line
    uses is a top-level solid of its own, shown: csg.py, the scene is their union). Names stay
    as they were (unique; the gaps are the left-out solids')."""
    lines = {c.result: c for c in build.csg}
    reached: set[str] = set()
    todo = [root] if root is not None else []
    while todo:
        name, kind = todo.pop()
        if name in reached:
            continue
        reached.add(name)
        if kind == "C":
            line = lines[name]
            todo += [(line.left, line.left_class), (line.right, line.right_class)]
    if len(reached) == len(build.primitives) + len(build.csg):
        return
    build.primitives = [p for p in build.primitives if p.name in reached]
    build.csg = [c for c in build.csg if c.result in reached]
    build.origins = {k: v for k, v in build.origins.items() if k in reached}
    build.deviations = {k: v for k, v in build.deviations.items() if k in reached}
    used = {m for p in build.primitives for m in [getattr(p, "matl", None)] if m}
    build.colours = {c: m for c, m in build.colours.items() if m in used}


def _material(name: str, colour) -> Material:
    c = tuple(round(x, 6) for x in colour)
    return Material(
        name, "DUZ", tuple(round(0.2 * x, 6) for x in c), tuple(round(0.7 * x, 6) for x in c), (0.2, 0.2, 0.2), 20.0
    )  # type: ignore[arg-type]


#: The view of OpenSCAD's default camera (src/Camera.cc: rotation 55, 0, 25 degrees about x,
#: y and z), in the thesis's terms: looking 25 degrees to the left of +y, 35 degrees down.
VIEW_ROTATE, VIEW_TILT = -25.0, 35.0
#: Image-plane distance of the framing camera: OpenSCAD's default vertical field of view,
#: 22.5 degrees (src/Camera.cc, fov), on the thesis's image plane 2 units high.
VIEW_FLENGTH = 1.0 / math.tan(math.radians(22.5) / 2)
#: The picture's size (4:3, as many pixels as the report's scenes).
VIEW_SIZE = (400, 300)


def framed(primitives, csg, materials, name: str, points=(), solid=None) -> Scene:
    """A scene of ``primitives`` whose camera looks at the model's bounding sphere from
    OpenSCAD's default direction, close enough that the sphere fills the picture's height (as
    ``--viewall --autocenter`` does), with one lamp over the camera's shoulder, its position
    at full precision (rounded to 6 digits, the eye of a model 1e-3 across at 1e4 moved by
    ten times the model: it lay 55 degrees off the view axis). ``solid``: the box ``(lo, hi)``
    the model's solid lies in as evaluated (``_Build.bounds``: a frustum's own, not its cone's
    40 010 high; the CSG's extent); where it is None, unbounded or empty, the box of every
    bounded primitive and of ``points``, ``(k, 3)`` arrays of vertices (the meshed reading's
    polyhedra)."""
    lo, hi = _bounds(primitives, points)
    finite = solid is not None and np.all(np.isfinite(solid[0])) and np.all(np.isfinite(solid[1]))
    if finite and np.all(solid[0] <= solid[1]):
        lo, hi = np.maximum(lo, solid[0]), np.minimum(hi, solid[1])
    centre = (lo + hi) / 2
    radius = max(float(np.linalg.norm(hi - lo)) / 2, 1e-9)
    rot, tilt = math.radians(VIEW_ROTATE), math.radians(VIEW_TILT)
    forward = np.array([math.sin(rot) * math.cos(tilt), math.cos(rot) * math.cos(tilt), -math.sin(tilt)])
    half = math.atan(1.0 / VIEW_FLENGTH)  # the vertical half angle (the narrower one at 4:3)
    dist = radius / math.sin(half)
    eye = centre - dist * forward
    up = np.array([0.0, 0.0, 1.0])
    lamp = eye + dist * 0.5 * up - dist * 0.2 * forward
    return Scene(
        Resolution(*VIEW_SIZE),
        Environment((1.0, 1.0, 1.0), (0.0, 0.0, 0.0), (0.03, 0.03, 0.03), (1.0, 1.0, 1.0), 1),
        Observer(VIEW_FLENGTH, _v(eye), VIEW_ROTATE, VIEW_TILT),
        AmbientLight((0.5, 0.5, 0.5)),
        materials,
        (Lamp(_v(lamp), radius * 0.01, (0.9, 0.9, 0.9)),),
        primitives,
        csg,
        name=name,
    )


def _bounds(primitives, points=()) -> tuple[np.ndarray, np.ndarray]:
    """The box around every bounded primitive (a frustum's cutting PLANE is unbounded and
    lies within its cone's box) and every one of ``points`` (a polyhedron's PLANEs lie
    within its vertices' box)."""
    from csgcheck.scenes.geometry import primitive_bounds

    boxes = [primitive_bounds(p) for p in primitives if p.kind != "PLANE"]
    boxes = np.array(boxes + [np.concatenate([v.min(axis=0), v.max(axis=0)]) for v in points])
    return boxes[:, :3].min(axis=0), boxes[:, 3:].max(axis=0)
