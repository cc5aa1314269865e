"""The harness's self-test (issue 10): plant each fault in the reference and require, on
every scene where the fault changes the picture, an unexplained flag in the fault's
category. A fault that changes the picture and passes is a blind spot of the harness.

"Changes the picture" is measured against the clean reference: a connected region
(:func:`csgcheck.harness.judge.regions.regions`) of at least
:data:`csgcheck.harness.judge.regions.MIN_AREA` pixels where the faulty render's IDs differ,
or its colour by more than the shading threshold, outside
every edge band (the clean reference's and each other renderer's, plain and nudged: an
edge may fall either side of a pixel centre) and outside the regions where no renderer
can witness the change (for a shading fault, where every renderer compared in colour has
a predicted limit: POV-Ray cannot see a sphere beyond its maximum distance; for a
classification fault, where every renderer has a predicted limit), or a silhouette that
has moved on average by more than two exact renderers' may
(:data:`csgcheck.harness.judge.silhouette.MAX_SHIFT_PX`). A fault that moves a few edge-band pixels at
random is not required to be caught (the band is where any two renderers may differ),
nor one whose change the scene does not show (a reflection fault
in a scene without mirrors).

The faults are the twelve of :data:`csgcheck.reference_renderer.faults.SELF_TEST_FAULTS`, the
blind-spot faults of :data:`csgcheck.reference_renderer.faults.BLIND_SPOT_FAULTS`, each of which
passed the harness before issue 10, and the edge-moving faults of
:data:`csgcheck.reference_renderer.faults.EDGE_FAULTS` (a shadow's or a reflection's edge moved 1 or
2 px), which the light-path band hid while it rested on position alone (issue 22).

Every kind of explanation could hide a fault of its kind: :data:`GUARDS` names, per kind,
the planted faults it could hide, and :func:`guards` says, per kind, on which scenes the
clean comparison uses it and whether each of its faults is caught there (issue 22).
"""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass

import numpy as np

from csgcheck.harness.judge import silhouette
from csgcheck.harness.judge.compare import Comparison, compare
from csgcheck.harness.judge.flags import SHADING_THRESHOLD, Category, Diagnosis, Verdict
from csgcheck.harness.judge.regions import MIN_AREA, edge_band, regions
from csgcheck.harness.renderers import BUILTIN, RenderCache
from csgcheck.reference_renderer.faults import BLIND_SPOT_FAULTS, EDGE_FAULTS, SELF_TEST_FAULTS
from csgcheck.scenes import Scene
from csgcheck.scenes.request import RenderRequest

#: Faults that change which primitive a pixel shows: caught by the ID comparison. The
#: others change only colour: caught by the shading comparison against POV-Ray.
CLASSIFICATION_FAULTS = frozenset(
    {
        "swap-union-intersection",
        "camera-shift",
        "cone-apex-base-swap",
        "box-v2-v3-swap",
        "csg-tolerance-zero",
        "sphere-larger",
        "flength-default",
    }
)
ALL_FAULTS = (*SELF_TEST_FAULTS, *BLIND_SPOT_FAULTS, *EDGE_FAULTS)

#: Per kind of explanation, the planted faults of the kind it could hide: where the judge
#: explains a flag so, a fault that changes the picture the same way must still be flagged
#: unexplained (the explanation's evidence, a render that reproduces the other renderer,
#: must not reproduce the fault).
GUARDS: dict[Diagnosis, tuple[str, ...]] = {
    # which of two coincident faces shows (the nudged render decides)
    Diagnosis.COINCIDENT_SURFACES: ("csg-tolerance-zero",),
    # a surface named after the wrong primitive of a union
    Diagnosis.UNITED_SURFACES: ("cone-exit-surface",),
    # a tie between two operands broken the wrong way
    Diagnosis.COINCIDENT_TIE: ("swap-union-intersection",),
    # which of two coincident faces shows, decided by nudging one operand alone
    Diagnosis.COINCIDENT_ONE_OPERAND: ("csg-tolerance-zero", "swap-union-intersection"),
    # the specular term cut elsewhere than at the thesis's N.H 0.6
    Diagnosis.SPECULAR_CUT: ("specular-cut-low", "specular-cut-high"),
    # a feeler blocked by the point's own surface (shadow acne)
    Diagnosis.COINCIDENT_SHADOW_RAYS: ("no-offset",),
    # a feeler blocked by a solid it should not reach
    Diagnosis.POV_TOLERANCES: ("shadow-past-lamp",),
    # a polygon's or a box's faces wrong
    Diagnosis.POV_DROPPED_POLYGON: ("box-v2-v3-swap",),
    # normals the wrong way round
    Diagnosis.POV_INSIDE_SOLID: ("inward-normals",),
    # a primitive of the wrong size
    Diagnosis.POV_ABSOLUTE_SIZE: ("sphere-larger",),
    # a shadow's or a reflection's edge moved by a pixel or two
    Diagnosis.LIGHT_PATH_EDGE: EDGE_FAULTS,
    # a primitive of the wrong size where it touches another (a tessellated renderer's allowance)
    Diagnosis.WITHIN_DEVIATIONS: ("sphere-larger",),
    # a lamp's light lost where it grazes a surface (feelers blocked or moved at the terminator)
    Diagnosis.SHADOW_TERMINATOR: ("shadow-edge-1px", "shadow-edge-2px"),
    # normals the wrong way round (surfaces taken as seen from behind)
    Diagnosis.ONE_SIDED: ("inward-normals",),
    # a box's faces wrong where a half-space's slivers meet the rays
    Diagnosis.FLOAT32_RAY_TEST: ("box-v2-v3-swap",),
}


def expected_category(fault: str) -> Category:
    """The flag category a fault must be caught in."""
    return Category.CLASSIFICATION if fault in CLASSIFICATION_FAULTS else Category.SHADING


@dataclass(frozen=True)
class Row:
    """One fault planted in one scene."""

    scene: str
    fault: str
    #: the largest region (pixels) where the faulty reference differs from the clean one
    changed: int
    #: the largest mean silhouette displacement (pixels) between the faulty and clean IDs
    shift: float
    #: categories of the unexplained flags of the faulty comparison
    categories: tuple[str, ...]
    seconds: float
    #: the kinds of explanation the clean comparison of this scene uses
    explains: tuple[str, ...] = ()
    #: the largest region (pixels) where the faulty reference shows another primitive (None:
    #: not measured)
    ids_changed: int | None = None

    @property
    def expected(self) -> str:
        """The fault's category (:func:`expected_category`), unless it changes which primitive
        shows nowhere in this scene (no region, no silhouette moved) but changes its colour:
        then it can only be seen, and must be caught, as shading (a camera shifted by a
        pixel over one plane filling the picture)."""
        category = expected_category(self.fault)
        if (
            category is Category.CLASSIFICATION
            and self.ids_changed is not None
            and self.ids_changed < MIN_AREA
            and abs(self.shift) <= silhouette.MAX_SHIFT_PX
        ):
            return Category.SHADING
        return category

    @property
    def relevant(self) -> bool:
        """Whether the fault changes the picture of this scene."""
        return self.changed >= MIN_AREA or abs(self.shift) > silhouette.MAX_SHIFT_PX

    @property
    def caught(self) -> bool:
        return self.expected in self.categories

    @property
    def ok(self) -> bool:
        """Caught where it changes the picture (elsewhere anything goes)."""
        return self.caught or not self.relevant

    def to_json(self) -> dict[str, object]:
        return {
            "scene": self.scene,
            "fault": self.fault,
            "changed": self.changed,
            "shift": self.shift,
            "expected": self.expected,
            "categories": list(self.categories),
            "relevant": self.relevant,
            "caught": self.caught,
            "ok": self.ok,
            "seconds": self.seconds,
            "explains": list(self.explains),
            "ids_changed": self.ids_changed,
        }


def changed_pixels(clean, faulty, ignore: np.ndarray | None = None, colour: bool = True) -> int:
    """The largest connected region where the faulty render shows another primitive or
    (``colour``) another colour, outside the clean render's edge band and ``ignore``."""
    left_out = edge_band(clean.ids) if ignore is None else edge_band(clean.ids) | ignore
    changed = clean.ids != faulty.ids
    if colour:
        changed |= np.abs(faulty.colour.astype(float) - clean.colour.astype(float)).max(axis=2) > SHADING_THRESHOLD
    return max((int(r.sum()) for r in regions(changed & ~left_out)), default=0)


def unwitnessed(clean_cmp: Comparison) -> dict[str, np.ndarray]:
    """Per fault category, the pixels where no renderer can witness a change: every other
    renderer's edge bands (plain and nudged renders alike), and the pixels under a predicted
    limit of every renderer compared in that category (in colour: those with a shading) where
    it cannot show the exact picture (not an emulated one: there the reference under the
    tool's rule, fault and all, is compared)."""
    shape = clean_cmp.ref.ids.shape
    bands = np.zeros(shape, bool)
    for out in [*clean_cmp.outputs.values(), *clean_cmp.cache.outputs()]:
        if out.renderer != "ref" and out.ok and out.ids is not None:
            bands |= edge_band(out.ids)
    every = np.ones(shape, bool) if clean_cmp.outputs else np.zeros(shape, bool)
    shaded = np.ones(shape, bool) if clean_cmp.shading else np.zeros(shape, bool)
    for name in clean_cmp.outputs:
        # where the reference under the tool's rule stands in, a fault still shows
        mine = clean_cmp.predicted_for(name, emulated=False)
        every &= mine
        if name in clean_cmp.shading:
            shaded &= mine
    return {Category.SHADING: bands | shaded, Category.CLASSIFICATION: bands | every}


def planted(scene: str, fault: str, clean, faulty, blind: dict[str, np.ndarray], explains: tuple[str, ...] = ()) -> Row:
    """The row of ``fault`` before it is judged: how far its render ``faulty`` changes the
    clean one where a renderer can witness it (``blind``: :func:`unwitnessed`), which says
    whether it is relevant and in which category it must be caught."""
    shifts = silhouette.shifts(faulty.ids, clean.ids, np.zeros(clean.ids.shape, bool))
    return Row(
        scene,
        fault,
        changed_pixels(clean, faulty, blind[expected_category(fault)]),
        max((s.pixels for s in shifts), key=abs, default=0.0),
        (),
        0.0,
        explains,
        changed_pixels(clean, faulty, blind[Category.CLASSIFICATION], colour=False),
    )


def run(
    scene: Scene,
    faults: Iterable[str] = ALL_FAULTS,
    size: tuple[int, int] | None = (320, 200),
    precision: str = "fp64",
    cache: RenderCache | None = None,
    progress: Callable[[Row], None] | None = None,
    renderers: Sequence[str] = BUILTIN,
    enough: int | None = None,
    clean: Comparison | None = None,
) -> list[Row]:
    """Plant each fault in ``scene`` and compare (the other renderers run once: their
    renders stay in ``cache``, each fault's reference renders are forgotten once judged);
    ``renderers``: the comparison's (default every built-in one); ``size`` None: the scene's;
    ``enough``: stop once that many faults that change the picture have been judged;
    ``clean``: the scene's clean comparison of that request when the caller has it already."""
    cache = cache if cache is not None else RenderCache()
    request = RenderRequest(size=size, precision=precision)
    clean_cmp = clean if clean is not None else compare(scene, request, renderers, cache=cache)
    clean, blind = clean_cmp.ref, unwitnessed(clean_cmp)
    explains = tuple(sorted({f.diagnosis.value for f in clean_cmp.flags if f.verdict is Verdict.EXPLAINED}))
    rows = []
    for fault in faults:
        t0 = time.perf_counter()
        faulty_request = request.replace(faults={fault})
        row = planted(scene.name, fault, clean, clean_cmp.reference(faults={fault}), blind, explains)
        if row.relevant:  # otherwise the fault is not seen in this scene: nothing to catch
            cmp = compare(scene, faulty_request, renderers, cache=cache)
            row = dataclasses.replace(row, categories=tuple(sorted({f.category.value for f in cmp.unexplained})))
        cache.forget(lambda name, r: name == "ref" and bool(r.faults))
        row = dataclasses.replace(row, seconds=time.perf_counter() - t0)
        rows.append(row)
        if progress:
            progress(row)
        if enough is not None and sum(r.relevant for r in rows) >= enough:
            break
    return rows


def describe(row: Row) -> str:
    """One line of the self-test's table."""
    if not row.relevant:
        verdict = "not seen here"
    elif row.caught:
        verdict = f"caught ({row.expected})"
    else:
        verdict = f"MISSED: expected {row.expected}, got {', '.join(row.categories) or 'no unexplained flag'}"
    return f"{row.scene:18s} {row.fault:26s} {row.changed:7d} px, edges {row.shift:+.2f} px  {verdict}"


@dataclass(frozen=True)
class Guard:
    """One kind of explanation and one fault it could hide, over a self-test's rows."""

    kind: Diagnosis
    fault: str
    #: scenes whose clean comparison explains a flag by :attr:`kind`
    in_use: tuple[str, ...]
    #: scenes where the fault changes the picture, and those where it is caught
    shown: tuple[str, ...]
    caught: tuple[str, ...]

    @property
    def ok(self) -> bool:
        """Caught wherever it shows."""
        return set(self.shown) <= set(self.caught)


def guards(rows: Iterable[Row]) -> list[Guard]:
    """Per kind of :data:`GUARDS` and each of its faults among ``rows``: where the kind is in
    use and where the fault is caught."""
    rows = list(rows)
    out = []
    for kind, faults in GUARDS.items():
        in_use = tuple(sorted({r.scene for r in rows if kind.value in r.explains}))
        for fault in faults:
            mine = [r for r in rows if r.fault == fault]
            if not mine:
                continue
            shown = tuple(r.scene for r in mine if r.relevant)
            caught = tuple(r.scene for r in mine if r.relevant and r.caught)
            out.append(Guard(kind, fault, in_use, shown, caught))
    return out


def describe_guard(guard: Guard) -> str:
    """One line of the self-test's table of explanations and the faults they could hide."""
    use = ", ".join(guard.in_use) if guard.in_use else "no scene here"
    if not guard.shown:
        verdict = "not seen here"
    elif guard.ok:
        verdict = f"caught in {len(guard.caught)} of {len(guard.shown)}"
    else:
        missed = sorted(set(guard.shown) - set(guard.caught))
        verdict = f"MISSED in {', '.join(missed)}"
    return f"{guard.kind.value:44s} {guard.fault:22s} in use: {use:30s} {verdict}"
