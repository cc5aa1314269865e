"""The STEP round trip checked against the scene itself: the shape OpenCASCADE reads back from
the file (:func:`csgcheck.translators.step.read`) is compared with the scene's solid as
:mod:`csgcheck.scenes.inside` defines it (point membership of the CSG tree), never with the
builder's own output, so a fault of the builder (:mod:`csgcheck.translators.brep`) or of the
STEP writer or reader shows.

**The solid compared.** The scene's CSG forest, every half-space (GROUND, PLANE) intersected
with the box the builder clipped it to (``Brep.bounds``, which ``convert`` declares in its
warning): STEP holds finite solids. POLYGONs are surfaces, not solids (no point is inside one,
``inside.inside_primitive``).

**Volume.** The read-back solids' volume (``BRepGProp::VolumeProperties``; a polygon's free
face holds none) against the scene's, for the whole solid and, where the scene has a
half-space, again for its part in a box about the finite primitives (:func:`finite_region`:
the ground slab, a thousand scene sizes wide, holds a billion times the objects' volume, so
the whole-solid figure says nothing of them; the read-back part is ``BRepAlgoAPI_Common`` of the
read-back shape with the box):

- *exact* where the scene is simple enough: every leaf is a bounded primitive (sphere
  ``4/3 pi r^3``, parallelepiped ``|det(V1, V2, V3)|``, cylinder ``pi r^2 h``, cone
  ``pi r^2 h / 3``) and each Boolean's operands have disjoint bounding boxes (``+`` adds, ``-``
  keeps the left, ``*`` is empty);
- else *Monte Carlo*: :attr:`CheckOptions.volume_points` uniform points in the solid's bounding
  box (computed from the scene: a union's is the union of its operands', an intersection's
  their intersection, a difference's its left's), the fraction inside times the box's volume.
  The bound is the Wilson score interval at ``z =`` :attr:`CheckOptions.z` (5: a correct shape
  fails with probability 5.7e-7, two-sided normal tail; 400,000 points give about 1 % on the
  bundled scenes' objects), plus the shell the allowed distance leaves (the shape's area times
  it).

**Point sample.** :attr:`CheckOptions.sample_points` points: a quarter uniform over the union of
the solid's box and the read-back shape's (``BRepBndLib``: material the scene does not have is
sampled too), a quarter uniform about the finite primitives, half within
:attr:`CheckOptions.near` of the scene's primitive surfaces (a point of a primitive's surface
found by bisecting a segment between a point inside it and one outside, then moved along the
segment by up to ``near`` times the primitive's size): a surface moved by 1 % of a sphere's
radius is met by about a tenth of that sphere's points. Each is classified by
``BRepClass3d_SolidClassifier`` on the read-back shape (IN or ON counts as inside; in the
scene's frame scaled to size 1, :class:`Frame`) and by ``inside`` on the scene; **none may
disagree** except within the allowed distance of a scene surface (``inside.surface_distance``
of a primitive, or a clipping box's face): the shape's largest ``BRep_Tool::Tolerance`` (of any
vertex, edge or face), OpenCASCADE's ``Precision::Confusion`` in the classifier's frame, or
the rounding of STEP's numbers, which OpenCASCADE writes with 13 significant digits
(``1.E-03``, ``6.123233995737E-20``), 1e-12 of the scene's magnitude, whichever is largest.

**Resolution.** The allowed distance comes from the file, and OpenCASCADE's tolerances are
absolute: ``Precision::Confusion`` is 1e-7 whatever the scene's size, and the STEP reader
heals the edges of curved faces cut by Booleans to 1e-5 (``BRepLib::SameParameter``'s default
tolerance; measured: 1e-5 on a cylinder or sphere cut by a sphere, at every scale). On a scene
at 1e-5 of the bundled ones' size that is half a primitive and would excuse anything. So the
allowed distance must stay below :data:`RESOLUTION` of the smallest bounded primitive's size,
or the check fails, saying the file is too coarse to be checked at that scale (at 1e-3 the
1e-5 is 0.5 % of a primitive of 2e-3; at 1e-5 it is 49 %: refused).

Seeds are fixed, so a check gives the same answer every run.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from csgcheck.scenes import Scene, csg
from csgcheck.scenes.geometry import primitive_bounds, scene_extent
from csgcheck.scenes.inside import inside_primitive, surface_distance
from csgcheck.scenes.model import Box, Cone, Cylinder, Ground, Plane, Polygon, Sphere

#: Relative rounding of a number STEP writes (13 significant digits; module docstring).
STEP_ROUNDING = 1e-12
#: The coarsest allowed distance the check accepts, relative to the smallest bounded
#: primitive's size (its bounding box's diagonal): beyond it the file's tolerance hides faults
#: of that primitive (a sphere 1 % larger moves its surface by 0.3 % of that size) and the
#: shell the tolerance allows swallows the volume check (module docstring, "Resolution").
RESOLUTION = 1e-2


@dataclass(frozen=True)
class CheckOptions:
    """How thoroughly the round trip is checked."""

    #: uniform points of the Monte Carlo volume (numpy: a million take about a second)
    volume_points: int = 400_000
    #: points classified by OpenCASCADE and by ``inside`` (a Python loop: tens of microseconds each)
    sample_points: int = 2000
    #: normal quantile of the volume bound's confidence (5: two-sided tail 5.7e-7)
    z: float = 5.0
    #: near-surface points lie within this fraction of their primitive's size of its surface
    near: float = 0.03
    seed: int = 0


Bounds = tuple[np.ndarray, np.ndarray]


@dataclass(frozen=True)
class VolumeCheck:
    """One region's volume read back against the scene's."""

    #: what was measured: the whole solid, or the part of it in the box about its finite primitives
    region: str
    step: float
    scene: float
    #: how far apart the two may be
    bound: float
    #: "exact" or "Monte Carlo, N points, z = 5"
    method: str

    @property
    def ok(self) -> bool:
        return abs(self.step - self.scene) <= self.bound

    def line(self) -> str:
        rel = abs(self.step - self.scene) / max(abs(self.scene), 1e-300)
        return (
            f"{self.region}: volume {self.step:.9g} read back, the scene's {self.scene:.9g} "
            f"(relative difference {rel:.2g}; {self.method}, allowed {self.bound:.3g})"
        )


@dataclass(frozen=True)
class RoundTrip:
    """What the check found; :attr:`ok` when every volume is within its bound and no sampled
    point disagrees beyond the allowed distance."""

    volumes: tuple[VolumeCheck, ...]
    sampled: int
    #: points where the shape and the scene disagree beyond :attr:`allowed_distance`
    disagreements: int
    #: disagreements within it (allowed)
    near_surface: int
    allowed_distance: float
    #: the read-back shape's largest ``BRep_Tool::Tolerance``
    tolerance: float
    #: up to five disagreeing points, ``(x, y, z, scene says inside)``
    examples: tuple[tuple[float, float, float, bool], ...] = ()
    #: the smallest bounded primitive's name and size (:data:`RESOLUTION`)
    smallest: tuple[str, float] | None = None

    @property
    def resolved(self) -> bool:
        """Whether the allowed distance is fine enough for the smallest primitive."""
        return self.smallest is None or self.allowed_distance <= RESOLUTION * self.smallest[1]

    @property
    def ok(self) -> bool:
        return self.resolved and all(v.ok for v in self.volumes) and self.disagreements == 0

    def problems(self) -> list[str]:
        """One line per failed part of the check."""
        out = []
        if not self.resolved:
            name, size = self.smallest
            out.append(
                f"the file's tolerance {self.allowed_distance:.3g} is {self.allowed_distance / size:.2g} of "
                f"primitive '{name}' (size {size:.3g}), coarser than the {RESOLUTION:g} the check resolves"
            )
        out += [v.line() for v in self.volumes if not v.ok]
        if self.disagreements:
            x, y, z, inside = self.examples[0]
            out.append(
                f"{self.disagreements} of {self.sampled} sampled points classified otherwise than the scene "
                f"beyond {self.allowed_distance:.3g} of its surfaces, e.g. ({x:.9g}, {y:.9g}, {z:.9g}) is "
                f"{'inside' if inside else 'outside'} the scene"
            )
        return out

    def summary(self) -> str:
        """One line: the volumes and the sample."""
        return "; ".join(
            [
                *(v.line() for v in self.volumes),
                f"{self.sampled} points sampled, {self.disagreements} disagree beyond "
                f"{self.allowed_distance:.3g} of the scene's surfaces ({self.near_surface} within it)",
            ]
        )


# --- the scene's side ---------------------------------------------------------------------------


def _half_space(p) -> bool:
    return isinstance(p, (Ground, Plane))


def _trees(scene: Scene) -> tuple[csg.Tree, ...]:
    """The forest without its lone polygons (surfaces hold no volume)."""
    return tuple(
        t for t in csg.forest(scene) if not (isinstance(t, csg.Leaf) and isinstance(scene.primitives[t.index], Polygon))
    )


def _in_box(pts: np.ndarray, box: Bounds) -> np.ndarray:
    return np.all((pts >= box[0]) & (pts <= box[1]), axis=1)


def inside_solid(scene: Scene, pts: np.ndarray, box: Bounds | None) -> np.ndarray:
    """Membership in the scene's solid as written to STEP: ``inside`` of each primitive, a
    half-space's intersected with ``box``, combined by Table 5.1 pointwise."""
    ops = {"+": np.logical_or, "*": np.logical_and, "-": lambda a, b: a & ~b}

    def leaf(node: csg.Leaf) -> np.ndarray:
        p = scene.primitives[node.index]
        m = inside_primitive(p, pts)
        return m & _in_box(pts, box) if _half_space(p) and box is not None else m

    out = np.zeros(len(pts), bool)
    for tree in _trees(scene):
        out |= csg.fold(tree, leaf, lambda n, a, b: ops[n.op](a, b))
    return out


def _leaf_bounds(p, box: Bounds | None) -> Bounds | None:
    """A primitive's bounding box; a half-space's is the clipping box (the ground's cut at z = 0)."""
    if _half_space(p):
        if box is None:
            raise ValueError(f"{p.kind} '{p.name}' is unbounded: the check needs the box it was clipped to")
        lo, hi = box[0].copy(), box[1].copy()
        if isinstance(p, Ground):
            hi[2] = min(hi[2], 0.0)
        return (lo, hi) if np.all(lo <= hi) else None
    b = primitive_bounds(p)
    return b[:3], b[3:]


def _union(a: Bounds | None, b: Bounds | None) -> Bounds | None:
    if a is None or b is None:
        return a if b is None else b
    return np.minimum(a[0], b[0]), np.maximum(a[1], b[1])


def _meet(a: Bounds | None, b: Bounds | None) -> Bounds | None:
    if a is None or b is None:
        return None
    lo, hi = np.maximum(a[0], b[0]), np.minimum(a[1], b[1])
    return (lo, hi) if np.all(lo <= hi) else None


def solid_bounds(scene: Scene, box: Bounds | None) -> Bounds | None:
    """A box holding the scene's solid (None when it is empty for certain)."""
    rules = {"+": _union, "*": _meet, "-": lambda a, b: a}
    out = None
    for tree in _trees(scene):
        out = _union(
            out,
            csg.fold(tree, lambda n: _leaf_bounds(scene.primitives[n.index], box), lambda n, a, b: rules[n.op](a, b)),
        )
    return out


def _primitive_volume(p) -> float | None:
    if isinstance(p, Sphere):
        return 4.0 / 3.0 * math.pi * p.radius**3
    if isinstance(p, Box):
        return abs(float(np.linalg.det(np.array([p.v1, p.v2, p.v3], float))))
    if isinstance(p, Cylinder):
        return math.pi * p.radius**2 * p.height
    if isinstance(p, Cone):
        return math.pi * p.radius**2 * p.height / 3.0
    return None  # half-spaces: a polyhedron, left to Monte Carlo


def exact_volume(scene: Scene) -> float | None:
    """The solid's volume where the scene is simple enough (module docstring), else None."""

    def leaf(n: csg.Leaf):
        p = scene.primitives[n.index]
        v = _primitive_volume(p)
        return None if v is None else (v, _leaf_bounds(p, None))

    def node(n: csg.Node, a, b):
        if a is None or b is None or _meet(a[1], b[1]) is not None:
            return None  # operands overlap (or touch): no formula here
        if n.op == "+":
            return a[0] + b[0], _union(a[1], b[1])
        return (a if n.op == "-" else (0.0, None)) if a[1] is not None else None

    total, seen = 0.0, None
    for tree in _trees(scene):
        got = csg.fold(tree, leaf, node)
        if got is None or (got[1] is not None and _meet(seen, got[1]) is not None):
            return None
        total, seen = total + got[0], _union(seen, got[1])
    return total


def finite_region(scene: Scene) -> Bounds | None:
    """Where a scene with a half-space has its finite primitives: their bounding box grown by
    a quarter of its diagonal on every side (None for a scene without a half-space, or without
    a finite primitive). Its volume is checked on its own: a half-space clipped to a box a
    thousand scene sizes wide (``brep.CLIP_MARGIN``) holds a billion times the objects' volume."""
    if not any(_half_space(p) for p in scene.primitives):
        return None
    out = None
    for p in scene.primitives:
        if not (_half_space(p) or isinstance(p, Polygon)):
            out = _union(out, _leaf_bounds(p, None))
    if out is None:
        return None
    grow = 0.25 * float(np.linalg.norm(out[1] - out[0]))
    return out[0] - grow, out[1] + grow


def monte_carlo_volume(
    scene: Scene, box: Bounds | None, options: CheckOptions, region: Bounds | None = None
) -> tuple[float, float, int]:
    """``(volume, half-width at z, points)``: the Wilson score interval of the fraction of
    uniform points of :func:`solid_bounds` (met with ``region`` when given) inside the solid,
    times that box's volume."""
    sb = solid_bounds(scene, box)
    if region is not None:
        sb = _meet(sb, region)
    if sb is None:
        return 0.0, 0.0, 0
    lo, hi = sb
    size = float(np.prod(hi - lo))
    rng = np.random.default_rng(options.seed)
    n, k, chunk = options.volume_points, 0, 100_000
    for start in range(0, n, chunk):
        m = min(chunk, n - start)
        k += int(inside_solid(scene, rng.uniform(lo, hi, (m, 3)), box).sum())
    p, z = k / n, options.z
    centre = (p + z * z / (2 * n)) / (1 + z * z / n)
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / (1 + z * z / n)
    # the interval about the point estimate: the larger of its two sides
    return p * size, max(abs(centre + half - p), abs(p - (centre - half))) * size, n


def smallest_primitive(scene: Scene) -> tuple[str, float] | None:
    """The bounded primitive with the smallest bounding-box diagonal, and that diagonal."""
    sizes = [
        (p.name, float(np.linalg.norm(b[3:] - b[:3])))
        for p in scene.primitives
        if not (_half_space(p) or isinstance(p, Polygon))
        for b in [primitive_bounds(p)]
    ]
    return min(sizes, key=lambda t: t[1]) if sizes else None


def surface_distance_min(scene: Scene, pts: np.ndarray, box: Bounds | None) -> np.ndarray:
    """Distance from each point to the nearest scene surface: a primitive's
    (``inside.surface_distance``) or, where the scene has a half-space, a clipping box face's plane."""
    d = np.full(len(pts), np.inf)
    clipped = False
    for p in scene.primitives:
        if not isinstance(p, Polygon):
            d = np.minimum(d, surface_distance(p, pts))
            clipped |= _half_space(p)
    if clipped and box is not None:
        d = np.minimum(d, np.abs(pts - box[0]).min(axis=1))
        d = np.minimum(d, np.abs(pts - box[1]).min(axis=1))
    return d


def near_surface_points(
    scene: Scene, n: int, box: Bounds | None, domain: Bounds, options: CheckOptions, rng, region: Bounds | None = None
):
    """About ``n`` points within ``options.near`` of the primitives' surfaces, shared evenly
    among the primitives (module docstring); a half-space's within ``region`` where given
    (about the finite primitives: the rest of its plane is the same plane)."""
    prims = [p for p in scene.primitives if not isinstance(p, Polygon)]
    if not prims or n <= 0:
        return np.zeros((0, 3))
    out = []
    per = max(1, n // len(prims))
    for p in prims:
        pb = _leaf_bounds(p, box)
        pb = _meet(pb, region if _half_space(p) and region is not None else domain) if pb is not None else None
        if pb is None:
            continue
        lo, hi = pb
        extent = float(np.linalg.norm(hi - lo))
        pad = 0.1 * (hi - lo) + 1e-9 * extent
        a = rng.uniform(lo - pad, hi + pad, (8 * per, 3))
        inside = inside_primitive(p, a)
        ins, outs = a[inside], a[~inside]
        m = min(len(ins), len(outs), per)
        if m == 0:
            continue
        lo_pt, hi_pt = ins[:m].copy(), outs[:m].copy()
        for _ in range(60):  # bisection to the surface, to 2**-60 of the segment
            mid = (lo_pt + hi_pt) / 2
            k = inside_primitive(p, mid)
            lo_pt[k], hi_pt[~k] = mid[k], mid[~k]
        surface = (lo_pt + hi_pt) / 2
        direction = outs[:m] - ins[:m]
        direction /= np.linalg.norm(direction, axis=1)[:, None]
        shift = rng.uniform(-options.near, options.near, m) * extent
        out.append(surface + shift[:, None] * direction)
    return np.concatenate(out) if out else np.zeros((0, 3))


# --- the shape's side ---------------------------------------------------------------------------


def shape_volume(shape, region: Bounds | None = None) -> tuple[float, float]:
    """``(volume, area)`` of the shape's solids (``BRepGProp``; a polygon's free face holds no
    volume and would add a spurious term), or of their common part with the box ``region``
    (``BRepAlgoAPI_Common`` on the read-back shape: OpenCASCADE's own answer for what the file
    holds there, not the builder's).

    Raises
    ------
    StepError
        The common part with ``region`` could not be computed.
    """
    from OCP.BRepAlgoAPI import BRepAlgoAPI_Common
    from OCP.BRepGProp import BRepGProp
    from OCP.BRepPrimAPI import BRepPrimAPI_MakeBox
    from OCP.gp import gp_Pnt
    from OCP.GProp import GProp_GProps

    from csgcheck.translators.step import StepError

    volume = area = 0.0
    for solid in _solids(shape):
        if region is not None:
            cut = BRepAlgoAPI_Common(solid, BRepPrimAPI_MakeBox(gp_Pnt(*region[0]), gp_Pnt(*region[1])).Shape())
            if not cut.IsDone():
                raise StepError("OpenCASCADE could not cut the read-back shape to the finite primitives' box")
            solid = cut.Shape()
        v, a = GProp_GProps(), GProp_GProps()
        BRepGProp.VolumeProperties_s(solid, v)
        BRepGProp.SurfaceProperties_s(solid, a)
        volume, area = volume + v.Mass(), area + a.Mass()
    return volume, area


def shape_tolerance(shape) -> float:
    """The largest ``BRep_Tool::Tolerance`` of the shape's vertices, edges and faces (0 when it
    has none)."""
    from OCP.BRep import BRep_Tool
    from OCP.TopAbs import TopAbs_EDGE, TopAbs_FACE, TopAbs_VERTEX
    from OCP.TopExp import TopExp_Explorer
    from OCP.TopoDS import TopoDS

    out = 0.0
    for kind, cast in ((TopAbs_VERTEX, TopoDS.Vertex), (TopAbs_EDGE, TopoDS.Edge), (TopAbs_FACE, TopoDS.Face)):
        ex = TopExp_Explorer(shape, kind)
        while ex.More():
            out = max(out, BRep_Tool.Tolerance_s(cast(ex.Current())))
            ex.Next()
    return out


def shape_bounds(shape) -> Bounds | None:
    """The shape's axis-aligned box (``BRepBndLib``), None when it is empty."""
    from OCP.Bnd import Bnd_Box
    from OCP.BRepBndLib import BRepBndLib

    b = Bnd_Box()
    BRepBndLib.Add_s(shape, b)
    if b.IsVoid():
        return None
    lo, hi = b.CornerMin(), b.CornerMax()
    return np.array([lo.X(), lo.Y(), lo.Z()]), np.array([hi.X(), hi.Y(), hi.Z()])


def _solids(shape) -> list:
    """The shape's solids (a union of disjoint solids comes back as a compound of them)."""
    from OCP.TopAbs import TopAbs_SOLID
    from OCP.TopExp import TopExp_Explorer

    out, ex = [], TopExp_Explorer(shape, TopAbs_SOLID)
    while ex.More():
        out.append(ex.Current())
        ex.Next()
    return out


#: OpenCASCADE's smallest tolerance (``Precision::Confusion()``, Precision.hxx): a face of a
#: shape scaled down keeps at least it.
CONFUSION = 1e-7


@dataclass(frozen=True)
class Frame:
    """Where points are classified: ``q = factor (p - centre)``, the scene about its centre
    scaled to a size of 1. OpenCASCADE's classifier works to absolute tolerances: near a
    cylinder cut by a sphere it takes 1.5 ms a point at a size of 10 and 16 ms at 10,000
    (measured), the same shape scaled to 1 about 1.3 ms. A uniform scale keeps every surface
    what it is (``BRepBuilderAPI_Transform`` of a ``gp_Trsf``) and membership unchanged; the
    scaled faces keep at least :data:`CONFUSION`, which is ``CONFUSION / factor`` of the
    scene: that joins the allowed distance (:func:`check`)."""

    centre: np.ndarray
    factor: float

    @classmethod
    def of(cls, scene: Scene) -> Frame:
        size, _ = scene_extent(scene)
        bounds = None
        for p in scene.primitives:
            if not (_half_space(p) or isinstance(p, Polygon)):
                bounds = _union(bounds, _leaf_bounds(p, None))
        centre = (bounds[0] + bounds[1]) / 2 if bounds is not None else np.zeros(3)
        return cls(centre, 1.0 / size)

    @property
    def confusion(self) -> float:
        """OpenCASCADE's smallest tolerance in the frame, in scene units."""
        return CONFUSION / self.factor

    def shape(self, shape):
        from OCP.BRepBuilderAPI import BRepBuilderAPI_Transform
        from OCP.gp import gp_Pnt, gp_Trsf, gp_Vec

        scale, move = gp_Trsf(), gp_Trsf()
        scale.SetScale(gp_Pnt(*map(float, self.centre)), self.factor)
        move.SetTranslation(gp_Vec(*map(float, -self.centre)))
        return BRepBuilderAPI_Transform(shape, move.Multiplied(scale), True).Shape()

    def points(self, pts: np.ndarray) -> np.ndarray:
        return self.factor * (pts - self.centre)


def classify(shape, pts: np.ndarray, tol: float, frame: Frame | None = None) -> np.ndarray:
    """Whether OpenCASCADE puts each point inside one of the shape's solids or on its boundary
    (``BRepClass3d_SolidClassifier``, IN or ON, to ``tol``), each solid asked only about the
    points in its box grown by ``tol`` (``BRepBndLib``): a forest of many solids costs what each
    one's faces cost near it. The solids and points are moved into ``frame`` first where one is
    given. A shape without solids holds no point (the classifier says IN of an empty compound)."""
    from OCP.BRepClass3d import BRepClass3d_SolidClassifier
    from OCP.gp import gp_Pnt
    from OCP.TopAbs import TopAbs_OUT

    out = np.zeros(len(pts), bool)
    q = frame.points(pts) if frame is not None else pts
    for solid in _solids(shape):
        bounds = shape_bounds(solid)
        if bounds is None:
            continue
        near = np.flatnonzero(_in_box(pts, (bounds[0] - tol, bounds[1] + tol)) & ~out)
        if not len(near):
            continue
        classifier = BRepClass3d_SolidClassifier(frame.shape(solid) if frame is not None else solid)
        t = tol * frame.factor if frame is not None else tol
        for i in near:
            x, y, z = q[i]
            classifier.Perform(gp_Pnt(float(x), float(y), float(z)), t)
            out[i] = classifier.State() != TopAbs_OUT
    return out


# --- the check ----------------------------------------------------------------------------------


def _as_bounds(box) -> Bounds | None:
    """``brep.Bounds`` (``lo``, ``hi``) or a ``(lo, hi)`` pair as two arrays."""
    if box is None:
        return None
    lo, hi = (box.lo, box.hi) if hasattr(box, "lo") else box
    return np.asarray(lo, float), np.asarray(hi, float)


def _volume_check(
    scene: Scene, shape, box: Bounds | None, options: CheckOptions, allowed: float, region: Bounds | None
) -> VolumeCheck:
    """The read-back volume (in ``region`` when given) against the scene's, exact where
    :func:`exact_volume` has one, else Monte Carlo; the bound adds the shell the allowed
    distance leaves (area times distance) and float64's rounding of the volumes."""
    volume, area = shape_volume(shape, region)
    exact = exact_volume(scene) if region is None else None
    if exact is not None:
        truth, bound, method = exact, 0.0, "exact"
    else:
        truth, bound, n = monte_carlo_volume(scene, box, options, region)
        method = f"Monte Carlo, {n} points, z = {options.z:g}"
    bound += area * allowed + 1e-12 * max(abs(truth), abs(volume))
    if region is None:
        name = "whole solid"
    else:
        lo, hi = (", ".join(f"{x:.6g}" for x in c) for c in region)
        name = f"in ({lo})-({hi}) about the finite primitives"
    return VolumeCheck(name, volume, truth, bound, method)


def sample_points(scene: Scene, shape, box: Bounds | None, region: Bounds | None, options: CheckOptions) -> np.ndarray:
    """The points classified: a quarter uniform over the union of the solid's and the
    shape's boxes (grown by 1 %), a quarter uniform in ``region`` (the whole domain again when
    there is none), half near the primitives' surfaces."""
    domain = _union(solid_bounds(scene, box), shape_bounds(shape))
    if domain is None:  # both empty
        return np.zeros((0, 3))
    lo, hi = domain
    margin = 0.01 * (hi - lo) + 1e-9 * max(1.0, float(np.abs(np.concatenate(domain)).max()))
    lo, hi = lo - margin, hi + margin
    rng = np.random.default_rng(options.seed + 1)
    n = options.sample_points
    quarter = n // 4
    rlo, rhi = region if region is not None else (lo, hi)
    return np.concatenate(
        [
            rng.uniform(lo, hi, (quarter, 3)),
            rng.uniform(rlo, rhi, (quarter, 3)),
            near_surface_points(scene, n - 2 * quarter, box, (lo, hi), options, rng, region),
        ]
    )


def check(scene: Scene, shape, box=None, options: CheckOptions = CheckOptions()) -> RoundTrip:
    """Compare the read-back ``shape`` with ``scene`` (module docstring).

    Parameters
    ----------
    scene : Scene
        The truth, through :mod:`csgcheck.scenes.inside`.
    shape : TopoDS_Shape
        What OpenCASCADE read back from the STEP file.
    box : brep.Bounds or (lo, hi), optional
        The box every half-space was clipped to (needed when the scene has one).
    options : CheckOptions
        Sample sizes and confidence.
    """
    box = _as_bounds(box)
    tol = shape_tolerance(shape)
    magnitude = max(scene_extent(scene)[1], float(np.abs(np.concatenate(box)).max()) if box is not None else 0.0)
    frame = Frame.of(scene)
    allowed = max(tol, frame.confusion, STEP_ROUNDING * magnitude)
    region = finite_region(scene)
    volumes = [_volume_check(scene, shape, box, options, allowed, None)]
    if region is not None:
        volumes.append(_volume_check(scene, shape, box, options, allowed, region))

    pts = sample_points(scene, shape, box, region, options)
    truth_in = inside_solid(scene, pts, box)
    differ = truth_in != classify(shape, pts, tol, frame)
    close = surface_distance_min(scene, pts, box) <= allowed
    bad = differ & ~close
    examples = tuple((*map(float, pts[i]), bool(truth_in[i])) for i in np.flatnonzero(bad)[:5])
    return RoundTrip(
        tuple(volumes),
        len(pts),
        int(bad.sum()),
        int((differ & close).sum()),
        allowed,
        tol,
        examples,
        smallest_primitive(scene),
    )


def round_trip(scene: Scene, brep, options: CheckOptions = CheckOptions()) -> RoundTrip:
    """Write ``brep`` (``brep.build(scene)``) to STEP, read it back and :func:`check` it."""
    from csgcheck.translators import step

    shape = step.read_bytes(step.to_bytes(brep, scene.name))
    return check(scene, shape, getattr(brep, "bounds", None), options)
