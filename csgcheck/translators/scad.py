"""``.RT`` scene to an OpenSCAD 2021.01 program: the same CSG tree with ``multmatrix``
frames, tessellation from each primitive's size on screen, a distinct ``color()`` per
primitive (channels <= 0.8: the preview's shading ``colour * (0.2 + |n.l|)`` never
clips, so a pixel's chromaticity names its primitive), and the camera passed as
``$vpt/$vpr/$vpd/$vpf`` for a preview PNG matched to the scene camera
(openscad-manifold.md).

Spheres are written as the very polyhedron manifold3d makes (OpenSCAD's own spheres
have flat caps), cylinders and cones as ``cylinder()`` under the same matrix and
``$fn`` as the manifold translator, a bounded intersection of PLANEs as its exact
``polyhedron()`` (:mod:`csgcheck.translators.polyhedra`; the eye inside a slab blanks OpenCSG's
preview), other half-spaces as the same finite slabs. Lamps are spheres of a reserved grey.

A colour names a written solid, a *slot*: a primitive, or a whole polyhedron of PLANEs
(OpenSCAD gives a ``polyhedron()`` one colour). Which PLANE of it a pixel shows is the face
its ray enters, or leaves where the polyhedron is subtracted (:func:`decode_ids`,
``polyhedra.seen_faces``): a convex polyhedron is entered and left once.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from csgcheck.scenes import Camera, Scene, csg
from csgcheck.scenes.ids import LAMP, UNDECIDED  # noqa: F401  (UNDECIDED re-exported)
from csgcheck.scenes.model import Box, Cone, Cylinder, Ground, Plane, Polygon, Sphere
from csgcheck.translators import mesh as meshes
from csgcheck.translators import polyhedra
from csgcheck.translators.escape import array, comment_text, number
from csgcheck.translators.palette import DIGITS, LAMP_COLOUR, palette, pass_colours, passes
from csgcheck.translators.pov import comment_text_line
from csgcheck.translators.tessellation import DEFAULT_TOLERANCE_PX, Tessellation

#: Cornfield, OpenSCAD's default colour scheme: background colour of a preview.
BACKGROUND = (255, 255, 229)
#: Farthest chromaticity from its palette colour that still names it: under half the
#: palette's closest spacing (0.13), far above the 8-bit rounding of the darkest shade
#: (0.2 * 0.8 * 255 = 41 levels, chromaticity within 0.013).
DECODE_RADIUS = 0.05


def decode_digits(rgb: np.ndarray, n: int) -> tuple[np.ndarray, np.ndarray]:
    """Per pixel of one preview ``(H, W, 3)`` uint8 of a scene of ``n`` primitives: the
    palette digit (index into ``palette(min(n, DIGITS))``; -1 background, -2 a lamp)
    and whether it is certain (chromaticity within :data:`DECODE_RADIUS` of it)."""
    colours = np.array(palette(min(n, DIGITS)) + [LAMP_COLOUR])
    chroma = colours / colours.sum(axis=1, keepdims=True)
    px = rgb.reshape(-1, 3).astype(float)
    pc = px / np.maximum(px.sum(axis=1, keepdims=True), 1)
    d = ((pc[:, None, :] - chroma[None, :, :]) ** 2).sum(axis=2)
    idx = np.argmin(d, axis=1).astype(np.int32)
    sure = np.sqrt(d[np.arange(len(idx)), idx]) <= DECODE_RADIUS
    idx[idx == len(colours) - 1] = LAMP
    background = np.all(px == BACKGROUND, axis=1)
    idx[background] = -1
    sure |= background
    return idx.reshape(rgb.shape[:2]), sure.reshape(rgb.shape[:2])


def decode_passes(previews: list[np.ndarray], n: int) -> np.ndarray:
    """Primitive indices from the preview passes of a scene of ``n`` primitives (see
    :func:`csgcheck.translators.palette.pass_colours`): the digits put together; -1 background,
    -2 a lamp, :data:`UNDECIDED` where a pass's colour is uncertain, the passes disagree
    on background or lamp, or the digits name no primitive."""
    if len(previews) != passes(n):
        raise ValueError(f"{len(previews)} previews, expected {passes(n)} for {n} primitives")
    ids = np.zeros(previews[0].shape[:2], np.int64)
    undecided = np.zeros(ids.shape, bool)
    special = None
    for k, rgb in enumerate(previews):
        digit, sure = decode_digits(rgb, n)
        undecided |= ~sure
        mark = np.where(digit < 0, digit, 0)
        if special is None:
            special = mark
        else:
            undecided |= mark != special
        ids += np.maximum(digit, 0).astype(np.int64) * DIGITS**k
    out = np.where(special < 0, special, ids)
    undecided |= out >= n
    out[undecided] = UNDECIDED
    return out.astype(np.int32)


def decode_preview(rgb: np.ndarray, n: int) -> np.ndarray:
    """Primitive indices from a one-pass preview (``n <= DIGITS``); see :func:`decode_passes`."""
    return decode_passes([rgb], n)


@dataclass
class ScadTranslation:
    """The program, the command-line definitions that set its camera, and notes."""

    text: str
    camera_args: list[str]
    deviations: list[str] = field(default_factory=list)
    notes: list[str] = field(default_factory=list)
    tessellation: list[Tessellation | None] = field(default_factory=list)
    #: per half-space primitive, the finite slab standing in for it (``mesh.half_space_slab``)
    slabs: dict[int, meshes.Slab] = field(default_factory=dict)
    #: the scene as translated (nudged) and its meshes, for :meth:`leaf_meshes`
    scene: Scene | None = field(default=None, repr=False)
    mesh: meshes.MeshScene | None = field(default=None, repr=False)
    #: the primitive each colour slot names (a polyhedron's: the PLANE of its first face)
    slot_primitive: np.ndarray = field(default_factory=lambda: np.zeros(0, np.int64))
    #: the PLANE-only intersections written as one ``polyhedron()`` each, and their slots
    polyhedra: list[polyhedra.PlanePolyhedron] = field(default_factory=list)
    polyhedron_slots: list[int] = field(default_factory=list)

    @property
    def slots(self) -> int:
        """How many solids a colour names (the passes are ``passes(slots)``)."""
        return len(self.slot_primitive)

    def leaf_meshes(self) -> dict[int, tuple[np.ndarray, np.ndarray]]:
        """Per tessellated primitive, the mesh of the vertices OpenSCAD was given
        (``mesh.leaf_meshes``: OpenSCAD draws the same vertices). Built when asked, not for
        every program written."""
        return meshes.leaf_meshes(self.mesh) if self.mesh is not None else {}


def view(scene: Scene, size: tuple[int, int] | None = None, polys=None) -> dict[str, object]:
    """OpenSCAD's camera for the scene camera, derived here from the ``.RT`` values by its
    own route (not ``scenes.Camera``, so that a fault there cannot hide in both pictures):
    ``$vpr = [90 - TILT, 0, -ROTATE]`` turns OpenSCAD's view (looking along +y at rx = 90,
    rz = 0) as the thesis turns its eye, ``$vpf = 2 atan(1 / FLENGTH)`` is the vertical field
    of view of an image plane 2 high at FLENGTH (thesis.md §5), and ``$vpt`` a point ``dist``
    ahead on the view axis. OpenSCAD clips at near = 0.1 dist and far = 100 dist: dist = 9 x
    (a lower bound on the nearest thing in view) puts the near plane just short of it and
    the far plane as far out as it goes. ``size`` does not change the framing. ``polys``:
    the scene's polyhedra of PLANEs (``polyhedra.find``, found when not given), framed by
    their vertices, not by their planes."""
    obs = scene.observer
    rot, tilt = math.radians(obs.rotate), math.radians(obs.tilt)
    ahead = (math.sin(rot) * math.cos(tilt), math.cos(rot) * math.cos(tilt), -math.sin(tilt))
    polys = polyhedra.find(scene).values() if polys is None else polys
    dist = 9.0 * _nearest_visible(scene, obs.obspos, ahead, obs.flength, polys)
    return {
        "vpt": tuple(obs.obspos[k] + dist * ahead[k] for k in range(3)),
        "vpr": (90.0 - obs.tilt, 0.0, -obs.rotate),
        "vpd": dist,
        "vpf": math.degrees(2.0 * math.atan(1.0 / obs.flength)),
        "far": 100 * dist,
    }


def _nearest_visible(scene: Scene, eye, ahead, flength: float, polys=()) -> float:
    """A lower bound on the distance of the nearest thing in view (bounding spheres of the
    finite primitives and of the polyhedra of PLANEs; the ground below the frustum's bottom
    edge; a plane's distance; the lamps' spheres, which the program draws too: found by
    fuzzing, a lamp nearer than a tenth of the view distance was clipped away)."""
    from csgcheck.scenes.geometry import primitive_bounds

    best = math.inf
    for lamp in scene.lamps:
        r = lamp.radius
        best = min(best, max(float(np.linalg.norm(np.array(eye) - np.array(lamp.loc))) - r, 1e-3 * r))
    for poly in polys:
        if not poly.empty:
            lo, hi = poly.vertices.min(axis=0), poly.vertices.max(axis=0)
            c, r = (lo + hi) / 2, float(np.linalg.norm(hi - lo)) / 2
            best = min(best, max(float(np.linalg.norm(np.array(eye) - c)) - r, 1e-3 * r))
    written = polyhedra.polyhedron_planes(polys)
    for i, p in enumerate(scene.primitives):
        if i in written:
            continue
        b = primitive_bounds(p)
        if np.all(np.isfinite(b)):
            c, r = (b[:3] + b[3:]) / 2, np.linalg.norm(b[3:] - b[:3]) / 2
            best = min(best, max(float(np.linalg.norm(np.array(eye) - c) - r), 1e-3 * r))
        elif isinstance(p, Ground):
            # the bottom edge of the view: 1 below the axis on the image plane at flength
            tilt_down = math.atan2(-ahead[2], math.hypot(ahead[0], ahead[1])) + math.atan(1.0 / flength)
            low_z = -math.sin(tilt_down)
            reach = abs(eye[2]) / -low_z if low_z < 0 else abs(eye[2]) + 1.0
            best = min(best, reach)
        elif isinstance(p, Plane):
            # no point of the plane is nearer than the eye's distance to it (found by fuzzing:
            # a lone PLANE 1e5 away fell beyond the far plane of the default view distance)
            height = abs(float(np.dot(p.normal, eye)) + p.offset)
            best = min(best, height if height > 0 else 1.0)
    return best if math.isfinite(best) else 1.0


def translate(
    scene: Scene,
    tol_px: float = DEFAULT_TOLERANCE_PX,
    size: tuple[int, int] | None = None,
    nudge: float = 0.0,
    id_pass: int = 0,
) -> ScadTranslation:
    """The OpenSCAD program for ``scene`` (tessellated for ``size``, default XRES x YRES),
    coloured for preview pass ``id_pass`` of ``passes(len(scene.primitives))``."""
    return translate_passes(scene, tol_px, size, nudge, (id_pass,))[0]


def translate_passes(
    scene: Scene,
    tol_px: float = DEFAULT_TOLERANCE_PX,
    size: tuple[int, int] | None = None,
    nudge: float = 0.0,
    id_passes: tuple[int, ...] | None = None,
) -> list[ScadTranslation]:
    """:func:`translate` for each preview pass of ``id_passes`` (default: every one), the
    scene tessellated and its geometry written once: the passes differ in colour only."""
    from csgcheck.scenes import transform
    from csgcheck.scenes.geometry import scene_extent

    if nudge:
        scene = transform.nudge(scene, nudge, scene_extent(scene)[0])
    trees = csg.forest(scene)
    polys = polyhedra.find(scene, trees)
    vp = view(scene, size, polys.values())
    ms = meshes.build(scene, tol_px, size, max_slab_radius=0.9 * float(vp["far"]), trees=trees, polys=polys)
    slot_primitive, slot_of, poly_slots = _slots(scene, polys)
    n_passes = passes(len(slot_primitive))
    id_passes = tuple(range(n_passes)) if id_passes is None else id_passes
    for id_pass in id_passes:
        if not 0 <= id_pass < n_passes:
            raise ValueError(
                f"id_pass {id_pass}, expected 0 to {n_passes - 1} for {len(slot_primitive)} solids "
                f"({len(scene.primitives)} primitives)"
            )
    deviations = []
    res = scene.resolution
    if res.xpitch != res.ypitch:
        deviations.append("pitch: OpenSCAD's preview has square pixels; XPITCH != YPITCH distorts it")
    slab_notes = [
        f"half-space {comment_text(scene.primitives[i].name)} is a slab of half-side {np.linalg.norm(slab.v1) / 2:.4g}"
        for i, slab in ms.slabs.items()
    ]
    poly_notes = [
        f"the {len(poly.planes)} half-spaces of {comment_text(poly.name)} are one polyhedron of "
        f"{len(poly.vertices)} vertices and {len(poly.faces)} faces"
        + (" (empty, OpenSCAD's empty polyhedron)" if poly.empty else "")
        for poly in polys.values()
    ]
    written = polyhedra.polyhedron_planes(polys.values())
    used = {n.index for tree in trees for n in csg.postorder(tree) if isinstance(n, csg.Leaf)} - written
    leaves = {i: _leaf(scene, i, ms) for i in sorted(used)}
    shapes = {root: _polyhedron(poly) for root, poly in polys.items()}
    # what every pass shares: the header, the tessellation's comments, the lamps
    head = [
        f"// csgcheck: {comment_text(scene.name)} as an OpenSCAD program, tolerance {number(tol_px)} px"
        + (f", nudge {number(nudge)}" if nudge else ""),
        "// preview: " + preview_command(vp, size or (scene.resolution.xres, scene.resolution.yres)),
    ]
    head += [f"// deviation: {comment_text_line(d)}" for d in deviations]
    segments = [
        f"// {comment_text(scene.primitives[i].name)}: {t.segments} segments, deviation {t.deviation_px:.3g} px"
        for i, t in enumerate(ms.tessellation)
        if t is not None
    ]
    lamps = [
        f"color({array(LAMP_COLOUR)}) // lamp {k}\n{_sphere_polyhedron(lp.loc, lp.radius, 64)}"
        for k, lp in enumerate(scene.lamps)
    ]
    out = []
    for id_pass in id_passes:
        notes: list[str] = []
        if n_passes > 1:
            notes.append(
                f"colour pass {id_pass + 1} of {n_passes}: each "
                + ("solid (a primitive or a polyhedron of PLANEs)" if polys else "primitive")
                + f" is coloured by digit {id_pass} of its index in base {DIGITS}"
            )
        notes += slab_notes + poly_notes
        colours = pass_colours(len(slot_primitive), id_pass)
        lines = [*head, *(f"// note: {comment_text_line(n)}" for n in notes), *segments]
        lines += [_object(scene, tree, leaves, shapes, colours, slot_of) for tree in trees]
        lines += lamps
        out.append(
            ScadTranslation(
                "\n".join(lines) + "\n",
                _camera_args(vp),
                list(deviations),
                notes,
                ms.tessellation,
                ms.slabs,
                scene,
                ms,
                slot_primitive,
                list(polys.values()),
                poly_slots,
            )
        )
    return out


def _slots(scene: Scene, polys: dict) -> tuple[np.ndarray, dict[object, int], list[int]]:
    """The colour slots: every primitive that is not part of a polyhedron, and each
    polyhedron at its first PLANE's place, in primitive order. Returns the primitive each
    slot names, the slot of each primitive index and polyhedron root, and each polyhedron's
    slot (in ``polys``' order)."""
    first = {min(poly.planes): root for root, poly in polys.items()}
    written = polyhedra.polyhedron_planes(polys.values())
    slot_of: dict[object, int] = {}
    primitive: list[int] = []
    for i in range(len(scene.primitives)):
        if i in first:
            poly = polys[first[i]]
            slot_of[first[i]] = len(primitive)
            primitive.append(int(poly.face_plane[0]) if len(poly.face_plane) else i)
        elif i not in written:
            slot_of[i] = len(primitive)
            primitive.append(i)
    return np.array(primitive, np.int64), slot_of, [slot_of[root] for root in polys]


def decode_ids(tr: ScadTranslation, previews: list[np.ndarray], size: tuple[int, int]) -> np.ndarray:
    """Primitive indices from the preview passes of the translation ``tr`` (of ``size``):
    each pixel's slot (:func:`decode_passes`), the primitive it names, and for a polyhedron
    of PLANEs the PLANE of the face the pixel's ray sees of it (``polyhedra.seen_faces``)."""
    slots = decode_passes(previews, tr.slots)
    out = slots.copy()
    shown = slots >= 0
    out[shown] = tr.slot_primitive[slots[shown]]
    if tr.polyhedra:
        cam = Camera.from_scene(tr.scene, size)
        rays = cam.ray_directions().reshape(-1, 3)
        flat = out.reshape(-1)
        for poly, slot in zip(tr.polyhedra, tr.polyhedron_slots, strict=True):
            mask = slots.reshape(-1) == slot
            if mask.any() and len(poly.faces):
                flat[mask] = polyhedra.seen_faces(poly, tr.scene, cam.eye, rays[mask])
    return out.astype(np.int32)


def preview_command(
    vp: dict[str, object], size: tuple[int, int], program: str = "this.scad", picture: str = "out.png"
) -> str:
    """The command that previews ``program`` as the harness does, for a shell
    (``shlex.quote``: ``$vpt=[...]`` would otherwise be expanded by it). The harness itself runs
    it without a shell, under ``xvfb-run`` (``csgcheck.harness.renderers.openscad.run_openscad``)."""
    import shlex

    argv = ["openscad", "-o", picture, f"--imgsize={size[0]},{size[1]}", *_camera_args(vp), program]
    return shlex.join(argv)


def _camera_args(vp: dict[str, object]) -> list[str]:
    return [
        "-D",
        f"$vpt={array(vp['vpt'])}",
        "-D",
        f"$vpr={array(vp['vpr'])}",
        "-D",
        f"$vpd={number(vp['vpd'])}",
        "-D",
        f"$vpf={number(vp['vpf'])}",
    ]


def _matrix(m: np.ndarray) -> str:
    rows = [*m.tolist(), [0.0, 0.0, 0.0, 1.0]]
    return "[" + ", ".join(array(r) for r in rows) + "]"


def _sphere_polyhedron(centre, radius: float, segments: int) -> str:
    import manifold3d as m3

    mesh = m3.Manifold.sphere(radius, segments).to_mesh64()
    v = np.asarray(mesh.vert_properties, float)[:, :3] + np.array(centre)
    f = np.asarray(mesh.tri_verts, np.int64).reshape(-1, 3)
    pts = ", ".join(array(p) for p in v)
    # OpenSCAD wants faces clockwise seen from outside: reverse manifold's CCW order
    faces = ", ".join(f"[{c}, {b}, {a}]" for a, b, c in f)
    return f"polyhedron(points=[{pts}], faces=[{faces}]);"


#: OpenSCAD 2021.01 sanitizes every polygon() through Clipper, in integers of 2^-16 units
#: (src/GeometryEvaluator.cc:614-616, src/clipper-utils.h:8 CLIPPER_SCALE = 1 << 16): a
#: polygon a few 1e-5 across loses its shape (found by fuzzing). The 2D points are written
#: in a unit of their own, a power of two that makes the largest POLYGON_SPAN, and the
#: multmatrix scales them back: the rounding is then 2^-16 / POLYGON_SPAN of the polygon's
#: size at any scale (Clipper's integers hold 2^62).
POLYGON_SPAN = 2.0**20


def polygon_unit(pts: list[tuple[float, float]]) -> float:
    """The power of two by which a polygon's 2D points are divided (see POLYGON_SPAN)."""
    extent = max((max(abs(a), abs(b)) for a, b in pts), default=0.0)
    if extent == 0.0:
        return 1.0
    return 2.0 ** math.floor(math.log2(extent / POLYGON_SPAN))


def _leaf(scene: Scene, i: int, ms: meshes.MeshScene) -> str:
    """The geometry of primitive ``i`` (its colour is the pass's: :func:`_object`)."""
    p = scene.primitives[i]
    t = ms.tessellation[i]
    if isinstance(p, Sphere):
        return _sphere_polyhedron(p.loc, p.radius, t.segments)
    if isinstance(p, Box):
        return f"multmatrix({_matrix(meshes.primitive_matrix(p))}) cube(1);"
    if isinstance(p, (Cone, Cylinder)):
        top = p.radius if isinstance(p, Cylinder) else 0.0
        return (
            f"multmatrix({_matrix(meshes.primitive_matrix(p))}) "
            f"cylinder(h={number(p.height)}, r1={number(p.radius)}, r2={number(top)}, $fn={t.segments});"
        )
    if isinstance(p, (Ground, Plane)):
        return f"multmatrix({_matrix(meshes.primitive_matrix(p, ms.slabs[i]))}) cube(1);"
    assert isinstance(p, Polygon)
    mat, pts = meshes.polygon_frame(p)
    thick = meshes.polygon_thickness(scene)
    unit = polygon_unit(pts)
    mat = mat.copy()
    mat[:, :2] *= unit
    pts2 = ", ".join(f"[{number(a / unit)}, {number(b / unit)}]" for a, b in pts)
    return (
        f"multmatrix({_matrix(mat)}) translate([0, 0, {number(-thick / 2)}]) "
        f"linear_extrude(height={number(thick)}) polygon([{pts2}]);"
    )


def _polyhedron(poly: polyhedra.PlanePolyhedron) -> str:
    """``polyhedron()`` of a polyhedron of PLANEs, its faces clockwise seen from outside
    (OpenSCAD's order: the reverse of :attr:`polyhedra.PlanePolyhedron.faces`); an empty
    one is ``polyhedron(points=[], faces=[])``, OpenSCAD's empty solid (an intersection
    with it is empty, a difference keeps its minuend)."""
    pts = ", ".join(array(p) for p in poly.vertices)
    faces = ", ".join("[" + ", ".join(str(v) for v in reversed(f)) + "]" for f in poly.faces)
    return f"polyhedron(points=[{pts}], faces=[{faces}]);"


def _object(
    scene: Scene,
    tree: csg.Tree,
    leaves: dict[int, str],
    shapes: dict[csg.Node, str],
    colours,
    slot_of: dict[object, int],
) -> str:
    """The tree's program: each leaf's geometry (``leaves``, by primitive index) and each
    polyhedron of PLANEs (``shapes``, by its subtree's root) in its slot's pass colour,
    each operator ``op() { // name`` over its operands' lines (:func:`operator_lines`)."""

    def solid(item: csg.Tree) -> str | None:
        if isinstance(item, csg.Node) and item in shapes:
            colour = colours[slot_of[item]]
            return f"color({array(colour)}) // {comment_text(item.name)}: a polyhedron\n{shapes[item]}"
        if isinstance(item, csg.Leaf):
            i = item.index
            colour = colours[slot_of[i]]
            return f"color({array(colour)}) // {comment_text(scene.primitives[i].name)}\n{leaves[i]}"
        return None

    return "\n".join(operator_lines(tree, solid))


#: OpenSCAD's node for each ``.RT`` operator.
OPERATORS = {"+": "union()", "*": "intersection()", "-": "difference()"}


def operator_lines(tree: csg.Tree, solid: Callable[[csg.Tree], str | None]) -> list[str]:
    """``tree`` as OpenSCAD's lines: ``solid(subtree)`` where it gives the text of a subtree
    (a leaf always), else ``op() { // name``, its operands' lines, ``}``. Walked with a stack
    of its own (no recursion limit: a chain of 600 differences is 600 levels) and collected
    in one list (a chain of a thousand operators, concatenated level by level, would copy
    its text a thousand times)."""
    out: list[str] = []
    todo: list[csg.Tree | str] = [tree]
    while todo:
        item = todo.pop()
        if isinstance(item, str):
            out.append(item)
            continue
        text = solid(item)
        if text is not None:
            out.append(text)
        else:
            out.append(f"{OPERATORS[item.op]} {{ // {comment_text(item.name)}")
            todo += ["}", item.right, item.left]
    return out
