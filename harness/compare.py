"""One scene rendered every way and compared: classification (ID maps) against each
other renderer, shading against POV-Ray, flags with diagnoses."""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import numpy as np
from scipy import ndimage

from reference_renderer.program import POV_MAX_DISTANCE, POV_MIN_HIT, POV_SHADOW_TOLERANCE
from scenes import Scene, transform
from scenes.geometry import scene_extent
from scenes.request import RenderRequest, Specular, Term

from . import diagnose, limits, metrics, plausibility, silhouette
from .flags import (
    EDGE_BAND_RATE,
    MIN_AREA,
    SCATTER_RATE,
    SHADING_THRESHOLD,
    Category,
    Diagnosis,
    Flag,
    Kind,
    bounding_box,
    cutting_deviation,
    edge_band,
    light_path_band,
    regions,
    sides,
    slab_band,
    tessellation_band,
)
from .renderers import BUILTIN, FULL, UNDECIDED, RenderCache, Renderer, RendererModel, RenderOutput, builtin
from .renderers.openscad import BLANK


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
    #: what was asked of every renderer (its size filled in)
    request: RenderRequest
    #: the reference's render
    ref: RenderOutput
    #: every renderer by name, the reference first
    renderers: dict[str, Renderer]
    #: the other renderers' renders
    outputs: dict[str, RenderOutput] = field(default_factory=dict)
    #: every render made for this comparison (the diagnoses' variants and nudges too)
    cache: RenderCache = field(default_factory=RenderCache, repr=False)
    classification: dict[str, Classification] = field(default_factory=dict)
    #: the reference's colour against POV-Ray's
    shading: Shading | None = None
    flags: list[Flag] = field(default_factory=list)
    timings: dict[str, float] = field(default_factory=dict)
    #: the other renderers' documented limits as predicted regions (harness/limits.py)
    predictions: list[limits.Prediction] = field(default_factory=list)
    #: per renderer, the pixels explained as coincident surfaces: compared again, IDs and
    #: shading, against that renderer's nudged render (an explanation must not hide a fault)
    nudged_regions: dict[str, np.ndarray] = field(default_factory=dict, repr=False)
    #: the model the reference renders here (renderers/model.py): the full thesis model, or
    #: in :meth:`under` a renderer's declared one
    model: RendererModel = FULL

    @property
    def size(self) -> tuple[int, int]:
        return self.request.size

    @property
    def precision(self) -> str:
        return self.request.precision.value

    @property
    def faults(self) -> frozenset[str]:
        return self.request.faults

    def label(self, name: str) -> str:
        """The renderer ``name`` as people call it (``POV-Ray``)."""
        return self.renderers[name].label if name in self.renderers else name

    @property
    def labels(self) -> dict[str, str]:
        return {name: r.label for name, r in self.renderers.items()}

    def reference(self, scene: Scene | None = None, **changes) -> RenderOutput:
        """The reference's render of this scene (or ``scene``) with ``changes`` to the
        request (cached), of this comparison's :attr:`model`."""
        scene = scene if scene is not None else self.scene
        scene, request = self.model.apply(scene, self.request.replace(**changes))
        return self.cache.render(self.renderers["ref"], scene, request)

    def under(self, model: RendererModel) -> Comparison:
        """This comparison as a renderer declaring ``model`` is judged: the reference renders
        that model (:meth:`reference`, and :attr:`ref` its render), everything else (the
        flags, the figures, the cache) is shared with this one."""
        if model == self.model:
            return self
        view = dataclasses.replace(self, model=model)
        view.ref = view.reference()
        return view

    def render(self, name: str, **changes) -> RenderOutput:
        """Renderer ``name``'s render of this scene with ``changes`` to the request (cached),
        seen through the scene's XRANGE x YRANGE window (:func:`in_window`)."""
        out = self.cache.render(self.renderers[name], self.scene, self.request.replace(**changes))
        return in_window(out, self.scene, self.size)

    def rendered(self, name: str, **changes) -> RenderOutput | None:
        """That render if it was made already, else None."""
        out = self.cache.peek(self.renderers[name], self.scene, self.request.replace(**changes))
        return None if out is None else in_window(out, self.scene, self.size)

    @property
    def failures(self) -> dict[str, str]:
        """Renderers that could not run, with why."""
        return {k: o.failure for k, o in self.outputs.items() if o.failure}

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
            "renderers": {
                name: {"label": r.label, "version": _version(self, name), "model": model_of(r).describe()}
                for name, r in self.renderers.items()
            },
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


def in_window(out: RenderOutput, scene: Scene, size: tuple[int, int]) -> RenderOutput:
    """``out`` with everything outside the scene's XRANGE x YRANGE window cleared, as the
    reference draws it (thesis §5: only the window is traced; black, background outside).
    POV-Ray, OpenSCAD and the mesh always draw the whole frame (found by fuzzing: a window
    flagged the whole frame outside it); a renderer of your own may do either."""
    from scenes import pixel_window

    i0, i1, j0, j1 = pixel_window(scene.resolution, size)
    if (i0, i1, j0, j1) == (0, size[0], 0, size[1]) or not out.ok:
        return out
    outside = np.ones((size[1], size[0]), bool)
    outside[j0:j1, i0:i1] = False
    changes = {}
    for name, fill in (("colour", 0.0), ("ids", -1), ("surface", 0), ("depth", 0.0), ("normal", 0.0), ("path", 0)):
        a = getattr(out, name)
        if a is not None and a.shape[:2] == outside.shape:
            a = a.copy()
            a[outside] = fill
            changes[name] = a
    return dataclasses.replace(out, **changes)


def _version(cmp: Comparison, name: str) -> str:
    out = cmp.ref if name == "ref" else cmp.outputs.get(name)
    return out.version if out is not None else ""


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


def _renderers(renderers: Sequence[str | Renderer]) -> dict[str, Renderer]:
    """Renderers by name, the reference first (the built-in one when none is given)."""
    out = {}
    for r in renderers:
        r = builtin(r) if isinstance(r, str) else r
        out[r.name] = r
    ref = out.pop("ref", None) or builtin("ref")
    return {"ref": ref, **out}


def compare(
    scene: Scene,
    request: RenderRequest | None = None,
    renderers: Sequence[str | Renderer] = BUILTIN,
    *,
    cache: RenderCache | None = None,
    progress: Callable[[str], None] | None = None,
) -> Comparison:
    """Render ``scene`` every way at one size and compare (see the module docstring).

    Parameters
    ----------
    scene : Scene
    request : RenderRequest, optional
        What every renderer is asked for (its defaults when None; the size defaults to the
        scene's). Its planted faults are the reference's.
    renderers : sequence of names or renderers
        Built-in names (``ref``, ``pov``, ``scad``, ``mesh``) or renderer objects (a user's
        :class:`~harness.renderers.ExternalRenderer`); the reference is always included, and
        a :class:`~harness.renderers.Reference` given here sets its memory limit and device.
    cache : RenderCache, optional
        Renders to reuse and add to (a self-test shares one across its faults).
    progress : callable, optional
        Called with each renderer's name when its render is done.
    """
    request = (request or RenderRequest()).resolved(scene)
    named = _renderers(renderers)
    check_memory(request.size, getattr(named["ref"], "max_memory", None))
    tick = progress or (lambda _: None)
    t0 = time.perf_counter()
    cmp = Comparison(scene, request, RenderOutput("ref"), named, cache=cache if cache is not None else RenderCache())
    cmp.ref = cmp.reference()
    cmp.timings["ref"] = time.perf_counter() - t0
    tick("ref")
    for name in list(named)[1:]:
        out = cmp.render(name)
        cmp.outputs[name] = out
        cmp.timings[name] = out.seconds
        tick(name)
    _blank_outputs(cmp)
    for name, out in cmp.outputs.items():
        if out.ok and out.ids is not None:
            _classify(cmp.under(model_of(named[name])), name, out)
    _plausibility(cmp)
    _specular_cut_check(cmp)
    pov = cmp.outputs.get("pov")
    if pov is not None and pov.ok and pov.colour is not None:
        _shade(cmp, pov)
    for name, out in cmp.outputs.items():
        model = model_of(named[name])
        if name not in BUILTIN and out.ok and out.colour is not None and model.shaded:
            _shade_against_reference(cmp.under(model), name, out)
    cmp.timings["total"] = time.perf_counter() - t0
    return cmp


def model_of(renderer: Renderer) -> RendererModel:
    """What ``renderer`` declares it models (renderers/model.py; the full model if nothing)."""
    return getattr(renderer, "model", FULL)


def _blank_outputs(cmp: Comparison) -> None:
    """A renderer that drew nothing (OpenSCAD's blank preview, its exit code 0) has failed
    where some pixel must show a primitive (:func:`_required_pixels`); where none must (a CSG
    result that is empty, a primitive too small for the tessellation, a frame wholly
    predicted), it is right."""
    from scenes import pixel_window

    window = pixel_window(cmp.scene.resolution, cmp.size)
    i0, i1, j0, j1 = window
    shown = int((cmp.ref.ids[j0:j1, i0:i1] >= 0).sum())
    for name, out in cmp.outputs.items():
        if out.ok and out.timings.get("blank") and shown and _required_pixels(cmp, name, out, window):
            why = f"{name} failed on {cmp.scene.name}: {BLANK}, where the reference shows {shown} pixels of primitives"
            cmp.outputs[name] = dataclasses.replace(out, failure=why)  # the cached render stays as it was


def _required_pixels(cmp: Comparison, name: str, out: RenderOutput, window: tuple[int, int, int, int]) -> int:
    """Pixels of the window that renderer ``name`` must show a primitive at: none where its
    whole frame is predicted (OpenSCAD with the eye inside a primitive: OpenCSG with the
    camera inside, limits.py); for a tessellated renderer, those the reference shows with
    the primitives that add to a solid shrunk by their deviation (the smallest picture
    between the tessellation's bounds, ``transform.inscribed``: found by fuzzing, two
    spheres intersected in a one-pixel lens that OpenSCAD's inscribed polygons left empty);
    else every pixel the reference shows."""
    i0, i1, j0, j1 = window
    if name == "scad" and limits.primitives_around_eye(cmp.scene):
        return 0
    if not out.deviation:
        return int((cmp.ref.ids[j0:j1, i0:i1] >= 0).sum())
    inner = cmp.reference(scene=transform.inscribed(cmp.scene, out.deviation, 1))
    return int((inner.ids[j0:j1, i0:i1] >= 0).sum())


def _classify(cmp: Comparison, name: str, out: RenderOutput) -> None:
    scene, ref = cmp.scene, cmp.ref
    decided = out.ids != UNDECIDED  # pixels whose colour names no primitive for sure are left out
    mismatch = (ref.ids != out.ids) & decided
    band = edge_band(ref.ids)
    tess = (
        tessellation_band(scene, ref.ids, out.ids, out.deviation_px, ref.depth)
        if out.deviation_px
        else np.zeros_like(band)
    )
    far = slab_band(scene, cmp.size, ref.ids, ref.depth, out.slabs) if out.slabs else np.zeros_like(band)
    for prediction in _limit_predictions(cmp, name):
        cmp.predictions.append(prediction)
        far = far | prediction.mask
    if name == "pov":  # POV-Ray's absolute lengths: its render of the rescaled scene names these right
        rescaled, detail = _pov_rescaled(cmp, None, mismatch & ~(tess | far))
        for flag in _region_flags(cmp, Category.CLASSIFICATION, name, rescaled & ~band, out.ids):
            flag.diagnosis, flag.explained, flag.detail = Diagnosis.POV_ABSOLUTE_SIZE, True, detail
            cmp.flags.append(flag)
        far = far | rescaled  # nor do the edge checks look there again (the band's pixels too)
    predicted = band | tess | far
    region_flags = _region_flags(cmp, Category.CLASSIFICATION, name, mismatch & ~predicted, out.ids)
    # the band's share of disagreement, away from the flagged regions (they have their own edges)
    near_flags = np.zeros_like(band)
    for f in region_flags:
        near_flags |= f.mask
    if near_flags.any():
        near_flags = ndimage.binary_dilation(near_flags, iterations=3)
    plain_band = band & ~tess & ~far & ~near_flags
    precision = limits.precision_units(name, scene)
    nudge = diagnose.nudge_for(scene, precision) or 0.0
    nudges = "nudge" in cmp.renderers[name].honours
    tried = cmp.rendered(name, nudge=nudge, shaded=False) if nudge and nudges else None
    # the nudge decides coincident surfaces in the band too (found by fuzzing: two boxes sharing a
    # face, intersected, which POV-Ray shows as a hole and, nudged, as a face); the crossing search
    # runs only when no nudged render exists yet
    tied = nudge and nudges and tried is None
    if tied and diagnose.coincident_pixels(scene, cmp.size, mismatch & band & ~far, ref.depth, precision)[0].any():
        tried = cmp.render(name, nudge=nudge, shaded=False)
    # a pixel whose two names are primitives both passing through the visible point is a tie
    # of coincident surfaces, not a moved edge (found by fuzzing: a box a few pixels across
    # flush with its subtrahend is all edge band); nor is one the nudge changes
    shifted = mismatch & plain_band & ~_moved_by_nudge(out, tried)
    if shifted.any():
        shifted &= ~diagnose.united_pixels(scene, shifted, ref, out.ids, precision, union=False)
    rate = float(shifted.sum() / max(plain_band.sum(), 1))
    cmp.classification[name] = Classification(
        name,
        metrics.id_agreement(ref.ids, out.ids, decided),
        metrics.silhouette_iou(ref.ids, out.ids),
        float((mismatch & predicted).sum() / max(mismatch.sum(), 1)),
        rate,
        mismatch,
        predicted,
        undecided=int((~decided).sum()),
    )
    label = cmp.label(name)

    def nudged() -> np.ndarray | None:
        o = cmp.render(name, nudge=nudge, shaded=False) if nudges else None
        return o.ids if o is not None and o.ok else None

    def nudged_reference() -> np.ndarray:
        return cmp.reference(scene=transform.nudge(scene, nudge, scene_extent(scene)[0])).ids

    for flag in region_flags:
        # isolated pixels too (found by fuzzing: a box inside another, sharing three faces, whose
        # two names the renderers give the shared faces pixel by pixel along the inner box's edge)
        if flag.kind in (Kind.REGION, Kind.SCATTERED):
            diagnose.diagnose_classification(
                scene, cmp.size, flag, ref, out.ids, nudged if nudges else None, precision, nudged_reference
            )
        cmp.flags.append(flag)
        if flag.diagnosis is Diagnosis.COINCIDENT_SURFACES:
            cmp.nudged_regions[name] = cmp.nudged_regions.get(name, np.zeros_like(band)) | flag.mask
    if name in cmp.nudged_regions and nudged() is not None:
        cmp.flags.extend(_after_nudge(cmp, name, cmp.nudged_regions[name], out.ids, nudged(), nudge, far | ~decided))
    cmp.flags.extend(_edge_shifts(cmp, name, out, far | ~decided, tried, precision))
    if rate > EDGE_BAND_RATE:
        m = mismatch & plain_band
        flag = Flag(
            Category.CLASSIFICATION,
            name,
            Kind.EDGE_BAND,
            int(m.sum()),
            bounding_box(m),
            sides(scene, m, ref.ids, ref.surface, out.ids, label),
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
    left = zone & (nudged != ref.ids) & (nudged != UNDECIDED) & ~predicted & ~edge_band(nudged)
    flags = _region_flags(cmp, Category.CLASSIFICATION, name, left, nudged)
    for flag in flags:
        flag.detail = (
            f"where coincident surfaces were found, {cmp.label(name)} with --nudge {nudge:.3g} still disagrees: "
            "the coincidence does not account for these pixels"
        )
    return flags


def _moved_by_nudge(out: RenderOutput, nudged: RenderOutput | None) -> np.ndarray:
    """Pixels (and their neighbours) whose ID the nudged render changes: which of coincident
    surfaces shows there is the question the coincidence diagnosis answers, not an edge's place."""
    if nudged is None or not nudged.ok or nudged.ids is None:
        return np.zeros(out.ids.shape, bool)
    moved = nudged.ids != out.ids
    return ndimage.binary_dilation(moved, iterations=1) if moved.any() else moved


def _edge_shifts(
    cmp: Comparison,
    name: str,
    out: RenderOutput,
    predicted: np.ndarray,
    nudged: RenderOutput | None,
    precision: float,
) -> list[Flag]:
    """Flag each primitive whose silhouette has moved, on average, by more than a
    renderer of that kind may move it (harness/silhouette.py): a share of disagreeing
    edge-band pixels does not see a sphere drawn 1 % too large. Left out: the predicted
    regions, the flagged regions and their edges, and where a coincidence was tested,
    every pixel the nudge changes (which surface is in front there is the question the
    coincidence diagnosis answers), and every pixel whose two names are primitives both
    passing through the reference's visible point within ``precision`` (the renderer's,
    harness/limits.py), as in the edge band's rate (found by
    fuzzing: the inner one of two boxes sharing three faces seemed to move by 0.07 px
    where the renderers name the shared faces either way along its edge)."""
    ref = cmp.ref
    flagged = np.zeros_like(predicted)
    for f in cmp.flags:
        if f.renderer == name and f.category is Category.CLASSIFICATION and f.mask is not None:
            flagged |= f.mask
    ignore = predicted | (ndimage.binary_dilation(flagged, iterations=3) if flagged.any() else flagged)
    ignore |= _moved_by_nudge(out, nudged)
    ignore |= diagnose.united_pixels(cmp.scene, ref.ids != out.ids, ref, out.ids, precision, union=False)
    flags, envelope = [], None
    for shift in silhouette.shifts(ref.ids, out.ids, ignore):
        k = shift.prim
        m = ((ref.ids == k) != (out.ids == k)) & ~ignore
        deviation = silhouette.neighbour_deviation(ref.ids, out.ids, k, out.deviation_px)
        if out.deviation_px:
            deviation = max(deviation, cutting_deviation(cmp.scene, m, ref.ids, ref.depth, out.deviation_px))
        limit = silhouette.allowed(deviation)
        if abs(shift.pixels) > limit and out.deviation:  # judged again without what tessellation explains
            if envelope is None:
                envelope = _tessellation_envelope(cmp, out)
            again = [s for s in silhouette.shifts(ref.ids, out.ids, ignore | envelope) if s.prim == k]
            shift = again[0] if again else dataclasses.replace(shift, pixels=0.0)
        if abs(shift.pixels) <= limit:
            continue
        prim = cmp.scene.primitives[k]
        way = "outside" if shift.pixels > 0 else "inside"
        flags.append(
            Flag(
                Category.CLASSIFICATION,
                name,
                Kind.EDGE_SHIFT,
                int(m.sum()),
                bounding_box(m),
                sides(cmp.scene, m, ref.ids, ref.surface, out.ids, cmp.label(name)),
                mask=m,
                detail=f"{prim.name}'s silhouette lies on average {abs(shift.pixels):.3f} px {way} {cmp.label(name)}'s "
                f"along {shift.length} px of edge ({shift.area:+d} px of area); at most {limit:.3f} px expected "
                "(harness/silhouette.py): the primitive is drawn at another size or place",
            )
        )
    return flags


def _tessellation_envelope(cmp: Comparison, out: RenderOutput) -> np.ndarray:
    """Pixels where a tessellated renderer's ID differs from the reference's but matches the
    reference's render of a scene at either end of what its tessellation may draw
    (``transform.inscribed``: the primitives that add to a solid shrunk by their deviation, or
    the subtracted ones): an inscribed polygon moves an edge inward by anything from nothing
    to its sagitta, so along a straight edge on the pixel grid (a cylinder's side seen
    square) a whole row of pixel centres flips or none does, a mean displacement of one
    pixel per row that no allowance of a fraction of a pixel covers (found by fuzzing).
    A fault that moves the reference's edge farther than the tessellation does stays."""
    agree = np.zeros(out.ids.shape, bool)
    for polarity in (1, -1):
        scene = transform.inscribed(cmp.scene, out.deviation, polarity)
        if scene != cmp.scene:
            agree |= cmp.reference(scene=scene).ids == out.ids
    return agree & (cmp.ref.ids != out.ids)


def _specular_cut_check(cmp: Comparison) -> None:
    """Check the reference's specular cut against its prediction pixel by pixel
    (diagnose.specular_cut_violations): POV-Ray has no cut, so a cut at a lower threshold
    would move the reference towards it and pass every comparison. Both renders are at
    RDEPTH 1, so the light they differ by is the visible hit's alone and must equal the
    prediction both ways: with reflection a cut at a higher threshold removes more light
    than predicted, which reflected highlights would otherwise hide (found by the
    self-test: ``specular-cut-high`` on ``scenes/unseen/mirror_corridor.rt``)."""
    scene = cmp.scene
    if not scene.lamps or not any(max(m.spcrfl) > 0 for m in scene.materials):
        return
    direct = _direct(scene)
    unshadowed = {
        spec: cmp.reference(scene=direct, specular=spec, terms_off={Term.SHADOWS}, aovs=False).colour
        for spec in Specular
    }
    bad = diagnose.specular_cut_violations(
        direct, cmp.size, cmp.ref, unshadowed[Specular.THESIS], unshadowed[Specular.BLINN]
    )
    bad &= ~edge_band(cmp.ref.ids)
    for flag in _region_flags(cmp, Category.SHADING, "ref", bad, cmp.ref.ids):
        flag.detail = (
            "the reference's specular cut is not the thesis's: without shadows, its blinn render minus its thesis "
            f"render differs from the light the cut at N.H <= {diagnose.SPECULAR_CUT} removes (predicted from the "
            "AOVs and the lamps) by more than "
            f"{diagnose.CUT_CHECK_TOLERANCE:g} here"
        )
        cmp.flags.append(flag)


def _pov_tolerances(cmp: Comparison, blinn: np.ndarray, pov_colour: np.ndarray, rest: np.ndarray) -> np.ndarray:
    """The pixels of ``rest`` that POV-Ray's absolute shadow and minimum-hit tolerances
    explain: where the reference at blinn, re-rendered with them, changes and agrees with
    POV-Ray. The pixels where the tolerances change the picture are recorded as a
    prediction (an explanation must match one: a fault there still differs from POV-Ray).
    With the eye inside a solid both renders follow POV-Ray's rules there too (found by
    fuzzing: a scene 1e-4 across seen from inside a PLANE needed both)."""
    ref, scene = cmp.ref, cmp.scene
    # with the eye inside a solid, on top of POV-Ray's rules there (_pov_inside_solid)
    inside = bool(limits.solids_around_eye(scene))
    emulated = cmp.reference(specular=Specular.BLINN, aovs=False, pov_tolerances=True, pov_inside=inside).colour
    if inside:
        blinn = cmp.reference(specular=Specular.BLINN, aovs=False, pov_inside=True).colour
    region = _differ(emulated, blinn) & (ref.ids >= 0)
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


def _pov_inside_solid(cmp: Comparison, pov_colour: np.ndarray, rest: np.ndarray) -> tuple[np.ndarray, str]:
    """The pixels of ``rest`` that POV-Ray's shading inside a solid explains, and the
    evidence: inside the predicted region (limits.inside_solid_region: the eye inside a
    solid), where the reference at blinn re-rendered with POV-Ray's two rules agrees with
    POV-Ray."""
    region, names = limits.inside_solid_region(cmp.scene, cmp.ref, cmp.size)
    if not (rest & region).any():
        return np.zeros_like(rest), ""
    cmp.predictions.append(
        limits.Prediction(
            limits.Limit.POV_INSIDE_SOLID,
            "pov",
            region,
            f"the eye lies inside the solid of {', '.join(names)}: the {int(region.sum())} pixels showing a "
            "surface are reached by rays inside it",
        )
    )
    emulated = cmp.reference(specular=Specular.BLINN, aovs=False, pov_inside=True).colour
    detail = (
        "the reference with POV-Ray's rules inside a solid (normals turned towards the ray, a feeler blocked only "
        f"by a surface it crosses) agrees: the eye is inside the solid of {', '.join(names)}, where the thesis's "
        "reading keeps normals outward and lets a solid block a feeler that runs inside it "
        f"({limits.SOURCES[limits.Limit.POV_INSIDE_SOLID]})"
    )
    return rest & region & ~_differ(emulated, pov_colour), detail


def _pov_dropped_polygons(
    cmp: Comparison, blinn: np.ndarray, pov_colour: np.ndarray, rest: np.ndarray
) -> tuple[np.ndarray, str]:
    """The pixels of ``rest`` that POV-Ray's leaving out its degenerate polygons explains
    beyond their own pixels (their shadows and reflections: limits.pov_polygon_degenerate,
    polygon.cpp Compute_Polygon), and the evidence: where the reference at blinn without
    those polygons changes and agrees with POV-Ray."""
    scene = cmp.scene
    names = {p.name for p in scene.primitives if p.kind == "POLYGON" and limits.pov_polygon_degenerate(p.vertices)}
    in_csg = {n for line in scene.csg for n in (line.left, line.right)}
    if not names or names & in_csg or not rest.any():
        return np.zeros_like(rest), ""
    without = dataclasses.replace(scene, primitives=tuple(p for p in scene.primitives if p.name not in names))
    emulated = cmp.reference(scene=without, specular=Specular.BLINN, aovs=False).colour
    region = _differ(emulated, blinn) & (cmp.ref.ids >= 0)
    detail = (
        f"the reference without {', '.join(sorted(names))}, which POV-Ray calls degenerate and never draws, agrees: "
        f"their shadows and reflections are missing too ({limits.SOURCES[limits.Limit.POV_POLYGON_DEGENERATE]})"
    )
    return rest & region & ~_differ(emulated, pov_colour), detail


#: Scenes whose size lies outside these bounds are far from the lengths POV-Ray's absolute
#: tolerances are set for (MIN_ISECT_DEPTH 1e-4, SHADOW_TOLERANCE 1e-3, DEPTH_TOLERANCE 1e-6
#: of its shape tests, MAX_DISTANCE 1e7: configbackend.h, trace.cpp, the shapes' .cpp files).
POV_SIZE_RANGE = (0.1, 1e3)


def _pov_rescaled(cmp: Comparison, blinn: np.ndarray | None, rest: np.ndarray) -> tuple[np.ndarray, str]:
    """The pixels of ``rest`` that POV-Ray's absolute lengths explain, and the evidence: for
    a scene far from unit size (:data:`POV_SIZE_RANGE`), POV-Ray's render of the same scene
    scaled to unit size, eye and lamps with it, agrees with the reference (at blinn) there. The
    reference does not depend on the scale (its tolerances are relative: the metamorphic
    check "scale scene and eye"), so a fault of it stays where it was; POV-Ray's documented
    absolute tolerances are what the scale changes (found by fuzzing: 14 of 20 open POV-Ray
    findings of scenes 1e-4 across agreed once scaled, beyond what the tolerances emulated
    by ``pov_tolerances`` cover). ``blinn`` None: the IDs alone (a classification flag). With
    the eye inside a solid the reference follows POV-Ray's rules there (``pov_inside``), which
    the scale does not change."""
    size = scene_extent(cmp.scene)[0]
    if not rest.any() or POV_SIZE_RANGE[0] <= size <= POV_SIZE_RANGE[1]:
        return np.zeros_like(rest), ""
    scaled = transform.similarity(cmp.scene, 1.0 / size)
    out = cmp.cache.render(cmp.renderers["pov"], scaled, cmp.request)
    if not out.ok or out.colour is None:
        return np.zeros_like(rest), ""
    out = in_window(out, cmp.scene, cmp.size)
    agree = rest & (out.ids == cmp.ref.ids)
    if blinn is not None:
        if limits.solids_around_eye(cmp.scene):  # POV-Ray's rules inside a solid hold at any scale
            blinn = cmp.reference(specular=Specular.BLINN, aovs=False, pov_inside=True).colour
        agree &= ~_differ(blinn, out.colour)
    detail = (
        f"POV-Ray's render of this scene scaled by {1.0 / size:.3g} to unit size (eye and lamps with it) agrees "
        f"here: this scene, {size:.3g} across, is far from the lengths POV-Ray's absolute tolerances are set for "
        "(MIN_ISECT_DEPTH 1e-4, SHADOW_TOLERANCE 1e-3, DEPTH_TOLERANCE 1e-6, MAX_DISTANCE 1e7), and the reference "
        "does not depend on the scale"
    )
    return agree, detail


#: The evidence of the thesis's cut at reflected hits.
REFLECTED_CUT_DETAIL = (
    "the reference at --specular blinn agrees, and with RDEPTH 1 its thesis and blinn renders agree here: "
    "the light the two specular models differ by comes by reflection, from the thesis's cut at N.H <= 0.6 at "
    "a reflected hit (the cut at visible hits is predicted from the AOVs; a reflected hit has none)"
)


def _reflected_cut(cmp: Comparison, candidates: np.ndarray) -> np.ndarray:
    """The pixels of ``candidates`` (where the reference at blinn agrees with POV-Ray but the
    cut at the visible hit is not predicted) whose thesis-versus-blinn difference vanishes
    without reflection: the cut acts at a reflected hit. A cut at the wrong threshold still
    shows at visible hits (:func:`_specular_cut_check`)."""
    scene = cmp.scene
    if scene.environment.rdepth <= 1 or not candidates.any():
        return np.zeros_like(candidates)
    direct = _direct(scene)
    thesis = cmp.reference(scene=direct, aovs=False).colour
    blinn = cmp.reference(scene=direct, specular=Specular.BLINN, aovs=False).colour
    return candidates & ~_differ(thesis, blinn)


def _direct(scene: Scene) -> Scene:
    """``scene`` without reflection (RDEPTH 1): the visible hit's light alone."""
    if scene.environment.rdepth <= 1:
        return scene
    return dataclasses.replace(scene, environment=dataclasses.replace(scene.environment, rdepth=1))


def _differ(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Pixels whose colours differ by more than the shading threshold (largest channel)."""
    return np.abs(np.clip(a, 0, 1) - np.clip(b, 0, 1)).max(axis=2) > SHADING_THRESHOLD


def _plausibility(cmp: Comparison) -> None:
    """Flag every picture that does not show the scene (harness/plausibility.py): renderers
    that agree on empty sky would otherwise agree."""
    may, must, expect = plausibility.coverage(cmp.scene, cmp.size)
    pictures = {"ref": cmp.ref.ids}
    pictures.update({k: o.ids for k, o in cmp.outputs.items() if o.ok and o.ids is not None})
    for name, ids in pictures.items():
        foreground = (ids != -1) & (ids != UNDECIDED)
        # a renderer's documented limits (POV-Ray's maximum distance) excuse what it must miss
        excused = np.zeros_like(must)
        for prediction in cmp.predictions:
            if prediction.renderer == name:
                excused |= prediction.mask
        # another renderer must show what the reference shows of the primitives no CSG removes,
        # but for what its documented limits excuse (POV-Ray's dropped polygons)
        mine = expect if name == "ref" else expect & (cmp.ref.ids >= 0)
        why = plausibility.check(cmp.scene, cmp.size, foreground, may, must & ~excused, mine & ~excused)
        if why is None:
            continue
        mask = must & ~foreground if must.any() else foreground & ~may
        if not mask.any():
            mask = np.ones_like(foreground)
        cmp.flags.append(
            Flag(
                Category.CLASSIFICATION,
                name,
                Kind.PLAUSIBILITY,
                int(mask.sum()),
                bounding_box(mask),
                [],
                diagnosis=Diagnosis.UNEXPLAINED,
                detail=f"{cmp.label(name)} {why}",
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


def _region_flags(cmp: Comparison, category: Category, name: str, mask: np.ndarray, other_ids) -> list[Flag]:
    """The flags of ``mask`` against renderer ``name``: one per region of at least
    :data:`MIN_AREA` pixels, and the small ones together when there are many."""
    ref, scene, label = cmp.ref, cmp.scene, cmp.label(name)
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
                Kind.REGION,
                area,
                bounding_box(region),
                sides(scene, region, ref.ids, ref.surface, other_ids, label),
                mask=region,
            )
        )
    if small.sum() > SCATTER_RATE * mask.size:
        out.append(
            Flag(
                category,
                name,
                Kind.SCATTERED,
                int(small.sum()),
                bounding_box(small),
                sides(scene, small, ref.ids, ref.surface, other_ids, label),
                mask=small,
                detail=f"{int(small.sum())} isolated pixels (more than {100 * SCATTER_RATE:.2f} % of the image)",
            )
        )
    return out


def _shade(cmp: Comparison, pov: RenderOutput) -> None:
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
        nudged = cmp.render("pov", nudge=pov_nudge)
        if nudged.ok and nudged.colour is not None:
            pov_ids = np.where(explained, nudged.ids, pov.ids)
            pov_colour = np.where(explained[..., None], nudged.colour, pov.colour)
            diff = np.abs(np.clip(ref.colour, 0, 1) - pov_colour).max(axis=2)
    mask = (ref.ids == pov_ids) & ~edge_band(ref.ids) & (diff > SHADING_THRESHOLD)
    if not mask.any():
        return
    pov = dataclasses.replace(pov, ids=pov_ids, colour=pov_colour)

    blinn = cmp.reference(specular=Specular.BLINN).colour
    # the cut explains a pixel only where it is predicted to matter (an explanation must
    # match a prediction: a cut at another threshold is not the thesis's cut)
    cut_region = diagnose.specular_cut_region(scene, cmp.size, ref)
    spec = mask & ~_differ(blinn, pov.colour) & cut_region
    rest = mask & ~spec
    reflected_spec = _reflected_cut(cmp, rest & ~_differ(blinn, pov.colour))
    rest &= ~reflected_spec
    coincident = np.zeros_like(mask)
    if rest.any():
        nudged = cmp.render("pov", nudge=pov_nudge)
        if nudged.ok and nudged.colour is not None:
            coincident = rest & ~_differ(blinn, nudged.colour) & _differ(pov.colour, nudged.colour)
            rest &= ~coincident
    facing, facing_detail = _pov_inside_solid(cmp, pov.colour, rest)
    rest &= ~facing
    dropped, dropped_detail = _pov_dropped_polygons(cmp, blinn, pov.colour, rest)
    rest &= ~dropped
    tolerant = np.zeros_like(mask)
    if rest.any():
        tolerant = _pov_tolerances(cmp, blinn, pov.colour, rest)
        rest &= ~tolerant
    rescaled, rescaled_detail = _pov_rescaled(cmp, blinn, rest)
    rest &= ~rescaled
    path_edge = _on_light_path_edges(cmp, rest)
    rest &= ~path_edge
    for sub, diagnosis, detail in (
        (
            spec,
            Diagnosis.SPECULAR_CUT,
            "the reference at --specular blinn agrees: the thesis's cut at N.H <= 0.6, "
            "which POV-Ray cannot express (the translation's documented deviation)",
        ),
        (reflected_spec, Diagnosis.SPECULAR_CUT, REFLECTED_CUT_DETAIL),
        (
            coincident,
            Diagnosis.COINCIDENT_SHADOW_RAYS,
            f"POV-Ray with --nudge {pov_nudge:.3g} agrees: shadow feelers pass coincident faces differently",
        ),
        (
            tolerant,
            Diagnosis.POV_TOLERANCES,
            "the reference with POV-Ray's absolute tolerances agrees (a blocker within "
            f"{POV_SHADOW_TOLERANCE:g} of the point or the lamp casts no shadow, no hit nearer than "
            f"{POV_MIN_HIT:g}, no sphere, plane or polygon hit farther than {POV_MAX_DISTANCE:g} along any ray; "
            f"{limits.SOURCES[limits.Limit.POV_TOLERANCES]}): this scene is {scene_extent(scene)[0]:.3g} across, "
            f"seen from up to {float(cmp.ref.depth.max()):.3g}",
        ),
        (facing, Diagnosis.POV_INSIDE_SOLID, facing_detail),
        (dropped, Diagnosis.POV_DROPPED_POLYGON, dropped_detail),
        (rescaled, Diagnosis.POV_ABSOLUTE_SIZE, rescaled_detail),
        (path_edge, Diagnosis.LIGHT_PATH_EDGE, LIGHT_PATH_DETAIL),
    ):
        for flag in _region_flags(cmp, Category.SHADING, "pov", sub, pov.ids):
            flag.diagnosis, flag.explained, flag.detail = diagnosis, True, detail
            cmp.flags.append(flag)
    flags = _region_flags(cmp, Category.SHADING, "pov", rest, pov.ids)
    if not flags:
        return
    variants = _term_variants(cmp, Specular.BLINN)
    selective = diagnose.selective_terms(blinn, variants, ref.ids != -1)
    for flag in flags:
        diagnose.diagnose_shading(flag, blinn, pov.colour, variants, selective)
        cmp.flags.append(flag)


#: The evidence of a light-path-edge diagnosis.
LIGHT_PATH_DETAIL = (
    "the reference's light path changes between each of these pixels and a neighbour (what a "
    "reflected ray meets, which lamps' feelers are blocked, which checker tile shows): a reflection's, "
    "shadow's or tile's edge crosses the pixel, and which side its centre's secondary ray takes "
    "depends on rounding the renderers do not share, as a silhouette's does (harness/flags.py)"
)


def _on_light_path_edges(cmp: Comparison, mask: np.ndarray) -> np.ndarray:
    """The regions of ``mask`` (as flags group them) that lie wholly on the reference's
    light-path band (flags.light_path_band): a disagreement that reaches off the band is not
    an edge's, and none of it is explained (a fault changing a whole surface stays whole)."""
    out = np.zeros_like(mask)
    if cmp.ref.path is None or not mask.any():
        return out
    band = light_path_band(cmp.ref.path, cmp.ref.ids)
    for region in regions(mask):
        if not (region & ~band).any():
            out |= region
    return out


def _term_variants(cmp: Comparison, specular: Specular) -> dict[str, np.ndarray]:
    """The reference's colour with one term changed, per term (diagnose.term_variants)."""
    return {
        term: cmp.reference(scene=scene, specular=specular, **changes).colour
        for term, (scene, changes) in diagnose.term_variants(cmp.scene).items()
        if cmp.model.has(term)
    }


def _shade_against_reference(cmp: Comparison, name: str, out: RenderOutput) -> None:
    """A user's renderer's colour against the reference's, where their IDs agree (or, for a
    renderer without IDs, everywhere off the reference's edges). No documented limit of it is
    known, so what is explained is only what the reference's own picture leaves open (the
    light-path band, as the silhouette band); each other flag names the term that accounts
    for it, if one does (the specular cut among them: the reference at --specular blinn)."""
    ref = cmp.ref
    same = ref.ids == out.ids if out.ids is not None else np.ones_like(ref.ids, bool)
    mask = same & ~edge_band(ref.ids) & _differ(ref.colour, out.colour)
    other_ids = out.ids if out.ids is not None else ref.ids
    path_edge = _on_light_path_edges(cmp, mask)
    for flag in _region_flags(cmp, Category.SHADING, name, path_edge, other_ids):
        flag.diagnosis, flag.explained, flag.detail = Diagnosis.LIGHT_PATH_EDGE, True, LIGHT_PATH_DETAIL
        cmp.flags.append(flag)
    flags = _region_flags(cmp, Category.SHADING, name, mask & ~path_edge, other_ids)
    if not flags:
        return
    variants = _term_variants(cmp, Specular.THESIS)
    if cmp.model.has("specular cut"):
        variants = {"specular cut": cmp.reference(specular=Specular.BLINN).colour, **variants}
    selective = diagnose.selective_terms(ref.colour, variants, ref.ids != -1)
    for flag in flags:
        diagnose.diagnose_shading(flag, ref.colour, out.colour, variants, selective)
        cmp.flags.append(flag)
