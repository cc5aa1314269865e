"""POV-Ray 3.7's documented behaviour where it differs from the thesis's exact reading, as
predictors (``csgcheck/harness/renderers/predictor.py``) its adapter (``povray.py``) carries.

Sources (POV-Ray tag v3.7.0.10):

- POV-Ray ``MAX_DISTANCE 1.0e7`` (source/backend/configbackend.h:168) drops sphere hits
  beyond it along the world ray (source/backend/shape/spheres.cpp:144, 155), plane hits
  likewise (planes.cpp:164), polygon hits too (polygon.cpp, Polygon::Intersect), and
  cone and cylinder hits beyond it in the object space of the unit shape (cones.cpp:
  157-283: the world limit along a unit ray d is 1e7 / |M^-1 d|, M^-1 scaling by
  1/radius across the axis and 1/height along it).
  Boxes have no such limit (boxes.cpp:193, ``BOUND_HUGE`` 2e10).
- POV-Ray's sphere test keeps a hit only where r^2 - b^2 > 1e-10 (spheres.cpp:221): the
  pixels whose ray passes a sphere closer to its rim than that are predicted exactly (a
  sphere a few 1e-5 across loses a visible rim).
- POV-Ray ignores every hit nearer than ``MIN_ISECT_DEPTH 1.0e-4`` (configbackend.h:170,
  render/trace.cpp:353-354), and a shadow feeler's blocker counts only between
  ``SHADOW_TOLERANCE 1.0e-3`` of the point and of the light (render/trace.cpp:66,
  1972-1975): absolute lengths, so a scene of a few units loses its contact shadows. The
  primary rays' part is predicted here from the reference's depth; the rest (shadows,
  reflected rays) by re-rendering the reference with those tolerances
  (``pov_tolerances``), here (:class:`Tolerances`): the region where they change its picture
  is the prediction, and a flag there is explained only where that render agrees with
  POV-Ray.
- Seen from inside a solid, POV-Ray shades by two rules the thesis's reading does not
  share: every surface normal is turned towards the ray that meets it (source/backend/
  render/trace.cpp:464-467; the reading keeps normals outward, a difference's right
  operand's inward), and a shadow feeler is blocked only by a surface it crosses
  (trace.cpp:1969-1975: an intersection between the point and the lamp; the reading blocks
  it by any solid it runs through, a span overlapping it). They differ only for rays that
  run inside a solid, which needs the eye inside a top-level solid (a PLANE's half-space is
  the usual one): no ray from outside every solid reaches a point inside one without
  meeting its surface first. The region is then every pixel showing a surface
  (``inside_solid_region``), and a flag there is explained only where the reference
  re-rendered with POV-Ray's two rules (``pov_inside``) agrees with POV-Ray
  (:class:`InsideSolid`).
- The translation cannot express the thesis's specular cut at N.H <= 0.6 (POV-Ray's
  ``specular`` finish has none: its documented deviation, ``csgcheck/translators/pov.py``):
  :class:`SpecularCut` explains it where the cut is predicted to matter and the reference
  at ``--specular blinn`` agrees with POV-Ray.
- POV-Ray's tolerances are absolute lengths, the reference's relative: for a scene far
  from unit size its render of the same scene scaled to unit size shows what they cost
  (:class:`AbsoluteSize`).
"""

from __future__ import annotations

import dataclasses
import math
from enum import Enum

import numpy as np

from csgcheck.harness.judge import diagnose
from csgcheck.harness.judge.flags import Diagnosis
from csgcheck.harness.judge.limits import Prediction, solids_around_eye
from csgcheck.harness.renderers.predictor import (
    CoincidentShadowRays,
    ColourCase,
    Explanation,
    Judged,
    Predictor,
    differ,
    direct,
)
from csgcheck.reference_renderer.program import POV_SHADOW_TOLERANCE
from csgcheck.scenes import Camera, Scene, transform
from csgcheck.scenes.geometry import scene_extent
from csgcheck.scenes.ids import LAMP
from csgcheck.scenes.request import Specular

#: POV-Ray's MAX_DISTANCE (source/backend/configbackend.h:168).
POV_MAX_DISTANCE = 1.0e7
#: POV-Ray's MIN_ISECT_DEPTH (source/backend/configbackend.h:170): hits nearer are ignored.
POV_MIN_HIT = 1.0e-4
#: POV-Ray's sphere test keeps a hit only where the half chord squared, r^2 - b^2 for a ray
#: passing at distance b from the centre, exceeds EPSILON (spheres.cpp:221, configbackend.h:140):
#: an absolute area, so a sphere a few 1e-5 across loses a rim of its silhouette.
POV_SPHERE_EPSILON = 1.0e-10
#: POV-Ray intersects in double (DBL, source/backend/frame.h); its float32 bounding boxes
#: (frame.h:725, BBOX_VAL) only cull, so a surface is placed to a few ulps of a double:
#: measured, the nudge of 1e-4 of the scene's size (5.8e-9 of the coordinates) resolves every
#: coincidence of thesis scene 1 moved by 1e7.
RELATIVE_PRECISION = 2.0**-50
#: Scenes whose size lies outside these bounds are far from the lengths POV-Ray's absolute
#: tolerances are set for (MIN_ISECT_DEPTH 1e-4, SHADOW_TOLERANCE 1e-3, DEPTH_TOLERANCE 1e-6
#: of its shape tests, MAX_DISTANCE 1e7: configbackend.h, trace.cpp, the shapes' .cpp files).
POV_SIZE_RANGE = (0.1, 1e3)
#: The renderer these predictions are for (the adapter's name).
NAME = "pov"


class PovLimit(Enum):
    """A documented numeric limit of POV-Ray."""

    POV_MAX_DISTANCE = "POV-Ray's maximum distance"
    POV_TOLERANCES = "POV-Ray's absolute tolerances"
    POV_MIN_HIT = "POV-Ray's minimum hit distance"
    POV_SPHERE_EPSILON = "POV-Ray's sphere grazing cut"
    POV_POLYGON_DEGENERATE = "POV-Ray's degenerate-polygon test"
    POV_INSIDE_SOLID = "POV-Ray's shading inside a solid"


#: Where each limit is documented.
SOURCES = {
    PovLimit.POV_MAX_DISTANCE: "POV-Ray source/backend/configbackend.h:168 (MAX_DISTANCE 1e7), shape/spheres.cpp:144",
    PovLimit.POV_TOLERANCES: "POV-Ray source/backend/render/trace.cpp:66, 1972-1975 (SHADOW_TOLERANCE 1e-3), "
    "configbackend.h:170 (MIN_ISECT_DEPTH 1e-4), configbackend.h:168 (MAX_DISTANCE 1e7 on reflected rays)",
    PovLimit.POV_MIN_HIT: "POV-Ray source/backend/configbackend.h:170 (MIN_ISECT_DEPTH 1e-4), render/trace.cpp:353",
    PovLimit.POV_SPHERE_EPSILON: "POV-Ray source/backend/shape/spheres.cpp:221 (t_Half_Chord_Squared > EPSILON 1e-10)",
    PovLimit.POV_POLYGON_DEGENERATE: "POV-Ray source/backend/shape/polygon.cpp Polygon::Compute_Polygon "
    "(|u|^2, |u x v|^2 > EPSILON 1e-10, frame.h; |d| <= ZERO_TOLERANCE 1e-10; else DEGENERATE_FLAG, never intersected)",
    PovLimit.POV_INSIDE_SOLID: "POV-Ray source/backend/render/trace.cpp:464-467 (if dot(rawnormal, ray.Direction) > 0, "
    "rawnormal = -rawnormal), 1969-1975 (a feeler is blocked by an intersection found before the lamp)",
}


def _prediction(
    limit: PovLimit, mask: np.ndarray, evidence: str, renderer: str = NAME, emulated: bool = False
) -> Prediction:
    return Prediction(limit, renderer, mask, evidence, SOURCES[limit], emulated)


def _pov_reach(p, d: np.ndarray) -> np.ndarray:
    """How far along unit rays ``d`` (N, 3) POV-Ray still reports hits on primitive ``p``
    (inf: no limit). Cones and cylinders test MAX_DISTANCE in the object space of the unit
    shape (radius and height 1), where the ray's parameter is t |M^-1 d| (cones.cpp:157-283)."""
    if p.kind in ("SPHERE", "GROUND", "PLANE", "POLYGON"):  # polygon.cpp, Polygon::Intersect
        return np.full(len(d), POV_MAX_DISTANCE)
    if p.kind in ("CONE", "CYLINDER"):
        from csgcheck.scenes.geometry import axial_frame

        w = axial_frame(p)[3]
        along = d @ w
        across = np.sqrt(np.maximum(1.0 - along**2, 0.0))
        return POV_MAX_DISTANCE / np.hypot(along / p.height, across / p.radius)
    return np.full(len(d), math.inf)


def _sphere_rims(scene: Scene, d: np.ndarray) -> np.ndarray:
    """Pixels whose ray (through the pixel centre, as POV-Ray's) passes a sphere at a
    distance b from its centre with 0 <= r^2 - b^2 <= POV_SPHERE_EPSILON: POV-Ray misses
    the sphere there, whatever lies in front of or behind it."""
    cam_eye = np.array(Camera.from_scene(scene, d.shape[1::-1]).eye)
    rim = np.zeros(d.shape[:2], bool)
    for p in scene.primitives:
        if p.kind != "SPHERE" or p.radius**2 > 1e6 * POV_SPHERE_EPSILON:
            continue  # a rim below a millionth of the radius squared is far below a pixel
        oc = np.array(p.loc) - cam_eye
        along = d @ oc
        b2 = np.maximum(oc @ oc - along**2, 0.0)
        chord2 = p.radius**2 - b2
        hit = (chord2 >= 0) & (chord2 <= POV_SPHERE_EPSILON) & (along > 0)
        rim |= hit
    return rim


#: POV-Ray's absolute tolerances of its polygon set-up (polygon.cpp Compute_Polygon): squared
#: lengths at or below EPSILON (frame.h) count as zero, and a vertex farther than
#: ZERO_TOLERANCE from the plane of the first three makes the polygon non-coplanar.
POV_EPSILON = 1.0e-10
POV_POLYGON_ZERO_TOLERANCE = 1.0e-10


def pov_polygon_degenerate(vertices) -> bool:
    """Whether POV-Ray flags the polygon of ``vertices`` (the translation closes it by
    repeating the first) degenerate and never intersects it: Compute_Polygon's search for
    an edge u with |u|^2 > EPSILON and a vertex v with |v|^2 > EPSILON and |u x v|^2 >
    EPSILON from the first vertex, then every vertex within ZERO_TOLERANCE of that plane.
    These are absolute: a polygon under about 3e-3 units across is dropped (found by
    fuzzing: a polygon of a scene scaled by 1e-6)."""
    pts = np.array([*vertices, vertices[0]], float)
    o, n = pts[0], len(pts)
    i = 1
    while i < n and np.sum((pts[i] - o) ** 2) <= POV_EPSILON:
        i += 1
    if i == n:
        return True
    u = pts[i] - o
    for j in range(i + 1, n):
        v = pts[j] - o
        w = np.cross(u, v)
        if np.sum(v**2) > POV_EPSILON and np.sum(w**2) > POV_EPSILON:
            break
    else:
        return True
    w = w / np.linalg.norm(w)
    return bool(np.any(np.abs((pts - o) @ w) > POV_POLYGON_ZERO_TOLERANCE))


def regions(scene: Scene, ref, size=None) -> list[Prediction]:
    """POV-Ray's predicted regions for the ID comparison: visible hits beyond the reach of
    their primitive's intersection code, nearer than its minimum hit distance, or on the
    rim its sphere test drops."""
    visible = ref.ids >= 0
    d = Camera.from_scene(scene, size or ref.ids.shape[::-1]).ray_directions()
    limit = np.full(ref.ids.shape, math.inf)
    for i in np.unique(ref.ids[visible]).tolist():
        at = ref.ids == i
        limit[at] = _pov_reach(scene.primitives[i], d[at])
    far = visible & (ref.depth > limit)
    far |= (ref.ids == LAMP) & (ref.depth > POV_MAX_DISTANCE)  # a lamp's looks_like sphere
    out = []
    if far.any():
        t = ref.depth[far]
        evidence = (
            f"the reference's t is {t.min():.3g} to {t.max():.3g} at these pixels, beyond POV-Ray's "
            f"MAX_DISTANCE {POV_MAX_DISTANCE:g}"
        )
        out.append(_prediction(PovLimit.POV_MAX_DISTANCE, far, evidence))
    rim = _sphere_rims(scene, d)
    if rim.any():
        out.append(
            _prediction(
                PovLimit.POV_SPHERE_EPSILON,
                rim,
                f"these pixels' rays pass a sphere with r^2 - b^2 <= {POV_SPHERE_EPSILON:g} (its radius is "
                f"{min(p.radius for p in scene.primitives if p.kind == 'SPHERE'):.3g} or more): POV-Ray drops the hit",
            )
        )
    dropped = [i for i, p in enumerate(scene.primitives) if p.kind == "POLYGON" and pov_polygon_degenerate(p.vertices)]
    shown = np.isin(ref.ids, dropped) if dropped else np.zeros_like(visible)
    if shown.any():
        names = ", ".join(scene.primitives[i].name for i in dropped)
        evidence = (
            f"POV-Ray flags {names} degenerate (its edges' squared lengths or cross products are at most "
            f"{POV_EPSILON:g}, or a vertex lies more than {POV_POLYGON_ZERO_TOLERANCE:g} off its plane) and never "
            "draws it"
        )
        out.append(_prediction(PovLimit.POV_POLYGON_DEGENERATE, shown, evidence))
    near = visible & (ref.depth < POV_MIN_HIT)
    if near.any():
        t = ref.depth[near]
        evidence = f"the reference's t is {t.min():.3g} to {t.max():.3g} here, nearer than POV-Ray's MIN_ISECT_DEPTH"
        out.append(_prediction(PovLimit.POV_MIN_HIT, near, evidence))
    return out


def inside_solid_region(scene: Scene, ref, size=None) -> tuple[np.ndarray, list[str]]:
    """Where POV-Ray shades rays that run inside a solid: every pixel showing a surface
    when the eye lies inside a top-level solid (no surface lies between the eye and the
    first hit, so every ray starts inside it), none otherwise; and the names of the
    primitives of the solids that contain the eye."""
    names = solids_around_eye(scene)
    return (ref.ids >= 0) & bool(names), names


class DocumentedRegions(Predictor):
    """The pixels POV-Ray must draw otherwise, from the reference's AOVs (:func:`regions`)."""

    def regions(self, cmp: Judged, name: str) -> list[Prediction]:
        return [dataclasses.replace(p, renderer=name) for p in regions(cmp.scene, cmp.ref, cmp.size)]


#: The evidence of the specular cut at visible hits.
SPECULAR_CUT_DETAIL = (
    "the reference at --specular blinn agrees: the thesis's cut at N.H <= 0.6, "
    "which POV-Ray cannot express (the translation's documented deviation)"
)
#: The evidence of the thesis's cut at reflected hits.
REFLECTED_CUT_DETAIL = (
    "the reference at --specular blinn agrees, and with RDEPTH 1 its thesis and blinn renders agree here: "
    "the light the two specular models differ by comes by reflection, from the thesis's cut at N.H <= 0.6 at "
    "a reflected hit (the cut at visible hits is predicted from the AOVs; a reflected hit has none)"
)


class SpecularCut(Predictor):
    """The thesis's specular cut, which the translation cannot express: explained where the
    reference at ``--specular blinn`` agrees with POV-Ray and the cut is predicted to matter
    (``diagnose.specular_cut_region`` at visible hits; at reflected hits, where RDEPTH 1
    removes the difference). From here on the rest is compared with the reference at blinn
    (``ColourCase.base``): the other explanations and the term diagnosis see POV-Ray's
    specular model. A cut at another threshold is caught by the reference's own cut check
    (``csgcheck.harness.judge.compare``), which no explanation here touches."""

    def explain_colour(self, cmp: Judged, name: str, case: ColourCase) -> list[Explanation]:
        if not cmp.model.has("specular cut"):
            return []
        blinn = cmp.reference(specular=Specular.BLINN).colour
        case.base, case.changes = blinn, {"specular": Specular.BLINN}
        agree = case.rest & ~differ(blinn, case.colour)
        visible = agree & diagnose.specular_cut_region(cmp.scene, cmp.size, cmp.ref)
        return [
            Explanation(visible, Diagnosis.SPECULAR_CUT, SPECULAR_CUT_DETAIL),
            Explanation(_reflected_cut(cmp, agree & ~visible), Diagnosis.SPECULAR_CUT, REFLECTED_CUT_DETAIL),
        ]


def _reflected_cut(cmp: Judged, candidates: np.ndarray) -> np.ndarray:
    """The pixels of ``candidates`` (where the reference at blinn agrees with POV-Ray but the
    cut at the visible hit is not predicted) whose thesis-versus-blinn difference vanishes
    without reflection: the cut acts at a reflected hit. A cut at the wrong threshold still
    shows at visible hits (the reference's cut check)."""
    scene = cmp.scene
    if scene.environment.rdepth <= 1 or not candidates.any():
        return np.zeros_like(candidates)
    one = direct(scene)
    thesis = cmp.reference(scene=one, aovs=False).colour
    blinn = cmp.reference(scene=one, specular=Specular.BLINN, aovs=False).colour
    return candidates & ~differ(thesis, blinn)


class InsideSolid(Predictor):
    """POV-Ray's shading inside a solid: with the eye inside one (:func:`inside_solid_region`),
    explained where the reference at blinn re-rendered with POV-Ray's two rules
    (``pov_inside``) agrees with POV-Ray."""

    def explain_colour(self, cmp: Judged, name: str, case: ColourCase) -> list[Explanation]:
        region, names = inside_solid_region(cmp.scene, cmp.ref, cmp.size)
        if not (case.rest & region).any():
            return []
        cmp.predictions.append(
            _prediction(
                PovLimit.POV_INSIDE_SOLID,
                region,
                f"the eye lies inside the solid of {', '.join(names)}: the {int(region.sum())} pixels showing a "
                "surface are reached by rays inside it",
                name,
                emulated=True,
            )
        )
        emulated = cmp.reference(specular=Specular.BLINN, aovs=False, pov_inside=True).colour
        detail = (
            "the reference with POV-Ray's rules inside a solid (normals turned towards the ray, a feeler blocked "
            f"only by a surface it crosses) agrees: the eye is inside the solid of {', '.join(names)}, where the "
            "thesis's reading keeps normals outward and lets a solid block a feeler that runs inside it "
            f"({SOURCES[PovLimit.POV_INSIDE_SOLID]})"
        )
        return [Explanation(case.rest & region & ~differ(emulated, case.colour), Diagnosis.POV_INSIDE_SOLID, detail)]


class DroppedPolygons(Predictor):
    """POV-Ray's leaving out its degenerate polygons beyond their own pixels (their shadows
    and reflections: :func:`pov_polygon_degenerate`, polygon.cpp Compute_Polygon): explained
    where the reference at blinn without those polygons changes and agrees with POV-Ray."""

    def explain_colour(self, cmp: Judged, name: str, case: ColourCase) -> list[Explanation]:
        scene = cmp.scene
        names = {p.name for p in scene.primitives if p.kind == "POLYGON" and pov_polygon_degenerate(p.vertices)}
        in_csg = {n for line in scene.csg for n in (line.left, line.right)}
        if not names or names & in_csg or not case.rest.any():
            return []
        without = dataclasses.replace(scene, primitives=tuple(p for p in scene.primitives if p.name not in names))
        emulated = cmp.reference(scene=without, specular=Specular.BLINN, aovs=False).colour
        blinn = cmp.reference(specular=Specular.BLINN).colour
        region = differ(emulated, blinn) & (cmp.ref.ids >= 0)
        detail = (
            f"the reference without {', '.join(sorted(names))}, which POV-Ray calls degenerate and never draws, "
            f"agrees: their shadows and reflections are missing too ({SOURCES[PovLimit.POV_POLYGON_DEGENERATE]})"
        )
        mask = case.rest & region & ~differ(emulated, case.colour)
        return [Explanation(mask, Diagnosis.POV_DROPPED_POLYGON, detail)]


class Tolerances(Predictor):
    """POV-Ray's absolute shadow and minimum-hit tolerances: where the reference at blinn,
    re-rendered with them, changes and agrees with POV-Ray. The pixels where the tolerances
    change the picture are recorded as a prediction (an explanation must match one: a fault
    there still differs from POV-Ray). With the eye inside a solid both renders follow
    POV-Ray's rules there too (found by fuzzing: a scene 1e-4 across seen from inside a
    PLANE needed both)."""

    def explain_colour(self, cmp: Judged, name: str, case: ColourCase) -> list[Explanation]:
        if not case.rest.any():
            return []
        ref, scene = cmp.ref, cmp.scene
        inside = bool(solids_around_eye(scene))
        emulated = cmp.reference(specular=Specular.BLINN, aovs=False, pov_tolerances=True, pov_inside=inside).colour
        blinn = cmp.reference(specular=Specular.BLINN, **({"aovs": False, "pov_inside": True} if inside else {})).colour
        region = differ(emulated, blinn) & (ref.ids >= 0)
        if not region.any():
            return []
        size = scene_extent(scene)[0]
        cmp.predictions.append(
            _prediction(
                PovLimit.POV_TOLERANCES,
                region,
                f"the reference with POV-Ray's tolerances ({POV_SHADOW_TOLERANCE:g} for shadow feelers, "
                f"{POV_MIN_HIT:g} for any hit, {POV_SHADOW_TOLERANCE / size:.2g} of this scene's size; "
                f"{POV_MAX_DISTANCE:g} for reflected rays) changes {int(region.sum())} pixels",
                name,
                emulated=True,
            )
        )
        detail = (
            "the reference with POV-Ray's absolute tolerances agrees (a blocker within "
            f"{POV_SHADOW_TOLERANCE:g} of the point or the lamp casts no shadow, no hit nearer than "
            f"{POV_MIN_HIT:g}, no sphere, plane or polygon hit farther than {POV_MAX_DISTANCE:g} along any ray; "
            f"{SOURCES[PovLimit.POV_TOLERANCES]}): this scene is {size:.3g} across, "
            f"seen from up to {float(ref.depth.max()):.3g}"
        )
        mask = case.rest & region & ~differ(emulated, case.colour)
        return [Explanation(mask, Diagnosis.POV_TOLERANCES, detail)]


class AbsoluteSize(Predictor):
    """POV-Ray's absolute lengths: for a scene far from unit size (:data:`POV_SIZE_RANGE`),
    POV-Ray's render of the same scene scaled to unit size, eye and lamps with it, agrees
    with the reference (at blinn, for colour) there. The reference does not depend on the
    scale (its tolerances are relative: the metamorphic check "scale scene and eye"), so a
    fault of it stays where it was; POV-Ray's documented absolute tolerances are what the
    scale changes (found by fuzzing: 14 of 20 open POV-Ray findings of scenes 1e-4 across
    agreed once scaled, beyond what the tolerances emulated by :class:`Tolerances` cover).
    With the eye inside a solid the reference follows POV-Ray's rules there
    (``pov_inside``), which the scale does not change."""

    def explain_ids(self, cmp: Judged, name: str, rest: np.ndarray) -> list[Explanation]:
        return self._explain(cmp, name, rest, None)

    def explain_colour(self, cmp: Judged, name: str, case: ColourCase) -> list[Explanation]:
        blinn = cmp.reference(specular=Specular.BLINN).colour
        if solids_around_eye(cmp.scene):  # POV-Ray's rules inside a solid hold at any scale
            blinn = cmp.reference(specular=Specular.BLINN, aovs=False, pov_inside=True).colour
        return self._explain(cmp, name, case.rest, blinn)

    @staticmethod
    def _explain(cmp: Judged, name: str, rest: np.ndarray, blinn: np.ndarray | None) -> list[Explanation]:
        size = scene_extent(cmp.scene)[0]
        if not rest.any() or POV_SIZE_RANGE[0] <= size <= POV_SIZE_RANGE[1]:
            return []
        out = cmp.render(name, scene=transform.similarity(cmp.scene, 1.0 / size))
        if not out.ok or out.colour is None:
            return []
        agree = rest & (out.ids == cmp.ref.ids)
        if blinn is not None:
            agree &= ~differ(blinn, out.colour)
        detail = (
            f"POV-Ray's render of this scene scaled by {1.0 / size:.3g} to unit size (eye and lamps with it) agrees "
            f"here: this scene, {size:.3g} across, is far from the lengths POV-Ray's absolute tolerances are set "
            "for (MIN_ISECT_DEPTH 1e-4, SHADOW_TOLERANCE 1e-3, DEPTH_TOLERANCE 1e-6, MAX_DISTANCE 1e7), and the "
            "reference does not depend on the scale"
        )
        return [Explanation(agree, Diagnosis.POV_ABSOLUTE_SIZE, detail)]


#: What POV-Ray's adapter carries, in the order the judge asks (the order the diagnoses were
#: found in: the specular cut first, as its blinn render is the base of the rest).
PREDICTORS: tuple[Predictor, ...] = (
    DocumentedRegions(),
    SpecularCut(),
    CoincidentShadowRays(),
    InsideSolid(),
    DroppedPolygons(),
    Tolerances(),
    AbsoluteSize(),
)
