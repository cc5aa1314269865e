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
from collections.abc import Callable

import numpy as np

from scenes import Camera, Scene
from scenes.geometry import scene_extent
from scenes.inside import inside_primitive, surface_distance
from scenes.model import Material

from .flags import SHADING_THRESHOLD, Flag

#: Nudge used to test a coincident-surface diagnosis (fraction of the scene size).
NUDGE = 1e-4
#: Two surfaces coincide when a hit point lies this close (fraction of the scene size) to both.
COINCIDENCE = 1e-6
#: Share of a region's pixels that must show coincident surfaces / be resolved by the nudge.
COINCIDENT_SHARE = 0.5
RESOLVED_SHARE = 0.9
#: Share of a region that a term must account for.
TERM_SHARE = 0.9


def boundary_crossings(
    p, origins: np.ndarray, dirs: np.ndarray, t_max: np.ndarray, samples: int = 400
) -> list[np.ndarray]:
    """Per ray, the parameters in (0, t_max] where it crosses the surface of ``p`` (entries
    and exits), found by sampling the inside test and refining each sign change by
    bisection (independent of every renderer's intersection code)."""
    ts = np.linspace(0.0, 1.0, samples)[None, :] * t_max[:, None]
    pts = origins[:, None, :] + ts[..., None] * dirs[:, None, :]
    inside = inside_primitive(p, pts.reshape(-1, 3)).reshape(ts.shape)
    ray, k = np.nonzero(inside[:, 1:] != inside[:, :-1])
    lo, hi = ts[ray, k], ts[ray, k + 1]
    start = inside[ray, k]
    for _ in range(48):
        mid = 0.5 * (lo + hi)
        same = inside_primitive(p, origins[ray] + mid[:, None] * dirs[ray]) == start
        lo, hi = np.where(same, mid, lo), np.where(same, hi, mid)
    out: list[list[float]] = [[] for _ in range(len(origins))]
    for r, t in zip(ray.tolist(), (0.5 * (lo + hi)).tolist(), strict=True):
        out[r].append(t)
    return [np.array(v) for v in out]


def coincident_pixels(scene: Scene, size, region: np.ndarray, ref_depth: np.ndarray) -> tuple[np.ndarray, str]:
    """Which region pixels cross two coincident surfaces before (or at) the reference's
    visible hit, and the most common pair (``"P6 and P9"``)."""
    from scenes.geometry import primitive_bounds

    cam = Camera.from_scene(scene, size)
    d = cam.ray_directions()[region]
    eye = np.broadcast_to(np.array(cam.eye), d.shape)
    size_, magnitude = scene_extent(scene)
    tol = COINCIDENCE * size_
    far = math.dist(cam.eye, (0.0, 0.0, 0.0)) + magnitude + size_
    visible = np.where(ref_depth[region] > 0, ref_depth[region] + tol, far)
    hit = np.zeros(len(d), bool)
    counts: dict[tuple[int, int], int] = {}
    solids = [i for i, p in enumerate(scene.primitives) if p.kind != "POLYGON"]
    for i in solids:
        p = scene.primitives[i]
        b = primitive_bounds(p)
        t_max = visible
        if np.all(np.isfinite(b)):  # sample only up to the far side of the primitive's box
            t_max = np.minimum(
                visible, np.linalg.norm(np.array(cam.eye) - (b[:3] + b[3:]) / 2) + np.linalg.norm(b[3:] - b[:3])
            )
        crossings = boundary_crossings(p, eye, d, t_max)
        ray = np.repeat(np.arange(len(d)), [len(c) for c in crossings])
        if not len(ray):
            continue
        t = np.concatenate(crossings)
        q = eye[ray] + t[:, None] * d[ray]
        for j in solids:
            if j == i:
                continue
            on = surface_distance(scene.primitives[j], q) < tol
            if on.any():
                hit[ray[on]] = True
                key = (min(i, j), max(i, j))
                counts[key] = counts.get(key, 0) + int(on.sum())
    if not counts:
        return hit, ""
    a, b = max(counts, key=counts.get)
    return hit, f"{scene.primitives[a].name} and {scene.primitives[b].name}"


def diagnose_classification(
    scene: Scene,
    size,
    flag: Flag,
    ref,
    other_ids: np.ndarray,
    nudged_ids: Callable[[], np.ndarray | None],
) -> None:
    """Set ``flag.diagnosis`` for an ID disagreement (in place)."""
    region = flag.mask
    hit, pair = coincident_pixels(scene, size, region, ref.depth)
    share = float(hit.mean()) if hit.size else 0.0
    if share < COINCIDENT_SHARE:
        flag.detail = f"no coincident surfaces at the hit points ({100 * share:.0f} % of the pixels)"
        return
    nudged = nudged_ids()
    if nudged is None:
        flag.detail = f"{pair} coincide at {100 * share:.0f} % of the pixels, but the nudged render failed"
        return
    remaining = float((nudged[region] != ref.prim[region]).mean())
    if 1 - remaining >= RESOLVED_SHARE:
        flag.diagnosis, flag.explained = "coincident surfaces", True
        flag.detail = (
            f"{pair} coincide at {100 * share:.0f} % of the pixels; with --nudge {NUDGE:g} "
            f"{100 * (1 - remaining):.0f} % of the region agrees"
        )
    else:
        flag.detail = (
            f"{pair} coincide at {100 * share:.0f} % of the pixels, but --nudge {NUDGE:g} resolves "
            f"only {100 * (1 - remaining):.0f} %"
        )


def term_variants(scene: Scene) -> dict[str, dict[str, object]]:
    """Reference re-render options changing one term each, on top of ``--specular blinn``
    (what POV-Ray computes); only the terms the scene has."""
    out: dict[str, dict[str, object]] = {}
    if scene.lamps:
        out["shadows"] = {"terms_off": ("shadows",)}
    out["ambient"] = {"terms_off": ("ambient",)}
    if scene.environment.rdepth > 1:
        env = dataclasses.replace(scene.environment, rdepth=1)
        out["reflection"] = {"scene": dataclasses.replace(scene, environment=env)}
    if any(m.check is not None for m in scene.materials):
        plain = tuple(
            Material(m.type, "DUZ", m.ambrfl, m.difrfl, m.spcrfl, m.gloss) if m.check else m for m in scene.materials
        )
        out["checker"] = {"scene": dataclasses.replace(scene, materials=plain)}
    return out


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


def diagnose_shading(
    flag: Flag, base: np.ndarray, other_colour: np.ndarray, variants: dict[str, np.ndarray], selective: set[str]
) -> None:
    """Set ``flag.diagnosis`` for a colour disagreement that neither the specular cut nor
    coincident surfaces account for (in place); ``base`` is the reference at blinn."""
    region = flag.mask
    fixed, inside = {}, {}
    for term, colour in variants.items():
        agree = np.abs(np.clip(colour[region], 0, 1) - other_colour[region]).max(axis=1) <= SHADING_THRESHOLD
        fixed[term] = float(agree.mean())
        inside[term] = float((np.abs(colour[region] - base[region]).max(axis=1) > SHADING_THRESHOLD).mean())
    best = max(fixed, key=fixed.get) if fixed else None
    if best is not None and fixed[best] >= TERM_SHARE:
        flag.diagnosis = f"{best} term"
        flag.detail = (
            f"re-rendered with the {best} term changed, {100 * fixed[best]:.0f} % of the region agrees: "
            "the renderers differ in that term"
        )
        return
    candidates = {t: v for t, v in inside.items() if t in selective}
    where = max(candidates, key=candidates.get) if candidates else None
    if where is not None and candidates[where] >= TERM_SHARE:
        flag.diagnosis = f"in the {where} region"
        flag.detail = (
            f"{100 * candidates[where]:.0f} % of the region is where the {where} term matters, but changing "
            f"it fixes only {100 * fixed[where]:.0f} %"
        )
        return
    flag.detail = "no single term accounts for it: " + ", ".join(f"{t} fixes {100 * v:.0f} %" for t, v in fixed.items())
