"""Hypothesis strategies for valid scenes (used by round-trip and renderer tests)."""

from __future__ import annotations

from hypothesis import strategies as st

from csgcheck.scenes.model import (
    AmbientLight,
    Box,
    Checker,
    Cone,
    CsgLine,
    Cylinder,
    Environment,
    Ground,
    Lamp,
    Material,
    Observer,
    Plane,
    Polygon,
    Resolution,
    Scene,
    Sphere,
)

coord = st.floats(-1e6, 1e6, allow_nan=False, allow_infinity=False)
positive = st.floats(1e-6, 1e6, allow_nan=False, allow_infinity=False)
unit = st.floats(0, 1)
rgb = st.tuples(unit, unit, unit)
vec3 = st.tuples(coord, coord, coord)
names = st.from_regex(r"[A-Za-z][A-Za-z0-9_]{0,6}", fullmatch=True)
ids = st.none() | st.integers(-1000, 1000)


@st.composite
def fraction_range(draw) -> tuple[float, float]:
    a = draw(st.floats(0, 0.99))
    b = draw(st.floats(a, 1).filter(lambda b: b > a))
    return (a, b)


resolutions = st.builds(
    Resolution,
    xres=st.integers(1, 4096),
    yres=st.integers(1, 4096),
    outfile=st.none() | names,
    xpitch=positive,
    ypitch=positive,
    xrange=fraction_range(),
    yrange=fraction_range(),
)
environments = st.builds(Environment, rgb, rgb, rgb, rgb, st.integers(1, 16))
observers = st.builds(Observer, positive, vec3, coord, st.floats(-89.9, 89.9))


@st.composite
def materials(draw, name: str) -> Material:
    texture = draw(st.sampled_from(["DUZ", "CHECKER"]))
    check = draw(st.builds(Checker, rgb, rgb, positive)) if texture == "CHECKER" else None
    return Material(name, texture, draw(rgb), draw(rgb), draw(rgb), draw(st.floats(0, 500)), check)


@st.composite
def box_edges(draw):
    """Three edges of an axis-aligned box, sheared a little: never degenerate."""
    a, b, c = draw(positive), draw(positive), draw(positive)
    s = draw(st.floats(-0.5, 0.5))
    return (a, 0.0, 0.0), (s * b, b, 0.0), (0.0, s * c, c)


nonzero_axis = vec3.filter(lambda v: max(abs(x) for x in v) > 1e-3)


@st.composite
def primitive(draw, kind: str, name: str, matl: str):
    tail = {"matl": matl, "name": name, "id": draw(ids)}
    if kind == "GROUND":
        return Ground(**tail)
    if kind == "SPHERE":
        return Sphere(draw(vec3), draw(positive), **tail)
    if kind == "BOX":
        return Box(draw(vec3), *draw(box_edges()), **tail)
    if kind in ("CONE", "CYLINDER"):
        cls = Cone if kind == "CONE" else Cylinder
        return cls(draw(vec3), draw(nonzero_axis), draw(positive), draw(positive), **tail)
    if kind == "PLANE":
        n = draw(nonzero_axis)
        return Plane((*n, draw(coord)), **tail)
    x0, y0, z = draw(coord), draw(coord), draw(coord)
    size = draw(st.floats(1, 100))
    return Polygon(((x0, y0, z), (x0 + size, y0, z), (x0, y0 + size, z)), **tail)


@st.composite
def scenes_(draw) -> Scene:
    """A valid scene with random primitives and a random CSG forest over its solids."""
    mat_names = draw(st.lists(names, min_size=1, max_size=3, unique=True))
    mats = tuple(draw(materials(n)) for n in mat_names)
    kinds = draw(st.lists(st.sampled_from(["SPHERE", "BOX", "CONE", "CYLINDER", "PLANE", "POLYGON"]), max_size=8))
    if draw(st.booleans()):
        kinds = ["GROUND", *kinds]
    prims = tuple(draw(primitive(k, f"P{i}", draw(st.sampled_from(mat_names)))) for i, k in enumerate(kinds))
    # A forest: repeatedly combine two available solids into a new complex one.
    avail = [(p.name, "P") for p in prims if p.kind != "POLYGON"]
    lines = []
    for j in range(draw(st.integers(0, max(0, len(avail) - 1)))):
        i1 = draw(st.integers(0, len(avail) - 1))
        a = avail.pop(i1)
        i2 = draw(st.integers(0, len(avail) - 1))
        b = avail.pop(i2)
        res = f"C{j}"
        lines.append(CsgLine(a[0], a[1], b[0], b[1], draw(st.sampled_from(["+", "*", "-"])), res))
        avail.append((res, "C"))
    lamps = tuple(draw(st.lists(st.builds(Lamp, vec3, positive, rgb), max_size=2)))
    return Scene(
        draw(resolutions),
        draw(environments),
        draw(observers),
        AmbientLight(draw(rgb)),
        mats,
        lamps,
        prims,
        tuple(lines),
    )


def simple_scene(
    primitives,
    *,
    materials=None,
    lamps=(),
    csg=(),
    obspos=(0.0, -500.0, 0.0),
    rotate=0.0,
    tilt=0.0,
    flength=3.5,
    size=(160, 100),
    ambient=(0.2, 0.2, 0.2),
    rdepth=1,
    loclwgt=(1.0, 1.0, 1.0),
) -> Scene:
    """A hand-made scene for renderer tests (camera on -y looking along +y by default)."""
    mats = materials or (Material("M", "DUZ", (0.1, 0.1, 0.1), (0.7, 0.5, 0.3), (0.3, 0.3, 0.3), 8.0),)
    return Scene(
        Resolution(*size),
        Environment(loclwgt, (0.2, 0.2, 0.2), (0.03, 0.03, 0.03), (1.0, 1.0, 1.0), rdepth),
        Observer(flength, obspos, rotate, tilt),
        AmbientLight(ambient),
        tuple(mats),
        tuple(lamps),
        tuple(primitives),
        tuple(csg),
    )


def png_declaring(width: int, height: int) -> bytes:
    """A small PNG whose header declares ``width`` x ``height`` RGB (its data is one row):
    a few kilobytes that claim a picture of gigabytes."""
    import struct
    import zlib

    def chunk(kind: bytes, body: bytes) -> bytes:
        return struct.pack(">I", len(body)) + kind + body + struct.pack(">I", zlib.crc32(kind + body))

    head = struct.pack(">IIBBBBB", width, height, 8, 2, 0, 0, 0)
    idat = zlib.compress(bytes(3 * width + 1))
    return b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", head) + chunk(b"IDAT", idat) + chunk(b"IEND", b"")
