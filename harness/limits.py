"""The other renderers' documented numeric limits as predicted regions (issue 10).

Each limit of POV-Ray 3.7 or OpenSCAD 2021.01 that makes a correct scene render
differently is computed, before comparing, from the scene and the reference's AOVs,
as the silhouette band is: the pixels where that tool *must* differ from an exact
renderer. A disagreement there is predicted, not flagged, and the report shows the
share of the picture under each prediction with the number that proves it (the
reference's ray parameter beyond the cut-off, the coordinates' magnitude against the
tool's precision). A prediction covers only what its cause requires: a test checks the
far-distance region against the pixels whose reference t exceeds the cut-off.

Sources (POV-Ray tag v3.7.0.10, OpenSCAD tag openscad-2021.01):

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
  (``pov_tolerances``), in ``harness.compare``: the region where they change its picture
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
  (``harness.compare``).
- OpenSCAD's preview draws the CSG model with OpenCSG (1.5.0 here, Debian libopencsg1,
  which OpenSCAD 2021.01 links), whose image-based algorithms render wrongly when the camera
  is inside the CSG model: "rendering errors usually happen if the camera is inside of the
  geometry" (OpenCSG doc/news.html, 18-Jan-2025, the 1.7.0 release that improved it;
  doc/index.html, "My camera is inside of the CSG model", and inside of subtracted
  primitives). OpenCSG draws the normalised tree's primitives one by one, so with the eye
  inside any primitive the whole preview is predicted (a blank one included).
- OpenSCAD's preview projects with ``gluPerspective(fov, aspect, 0.1 dist, 100 dist)``
  (src/GLView.cc:93): what lies nearer than 0.1 dist or farther than 100 dist along the
  view axis is clipped. Where a surface crosses the far plane, the clipped edge is
  rasterised at window positions of a limited precision: OpenGL requires at least 4
  subpixel bits (``SUBPIXEL_BITS``, minimum 4 among the OpenGL 2.1 specification's
  implementation-dependent values), so a pixel whose centre lies within 1/16 px of that
  edge may fall on either side of it (found by
  fuzzing: a ground whose hits on the horizon row lay 0.0003 px inside the far plane's
  edge, at eye depth 8211 against 8235, shown as background).
- OpenSCAD hands the geometry to OpenGL, whose fixed-function pipeline transforms it in
  float32 (src/renderer.cc:137-169, ``glVertex3d`` into Mesa): a vertex at coordinate
  magnitude M moves by up to about M 2^-22 once the eye is subtracted, so edges move by
  that many pixels (measured: a model moved by 1e7 with the camera changed 28 % of a
  200x200 preview).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from enum import Enum

import numpy as np
from scipy import ndimage

from scenes import Camera, Scene

#: POV-Ray's MAX_DISTANCE (source/backend/configbackend.h:168).
POV_MAX_DISTANCE = 1.0e7
#: POV-Ray's MIN_ISECT_DEPTH (source/backend/configbackend.h:170): hits nearer are ignored.
POV_MIN_HIT = 1.0e-4
#: POV-Ray's sphere test keeps a hit only where the half chord squared, r^2 - b^2 for a ray
#: passing at distance b from the centre, exceeds EPSILON (spheres.cpp:221, configbackend.h:140):
#: an absolute area, so a sphere a few 1e-5 across loses a rim of its silhouette.
POV_SPHERE_EPSILON = 1.0e-10
#: OpenSCAD's near and far clipping planes, as multiples of the view distance (GLView.cc:93).
SCAD_NEAR, SCAD_FAR = 0.1, 100.0
#: Relative error of a float32 vertex after the eye is subtracted (a few ulps of 2^-24).
FLOAT32_ERROR = 2.0**-22


class Limit(Enum):
    """A documented numeric limit of another renderer."""

    POV_MAX_DISTANCE = "POV-Ray's maximum distance"
    POV_TOLERANCES = "POV-Ray's absolute tolerances"
    POV_MIN_HIT = "POV-Ray's minimum hit distance"
    POV_SPHERE_EPSILON = "POV-Ray's sphere grazing cut"
    POV_POLYGON_DEGENERATE = "POV-Ray's degenerate-polygon test"
    POV_INSIDE_SOLID = "POV-Ray's shading inside a solid"
    SCAD_NEAR_CLIP = "OpenSCAD's near clipping plane"
    SCAD_FAR_CLIP = "OpenSCAD's far clipping plane"
    SCAD_FLOAT32 = "OpenSCAD's float32 geometry"
    SCAD_EYE_INSIDE = "OpenCSG with the camera inside"


#: Where each limit is documented.
SOURCES = {
    Limit.POV_MAX_DISTANCE: "POV-Ray source/backend/configbackend.h:168 (MAX_DISTANCE 1e7), shape/spheres.cpp:144",
    Limit.POV_TOLERANCES: "POV-Ray source/backend/render/trace.cpp:66, 1972-1975 (SHADOW_TOLERANCE 1e-3), "
    "configbackend.h:170 (MIN_ISECT_DEPTH 1e-4), configbackend.h:168 (MAX_DISTANCE 1e7 on reflected rays)",
    Limit.POV_MIN_HIT: "POV-Ray source/backend/configbackend.h:170 (MIN_ISECT_DEPTH 1e-4), render/trace.cpp:353",
    Limit.POV_SPHERE_EPSILON: "POV-Ray source/backend/shape/spheres.cpp:221 (t_Half_Chord_Squared > EPSILON 1e-10)",
    Limit.POV_POLYGON_DEGENERATE: "POV-Ray source/backend/shape/polygon.cpp Polygon::Compute_Polygon "
    "(|u|^2, |u x v|^2 > EPSILON 1e-10, frame.h; |d| <= ZERO_TOLERANCE 1e-10; else DEGENERATE_FLAG, never intersected)",
    Limit.POV_INSIDE_SOLID: "POV-Ray source/backend/render/trace.cpp:464-467 (if dot(rawnormal, ray.Direction) > 0, "
    "rawnormal = -rawnormal), 1969-1975 (a feeler is blocked by an intersection found before the lamp)",
    Limit.SCAD_NEAR_CLIP: "OpenSCAD src/GLView.cc:93 (gluPerspective near = 0.1 dist)",
    Limit.SCAD_FAR_CLIP: "OpenSCAD src/GLView.cc:93 (gluPerspective far = 100 dist)",
    Limit.SCAD_FLOAT32: "OpenSCAD src/renderer.cc:137-169 (vertices to OpenGL, transformed in float32)",
    Limit.SCAD_EYE_INSIDE: "OpenCSG doc/news.html (18-Jan-2025: rendering errors usually happen if the camera is "
    "inside "
    "of the geometry; improved in 1.7.0), doc/index.html (camera inside of the CSG model); libopencsg1 1.5.0 here",
}


@dataclass
class Prediction:
    """Pixels where a renderer must differ from an exact one, and why."""

    limit: Limit
    renderer: str
    mask: np.ndarray = field(repr=False)
    evidence: str

    @property
    def share(self) -> float:
        return float(self.mask.mean())

    def to_json(self) -> dict[str, object]:
        return {
            "limit": self.limit.name,
            "renderer": self.renderer,
            "pixels": int(self.mask.sum()),
            "share": self.share,
            "evidence": self.evidence,
            "source": SOURCES[self.limit],
        }


def _pov_reach(p, d: np.ndarray) -> np.ndarray:
    """How far along unit rays ``d`` (N, 3) POV-Ray still reports hits on primitive ``p``
    (inf: no limit). Cones and cylinders test MAX_DISTANCE in the object space of the unit
    shape (radius and height 1), where the ray's parameter is t |M^-1 d| (cones.cpp:157-283)."""
    if p.kind in ("SPHERE", "GROUND", "PLANE", "POLYGON"):  # polygon.cpp, Polygon::Intersect
        return np.full(len(d), POV_MAX_DISTANCE)
    if p.kind in ("CONE", "CYLINDER"):
        from scenes.geometry import axial_frame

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


def povray(scene: Scene, ref, size=None) -> list[Prediction]:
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
    far |= (ref.ids == -2) & (ref.depth > POV_MAX_DISTANCE)  # a lamp's looks_like sphere
    out = []
    if far.any():
        t = ref.depth[far]
        evidence = (
            f"the reference's t is {t.min():.3g} to {t.max():.3g} at these pixels, beyond POV-Ray's "
            f"MAX_DISTANCE {POV_MAX_DISTANCE:g}"
        )
        out.append(Prediction(Limit.POV_MAX_DISTANCE, "pov", far, evidence))
    rim = _sphere_rims(scene, d)
    if rim.any():
        out.append(
            Prediction(
                Limit.POV_SPHERE_EPSILON,
                "pov",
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
        out.append(Prediction(Limit.POV_POLYGON_DEGENERATE, "pov", shown, evidence))
    near = visible & (ref.depth < POV_MIN_HIT)
    if near.any():
        t = ref.depth[near]
        evidence = f"the reference's t is {t.min():.3g} to {t.max():.3g} here, nearer than POV-Ray's MIN_ISECT_DEPTH"
        out.append(Prediction(Limit.POV_MIN_HIT, "pov", near, evidence))
    return out


def inside_solid_region(scene: Scene, ref, size=None) -> tuple[np.ndarray, list[str]]:
    """Where POV-Ray shades rays that run inside a solid: every pixel showing a surface
    when the eye lies inside a top-level solid (no surface lies between the eye and the
    first hit, so every ray starts inside it), none otherwise; and the names of the
    primitives of the solids that contain the eye."""
    names = solids_around_eye(scene)
    return (ref.ids >= 0) & bool(names), names


def primitives_around_eye(scene: Scene) -> list[str]:
    """The names of the primitives whose solid contains the eye (OpenCSG renders the
    normalised CSG tree's primitives one by one, so any of them counts, a subtracted one
    the most: OpenCSG doc/index.html, camera inside of subtracted primitives)."""
    from scenes.inside import inside_primitive

    eye = np.array([scene.observer.obspos], float)
    return [p.name for p in scene.primitives if inside_primitive(p, eye)[0]]


def contains_eye(scene: Scene, tree) -> bool:
    """Whether the solid ``tree`` (a ``csg.Tree`` of ``scene``) contains the eye (``OBSPOS``)."""
    from scenes.inside import inside_tree

    return bool(inside_tree(scene, tree, np.array([scene.observer.obspos], float))[0])


def roots_around_eye(scene: Scene) -> list:
    """The top-level solids (``csg.forest``) that contain the eye."""
    from scenes import csg

    return [tree for tree in csg.forest(scene) if contains_eye(scene, tree)]


def solids_around_eye(scene: Scene) -> list[str]:
    """The names of the primitives of the top-level solids that contain the eye."""
    from scenes import csg

    return [scene.primitives[leaf.index].name for tree in roots_around_eye(scene) for leaf in csg.leaves(tree)]


def _eye_z(scene: Scene, size, ref) -> np.ndarray:
    """Distance of each visible hit along the view axis (OpenGL's eye-space depth)."""
    cam = Camera.from_scene(scene, size)
    d = cam.ray_directions()
    return ref.depth * (d @ np.array(cam.forward))


#: The window-position precision OpenGL guarantees (``GL_SUBPIXEL_BITS`` >= 4): 1/16 px.
GL_SUBPIXEL = 1.0 / 16


def near_far_edge(scene: Scene, size, ref, far: float) -> np.ndarray:
    """Visible pixels of flat surfaces (the ground, a PLANE, a POLYGON, a box's face) on the
    near side of the far plane within :data:`GL_SUBPIXEL` of where their surface crosses it:
    the ray through a point that far from the pixel centre, up, down, left or right, meets
    the surface's plane (the normal AOV at the hit) beyond ``far`` along the view axis. A
    curved surface's tangent plane would put every grazing silhouette there."""
    from scenes.model import Box, Ground, Plane, Polygon

    cam = Camera.from_scene(scene, size)
    eye, forward = np.array(cam.eye), np.array(cam.forward)
    centre = cam.ray_directions()
    flat = np.array([isinstance(p, (Box, Ground, Plane, Polygon)) for p in scene.primitives])
    shown = ref.ids >= 0
    visible = shown & flat[np.where(shown, ref.ids, 0)] & (ref.depth * (centre @ forward) <= far)
    out = np.zeros(ref.ids.shape, bool)
    if not visible.any():
        return out
    hit = eye + ref.depth[..., None].astype(float) * centre
    n = ref.normal.astype(float)
    reach = np.einsum("...i,...i->...", n, hit - eye)
    for dx, dy in ((GL_SUBPIXEL, 0.0), (-GL_SUBPIXEL, 0.0), (0.0, GL_SUBPIXEL), (0.0, -GL_SUBPIXEL)):
        d = cam.ray_directions((0.5 + dx, 0.5 + dy))
        facing = np.einsum("...i,...i->...", n, d)
        with np.errstate(divide="ignore", invalid="ignore"):
            z = np.where(facing * reach > 0, reach / facing, 0.0) * (d @ forward)
        out |= visible & (z > far)
    return out


def openscad(scene: Scene, size, ref, view_distance: float) -> list[Prediction]:
    """OpenSCAD's predicted regions for the ID comparison: hits clipped by the near or far
    plane, and edges within the float32 error of the geometry at the scene's coordinates."""
    out: list[Prediction] = []
    around = primitives_around_eye(scene)
    if around:
        out.append(
            Prediction(
                Limit.SCAD_EYE_INSIDE,
                "scad",
                np.ones(ref.ids.shape, bool),
                f"the eye lies inside {', '.join(around)}: OpenCSG 1.5.0 draws the preview wrongly with the camera "
                "inside the model's primitives",
            )
        )
    visible = ref.ids >= 0
    z = _eye_z(scene, size, ref)
    near, far = SCAD_NEAR * view_distance, SCAD_FAR * view_distance
    for limit, mask, what in (
        (Limit.SCAD_NEAR_CLIP, visible & (z < near), f"nearer than the near plane at {near:.4g}"),
        (Limit.SCAD_FAR_CLIP, visible & (z > far), f"beyond the far plane at {far:.4g}"),
        (
            Limit.SCAD_FAR_CLIP,
            near_far_edge(scene, size, ref, far),
            f"within {GL_SUBPIXEL:g} px of where the surface crosses the far plane at {far:.4g} "
            "(GL_SUBPIXEL_BITS >= 4)",
        ),
    ):
        if mask.any():
            zs = z[mask]
            out.append(
                Prediction(limit, "scad", mask, f"the reference's hits are {zs.min():.4g} to {zs.max():.4g} {what}")
            )
    px = float32_edge_error_px(scene, size, ref)
    if px > 0.5:
        from .flags import edge_band

        width = math.ceil(px) + 1  # at least 2
        band = ndimage.binary_dilation(edge_band(ref.ids), iterations=width - 1)
        magnitude = coordinate_magnitude(scene)
        out.append(
            Prediction(
                Limit.SCAD_FLOAT32,
                "scad",
                band,
                f"coordinates up to {magnitude:.3g} carry a float32 error of about "
                f"{magnitude * FLOAT32_ERROR:.3g}, {px:.2f} px at the nearest hit: edges within {width} px may move",
            )
        )
    return out


def coordinate_magnitude(scene: Scene) -> float:
    """Largest coordinate magnitude of the eye and the finite primitives."""
    from scenes.geometry import scene_extent

    return scene_extent(scene)[1]


def float32_edge_error_px(scene: Scene, size, ref) -> float:
    """How many pixels OpenSCAD's float32 geometry may move an edge at the scene's
    coordinates: the vertex error over the smallest pixel footprint among the hits."""
    visible = ref.ids >= 0
    if not visible.any():
        return 0.0
    cam = Camera.from_scene(scene, size)
    footprint = float(ref.depth[visible].min()) * cam.height / (cam.flength * size[1])
    return coordinate_magnitude(scene) * FLOAT32_ERROR / max(footprint, 1e-300)


#: Relative precision of each renderer's geometry at large coordinates: OpenSCAD's
#: preview transforms float32 vertices (FLOAT32_ERROR); the mesh is float32 vertices
#: (manifold3d to_mesh) cast by Embree in float32. POV-Ray intersects in double (DBL,
#: source/backend/frame.h); its float32 bounding boxes (frame.h:725, BBOX_VAL) only cull,
#: so a surface is placed to a few ulps of a double: measured, the nudge of 1e-4 of the
#: scene's size (5.8e-9 of the coordinates) resolves every coincidence of thesis scene 1
#: moved by 1e7.
PRECISION = {"scad": FLOAT32_ERROR, "pov": 2.0**-50, "mesh": 2.0**-23}


def precision_units(renderer: str, scene: Scene) -> float:
    """How far (scene units) renderer ``renderer`` may misplace a surface at this scene's
    coordinates: below this, it cannot say which of two surfaces comes first."""
    return PRECISION.get(renderer, 0.0) * coordinate_magnitude(scene)
