"""The renderers as one another's witnesses (issue 42), once every renderer of a scene has
been compared with the reference (stage 5 of the judge, run by :func:`.compare.compare`).

An explanation "by tool X's limit" says the reference is right and X is off, and rests on
a render that reproduces X's behaviour (``renderers/predictor.py``). Another renderer that
compared the same pixels says more: agreeing with the reference there it witnesses the
explanation; showing what X shows, it contradicts it. And a disagreement that two renderers
share against the reference, where neither has an explanation the scene leaves open to
every renderer, points at the reference itself. Only **independent** renderers testify for
each other: those whose ``lineage`` (what each shares with others: a translation, a
library, a mesh; ``predictor.lineage_of``, its own name where none is declared) are
disjoint, so that one fault cannot sit in both.

Two steps, in this order:

1. **Shared disagreements** (:func:`shared_flags`): pixels where two or more independent
   renderers agree with each other and both disagree with the reference, off the edge bands
   and the regions predicted for either, and not in one of their flags whose diagnosis is a
   tie of the scene (:data:`~.flags.SCENE_TIES`: coincident surfaces, a light-path edge,
   ...), in a region of at least :data:`~.regions.MIN_AREA` pixels, are one flag of kind
   ``shared`` against the reference, diagnosed "likely reference bug", which nothing
   explains: it fails the run. IDs: both show the same primitive, the reference another.
   Colour: both differ from the reference (of each one's declared model) beyond the shading
   threshold, in the same direction, and closer to each other than to it, only where the
   reference renders both models alike (the terms the two leave out do not matter there).
   The explanations of either renderer do not remove these pixels: a tool's limit that
   explains one renderer's disagreement does not explain the other's.
2. **Witnesses** (:func:`witness_flags`): for each explained flag of renderer X, each
   renderer Y independent of X that judged the flag's pixels pixel by pixel (in Y's own
   comparison: not predicted for Y, off its bands, not waived by one of Y's own
   explanations or undecided flags) is asked. Where Y agrees with the reference on at least
   :data:`~.regions.MIN_AREA` of them (all of them for a smaller flag) the explanation is
   **witnessed**; where Y shows what X shows, not the reference, on a region of at least
   :data:`~.regions.MIN_AREA` pixels it is **contradicted**, and the flag is unexplained
   (:attr:`~.flags.Diagnosis.CONTRADICTED`, the explanation and the evidence in its detail);
   otherwise it has **no witness**, said in the flag (and so on the page, in JUnit and the
   job summary), which changes nothing else of its verdict: the explanation stands on its
   own evidence, and a scene that agreed before keeps its exit code. The share of each
   renderer's explained pixels that a witness agrees with the reference at is its witness
   coverage (:class:`WitnessCoverage`, ``summary.json``: ``classification.NAME.witnessed``,
   ``shading.NAME.witnessed``).

The judge holds no renderer's name here either: what a renderer shares with others is its
adapter's declaration.
"""

from __future__ import annotations

from dataclasses import dataclass
from itertools import combinations
from typing import Protocol

import numpy as np

from csgcheck.harness.judge.flags import (
    SCENE_TIES,
    Category,
    Diagnosis,
    Flag,
    Kind,
    Verdict,
    Witnessing,
)
from csgcheck.harness.judge.limits import Prediction
from csgcheck.harness.judge.regions import MIN_AREA, bounding_box, edge_band, regions, sides
from csgcheck.harness.renderers import UNDECIDED, Renderer, RenderOutput
from csgcheck.harness.renderers.predictor import differ, lineage_of
from csgcheck.scenes import Scene


class Comparison(Protocol):
    """What this stage reads of a comparison (``compare.Comparison`` is one: this module is
    run by it and imports it not)."""

    scene: Scene
    predictions: list[Prediction]
    ref: RenderOutput
    renderers: dict[str, Renderer]
    outputs: dict[str, RenderOutput]
    flags: list[Flag]
    classification: dict
    shading: dict

    def label(self, name: str) -> str: ...

    def predicted_for(self, name: str, emulated: bool = True) -> np.ndarray: ...


@dataclass(frozen=True)
class WitnessCoverage:
    """How far a renderer's explanations are witnessed: of its explained pixels in one
    category (``explained``), those at which an independent renderer that judged them agrees
    with the reference (``witnessed``)."""

    witnessed: int
    explained: int

    @property
    def share(self) -> float:
        """``witnessed / explained``; 0 where nothing was explained."""
        return self.witnessed / self.explained if self.explained else 0.0

    def to_json(self) -> dict[str, object]:
        return {"share": self.share, "witnessed": self.witnessed, "explained": self.explained}


@dataclass(frozen=True)
class Testimony:
    """What one renderer's comparison judged in one category, pixel by pixel, as a witness.

    Attributes
    ----------
    name : str
        The renderer.
    judged : (H, W) bool
        Pixels its comparison judged: not predicted for it, off its bands, not waived by one
        of its own explanations or undecided flags.
    agrees : (H, W) bool
        Where it agrees with the reference (of its declared model).
    open_ : (H, W) bool
        Where it may share a disagreement: judged, or explained by a limit of its own (not
        by a tie of the scene, :data:`~.flags.SCENE_TIES`).
    """

    name: str
    judged: np.ndarray
    agrees: np.ndarray
    open_: np.ndarray


def independent(cmp: Comparison, a: str, b: str) -> bool:
    """Whether renderers ``a`` and ``b`` share nothing a fault could sit in (disjoint lineages)."""
    return a != b and not (lineage_of(cmp.renderers[a]) & lineage_of(cmp.renderers[b]))


def _own_flags(cmp: Comparison, name: str, category: Category) -> list[Flag]:
    return [f for f in cmp.flags if f.renderer == name and f.category is category and f.mask is not None]


def _masks(flags: list[Flag], shape, keep) -> np.ndarray:
    out = np.zeros(shape, bool)
    for f in flags:
        if keep(f):
            out |= f.mask
    return out


def testimonies(cmp: Comparison, category: Category) -> dict[str, Testimony]:
    """Each renderer's :class:`Testimony` in ``category``: IDs from its classification (its
    ``predicted`` pixels: the edge band, its tessellation and slab bands, its predictions and
    its adapter's ID explanations), colour from its shading (its ``judged`` pixels)."""
    out: dict[str, Testimony] = {}
    shape = cmp.ref.ids.shape
    for name, o in cmp.outputs.items():
        if not o.ok:
            continue
        mine = _own_flags(cmp, name, category)
        waived = _masks(mine, shape, lambda f: f.verdict is not Verdict.UNEXPLAINED)
        ties = _masks(mine, shape, lambda f: f.verdict is not Verdict.UNEXPLAINED and f.diagnosis in SCENE_TIES)
        if category is Category.CLASSIFICATION and name in cmp.classification and o.ids is not None:
            decided = o.ids != UNDECIDED
            judged = decided & ~cmp.classification[name].predicted & ~waived
            # a limit of its own (an explanation of its adapter's, flagged) leaves it free to share a disagreement
            limits = decided & ~edge_band(cmp.ref.ids) & ~cmp.predicted_for(name) & waived & ~ties
            out[name] = Testimony(name, judged, o.ids == cmp.ref.ids, judged | limits)
        elif category is Category.SHADING and name in cmp.shading and cmp.shading[name].judged is not None:
            s = cmp.shading[name]
            judged = s.judged & ~waived & ~s.waived
            out[name] = Testimony(name, judged, ~differ(s.base, s.colour), judged | (s.limits & ~ties))
    return out


def _same(cmp: Comparison, category: Category, a: str, b: str) -> np.ndarray:
    """Pixels where renderers ``a`` and ``b`` agree with each other and both disagree with
    the reference: the same primitive (IDs); colour differences from the reference beyond
    the threshold in the same direction, closer to each other than to it, where the
    reference renders both models alike (colour)."""
    if category is Category.CLASSIFICATION:
        ia, ib = cmp.outputs[a].ids, cmp.outputs[b].ids
        return (ia == ib) & (ia != cmp.ref.ids)
    sa, sb = cmp.shading[a], cmp.shading[b]
    alike = ~differ(sa.base, sb.base)
    da, db = np.clip(sa.colour, 0, 1) - np.clip(sa.base, 0, 1), np.clip(sb.colour, 0, 1) - np.clip(sb.base, 0, 1)
    apart = np.abs(np.clip(sa.colour, 0, 1) - np.clip(sb.colour, 0, 1)).max(axis=2)
    nearer = apart < np.minimum(np.abs(da).max(axis=2), np.abs(db).max(axis=2))
    return alike & differ(sa.base, sa.colour) & differ(sb.base, sb.colour) & ((da * db).sum(axis=2) > 0) & nearer


def shared_flags(cmp: Comparison) -> list[Flag]:
    """The shared disagreements of step 1 (module docstring): one unexplained ``shared``
    flag against the reference per region, naming every renderer that shares it."""
    flags: list[Flag] = []
    for category in Category:
        told = testimonies(cmp, category)
        by_pair = {
            (a, b): told[a].open_ & told[b].open_ & _same(cmp, category, a, b)
            for a, b in combinations(told, 2)
            if independent(cmp, a, b)
        }
        everywhere = np.zeros(cmp.ref.ids.shape, bool)
        for mask in by_pair.values():
            everywhere |= mask
        everywhere &= ~edge_band(cmp.ref.ids)
        for region in regions(everywhere):
            if int(region.sum()) < MIN_AREA:
                continue
            met = {n for pair, mask in by_pair.items() if (mask & region).any() for n in pair}
            sharers = [n for n in told if n in met]
            flags.append(_shared_flag(cmp, category, region, sharers))
    return flags


def _shared_flag(cmp: Comparison, category: Category, region: np.ndarray, sharers: list[str]) -> Flag:
    labels = tuple(cmp.label(n) for n in sharers)
    *rest, last = labels
    who = f"{', '.join(rest)} and {last}"
    first = cmp.outputs[sharers[0]]
    other = first.ids if first.ids is not None else cmp.ref.ids
    what = (
        "show the same primitive where the reference shows another"
        if category is Category.CLASSIFICATION
        else ("differ from the reference's colour (of each one's model, alike here) the same way")
    )
    return Flag(
        category,
        "ref",
        Kind.SHARED,
        int(region.sum()),
        bounding_box(region),
        sides(cmp.scene, region, cmp.ref.ids, cmp.ref.surface, other, who),
        diagnosis=Diagnosis.LIKELY_REFERENCE_BUG,
        mask=region,
        shared_by=labels,
        detail=f"{who}, independent of each other (no lineage in common), {what} on "
        f"{int(region.sum())} px off the edge bands: a disagreement they share is evidence against the reference, "
        "whatever either one's limits explain (csgcheck/harness/judge/cross.py)",
    )


def witness_flags(cmp: Comparison) -> dict[tuple[str, Category], WitnessCoverage]:
    """Step 2 (module docstring): each explained flag of each renderer witnessed, unwitnessed
    or contradicted, in place; returns each renderer's :class:`WitnessCoverage` per category."""
    shape = cmp.ref.ids.shape
    coverage: dict[tuple[str, Category], WitnessCoverage] = {}
    for category in Category:
        told = testimonies(cmp, category)
        for name in cmp.outputs:
            mine = [f for f in _own_flags(cmp, name, category) if f.verdict is Verdict.EXPLAINED]
            if not mine:
                continue
            witnesses = [told[w] for w in told if independent(cmp, name, w)]
            explained, seen = np.zeros(shape, bool), np.zeros(shape, bool)
            for flag in mine:
                seen |= _witness(cmp, category, name, flag, witnesses)
                if flag.verdict is Verdict.EXPLAINED:  # not a contradicted one
                    explained |= flag.mask
            coverage[(name, category)] = WitnessCoverage(int((seen & explained).sum()), int(explained.sum()))
    return coverage


def _witness(cmp: Comparison, category: Category, name: str, flag: Flag, witnesses: list[Testimony]) -> np.ndarray:
    """Ask each witness about ``flag`` (renderer ``name``'s, explained); set its witness and,
    when contradicted, its verdict. Returns the pixels a witness agrees with the reference at."""
    area = int(flag.mask.sum())
    agreed = np.zeros(flag.mask.shape, bool)
    said, against = [], []
    for w in witnesses:
        judged = flag.mask & w.judged
        if category is Category.SHADING:
            judged &= ~differ(cmp.shading[name].base, cmp.shading[w.name].base)  # the two models alike here
        if not judged.any():
            continue
        agree = judged & w.agrees
        sides_with = judged & _same(cmp, category, name, w.name)
        big = [r for r in regions(sides_with) if int(r.sum()) >= MIN_AREA]
        label = cmp.label(w.name)
        if big:
            n = int(sum(int(r.sum()) for r in big))
            against.append(
                f"{label} shows what {cmp.label(name)} shows, not the reference, at {n} of its {area} px "
                f"({100 * n / area:.0f} %)"
            )
            continue
        agreed |= agree
        said.append((label, int(agree.sum()), int(judged.sum())))
    if against:
        before = flag.diagnosis_text
        flag.witness, flag.explained = Witnessing.CONTRADICTED, False
        flag.diagnosis, flag.term = Diagnosis.CONTRADICTED, None
        flag.witness_detail = "contradicted by " + "; ".join(against)
        flag.detail = f"explained as {before} ({flag.detail}), but {flag.witness_detail}"
        return np.zeros_like(agreed)
    enough = min(MIN_AREA, area)
    good = [(label, n, m) for label, n, m in said if n >= enough]
    if good:
        flag.witness = Witnessing.WITNESSED
        flag.witness_detail = "witnessed by " + "; ".join(
            f"{label}: {100 * n / area:.0f} % of its pixels agree with the reference" for label, n, _ in good
        )
    else:
        flag.witness = Witnessing.NONE
        if said:
            flag.witness_detail = (
                "no witness ("
                + "; ".join(
                    f"{label} judged {m} of its {area} px and agrees with the reference at {n}" for label, n, m in said
                )
                + ")"
            )
        else:
            flag.witness_detail = "no witness (no independent renderer compared these pixels)"
    return agreed


def witness_predictions(cmp: Comparison) -> None:
    """Each prediction (a renderer's documented limit, waived before comparing) put to the
    renderers independent of its own, as an explained flag's is (:func:`witness_flags`), in
    the IDs: its ``witness`` says which of them judged its pixels and agrees with the
    reference there. Informs only: a renderer that disagrees with the reference there has a
    flag of its own."""
    told = testimonies(cmp, Category.CLASSIFICATION)
    for prediction in cmp.predictions:
        area = int(prediction.mask.sum())
        if not area or prediction.renderer not in cmp.outputs:
            continue
        said = []
        for w in (t for n, t in told.items() if independent(cmp, prediction.renderer, n)):
            judged = prediction.mask & w.judged
            if judged.any():
                said.append((cmp.label(w.name), int((judged & w.agrees).sum()), int(judged.sum())))
        good = [f"{label}: {100 * n / area:.0f} % of its pixels" for label, n, _ in said if n >= min(MIN_AREA, area)]
        if good:
            prediction.witness = f"witnessed by {'; '.join(good)} agree with the reference (IDs)"
        else:
            prediction.witness = "no witness (no independent renderer compared these pixels in the IDs)"
