"""The scene made into what the kernel reads: primitive records, the postfix CSG program
with bounding boxes, materials, lamps, parameters and the defines that specialise the
kernel to the scene (only the primitive kinds and features it uses are compiled in).

References
----------
Thesis ch. 5 (CSG by span lists, bottom-up COMBINE), its conclusion (bounding volumes).
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass, field

import numpy as np

from csgcheck.reference_renderer import faults as planted
from csgcheck.reference_renderer import layout, packet
from csgcheck.reference_renderer.layout import (  # noqa: F401  (re-exported: the layout's names as the host uses them)
    KINDS,
    LAMP_STRIDE,
    MAT_STRIDE,
    OP_BEGIN,
    OP_DIFF,
    OP_INTER,
    OP_LEAF,
    OP_ROOT,
    OP_SET,
    OP_UNION,
    OPS,
    PARAM_COUNT,
    PARAM_LAYOUT,
    PARAM_OFFSETS,
    TOP_HEADER,
    TOP_LAYOUT,
    TOP_OFFSETS,
)
from csgcheck.scenes import Camera, Scene, csg
from csgcheck.scenes.geometry import axial_frame, primitive_bounds, scene_extent
from csgcheck.scenes.inside import inside_scene
from csgcheck.scenes.model import Box, Cone, Cylinder, Ground, Plane, Polygon, Sphere
from csgcheck.scenes.request import RenderRequest, Term

#: Largest number of primitives in a scene.
MAX_PRIMITIVES = 1 << 20
#: Largest CSG program traced by generated packet code (:mod:`.packet`); larger ones,
#: and those with a top-level solid of more than packet.PACKET_MAX_SPANS leaves, run the
#: interpreter (GENERIC_TRACE), whose build time does not grow with the scene. Measured
#: in benchmarks/compile_time.py: PoCL's compile of the generated code grows faster
#: than linearly with its length.
GENERATED_MAX_INSTRUCTIONS = 64
#: Largest span stack (bytes per ray) kept in private memory; larger ones go to a
#: global scratch buffer (SPANS_GLOBAL). PoCL keeps private arrays on its threads'
#: stacks, replicated over the work items of a group (csg.cl, SpanStack).
PRIVATE_SPAN_BYTES = 4096
#: Work items per work group along the launch (fixed, so PoCL compiles one work-group
#: function per program, and the private memory of a group stays bounded).
LOCAL_SIZE = 16

#: Shading terms the harness can switch off to attribute a disagreement: switches of the
#: params (layout.PARAM_LAYOUT), not defines, so a variant reuses the scene's built program.
TERMS = {Term.SHADOWS: "SHADOWS_OFF", Term.AMBIENT: "AMBIENT_OFF", Term.LAMPS: "LAMP_SPHERES_OFF"}

#: POV-Ray 3.7's absolute tolerances, which the reference emulates with
#: ``pov_tolerances`` (to predict where POV-Ray must differ; never for its own picture):
#: a shadow feeler's blocker counts only between SHADOW_TOLERANCE of the point and of the
#: lamp (source/backend/render/trace.cpp:66, 1972-1975), and every ray ignores hits
#: nearer than MIN_ISECT_DEPTH (source/backend/configbackend.h:170, trace.cpp:353);
#: sphere, plane and polygon hits farther than MAX_DISTANCE along any ray, reflected ones
#: too, are dropped (configbackend.h:168; spheres.cpp:144, planes.cpp:164, polygon.cpp
#: Polygon::Intersect). Cones and cylinders (a limit in their object space) and boxes
#: (none) are not emulated.
POV_SHADOW_TOLERANCE = 1.0e-3
POV_MIN_HIT = 1.0e-4
POV_MAX_DISTANCE = 1.0e7

#: Default CSG tolerance relative to the scene's size, per precision.
DEFAULT_RELATIVE_TOLERANCE = {"fp32": 1e-6, "fp64": 1e-9}
#: The rounding-noise part of the tolerance, in units of the precision's epsilon times
#: the coordinates' magnitude.
NOISE_ULPS = 64
EPSILON = {"fp32": float(np.finfo(np.float32).eps), "fp64": float(np.finfo(np.float64).eps)}


class ProgramError(ValueError):
    """A scene the kernel cannot take (too large): the message says what and the limit."""


class ResourceError(ProgramError):
    """A render that would need more memory than allowed: the message gives the estimate,
    the limit and what to change."""


# ------------------------------------------------------------------ geometry per kind
def primitive_record(p) -> np.ndarray:
    """The kernel's data record of one primitive (layouts in kernels/<kind>.cl)."""
    if isinstance(p, Sphere):
        return np.array([*p.loc, p.radius])
    if isinstance(p, Box):
        world_from_box = np.array([p.v1, p.v2, p.v3], float).T
        box_from_world = np.linalg.inv(world_from_box)
        return np.concatenate([p.loc, box_from_world.ravel()])
    if isinstance(p, (Cone, Cylinder)):
        base, u, v, w = axial_frame(p)
        return np.concatenate([base, u, v, w, [p.radius, p.height]])
    if isinstance(p, Ground):
        return np.array([0.0, 0.0, 1.0, 0.0])
    if isinstance(p, Plane):
        return np.array([*p.normal, p.offset])
    if isinstance(p, Polygon):
        return _polygon_record(p)
    raise TypeError(f"unknown primitive {p!r}")


def _polygon_record(p: Polygon) -> np.ndarray:
    verts = np.array(p.vertices, float)
    n = np.zeros(3)
    for a, b in zip(verts, np.roll(verts, -1, axis=0)):  # Newell's normal
        n += np.array([(a[1] - b[1]) * (a[2] + b[2]), (a[2] - b[2]) * (a[0] + b[0]), (a[0] - b[0]) * (a[1] + b[1])])
    n /= np.linalg.norm(n)
    d = -float(n @ verts.mean(axis=0))
    drop = int(np.argmax(np.abs(n)))
    keep = [k for k in range(3) if k != drop]
    return np.concatenate([n, [d, drop, len(verts)], verts[:, keep].ravel()])


def csg_tolerance(scene: Scene, precision: str, relative: float | None = None) -> float:
    """The CSG tolerance in scene units: ``relative * size + NOISE_ULPS * eps * (magnitude + size)``.

    Ends of spans closer than this are fused and spans thinner than this vanish.
    ``relative`` defaults to :data:`DEFAULT_RELATIVE_TOLERANCE`; 0 turns
    regularisation off altogether.
    """
    rel = DEFAULT_RELATIVE_TOLERANCE[precision] if relative is None else relative
    if rel == 0:
        return 0.0
    size, magnitude = scene_extent(scene)
    return rel * size + NOISE_ULPS * EPSILON[precision] * (magnitude + size)


# ------------------------------------------------------------------ the CSG program
@dataclass
class CsgProgram:
    """Postfix instructions ``(op, a, b, c)``, node bounds and the stack sizes they need;
    the operand sets (OP_SET) and their members' instruction blocks, which follow the
    top-level solids' code (``instructions[main_end:]``)."""

    instructions: list[tuple[int, int, int, int]] = field(default_factory=list)
    bounds: list[np.ndarray] = field(default_factory=list)
    max_stack: int = 1
    span_cap: int = 1
    max_leaves: int = 0
    sets: list[OperandSet] = field(default_factory=list)
    main_end: int = 0


#: Fewest operands of a union, or subtrahends of a difference chain, that the interpreted
#: tracer traces as an operand set (issue 13: a 1000-deep difference chain tested every
#: subtrahend's box along every ray, 1000 guards, for the few it meets).
SET_MIN = 8


@dataclass
class OperandSet:
    """A union of many operands traced through a BVH over their boxes (OP_SET, csg.cl):
    a ray combines only the members whose boxes it meets. ``A - B1 - ... - Bn`` is traced
    as ``A - (B1 + ... + Bn)``, the same solid (regularised once instead of n times)."""

    members: list[csg.Tree]
    boxes: list[np.ndarray]
    #: (first, end) instruction of each member's block
    blocks: list[tuple[int, int]] = field(default_factory=list)
    #: spans the union may hold (its leaves), most lists and spans a member's block needs
    leaves: int = 0
    lists: int = 1
    spans: int = 1


def union_operands(tree: csg.Tree) -> list[csg.Tree]:
    """The operands of the maximal union rooted at ``tree`` (nested ``+`` flattened), left
    to right; ``[tree]`` when it is not a union."""
    out, stack = [], [tree]
    while stack:
        t = stack.pop()
        if isinstance(t, csg.Node) and t.op == "+":
            stack += [t.right, t.left]
        else:
            out.append(t)
    return out


def difference_chain(tree: csg.Tree) -> tuple[csg.Tree, list[csg.Tree]]:
    """``(A, [B1, ..., Bn])`` for a left-deep chain ``A - B1 - ... - Bn`` (``n`` 0 when
    ``tree`` is not a difference)."""
    subs = []
    while isinstance(tree, csg.Node) and tree.op == "-":
        subs.append(tree.right)
        tree = tree.left
    return tree, subs[::-1]


def _node_bounds_of(n: csg.Node, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Bounding box of a node from its operands': union or intersection of the boxes, or
    the left one for a difference."""
    if n.op == "+":
        return np.concatenate([np.minimum(a[:3], b[:3]), np.maximum(a[3:], b[3:])])
    if n.op == "*":
        return np.concatenate([np.maximum(a[:3], b[:3]), np.minimum(a[3:], b[3:])])
    return a


def split_top_unions(trees: tuple[csg.Tree, ...]) -> tuple[csg.Tree, ...]:
    """The top-level solids with every union at the top split into its operands.

    The picture is the union of its top-level solids, so a root that is itself a union
    adds nothing but a bigger bounding box (scene 1's C10 = C9 + ground is unbounded):
    its operands are traced as separate solids, each with its own box. Exact for rays
    that start outside every solid: then every ray runs outside them (the solids are
    closed; secondary rays start off a surface on the ray's side), and a union's nearest
    surface is its operands' nearest. Not for a ray inside an operand, whose union's
    surface is where it leaves every operand (Table 5.1), not where it enters another:
    :func:`pack` keeps the unions whole when the eye lies inside a solid (found by fuzzing:
    the eye inside a PLANE's half-space saw the faces of a box united with it).
    """
    return tuple(operand for tree in trees for operand in union_operands(tree))


def compile_program(
    trees: tuple[csg.Tree, ...], leaf_bounds: list[np.ndarray], pad: float, sets: bool = False
) -> CsgProgram:
    """Flatten the forest to postfix with BEGIN guards (bounding boxes and early outs).

    An inner node gets a BEGIN with its bounding box unless the box is the one already
    tested by an enclosing guard (a difference chain shares its first operand's box);
    the right operand of an intersection or difference gets one that also skips it
    when the left list is empty. With ``sets`` (the interpreted tracer), a union of at
    least :data:`SET_MIN` operands, or the subtrahends of a difference chain as long,
    becomes one OP_SET over an :class:`OperandSet`, whose members' blocks follow the
    top-level solids' code (members hold no sets of their own).
    """
    prog = CsgProgram()
    unbounded = np.array([-math.inf] * 3 + [math.inf] * 3)

    def padded(bb: np.ndarray) -> np.ndarray:
        bb = bb.copy()
        bb[:3] -= pad
        bb[3:] += pad
        return bb

    def guard(bb: np.ndarray, skip_if_empty: bool) -> int:
        prog.bounds.append(bb)
        prog.instructions.append((OP_BEGIN, len(prog.bounds) - 1, -1, int(skip_if_empty)))
        return len(prog.instructions) - 1

    def new_set(members: list[csg.Tree], bounds: dict[int, np.ndarray]) -> int:
        prog.sets.append(OperandSet(members, [padded(bounds[id(m)]) for m in members]))
        return len(prog.sets) - 1

    def emit(root: csg.Tree, with_sets: bool) -> None:
        bounds: dict[int, np.ndarray] = {}
        for n in csg.postorder(root):
            if isinstance(n, csg.Leaf):
                bounds[id(n)] = leaf_bounds[n.index]
            else:
                bounds[id(n)] = _node_bounds_of(n, bounds[id(n.left)], bounds[id(n.right)])
        # work items: ("enter", tree, skip_if_empty, enclosing box), ("set", members, box,
        # skip_if_empty) or ("close", op, guard index)
        work: list[tuple] = [("enter", root, False, unbounded)]
        while work:
            item = work.pop()
            if item[0] == "close":
                _, op, at = item
                if op is not None:
                    prog.instructions.append((OPS[op], 0, 0, 0))
                if at is not None:
                    code, a, _, c = prog.instructions[at]
                    prog.instructions[at] = (code, a, len(prog.instructions), c)
                continue
            if item[0] == "set":
                _, members, bb, skip_if_empty = item
                at = guard(bb, skip_if_empty)
                prog.instructions.append((OP_SET, new_set(members, bounds), 0, 0))
                work.append(("close", None, at))
                continue
            _, tree, skip_if_empty, enclosing = item
            bb = padded(bounds[id(tree)])
            if with_sets and isinstance(tree, csg.Node):
                operands = union_operands(tree)
                base, subs = difference_chain(tree)
                if len(operands) >= SET_MIN:
                    work.append(("set", operands, bb, skip_if_empty))
                    continue
                if len(subs) >= SET_MIN:
                    sub_boxes = np.array([bounds[id(b)] for b in subs])
                    box = np.concatenate([sub_boxes[:, :3].min(axis=0), sub_boxes[:, 3:].max(axis=0)])
                    at = guard(bb, skip_if_empty) if skip_if_empty or not np.array_equal(bb, enclosing) else None
                    work.append(("close", "-", at))
                    work.append(("set", subs, padded(box), True))
                    work.append(("enter", base, False, bb if at is not None else enclosing))
                    continue
            at = None
            if skip_if_empty or (isinstance(tree, csg.Node) and not np.array_equal(bb, enclosing)):
                at = guard(bb, skip_if_empty)
                enclosing = bb
            if isinstance(tree, csg.Leaf):
                prog.instructions.append((OP_LEAF, tree.index, 0, 0))
                work.append(("close", None, at))
            else:
                work.append(("close", tree.op, at))
                work.append(("enter", tree.right, tree.op in "*-", enclosing))
                work.append(("enter", tree.left, False, enclosing))

    for tree in trees:
        leaves = sum(1 for _ in csg.leaves(tree))
        prog.max_leaves = max(prog.max_leaves, leaves)
        emit(tree, sets)
        prog.instructions.append((OP_ROOT, 0, 0, 0))
    prog.main_end = len(prog.instructions)
    for s in prog.sets:  # the members' blocks, after every top-level solid
        for member in s.members:
            start = len(prog.instructions)
            emit(member, False)
            s.blocks.append((start, len(prog.instructions)))
            lists, spans = _stack_needs(prog.instructions[start:])
            s.lists, s.spans = max(s.lists, lists), max(s.spans, spans)
        s.leaves = sum(1 for m in s.members for _ in csg.leaves(m))
    prog.max_stack, prog.span_cap = _stack_needs(prog.instructions[: prog.main_end], prog.sets)
    if not prog.bounds:
        prog.bounds.append(np.zeros(6))
    return prog


def _stack_needs(
    instructions: list[tuple[int, int, int, int]], sets: list[OperandSet] | None = None
) -> tuple[int, int]:
    """Most lists on the stack and most spans (a list of a subtree with L leaves holds at
    most L spans; COMBINE writes its result above the top before moving it down). An
    OP_SET holds its union's list while a member's block runs above it."""
    stack: list[int] = []
    most_lists, most_spans = 1, 1
    for op, a, *_ in instructions:
        if op == OP_SET:
            s = (sets or [])[a]
            most_lists = max(most_lists, len(stack) + 1 + s.lists)
            most_spans = max(most_spans, sum(stack) + s.leaves + s.spans, sum(stack) + 2 * s.leaves)
            stack.append(s.leaves)
        elif op == OP_LEAF:
            stack.append(1)
        elif op in (OP_UNION, OP_INTER, OP_DIFF):
            b, a = stack.pop(), stack.pop()
            most_spans = max(most_spans, sum(stack) + 2 * (a + b))
            stack.append(a + b)
        elif op == OP_ROOT:
            stack.clear()
        most_lists = max(most_lists, len(stack))
        most_spans = max(most_spans, sum(stack))
    return most_lists, most_spans


# ------------------------------------------------------------------ the whole package
@dataclass
class Packed:
    """Everything the kernel is given for one scene and set of options."""

    defines: dict[str, str]
    params: np.ndarray
    program: np.ndarray
    kinds: np.ndarray
    offsets: np.ndarray
    data: np.ndarray
    bounds: np.ndarray
    polys: np.ndarray
    mats: np.ndarray
    lamps: np.ndarray
    n_lamps: int
    #: polygons in ``polys`` (which holds one dummy entry when there are none)
    n_polys: int
    program_length: int
    scene_code: str
    tolerance: float
    window: tuple[int, int, int, int]
    size: tuple[int, int]
    #: the interpreted tracer's table of top-level solids (GENERIC_TRACE)
    top: np.ndarray
    #: bytes of span scratch per ray in global memory (0: private, SPANS_GLOBAL unset)
    scratch_bytes: int
    span_cap: int
    max_stack: int
    #: a generic program (pack(..., generic=True)): one build serves many scenes
    generic: bool = False
    #: pixels per work item, (across, down): a tile of packet.h's LANES for the packet
    #: tracer, one pixel for the interpreter
    tile: tuple[int, int] = (1, 1)


def _material_record(scene: Scene, name: str) -> list[float]:
    m = scene.material(name)
    rec = [*m.ambrfl, *m.difrfl, *m.spcrfl, m.gloss]
    if m.check is not None:
        rec += [1.0, *m.check.tile1, *m.check.tile2, m.check.tile]
    else:
        rec += [0.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0]
    return rec


#: Features every generic program has compiled in (:func:`pack` with ``generic=True``).
GENERIC_FEATURES = (
    "HAS_SPHERE",
    "HAS_BOX",
    "HAS_CYLINDER",
    "HAS_CONE",
    "HAS_HALFSPACE",
    "HAS_POLYGON",
    "HAS_LAMPS",
    "HAS_SHADOWS",
    "HAS_REFLECTION",
    "HAS_CHECKER",
)


def _bucket(n: int, least: int) -> int:
    """``n`` rounded up to a power of two, at least ``least`` (so that the span stacks of
    many trees share one generic program)."""
    return max(least, 1 << max(0, n - 1).bit_length())


def pack(scene: Scene, request: RenderRequest | None = None, generic: bool = False) -> Packed:
    """Pack ``scene`` for the kernel as ``request`` asks (default :class:`RenderRequest`);
    the planted faults of ``request.faults`` are applied first (:mod:`.faults`).

    ``generic``: a program that does not depend on the scene's tree or the kinds it uses
    (the interpreted tracer, every feature compiled in, span stacks rounded up to powers of
    two), so that one build serves many scenes; a one-off scene whose specialised build
    would take longer than its render runs faster on it (``raycast.Program``)."""
    from csgcheck.scenes import pixel_window

    if len(scene.primitives) > MAX_PRIMITIVES:
        raise ProgramError(f"scene has {len(scene.primitives)} primitives, at most {MAX_PRIMITIVES}")
    try:
        scene, request = planted.apply(scene, request or RenderRequest())
    except planted.UnknownFaultError as exc:
        raise ProgramError(str(exc)) from None
    size, precision, specular = request.size, request.precision.value, request.specular
    cam = Camera.from_scene(scene, size)
    dtype = np.float64 if precision == "fp64" else np.float32
    geo = _geometry(scene, precision, request.csg_tolerance, generic, _limits())
    tol, scene_size, prog, interpreted = geo.tolerance, geo.scene_size, geo.program, geo.interpreted
    defines = {"SAMPLES": str(request.samples), **geo.defines}
    fault_defines = planted.kernel_defines(request.faults)
    defines.update(fault_defines)
    defines.update(layout.defines())

    env = scene.environment
    params = np.zeros(PARAM_COUNT)
    values = {
        "EYE": cam.eye,
        "FORWARD": cam.forward,
        "RIGHT": cam.right,
        "UP": cam.up,
        "FLENGTH": cam.flength,
        "PLANE_W": cam.width,
        "PLANE_H": cam.height,
        "IMG_W": cam.xres,
        "IMG_H": cam.yres,
        "AMBIENT": scene.ambient.intens,
        "LOCLWGT": env.loclwgt,
        "REFLWGT": env.reflwgt,
        "MINWGT": env.minwgt,
        "MAXWGT": env.maxwgt,
        "RDEPTH": float(env.rdepth),
        "CSG_TOL": tol,
        "OFFSET_ABS": 4.0 * EPSILON[precision] * scene_size,
        # POV-Ray's absolute tolerances, emulated on request (csgcheck/harness/judge/limits.py); else none
        "SHADOW_TOL": POV_SHADOW_TOLERANCE if request.pov_tolerances else 0.0,
        "MIN_HIT": POV_MIN_HIT if request.pov_tolerances else 0.0,
        "MAX_DIST": POV_MAX_DISTANCE if request.pov_tolerances else 0.0,
        # POV-Ray's shading from inside a solid (normals towards the ray, feelers blocked
        # only by surfaces crossed), emulated on request; else the thesis's reading
        "POV_INSIDE": 1.0 if request.pov_inside else 0.0,
        # every sample moved by this many pixels (the harness's light-path evidence)
        "PIXEL_DX": request.pixel_offset[0],
        "PIXEL_DY": request.pixel_offset[1],
        # a kernel fault may move the camera's rays (FAULT_FLENGTH_DEFAULT): no sky then
        "SKY_RECT": (
            NO_SKY
            if fault_defines
            else sky_rect(cam, geo.extent, scene.lamps, request.pixel_offset, EPSILON[precision])
        ),
        # switches at run time, not build time: one program serves the judge's variants
        "SPECULAR_CUT": 0.6 if specular == "thesis" else 0.0,
        **{param: float(term in request.terms_off) for term, param in TERMS.items()},
        "AOVS": float(request.aovs),
    }
    for name, n in PARAM_LAYOUT:
        params[PARAM_OFFSETS[name] : PARAM_OFFSETS[name] + n] = values[name]

    mats = np.array([_material_record(scene, p.matl) for p in scene.primitives] or [[0.0] * MAT_STRIDE])
    lamps = np.array([[*lp.loc, lp.radius, *lp.intens] for lp in scene.lamps] or [[0.0] * LAMP_STRIDE])
    program = np.array(prog.instructions or [(OP_ROOT, 0, 0, 0)], np.int32).reshape(-1, 4)
    return Packed(
        defines=defines,
        params=params.astype(dtype),
        program=program,
        kinds=geo.kinds,
        offsets=geo.offsets,
        data=geo.data.astype(dtype),
        bounds=geo.bounds.astype(dtype),
        polys=np.array(geo.polys or [0], np.int32),
        mats=mats.astype(dtype),
        lamps=lamps.astype(dtype),
        n_lamps=len(scene.lamps),
        n_polys=len(geo.polys),
        program_length=len(prog.instructions),
        scene_code=geo.code,
        tolerance=tol,
        window=pixel_window(scene.resolution, (cam.xres, cam.yres)),
        size=(cam.xres, cam.yres),
        top=geo.top,
        scratch_bytes=geo.ray_bytes if "SPANS_GLOBAL" in defines else 0,
        span_cap=prog.span_cap,
        max_stack=prog.max_stack,
        generic=generic,
        tile=(1, 1) if interpreted else packet_tile(precision),
    )


@dataclass(frozen=True)
class _Geometry:
    """What :func:`pack` makes of a scene whatever else the request asks (its size, terms,
    specular, sample offsets, AOVs, faults' defines): the compiled tree, the tables and
    records, the scene's own code and the defines that follow from them."""

    tolerance: float
    scene_size: float
    kinds: np.ndarray
    offsets: np.ndarray
    data: np.ndarray
    polys: tuple[int, ...]
    program: CsgProgram
    interpreted: bool
    code: str
    top: np.ndarray
    bounds: np.ndarray
    defines: dict[str, str]
    ray_bytes: int
    #: the box ``(6,)`` around the solids, or None where one is unbounded (the ground, a
    #: half-space) or the scene has polygons (:func:`sky_rect`)
    extent: np.ndarray | None


def _limits() -> tuple[int, ...]:
    """The limits that choose a scene's program (:data:`GENERATED_MAX_INSTRUCTIONS`,
    :data:`BVH_MIN_SOLIDS`, :data:`BVH_LEAF_SIZE`, :data:`SET_MIN`, the packet's spans), read when a scene is
    packed: part of :func:`_geometry`'s key, so that a changed limit is a new program."""
    return GENERATED_MAX_INSTRUCTIONS, BVH_MIN_SOLIDS, BVH_LEAF_SIZE, SET_MIN, packet.PACKET_MAX_SPANS


@functools.lru_cache(maxsize=32)
def _geometry(scene: Scene, precision: str, csg_tol: float | None, generic: bool, limits: tuple) -> _Geometry:
    """The request-independent part of :func:`pack` for ``scene`` (faults applied), made once
    per scene, precision, tolerance and :func:`_limits`: the judge renders a scene a dozen
    ways (terms left out, the specular cut, moved samples), which differ only in the params
    block (goruntu1: 86 ms the first pack, 0.1 ms each after it)."""
    cam = Camera.from_scene(scene, (scene.resolution.xres, scene.resolution.yres))
    tol = csg_tolerance(scene, precision, csg_tol)
    scene_size, _ = scene_extent(scene)

    records = [primitive_record(p) for p in scene.primitives]
    offsets = np.cumsum([0] + [len(r) for r in records[:-1]]).astype(np.int32)
    data = np.concatenate(records) if records else np.zeros(1)
    kinds = np.array([KINDS[p.kind] for p in scene.primitives] or [0], np.int32)
    trees = csg.forest(scene)
    solids = tuple(t for t in trees if not (isinstance(t, csg.Leaf) and scene.primitives[t.index].kind == "POLYGON"))
    polys = [t.index for t in trees if isinstance(t, csg.Leaf) and scene.primitives[t.index].kind == "POLYGON"]
    leaf_bounds = [primitive_bounds(p) for p in scene.primitives]
    roots = solids if inside_scene(scene, np.array([cam.eye]))[0] else split_top_unions(solids)
    pad = max(tol, 1e-12 * scene_size)
    prog = compile_program(roots, leaf_bounds, pad=pad)
    root_boxes = np.array([csg.fold(t, lambda leaf: leaf_bounds[leaf.index], _node_bounds_of) for t in roots]).reshape(
        -1, 6
    )
    root_boxes = root_boxes + np.array([-pad] * 3 + [pad] * 3)
    if generic:
        prog.max_stack, prog.span_cap = _bucket(prog.max_stack, 4), _bucket(prog.span_cap, 16)
    interpreted = (
        generic
        or generated_length(prog.instructions, root_boxes) > GENERATED_MAX_INSTRUCTIONS
        or prog.max_leaves > packet.PACKET_MAX_SPANS
    )
    if interpreted:  # the interpreter traces long unions and difference chains through a BVH
        prog = compile_program(roots, leaf_bounds, pad=pad, sets=True)
        if generic:
            prog.max_stack, prog.span_cap = _bucket(prog.max_stack, 4), _bucket(prog.span_cap, 16)
    if interpreted:
        code = ""
        top, bvh_boxes = top_table(prog.instructions, root_boxes, len(prog.bounds), prog.sets)
    else:
        code, bvh_boxes, top = scene_code(prog.instructions, kinds, offsets, root_boxes, len(prog.bounds))
    all_bounds = np.concatenate([np.array(prog.bounds).reshape(-1, 6), bvh_boxes.reshape(-1, 6)])

    used = {p.kind for p in scene.primitives}
    defines = {"MAX_STACK": str(prog.max_stack), "SPAN_CAP": str(prog.span_cap)}
    if not generic:  # the generic program reads it from the params block (P_RDEPTH)
        defines["RDEPTH"] = str(scene.environment.rdepth)
    if precision == "fp64":
        defines["REAL_DOUBLE"] = "1"
    ray_bytes = span_stack_bytes(prog.span_cap, prog.max_stack, precision)
    if interpreted and ray_bytes > PRIVATE_SPAN_BYTES:
        defines["SPANS_GLOBAL"] = "1"
    if interpreted:
        defines["GENERIC_TRACE"] = "1"
    else:
        defines["PACKET"] = "1"
        defines["PACKET_SPANS"] = str(max(1, prog.max_leaves))
        defines["PACKET_TILE_W"] = str(packet_tile(precision)[0])
        defines["PACKET_LANES"] = str(packet_lanes(precision))
    for kind, flag in (
        ("SPHERE", "HAS_SPHERE"),
        ("BOX", "HAS_BOX"),
        ("CYLINDER", "HAS_CYLINDER"),
        ("CONE", "HAS_CONE"),
    ):
        if kind in used:
            defines[flag] = "1"
    if used & {"GROUND", "PLANE"}:
        defines["HAS_HALFSPACE"] = "1"
    if polys:
        defines["HAS_POLYGON"] = "1"
    if scene.lamps:
        defines["HAS_LAMPS"] = "1"
        defines["HAS_SHADOWS"] = "1"
    if scene.environment.rdepth > 1:
        defines["HAS_REFLECTION"] = "1"
    if any(m.texture == "CHECKER" for m in scene.materials):
        defines["HAS_CHECKER"] = "1"
    if generic:
        defines.update(dict.fromkeys(GENERIC_FEATURES, "1"))
    for a in (kinds, offsets, data, top, all_bounds):
        a.flags.writeable = False  # shared by every pack of the scene
    return _Geometry(
        tol,
        scene_size,
        kinds,
        offsets,
        data,
        tuple(polys),
        prog,
        interpreted,
        code,
        top,
        all_bounds,
        defines,
        ray_bytes,
        _extent(root_boxes, polys),
    )


def _extent(root_boxes: np.ndarray, polys: list[int]) -> np.ndarray | None:
    """The box ``(6,)`` around the top-level solids' boxes (padded as the guards are), or
    None where a solid is unbounded or the scene has polygons."""
    solids = root_boxes.reshape(-1, 6)
    if polys or not len(solids) or not np.all(np.isfinite(solids)):
        return None
    return np.concatenate([solids[:, :3].min(0), solids[:, 3:].max(0)])


#: SKY_RECT where no pixel may be skipped.
NO_SKY = (-np.inf, -np.inf, np.inf, np.inf)
#: Pixels the sky rectangle keeps around the projection of the scene's box, beside what
#: the precision's rounding of positions may add (:func:`sky_rect`): a ray meets a solid
#: only inside its guard box (compile_program), and one within a pixel or two of the box's
#: outline may round either way.
SKY_MARGIN_PX = 2.0
#: Rounding errors of a position, in units of the precision's epsilon times the largest
#: coordinate of the eye and the scene's box, that the margin covers besides: a hit's
#: position is a few operations on coordinates that large (shade.cl: OFFSET_ULPS is 8).
SKY_POSITION_ULPS = 64.0


def _corners(box: np.ndarray) -> list[tuple[float, float, float]]:
    """The eight corners of the axis-aligned ``box`` ``(x0, y0, z0, x1, y1, z1)``."""
    return [tuple(float(box[c + 3 * ((k >> c) & 1)]) for c in range(3)) for k in range(8)]


def _sphere_rect(cam: Camera, centre, radius: float) -> tuple[float, float, float, float] | None:
    """The bounding rectangle, in continuous pixel positions, of the picture of a sphere
    wholly in front of the eye's plane; None where it reaches that plane. The picture's
    extreme x lies on a plane through the eye along the camera's up axis that touches the
    sphere, ``X = k Z`` in the camera's frame: distance ``|Cx - k Cz| / sqrt(1 + k^2) = r``,
    a quadratic in k (and so for y along the right axis)."""
    d = [centre[k] - cam.eye[k] for k in range(3)]
    cx, cy, cz = (sum(d[k] * a[k] for k in range(3)) for a in (cam.right, cam.up, cam.forward))
    if not cz > radius * (1.0 + 1e-9):
        return None
    a = cz * cz - radius * radius

    def span(c: float) -> tuple[float, float]:
        root = radius * math.sqrt(c * c + a)
        return ((c * cz - root) / a * cam.flength, (c * cz + root) / a * cam.flength)

    (xl, xh), (yl, yh) = span(cx), span(cy)
    return (*cam.pixel_position(xl, yh), *cam.pixel_position(xh, yl))


def sky_rect(
    cam: Camera, extent: np.ndarray | None, lamps, pixel_offset: tuple[float, float], eps: float
) -> tuple[float, ...]:
    """The pixel rectangle outside which a camera ray meets no solid and no lamp sphere.

    The bounding rectangle of the projections of the corners of the solids' box
    ``extent`` (a box is convex, so its picture lies in its corners' hull) and of each
    lamp sphere's picture (:func:`_sphere_rect`). A box or sphere wholly behind the eye's
    plane is seen by no camera ray (each goes forward the focal length for its step
    across), and one whose picture lies wholly beside the picture by no pixel. Each is
    widened by :data:`SKY_MARGIN_PX` and by :data:`SKY_POSITION_ULPS` rounding errors of
    ``eps`` seen at its nearest depth; the rectangle is moved back by the samples'
    ``pixel_offset`` (camera_ray_v adds it). Empty where nothing is seen; :data:`NO_SKY`
    where there is no extent or a box or sphere reaches the eye's plane (the eye inside
    it, or it beside the eye)."""
    if extent is None:
        return NO_SKY
    corners = _corners(extent)
    scale = max(1.0, *(abs(v) for v in cam.eye), *(abs(float(v)) for v in extent))
    parts = []  # (rectangle, nearest depth) of each thing a ray may meet, in front of the eye
    depths = [sum((q[k] - cam.eye[k]) * cam.forward[k] for k in range(3)) for q in corners]
    if max(depths) >= -1e-9 * scale:
        if not min(depths) > 1e-9 * scale:
            return NO_SKY
        projected = [cam.project(q) for q in corners]
        xs, ys = [p[0] for p in projected], [p[1] for p in projected]
        parts.append(((min(xs), min(ys), max(xs), max(ys)), min(depths)))
    for lp in lamps:
        depth = sum((lp.loc[k] - cam.eye[k]) * cam.forward[k] for k in range(3))
        if depth < -lp.radius:
            continue  # wholly behind the eye's plane
        rect = _sphere_rect(cam, lp.loc, lp.radius)
        if rect is None:
            return NO_SKY
        scale = max(scale, *(abs(v) for v in lp.loc))
        parts.append((rect, depth - lp.radius))
    dx, dy = pixel_offset
    # a pixel's side at unit depth (the smaller of the two where the pitches differ), and
    # the positions the camera's rays go through: pixel centres moved by the offset
    side = min(cam.width / cam.xres, cam.height / cam.yres) / cam.flength
    first, last = (0.5 + dx, 0.5 + dy), (cam.xres - 0.5 + dx, cam.yres - 0.5 + dy)
    x0 = y0 = math.inf
    x1 = y1 = -math.inf
    for (bx0, by0, bx1, by1), near in parts:
        m = SKY_MARGIN_PX + SKY_POSITION_ULPS * eps * scale / (near * side)
        bx0, by0, bx1, by1 = bx0 - m, by0 - m, bx1 + m, by1 + m
        if bx1 < first[0] or by1 < first[1] or bx0 > last[0] or by0 > last[1]:
            continue  # wholly beside the picture (a lamp out of view): no pixel sees it
        x0, y0, x1, y1 = min(x0, bx0), min(y0, by0), max(x1, bx1), max(y1, by1)
    if x0 == math.inf:
        return (math.inf, math.inf, -math.inf, -math.inf)
    if not all(math.isfinite(v) for v in (x0, y0, x1, y1)):
        return NO_SKY
    return (x0 - dx, y0 - dy, x1 - dx, y1 - dy)


#: The packet's lanes where the device cannot be asked (no OpenCL here) or names a width
#: the kernels do not take: one AVX-512 register of reals.
DEFAULT_LANES = {"fp32": 16, "fp64": 8}


@functools.cache
def packet_lanes(precision: str) -> int:
    """Rays per work item of the packet tracer (packet.h: LANES): as many as one vector
    register of the default device holds 32-bit values (its native float width,
    ``CL_DEVICE_NATIVE_VECTOR_WIDTH_FLOAT``, OpenCL 1.2 section 4.2, table 4.3: 16 on
    AVX-512, 8 on AVX2, as PoCL reports them), at most :data:`DEFAULT_LANES`: the packet's
    codes, counts and int masks (intV) are 32-bit whatever the real type. Measured A/B
    in one process at 1920x1200 on an AVX2 EPYC (2026-12-22, bit-identical pictures):
    fp32 8 lanes against 16 ran thesis scenes 1 and 3 1.26x and 1.31x as fast; fp64 4
    lanes (one register of doubles) against 8 ran scenes 1-3 at 0.81x, 0.81x and 0.98x,
    so fp64 keeps 8. Another device named at render time gets the default device's
    packets: right, if not the fastest."""
    from csgcheck.reference_renderer.build import OpenCLUnavailableError, get_device

    try:
        width = get_device().device.native_vector_width_float
    except OpenCLUnavailableError:
        return DEFAULT_LANES[precision]
    return min(width, DEFAULT_LANES[precision]) if width in (4, 8, 16) else DEFAULT_LANES[precision]


#: Pixels across a packet's tile (its rows: LANES / PACKET_TILE_W). Measured A/B in one
#: process at 1920x1200 (2026-12-15): fp32 4x4 against 16x1 took 0.095 s against 0.098 s
#: (scene 1) and 0.082 against 0.090 (scene 2); fp64 8x1 against 4x2 0.143 against 0.157
#: and 0.126 against 0.125. A square tile meets fewer silhouettes, so fewer packets split.
PACKET_TILE_W = {"fp32": 4, "fp64": 8}


def packet_tile(precision: str) -> tuple[int, int]:
    """The packet tracer's tile of pixels per work item, (across, down)."""
    lanes = packet_lanes(precision)
    across = min(PACKET_TILE_W[precision], lanes)
    return across, lanes // across


def span_stack_bytes(span_cap: int, max_stack: int, precision: str) -> int:
    """Bytes of one ray's span stack (csg.cl, SpanStack): two reals and two ints a span
    and one int a list."""
    real = 8 if precision == "fp64" else 4
    return span_cap * (2 * real + 8) + 4 * (max_stack + 1)


def _root_ranges(instructions: list[tuple[int, int, int, int]]) -> list[tuple[int, int]]:
    """(first, end) instruction of each top-level solid (each ends with its ROOT)."""
    out, start = [], 0
    for k, ins in enumerate(instructions):
        if ins[0] == OP_ROOT:
            out.append((start, k + 1))
            start = k + 1
    return out


def top_table(
    instructions: list[tuple[int, int, int, int]],
    root_boxes: np.ndarray,
    bvh_base: int,
    sets: list[OperandSet] | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """The TOP table of the interpreted tracer (:data:`TOP_LAYOUT`) and the BVH's node
    boxes to append to the bounds at ``bvh_base``: the same split into unbounded solids
    and a BVH over the bounded ones as :func:`scene_code` generates; then the operand
    sets' records, each with a BVH of one member per leaf, whose node boxes follow."""
    ranges = _root_ranges(instructions)
    bounded = bvh_solids(len(ranges), root_boxes)
    inline = [k for k in range(len(ranges)) if k not in set(bounded)]
    nodes: list[tuple[int, int]] = []
    node_boxes = np.zeros((0, 6))
    order: list[int] = []
    if bounded:
        nodes, node_boxes, order = build_bvh(root_boxes[bounded])
    header = [0] * TOP_HEADER
    header[TOP_OFFSETS["N_INLINE"]] = len(inline)
    header[TOP_OFFSETS["N_NODES"]] = len(nodes)
    header[TOP_OFFSETS["BVH_BASE"]] = bvh_base
    table = header + [x for k in inline for x in ranges[k]]
    table += [x for node in nodes for x in node]
    table += [x for local in order for x in ranges[bounded[local]]]
    sets = sets or []
    header_at = len(table)
    table[TOP_OFFSETS["SETS_BASE"]] = header_at
    table += [0] * len(sets)
    boxes = [node_boxes.reshape(-1, 6)]
    base = bvh_base + len(node_boxes)
    for k, s in enumerate(sets):
        set_nodes, set_boxes, set_order = build_bvh(np.array(s.boxes).reshape(-1, 6), leaf_size=1)
        table[header_at + k] = len(table)
        table += [len(set_nodes), base]
        table += [x for node in set_nodes for x in node]
        table += [x for local in set_order for x in s.blocks[local]]
        boxes.append(set_boxes)
        base += len(set_boxes)
    return np.array(table, np.int32), np.concatenate(boxes)


def kernel_files(defines: dict[str, str]) -> list[str]:
    """The kernel source files, in order, for a set of defines (only what the scene uses)."""
    files = ["real.h"]
    if "HAS_SPHERE" in defines or "HAS_LAMPS" in defines:
        files.append("sphere.cl")
    if "HAS_BOX" in defines:
        files.append("box.cl")
    if "HAS_CYLINDER" in defines or "HAS_CONE" in defines:
        files.append("axial.cl")
    if "HAS_CYLINDER" in defines:
        files.append("cylinder.cl")
    if "HAS_CONE" in defines:
        files.append("cone.cl")
    if "HAS_HALFSPACE" in defines or "HAS_POLYGON" in defines:
        files.append("halfspace.cl")
    if "HAS_POLYGON" in defines:
        files.append("polygon.cl")
    files.append("csg.cl")
    if "PACKET" in defines:  # the scene's trace_packet follows these (raycast.kernel_source)
        files += PACKET_FILES
    files.append("shade.cl")
    if "HAS_REFLECTION" in defines:
        files.append("reflect.cl")
    files.append("render.cl")
    if "PACKET" in defines:
        files.append("packet_render.cl")
    return files


#: The packet tracer's files before the scene's generated trace_packet.
PACKET_FILES = ["packet.h", "packet_prims.cl", "packet_csg.cl"]


# ------------------------------------------------------------------ the generated tracer
def _split_roots(instructions) -> list[list[tuple[int, int, int, int]]]:
    """The instruction list cut after every ROOT, re-based so BEGIN jumps are local."""
    out, start = [], 0
    for k, ins in enumerate(instructions):
        if ins[0] == OP_ROOT:
            part = [(op, a, b - start if op == OP_BEGIN else b, c) for op, a, b, c in instructions[start : k + 1]]
            out.append(part)
            start = k + 1
    return out


#: Fewest bounded top-level solids worth a BVH, and most solids in one BVH leaf.
BVH_MIN_SOLIDS, BVH_LEAF_SIZE = 8, 4


def build_bvh(boxes: np.ndarray, leaf_size: int = BVH_LEAF_SIZE) -> tuple[list[tuple[int, int]], np.ndarray, list[int]]:
    """A bounding volume hierarchy over boxes ``(n, 6)`` by median splits on the widest
    axis of the centres: nodes ``(first, count)`` (count > 0: a leaf of ``order[first :
    first + count]``; count 0: children ``first`` and ``first + 1``), their boxes, and
    the order of the solids."""
    nodes: list[tuple[int, int]] = [(0, 0)]
    node_boxes: list[np.ndarray] = [np.zeros(6)]
    order: list[int] = []
    work = [(0, list(range(len(boxes))))]
    while work:
        slot, items = work.pop()
        b = boxes[items]
        node_boxes[slot] = np.concatenate([b[:, :3].min(0), b[:, 3:].max(0)])
        if len(items) <= leaf_size:
            nodes[slot] = (len(order), len(items))
            order += items
            continue
        with np.errstate(invalid="ignore"):  # an unbounded box (a half-space) has no centre: 0
            centres = np.nan_to_num((b[:, :3] + b[:, 3:]) / 2, nan=0.0, posinf=0.0, neginf=0.0)
        axis = int(np.argmax(centres.max(0) - centres.min(0)))
        ranked = [items[k] for k in np.argsort(centres[:, axis], kind="stable")]
        half = len(ranked) // 2
        left = len(nodes)
        nodes[slot] = (left, 0)
        nodes += [(0, 0), (0, 0)]
        node_boxes += [np.zeros(6), np.zeros(6)]
        work += [(left + 1, ranked[half:]), (left, ranked[:half])]
    return nodes, np.array(node_boxes), order


def bvh_solids(n_roots: int, root_boxes: np.ndarray) -> list[int]:
    """The top-level solids that go into the BVH: the bounded ones, when there are at
    least :data:`BVH_MIN_SOLIDS` (else none)."""
    bounded = [k for k in range(n_roots) if k < len(root_boxes) and np.all(np.isfinite(root_boxes[k]))]
    return bounded if len(bounded) >= BVH_MIN_SOLIDS else []


def generated_length(instructions: list[tuple[int, int, int, int]], root_boxes: np.ndarray) -> int:
    """Instructions the packet tracer writes out as code: every top-level solid's but
    those of the one-leaf solids in the BVH, which it reads from tables
    (packet.data_driven); what PoCL's compile time grows with."""
    roots = _split_roots(instructions)
    in_bvh = set(bvh_solids(len(roots), root_boxes))
    return sum(len(r) for k, r in enumerate(roots) if not (k in in_bvh and packet.data_driven(r)))


def scene_code(
    instructions: list[tuple[int, int, int, int]],
    kinds: np.ndarray,
    offsets: np.ndarray,
    root_boxes: np.ndarray,
    bounds_base: int,
) -> tuple[str, np.ndarray, np.ndarray]:
    """OpenCL C for the scene's ``trace_packet`` (:mod:`.packet`): its CSG program over
    packets of rays, with the primitive kinds and data offsets as constants. With many
    bounded top-level solids (a flat union of many primitives), those go into a BVH
    traversed per packet, its nodes in a table. Same semantics as the interpreter of
    csg.cl (GENERIC_TRACE).

    Returns the source, the boxes to append to the bounds (at ``bounds_base``) and the
    table (``Packed.top``)."""
    roots = _split_roots(instructions)
    bounded = bvh_solids(len(roots), root_boxes)
    bvh = None
    if bounded:
        nodes, node_boxes, order = build_bvh(root_boxes[bounded])
        bvh = (bounded, nodes, node_boxes, order)
    return packet.packet_code(roots, kinds, offsets, root_boxes, bounds_base, bvh)
