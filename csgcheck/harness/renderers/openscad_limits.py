"""OpenSCAD 2021.01's documented behaviour where its preview differs from an exact renderer,
as predictors (``csgcheck/harness/renderers/predictor.py``) its adapter (``openscad.py``) carries.

Sources (OpenSCAD tag openscad-2021.01):

- OpenSCAD's preview draws the CSG model with OpenCSG (1.5.0 here, Debian libopencsg1,
  which OpenSCAD 2021.01 links), whose image-based algorithms render wrongly when the camera
  is inside the CSG model: "rendering errors usually happen if the camera is inside of the
  geometry" (OpenCSG doc/news.html, 18-Jan-2025, the 1.7.0 release that improved it;
  doc/index.html, "My camera is inside of the CSG model", and inside of subtracted
  primitives). OpenCSG decides which fragments lie inside a primitive by counting its faces
  in front of them, and with the camera inside it the near plane has cut its front faces
  away, so that primitive's inside and outside may be misjudged along every ray. A pixel is
  predicted only where that can change the picture (:func:`eye_inside_rays`): where, at some
  point of its ray before the reference's hit, the CSG result differs with the primitive
  taken as all inside or all outside (issue 39: before, the whole frame was predicted, and
  a preview wrong on 14 % of a model's pixels read "agree"). A bounded intersection of PLANEs
  is one ``polyhedron()`` of the program (``csgcheck.translators.polyhedra``): the eye is
  inside it only when it is inside every one of its planes.
- OpenCSG draws an intersection of convex primitives (every primitive the translation writes)
  with the SCS algorithm (OpenCSG src/opencsgRender.cpp, chooseAlgorithm: SCS unless a
  primitive's convexity is 2 or more; OpenSCAD's PNG export sets no algorithm,
  src/export_png.cc), which keeps a pixel only where it counts one back face of every
  intersected primitive behind the furthest front face (src/renderSCS.cpp,
  renderIntersectedFront: "where #back faces behind furthest front face != #intersected
  shapes -> reset fragment"). A back face beyond OpenSCAD's far plane (below) is clipped, never
  counted, so the pixel is reset to nothing (issue 44: a frustum cylinder(h=10, r1=4.01, r2=4)
  is a CONE cut by a PLANE, the PLANE's slab 4018 across: along every ray of the model the
  slab's back face lay beyond the far plane, and OpenSCAD drew nothing; measured, the same
  cone cut by a cube 4018 x 4018 x 15 was drawn whole, by one 4018 x 4018 x 2015 not at all,
  by one 4018 x 4018 x 1000 in part). Predicted at the pixels whose visible point lies in an
  intersected primitive (one under ``*``, or the first operand of ``-``, an even number of
  times a subtrahend) whose exit along the ray (for a PLANE, its slab's) lies beyond the far
  plane (:func:`far_back_faces`).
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

import dataclasses
import math
from enum import Enum

import numpy as np
from scipy import ndimage

from csgcheck.harness.judge.limits import Prediction, coordinate_magnitude, eye_z, primitives_around_eye
from csgcheck.harness.judge.regions import edge_band
from csgcheck.harness.renderers.predictor import Judged, Predictor
from csgcheck.scenes import Camera, Scene

#: OpenSCAD's near and far clipping planes, as multiples of the view distance (GLView.cc:93).
SCAD_NEAR, SCAD_FAR = 0.1, 100.0
#: Relative error of a float32 vertex after the eye is subtracted (a few ulps of 2^-24): the
#: adapter's relative precision too.
FLOAT32_ERROR = 2.0**-22
#: The renderer these predictions are for (the adapter's name).
NAME = "scad"


class ScadLimit(Enum):
    """A documented numeric limit of OpenSCAD's preview."""

    SCAD_NEAR_CLIP = "OpenSCAD's near clipping plane"
    SCAD_FAR_CLIP = "OpenSCAD's far clipping plane"
    SCAD_FLOAT32 = "OpenSCAD's float32 geometry"
    SCAD_EYE_INSIDE = "OpenCSG with the camera inside"
    SCAD_FAR_BACK = "OpenCSG with a back face beyond the far plane"


#: Where each limit is documented.
SOURCES = {
    ScadLimit.SCAD_NEAR_CLIP: "OpenSCAD src/GLView.cc:93 (gluPerspective near = 0.1 dist)",
    ScadLimit.SCAD_FAR_CLIP: "OpenSCAD src/GLView.cc:93 (gluPerspective far = 100 dist)",
    ScadLimit.SCAD_FLOAT32: "OpenSCAD src/renderer.cc:137-169 (vertices to OpenGL, transformed in float32)",
    ScadLimit.SCAD_EYE_INSIDE: "OpenCSG doc/news.html (18-Jan-2025: rendering errors usually happen if the camera "
    "is inside of the geometry; improved in 1.7.0), doc/index.html (camera inside of the CSG model); libopencsg1 "
    "1.5.0 here",
    ScadLimit.SCAD_FAR_BACK: "OpenCSG src/renderSCS.cpp renderIntersectedFront (a pixel kept only where every "
    "intersected primitive's back face is counted behind the furthest front face) and src/opencsgRender.cpp "
    "chooseAlgorithm (SCS for convex primitives); OpenSCAD src/GLView.cc:93 (gluPerspective far = 100 dist)",
}


def _prediction(limit: ScadLimit, mask: np.ndarray, evidence: str) -> Prediction:
    return Prediction(limit, NAME, mask, evidence, SOURCES[limit])


#: The window-position precision OpenGL guarantees (``GL_SUBPIXEL_BITS`` >= 4): 1/16 px.
GL_SUBPIXEL = 1.0 / 16


def near_far_edge(scene: Scene, size, ref, far: float) -> np.ndarray:
    """Visible pixels of flat surfaces (the ground, a PLANE, a POLYGON, a box's face) on the
    near side of the far plane within :data:`GL_SUBPIXEL` of where their surface crosses it:
    the ray through a point that far from the pixel centre, up, down, left or right, meets
    the surface's plane (the normal AOV at the hit) beyond ``far`` along the view axis. A
    curved surface's tangent plane would put every grazing silhouette there."""
    from csgcheck.scenes.model import Box, Ground, Plane, Polygon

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


def solids_around_eye(scene: Scene, polys=()) -> list[str]:
    """The names of the solids OpenSCAD is given that contain the eye: the primitives
    (``limits.primitives_around_eye``) but for the PLANEs written as polyhedra (``polys``,
    ``csgcheck.translators.polyhedra.find``), and each of those polyhedra that contains it, by its
    CSG name."""
    from csgcheck.translators.polyhedra import polyhedron_planes

    written = {scene.primitives[i].name for i in polyhedron_planes(polys)}
    out = [name for name in primitives_around_eye(scene) if name not in written]
    return out + [
        f"{poly.name} (a polyhedron of {len(poly.faces)} PLANEs)" for poly in _polyhedra_around_eye(scene, polys)
    ]


def _polyhedra_around_eye(scene: Scene, polys) -> list:
    """The polyhedra of ``polys`` that contain the eye (inside every one of their planes)."""
    from csgcheck.translators.polyhedra import half_spaces

    eye = np.array(scene.observer.obspos, float)
    out = []
    for poly in polys:
        rows = half_spaces(scene, poly.planes)
        if not poly.empty and np.all(rows[:, :3] @ eye + rows[:, 3] <= 0.0):
            out.append(poly)
    return out


def eye_inside_indices(scene: Scene, polys=()) -> list[int]:
    """The primitives, by index, whose solid OpenSCAD is given contains the eye: the
    primitives (but the PLANEs written as polyhedra) and each PLANE of a polyhedron that
    contains it (:func:`solids_around_eye` names the same solids)."""
    from csgcheck.scenes.inside import inside_primitive
    from csgcheck.translators.polyhedra import polyhedron_planes

    eye = np.array([scene.observer.obspos], float)
    written = set(polyhedron_planes(polys))
    out = [i for i, p in enumerate(scene.primitives) if i not in written and inside_primitive(p, eye)[0]]
    for poly in _polyhedra_around_eye(scene, polys):
        out += sorted(polyhedron_planes([poly]))
    return out


def eye_inside_rays(scene: Scene, size, ref, around: list[int]) -> np.ndarray:
    """Pixels whose ray primitives ``around`` the eye can change as OpenCSG draws them: at
    some point of the ray from the eye up to just past the reference's hit (to infinity on
    background), the CSG result with one of them taken as all inside differs from the
    result with it all outside. The result is constant between the breakpoints where the
    ray crosses a primitive's boundary (``csgcheck.scenes.inside.ray_breakpoints``), so it
    is asked at their midpoints. A subtracted primitive around the eye so reaches only the
    rays through what it is subtracted from; a united one reaches every ray that leaves the
    rest of its solid (the whole frame, as OpenCSG may draw it)."""
    from csgcheck.scenes import csg

    h, w = ref.ids.shape
    cam = Camera.from_scene(scene, (w, h))
    eye = np.array(cam.eye, float)
    dirs = cam.ray_directions().reshape(-1, 3)
    end = np.where(ref.ids >= 0, ref.depth.astype(float), np.inf).reshape(-1)
    trees = [t for t in csg.forest(scene) if {leaf.index for leaf in csg.leaves(t)} & set(around)]
    used = sorted({leaf.index for t in trees for leaf in csg.leaves(t)})
    out = np.zeros(h * w, bool)
    for lo in range(0, h * w, EYE_CHUNK):
        rays = slice(lo, lo + EYE_CHUNK)
        out[rays] = _decided_on(scene, trees, used, around, eye, dirs[rays], end[rays])
    return out.reshape(h, w)


def _decided_on(scene: Scene, trees, used: list[int], around: list[int], eye, dirs, end) -> np.ndarray:
    """Per ray, whether one of ``around`` decides the result of ``trees`` at some midpoint
    between the breakpoints of the primitives ``used`` that begins before ``end``."""
    from csgcheck.scenes.inside import inside_primitive, ray_breakpoints

    cuts = np.concatenate([ray_breakpoints(scene.primitives[i], eye, dirs) for i in used], axis=1)
    cuts = np.sort(np.where(np.isfinite(cuts) & (cuts > 0), cuts, np.inf), axis=1)
    starts = np.concatenate([np.zeros((len(dirs), 1)), cuts], axis=1)
    stops = np.concatenate([cuts, np.full((len(dirs), 1), np.inf)], axis=1)
    # the midpoint of each interval (past the last breakpoint: as far again), those that begin
    # before the hit, or at it (the solid just behind the visible surface)
    asked = np.isfinite(starts) & (starts <= end[:, None] * (1 + HIT_SLACK))
    mid = np.where(np.isfinite(stops), (starts + stops) / 2, 2 * starts + 1.0)
    mid = np.where(asked, mid, 0.0)
    pts = eye + (mid[..., None] * dirs[:, None, :]).reshape(-1, 3)
    members = {i: inside_primitive(scene.primitives[i], pts) for i in used}
    decided = np.zeros(len(pts), bool)
    for i in around:
        for tree in trees:
            decided |= _decided_by(tree, members, i, True) != _decided_by(tree, members, i, False)
    return (decided.reshape(mid.shape) & asked).any(axis=1)


#: How far past the reference's hit (relatively) an interval of a ray may begin and still be
#: the solid just behind the visible surface (:func:`eye_inside_rays`): the hit's depth is
#: the reference's float32 AOV (2^-24 relative), its breakpoint recomputed in float64; 2^-16
#: leaves 256 times that.
HIT_SLACK = 2.0**-16
#: Rays asked at a time by :func:`eye_inside_rays` (bounds its memory: a ray has a few
#: breakpoints per primitive).
EYE_CHUNK = 4096


_OPS = {"+": np.logical_or, "*": np.logical_and, "-": lambda a, b: a & ~b}


def _decided_by(tree, members: dict[int, np.ndarray], forced: int, value: bool) -> np.ndarray:
    """Membership in ``tree`` at the points ``members`` (per primitive) was computed for,
    with primitive ``forced`` taken as ``value`` everywhere."""
    from csgcheck.scenes import csg

    def leaf(node) -> np.ndarray:
        return np.full(len(members[node.index]), value) if node.index == forced else members[node.index]

    return csg.fold(tree, leaf, lambda n, a, b: _OPS[n.op](a, b))


def intersected_leaves(scene: Scene) -> set[int]:
    """The primitives OpenSCAD's CSG products intersect with another (OpenSCAD normalises the
    tree into a union of products, src/CSGTreeNormalizer.cc): leaves under some ``*`` or
    ``-`` that are a subtrahend an even number of times (``A - (B - C)`` intersects ``C``)."""
    from csgcheck.scenes import csg

    out: set[int] = set()
    for tree in csg.forest(scene):
        todo = [(tree, False, 0)]
        while todo:
            node, joined, negations = todo.pop()
            if isinstance(node, csg.Leaf):
                if joined and negations % 2 == 0:
                    out.add(node.index)
                continue
            here = joined or node.op in ("*", "-")
            todo.append((node.left, here, negations))
            todo.append((node.right, here, negations + (node.op == "-")))
    return out


def far_back_faces(scene: Scene, size, ref, far: float, slabs: dict, polys=()) -> tuple[np.ndarray, list[str]] | None:
    """Pixels whose visible point lies inside an intersected primitive (:func:`intersected_leaves`;
    a PLANE as its slab, ``slabs``: the translation's) whose exit along the ray lies beyond
    ``far`` along the view axis, and those primitives' names; None where there are none."""
    from csgcheck.scenes.model import Box, Ground, Plane
    from csgcheck.translators.polyhedra import polyhedron_planes

    shown = ref.ids >= 0
    if not shown.any():
        return None
    cam = Camera.from_scene(scene, size)
    eye, forward = np.array(cam.eye, float), np.array(cam.forward, float)
    dirs = cam.ray_directions()[shown]
    hit = ref.depth[shown].astype(float)
    written = set(polyhedron_planes(polys))
    mask, names = np.zeros(len(hit), bool), []
    for i in sorted(intersected_leaves(scene) - written):
        p = scene.primitives[i]
        if isinstance(p, (Plane, Ground)):
            if i not in slabs:
                continue
            sl = slabs[i]
            p = Box(sl.loc, sl.v1, sl.v2, sl.v3, p.matl, p.name)
        exits = _exits(p, eye, dirs, hit)
        beyond = np.isfinite(exits) & (exits * (dirs @ forward) > far)
        if beyond.any():
            mask |= beyond
            names.append(scene.primitives[i].name + (" (its slab)" if p is not scene.primitives[i] else ""))
    if not mask.any():
        return None
    out = np.zeros(shown.shape, bool)
    out[shown] = mask
    return out, names


def _exits(p, eye: np.ndarray, dirs: np.ndarray, hit: np.ndarray) -> np.ndarray:
    """Per ray, where it leaves ``p`` after its visible point ``hit`` (inf: never; nan: the
    point just past the hit is outside ``p``), from ``p``'s breakpoints."""
    from csgcheck.scenes.inside import inside_primitive, ray_breakpoints

    cuts = ray_breakpoints(p, eye, dirs)
    after = np.isfinite(cuts) & (cuts > hit[:, None] * (1 + HIT_SLACK))
    cuts = np.sort(np.where(after, cuts, np.inf), axis=1)
    starts = np.concatenate([hit[:, None], cuts], axis=1)
    stops = np.concatenate([cuts, np.full((len(hit), 1), np.inf)], axis=1)
    mid = np.where(np.isfinite(stops), (starts + stops) / 2, np.where(np.isfinite(starts), 2 * starts + 1.0, 0.0))
    inside = inside_primitive(p, (eye + mid[..., None] * dirs[:, None, :]).reshape(-1, 3)).reshape(mid.shape)
    inside &= np.isfinite(starts)
    first_out = np.argmax(~inside, axis=1)  # the first interval outside (0: outside just past the hit)
    exits = np.take_along_axis(starts, first_out[:, None], axis=1)[:, 0]
    exits = np.where(np.all(inside | ~np.isfinite(starts), axis=1) & inside[:, 0], np.inf, exits)
    return np.where(inside[:, 0], exits, np.nan)


def regions(scene: Scene, size, ref, view_distance: float, polys=(), slabs=None) -> list[Prediction]:
    """OpenSCAD's predicted regions for the ID comparison: the whole picture with the eye
    inside a solid of the program (:func:`solids_around_eye`), hits clipped by the near or
    far plane, and edges within the float32 error of the geometry at the scene's coordinates."""
    out: list[Prediction] = []
    around = solids_around_eye(scene, polys)
    if around:
        rays = eye_inside_rays(scene, size, ref, eye_inside_indices(scene, polys))
        out.append(
            _prediction(
                ScadLimit.SCAD_EYE_INSIDE,
                rays,
                f"the eye lies inside {', '.join(around)}: OpenCSG 1.5.0 may misjudge what lies inside "
                f"{'it' if len(around) == 1 else 'them'} with the camera inside, on the {int(rays.sum())} pixels "
                "whose ray it decides",
            )
        )
    near, far = SCAD_NEAR * view_distance, SCAD_FAR * view_distance
    back = far_back_faces(scene, size, ref, far, slabs or {}, polys)
    if back is not None:
        mask, names = back
        out.append(
            _prediction(
                ScadLimit.SCAD_FAR_BACK,
                mask,
                f"the back face of {', '.join(names)} along these {int(mask.sum())} pixels' rays lies beyond the far "
                f"plane at {far:.4g}: OpenCSG's SCS never counts it and resets the pixel",
            )
        )
    visible = ref.ids >= 0
    z = eye_z(scene, size, ref)
    for limit, mask, what in (
        (ScadLimit.SCAD_NEAR_CLIP, visible & (z < near), f"nearer than the near plane at {near:.4g}"),
        (ScadLimit.SCAD_FAR_CLIP, visible & (z > far), f"beyond the far plane at {far:.4g}"),
        (
            ScadLimit.SCAD_FAR_CLIP,
            near_far_edge(scene, size, ref, far),
            f"within {GL_SUBPIXEL:g} px of where the surface crosses the far plane at {far:.4g} "
            "(GL_SUBPIXEL_BITS >= 4)",
        ),
    ):
        if mask.any():
            zs = z[mask]
            out.append(_prediction(limit, mask, f"the reference's hits are {zs.min():.4g} to {zs.max():.4g} {what}"))
    px = float32_edge_error_px(scene, size, ref)
    if px > 0.5:
        width = math.ceil(px) + 1  # at least 2
        band = ndimage.binary_dilation(edge_band(ref.ids), iterations=width - 1)
        magnitude = coordinate_magnitude(scene)
        out.append(
            _prediction(
                ScadLimit.SCAD_FLOAT32,
                band,
                f"coordinates up to {magnitude:.3g} carry a float32 error of about "
                f"{magnitude * FLOAT32_ERROR:.3g}, {px:.2f} px at the nearest hit: edges within {width} px may move",
            )
        )
    return out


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


class DocumentedRegions(Predictor):
    """The pixels OpenSCAD's preview must draw otherwise, from the reference's AOVs and the
    view distance the translation sets (:func:`regions`)."""

    def regions(self, cmp: Judged, name: str) -> list[Prediction]:
        from csgcheck.translators.polyhedra import find
        from csgcheck.translators.scad import view

        polys = list(find(cmp.scene).values())
        distance = float(view(cmp.scene, cmp.size, polys)["vpd"])
        out = cmp.render(name)  # made already: its slabs are the PLANEs' stand-ins it drew
        slabs = out.slabs if out.ok else {}
        return [
            dataclasses.replace(p, renderer=name) for p in regions(cmp.scene, cmp.size, cmp.ref, distance, polys, slabs)
        ]


#: What OpenSCAD's adapter carries.
PREDICTORS: tuple[Predictor, ...] = (DocumentedRegions(),)
