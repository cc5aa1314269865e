"""The one source of the data layout shared by the Python host and the OpenCL kernels
(issue 11): primitive kinds, CSG opcodes, the parameter block, the material and lamp
records, the interpreted tracer's TOP table. :func:`defines` turns it into the
``#define`` lines every kernel is compiled with (``K_*``, ``OP_*``, ``P_*``, ``M_*`` and
``MAT_STRIDE``, ``L_*`` and ``LAMP_STRIDE``, ``TOP_*``); no kernel file defines them
itself, so the two sides cannot drift apart."""

from __future__ import annotations

#: Primitive kinds as the kernel's ``K_*`` (GROUND and PLANE are both half-spaces).
KINDS = {"SPHERE": 0, "BOX": 1, "CYLINDER": 2, "CONE": 3, "GROUND": 4, "PLANE": 4, "POLYGON": 5}
KIND_NAMES = {"SPHERE": 0, "BOX": 1, "CYLINDER": 2, "CONE": 3, "HALFSPACE": 4, "POLYGON": 5}
#: CSG instruction opcodes (csg.cl's instruction set).
OP_LEAF, OP_UNION, OP_INTER, OP_DIFF, OP_BEGIN, OP_ROOT, OP_SET = range(7)
OPCODES = {
    "LEAF": OP_LEAF,
    "UNION": OP_UNION,
    "INTER": OP_INTER,
    "DIFF": OP_DIFF,
    "BEGIN": OP_BEGIN,
    "ROOT": OP_ROOT,
    "SET": OP_SET,
}
OPS = {"+": OP_UNION, "*": OP_INTER, "-": OP_DIFF}

# Layout of the parameter block (indices become P_* defines).
PARAM_LAYOUT = (
    ("EYE", 3),
    ("FORWARD", 3),
    ("RIGHT", 3),
    ("UP", 3),
    ("FLENGTH", 1),
    ("PLANE_W", 1),
    ("PLANE_H", 1),
    ("IMG_W", 1),
    ("IMG_H", 1),
    ("AMBIENT", 3),
    ("LOCLWGT", 3),
    ("REFLWGT", 3),
    ("MINWGT", 3),
    ("MAXWGT", 3),
    # the reflection depth RDEPTH, read by the generic program (a scene's own has it as a
    # define): one generic build serves scenes of every depth
    ("RDEPTH", 1),
    ("CSG_TOL", 1),
    ("OFFSET_ABS", 1),
    ("SHADOW_TOL", 1),
    ("MIN_HIT", 1),
    ("MAX_DIST", 1),
    ("POV_INSIDE", 1),
    ("PIXEL_DX", 1),
    ("PIXEL_DY", 1),
    # the pixels whose camera ray may meet something, (x0, y0, x1, y1) in the pixel
    # positions camera_ray_v takes (program.sky_rect): the packet tracer writes a packet of
    # pixels outside it as its miss without tracing it; -inf, -inf, inf, inf where unknown
    ("SKY_RECT", 4),
    # run-time switches of one built program (1: on), so that the judge's variants of a
    # render share its build: the specular cut (the thesis's 0.6, or 0: plain Blinn), the
    # shading terms left out (program.TERMS) and whether the AOVs are written
    ("SPECULAR_CUT", 1),
    ("SHADOWS_OFF", 1),
    ("AMBIENT_OFF", 1),
    ("LAMP_SPHERES_OFF", 1),
    ("AOVS", 1),
)
#: Per-primitive material record (shade.cl, M_* and MAT_STRIDE): the reflectances, the
#: exponent, whether it is a checker, the two tiles' colours and the cube frequency TILE.
MATERIAL_LAYOUT = (
    ("AMB", 3),
    ("DIF", 3),
    ("SPC", 3),
    ("GLOSS", 1),
    ("CHECKER", 1),
    ("TILE1", 3),
    ("TILE2", 3),
    ("TILE", 1),
)
#: Per-lamp record (shade.cl, L_* and LAMP_STRIDE).
LAMP_LAYOUT = (("LOC", 3), ("RADIUS", 1), ("INTENS", 3))
# Layout of the header of the TOP table of the interpreted tracer (csg.cl, GENERIC_TRACE;
# indices become TOP_* defines): the counts of unbounded solids and BVH nodes and where
# the BVH's node boxes start in the bounds. Then come 2 ints (first, end instruction) per
# unbounded solid, 2 (first, count) per BVH node, and 2 (first, end) per bounded solid in
# BVH order. SETS_BASE is where the offsets of the operand sets' records (OP_SET) start,
# one per set; a record is its BVH's node count and the index of its node boxes in the
# bounds, 2 ints (first, count) per node, and 2 (first, end instruction) per member in
# BVH order.
TOP_LAYOUT = (("N_INLINE", 1), ("N_NODES", 1), ("BVH_BASE", 1), ("SETS_BASE", 1))


def offsets(layout: tuple[tuple[str, int], ...]) -> dict[str, int]:
    """Each field's first index in a record laid out as ``layout``."""
    out, k = {}, 0
    for name, n in layout:
        out[name] = k
        k += n
    return out


def stride(layout: tuple[tuple[str, int], ...]) -> int:
    """The number of values in a record laid out as ``layout``."""
    return sum(n for _, n in layout)


PARAM_OFFSETS = offsets(PARAM_LAYOUT)
PARAM_COUNT = stride(PARAM_LAYOUT)
MAT_STRIDE = stride(MATERIAL_LAYOUT)
LAMP_STRIDE = stride(LAMP_LAYOUT)
TOP_OFFSETS = offsets(TOP_LAYOUT)
TOP_HEADER = stride(TOP_LAYOUT)


def defines() -> dict[str, str]:
    """The layout as kernel defines."""
    out = {f"K_{name}": str(v) for name, v in KIND_NAMES.items()}
    out.update({f"OP_{name}": str(v) for name, v in OPCODES.items()})
    out.update({f"P_{name}": str(v) for name, v in PARAM_OFFSETS.items()})
    out.update({f"M_{name}": str(v) for name, v in offsets(MATERIAL_LAYOUT).items()})
    out.update({f"L_{name}": str(v) for name, v in offsets(LAMP_LAYOUT).items()})
    out.update({f"TOP_{name}": str(v) for name, v in TOP_OFFSETS.items()})
    out.update({"MAT_STRIDE": str(MAT_STRIDE), "LAMP_STRIDE": str(LAMP_STRIDE), "TOP_HEADER": str(TOP_HEADER)})
    return out
