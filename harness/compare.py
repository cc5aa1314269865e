"""One scene rendered every way and compared: classification (ID maps) against each
other renderer, shading against POV-Ray, flags with diagnoses."""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field

import numpy as np
from scipy import ndimage

from reference_renderer import render
from reference_renderer.program import POV_MAX_DISTANCE, POV_MIN_HIT, POV_SHADOW_TOLERANCE
from scenes import Scene
from scenes.geometry import scene_extent
from translators.scad import UNDECIDED

from . import diagnose, limits, metrics, plausibility, silhouette
from .flags import (
    EDGE_BAND_RATE,
    MIN_AREA,
    SCATTER_RATE,
    SHADING_THRESHOLD,
    Flag,
    bounding_box,
    edge_band,
    far_band,
    regions,
    sides,
    tessellation_band,
)
from .renderers import LABELS, RENDERERS, Output, run_mesh, run_pov, run_scad


@dataclass
class Classification:
    """Reference ID map against one other renderer's."""

    renderer: str
    agreement: float
    silhouette_iou: float
    predicted_share: float
    edge_band_rate: float
    mismatch: np.ndarray = field(repr=False)
    predicted: np.ndarray = field(repr=False)
    #: pixels the other renderer could not name for sure (left out of every figure)
    undecided: int = 0


@dataclass
class Shading:
    """Reference colour against POV-Ray's (IDs agreeing or not)."""

    ssim: float
    flip: float
    stats: dict[str, float]
    ssim_map: np.ndarray = field(repr=False)
    flip_map: np.ndarray = field(repr=False)
    diff_map: np.ndarray = field(repr=False)


@dataclass
class Comparison:
    """Everything known about one scene after a comparison."""

    scene: Scene
    size: tuple[int, int]
    precision: str
    ref: object
    outputs: dict[str, Output]
    classification: dict[str, Classification] = field(default_factory=dict)
    shading: Shading | None = None
    flags: list[Flag] = field(default_factory=list)
    timings: dict[str, float] = field(default_factory=dict)
    #: the reference renderer's memory limit in bytes for every render (None: its default)
    max_memory: int | None = None
    #: the other renderers' documented limits as predicted regions (harness/limits.py)
    predictions: list[limits.Prediction] = field(default_factory=list)
    #: the reference at --specular blinn without shadows (the cut check's render, reused as
    #: the shadows term's variant)
    blinn_unshadowed: np.ndarray | None = field(default=None, repr=False)
    #: per renderer, the pixels explained as coincident surfaces: compared again, IDs and
    #: shading, against that renderer's nudged render (an explanation must not hide a fault)
    nudged_regions: dict[str, np.ndarray] = field(default_factory=dict, repr=False)

    @property
    def failures(self) -> dict[str, str]:
        """Renderers that could not run, with why."""
        return {k: o.error for k, o in self.outputs.items() if o.error}

    @property
    def unexplained(self) -> list[Flag]:
        return [f for f in self.flags if not f.explained]

    @property
    def status(self) -> str:
        """``agree``, ``explained``, ``unexplained`` or ``renderer failed``."""
        if self.failures:
            return "renderer failed"
        if self.unexplained:
            return "unexplained"
        return "explained" if self.flags else "agree"

    def to_json(self) -> dict[str, object]:
        return {
            "scene": self.scene.name,
            "size": list(self.size),
            "precision": self.precision,
            "status": self.status,
            "failures": self.failures,
            "classification": {
                k: {
                    "agreement": c.agreement,
                    "silhouette_iou": c.silhouette_iou,
                    "predicted_share": c.predicted_share,
                    "edge_band_rate": c.edge_band_rate,
                    "undecided": c.undecided,
                }
                for k, c in self.classification.items()
            },
            "shading": None
            if self.shading is None
            else {
                "ssim": self.shading.ssim,
                "flip": self.shading.flip,
                **{f"absdiff_{k}": v for k, v in self.shading.stats.items()},
            },
            "flags": [f.to_json() for f in self.flags],
            "predictions": [p.to_json() for p in self.predictions],
            "timings": self.timings,
        }


class OutsideRenders:
    """POV-Ray, mesh and OpenSCAD outputs of one scene, computed once (plain and nudged):
    they do not depend on the reference renderer, so a self-test reuses them."""

    def __init__(self, scene: Scene, size, tol_px: float = 0.25, timeout: float | None = None):
        self.scene, self.size, self.tol_px, self.timeout = scene, size, tol_px, timeout
        self._cache: dict[tuple[str, float, bool], Output] = {}

    def get(self, name: str, nudge: float = 0.0, shaded: bool = False) -> Output:
        key = (name, nudge, shaded and name == "pov")
        if key not in self._cache:
            if name == "pov":
                out = run_pov(self.scene, self.size, nudge, shaded=shaded, timeout=self.timeout)
            elif name == "mesh":
                out = run_mesh(self.scene, self.size, self.tol_px, nudge)
            elif name == "scad":
                out = run_scad(self.scene, self.size, self.tol_px, nudge, timeout=self.timeout)
            else:
                raise ValueError(f"renderer '{name}', expected one of {', '.join(RENDERERS[1:])}")
            self._cache[key] = out
        return self._cache[key]

    def renders(self) -> list[Output]:
        """Every output rendered so far (plain and nudged)."""
        return list(self._cache.values())

    def cached(self, name: str, nudge: float = 0.0) -> Output | None:
        """The unshaded output of ``name`` if it was rendered already, else None."""
        return self._cache.get((name, nudge, False))


#: Bytes a comparison holds per pixel at its peak: every render's colour and AOVs, POV-Ray's
#: and OpenSCAD's pictures, the SSIM, FLIP and difference maps. Measured with tracemalloc
#: (harness.compare.compare of goruntu1, every renderer): 756 at 320x200, 683 at 640x400.
COMPARE_BYTES_PER_PIXEL = 800


def check_memory(size: tuple[int, int], max_memory: int | None) -> None:
    """Refuse, before anything is rendered, a comparison that would hold more than the
    limit (``reference_renderer.program.ResourceError``, one line with the estimate)."""
    from reference_renderer import raycast
    from reference_renderer.program import ResourceError

    limit = raycast.default_max_memory() if max_memory is None else max_memory
    need = size[0] * size[1] * COMPARE_BYTES_PER_PIXEL
    if need > limit:
        raise ResourceError(
            f"comparing at {size[0]}x{size[1]} needs about {need / 2**30:.2f} GiB "
            f"({COMPARE_BYTES_PER_PIXEL} bytes a pixel), more than the limit of {limit / 2**30:.2f} GiB; "
            "lower --size or raise --max-memory"
        )


def compare(
    scene: Scene,
    size: tuple[int, int] | None = None,
    renderers: Iterable[str] = RENDERERS,
    precision: str = "fp64",
    faults: Iterable[str] = (),
    outside: OutsideRenders | None = None,
    progress: Callable[[str], None] | None = None,
    max_memory: int | None = None,
) -> Comparison:
    """Render ``scene`` every way at one size and compare (see the module docstring).

    ``max_memory`` (bytes) limits each reference render (None: the renderer's default); a
    render over it raises ``reference_renderer.program.ResourceError``.
    """
    size = size or (scene.resolution.xres, scene.resolution.yres)
    check_memory(size, max_memory)
    names = [r for r in renderers if r != "ref"]
    outside = outside or OutsideRenders(scene, size)
    faults = tuple(faults)
    tick = progress or (lambda _: None)
    t0 = time.perf_counter()
    ref = render(scene, size=size, precision=precision, faults=faults, max_memory=max_memory)
    cmp = Comparison(scene, size, precision, ref, {}, timings={"ref": time.perf_counter() - t0}, max_memory=max_memory)
    tick("ref")
    for name in names:
        out = outside.get(name, shaded=True)
        cmp.outputs[name] = out
        cmp.timings[name] = out.seconds
        tick(name)
    for name in names:
        out = cmp.outputs[name]
        if out.ok and out.ids is not None:
            _classify(cmp, name, out, outside)
    _plausibility(cmp)
    _specular_cut_check(cmp, faults)
    pov = cmp.outputs.get("pov")
    if pov is not None and pov.ok and pov.colour is not None:
        _shade(cmp, pov, faults, outside)
    cmp.timings["total"] = time.perf_counter() - t0
    return cmp


def _classify(cmp: Comparison, name: str, out: Output, outside: OutsideRenders) -> None:
    scene, ref = cmp.scene, cmp.ref
    decided = out.ids != UNDECIDED  # pixels whose colour names no primitive for sure are left out
    mismatch = (ref.prim != out.ids) & decided
    band = edge_band(ref.prim)
    tess = tessellation_band(scene, ref.prim, out.ids, out.deviation_px) if out.deviation_px else np.zeros_like(band)
    far = far_band(ref.prim, ref.depth, out.slab_radius) if out.slab_radius else np.zeros_like(band)
    for prediction in _limit_predictions(cmp, name):
        cmp.predictions.append(prediction)
        far = far | prediction.mask
    predicted = band | tess | far
    region_flags = _region_flags(cmp, "classification", name, mismatch & ~predicted, out.ids, LABELS[name])
    # the band's share of disagreement, away from the flagged regions (they have their own edges)
    near_flags = np.zeros_like(band)
    for f in region_flags:
        near_flags |= f.mask
    if near_flags.any():
        near_flags = ndimage.binary_dilation(near_flags, iterations=3)
    plain_band = band & ~tess & ~far & ~near_flags
    rate = float((mismatch & plain_band).sum() / max(plain_band.sum(), 1))
    cmp.classification[name] = Classification(
        name,
        metrics.id_agreement(ref.prim, out.ids, decided),
        metrics.silhouette_iou(ref.prim, out.ids),
        float((mismatch & predicted).sum() / max(mismatch.sum(), 1)),
        rate,
        mismatch,
        predicted,
        undecided=int((~decided).sum()),
    )
    label = LABELS[name]
    precision = limits.precision_units(name, scene)
    nudge = diagnose.nudge_for(scene, precision) or 0.0
    nudged = lambda: (lambda o: o.ids if o.ok else None)(outside.get(name, nudge))  # noqa: E731
    for flag in region_flags:
        if flag.kind == "region":
            diagnose.diagnose_classification(scene, cmp.size, flag, ref, out.ids, nudged, precision)
        cmp.flags.append(flag)
        if flag.diagnosis == "coincident surfaces":
            cmp.nudged_regions[name] = cmp.nudged_regions.get(name, np.zeros_like(band)) | flag.mask
    if name in cmp.nudged_regions and nudged() is not None:
        cmp.flags.extend(_after_nudge(cmp, name, cmp.nudged_regions[name], out.ids, nudged(), nudge, far | ~decided))
    cmp.flags.extend(_edge_shifts(cmp, name, out, far | ~decided, outside.cached(name, nudge) if nudge else None))
    if rate > EDGE_BAND_RATE:
        m = mismatch & plain_band
        flag = Flag(
            "classification",
            name,
            "edge-band",
            int(m.sum()),
            bounding_box(m),
            sides(scene, m, ref.prim, ref.surface, out.ids, label),
            mask=m,
            detail=f"{100 * rate:.1f} % of the one-pixel edge band disagrees (at most "
            f"{100 * EDGE_BAND_RATE:.0f} % expected): edges have moved",
        )
        cmp.flags.append(flag)


def _after_nudge(
    cmp: Comparison,
    name: str,
    explained: np.ndarray,
    plain: np.ndarray,
    nudged: np.ndarray,
    nudge: float,
    predicted: np.ndarray,
) -> list[Flag]:
    """The IDs where a coincidence was found, compared again with the nudged render: the
    regions explained as coincident surfaces (holes included: where a faulty reference
    happens to agree with the plain render, it disagrees with the nudged one) and every
    pixel the nudge changes. Where the nudged render still disagrees with the reference,
    the coincidence does not account for it. Only the other renderer's edges are left out
    (the nudge may move them; the reference's own band would hide a speckle, which makes
    edges of its own), and the regions predicted for the renderer's documented limits."""
    ref = cmp.ref
    zone = explained | ndimage.binary_fill_holes(ndimage.binary_closing(explained, iterations=2))
    zone |= (nudged != plain) & ~edge_band(plain)
    left = zone & (nudged != ref.prim) & (nudged != UNDECIDED) & ~predicted & ~edge_band(nudged)
    flags = _region_flags(cmp, "classification", name, left, nudged, LABELS[name])
    for flag in flags:
        flag.detail = (
            f"where coincident surfaces were found, {LABELS[name]} with --nudge {nudge:.3g} still disagrees: "
            "the coincidence does not account for these pixels"
        )
    return flags


def _edge_shifts(cmp: Comparison, name: str, out: Output, predicted: np.ndarray, nudged: Output | None) -> list[Flag]:
    """Flag each primitive whose silhouette has moved, on average, by more than a
    renderer of that kind may move it (harness/silhouette.py): a share of disagreeing
    edge-band pixels does not see a sphere drawn 1 % too large. Left out: the predicted
    regions, the flagged regions and their edges, and where a coincidence was tested,
    every pixel the nudge changes (which surface is in front there is the question the
    coincidence diagnosis answers)."""
    ref = cmp.ref
    flagged = np.zeros_like(predicted)
    for f in cmp.flags:
        if f.renderer == name and f.category == "classification" and f.mask is not None:
            flagged |= f.mask
    ignore = predicted | (ndimage.binary_dilation(flagged, iterations=3) if flagged.any() else flagged)
    if nudged is not None and nudged.ok and nudged.ids is not None:
        moved = nudged.ids != out.ids
        ignore |= ndimage.binary_dilation(moved, iterations=1) if moved.any() else moved
    flags = []
    for shift in silhouette.shifts(ref.prim, out.ids, ignore):
        limit = silhouette.allowed(silhouette.neighbour_deviation(ref.prim, out.ids, shift.prim, out.deviation_px))
        if abs(shift.pixels) <= limit:
            continue
        k = shift.prim
        m = ((ref.prim == k) != (out.ids == k)) & ~ignore
        prim = cmp.scene.primitives[k]
        way = "outside" if shift.pixels > 0 else "inside"
        flags.append(
            Flag(
                "classification",
                name,
                "edge-shift",
                int(m.sum()),
                bounding_box(m),
                sides(cmp.scene, m, ref.prim, ref.surface, out.ids, LABELS[name]),
                mask=m,
                detail=f"{prim.name}'s silhouette lies on average {abs(shift.pixels):.3f} px {way} {LABELS[name]}'s "
                f"along {shift.length} px of edge ({shift.area:+d} px of area); at most {limit:.3f} px expected "
                "(harness/silhouette.py): the primitive is drawn at another size or place",
            )
        )
    return flags


def _specular_cut_check(cmp: Comparison, faults: tuple[str, ...]) -> None:
    """Check the reference's specular cut against its prediction pixel by pixel
    (diagnose.specular_cut_violations): POV-Ray has no cut, so a cut at a lower threshold
    would move the reference towards it and pass every comparison."""
    scene = cmp.scene
    if not scene.lamps or not any(max(m.spcrfl) > 0 for m in scene.materials):
        return
    unshadowed = {
        spec: render(
            scene,
            size=cmp.size,
            precision=cmp.precision,
            faults=faults,
            specular=spec,
            terms_off=("shadows",),
            aovs=False,
            max_memory=cmp.max_memory,
        ).colour
        for spec in ("thesis", "blinn")
    }
    cmp.blinn_unshadowed = unshadowed["blinn"]
    bad = diagnose.specular_cut_violations(scene, cmp.size, cmp.ref, unshadowed["thesis"], unshadowed["blinn"])
    bad &= ~edge_band(cmp.ref.prim)
    for flag in _region_flags(cmp, "shading", "ref", bad, cmp.ref.prim, LABELS["ref"]):
        flag.detail = (
            "the reference's specular cut is not the thesis's: without shadows, its blinn render minus its thesis "
            f"render differs from the light the cut at N.H <= {diagnose.SPECULAR_CUT} removes (predicted from the "
            "AOVs and the lamps) by more than "
            f"{diagnose.CUT_CHECK_TOLERANCE:g} here"
        )
        cmp.flags.append(flag)


def _pov_tolerances(
    cmp: Comparison, faults: tuple[str, ...], blinn: np.ndarray, pov_colour: np.ndarray, rest: np.ndarray
) -> np.ndarray:
    """The pixels of ``rest`` that POV-Ray's absolute shadow and minimum-hit tolerances
    explain: where the reference at blinn, re-rendered with them, changes and agrees with
    POV-Ray. The pixels where the tolerances change the picture are recorded as a
    prediction (an explanation must match one: a fault there still differs from POV-Ray)."""
    ref, scene = cmp.ref, cmp.scene
    emulated = render(
        scene,
        size=cmp.size,
        precision=cmp.precision,
        faults=faults,
        specular="blinn",
        aovs=False,
        max_memory=cmp.max_memory,
        pov_tolerances=True,
    ).colour
    region = _differ(emulated, blinn) & (ref.prim >= 0)
    if not region.any():
        return np.zeros_like(rest)
    size = scene_extent(scene)[0]
    cmp.predictions.append(
        limits.Prediction(
            limits.Limit.POV_TOLERANCES,
            "pov",
            region,
            f"the reference with POV-Ray's tolerances ({POV_SHADOW_TOLERANCE:g} for shadow feelers, "
            f"{POV_MIN_HIT:g} for any hit, {POV_SHADOW_TOLERANCE / size:.2g} of this scene's size; "
            f"{POV_MAX_DISTANCE:g} for reflected rays) changes {int(region.sum())} pixels",
        )
    )
    return rest & region & ~_differ(emulated, pov_colour)


def _differ(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Pixels whose colours differ by more than the shading threshold (largest channel)."""
    return np.abs(np.clip(a, 0, 1) - np.clip(b, 0, 1)).max(axis=2) > SHADING_THRESHOLD


def _plausibility(cmp: Comparison) -> None:
    """Flag every picture that does not show the scene (harness/plausibility.py): renderers
    that agree on empty sky would otherwise agree."""
    may, must = plausibility.coverage(cmp.scene, cmp.size)
    pictures = {"ref": cmp.ref.prim}
    pictures.update({k: o.ids for k, o in cmp.outputs.items() if o.ok and o.ids is not None})
    for name, ids in pictures.items():
        foreground = (ids != -1) & (ids != UNDECIDED)
        # a renderer's documented limits (POV-Ray's maximum distance) excuse what it must miss
        excused = np.zeros_like(must)
        for prediction in cmp.predictions:
            if prediction.renderer == name:
                excused |= prediction.mask
        why = plausibility.check(cmp.scene, cmp.size, foreground, may, must & ~excused)
        if why is None:
            continue
        mask = must & ~foreground if must.any() else foreground & ~may
        if not mask.any():
            mask = np.ones_like(foreground)
        cmp.flags.append(
            Flag(
                "classification",
                name,
                "plausibility",
                int(mask.sum()),
                bounding_box(mask),
                [],
                diagnosis="unexplained",
                detail=f"{LABELS[name]} {why}",
                mask=mask,
            )
        )


def _limit_predictions(cmp: Comparison, name: str) -> list[limits.Prediction]:
    """The documented limits of renderer ``name`` that apply to this scene, as regions."""
    if name == "pov":
        return limits.povray(cmp.scene, cmp.ref, cmp.size)
    if name == "scad":
        from translators.scad import view

        return limits.openscad(cmp.scene, cmp.size, cmp.ref, float(view(cmp.scene, cmp.size)["vpd"]))
    return []


def _region_flags(cmp: Comparison, category: str, name: str, mask: np.ndarray, other_ids, label: str) -> list[Flag]:
    ref, scene = cmp.ref, cmp.scene
    out: list[Flag] = []
    small = np.zeros_like(mask)
    for region in regions(mask):
        area = int(region.sum())
        if area < MIN_AREA:
            small |= region
            continue
        out.append(
            Flag(
                category,
                name,
                "region",
                area,
                bounding_box(region),
                sides(scene, region, ref.prim, ref.surface, other_ids, label),
                mask=region,
            )
        )
    if small.sum() > SCATTER_RATE * mask.size:
        out.append(
            Flag(
                category,
                name,
                "scattered",
                int(small.sum()),
                bounding_box(small),
                sides(scene, small, ref.prim, ref.surface, other_ids, label),
                mask=small,
                detail=f"{int(small.sum())} isolated pixels (more than {100 * SCATTER_RATE:.2f} % of the image)",
            )
        )
    return out


def _shade(cmp: Comparison, pov: Output, faults: tuple[str, ...], outside: OutsideRenders) -> None:
    """Shading against POV-Ray, where the IDs agree: each mismatching pixel is first tried
    against the specular cut (the reference at blinn), then against coincident surfaces
    (POV-Ray nudged), and what is left is attributed to a term."""
    ref, scene = cmp.ref, cmp.scene
    ssim, ssim_map = metrics.ssim(ref.colour, pov.colour)
    flip, flip_map = metrics.flip(ref.colour, pov.colour)
    diff = np.abs(np.clip(ref.colour, 0, 1) - pov.colour).max(axis=2)
    cmp.shading = Shading(
        ssim, flip, metrics.abs_diff_stats(ref.colour, pov.colour, SHADING_THRESHOLD), ssim_map, flip_map, diff
    )
    pov_ids, pov_colour = pov.ids, pov.colour
    pov_nudge = diagnose.nudge_for(scene, limits.precision_units("pov", scene)) or diagnose.NUDGE
    explained = cmp.nudged_regions.get("pov")
    if explained is not None and explained.any():
        # where the IDs are explained as coincident surfaces, shading is compared with the
        # nudged render, which shows the reference's surface
        nudged = outside.get("pov", pov_nudge, shaded=True)
        if nudged.ok and nudged.colour is not None:
            pov_ids = np.where(explained, nudged.ids, pov.ids)
            pov_colour = np.where(explained[..., None], nudged.colour, pov.colour)
            diff = np.abs(np.clip(ref.colour, 0, 1) - pov_colour).max(axis=2)
    mask = (ref.prim == pov_ids) & ~edge_band(ref.prim) & (diff > SHADING_THRESHOLD)
    if not mask.any():
        return
    label = LABELS["pov"]
    pov = dataclasses.replace(pov, ids=pov_ids, colour=pov_colour)

    blinn = render(
        scene, size=cmp.size, precision=cmp.precision, faults=faults, specular="blinn", max_memory=cmp.max_memory
    ).colour
    # the cut explains a pixel only where it is predicted to matter (an explanation must
    # match a prediction: a cut at another threshold is not the thesis's cut)
    cut_region = diagnose.specular_cut_region(scene, cmp.size, ref)
    spec = mask & ~_differ(blinn, pov.colour) & cut_region
    rest = mask & ~spec
    coincident = np.zeros_like(mask)
    if rest.any():
        nudged = outside.get("pov", pov_nudge, shaded=True)
        if nudged.ok and nudged.colour is not None:
            coincident = rest & ~_differ(blinn, nudged.colour) & _differ(pov.colour, nudged.colour)
            rest &= ~coincident
    tolerant = np.zeros_like(mask)
    if rest.any():
        tolerant = _pov_tolerances(cmp, faults, blinn, pov.colour, rest)
        rest &= ~tolerant
    for sub, diagnosis, detail in (
        (
            spec,
            "specular cut",
            "the reference at --specular blinn agrees: the thesis's cut at N.H <= 0.6, "
            "which POV-Ray cannot express (the translation's documented deviation)",
        ),
        (
            coincident,
            "coincident surfaces in shadow rays",
            f"POV-Ray with --nudge {pov_nudge:.3g} agrees: shadow feelers pass coincident faces differently",
        ),
        (
            tolerant,
            limits.Limit.POV_TOLERANCES.value,
            "the reference with POV-Ray's absolute tolerances agrees (a blocker within "
            f"{POV_SHADOW_TOLERANCE:g} of the point or the lamp casts no shadow, no hit nearer than "
            f"{POV_MIN_HIT:g}, no sphere, plane or polygon hit farther than {POV_MAX_DISTANCE:g} along any ray; "
            f"{limits.SOURCES[limits.Limit.POV_TOLERANCES]}): this scene is {scene_extent(scene)[0]:.3g} across, "
            f"seen from up to {float(cmp.ref.depth.max()):.3g}",
        ),
    ):
        for flag in _region_flags(cmp, "shading", "pov", sub, pov.ids, label):
            flag.diagnosis, flag.explained, flag.detail = diagnosis, True, detail
            cmp.flags.append(flag)
    flags = _region_flags(cmp, "shading", "pov", rest, pov.ids, label)
    if not flags:
        return
    variants = {}
    for term, opts in diagnose.term_variants(scene).items():
        if opts == {"terms_off": ("shadows",)} and cmp.blinn_unshadowed is not None:
            variants[term] = cmp.blinn_unshadowed  # rendered already by the cut check
            continue
        opts = dict(opts)
        s = opts.pop("scene", scene)
        variants[term] = render(
            s,
            size=cmp.size,
            precision=cmp.precision,
            faults=faults,
            specular="blinn",
            max_memory=cmp.max_memory,
            **opts,
        ).colour
    selective = diagnose.selective_terms(blinn, variants, ref.prim != -1)
    for flag in flags:
        diagnose.diagnose_shading(flag, blinn, pov.colour, variants, selective)
        cmp.flags.append(flag)
