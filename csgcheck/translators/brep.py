"""``.RT`` scene to an exact OpenCASCADE B-rep (``OCP``, ``pip install 'csgcheck[occt]'``).

Every primitive is built exactly as the reference reads it (``docs/thesis.md`` §2 and §5;
``reference_renderer/kernels/*.cl``), and the CSG tree's ``+ * -`` become OpenCASCADE's
Boolean operations (``BOPAlgo_BOP``: FUSE, COMMON, CUT) with a fuzzy tolerance:

- SPHERE: ``BRepPrimAPI_MakeSphere`` (one face, surface 0).
- BOX: the parallelepiped ``{LOC + a V1 + b V2 + c V3 : a, b, c in [0, 1]}``: its V1, V2
  face swept along V3 (``BRepPrimAPI_MakePrism``: exact planes, see :func:`_box`); the face
  ``a_i = 0`` is surface ``2i``, ``a_i = 1`` surface ``2i + 1`` (box.cl).
- CYLINDER: base disc at LOC, top at ``LOC + HEIGHT axis``; side 0, base 1, top 2 (cylinder.cl).
- CONE: apex at LOC, base disc of RADIUS at ``LOC - HEIGHT axis``; side 0, base 1 (cone.cl).
- GROUND (``z <= 0``) and PLANE (``n . p + d <= 0``): a half-space is infinite, a B-rep
  solid is not: each is the half-space made by ``BRepPrimAPI_MakeHalfSpace`` in common with
  one clipping box (:class:`Bounds`, :data:`CLIP_MARGIN`), its face on the plane surface 0,
  the clipping box's faces :data:`CLIP_SURFACE`.
- POLYGON: a surface, not a solid (model.py; the reference keeps it out of the CSG): one
  planar face bounded by its outline (a simple outline's even-odd inside is its interior).

Each face of the result carries the primitive (index in ``Scene.primitives``) and the
surface of it that it lies on (:class:`FaceLabels`), followed through every Boolean's
history (``Modified``/``IsDeleted``). A Boolean that fails raises :class:`BrepError`
naming the CSG line and OpenCASCADE's status. The scene is the union of its top-level
solids (``csg.forest``: every CSG root and every primitive no CSG line uses, thesis.md §4),
fused the same way, in a compound with the polygons' faces.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass, field

import numpy as np

from csgcheck.scenes import Scene, csg
from csgcheck.scenes.geometry import axial_frame, primitive_bounds, scene_extent
from csgcheck.scenes.model import Box, Cone, CsgLine, Cylinder, Ground, Plane, Polygon, Primitive, Sphere

#: The pinned binding (pyproject.toml's ``occt`` extra).
OCP_PACKAGE = "cadquery-ocp-novtk"
MISSING = "OpenCASCADE missing (pip install 'csgcheck[occt]')"

#: The surface index of a clipping box's face (a half-space's finite stand-in ends there).
CLIP_SURFACE = -1

#: Margin of the clipping box about the finite primitives, the eye and the lamps, in
#: scene sizes. Why so much: a half-space's visible part runs to the horizon, and the judge
#: marks the pixels whose ray passes through what the box leaves out
#: (``harness/judge/regions.slab_band``), so the box should leave out only what lies near
#: the horizon: a plane ``h`` below the eye, cut ``1000 * size`` away, ends ``h / (1000 size)``
#: radians below the horizon, 0.1 pixel at 96x60 for ``h = size`` (FLENGTH 3.5).
#: Why not more: the box is built in OpenCASCADE's frame (:class:`Frame`, the scene
#: :data:`UNIT` = 100 across), where 1000 sizes keep every coordinate under 2e5 and its ulp
#: (3e-11) far below ``Precision::Confusion()`` (1e-7, Precision.hxx:165); measured, a box
#: 3e9 across already fails (``BOPAlgo_AlertBuilderFailed``).
CLIP_MARGIN = 1000.0

#: The reference's CSG tolerance in fp64 relative to the scene's size
#: (``reference_renderer.program.DEFAULT_RELATIVE_TOLERANCE["fp64"]``) and its rounding term.
FUZZY_RELATIVE = 1e-9
FUZZY_NOISE_ULPS = 64


class BrepError(ValueError):
    """The scene cannot be made an OpenCASCADE solid: a Boolean failed (the CSG line and
    OpenCASCADE's status), a primitive could not be built, or OCP is not installed."""


def version() -> str:
    """``OpenCASCADE 8.0.x (cadquery-ocp-novtk 8.0.1.1.0)`` or :data:`MISSING`."""
    from importlib.metadata import PackageNotFoundError
    from importlib.metadata import version as package_version

    try:
        import OCP  # noqa: F401

        return f"OpenCASCADE {_occt_version()} ({OCP_PACKAGE} {package_version(OCP_PACKAGE)})"
    except (ImportError, PackageNotFoundError):
        return MISSING


def _occt_version() -> str:
    """OpenCASCADE's own version: the soname of the TKernel library the wheel bundles
    (``libTKernel-<hash>.so.8.0.1``; OCP binds no ``Standard_Version``), else the first
    three parts of ``OCP.__version__`` (OCP's versions follow OpenCASCADE's)."""
    import re
    from pathlib import Path

    import OCP

    libs = Path(OCP.__file__).resolve().parent.parent / f"{OCP_PACKAGE.replace('-', '_')}.libs"
    for lib in sorted(libs.glob("libTKernel*.so.*")) if libs.is_dir() else []:
        m = re.search(r"\.so\.(\d+\.\d+\.\d+)$", lib.name)
        if m:
            return m.group(1)
    return ".".join(str(getattr(OCP, "__version__", "?")).split(".")[:3])


def require_ocp() -> None:
    """Raise :class:`BrepError` saying which extra to install when OCP cannot be imported."""
    try:
        import OCP  # noqa: F401
        from OCP.BOPAlgo import BOPAlgo_BOP  # noqa: F401
    except ImportError as exc:
        raise BrepError(f"{MISSING}: {exc}") from None


@dataclass(frozen=True)
class Bounds:
    """The axis-aligned clipping box of the half-spaces: ``lo`` and ``hi`` corners."""

    lo: tuple[float, float, float]
    hi: tuple[float, float, float]

    def slab(self):
        """The box as the judge's finite stand-in of a half-space (``translators.mesh.Slab``,
        read by ``judge.regions.slab_band``)."""
        from csgcheck.translators.mesh import Slab

        lo, hi = np.array(self.lo), np.array(self.hi)
        e = hi - lo
        return Slab(tuple(lo), (float(e[0]), 0.0, 0.0), (0.0, float(e[1]), 0.0), (0.0, 0.0, float(e[2])))

    def contains(self, pts: np.ndarray) -> np.ndarray:
        """Which of the ``(N, 3)`` points lie in the box."""
        pts = np.asarray(pts, float)
        return np.all((pts >= np.array(self.lo)) & (pts <= np.array(self.hi)), axis=1)


def _extent_box(scene: Scene) -> tuple[np.ndarray, np.ndarray]:
    """The box about the finite primitives, the eye and the lamps' spheres."""
    pts = [np.array(scene.observer.obspos, float)]
    for p in scene.primitives:
        b = primitive_bounds(p)
        if np.all(np.isfinite(b)):
            pts += [b[:3], b[3:]]
    for lp in scene.lamps:
        pts += [np.array(lp.loc) - lp.radius, np.array(lp.loc) + lp.radius]
    arr = np.array(pts)
    return arr.min(axis=0), arr.max(axis=0)


def clip_bounds(scene: Scene) -> Bounds:
    """The clipping box: the finite primitives, the eye and the lamps' spheres, grown by
    :data:`CLIP_MARGIN` scene sizes on every side."""
    lo, hi = _extent_box(scene)
    size = max(scene_extent(scene)[0], float(np.linalg.norm(hi - lo)))
    grow = CLIP_MARGIN * size
    return Bounds(tuple(float(x) for x in lo - grow), tuple(float(x) for x in hi + grow))  # type: ignore[arg-type]


def fuzzy_value(scene: Scene) -> float:
    """The Booleans' fuzzy tolerance: the reference's own CSG tolerance in fp64, ``1e-9``
    of the scene's size plus 64 ulps of its coordinates (``program.csg_tolerance``), so that
    faces the reference fuses as coincident OpenCASCADE fuses too ("additional tolerance ...
    to detect touching or coinciding cases", BOPAlgo_Options.hxx:31). OpenCASCADE raises any
    smaller value to ``Precision::Confusion()`` = 1e-7 (BOPAlgo_Options.cxx:105-107): in its
    frame (:class:`Frame`, the scene 100 across) that is 1e-9 of the scene, the same value."""
    size, magnitude = scene_extent(scene)
    return max(FUZZY_RELATIVE * size + FUZZY_NOISE_ULPS * 2.0**-52 * (magnitude + size), 1e-7)


@dataclass(frozen=True)
class FaceLabels:
    """Which primitive and which surface of it each face of a shape comes from.

    Faces are looked up by ``IsSame`` (the face itself, whatever its orientation) through
    an ``IndexedMap_TopoDS_Shape_TopTools_ShapeMapHasher`` of the shape's faces; the
    labels list is parallel to the map (index ``k`` of the map is ``labels[k - 1]``).
    Where coincident faces of two operands were fused into one, ``sources`` holds every
    label it came from, the one the reference shows first (csg.cl ``combine``, A first on
    ties: a union's left operand, an intersection's or a difference's right one).
    """

    faces: object  # IndexedMap_TopoDS_Shape_TopTools_ShapeMapHasher
    labels: tuple[tuple[int, int], ...]
    sources: tuple[tuple[tuple[int, int], ...], ...]

    def index(self, face) -> int:
        """0-based index of ``face`` in :attr:`labels`, -1 when not a face of the shape."""
        return int(self.faces.FindIndex(face)) - 1

    def get(self, face, default=None) -> tuple[int, int] | None:
        k = self.index(face)
        return self.labels[k] if k >= 0 else default

    def __getitem__(self, face) -> tuple[int, int]:
        k = self.index(face)
        if k < 0:
            raise KeyError("not a face of this shape")
        return self.labels[k]

    def __len__(self) -> int:
        return len(self.labels)

    def face(self, k: int):
        """The face of 0-based index ``k``."""
        from OCP.TopoDS import TopoDS

        return TopoDS.Face(self.faces.FindKey(k + 1))


@dataclass(frozen=True)
class Frame:
    """Where OpenCASCADE works: scene coordinates moved to ``centre`` and scaled by
    ``scale``, ``local = (x - centre) * scale``, so that the scene, its eye and lamps are
    :data:`UNIT` units across about the origin.

    Why: OpenCASCADE's tolerances are absolute lengths tuned for millimetres
    (Precision.hxx:125-165; ``Precision::Confusion()`` = 1e-7, the least fuzzy value,
    BOPAlgo_Options.cxx:105-107). In scene units a scene far from that size breaks them:
    measured, the ground clipped to a box 3e9 across fails (``BOPAlgo_AlertBuilderFailed``)
    and one 3e10 across comes back wrong without an error (twice the volume: goruntu1 scaled
    by 1e4 drew the ground over the whole picture), where the ulp of a coordinate passes the
    tolerance; and at 1e-4 scale the tolerance is 3e-6 of the scene. In the frame every
    tolerance is the same share of the scene whatever its scale or offset."""

    centre: tuple[float, float, float]
    scale: float

    def to_local(self, pts: np.ndarray) -> np.ndarray:
        return (np.asarray(pts, float) - np.array(self.centre)) * self.scale

    def to_scene(self, pts: np.ndarray) -> np.ndarray:
        return np.asarray(pts, float) / self.scale + np.array(self.centre)

    def scene_in(self, scene: Scene) -> Scene:
        """``scene`` in this frame (``transform.similarity``; its checker tiles do not
        matter here: the frame is for geometry, the renderer shades in scene units)."""
        from csgcheck.scenes import transform

        shift = tuple(-self.scale * c for c in self.centre)
        return transform.similarity(scene, self.scale, shift)

    def trsf(self):
        """The ``gp_Trsf`` from this frame back to scene coordinates."""
        from OCP.gp import gp_Trsf, gp_Vec

        back, move = gp_Trsf(), gp_Trsf()
        back.SetScale(_pnt((0.0, 0.0, 0.0)), 1.0 / self.scale)
        move.SetTranslation(gp_Vec(*(float(c) for c in self.centre)))
        return move.Multiplied(back)


#: The size of the scene, its eye and its lamps in OpenCASCADE's frame (:class:`Frame`):
#: of the order of the millimetres OpenCASCADE is tuned for, so that its least tolerance
#: ``Precision::Confusion()`` is 1e-9 of the scene, the reference's own relative CSG
#: tolerance, and the clipping box (``CLIP_MARGIN`` sizes about it) keeps every coordinate
#: under 2e5, where a float64 ulp (3e-11) stays far below that tolerance.
UNIT = 100.0


def frame_of(scene: Scene) -> Frame:
    """The frame whose box of the finite primitives, the eye and the lamps is centred on the
    origin and :data:`UNIT` across (its diagonal)."""
    lo, hi = _extent_box(scene)
    size = float(np.linalg.norm(hi - lo)) or max(1.0, float(np.abs(lo).max()))
    return Frame(tuple(float(x) for x in (lo + hi) / 2), UNIT / size)  # type: ignore[arg-type]


@dataclass(frozen=True)
class Local:
    """The B-rep as OpenCASCADE built it, in the :class:`Frame`: ``shape``, ``face_labels``,
    the clipping box ``bounds``, the Booleans' ``fuzzy`` value and each top-level solid."""

    shape: object
    face_labels: FaceLabels
    bounds: Bounds
    fuzzy: float
    solids: dict[str, object] = field(default_factory=dict)


@dataclass(frozen=True)
class Brep:
    """The scene as one OpenCASCADE shape.

    Attributes
    ----------
    shape : TopoDS_Shape
        In scene coordinates: the union of the scene's top-level solids (a solid, or a
        compound of solids where they are apart; or the solids unfused in a compound:
        ``build(fuse_roots=False)``), in a compound with the polygons' faces where there are
        any. Mapped back from :attr:`local` on first use (``BRepBuilderAPI_Transform``).
    face_labels : FaceLabels
        ``(primitive index, surface index)`` of every face of :attr:`shape`.
    bounds : Bounds
        The clipping box of the half-spaces, in scene coordinates.
    fuzzy : float
        The Booleans' fuzzy value in scene units (:func:`fuzzy_value` in the frame).
    solids : dict
        Per top-level solid (by its name: the CSG root's ``NAME3`` or the primitive's
        ``NAME``), its shape before the final union, in scene coordinates.
    local : Local
        The same in OpenCASCADE's frame, where it was built (:class:`Frame`).
    frame : Frame
    """

    local: Local
    frame: Frame

    @functools.cached_property
    def _back(self) -> tuple:
        from OCP.BRepBuilderAPI import BRepBuilderAPI_Transform

        op = BRepBuilderAPI_Transform(self.local.shape, self.frame.trsf(), True)
        shape = op.Shape()
        labels = self.local.face_labels
        labelled = [(op.ModifiedShape(labels.face(k)), labels.labels[k]) for k in range(len(labels))]
        solids = {n: BRepBuilderAPI_Transform(v, self.frame.trsf(), True).Shape() for n, v in self.local.solids.items()}
        return shape, _labels(shape, labelled), solids

    @property
    def shape(self):
        return self._back[0]

    @property
    def face_labels(self) -> FaceLabels:
        return self._back[1]

    @property
    def solids(self) -> dict[str, object]:
        return self._back[2]

    @property
    def bounds(self) -> Bounds:
        lo, hi = self.frame.to_scene(self.local.bounds.lo), self.frame.to_scene(self.local.bounds.hi)
        return Bounds(tuple(float(x) for x in lo), tuple(float(x) for x in hi))  # type: ignore[arg-type]

    @property
    def fuzzy(self) -> float:
        return self.local.fuzzy / self.frame.scale


# ----------------------------------------------------------------------------- primitives
def _pnt(v):
    from OCP.gp import gp_Pnt

    return gp_Pnt(float(v[0]), float(v[1]), float(v[2]))


def _dir(v):
    from OCP.gp import gp_Dir

    return gp_Dir(float(v[0]), float(v[1]), float(v[2]))


def faces_of(shape) -> list:
    """The faces of ``shape``, each once (``TopExp::MapShapes``)."""
    from OCP.OCP.collections import IndexedMap_TopoDS_Shape_TopTools_ShapeMapHasher
    from OCP.TopAbs import TopAbs_FACE
    from OCP.TopExp import TopExp
    from OCP.TopoDS import TopoDS

    m = IndexedMap_TopoDS_Shape_TopTools_ShapeMapHasher()
    TopExp.MapShapes_s(shape, TopAbs_FACE, m)
    return [TopoDS.Face(m.FindKey(k)) for k in range(1, m.Size() + 1)]


def face_point(face) -> np.ndarray:
    """A point inside ``face``: its area centroid where that lies on it (planar faces are
    convex here), else the surface point at the middle of its parameter range."""
    from OCP.BRepAdaptor import BRepAdaptor_Surface
    from OCP.BRepTools import BRepTools

    s = BRepAdaptor_Surface(face)
    u0, u1, v0, v1 = BRepTools.UVBounds_s(face)
    p = s.Value((u0 + u1) / 2, (v0 + v1) / 2)
    return np.array([p.X(), p.Y(), p.Z()])


def _surface_kind(face) -> str:
    from OCP.BRepAdaptor import BRepAdaptor_Surface
    from OCP.GeomAbs import GeomAbs_Cone, GeomAbs_Cylinder, GeomAbs_Plane, GeomAbs_Sphere

    t = BRepAdaptor_Surface(face).GetType()
    return {GeomAbs_Plane: "plane", GeomAbs_Sphere: "sphere", GeomAbs_Cylinder: "cylinder", GeomAbs_Cone: "cone"}.get(
        t, "other"
    )


def _solid_of(shape):
    """``shape`` turned outside in where its volume is negative (a solid inside out)."""
    from OCP.BRepGProp import BRepGProp
    from OCP.GProp import GProp_GProps

    props = GProp_GProps()
    BRepGProp.VolumeProperties_s(shape, props)
    return shape.Reversed() if props.Mass() < 0 else shape


def _box(p: Box):
    """The parallelepiped: the parallelogram ``LOC, LOC + V1, LOC + V1 + V2, LOC + V2`` swept
    along V3 (``BRepPrimAPI_MakePrism``), six exact planes. Not the unit cube through
    ``BRepBuilderAPI_GTransform``: that converts every face to a B-spline surface first
    (BRepBuilderAPI_GTransform.cxx:49, ``BRepBuilderAPI_NurbsConvert``; measured: all six
    faces ``GeomAbs_BSplineSurface`` even for a diagonal matrix), which OpenCASCADE then
    intersects by a polyhedral approximation refined numerically
    (IntCurvesFace_Intersector.cxx:142-146 treats only planes, quadrics and tori
    analytically) and classifies points in 10-20 times slower (goruntu1: 20 ms a point)."""
    from OCP.BRepBuilderAPI import BRepBuilderAPI_MakeFace, BRepBuilderAPI_MakePolygon
    from OCP.BRepPrimAPI import BRepPrimAPI_MakePrism
    from OCP.gp import gp_Vec

    m = np.array([p.v1, p.v2, p.v3], float).T  # columns V1, V2, V3
    if not abs(np.linalg.det(m)) > 0:
        raise BrepError(f"BOX {p.name}: V1, V2, V3 span no volume")
    loc, v1, v2 = np.array(p.loc, float), m[:, 0], m[:, 1]
    outline = BRepBuilderAPI_MakePolygon()
    for q in (loc, loc + v1, loc + v1 + v2, loc + v2):
        outline.Add(_pnt(q))
    outline.Close()
    base = BRepBuilderAPI_MakeFace(outline.Wire(), True)
    if not base.IsDone():
        raise BrepError(
            f"BOX {p.name}: its V1 x V2 face could not be made (BRepBuilderAPI_MakeFace {int(base.Error())})"
        )
    prism = BRepPrimAPI_MakePrism(base.Face(), gp_Vec(*(float(x) for x in p.v3)))
    if not prism.IsDone():
        raise BrepError(f"BOX {p.name}: BRepPrimAPI_MakePrism failed")
    shape = _solid_of(prism.Shape())
    inv = np.linalg.inv(m)
    labels = []
    for f in faces_of(shape):
        abc = inv @ (face_point(f) - loc)
        i = int(np.argmin(np.minimum(np.abs(abc), np.abs(abc - 1))))
        labels.append((f, 2 * i + (1 if abs(abc[i] - 1) < abs(abc[i]) else 0)))
    return shape, labels


def _axial(p: Cone | Cylinder):
    from OCP.BRepPrimAPI import BRepPrimAPI_MakeCone, BRepPrimAPI_MakeCylinder
    from OCP.gp import gp_Ax2

    base, u, _, w = axial_frame(p)
    ax = gp_Ax2(_pnt(base), _dir(w), _dir(u))
    if isinstance(p, Cylinder):
        shape = BRepPrimAPI_MakeCylinder(ax, float(p.radius), float(p.height)).Shape()
    else:
        shape = BRepPrimAPI_MakeCone(ax, float(p.radius), 0.0, float(p.height)).Shape()
    labels = []
    for f in faces_of(shape):
        if _surface_kind(f) != "plane":
            labels.append((f, 0))
            continue
        z = float((face_point(f) - base) @ w)
        labels.append((f, 1 if abs(z) < abs(z - p.height) else 2))
    return shape, labels


def _half_space(p: Ground | Plane, bounds: Bounds):
    """The half-space ``n . x + d <= 0`` in common with the clipping box."""
    from OCP.BOPAlgo import BOPAlgo_COMMON
    from OCP.BRepBuilderAPI import BRepBuilderAPI_MakeFace
    from OCP.BRepPrimAPI import BRepPrimAPI_MakeBox, BRepPrimAPI_MakeHalfSpace
    from OCP.gp import gp_Pln

    n = np.array([0.0, 0.0, 1.0]) if isinstance(p, Ground) else np.array(p.normal)
    d = 0.0 if isinstance(p, Ground) else p.offset
    foot = -d * n
    plane_face = BRepBuilderAPI_MakeFace(gp_Pln(_pnt(foot), _dir(n))).Face()
    half = BRepPrimAPI_MakeHalfSpace(plane_face, _pnt(foot - n)).Solid()
    box = BRepPrimAPI_MakeBox(_pnt(bounds.lo), _pnt(bounds.hi)).Shape()
    shape = _boolean(BOPAlgo_COMMON, box, half, 0.0, f"{p.kind} {p.name} clipped to its box")[0]
    labels = []
    size = float(np.linalg.norm(np.array(bounds.hi) - np.array(bounds.lo)))
    for f in faces_of(shape):
        labels.append((f, 0 if _on_plane(f, n, d, 1e-9 * size) else CLIP_SURFACE))
    return shape, labels


def _on_plane(face, n: np.ndarray, d: float, tol: float) -> bool:
    """Whether ``face`` lies on the plane ``n . x + d = 0``: its surface a plane with
    normal along ``n`` through a point on it. Not by one point of the face: the middle of
    its parameter range (:func:`face_point`) of a box face cut into a right triangle lies on
    the cut, the plane (fuzz case tiny_scene_eye_inside_plane: a clipping box's corner
    labelled the PLANE's surface, so rays leaving the box were shaded there)."""
    from OCP.BRepAdaptor import BRepAdaptor_Surface
    from OCP.GeomAbs import GeomAbs_Plane

    surf = BRepAdaptor_Surface(face)
    if surf.GetType() != GeomAbs_Plane:
        return False
    pln = surf.Plane()
    a, loc = pln.Axis().Direction(), pln.Location()
    along = abs(float(np.array([a.X(), a.Y(), a.Z()]) @ n))
    return along > 1.0 - 1e-12 and abs(float(np.array([loc.X(), loc.Y(), loc.Z()]) @ n + d)) <= tol


def _polygon(p: Polygon):
    from OCP.BRepBuilderAPI import BRepBuilderAPI_MakeFace, BRepBuilderAPI_MakePolygon

    verts = np.array(p.vertices, float)
    if not _simple(verts):
        raise BrepError(
            f"POLYGON {p.name}: its outline crosses itself; one B-rep face cannot hold the even-odd "
            "rule's inside of a self-crossing outline"
        )
    mp = BRepBuilderAPI_MakePolygon()
    for v in verts:
        mp.Add(_pnt(v))
    mp.Close()
    mf = BRepBuilderAPI_MakeFace(mp.Wire(), True)
    if not mf.IsDone():
        raise BrepError(f"POLYGON {p.name}: BRepBuilderAPI_MakeFace failed (status {int(mf.Error())})")
    face = mf.Face()
    return face, [(face, 0)]


def _simple(verts: np.ndarray) -> bool:
    """Whether the closed outline ``verts`` crosses itself nowhere (edges that do not share a
    vertex meet nowhere), in the plane of its Newell normal."""
    n = np.zeros(3)
    for a, b in zip(verts, np.roll(verts, -1, axis=0), strict=True):
        n += np.cross(a, b)
    drop = int(np.argmax(np.abs(n)))
    q = np.delete(verts, drop, axis=1)
    k = len(q)
    edges = [(q[i], q[(i + 1) % k]) for i in range(k)]

    def orient(a, b, c) -> float:
        return float((b[0] - a[0]) * (c[1] - a[1]) - (b[1] - a[1]) * (c[0] - a[0]))

    for i in range(k):
        for j in range(i + 1, k):
            if j == i + 1 or (i == 0 and j == k - 1):
                continue
            (a, b), (c, d) = edges[i], edges[j]
            if orient(a, b, c) * orient(a, b, d) <= 0 and orient(c, d, a) * orient(c, d, b) <= 0:
                return False
    return True


def primitive(scene: Scene, index: int, bounds: Bounds | None = None):
    """The shape of ``scene.primitives[index]`` and ``[(face, surface index)]`` of its faces."""
    p: Primitive = scene.primitives[index]
    if isinstance(p, Sphere):
        from OCP.BRepPrimAPI import BRepPrimAPI_MakeSphere

        shape = BRepPrimAPI_MakeSphere(_pnt(p.loc), float(p.radius)).Shape()
        return shape, [(f, 0) for f in faces_of(shape)]
    if isinstance(p, Box):
        return _box(p)
    if isinstance(p, (Cone, Cylinder)):
        return _axial(p)
    if isinstance(p, (Ground, Plane)):
        return _half_space(p, bounds or clip_bounds(scene))
    if isinstance(p, Polygon):
        return _polygon(p)
    raise BrepError(f"unknown primitive {p!r}")


# ------------------------------------------------------------------------------- Booleans
def _status(op) -> str:
    """OpenCASCADE's report of a Boolean: the names of its alerts (``BOPAlgo_Alert*``), errors
    first, then warnings (an invalid result comes with warnings only, e.g.
    ``BOPAlgo_AlertAcquiredSelfIntersection``)."""
    from OCP.Message import Message_Gravity

    parts = []
    try:
        report = op.GetReport()
        for gravity, word in ((Message_Gravity.Message_Fail, "errors"), (Message_Gravity.Message_Warning, "warnings")):
            names = dict.fromkeys(a.DynamicType().Name() for a in report.GetAlerts(gravity))
            if names:
                parts.append(f"{word}: {', '.join(names)}")
    except Exception:  # pragma: no cover - a binding without the report: say so
        return "no report"
    return "; ".join(parts) or "no alert"


def _boolean(kind, a, b, fuzzy: float, what: str):
    """``a kind b`` by ``BOPAlgo_BOP`` (the algorithm behind ``BRepAlgoAPI_Fuse/Common/Cut``,
    whose OCP binding lacks ``HasErrors``); ``b`` may be a list of tools, taken as their
    union (a CUT: ``a`` minus every tool; a FUSE: the union of all). Returns the result and
    the algorithm (its history). Raises :class:`BrepError` naming ``what`` when it fails:
    errors reported, no result, or a result ``BRepCheck_Analyzer`` finds invalid."""
    from OCP.BOPAlgo import BOPAlgo_BOP
    from OCP.BRepCheck import BRepCheck_Analyzer

    op = BOPAlgo_BOP()
    op.AddArgument(a)
    for tool in b if isinstance(b, list) else [b]:
        op.AddTool(tool)
    op.SetOperation(kind)
    op.SetFuzzyValue(fuzzy)
    op.SetRunParallel(False)
    op.SetToFillHistory(True)
    op.Perform()
    if op.HasErrors():
        raise BrepError(f"{what}: OpenCASCADE's Boolean failed ({_status(op)})")
    result = op.Shape()
    if result.IsNull():
        raise BrepError(f"{what}: OpenCASCADE's Boolean gave no shape ({_status(op)})")
    if not BRepCheck_Analyzer(result).IsValid():
        raise BrepError(f"{what}: OpenCASCADE's Boolean gave an invalid shape (BRepCheck_Analyzer; {_status(op)})")
    return result, op


def shapes_in(items) -> list:
    """The shapes of an OCP ``List_TopoDS_Shape``, without Python's iteration over it: that
    costs 0.6 ms a list even when empty (measured, OCP 8.0.1), which over every face of every
    Boolean was most of a deep tree's build (17 s of 64 s)."""
    from OCP.OCP.collections import List_TopoDS_Shape

    n = items.Size()
    if n == 0:
        return []
    if n == 1:
        return [items.First()]
    rest = List_TopoDS_Shape()
    rest.Assign(items)
    out = []
    while not rest.IsEmpty():
        out.append(rest.First())
        rest.RemoveFirst()
    return out


def _follow(op, labelled: list) -> list:
    """The labelled faces of the operands carried into the result of ``op``: a face deleted
    is dropped, a face modified is replaced by its images, others stay as they are."""
    from OCP.TopAbs import TopAbs_FACE

    out = []
    for face, label in labelled:
        if op.IsDeleted(face):
            continue
        images = [s for s in shapes_in(op.Modified(face)) if s.ShapeType() == TopAbs_FACE]
        out += [(s, label) for s in images] if images else [(face, label)]
    return out


_OPS = {"+": "BOPAlgo_FUSE", "*": "BOPAlgo_COMMON", "-": "BOPAlgo_CUT"}


def _line_text(line: CsgLine | None, k: int) -> str:
    if line is None:
        return "the union of the top-level solids"
    return f"CSG line {k + 1} '{line.left} {line.left_class} {line.right} {line.right_class} {line.op} {line.result}'"


def _labels(shape, labelled: list) -> FaceLabels:
    """The :class:`FaceLabels` of ``shape`` from its faces' labels (the first of each face's
    sources is its label)."""
    from OCP.OCP.collections import IndexedMap_TopoDS_Shape_TopTools_ShapeMapHasher
    from OCP.TopAbs import TopAbs_FACE
    from OCP.TopExp import TopExp

    m = IndexedMap_TopoDS_Shape_TopTools_ShapeMapHasher()
    TopExp.MapShapes_s(shape, TopAbs_FACE, m)
    sources: list[list[tuple[int, int]]] = [[] for _ in range(m.Size())]
    for face, label in labelled:
        k = m.FindIndex(face)
        if k > 0 and label not in sources[k - 1]:
            sources[k - 1].append(label)
    missing = [k for k, s in enumerate(sources) if not s]
    if missing:
        raise BrepError(f"{len(missing)} face(s) of the result came from no primitive in the Booleans' history")
    return FaceLabels(m, tuple(s[0] for s in sources), tuple(tuple(s) for s in sources))


def build(scene: Scene, grow: dict[int, float] | None = None, fuse_roots: bool = True) -> Brep:
    """The exact B-rep of ``scene`` (see the module docstring).

    Parameters
    ----------
    scene : Scene
    grow : dict, optional
        Per primitive index, a factor on its size about its centre (a sphere's radius):
        a planted fault for the self-tests, never for a real render.
    fuse_roots : bool
        Fuse the top-level solids into one (the scene's solid, default), or keep them apart
        in one compound, as the reference traces them: the nearest span end over each
        top-level solid on its own (csg.cl ``trace_scene``). The two differ only for rays
        that run inside a solid (the eye inside one): there the reference, and the compound,
        show another top-level solid's surface inside it.

    Raises
    ------
    BrepError
        OCP missing, a primitive that cannot be built, a Boolean that fails.
    """
    require_ocp()
    from OCP import BOPAlgo

    if grow:
        scene = _grown(scene, grow)
    frame = frame_of(scene)
    scene = frame.scene_in(scene)
    bounds = clip_bounds(scene)
    fuzzy = fuzzy_value(scene)
    line_of = {line.result: k for k, line in enumerate(scene.csg)}
    leaves: dict[int, tuple] = {}

    def leaf(node: csg.Leaf):
        if node.index not in leaves:
            shape, faces = primitive(scene, node.index, bounds)
            leaves[node.index] = (shape, [(f, (node.index, s)) for f, s in faces])
        return leaves[node.index]

    def combine(group: Group, base, tools: list):
        kind = getattr(BOPAlgo, _OPS[group.op])
        shape, op = _boolean(kind, base[0], [t[0] for t in tools], fuzzy, group.text(scene, line_of))
        # a face both operands bring (coincident) keeps the label the reference shows there
        # from outside (csg.cl combine, A first on ties): the left operand's for a union
        # (entering A sets the state), the right one's for an intersection (entering B
        # sets it) and a difference (leaving B does)
        tool_faces = [f for t in tools for f in t[1]]
        return shape, _follow(op, base[1] + tool_faces if group.op == "+" else tool_faces + base[1])

    solids: dict[str, object] = {}
    parts, polygons = [], []
    for tree in csg.forest(scene):
        if isinstance(tree, csg.Leaf) and isinstance(scene.primitives[tree.index], Polygon):
            polygons.append(leaf(tree))
            continue
        part = _evaluate(tree, leaf, combine)
        solids[tree.name] = part[0]
        parts.append(part)
    shape, labelled = _union(parts, fuzzy) if fuse_roots else _compound(parts)
    if polygons:
        shape, labelled = _compound([(shape, labelled), *polygons])
    return Brep(Local(shape, _labels(shape, labelled), bounds, fuzzy, solids), frame)


@dataclass(frozen=True)
class Group:
    """Nodes of one operator that OpenCASCADE builds in one Boolean: a chain of differences
    ``((A - B1) - B2) - ...`` as ``A`` minus the tools ``B1, B2, ...`` (their union), the
    operands of nested unions as one FUSE. Same set (``A - B - C = A - (B + C)``), one
    General Fuse of all operands instead of one Boolean per line on an ever larger shape:
    the 600-deep difference chain csgcheck/scenes/own/flake_chain.rt took over 600 s line by
    line. Intersections stay binary (a COMMON's tools are also their union:
    BOPAlgo_BOP.hxx, "the group of Tools")."""

    op: str
    nodes: tuple  # the CSG nodes it builds, the top first
    operands: tuple  # the base then the tools (trees)

    def text(self, scene: Scene, line_of: dict[str, int]) -> str:
        ks = sorted(line_of[n.name] for n in self.nodes)
        if len(ks) == 1:
            return _line_text(scene.csg[ks[0]], ks[0])
        first, last = _line_text(scene.csg[ks[0]], ks[0]), _line_text(scene.csg[ks[-1]], ks[-1])
        return f"{len(ks)} CSG lines of '{self.op}' built as one Boolean, {first} to {last}"


def _group(node: csg.Node) -> Group:
    """The :class:`Group` topped by ``node`` (iteratively: chains of thousands are fine)."""
    if node.op == "-":
        chain, n = [], node
        while isinstance(n, csg.Node) and n.op == "-":
            chain.append(n)
            n = n.left
        return Group("-", tuple(chain), (n, *(c.right for c in reversed(chain))))
    if node.op == "+":
        nodes, operands, stack = [], [], [node]
        while stack:
            n = stack.pop()
            if isinstance(n, csg.Node) and n.op == "+":
                nodes.append(n)
                stack += [n.right, n.left]
            else:
                operands.append(n)
        return Group("+", tuple(nodes), tuple(operands))
    return Group(node.op, (node,), (node.left, node.right))


def _evaluate(tree: csg.Tree, leaf, combine):
    """``tree`` built bottom-up, each :class:`Group` by one ``combine(group, base, tools)``,
    leaves by ``leaf`` (an explicit stack: trees of any depth)."""
    values: dict[int, object] = {}
    stack: list[tuple[csg.Tree, Group | None]] = [(tree, None)]
    while stack:
        node, group = stack.pop()
        if isinstance(node, csg.Leaf):
            values[id(node)] = leaf(node)
            continue
        if group is None:
            group = _group(node)
            stack.append((node, group))
            stack += [(o, None) for o in reversed(group.operands) if id(o) not in values]
            continue
        base, *tools = (values.pop(id(o)) for o in group.operands)
        values[id(node)] = combine(group, base, tools)
    return values[id(tree)]


def _union(parts: list, fuzzy: float):
    """The union of the top-level solids, fused one by one (their faces' labels followed)."""
    from OCP.BOPAlgo import BOPAlgo_FUSE

    if not parts:
        return _compound([])
    shape, labelled = parts[0]
    for other in parts[1:]:
        shape, op = _boolean(BOPAlgo_FUSE, shape, other[0], fuzzy, _line_text(None, 0))
        labelled = _follow(op, labelled + other[1])
    return shape, labelled


def _compound(parts: list):
    from OCP.BRep import BRep_Builder
    from OCP.TopoDS import TopoDS_Compound

    comp = TopoDS_Compound()
    builder = BRep_Builder()
    builder.MakeCompound(comp)
    labelled = []
    for shape, faces in parts:
        if not shape.IsNull():
            builder.Add(comp, shape)
        labelled += faces
    return comp, labelled


def _grown(scene: Scene, grow: dict[int, float]) -> Scene:
    """``scene`` with primitive ``i`` scaled by ``grow[i]`` about its centre (spheres: the
    radius; other kinds: not supported, a test's fault is a sphere)."""
    import dataclasses

    prims = list(scene.primitives)
    for i, f in grow.items():
        p = prims[i]
        if not isinstance(p, Sphere):
            raise BrepError(f"grow: primitive {i} is a {p.kind}; only spheres can be grown")
        prims[i] = dataclasses.replace(p, radius=p.radius * f)
    return dataclasses.replace(scene, primitives=tuple(prims))


def volume(shape) -> float:
    """The volume of ``shape`` (``BRepGProp::VolumeProperties``)."""
    from OCP.BRepGProp import BRepGProp
    from OCP.GProp import GProp_GProps

    props = GProp_GProps()
    BRepGProp.VolumeProperties_s(shape, props)
    return float(props.Mass())


def classify(shape, pts: np.ndarray, tol: float = 1e-7) -> np.ndarray:
    """Per point of ``pts`` ``(N, 3)``: 1 inside, 0 on the boundary (within ``tol``), -1
    outside ``shape`` (``BRepClass3d_SolidClassifier``)."""
    from OCP.BRepClass3d import BRepClass3d_SolidClassifier
    from OCP.TopAbs import TopAbs_IN, TopAbs_ON

    cls = BRepClass3d_SolidClassifier(shape)
    out = np.empty(len(pts), np.int8)
    for k, q in enumerate(np.asarray(pts, float)):
        cls.Perform(_pnt(q), tol)
        state = cls.State()
        out[k] = 1 if state == TopAbs_IN else 0 if state == TopAbs_ON else -1
    return out


__all__ = [
    "CLIP_MARGIN",
    "CLIP_SURFACE",
    "MISSING",
    "Bounds",
    "Brep",
    "Frame",
    "Local",
    "UNIT",
    "BrepError",
    "FaceLabels",
    "build",
    "classify",
    "clip_bounds",
    "fuzzy_value",
    "version",
    "volume",
]
