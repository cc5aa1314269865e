"""Why two renderers disagree.

Classification flags: **coincident surfaces** when, at the pixels of the region, the ray
meets a primitive's surface at a point that lies on another primitive's surface too
(within a tolerance of the scene's size), before the visible hit, *and* the
disagreement goes away when the other renderer's scene is nudged (every subtracted or
intersected operand grown by 1e-4 of the scene's size); otherwise unexplained.

Shading flags (IDs agree, colour differs): attributed to a term by re-rendering the
reference with that term changed (the specular cut via ``--specular blinn``, shadows,
ambient, reflection, checker): if the change makes the region agree, that term is the
cause. The specular cut is the translation's documented deviation, so it is
*explained*; another term is only *attributed*. Failing that, a region lying inside
one term's predicted region (where that term changes the picture) is reported as such;
otherwise unexplained.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable, Iterator

import numpy as np

from csgcheck.harness.judge.flags import FLOAT32_EPS, SHADING_THRESHOLD, Diagnosis, Flag
from csgcheck.harness.judge.regions import hit_points
from csgcheck.scenes import Camera, Scene, transform
from csgcheck.scenes.geometry import scene_extent
from csgcheck.scenes.inside import bounds_at, inside_primitive, ray_breakpoints, surface_distance
from csgcheck.scenes.model import Material, Plane
from csgcheck.scenes.request import Term

#: Nudge used to test a coincident-surface diagnosis (fraction of the scene size), at
#: least NUDGE_PRECISION times what the renderer may misplace a surface by at the scene's
#: coordinates (csgcheck/harness/judge/limits.py), at most MAX_NUDGE: beyond, the renderer cannot decide.
NUDGE = 1e-4
NUDGE_PRECISION = 4.0
MAX_NUDGE = 1e-2
#: Two surfaces coincide when a hit point lies this close (fraction of the scene size) to both.
COINCIDENCE = 1e-6
#: Share of a region's pixels that must show coincident surfaces / be resolved by the nudge.
COINCIDENT_SHARE = 0.5
RESOLVED_SHARE = 0.9
#: Share of a region that a term must account for.
TERM_SHARE = 0.9


def nudge_for(scene: Scene, precision: float) -> float | None:
    """The nudge (fraction of the scene's size) that tests a coincidence for a renderer
    that may misplace a surface by ``precision`` scene units here: :data:`NUDGE`, or more
    where the renderer's precision at these coordinates needs it; None where that would
    pass :data:`MAX_NUDGE` (no nudge small enough to keep the scene can decide it)."""
    size = scene_extent(scene)[0]
    nudge = max(NUDGE, NUDGE_PRECISION * precision / size)
    return nudge if nudge <= MAX_NUDGE else None


def boundary_crossings(
    p, origins: np.ndarray, dirs: np.ndarray, t_max: np.ndarray, samples: int = 400
) -> list[np.ndarray]:
    """Per ray, the parameters in (0, t_max] where it crosses the surface of ``p`` (entries
    and exits), found by sampling the inside test and refining each sign change by
    bisection (independent of every renderer's intersection code). A PLANE's inside test
    is linear along the ray, so its one crossing is solved for: a meshed import has
    thousands of PLANEs, and 400 samples of each took 20 s of a judgement of 1269."""
    if isinstance(p, Plane):
        return _plane_crossings(p, origins, dirs, t_max)
    ts = np.linspace(0.0, 1.0, samples)[None, :] * t_max[:, None]
    pts = origins[:, None, :] + ts[..., None] * dirs[:, None, :]
    inside = inside_primitive(p, pts.reshape(-1, 3)).reshape(ts.shape)
    ray, k = np.nonzero(inside[:, 1:] != inside[:, :-1])
    lo, hi = ts[ray, k], ts[ray, k + 1]
    start = inside[ray, k]
    for _ in range(48 if len(ray) else 0):
        mid = 0.5 * (lo + hi)
        same = inside_primitive(p, origins[ray] + mid[:, None] * dirs[ray]) == start
        lo, hi = np.where(same, mid, lo), np.where(same, hi, mid)
    out: list[list[float]] = [[] for _ in range(len(origins))]
    for r, t in zip(ray.tolist(), (0.5 * (lo + hi)).tolist(), strict=True):
        out[r].append(t)
    return [np.array(v) for v in out]


def _plane_crossings(p: Plane, origins: np.ndarray, dirs: np.ndarray, t_max: np.ndarray) -> list[np.ndarray]:
    """:func:`boundary_crossings` of a PLANE: its one breakpoint along each ray
    (:func:`csgcheck.scenes.inside.ray_breakpoints`, whose PLANE root takes an origin per ray),
    where that is in (0, t_max]."""
    t = ray_breakpoints(p, origins, dirs)[:, 0]
    crosses = np.isfinite(t) & (t > 0) & (t <= t_max)
    empty = np.zeros(0)
    return [np.array([v]) if c else empty for v, c in zip(t.tolist(), crosses.tolist(), strict=True)]


def _plane_hits(
    q: np.ndarray, normals: np.ndarray, offsets: np.ndarray, tol: float, cols: int = 512, block: int = 1 << 22
) -> Iterator[tuple[int, np.ndarray]]:
    """Each PLANE ``k`` (unit ``normals``, ``offsets``) within ``tol`` of some of the points
    ``q`` (:func:`csgcheck.scenes.inside.surface_distance`'s for a PLANE), with those points' mask:
    ``cols`` PLANEs at a time, in matrix products of ``block`` distances (32 MB) at most."""
    for first in range(0, len(normals), cols):
        n, o = normals[first : first + cols], offsets[first : first + cols]
        rows = max(1, block // len(n))
        on = np.concatenate([np.abs(q[r : r + rows] @ n.T + o) < tol for r in range(0, len(q), rows)])
        for k in np.flatnonzero(on.any(axis=0)):
            yield first + int(k), on[:, k]


def _points_in_boxes(q: np.ndarray, boxes: np.ndarray, block: int = 1 << 22) -> np.ndarray:
    """``(Q, B)``: whether each point lies in each closed box ``(min xyz, max xyz)``,
    in blocks of points to bound the memory to ``block`` comparisons."""
    out = np.empty((len(q), len(boxes)), bool)
    step = max(1, block // max(1, len(boxes)))
    for s in range(0, len(q), step):
        p = q[s : s + step, None, :]
        out[s : s + step] = np.all((p >= boxes[None, :, :3]) & (p <= boxes[None, :, 3:]), axis=2)
    return out


def coincident_pixels(
    scene: Scene, size, region: np.ndarray, ref_depth: np.ndarray, precision: float = 0.0
) -> tuple[np.ndarray, str]:
    """Which region pixels cross two coincident surfaces before (or at) the reference's
    visible hit, and the most common pair (``"P6 and P9"``). Surfaces coincide within
    :data:`COINCIDENCE` of the scene's size, or within ``precision`` (what the other
    renderer may misplace a surface by here) where that is larger."""
    from csgcheck.scenes.geometry import near_surface_bounds, primitive_bounds, segments_meet_box

    cam = Camera.from_scene(scene, size)
    d = cam.ray_directions()[region]
    eye = np.broadcast_to(np.array(cam.eye), d.shape)
    size_, magnitude = scene_extent(scene)
    tol = max(COINCIDENCE * size_, precision)
    far = math.dist(cam.eye, (0.0, 0.0, 0.0)) + magnitude + size_
    visible = np.where(ref_depth[region] > 0, ref_depth[region] + tol, far)
    hit = np.zeros(len(d), bool)
    counts: dict[tuple[int, int], int] = {}
    solids = [i for i, p in enumerate(scene.primitives) if p.kind != "POLYGON"]
    # PLANEs are tested all at once (a meshed import has thousands: one call per pair took
    # 400 s of Basics/logo's judgement), the other solids one by one where their
    # near-surface box holds a point
    planes = [j for j in solids if isinstance(scene.primitives[j], Plane)]
    others = [j for j in solids if not isinstance(scene.primitives[j], Plane)]
    normals = np.array([scene.primitives[j].normal for j in planes], float).reshape(-1, 3)
    offsets = np.array([scene.primitives[j].offset for j in planes], float)
    near = np.array([near_surface_bounds(scene.primitives[j], tol) for j in others]).reshape(-1, 6)

    for i in solids:
        p = scene.primitives[i]
        b = primitive_bounds(p)
        t_max = visible
        rays = np.arange(len(d))
        if np.all(np.isfinite(b)):  # sample only up to the far side of the primitive's box
            t_max = np.minimum(
                visible, np.linalg.norm(np.array(cam.eye) - (b[:3] + b[3:]) / 2) + np.linalg.norm(b[3:] - b[:3])
            )
            # a segment that misses the box (padded for rounding) samples no point inside
            pad = 1e-9 * float(np.abs(b).max())
            rays = np.flatnonzero(segments_meet_box(eye, d, t_max, b + np.array([-pad] * 3 + [pad] * 3)))
            t_max = t_max[rays]
            if not len(rays):
                continue
        crossings = boundary_crossings(p, eye[rays], d[rays], t_max)
        ray = rays[np.repeat(np.arange(len(rays)), [len(c) for c in crossings])]
        if not len(ray):
            continue
        t = np.concatenate(crossings)
        q = eye[ray] + t[:, None] * d[ray]
        # only the primitives whose near-surface box holds one of the points can be "on" there
        inside = _points_in_boxes(q, near)
        found: dict[int, np.ndarray] = {}  # j: the rays whose crossing of i lies on j's surface
        for k in np.flatnonzero(inside.any(axis=0)):
            at = np.flatnonzero(inside[:, k])
            on = surface_distance(scene.primitives[others[k]], q[at]) < tol
            if on.any():
                found[others[k]] = ray[at[on]]
        for k, on in _plane_hits(q, normals, offsets, tol):
            found[planes[k]] = ray[on]
        for j in sorted(found):  # in the primitives' order: the most common pair's ties
            if j != i:
                hit[found[j]] = True
                key = (min(i, j), max(i, j))
                counts[key] = counts.get(key, 0) + len(found[j])
    if not counts:
        return hit, ""
    a, b = max(counts, key=counts.get)
    return hit, f"{scene.primitives[a].name} and {scene.primitives[b].name}"


def one_operand(
    scene: Scene,
    flag: Flag,
    pair: str,
    share: float,
    step: float,
    variant: Callable[[Scene], tuple[np.ndarray | None, np.ndarray]],
) -> bool:
    """Try the coincident ``pair`` (``"X0 and Y2"``) one operand at a time: each grown, then
    shrunk, by ``step`` (scene units, ``transform.grow``) alone; the first under which the
    other renderer and the reference agree on :data:`RESOLVED_SHARE` of the flag's region
    explains it (``flag`` set in place, the move and the share its evidence). Returns whether
    one did."""
    index = {p.name: i for i, p in enumerate(scene.primitives)}
    region = flag.mask
    for name in pair.split(" and "):
        if name not in index:
            continue
        for sign, how in ((1, "grown"), (-1, "shrunk")):
            theirs, ours = variant(transform.grow_one(scene, index[name], sign * step))
            if theirs is None:
                return False
            agree = float((theirs[region] == ours[region]).mean())
            if agree >= RESOLVED_SHARE:
                flag.diagnosis, flag.explained = Diagnosis.COINCIDENT_ONE_OPERAND, True
                flag.detail = (
                    f"{pair} coincide at {100 * share:.0f} % of the pixels, and the nudge moves both alike; with "
                    f"{name} alone {how} by {step:.3g}, {100 * agree:.0f} % of the region agrees (both renderers "
                    "given that scene)"
                )
                return True
    return False


def diagnose_classification(
    scene: Scene,
    size,
    flag: Flag,
    ref,
    other_ids: np.ndarray,
    nudged_ids: Callable[[], np.ndarray | None] | None,
    precision: float = 0.0,
    nudged_reference: Callable[[], np.ndarray] | None = None,
    variant: Callable[[Scene], tuple[np.ndarray | None, np.ndarray]] | None = None,
) -> None:
    """Set ``flag.diagnosis`` for an ID disagreement (in place). ``precision`` is how far
    the other renderer may misplace a surface at the scene's coordinates (scene units,
    csgcheck/harness/judge/limits.py): where coincident surfaces are not resolved by a nudge smaller
    than that, the renderer cannot decide the question here. ``nudged_reference`` gives the
    reference's IDs of the same nudged scene: where the reference names the region's surface
    with one primitive throughout (a tie-break, not the speckle of a coincidence decided by
    rounding) and the nudged pictures agree, the renderers break a tie differently.
    ``variant(scene)`` gives the other renderer's and the reference's IDs of another scene
    (same camera): where the nudge moves both coincident operands alike (two subtracted bars
    whose floors coincide: both grow, and still coincide), each of the pair is nudged alone,
    grown and shrunk (:func:`one_operand`), and where both renderers then agree on the region,
    the coincidence accounts for it (issue 39: a lattice of grooves, whose crossings POV-Ray
    drew as holes)."""
    region = flag.mask
    # checked first: it needs no crossing search (a standalone POLYGON on a face has none)
    named = united_names(scene, region, ref, other_ids, precision)
    if named >= RESOLVED_SHARE:
        flag.diagnosis, flag.explained = Diagnosis.UNITED_SURFACES, True
        flag.detail = (
            f"at {100 * named:.0f} % of the pixels the other renderer names a primitive united with the reference's "
            "whose surface passes through the reference's visible point: one surface of the union under either "
            "name (no nudge moves a union's operands)"
        )
        return
    hit, pair = coincident_pixels(scene, size, region, ref.depth, precision)
    share = float(hit.mean()) if hit.size else 0.0
    if share < COINCIDENT_SHARE:
        flag.detail = f"no coincident surfaces at the hit points ({100 * share:.0f} % of the pixels)"
        return
    extent, magnitude = scene_extent(scene)
    nudge = nudge_for(scene, precision)
    if nudge is None:
        # undecided, not explained: nothing computed here says the renderer is right (issue 22)
        flag.diagnosis, flag.explained = Diagnosis.CANNOT_DECIDE, False
        flag.detail = (
            f"{pair} coincide at {100 * share:.0f} % of the pixels; this renderer may misplace a surface by "
            f"{precision:.3g} at coordinates up to {magnitude:.3g} (csgcheck/harness/judge/limits.py), so a nudge that "
            f"tells the surfaces apart would be over {MAX_NUDGE:g} of the scene's size of {extent:.3g}: it cannot "
            "decide which surface is in front here"
        )
        return
    if nudged_ids is None:
        flag.detail = (
            f"{pair} coincide at {100 * share:.0f} % of the pixels, but this renderer takes no nudge: whether the "
            "coincidence accounts for the region cannot be tested"
        )
        return
    nudged = nudged_ids()
    if nudged is None:
        flag.detail = f"{pair} coincide at {100 * share:.0f} % of the pixels, but the nudged render failed"
        return
    remaining = float((nudged[region] != ref.ids[region]).mean())
    if 1 - remaining >= RESOLVED_SHARE:
        flag.diagnosis, flag.explained = Diagnosis.COINCIDENT_SURFACES, True
        flag.detail = (
            f"{pair} coincide at {100 * share:.0f} % of the pixels; with --nudge {nudge:.3g} "
            f"{100 * (1 - remaining):.0f} % of the region agrees"
        )
        return
    flag.detail = (
        f"{pair} coincide at {100 * share:.0f} % of the pixels, but --nudge {nudge:.3g} resolves "
        f"only {100 * (1 - remaining):.0f} %"
    )
    names = np.unique(ref.ids[region])
    if nudged_reference is not None and len(names) == 1:
        both = float((nudged_reference()[region] == nudged[region]).mean())
        if both >= RESOLVED_SHARE:
            flag.diagnosis, flag.explained = Diagnosis.COINCIDENT_TIE, True
            flag.detail = (
                f"{pair} coincide at {100 * share:.0f} % of the pixels, where the reference names the surface "
                f"{scene.primitives[int(names[0])].name} throughout: a tie the renderers break differently; with "
                f"both scenes nudged by {nudge:.3g}, {100 * both:.0f} % of the region agrees (found by fuzzing: a "
                "subtrahend flush with its minuend)"
            )
            return
    if variant is not None:
        one_operand(scene, flag, pair, share, nudge * extent, variant)


def united(scene: Scene, i: int, j: int) -> bool:
    """Whether primitives ``i`` and ``j`` meet first in a union: in different top-level
    solids (the picture is their union) or under a ``+`` node before any other."""
    from csgcheck.scenes import csg

    for tree in csg.forest(scene):
        found: dict[int, set[int]] = {}
        for node in csg.postorder(tree):
            if isinstance(node, csg.Leaf):
                found[id(node)] = {node.index}
                continue
            inside = found.pop(id(node.left)) | found.pop(id(node.right))
            if i in inside and j in inside:
                return node.op == "+"
            found[id(node)] = inside
    return True


def united_names(scene: Scene, region: np.ndarray, ref, other_ids: np.ndarray, precision: float) -> float:
    """The share of ``region`` where the other renderer names a primitive united with the
    reference's (:func:`united`) whose surface passes through the reference's visible point
    (within :data:`COINCIDENCE` of the scene's size, or ``precision``): the two name one
    point of one surface (found by fuzzing: boxes sharing faces in a union)."""
    return float(united_pixels(scene, region, ref, other_ids, precision).sum() / max(region.sum(), 1))


def united_pixels(
    scene: Scene, region: np.ndarray, ref, other_ids: np.ndarray, precision: float = 0.0, union: bool = True
) -> np.ndarray:
    """The pixels of ``region`` that :func:`united_names` counts (``union`` False: any two
    primitives whose surfaces both pass through the reference's visible point)."""
    return _through_other_surface(scene, region, ref, other_ids, precision, union)[0]


def within_deviations(
    scene: Scene, region: np.ndarray, ref, other_ids: np.ndarray, deviation: dict[int, float], precision: float = 0.0
) -> tuple[np.ndarray, np.ndarray]:
    """The pixels of ``region`` where a tessellated renderer shows primitive B and the
    reference A, and B's true surface passes within ``deviation[A] + deviation[B]`` (scene
    units: each tessellation's measured deviation, ``RenderOutput.deviation``; plus the
    rounding :func:`united_pixels` allows) of the reference's visible point on A, and can
    bound the solid there (``csgcheck.scenes.inside.bounds_at`` within that distance): each mesh lies
    inside its surface by up to its deviation, so there B's inscribed mesh may lie in front
    of A's. Also returns, per pixel, the distance of B's surface from that point (NaN
    elsewhere), the evidence.

    Notes
    -----
    Where two surfaces cross at an angle, the deviations move their boundary by about as
    much, which the tessellation band covers. Where they touch tangentially (a sphere and
    a cylinder of one radius along a circle, a sphere on a face, a sphere in a bore of its
    radius) they part only by ``s^2 / 2r`` at a distance ``s`` from the contact (``r`` the
    radius of curvature by which they part), so a depth deviation ``delta`` moves the
    boundary between them by up to ``sqrt(2 r delta)`` along the surface, not ``delta``:
    with r = 5 and delta = 0.05 (OpenSCAD's example022), 0.71 units, 3.3 px there, which no
    allowance of the deviation in pixels covers (found by importing OpenSCAD's examples).
    The test is on the distance itself, so it holds at any radius, scale and offset, and a
    surface farther than the deviations (a primitive drawn at another size) stays.

    References
    ----------
    The sagitta of a chord of half-length ``s`` in a circle of radius ``r``:
    ``r - sqrt(r^2 - s^2) = s^2 / 2r + O(s^4)``.
    """
    return _through_other_surface(scene, region, ref, other_ids, precision, False, deviation)


def diagnose_within_deviations(
    scene: Scene, flag: Flag, ref, other_ids: np.ndarray, deviation: dict[int, float], precision: float = 0.0
) -> None:
    """Explain an unexplained ID region of a tessellated renderer (in place) where at every
    one of its pixels the primitive it shows passes within the two primitives' deviations
    of the reference's visible point (:func:`within_deviations`): a boundary between two
    surfaces that touch, moved by the meshes farther than the tessellation band reaches
    (``sqrt(2 r delta)``). A region with any pixel beyond stays unexplained, the count said."""
    within, distance = within_deviations(scene, flag.mask, ref, other_ids, deviation, precision)
    n, total = int(within.sum()), int(flag.mask.sum())
    if n == total and n:
        flag.diagnosis, flag.explained = Diagnosis.WITHIN_DEVIATIONS, True
        evidence = deviation_evidence(scene, flag.mask, ref.ids, other_ids, distance, deviation)
        flag.detail = (
            "at every pixel the primitive the other renderer shows passes closer to the reference's visible point "
            f"than the two tessellations' deviations ({evidence}): "
            f"its inscribed mesh may lie in front there. {TOUCHING}"
        )
    elif n:
        flag.detail += f"; {n} of its {total} px lie within the two tessellations' deviations, the rest beyond"


#: How a tessellation moves the boundary of two surfaces that touch (the evidence's last words).
TOUCHING = (
    "Surfaces that touch part by s^2/2r at s from the contact, so a deviation delta moves their boundary by up to "
    "sqrt(2 r delta) along them (csgcheck/harness/judge/diagnose.py within_deviations)"
)


def deviation_evidence(
    scene: Scene,
    mask: np.ndarray,
    ref_ids: np.ndarray,
    other_ids: np.ndarray,
    distance: np.ndarray,
    deviation: dict[int, float],
    top: int = 3,
) -> str:
    """The evidence of :func:`within_deviations` over ``mask``, per pair of primitives, the
    most common first: how far the other renderer's primitive's true surface lies from the
    reference's visible point at most, at how many pixels, and the two deviations
    (``S23 0.0137 from Y15's point at 29 px, within 0.0466 + 0.0508``, scene units)."""
    pairs: dict[tuple[int, int], list[float]] = {}
    for a, b, d in zip(ref_ids[mask].tolist(), other_ids[mask].tolist(), distance[mask].tolist(), strict=True):
        pairs.setdefault((a, b), []).append(d)
    names = scene.primitives
    return "scene units; " + "; ".join(
        f"{names[b].name} {max(ds):.3g} from {names[a].name}'s point at {len(ds)} px, within "
        f"{deviation.get(a, 0.0):.3g} + {deviation.get(b, 0.0):.3g}"
        for (a, b), ds in sorted(pairs.items(), key=lambda kv: -len(kv[1]))[:top]
    )


def _through_other_surface(
    scene: Scene,
    region: np.ndarray,
    ref,
    other_ids: np.ndarray,
    precision: float,
    union: bool,
    deviation: dict[int, float] | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """:func:`united_pixels` and :func:`within_deviations`: the pixels of ``region`` where the
    other renderer's primitive's surface passes within the tolerance (and, per pair, the two
    deviations) of the reference's visible point and can bound the solid there, and the
    distance of that surface per pixel (NaN where not measured)."""
    out = np.zeros(region.shape, bool)
    distance = np.full(region.shape, np.nan)
    at = region & (ref.ids >= 0) & (other_ids >= 0)
    if not at.any():
        return out, distance
    q = hit_points(scene, ref.ids, ref.depth)[0][at]
    tol = max(COINCIDENCE * scene_extent(scene)[0], precision, 4 * FLOAT32_EPS * float(ref.depth[at].max()))
    mine, theirs = ref.ids[at], other_ids[at]
    ok = np.zeros(len(q), bool)
    gap = np.full(len(q), np.nan)
    for a, b in set(zip(mine.tolist(), theirs.tolist(), strict=True)):
        if a == b or (union and not united(scene, a, b)):
            continue
        near = tol if deviation is None else tol + deviation.get(a, 0.0) + deviation.get(b, 0.0)
        if near == tol and deviation is not None:
            continue  # neither is tessellated: what united_pixels finds, not a deviation
        sel = (mine == a) & (theirs == b)
        d = surface_distance(scene.primitives[b], q[sel])
        on = d < near
        # and both surfaces can bound the solid there: a renderer that names a face the CSG
        # removes at that point is wrong, whoever's face it shares (found by pairing faults:
        # a sphere drawn larger showed a box face outside it that a united box shares)
        on[on] &= bounds_at(scene, (a, b), q[sel][on], near)
        ok[sel], gap[sel] = on, d
    out[at], distance[at] = ok, gap
    return out, distance


#: The thesis's cut of the specular term (thesis §3: index > 0.6).
SPECULAR_CUT = 0.6


def specular_cut_terms(scene: Scene, size, ref) -> np.ndarray:
    """Per pixel ``(H, W, 3)``, the specular light the thesis's cut removes from the visible
    hit, computed here from the reference's AOVs and the lamps (shadows ignored): the sum
    over lamps above the surface with 0 < N.H <= 0.6 of ``LOCLWGT * SPCRFL * INTENS *
    (N.H)^GLOSS``. Without shadows and reflection, the reference at ``--specular blinn``
    minus the reference at ``thesis`` must equal it pixel by pixel."""
    out = np.zeros((*ref.ids.shape, 3))
    visible = ref.ids >= 0
    if not visible.any() or not scene.lamps:
        return out
    cam = Camera.from_scene(scene, size)
    d = cam.ray_directions()[visible]
    p = np.array(cam.eye) + ref.depth[visible].astype(float)[:, None] * d
    n = ref.normal[visible].astype(float)
    prims = ref.ids[visible]
    mats = [scene.material(q.matl) for q in scene.primitives]
    spc = np.array([m.spcrfl for m in mats])[prims] * np.array(scene.environment.loclwgt)
    gloss = np.array([m.gloss for m in mats])[prims]
    total = np.zeros((len(prims), 3))
    for lamp in scene.lamps:
        to_lamp = np.array(lamp.loc) - p
        lvec = to_lamp / np.linalg.norm(to_lamp, axis=1, keepdims=True)
        half = lvec - d
        half /= np.maximum(np.linalg.norm(half, axis=1, keepdims=True), 1e-300)
        index = np.einsum("ij,ij->i", n, half)
        lit = np.einsum("ij,ij->i", n, lvec) > 0
        cut = lit & (index > 0) & (index <= SPECULAR_CUT)
        with np.errstate(divide="ignore", invalid="ignore"):
            power = np.where(cut, np.where(cut, index, 1.0) ** gloss, 0.0)
        total += spc * np.array(lamp.intens) * power[:, None]
    out[visible] = total
    return out


def specular_cut_region(scene: Scene, size, ref) -> np.ndarray:
    """Pixels where the thesis's specular cut changes the picture, predicted from the
    reference's AOVs (hit point from depth along the pixel's ray, normal) and the lamps:
    some lamp above the surface (N.L > 0) with 0 < N.H <= 0.6 and a specular term
    ``LOCLWGT * SPCRFL * INTENS * (N.H)^GLOSS`` above half the shading threshold. Shadows
    are not known here, so the region may hold shadowed pixels that agree anyway; a
    colour difference that ``--specular blinn`` removes is the cut only inside it."""
    return specular_cut_terms(scene, size, ref).max(axis=2) > 0.5 * SHADING_THRESHOLD


#: How far (linear, largest channel) the reference's own cut may be from the prediction:
#: float32 AOVs (normals, depth) move N.H by ~1e-6, far below this.
CUT_CHECK_TOLERANCE = 1e-3


def specular_cut_violations(
    scene: Scene, size, ref, thesis_unshadowed: np.ndarray, blinn_unshadowed: np.ndarray
) -> np.ndarray:
    """Pixels where the reference's own cut is not the thesis's: its blinn-minus-thesis
    difference (both without shadows and, for ``scene`` with reflection, both at RDEPTH 1)
    falls short of the predicted removed light or exceeds it. A cut at another threshold
    shows here even where POV-Ray (which has no cut) cannot tell."""
    if scene.environment.rdepth > 1:
        raise ValueError("the cut check needs renders without reflection (RDEPTH 1): reflected highlights add to it")
    expected = specular_cut_terms(scene, size, ref)
    measured = blinn_unshadowed.astype(float) - thesis_unshadowed.astype(float)
    wrong = np.abs(expected - measured).max(axis=2) > CUT_CHECK_TOLERANCE
    return wrong & (ref.ids >= 0)


def term_variants(scene: Scene) -> dict[str, tuple[Scene, dict[str, object]]]:
    """The reference re-renders changing one term each: per term, the scene to render and
    the changes to the request (only the terms the scene has): shadows, ambient, reflection,
    the diffuse term (DIFRFL 0), the specular term (SPCRFL 0), the local weight (LOCLWGT 1) and
    the checker (:func:`diffuse_sign_parts` gives one more, the diffuse term's sign). Without shadows only the
    colour is needed (the specular cut check renders the same where there is no reflection)."""
    out: dict[str, tuple[Scene, dict[str, object]]] = {}
    if scene.lamps:
        out["shadows"] = (scene, {"terms_off": {Term.SHADOWS}, "aovs": False})
    out["ambient"] = (scene, {"terms_off": {Term.AMBIENT}})
    if scene.environment.rdepth > 1:
        env = dataclasses.replace(scene.environment, rdepth=1)
        out["reflection"] = (dataclasses.replace(scene, environment=env), {})
    if scene.lamps and any(max(m.difrfl) > 0 for m in scene.materials):
        flat = tuple(dataclasses.replace(m, difrfl=(0.0, 0.0, 0.0)) for m in scene.materials)
        out["diffuse"] = (dataclasses.replace(scene, materials=flat), {})
    if scene.lamps and any(max(m.spcrfl) > 0 for m in scene.materials):
        dull = tuple(dataclasses.replace(m, spcrfl=(0.0, 0.0, 0.0)) for m in scene.materials)
        out["specular"] = (dataclasses.replace(scene, materials=dull), {})
    if scene.environment.loclwgt != (1.0, 1.0, 1.0):
        env = dataclasses.replace(scene.environment, loclwgt=(1.0, 1.0, 1.0))
        out["local weight"] = (dataclasses.replace(scene, environment=env), {})
    if any(m.check is not None for m in scene.materials):
        plain = tuple(
            Material(m.type, "DUZ", m.ambrfl, m.difrfl, m.spcrfl, m.gloss) if m.check else m for m in scene.materials
        )
        out["checker"] = (dataclasses.replace(scene, materials=plain), {})
    return out


#: What a term's name means, where the name alone would not say it (a flag's detail).
TERM_MEANING = {
    "diffuse sign": "N.L not clamped at 0 in the diffuse term: a surface facing away from a lamp is darkened by it",
    "local weight": "LOCLWGT, which multiplies the local colour: a model's local_weight",
}


#: The terms an unclamped N.L is taken for without its own variant: back faces darkened to
#: black look like no ambient term, or like a scaled ambient or diffuse term.
SIGN_LOOKALIKES = frozenset({"ambient", "diffuse"})


def faces_away(scene: Scene, region: np.ndarray, ref, base: np.ndarray, other: np.ndarray) -> bool:
    """Whether ``region`` looks like an unclamped N.L where no term's variant names it: at
    :data:`TERM_SHARE` of its pixels the reference's surface faces away from some lamp (N.L
    < 0 at the reference's hit point and normal) and the other renderer is no brighter than
    the reference (a negative diffuse term only darkens). Cheap, so the render of the sign's
    variant is made only where it can tell."""
    if ref.normal is None or ref.depth is None or not scene.lamps:
        return False
    points, _ = hit_points(scene, ref.ids, ref.depth)
    p, n = points[region], ref.normal[region].astype(float)
    away = np.zeros(len(p), bool)
    for lamp in scene.lamps:
        away |= np.einsum("ij,ij->i", np.asarray(lamp.loc) - p, n) < 0
    darker = (np.clip(other[region], 0, 1) - np.clip(base[region], 0, 1)).max(axis=1) <= SHADING_THRESHOLD
    return float((away & darker).mean()) >= TERM_SHARE


def diffuse_sign_parts(scene: Scene) -> tuple[Scene, dict[str, object]] | None:
    """The render from which the diffuse term's sign variant is made (None where the scene
    has no diffuse term): the reference with every normal turned inward (its own planted
    fault ``inward-normals``, kernels/render.cl) and every term but the diffuse one off
    (SPCRFL 0, RDEPTH 1, no shadows, ambient or lamps' spheres) renders, per pixel, the sum
    over lamps of max(-N.L, 0) DIFRFL INTENS (tile, LOCLWGT): what a diffuse term that does
    not clamp N.L at 0 adds, negated. The variant is the reference's colour minus it
    (``compare._term_variants``): a renderer that forgets the clamp shows it, and without
    it the difference is named for the ambient term (what the back faces keep) or scaled."""
    if not (scene.lamps and any(max(m.difrfl) > 0 for m in scene.materials)):
        return None
    dull = tuple(dataclasses.replace(m, spcrfl=(0.0, 0.0, 0.0)) for m in scene.materials)
    env = dataclasses.replace(scene.environment, rdepth=1)
    off = {Term.SHADOWS, Term.AMBIENT, Term.LAMPS}
    return dataclasses.replace(scene, materials=dull, environment=env), {"terms_off": off, "fault": "inward-normals"}


#: A term whose region covers more than this share of the foreground says nothing about
#: where a flag comes from (ambient matters everywhere, the checker on the whole ground).
SELECTIVE_SHARE = 0.5


def selective_terms(base: np.ndarray, variants: dict[str, np.ndarray], foreground: np.ndarray) -> set[str]:
    """Terms whose region (where changing them changes the picture) is a small part of it."""
    out = set()
    for term, colour in variants.items():
        region = np.abs(colour - base).max(axis=2) > SHADING_THRESHOLD
        if region.sum() < SELECTIVE_SHARE * max(foreground.sum(), 1):
            out.add(term)
    return out


def term_scale(
    region: np.ndarray, base: np.ndarray, other: np.ndarray, variants: dict[str, np.ndarray]
) -> tuple[str, float, float] | None:
    """The term whose contribution, scaled, accounts for the difference over ``region``: per
    term, its contribution ``c = base - variant`` and the least-squares factor ``a`` of
    ``other - base = a c``; the term whose fitted difference leaves at least
    :data:`TERM_SHARE` of the region within the shading threshold, with ``1 + a`` (the other
    renderer's term as a multiple of the reference's) and that share. None when no term fits
    or the fitted term changes nothing visible (``|a c|`` under the threshold)."""
    r = np.clip(other[region], 0, 1).astype(float) - np.clip(base[region], 0, 1)
    best = None
    for term, colour in variants.items():
        c = np.clip(base[region], 0, 1).astype(float) - np.clip(colour[region], 0, 1)
        cc = float((c * c).sum())
        if cc <= 0:
            continue
        a = float((r * c).sum() / cc)
        if np.abs(a * c).max() <= SHADING_THRESHOLD:
            continue
        share = float((np.abs(r - a * c).max(axis=1) <= SHADING_THRESHOLD).mean())
        if share >= TERM_SHARE and (best is None or share > best[2]):
            best = (term, 1.0 + a, share)
    return best


def diagnose_shading(
    flag: Flag, base: np.ndarray, other_colour: np.ndarray, variants: dict[str, np.ndarray], selective: set[str]
) -> None:
    """Set ``flag.diagnosis`` for a colour disagreement that neither the specular cut nor
    coincident surfaces account for (in place); ``base`` is the reference at blinn."""
    region = flag.mask
    fixed, inside, error = {}, {}, {}
    for term, colour in variants.items():
        gap = np.abs(np.clip(colour[region], 0, 1) - other_colour[region]).max(axis=1)
        fixed[term], error[term] = float((gap <= SHADING_THRESHOLD).mean()), float(gap.mean())
        inside[term] = float((np.abs(colour[region] - base[region]).max(axis=1) > SHADING_THRESHOLD).mean())
    # of terms that fix as much, the one whose variant comes closest, then the one that
    # changes least of the picture (a diffuse term's lost sign darkens back faces to black,
    # as no ambient term would: both fix them, but the ambient term changes every pixel)
    reach = {t: int((np.abs(c - base).max(axis=2) > SHADING_THRESHOLD).sum()) for t, c in variants.items()}
    best = max(fixed, key=lambda t: (fixed[t], -error[t], -reach[t])) if fixed else None
    if best is not None and fixed[best] >= TERM_SHARE:
        flag.diagnosis, flag.term = Diagnosis.TERM, best
        meaning = f" ({TERM_MEANING[best]})" if best in TERM_MEANING else ""
        flag.detail = (
            f"re-rendered with the {best} term changed{meaning}, {100 * fixed[best]:.0f} % of the region agrees: "
            "the renderers differ in that term"
        )
        return
    scaled = term_scale(region, base, other_colour, variants)
    if scaled is not None:
        term, factor, share = scaled
        flag.diagnosis, flag.term = Diagnosis.TERM_SCALE, term
        meaning = f" ({TERM_MEANING[term]})" if term in TERM_MEANING else ""
        flag.detail = (
            f"the other renderer's colour is the reference's with its {term} term{meaning} times {factor:.3g} at "
            f"{100 * share:.0f} % of the region (least squares over the region): a bug in that term"
        )
        return
    candidates = {t: v for t, v in inside.items() if t in selective}
    where = max(candidates, key=candidates.get) if candidates else None
    if where is not None and candidates[where] >= TERM_SHARE:
        flag.diagnosis, flag.term = Diagnosis.TERM_REGION, where
        flag.detail = (
            f"{100 * candidates[where]:.0f} % of the region is where the {where} term matters, but changing "
            f"it fixes only {100 * fixed[where]:.0f} %"
        )
        return
    flag.detail = "no single term accounts for it: " + ", ".join(f"{t} fixes {100 * v:.0f} %" for t, v in fixed.items())
