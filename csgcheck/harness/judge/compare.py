"""One scene rendered every way and compared: the judge's last stage, which runs the others
(:mod:`csgcheck.harness.judge`: predict with :mod:`.limits` and the adapters' predictors,
compare with :mod:`.metrics`, :mod:`.silhouette` and :mod:`.plausibility`, find regions with
:mod:`.regions`, diagnose with :mod:`.diagnose`) and decides each flag's verdict and the
scene's status.

Every renderer is judged the same way, by no renderer's name (issue 21): its ID map against
the reference's (classification), its colour against the reference's where it declares a
shading (``model.shaded``), the reference rendering exactly the model the renderer declares
(``renderers/model.py``, :meth:`Comparison.under`). What is particular to a renderer comes
from its adapter: its documented limits as predictor objects (``renderers/predictor.py``:
regions predicted before comparing, explanations with their evidence after) and its
relative precision. What is left is flagged and diagnosed (``diagnose.py``)."""

from __future__ import annotations

import dataclasses
import functools
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import numpy as np
from scipy import ndimage

from csgcheck.harness.judge import allowance, cross, diagnose, limits, metrics, plausibility, silhouette, witness
from csgcheck.harness.judge.flags import (
    SCENE_TIES,
    SHADING_THRESHOLD,
    Category,
    Diagnosis,
    Flag,
    Kind,
    Status,
    Verdict,
)
from csgcheck.harness.judge.regions import (
    EDGE_BAND_RATE,
    MIN_AREA,
    SCATTER_RATE,
    bounding_box,
    cutting_deviation,
    edge_band,
    hit_points,
    light_path_band,
    regions,
    sides,
    slab_band,
    tessellation_band,
)
from csgcheck.harness.renderers import (
    BUILTIN,
    FULL,
    UNDECIDED,
    RenderCache,
    Renderer,
    RendererModel,
    RenderOutput,
    builtin,
    process,
)
from csgcheck.harness.renderers.interface import BLANK, LAMP, Witness, WitnessOutput
from csgcheck.harness.renderers.predictor import (
    ColourCase,
    Explanation,
    differ,
    direct,
    predictors_of,
    relative_precision_of,
)
from csgcheck.scenes import Scene, transform
from csgcheck.scenes.geometry import scene_extent
from csgcheck.scenes.request import RenderRequest, Specular, Term

#: Least share of the pixels showing the model that a renderer's comparison must have
#: compared, pixel by pixel, for its verdict to say anything (:class:`Coverage`): under it
#: the renderer is "not checked" on the scene, shown apart and never counted as agreeing.
COVERAGE_FLOOR = 0.25

#: Least share of the picture (the scene's window) the reference must show the model on
#: for a comparison to say anything: under it the scene is "not checked" (a camera that
#: missed the model, a model a few pixels across).
MIN_MODEL_SHARE = 0.002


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
    #: what was compared (:class:`Coverage`)
    coverage: Coverage = field(default_factory=lambda: Coverage(0, 0))
    #: how much of what was explained an independent renderer witnesses (judge/cross.py)
    witnessed: cross.WitnessCoverage | None = None


@dataclass(frozen=True)
class Coverage:
    """How much of a picture a comparison compared (issue 39): of the pixels showing the
    model in either picture (``shown``), those judged pixel by pixel (``compared``): not
    predicted (a renderer's documented limit, an adapter's explanation region), banded
    (the edge band, a tessellation or slab band), undecided or dropped as too small to
    flag."""

    compared: int
    shown: int

    @property
    def share(self) -> float:
        """``compared / shown``; 0 where nothing shows."""
        return self.compared / self.shown if self.shown else 0.0

    def checked(self) -> bool:
        """Whether enough was compared to say anything (:data:`COVERAGE_FLOOR`)."""
        return self.share >= COVERAGE_FLOOR

    def to_json(self) -> dict[str, object]:
        return {"share": self.share, "compared": self.compared, "shown": self.shown, "checked": self.checked()}


@dataclass
class Shading:
    """Reference colour (of the renderer's declared model) against one renderer's (IDs
    agreeing or not)."""

    ssim: float
    flip: float
    stats: dict[str, float]
    ssim_map: np.ndarray = field(repr=False)
    flip_map: np.ndarray = field(repr=False)
    diff_map: np.ndarray = field(repr=False)
    #: what was compared: where the IDs agree, off the edges and the predictions (:class:`Coverage`)
    coverage: Coverage = field(default_factory=lambda: Coverage(0, 0))
    #: how much of what was explained an independent renderer witnesses (judge/cross.py)
    witnessed: cross.WitnessCoverage | None = None
    #: for the other renderers' testimony (judge/cross.py): the pixels judged pixel by pixel
    #: (IDs agreeing, off the edge band and the predictions), the colour compared there (its
    #: nudged render's where coincident surfaces were found) and the reference's (of the
    #: renderer's model), the pixels an explanation took, and of them those a limit of the
    #: renderer's own took (no tie of the scene, flags.SCENE_TIES)
    judged: np.ndarray | None = field(default=None, repr=False)
    colour: np.ndarray | None = field(default=None, repr=False)
    base: np.ndarray | None = field(default=None, repr=False)
    waived: np.ndarray | None = field(default=None, repr=False)
    limits: np.ndarray | None = field(default=None, repr=False)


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
    #: the reference's colour against each renderer's whose colour is a shading
    shading: dict[str, Shading] = field(default_factory=dict)
    flags: list[Flag] = field(default_factory=list)
    timings: dict[str, float] = field(default_factory=dict)
    #: the other renderers' documented limits as predicted regions (csgcheck/harness/judge/limits.py)
    predictions: list[limits.Prediction] = field(default_factory=list)
    #: per renderer, the pixels explained as coincident surfaces: compared again, IDs and
    #: shading, against that renderer's nudged render (an explanation must not hide a fault)
    nudged_regions: dict[str, np.ndarray] = field(default_factory=dict, repr=False)
    #: the model the reference renders here (renderers/model.py): the full thesis model, or
    #: in :meth:`under` a renderer's declared one
    model: RendererModel = FULL
    #: per witness of the model the scene was imported from, what it saw and the pixels it
    #: was judged at, differs in silhouette and in depth at (judge/witness.py)
    witnesses: dict[str, tuple[WitnessOutput, tuple[np.ndarray, ...]]] = field(default_factory=dict, repr=False)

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

    def render(self, name: str, scene: Scene | None = None, **changes) -> RenderOutput:
        """Renderer ``name``'s render of this scene (or ``scene``, a transform of it with the
        same window) with ``changes`` to the request (cached), seen through the scene's
        XRANGE x YRANGE window (:func:`in_window`)."""
        scene = scene if scene is not None else self.scene
        out = self.cache.render(self.renderers[name], scene, self.request.replace(**changes))
        return in_window(out, self.scene, self.size)

    def precision_of(self, name: str) -> float:
        """How far (scene units) renderer ``name`` may misplace a surface in this scene (its
        adapter's relative precision at the scene's coordinates, csgcheck/harness/judge/limits.py)."""
        return limits.precision_units(relative_precision_of(self.renderers[name]), self.scene)

    def predicted_for(self, name: str, emulated: bool = True) -> np.ndarray:
        """Every pixel under a prediction made for renderer ``name`` (:attr:`predictions`);
        ``emulated`` False: only where it cannot show the exact picture at all (not where
        the reference under its rule stands in, ``Prediction.emulated``)."""
        out = np.zeros(self.ref.ids.shape, bool)
        for prediction in self.predictions:
            if prediction.renderer == name and (emulated or not prediction.emulated):
                out |= prediction.mask
        return out

    def nudge_of(self, name: str) -> float:
        """The nudge that tells coincident surfaces apart for renderer ``name`` (at least
        ``diagnose.NUDGE``; diagnose.nudge_for)."""
        return diagnose.nudge_for(self.scene, self.precision_of(name)) or diagnose.NUDGE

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
        return [f for f in self.flags if f.verdict is Verdict.UNEXPLAINED]

    @property
    def undecided(self) -> list[Flag]:
        """Flags where the renderer's precision cannot decide the question (flags.Verdict)."""
        return [f for f in self.flags if f.verdict is Verdict.UNDECIDED]

    def coverage(self, name: str) -> dict[Category, Coverage]:
        """What renderer ``name``'s comparison compared, per category it was judged in."""
        out = {}
        if name in self.classification:
            out[Category.CLASSIFICATION] = self.classification[name].coverage
        if name in self.shading:
            out[Category.SHADING] = self.shading[name].coverage
        return out

    @property
    def not_checked(self) -> dict[str, str]:
        """The renderers that ran but whose comparison compared too little, with why: a
        category judged on less than :data:`COVERAGE_FLOOR` of the model's pixels, or none."""
        out = {}
        for name, o in self.outputs.items():
            if not o.ok:
                continue
            low = [
                f"{c.value} {v.share:.1%} of {v.shown} px" for c, v in self.coverage(name).items() if not v.checked()
            ]
            if low or not self.coverage(name):
                compared = ", ".join(low) if low else "nothing"
                out[name] = f"compared {compared} (at least {COVERAGE_FLOOR:.0%} needed)"
        return out

    @property
    def model_share(self) -> float:
        """The share of the window the reference shows the model on."""
        from csgcheck.scenes import pixel_window

        i0, i1, j0, j1 = pixel_window(self.scene.resolution, self.size)
        window = self.ref.ids[j0:j1, i0:i1]
        return float((window >= 0).sum() / max(window.size, 1))

    @property
    def unchecked_reason(self) -> str | None:
        """Why this comparison says nothing, or None: the model on too few pixels
        (:data:`MIN_MODEL_SHARE`), or no renderer but the reference checked."""
        if self.model_share < MIN_MODEL_SHARE:
            shown = int((self.ref.ids >= 0).sum())
            return (
                f"the model shows on {shown} px ({self.model_share:.2%} of the picture), under the "
                f"{MIN_MODEL_SHARE:.1%} a comparison needs: is the camera on it?"
            )
        checked = [n for n, o in self.outputs.items() if o.ok and n not in self.not_checked]
        if not checked:
            return "no renderer but the reference was checked" + (
                f" ({'; '.join(f'{self.label(n)} {why}' for n, why in self.not_checked.items())})"
                if self.not_checked
                else ""
            )
        return None

    @property
    def status(self) -> Status:
        """The worst that holds (:class:`~.flags.Status`): a renderer failed, a flag
        unexplained, a flag undecided, nothing checked, flags all explained, or agree."""
        if self.failures:
            return Status.FAILED
        if self.unexplained:
            return Status.UNEXPLAINED
        if self.undecided:
            return Status.UNDECIDED
        if self.unchecked_reason is not None:
            return Status.NOT_CHECKED
        return Status.EXPLAINED if self.flags else Status.AGREE

    def to_json(self) -> dict[str, object]:
        return {
            "scene": self.scene.name,
            "size": list(self.size),
            "precision": self.precision,
            "status": self.status.value,
            "not_checked": {"scene": self.unchecked_reason, "renderers": self.not_checked},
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
                    "coverage": c.coverage.to_json(),
                    **({"witnessed": c.witnessed.to_json()} if c.witnessed is not None else {}),
                }
                for k, c in self.classification.items()
            },
            "shading": {
                name: {
                    "ssim": s.ssim,
                    "flip": s.flip,
                    **{f"absdiff_{k}": v for k, v in s.stats.items()},
                    "coverage": s.coverage.to_json(),
                    **({"witnessed": s.witnessed.to_json()} if s.witnessed is not None else {}),
                }
                for name, s in self.shading.items()
            },
            "witnesses": {name: _witness_json(self, name, *seen) for name, seen in self.witnesses.items()},
            "flags": [f.to_json() for f in self.flags],
            "predictions": [p.to_json() for p in self.predictions],
            "timings": self.timings,
        }


def in_window(out: RenderOutput, scene: Scene, size: tuple[int, int]) -> RenderOutput:
    """``out`` with everything outside the scene's XRANGE x YRANGE window cleared, as the
    reference draws it (thesis §5: only the window is traced; black, background outside).
    POV-Ray, OpenSCAD and the mesh always draw the whole frame (found by fuzzing: a window
    flagged the whole frame outside it); a renderer of your own may do either."""
    from csgcheck.scenes import pixel_window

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


def _witness_json(cmp: Comparison, name: str, w: WitnessOutput, masks) -> dict[str, object]:
    """A witness's figures: the pixels it was judged at, and those that differ."""
    judged, sil, depth = masks
    shown = (cmp.ref.ids >= 0) | w.hit
    return {
        "label": cmp.label(name),
        "coverage": Coverage(int((judged & shown).sum()), int(shown.sum())).to_json(),
        "silhouette_differs": int(sil.sum()),
        "depth_differs": int(depth.sum()),
    }


def _version(cmp: Comparison, name: str) -> str:
    out = cmp.ref if name == "ref" else cmp.outputs.get(name)
    return out.version if out is not None else ""


#: Bytes a comparison holds per pixel at its peak: every render's colour and AOVs, POV-Ray's
#: and OpenSCAD's pictures, the SSIM, FLIP and difference maps. Measured with tracemalloc
#: (csgcheck.harness.judge.compare.compare of goruntu1, every renderer): 756 at 320x200, 683 at 640x400.
COMPARE_BYTES_PER_PIXEL = 800


def check_memory(size: tuple[int, int], max_memory: int | None) -> None:
    """Refuse, before anything is rendered, a comparison that would hold more than the
    limit (``csgcheck.reference_renderer.program.ResourceError``, one line with the estimate)."""
    from csgcheck.reference_renderer import raycast
    from csgcheck.reference_renderer.program import ResourceError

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
    witnesses: Sequence[Witness] = (),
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
        :class:`~csgcheck.harness.renderers.ExternalRenderer`); the reference is always included, and
        a :class:`~csgcheck.harness.renderers.Reference` given here sets its memory limit and device.
    cache : RenderCache, optional
        Renders to reuse and add to (a self-test shares one across its faults).
    progress : callable, optional
        Called with each renderer's name when its render is done.
    witnesses : sequence of Witness
        Witnesses of the model the scene was imported from (``renderers.openscad.ModelWitness``):
        each one's view of the original model against the reference's render (judge/witness.py).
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
    # the other renderers at once (they mostly wait: on their own polling, on a display); after
    # the reference, whose kernel build a stop would break off (LLVM's own signal handlers
    # remove clang's files, which says "1 error generated."): a tool's run ends cleanly
    others = list(named)[1:]
    outputs = process.concurrently([functools.partial(cmp.render, name) for name in others])
    for name, out in zip(others, outputs, strict=True):
        cmp.outputs[name] = out
        cmp.timings[name] = out.seconds
        tick(name)
    granted = _grant_allowances(cmp)
    for name, out in cmp.outputs.items():
        if out.ok:
            view = cmp.under(model_of(named[name]))
            for predictor in predictors_of(named[name]):
                cmp.predictions.extend(predictor.regions(view, name))
    _blank_outputs(cmp)
    for name, out in cmp.outputs.items():
        if out.ok and out.ids is not None:
            _classify(cmp.under(model_of(named[name])), name, out)
    for name, grant in granted.items():
        cmp.flags.extend(_mesh_fault_flags(cmp, name, grant))
    _plausibility(cmp)
    for w in witnesses:
        _witness(cmp, w)
        tick(w.name)
    _specular_cut_check(cmp)
    for name, out in cmp.outputs.items():
        model = model_of(named[name])
        if out.ok and out.colour is not None and model.shaded:
            _shade(cmp.under(model), name, out)
    _cross_witness(cmp)
    _hints(cmp)
    cmp.timings["total"] = time.perf_counter() - t0
    return cmp


def _cross_witness(cmp: Comparison) -> None:
    """The renderers as one another's witnesses (judge/cross.py): the disagreements that
    independent renderers share against the reference first, as flags of their own that
    nothing explains, then each explained flag witnessed, unwitnessed or contradicted, and
    each renderer's witness coverage."""
    cmp.flags[:0] = cross.shared_flags(cmp)
    for (name, category), seen in cross.witness_flags(cmp).items():
        figures = cmp.classification if category is Category.CLASSIFICATION else cmp.shading
        if name in figures:
            figures[name].witnessed = seen
    cross.witness_predictions(cmp)


def _hints(cmp: Comparison) -> None:
    """Each renderer's adapter's ``hints`` (advice beside its unexplained flags, as its
    ``predictors`` are asked about its disagreements) on the view it is judged in; a hint
    adds a line to a flag and changes nothing else of it."""
    for name, out in cmp.outputs.items():
        advisers = getattr(cmp.renderers[name], "hints", ())
        mine = [f for f in cmp.flags if f.renderer == name and f.verdict is Verdict.UNEXPLAINED]
        if advisers and mine and out.ok:
            view = cmp.under(model_of(cmp.renderers[name]))
            for advise in advisers:
                advise(view, name, out, mine)


def model_of(renderer: Renderer) -> RendererModel:
    """What ``renderer`` declares it models (renderers/model.py; the full model if nothing)."""
    return getattr(renderer, "model", FULL)


def _witness(cmp: Comparison, w: Witness) -> None:
    """Witness ``w``'s view of the original model against the reference (judge/witness.py):
    its flags, or its failure (as a renderer's: exit 3)."""
    cmp.renderers[w.name] = w  # type: ignore[assignment]  (its label and case in the report)
    out = w.witness(cmp.scene, cmp.request)
    if out.failure is not None:
        cmp.outputs[w.name] = RenderOutput(w.name, failure=out.failure)
        return
    masks = witness.compared(cmp.scene, cmp.size, cmp.ref, out)
    cmp.witnesses[w.name] = (out, masks)
    cmp.flags.extend(witness.flags(cmp.ref, out, masks, w.name, w.label))


def _grant_allowances(cmp: Comparison) -> dict[str, allowance.Allowance]:
    """Each tessellated renderer's allowance, granted from the scene, the tolerance it was
    asked for and its meshes measured against the true surface (:mod:`.allowance`), never
    from what it says of itself: its output here carries the granted deviations (the cached
    render stays as it was). A renderer that reports a deviation without its meshes is
    granted what its tolerance asks of the scene's tessellation, at most."""
    out: dict[str, allowance.Allowance] = {}
    for name, o in cmp.outputs.items():
        if not o.ok or (o.tolerance_px is None and not o.deviation):
            continue
        tol = o.tolerance_px if o.tolerance_px is not None else cmp.request.tessellation_px
        grant = out[name] = allowance.granted(cmp.scene, cmp.size, tol, o.meshes)
        deviation = {i: min(d, o.deviation.get(i, d)) for i, d in grant.deviation.items()}
        deviation_px = {i: min(d, o.deviation_px.get(i, d)) for i, d in grant.deviation_px.items()}
        cmp.outputs[name] = dataclasses.replace(o, deviation=deviation, deviation_px=deviation_px)
    return out


def _mesh_fault_flags(cmp: Comparison, name: str, grant: allowance.Allowance) -> list[Flag]:
    """An unexplained flag per primitive whose mesh departs from what was asked of it
    (:class:`.allowance.MeshFault`), over the pixels either picture shows it at (however few:
    none at all still flags it)."""
    out = cmp.outputs[name]
    flags = []
    for fault in grant.faults:
        mask = cmp.ref.ids == fault.prim
        if out.ids is not None:
            mask = mask | (out.ids == fault.prim)
        h, w = mask.shape
        other = out.ids if out.ids is not None else cmp.ref.ids
        flags.append(
            Flag(
                Category.CLASSIFICATION,
                name,
                Kind.TESSELLATION,
                int(mask.sum()),
                bounding_box(mask) if mask.any() else (0, 0, w - 1, h - 1),
                sides(cmp.scene, mask, cmp.ref.ids, cmp.ref.surface, other, cmp.label(name)) if mask.any() else [],
                detail=f"{cmp.label(name)}: {fault.detail}",
                mask=mask,
            )
        )
    return flags


def _blank_outputs(cmp: Comparison) -> None:
    """A renderer that drew nothing (OpenSCAD's blank preview, its exit code 0) has failed
    where some pixel must show a primitive (:func:`_required_pixels`); where none must (a CSG
    result that is empty, a primitive too small for the tessellation, a frame wholly
    predicted), it is right. Only a renderer whose adapter tells a blank picture from an
    empty one (``timings["blank"]``) is asked."""
    from csgcheck.scenes import pixel_window

    window = pixel_window(cmp.scene.resolution, cmp.size)
    i0, i1, j0, j1 = window
    shown = int((cmp.ref.ids[j0:j1, i0:i1] >= 0).sum())
    for name, out in cmp.outputs.items():
        if out.ok and out.timings.get("blank") and shown and _required_pixels(cmp, name, out, window):
            why = f"{name} failed on {cmp.scene.name}: {BLANK}, where the reference shows {shown} pixels of primitives"
            cmp.outputs[name] = dataclasses.replace(out, failure=why)  # the cached render stays as it was


def _required_pixels(cmp: Comparison, name: str, out: RenderOutput, window: tuple[int, int, int, int]) -> int:
    """Pixels of the window that renderer ``name`` must show a primitive at: those the
    reference shows, but for the regions predicted for it (none where its whole frame is:
    OpenSCAD with the eye inside a primitive, OpenCSG with the camera inside); for a
    tessellated renderer, of the reference with the primitives that add to a solid shrunk by
    their deviation (the smallest picture between the tessellation's bounds,
    ``transform.inscribed``: found by fuzzing, two spheres intersected in a one-pixel lens
    that OpenSCAD's inscribed polygons left empty)."""
    i0, i1, j0, j1 = window
    shown = cmp.ref if not out.deviation else cmp.reference(scene=transform.inscribed(cmp.scene, out.deviation, 1))
    must = (shown.ids >= 0) & ~cmp.predicted_for(name)
    return int(must[j0:j1, i0:i1].sum())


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
    far |= cmp.predicted_for(name)
    for predictor in predictors_of(cmp.renderers[name]):  # the adapter's explanations of IDs
        for explanation in predictor.explain_ids(cmp, name, mismatch & ~(tess | far)):
            _explained_flags(cmp, Category.CLASSIFICATION, name, explanation, explanation.mask & ~band, out.ids)
            far = far | explanation.mask  # nor do the edge checks look there again (the band's pixels too)
    predicted = band | tess | far
    region_flags = _region_flags(cmp, Category.CLASSIFICATION, name, mismatch & ~predicted, out.ids)
    # the band's share of disagreement, away from the flagged regions (they have their own edges)
    near_flags = np.zeros_like(band)
    for f in region_flags:
        near_flags |= f.mask
    if near_flags.any():
        near_flags = ndimage.binary_dilation(near_flags, iterations=3)
    plain_band = band & ~tess & ~far & ~near_flags
    precision = cmp.precision_of(name)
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
    flagged = np.zeros_like(band)
    for f in region_flags:
        flagged |= f.mask
    dropped = mismatch & ~predicted & ~flagged  # regions too small to flag, too few to count as scattered
    shown = (ref.ids >= 0) | (out.ids >= 0)
    coverage = Coverage(int((shown & decided & ~predicted & ~dropped).sum()), int(shown.sum()))
    cmp.classification[name] = Classification(
        name,
        metrics.id_agreement(ref.ids, out.ids, decided),
        metrics.silhouette_iou(ref.ids, out.ids),
        float((mismatch & predicted).sum() / max(mismatch.sum(), 1)),
        rate,
        mismatch,
        predicted,
        undecided=int((~decided).sum()),
        coverage=coverage,
    )
    label = cmp.label(name)

    def nudged() -> np.ndarray | None:
        o = cmp.render(name, nudge=nudge, shaded=False) if nudges else None
        return o.ids if o is not None and o.ok else None

    def variant(other: Scene) -> tuple[np.ndarray | None, np.ndarray]:
        o = cmp.render(name, scene=other, shaded=False)
        return (o.ids if o.ok else None), cmp.reference(scene=other).ids

    def nudged_reference() -> np.ndarray:
        return cmp.reference(scene=transform.nudge(scene, nudge, scene_extent(scene)[0])).ids

    for flag in region_flags:
        # isolated pixels too (found by fuzzing: a box inside another, sharing three faces, whose
        # two names the renderers give the shared faces pixel by pixel along the inner box's edge)
        if flag.kind in (Kind.REGION, Kind.SCATTERED):
            diagnose.diagnose_classification(
                scene, cmp.size, flag, ref, out.ids, nudged if nudges else None, precision, nudged_reference, variant
            )
            if flag.diagnosis is Diagnosis.UNEXPLAINED and out.deviation:  # a tessellated renderer's boundary moved
                diagnose.diagnose_within_deviations(scene, flag, ref, out.ids, out.deviation, precision)
        cmp.flags.append(flag)
        if flag.diagnosis is Diagnosis.COINCIDENT_SURFACES:
            cmp.nudged_regions[name] = cmp.nudged_regions.get(name, np.zeros_like(band)) | flag.mask
    if name in cmp.nudged_regions and nudged() is not None:
        cmp.flags.extend(_after_nudge(cmp, name, cmp.nudged_regions[name], out.ids, nudged(), nudge, far | ~decided))
    cmp.flags.extend(_edge_shifts(cmp, name, out, far | ~decided, tried, precision))
    cmp.flags.extend(_presence_flags(cmp, name, out, far | ~decided | _moved_by_nudge(out, tried), precision))
    cmp.flags.extend(_lamp_flags(cmp, name, out, far | ~decided, precision))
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


def _presence_flags(cmp: Comparison, name: str, out: RenderOutput, ignore: np.ndarray, precision: float) -> list[Flag]:
    """An unexplained flag per primitive that one picture shows and the other nowhere, however
    few its pixels (issue 39: a union member covering 2-3 px vanished under the regions'
    :data:`MIN_AREA` and passed): a solid primitive (sphere, box, cylinder, cone: not a
    half-space or a polygon, whose pixels are faces of a solid, not a member of it) shown by
    the reference off ``ignore`` (the predictions, the slab band, the undecided pixels, those
    the nudge changes: which of two coincident surfaces shows is the tie's question) and by
    the renderer nowhere, or the reverse. Not where its presence is within the renderer's
    reach: the reference with the primitive shrunk (grown) by what an edge of the renderer
    may move (:func:`_edge_reach`) shows it no more (shows it too), or, for a tessellated
    renderer, the picture its tessellation may draw that shows it least (most) does
    (:func:`_tessellation_decides`: a sphereflake's spheres shrunk by their deviation show
    bits of the spheres behind them); nor where every such pixel is a tie (the primitive the
    other picture shows there passes through the reference's visible point too: two names
    for one surface; or the ray crosses coincident surfaces on the way, whose order is the
    coincidence diagnosis's question: a box flush with its subtrahend), nor where a flag of
    the renderer's already covers it."""
    ref, scene = cmp.ref, cmp.scene
    flagged = _flagged(cmp, name)
    flags = []
    for k, mine, theirs, way in (
        *((int(k), ref.ids, out.ids, "vanished") for k in np.unique(ref.ids[(ref.ids >= 0) & ~ignore])),
        *((int(k), out.ids, ref.ids, "appeared") for k in np.unique(out.ids[(out.ids >= 0) & ~ignore])),
    ):
        if (theirs == k).any() or scene.primitives[k].kind not in SOLIDS:
            continue
        mask = (mine == k) & ~ignore
        if (mask & flagged).any():
            continue
        if out.deviation and _tessellation_decides(cmp, out, k, way == "vanished"):
            continue  # at an end of what the tessellation may draw, it shows no more (or shows)
        tie = diagnose.united_pixels(scene, mask, ref, out.ids, precision, union=False)
        if (tie[mask] | diagnose.coincident_pixels(scene, cmp.size, mask, ref.depth, precision)[0]).all():
            continue  # a tie: another name for the same surface, or coincident surfaces on the way
        moved = transform.grow_one(scene, k, (-1 if way == "vanished" else 1) * _edge_reach(cmp, k, precision))
        if (cmp.reference(scene=moved).ids == k).any() != (way == "vanished"):
            continue  # an edge moved as far as the renderer's may changes whether it shows
        flags.append(_presence_flag(cmp, name, out, mask, way, scene.primitives[k].name, f": a primitive {way}"))
    return flags


def _presence_flag(cmp: Comparison, name: str, out: RenderOutput, mask: np.ndarray, way: str, what: str, why: str):
    """The unexplained PRESENCE flag of ``what`` (a primitive's name, "a lamp") on ``mask``,
    which one picture shows and the other nowhere (``way``: "vanished" from the renderer's,
    or "appeared" in it), its detail ending in ``why``."""
    label = cmp.label(name)
    shown, missing = ("the reference", label) if way == "vanished" else (label, "the reference")
    return Flag(
        Category.CLASSIFICATION,
        name,
        Kind.PRESENCE,
        int(mask.sum()),
        bounding_box(mask),
        sides(cmp.scene, mask, cmp.ref.ids, cmp.ref.surface, out.ids, label),
        mask=mask,
        detail=f"{what} shows on {int(mask.sum())} px in {shown}'s picture and nowhere in {missing}'s{why}",
    )


def _lamp_flags(cmp: Comparison, name: str, out: RenderOutput, ignore: np.ndarray, precision: float) -> list[Flag]:
    """An unexplained flag where the reference (of the renderer's declared model) draws a
    lamp and the renderer's ID map shows a lamp nowhere, or the reverse: the presence check
    of :func:`_presence_flags` for the lamps' spheres. A lamp far away covers a few pixels,
    every one of them in the edge band (operators at 160x100: 6 px), so neither a region nor
    the band's rate sees a renderer that draws none while its declaration says it does.
    Not where an edge moved as far as the renderer's may (:func:`_edge_reach`'s
    ``silhouette.MAX_SHIFT_PX`` at the lamp's distance) changes whether a lamp shows: the
    reference with every lamp shrunk (grown) by that reach shows none (shows one)."""
    ref, scene = cmp.ref, cmp.scene
    theirs, mine = out.ids == LAMP, (ref.ids == LAMP) & ~ignore
    if mine.any() == theirs.any() or _flagged(cmp, name)[mine | theirs].any():
        return []
    way = "vanished" if mine.any() else "appeared"
    sign = -1 if way == "vanished" else 1

    def moved(lamp):
        reach = _reach_at(cmp, lamp.loc, lamp.radius, precision)
        return dataclasses.replace(lamp, radius=max(lamp.radius + sign * reach, 0.0))

    edged = dataclasses.replace(scene, lamps=tuple(moved(lamp) for lamp in scene.lamps))
    if (cmp.reference(scene=edged).ids == LAMP).any() != (way == "vanished"):
        return []
    why = f" (its ID map never says a lamp): lamps {way}; a renderer that draws no lamps declares lamps_visible = false"
    return [_presence_flag(cmp, name, out, mine if way == "vanished" else theirs, way, "a lamp", why)]


def _flagged(cmp: Comparison, name: str) -> np.ndarray:
    """The pixels of renderer ``name``'s classification flags so far."""
    out = np.zeros(cmp.ref.ids.shape, bool)
    for f in cmp.flags:
        if f.renderer == name and f.category is Category.CLASSIFICATION and f.mask is not None:
            out |= f.mask
    return out


def _tessellation_decides(cmp: Comparison, out: RenderOutput, k: int, shown: bool) -> bool:
    """Whether a tessellated renderer's meshes may hide (``shown``) or show primitive ``k``:
    the reference of the scene with ``k`` alone inscribed by its deviation (``transform.inscribed``)
    shows it nowhere, or that with every other primitive inscribed and ``k`` as it is shows it."""
    if shown:
        alone = {k: out.deviation[k]} if k in out.deviation else {}
    else:
        alone = {i: d for i, d in out.deviation.items() if i != k}
    if not alone:
        return False
    ids = cmp.reference(scene=transform.inscribed(cmp.scene, alone, 1)).ids
    return (ids == k).any() != shown


#: The primitives :func:`_presence_flags` asks about: the bounded solids.
SOLIDS = frozenset({"SPHERE", "BOX", "CYLINDER", "CONE"})


def _edge_reach(cmp: Comparison, k: int, precision: float) -> float:
    """How far (scene units) renderer's edges may move at primitive ``k``: its precision, or
    the largest mean displacement of an exact renderer's silhouette
    (``silhouette.MAX_SHIFT_PX``) at ``k``'s nearest distance from the eye, the larger."""
    from csgcheck.scenes.geometry import bounding_sphere

    return _reach_at(cmp, *bounding_sphere(cmp.scene.primitives[k]), precision)


def _reach_at(cmp: Comparison, centre, radius: float, precision: float) -> float:
    """:func:`_edge_reach` of a sphere (``centre``, ``radius``): a primitive's bounding one,
    or a lamp."""
    from csgcheck.scenes import Camera
    from csgcheck.translators.tessellation import nearest_distance, pixels_per_unit

    cam = Camera.from_scene(cmp.scene, cmp.size)
    return max(precision, silhouette.MAX_SHIFT_PX / pixels_per_unit(cam, nearest_distance(cam, centre, radius)))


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
    renderer of that kind may move it (csgcheck/harness/judge/silhouette.py): a share of disagreeing
    edge-band pixels does not see a sphere drawn 1 % too large. Left out: the predicted
    regions, the flagged regions and their edges, and where a coincidence was tested,
    every pixel the nudge changes (which surface is in front there is the question the
    coincidence diagnosis answers), and every pixel whose two names are primitives both
    passing through the reference's visible point within ``precision`` (the renderer's,
    csgcheck/harness/judge/limits.py), as in the edge band's rate (found by
    fuzzing: the inner one of two boxes sharing three faces seemed to move by 0.07 px
    where the renderers name the shared faces either way along its edge).

    A tessellated renderer's shift beyond the allowance is judged again without the pixels
    its tessellation explains: those its envelope shows (:func:`_tessellation_envelope`),
    then those where the primitive it shows passes within the two primitives' deviations of
    the reference's visible point (``diagnose.within_deviations``: surfaces that touch,
    tangent, whose boundary a depth deviation delta moves by up to sqrt(2 r delta), found
    by importing OpenSCAD's example022). A shift the second leaves within the allowance is
    an explained flag over those pixels, with their distances as its evidence."""
    ref = cmp.ref
    flagged = _flagged(cmp, name)
    ignore = predicted | (ndimage.binary_dilation(flagged, iterations=3) if flagged.any() else flagged)
    ignore |= _moved_by_nudge(out, nudged)
    ignore |= diagnose.united_pixels(cmp.scene, ref.ids != out.ids, ref, out.ids, precision, union=False)
    flags, envelope, hits, contact = [], None, None, None
    for shift in silhouette.shifts(ref.ids, out.ids, ignore):
        k = shift.prim
        m = ((ref.ids == k) != (out.ids == k)) & ~ignore
        deviation = silhouette.neighbour_deviation(ref.ids, out.ids, k, out.deviation_px)
        if out.deviation_px:
            hits = hits or hit_points(cmp.scene, ref.ids, ref.depth)
            deviation = max(deviation, cutting_deviation(cmp.scene, m, ref.ids, ref.depth, out.deviation_px, hits))
        limit = silhouette.allowed(deviation)
        if shift.beyond(limit) and out.deviation:  # judged again without what tessellation explains
            if envelope is None:
                envelope = _tessellation_envelope(cmp, out)
            again = [s for s in silhouette.shifts(ref.ids, out.ids, ignore | envelope) if s.prim == k]
            shift = again[0] if again else dataclasses.replace(shift, pixels=0.0, unsigned=0.0)
            if shift.beyond(limit):  # and without the surfaces closer than their deviations
                if contact is None:
                    region = (ref.ids != out.ids) & ~ignore & ~envelope
                    contact = diagnose.within_deviations(cmp.scene, region, ref, out.ids, out.deviation, precision)
                again = [s for s in silhouette.shifts(ref.ids, out.ids, ignore | envelope | contact[0]) if s.prim == k]
                rest = again[0] if again else None  # None: what is left is too short to judge
                if (rest is None or not rest.beyond(limit)) and (m & contact[0]).any():
                    flags.append(
                        _within_deviations_flag(cmp, name, out, m & contact[0], contact[1], shift, rest, limit)
                    )
                    continue
        if not shift.beyond(limit):
            continue
        prim = cmp.scene.primitives[k]
        label = cmp.label(name)
        where = f"{abs(shift.pixels):.3f} px {'outside' if shift.pixels > 0 else 'inside'} {label}'s"
        if abs(shift.pixels) <= limit:  # moved both ways: the unsigned mean is the evidence
            where = f"{shift.unsigned:.3f} px from {label}'s whichever way (on balance {shift.pixels:+.3f} px)"
        flags.append(
            Flag(
                Category.CLASSIFICATION,
                name,
                Kind.EDGE_SHIFT,
                int(m.sum()),
                bounding_box(m),
                sides(cmp.scene, m, ref.ids, ref.surface, out.ids, cmp.label(name)),
                mask=m,
                detail=f"{prim.name}'s silhouette lies on average {where} along {shift.length} px of edge "
                f"({shift.area:+d} px of area); at most {limit:.3f} px expected "
                "(csgcheck/harness/judge/silhouette.py): the primitive is drawn at another size, shape or place",
            )
        )
    return flags


def _within_deviations_flag(
    cmp: Comparison,
    name: str,
    out: RenderOutput,
    mask: np.ndarray,
    distance: np.ndarray,
    shift: silhouette.Shift,
    rest: silhouette.Shift | None,
    limit: float,
) -> Flag:
    """The explained edge-shift flag of a silhouette that moves beyond the allowance only at
    pixels where the surfaces shown lie within their tessellations' deviations
    (``diagnose.within_deviations``); its evidence per pair of primitives, the most common
    first: the pixels, how far the other renderer's primitive's true surface lies from the
    reference's visible point at most, and the sum of the two deviations it is within."""
    scene, ref = cmp.scene, cmp.ref
    prim = scene.primitives[shift.prim]
    evidence = diagnose.deviation_evidence(scene, mask, ref.ids, out.ids, distance, out.deviation)
    way = "outside" if shift.pixels > 0 else "inside"
    if rest is None:
        left = f"without these pixels what is left of its edge is under {silhouette.MIN_LENGTH} px, too short to judge"
    else:
        left = f"{rest.pixels:+.3f} px along the {rest.length} px of edge left without these pixels"
    return Flag(
        Category.CLASSIFICATION,
        name,
        Kind.EDGE_SHIFT,
        int(mask.sum()),
        bounding_box(mask),
        sides(scene, mask, ref.ids, ref.surface, out.ids, cmp.label(name)),
        diagnosis=Diagnosis.WITHIN_DEVIATIONS,
        explained=True,
        mask=mask,
        detail=f"{prim.name}'s silhouette lies on average {abs(shift.pixels):.3f} px {way} {cmp.label(name)}'s "
        f"(at most {limit:.3f} px expected), {left}; at these the primitive "
        f"{cmp.label(name)} shows passes closer to the reference's visible point than the two tessellations' "
        f"deviations ({evidence}): its inscribed mesh may lie in front there. {diagnose.TOUCHING}",
    )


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
    (diagnose.specular_cut_violations): a renderer without the cut (Blinn's specular, as
    POV-Ray's translation draws it) is compared with the reference at blinn once the cut's
    pixels are explained, so a cut at a lower threshold would move the reference towards it
    and pass every comparison. Both renders are at
    RDEPTH 1, so the light they differ by is the visible hit's alone and must equal the
    prediction both ways: with reflection a cut at a higher threshold removes more light
    than predicted, which reflected highlights would otherwise hide (found by the
    self-test: ``specular-cut-high`` on ``csgcheck/scenes/own/mirror_corridor.rt``)."""
    scene = cmp.scene
    if not scene.lamps or not any(max(m.spcrfl) > 0 for m in scene.materials):
        return
    one = direct(scene)
    unshadowed = {
        spec: cmp.reference(scene=one, specular=spec, terms_off={Term.SHADOWS}, aovs=False).colour for spec in Specular
    }
    bad = diagnose.specular_cut_violations(
        one, cmp.size, cmp.ref, unshadowed[Specular.THESIS], unshadowed[Specular.BLINN]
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


def _plausibility(cmp: Comparison) -> None:
    """Flag every picture that does not show the scene (csgcheck/harness/judge/plausibility.py): renderers
    that agree on empty sky would otherwise agree."""
    may, must, expect = plausibility.coverage(cmp.scene, cmp.size)
    pictures = {"ref": cmp.ref.ids}
    pictures.update({k: o.ids for k, o in cmp.outputs.items() if o.ok and o.ids is not None})
    for name, ids in pictures.items():
        foreground = (ids != -1) & (ids != UNDECIDED)
        # a renderer's documented limits (POV-Ray's maximum distance) excuse what it must miss
        excused = cmp.predicted_for(name)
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


def _shade(cmp: Comparison, name: str, out: RenderOutput) -> None:
    """Renderer ``name``'s colour against the reference's (of its declared model: ``cmp``
    is the view :meth:`Comparison.under` gives) where their IDs agree (for a renderer without
    IDs, everywhere off the reference's edges). Where the IDs were explained as coincident
    surfaces, the renderer's nudged render stands in (it shows the reference's surface).
    Each disagreeing pixel is offered to the adapter's predictors in turn (its documented
    behaviour, each explanation with its evidence), then to the light-path band (the
    reference's own picture leaves open which side of a shadow's or reflection's edge a
    pixel centre takes); what is left is flagged, and each flag names the term that accounts
    for it, if one does (``diagnose.diagnose_shading``)."""
    ref = cmp.ref
    renderer = cmp.renderers[name]
    ids = out.ids if out.ids is not None else ref.ids
    colour = out.colour
    ssim, ssim_map = metrics.ssim(ref.colour, colour)
    flip, flip_map = metrics.flip(ref.colour, colour)
    diff = np.abs(np.clip(ref.colour, 0, 1) - colour).max(axis=2)
    stats = metrics.abs_diff_stats(ref.colour, colour, SHADING_THRESHOLD)
    cmp.shading[name] = Shading(ssim, flip, stats, ssim_map, flip_map, diff)
    explained = cmp.nudged_regions.get(name)
    if explained is not None and explained.any() and "nudge" in renderer.honours:
        nudged = cmp.render(name, nudge=cmp.nudge_of(name))
        if nudged.ok and nudged.colour is not None:
            if nudged.ids is not None:
                ids = np.where(explained, nudged.ids, ids)
            colour = np.where(explained[..., None], nudged.colour, colour)
    compared = (ref.ids == ids) & ~edge_band(ref.ids)
    # what its coverage counts: neither predicted for it nor, below, dropped as too small
    judged = compared & ~cmp.predicted_for(name)
    shown = (ref.ids >= 0) | (ids >= 0)
    shading = cmp.shading[name]
    shading.coverage = Coverage(int((shown & judged).sum()), int(shown.sum()))
    shading.judged, shading.colour, shading.base = judged, colour, ref.colour
    shading.waived, shading.limits = np.zeros_like(judged), np.zeros_like(judged)
    mask = compared & differ(ref.colour, colour)
    if not mask.any():
        return
    case = ColourCase(colour, ids, mask.copy(), ref.colour)
    for predictor in predictors_of(renderer):
        for explanation in predictor.explain_colour(cmp, name, case):
            _explained_flags(cmp, Category.SHADING, name, explanation, explanation.mask & case.rest, ids)
            if explanation.diagnosis not in SCENE_TIES:
                shading.limits |= explanation.mask & case.rest
            case.rest &= ~explanation.mask
    path_edge, moved = _light_path_edges(cmp, case)
    _explained_flags(
        cmp,
        Category.SHADING,
        name,
        Explanation(path_edge, Diagnosis.LIGHT_PATH_EDGE, _light_path_detail(moved)),
        path_edge,
        ids,
    )
    flags = _region_flags(cmp, Category.SHADING, name, case.rest & ~path_edge, ids)
    shading.waived = mask & ~(case.rest & ~path_edge)
    dropped = case.rest & ~path_edge
    for flag in flags:
        dropped &= ~flag.mask
    cmp.shading[name].coverage = Coverage(int((shown & judged & ~dropped).sum()), int(shown.sum()))
    if not flags:
        return
    variants = _term_variants(cmp, **case.changes)
    if "specular" not in case.changes and cmp.model.has("specular cut"):
        variants = {"specular cut": cmp.reference(specular=Specular.BLINN).colour, **variants}
    selective = diagnose.selective_terms(case.base, variants, ref.ids != -1)
    for flag in flags:
        diagnose.diagnose_shading(flag, case.base, colour, variants, selective)
    # the diffuse term's sign costs a render of its own (a kernel with inward normals): made
    # only where a flag would otherwise be named for what an unclamped N.L looks like
    unsure = [
        f
        for f in flags
        if f.term in diagnose.SIGN_LOOKALIKES
        or (f.diagnosis is Diagnosis.UNEXPLAINED and diagnose.faces_away(cmp.scene, f.mask, ref, case.base, colour))
    ]
    sign = _diffuse_sign(cmp, **case.changes) if unsure else None
    if sign is not None:
        variants = {**variants, "diffuse sign": sign}
        for flag in unsure:
            flag.diagnosis, flag.term, flag.detail = Diagnosis.UNEXPLAINED, None, ""
            diagnose.diagnose_shading(flag, case.base, colour, variants, selective)
    cmp.flags.extend(flags)


def _explained_flags(
    cmp: Comparison, category: Category, name: str, explanation: Explanation, mask: np.ndarray, other_ids
) -> None:
    """The flags of ``mask`` (``explanation``'s pixels still open), each explained by it."""
    if not mask.any():
        return
    for flag in _region_flags(cmp, category, name, mask, other_ids):
        flag.diagnosis, flag.explained, flag.detail = explanation.diagnosis, True, explanation.detail
        cmp.flags.append(flag)


#: How far (pixels) the reference's samples are moved to show where an edge of its light path
#: may fall for another renderer: an eighth of a pixel. Two renderers that trace the same
#: secondary rays disagree on a pixel's side of a shadow's or reflection's edge only where
#: the edge passes within their rounding of the pixel centre, far inside an eighth; a moved
#: edge (a renderer's fault, a shadow bias of its own) lies further. Measured in
#: benchmarks/light_path_shift.py (how far each disagreeing pixel's edge lies, clean scenes
#: against POV-Ray and the planted 1-2 px edge faults) and benchmarks/judge_rates.py.
LIGHT_PATH_SHIFT_PX = 0.125
#: Directions the samples are moved in (eight: along each axis and diagonal).
LIGHT_PATH_DIRECTIONS = 8


def _light_path_offsets(radius: float) -> list[tuple[float, float]]:
    """The sample offsets (pixels) of the light-path evidence: ``radius`` in each of
    :data:`LIGHT_PATH_DIRECTIONS` directions."""
    angles = 2 * np.pi * np.arange(LIGHT_PATH_DIRECTIONS) / LIGHT_PATH_DIRECTIONS
    return [(round(float(radius * np.cos(a)), 12), round(float(radius * np.sin(a)), 12)) for a in angles]


def _light_path_edges(cmp: Comparison, case: ColourCase) -> tuple[np.ndarray, list[tuple[float, float]]]:
    """The pixels of ``case.rest`` on the reference's light-path band (regions.light_path_band)
    whose colour and ID the reference itself shows with its samples moved by
    :data:`LIGHT_PATH_SHIFT_PX` (re-rendered, of the base ``case`` is compared with): an edge
    of a reflection, shadow or tile crosses the pixel and the other renderer's centre took
    its other side. A pixel no moved render reproduces stays open (an edge moved further, a
    wrong colour on the band). Also returns the offsets that reproduced a pixel."""
    out = np.zeros_like(case.rest)
    used: list[tuple[float, float]] = []
    if cmp.ref.path is None or not case.rest.any():
        return out, used
    open_ = case.rest & light_path_band(cmp.ref.path, cmp.ref.ids)
    for offset in _light_path_offsets(LIGHT_PATH_SHIFT_PX):
        if not open_.any():
            break
        moved = cmp.reference(pixel_offset=offset, **case.changes)
        shown = open_ & (moved.ids == case.ids) & ~differ(moved.colour, case.colour)
        if shown.any():
            out |= shown
            open_ &= ~shown
            used.append(offset)
    return out, used


def _light_path_detail(offsets: list[tuple[float, float]]) -> str:
    """The evidence of a light-path-edge diagnosis."""
    moves = ", ".join(f"({dx:+.2f}, {dy:+.2f})" for dx, dy in offsets)
    return (
        "the reference's light path changes between each of these pixels and a neighbour (what a reflected "
        "ray meets, which lamps' feelers are blocked, which checker tile shows), and the reference re-rendered "
        f"with its samples moved by {LIGHT_PATH_SHIFT_PX:g} px ({moves}) shows this renderer's colour there: the "
        "edge crosses the pixel and the two centres took its two sides (csgcheck/harness/judge/compare.py)"
    )


def _term_variants(cmp: Comparison, **changes) -> dict[str, np.ndarray]:
    """The reference's colour with one term changed, per term the model has
    (diagnose.term_variants), with ``changes`` to the request (the base a predictor chose)."""
    return {
        term: cmp.reference(scene=scene, **{**changes, **extra}).colour
        for term, (scene, extra) in diagnose.term_variants(cmp.scene).items()
        if cmp.model.has(term)
    }


def _diffuse_sign(cmp: Comparison, **changes) -> np.ndarray | None:
    """The reference's colour with the diffuse term's N.L left unclamped (its colour less
    the inward-normals render of :func:`diagnose.diffuse_sign_parts`), with ``changes``; None
    where the scene has no diffuse term."""
    sign = diagnose.diffuse_sign_parts(cmp.scene)
    if sign is None:
        return None
    scene, extra = sign
    faults = cmp.request.faults | {extra.pop("fault")}
    back = cmp.reference(scene=scene, **{**changes, **extra, "faults": faults})
    base = cmp.reference(**changes)
    return np.where((base.ids >= 0)[..., None], base.colour - back.colour, base.colour)
