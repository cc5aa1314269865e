"""The regression report: per scene pictures, difference maps and flags (the failures first:
:mod:`~csgcheck.harness.report.triage`), an index over scenes (the failing first) with a
failures-only view (``failures.html``), a JSON summary beside it, and the comparison with a
stored baseline, also written onto each scene's page.

Exit codes (like OpenImageIO's ``idiff``): 0 everything agrees, is explained or undecided
(``flags.Verdict``: shown and counted apart; ``fail_undecided`` makes it 1), 1 an
unexplained flag, a failed metamorphic check or a regression against the baseline, 2 a
usage or scene error, 3 a renderer could not run (the report is still written), 4 a scene
was not checked (``flags.Status.NOT_CHECKED``: the model on too few pixels, or no renderer
but the reference compared on enough of them): a CI must not pass on a comparison that
compared nothing, and 4 tells it from a disagreement.
"""

from __future__ import annotations

import dataclasses
import datetime
import functools
import json
import re
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from urllib.parse import quote

import numpy as np

from csgcheck.harness.judge.compare import COVERAGE_FLOOR, Comparison, model_of
from csgcheck.harness.judge.flags import Status, Verdict
from csgcheck.harness.renderers import BUILTIN, FULL
from csgcheck.harness.report import baseline_pictures, pictures, triage
from csgcheck.harness.report.baseline import Change, Severity, changes, coverage_text, labels, renderers_of, shadings
from csgcheck.harness.report.log_text import printable
from csgcheck.harness.report.output_dir import OutputFolder
from csgcheck.harness.report.pictures import (
    VERDICT_COLOURS,
    ColourBar,
    colour_bar,
    crop,
    crop_of,
    enlarge,
    heat,
    hotspot,
    id_diff,
    outline,
)
from csgcheck.scenes import images
from csgcheck.translators.palette import id_colours

TEMPLATES = Path(__file__).resolve().parent / "templates"
EXIT_OK, EXIT_FAIL, EXIT_USAGE, EXIT_RENDERER, EXIT_NOT_CHECKED = 0, 1, 2, 3, 4
#: Names a scene's folder may not take in the report folder: the index's own files.
RESERVED_NAMES = frozenset({"index.html", "failures.html", "summary.json"})
#: Prefixes of the studies' folders (listed on the index as studies, not scenes).
STUDY_PREFIXES = ("tradeoff-", "stress-")
#: Longest folder name made from a scene's name.
MAX_SLUG = 100


def write_atomic(path: Path, data: str | bytes) -> None:
    """Write a file through a uniquely named temporary file in the same folder, renamed into
    place (:func:`csgcheck.scenes.images.atomic_output`): safe across processes and threads."""
    images.write_bytes_atomic(path, data.encode("utf-8") if isinstance(data, str) else data)


def slug(name: str) -> str:
    """A scene's name as a safe folder name: ``[A-Za-z0-9._-]`` only (anything else
    becomes ``_``), no leading dot (so never ``.`` or ``..``), not empty, at most
    :data:`MAX_SLUG` characters."""
    s = re.sub(r"[^A-Za-z0-9._-]+", "_", name).lstrip(".")[:MAX_SLUG]
    return s or "scene"


def unique_slugs(names: Iterable[str]) -> list[str]:
    """:func:`slug` of each name, made unique within one report (ignoring case, for
    case-insensitive file systems) by a ``-2``, ``-3``... suffix, and kept off the index's own
    files and the studies' folder names."""
    used: set[str] = set()
    out = []
    for name in names:
        base = slug(name)
        if base.lower().startswith(STUDY_PREFIXES):
            base = f"scene-{base}"
        candidate, k = base, 2
        while candidate.lower() in used or candidate.lower() in RESERVED_NAMES:
            candidate, k = f"{base}-{k}", k + 1
        used.add(candidate.lower())
        out.append(candidate)
    return out


def page_link(folder_name: str, file: str = "index.html") -> str:
    """A relative link from the index to ``file`` in a scene's or study's folder:
    ``./NAME/FILE`` with NAME percent-encoded, so that no name reads as a URL scheme."""
    return f"./{quote(folder_name, safe='')}/{quote(file)}"


def save_figure(fig, path: Path) -> None:
    """Save a matplotlib figure atomically and close it (:meth:`OutputFolder.write_figure`)."""
    OutputFolder.of(path.parent).write_figure(path.name, fig)


@functools.cache
def _env():
    """The templates' environment, one per process: it keeps each template compiled (Jinja's
    cache lives in its Environment, ``jinja2.Environment(cache_size=400)``), so the scenes
    of a run do not compile the page again each."""
    import jinja2

    # every template is HTML: escape every value (scene names come from file names)
    return jinja2.Environment(loader=jinja2.FileSystemLoader(str(TEMPLATES)), autoescape=True)


# ------------------------------------------------------------------ pictures
@dataclass
class Picture:
    """One picture on a scene's page, shown ``width`` CSS pixels wide."""

    file: str
    caption: str
    width: int
    #: a heat map's scale (pictures.colour_bar)
    bar: ColourBar | None = None
    #: (CSS colour, what it means) for the colours drawn
    legend: tuple[tuple[str, str], ...] = ()


@dataclass
class Pair:
    """The reference's picture and one renderer's of the same kind (``colour`` or ``IDs``),
    side by side and in a wipe / flicker widget; ``key`` is the widget's HTML id."""

    key: str
    kind: str
    ref: Picture
    other: Picture


@dataclass
class FlagView:
    """One row of the flags table: the flag as in the summary, its number and its crops."""

    number: int
    flag: dict[str, object]
    crops: list[Picture] = field(default_factory=list)

    @property
    def verdict(self) -> Verdict:
        return triage.verdict_of(self.flag)


@dataclass
class RendererView:
    """What the scene's page shows of one renderer: its flags (those that fail or may fail
    the run shown, the explained ones collapsed), its pairs and its difference pictures."""

    name: str
    label: str
    anchor: str
    pairs: list[Pair] = field(default_factory=list)
    differences: list[Picture] = field(default_factory=list)
    standing: triage.Standing = triage.Standing.AGREES
    #: unexplained, then undecided (triage.VERDICT_ORDER), each by number
    shown_flags: list[FlagView] = field(default_factory=list)
    explained_flags: list[FlagView] = field(default_factory=list)

    def take_flags(self, flags: Iterable[FlagView]) -> None:
        """Keep ``flags`` (already in :data:`triage.VERDICT_ORDER`) for this section."""
        for fv in flags:
            (self.explained_flags if fv.verdict is Verdict.EXPLAINED else self.shown_flags).append(fv)


def _css(rgb: tuple[float, float, float] | tuple[int, int, int]) -> str:
    """An 8-bit or a float [0, 1] colour (drawn with no gamma) as CSS ``#rrggbb``."""
    values = [round(255 * c) if isinstance(c, float) else c for c in rgb]
    return "#" + "".join(f"{v:02x}" for v in values)


#: What the ID-difference picture's colours mean.
ID_DIFF_LEGEND = (
    (_css((pictures.FAINT_GREY,) * 3), "agrees (the scene, faint)"),
    (_css(pictures.PREDICTED_COLOUR), "predicted"),
    (_css(VERDICT_COLOURS[Verdict.UNEXPLAINED]), "flagged, unexplained"),
    (_css(VERDICT_COLOURS[Verdict.EXPLAINED]), "explained"),
    (_css(VERDICT_COLOURS[Verdict.UNDECIDED]), "undecided"),
)
#: What the flag outlines' colours mean.
OUTLINE_LEGEND = tuple((_css(VERDICT_COLOURS[v]), v.value) for v in Verdict)


#: Widest a pair's pictures are shown (CSS pixels).
PAIR_WIDTH = 420


class _ScenePictures:
    """Writes one scene's pictures into its folder and describes them for the page."""

    def __init__(self, cmp: Comparison, folder: OutputFolder):
        self.cmp, self.folder = cmp, folder
        self.n = len(cmp.scene.primitives)
        self.scale = 2 if cmp.size[0] <= 480 else 1
        self.width = min(480, cmp.size[0] * self.scale)  # shown at up to 480 px wide: two or three a row
        self.numbered = list(enumerate(cmp.flags, 1))
        self._refs: dict[str, np.ndarray] = {}

    def save(self, name: str, img: np.ndarray, caption: str, **extra) -> Picture:
        """``img`` (linear float RGB) enlarged as ``NAME.png``."""
        self.folder.write_png(f"{name}.png", np.asarray(enlarge(img, self.scale)).astype(np.uint8))
        return Picture(f"{name}.png", caption, self.width, **extra)

    def overview(self) -> list[Picture]:
        """The reference with every flag outlined and numbered, and its IDs; and the index
        page's thumbnail, the plain reference picture (``ref.png``, also the pairs' left side)."""
        ref = self.cmp.ref
        self.folder.write_png("ref.png", images.quantize(ref.colour))
        label_px = round(pictures.LABEL_PX * self.cmp.size[0] * self.scale / self.width)
        drawn = [(k, f) for k, f in self.numbered if f.mask is not None]
        self.folder.write_png("ref_flags.png", outline(ref.colour, drawn, self.scale, label_px).astype(np.uint8))
        caption = "Reference renderer (thesis specular), flagged regions outlined and numbered: click one for its row"
        return [
            Picture("ref_flags.png", caption, self.width, legend=OUTLINE_LEGEND),
            self.save("ref_ids", id_colours(ref.ids, self.n), "Reference: visible primitive per pixel"),
        ]

    def hotspots(self) -> list[dict[str, object]]:
        """A link over the outlined picture per outlined flag, to its row."""
        return [
            {"number": k, "title": f"flag {k}: {f.diagnosis_text}", **hotspot(f.box, self.cmp.size)}
            for k, f in self.numbered
            if f.mask is not None
        ]

    def pair(self, key: str, kind: str, ref: Picture, other: Picture) -> Pair:
        """``ref`` and ``other`` as a pair, both shown :data:`PAIR_WIDTH` wide at most (the two
        and the compare widget side by side on a page 1400 px wide)."""
        width = min(self.width, PAIR_WIDTH)
        return Pair(key, kind, dataclasses.replace(ref, width=width), dataclasses.replace(other, width=width))

    def reference_of(self, name: str) -> np.ndarray:
        """The reference's colour renderer ``name`` is compared with in colour: the reference
        of the model it declares, unless its colour has a caption of its own (POV-Ray's,
        OpenSCAD's preview)."""
        if name not in self._refs:
            model = model_of(self.cmp.renderers[name])
            own = getattr(self.cmp.renderers[name], "colour_caption", None) is not None
            self._refs[name] = self.cmp.ref.colour if own or model == FULL else self.cmp.under(model).ref.colour
        return self._refs[name]

    def renderer(self, name: str, plain_ref: Picture, ref_ids: Picture) -> RendererView | None:
        """Renderer ``name``'s pairs and difference pictures (None: it did not render)."""
        cmp = self.cmp
        out, label, stem = cmp.outputs[name], cmp.label(name), _stem(name)
        if not out.ok:
            return None
        view = RendererView(name, label, triage.renderer_anchor(name))
        if out.colour is not None:
            view.pairs.append(self.pair(f"pair-{stem}-colour", "colour", *self._colour_pair(name, plain_ref)))
        if out.ids is not None:
            other = self.save(f"{stem}_ids", id_colours(out.ids, self.n), f"{label}: visible primitive per pixel")
            view.pairs.append(self.pair(f"pair-{stem}-ids", "IDs", ref_ids, other))
        if name in cmp.classification:
            c = cmp.classification[name]
            img = id_diff(c.mismatch, c.mismatch & c.predicted, cmp.ref.colour, cmp.flags, name)
            caption = f"ID disagreement with {label}, over the reference faintly"
            view.differences.append(self.save(f"{stem}_iddiff", img, caption, legend=ID_DIFF_LEGEND))
        view.differences += self._shading(name)
        return view

    def _colour_pair(self, name: str, plain_ref: Picture) -> tuple[Picture, Picture]:
        out, label, stem = self.cmp.outputs[name], self.cmp.label(name), _stem(name)
        caption = getattr(self.cmp.renderers[name], "colour_caption", None)
        model = model_of(self.cmp.renderers[name])
        if caption is not None or model == FULL:
            return plain_ref, self.save(stem, out.colour, caption or f"{label}, its colour.png (decoded to linear)")
        ref = self.save(
            f"{stem}_model_ref", self.reference_of(name), f"the reference as {label} models it ({model.describe()})"
        )
        return ref, self.save(stem, out.colour, f"{label}, its colour.png (decoded to linear)")

    def _shading(self, name: str) -> list[Picture]:
        """The heat maps of renderer ``name``'s colour against the reference's, each with its colour bar."""
        cmp, label, stem = self.cmp, self.cmp.label(name), _stem(name)
        out, shading = cmp.outputs[name], cmp.shading.get(name)
        model = model_of(cmp.renderers[name])
        if model == FULL:
            diff = shading.diff_map if shading is not None else None
        elif getattr(cmp.renderers[name], "colour_caption", None) is None and out.colour is not None:
            diff = np.abs(np.clip(self.reference_of(name), 0, 1) - out.colour).max(axis=2)
        else:
            diff = None
        what = "reference" if model == FULL else "reference of its model"
        pics = []
        if diff is not None:
            caption = f"|{what} − {label}|, the largest channel"
            pics.append(self.save(f"{stem}_absdiff", heat(diff, 0.1), caption, bar=colour_bar(0.1, "|Δ| (linear)")))
        if shading is not None:
            pics.append(
                self.save(
                    f"{stem}_ssim",
                    heat(1 - shading.ssim_map, 0.5),
                    f"1 − SSIM map against {label}",
                    bar=colour_bar(0.5, "1 − SSIM"),
                )
            )
            pics.append(
                self.save(
                    f"{stem}_flip",
                    heat(shading.flip_map, 1.0),
                    f"FLIP error map against {label}",
                    bar=colour_bar(1.0, "FLIP"),
                )
            )
        return pics

    def flag(self, k: int, f) -> FlagView:
        """Flag number ``k``: its crops (reference and other renderer, colour and IDs) as ``flag-K-*.png``."""
        cmp, where = self.cmp, crop_of(f.box, self.cmp.size)
        out = cmp.outputs.get(f.renderer)
        out = out if out is not None and out.ok else None
        label = cmp.label(f.renderer)
        sources = [("ref", "reference", self.reference_of(f.renderer) if out is not None else cmp.ref.colour)]
        if out is not None and out.colour is not None:
            sources.append(("other", label, out.colour))
        sources.append(("ref-ids", "reference IDs", id_colours(cmp.ref.ids, self.n)))
        if out is not None and out.ids is not None:
            sources.append(("ids", f"{label} IDs", id_colours(out.ids, self.n)))
        crops = []
        for suffix, caption, img in sources:
            file = f"flag-{k}-{suffix}.png"
            self.folder.write_png(file, crop(img, f, where).astype(np.uint8))
            crops.append(Picture(file, caption, where.shown_width))
        return FlagView(k, f.to_json(), crops)


def write_scene(cmp: Comparison, folder: Path | OutputFolder, metamorphic=None, before=None) -> dict[str, object]:
    """The scene's pictures and page; returns the scene's JSON summary (``before``: the
    baseline's small pictures by renderer, shown against this run's: :mod:`.baseline_pictures`)."""
    folder = OutputFolder.of(folder).make()
    pics = _ScenePictures(cmp, folder)
    overview = pics.overview()
    plain_ref = Picture("ref.png", "Reference renderer (thesis specular)", pics.width)
    summary = cmp.to_json()
    summary["folder"] = folder.name
    summary["metamorphic"] = [m.to_json() for m in metamorphic] if metamorphic is not None else None
    ran = [name for name in cmp.renderers if name in cmp.outputs]  # as the run names them: POV-Ray first
    views = [v for v in (pics.renderer(name, plain_ref, overview[1]) for name in ran) if v is not None]
    flags = {k: pics.flag(k, f) for k, f in pics.numbered}
    others = RendererView("", "renderers with no pictures", "flags-other")
    others.take_flags(_sections(summary, views, [flags[k] for k in triage.flag_order(summary["flags"])]))
    colours = {"ref": cmp.ref.colour, **{r: o.colour for r, o in cmp.outputs.items() if o.ok and o.colour is not None}}
    summary["pictures"] = baseline_pictures.write_thumbnails(folder, colours)
    before_after = baseline_pictures.before_after(folder, summary["pictures"], before, cmp.labels, cmp.size)
    page = (
        _env()
        .get_template("scene.html")
        .render(
            name=printable(cmp.scene.name),  # a file's name: may hold controls, or bytes not UTF-8
            size=cmp.size,
            precision=cmp.precision,
            status=cmp.status,
            status_class=_status_class(cmp.status),
            not_checked=summary["not_checked"],
            coverage_floor=COVERAGE_FLOOR,
            failures=cmp.failures,
            failure_anchor=triage.failure_anchor,
            labels=cmp.labels,
            renderers=summary["renderers"],
            overview=overview,
            hotspots=pics.hotspots(),
            views=sorted(views, key=lambda v: v.standing.rank),
            flags=list(flags.values()),
            other_flags=others if others.shown_flags or others.explained_flags else None,
            **_scene_baseline_context(summary, None, None),
            classification=cmp.classification,
            shading=summary["shading"],
            timings=cmp.timings,
            metamorphic=summary["metamorphic"],
            predictions=summary["predictions"],
            before_after=before_after,
        )
    )
    folder.write("index.html", page)
    folder.write("summary.json", json.dumps(summary, indent=2))
    return summary


def _sections(summary: dict, views: list[RendererView], ordered: list[FlagView]) -> list[FlagView]:
    """Give each renderer's section its standing and its flags (``ordered``: in
    :data:`triage.VERDICT_ORDER`); returns the flags of no section's renderer (one that did
    not render), for a section of their own."""
    by_name = {v.name: v for v in views}
    for v in views:
        v.standing = triage.standing(summary, v.name)
        v.take_flags(fv for fv in ordered if fv.flag["renderer"] == v.name)
    return [fv for fv in ordered if fv.flag["renderer"] not in by_name]


#: Where ``write_index`` rewrites a scene's page with the baseline's changes: the block
#: between ``<!-- csgcheck:NAME -->`` and ``<!-- /csgcheck:NAME -->``, rendered from the
#: template ``_scene_NAME.html`` (each a partial the page includes between its markers). A
#: value on the page is escaped (``autoescape``), so no scene's name can write a marker.
SCENE_BLOCKS = ("summary", "baseline")


def _scene_baseline_context(summary: dict, found: list[dict] | None, before: dict | None) -> dict[str, object]:
    """What the page's blocks :data:`SCENE_BLOCKS` show: the problems, worst first, with
    links to them; the notes; and the changes against the baseline (``found``: None where
    none was compared, as when the scene's page is first written). ``scene`` and ``before``
    (the baseline's summary of the scene, None where it has none) are there for a block
    that sets the two side by side."""
    return {
        "scene": summary,
        "before": before,
        "problems": triage.problems(summary, found),
        "notes": triage.notes(summary, found),
        "compared": found is not None,
        "regressions": triage.regressions_of(found),
        "drifts": [c for c in found or () if c["severity"] == Severity.WARNING.value],
    }


def _marker(name: str, end: bool = False) -> str:
    return f"<!-- {'/' if end else ''}csgcheck:{name} -->"


def rewrite_scene_blocks(page: str, context: dict[str, object]) -> str:
    """``page`` with each of its :data:`SCENE_BLOCKS` rendered anew from ``context``; a page
    without a block's markers (written by an older csgcheck) keeps what it has."""
    for name in SCENE_BLOCKS:
        head, start, rest = page.partition(_marker(name))
        body, end, tail = rest.partition(_marker(name, end=True))
        if start and end:
            html = _env().get_template(f"_scene_{name}.html").render(**context)
            page = head + start + html + end + tail
    return page


def _update_scene_pages(folder: Path, scene_summaries: list[dict], found: list[dict], baseline: dict) -> None:
    """Write the baseline's changes onto each scene's page (its summary of problems and its
    block against the baseline): the pages are written as each scene is compared, before
    the run's changes are known (``report_cmd.run`` compares with the baseline last)."""
    root = OutputFolder.of(folder)
    accepted = {b["scene"]: b for b in baseline.get("scenes", [])}  # by name, as baseline.changes matches them
    for s in scene_summaries:
        if not s.get("folder"):
            continue
        scene_folder = root / str(s["folder"])
        page = scene_folder.read_text("index.html")
        if page is None:
            continue
        context = _scene_baseline_context(s, triage.of_scene(found, s), accepted.get(s["scene"]))
        new = rewrite_scene_blocks(page, context)
        if new != page:
            scene_folder.write("index.html", new)


def _stem(name: str) -> str:
    """The file stem of renderer ``name``'s pictures on its scene's page (a user's name
    cannot take a page file's: ``ref``, ``pov``...)."""
    return name if name in BUILTIN else f"renderer-{name}"


def _status_class(status: str) -> str:
    classes = {"agree": "agree", "explained": "explained", "undecided": "undecided", "not checked": "notchecked"}
    return classes.get(status, "unexplained")


# ------------------------------------------------------------------ the whole report
@dataclass
class ReportResult:
    exit_code: int
    summary: dict[str, object]
    index: Path
    changes: list[Change] = field(default_factory=list)

    @property
    def regressions(self) -> list[str]:
        """The messages of the changes that fail the run."""
        return [c.message for c in self.changes if c.severity is Severity.REGRESSION]


def exit_code(scene_summaries: list[dict[str, object]], regress: list[str], fail_undecided: bool = False) -> int:
    """0, 1, 3 or 4 as in the module docstring."""
    bad = any(s["status"] == "unexplained" for s in scene_summaries)
    bad |= fail_undecided and any(f.get("verdict") == "undecided" for s in scene_summaries for f in s["flags"])
    bad |= any(m and not all(x["ok"] for x in m) for m in (s.get("metamorphic") for s in scene_summaries))
    if bad or regress:
        return EXIT_FAIL
    if any(s["failures"] for s in scene_summaries):
        return EXIT_RENDERER
    if any(s["status"] == Status.NOT_CHECKED for s in scene_summaries):
        return EXIT_NOT_CHECKED
    return EXIT_OK


def write_index(
    folder: Path,
    scene_summaries: list[dict[str, object]],
    info: dict[str, str],
    baseline=None,
    fail_undecided: bool = False,
) -> ReportResult:
    """The index page, its failures view (``failures.html``: the failing scenes only) and
    ``summary.json``, with the baseline comparison, also written onto each scene's page
    (``fail_undecided``: an undecided flag fails the run too). The index lists the failing
    scenes first (:func:`triage.scene_rank`), the run's order kept within each rank."""
    summary = {"generated": info["generated"], "tools": info["tools"], "scenes": scene_summaries}
    found = changes(summary, baseline) if baseline else []
    regress = [c.message for c in found if c.severity is Severity.REGRESSION]
    code = exit_code(scene_summaries, regress, fail_undecided)
    summary["regressions"] = regress
    summary["changes"] = [c.to_json() for c in found]
    summary["exit_code"] = code
    if baseline:
        _update_scene_pages(folder, scene_summaries, summary["changes"], baseline)
    ranked = sorted(
        ((s, triage.of_scene(summary["changes"], s)) for s in scene_summaries),
        key=lambda sc: triage.scene_rank(sc[0], sc[1], fail_undecided),
    )
    rows = [_index_row(s, mine, triage.fails(s, mine, fail_undecided)) for s, mine in ranked]
    overall = {EXIT_OK: "pass", EXIT_FAIL: "fail", EXIT_RENDERER: "a renderer failed", EXIT_NOT_CHECKED: "not checked"}[
        code
    ]
    studies = [
        {"href": page_link(p.parent.name), "name": p.parent.name}
        for p in sorted(folder.glob("tradeoff-*/index.html")) + sorted(folder.glob("stress-*/index.html"))
    ]
    context = {
        "generated": info["generated"],
        "tools": info["tools"],
        "precision": info["precision"],
        "device": info["device"],
        "total": len(rows),
        "failing": sum(1 for r in rows if r["fails"]),
        "regressions": regress,
        "drifts": [c.message for c in found if c.severity is Severity.WARNING],
        "overall": overall,
        "overall_class": {EXIT_OK: "agree", EXIT_RENDERER: "failed", EXIT_NOT_CHECKED: "notchecked"}.get(
            code, "unexplained"
        ),
        "exit_code": code,
        "columns": _columns(scene_summaries),
        "tally": _tally(scene_summaries),
        "studies": studies,
    }
    template = _env().get_template("index.html")
    out = OutputFolder.of(folder).make()
    out.write("index.html", template.render(scenes=rows, failures_only=False, **context))
    out.write("failures.html", template.render(scenes=[r for r in rows if r["fails"]], failures_only=True, **context))
    out.write("summary.json", json.dumps(summary, indent=2))
    return ReportResult(code, summary, folder / "index.html", found)


#: Longest a reason is shown on the index (the whole diagnosis is its tooltip).
MAX_REASON = 48


def _index_row(s: dict, found: Sequence[dict] = (), fails: bool = False) -> dict[str, object]:
    """One scene's row on the index: its status with the reasons (its regressions against the
    baseline among them: ``found``, its changes), a cell per renderer; ``fails``: whether it
    fails the run (listed on the failures view)."""
    flags, meta = s["flags"], s.get("metamorphic")
    folder_name = s.get("folder") or slug(s["scene"])
    return {
        "name": printable(s["scene"]),  # a file's name: may hold controls, or bytes not UTF-8
        "href": page_link(folder_name),
        "thumbnail": page_link(folder_name, "ref.png"),
        "status": s["status"],
        "status_class": _status_class(s["status"]),
        "reasons": _reasons(s) + _regression_reasons(found),
        "fails": fails,
        "cells": {r: _cell(s, r) for r in renderers_of(s)},
        "explained": sum(1 for f in flags if _verdict(f) == "explained"),
        "unexplained": sum(1 for f in flags if _verdict(f) == "unexplained"),
        "undecided": sum(1 for f in flags if _verdict(f) == "undecided"),
        "metamorphic": "—" if meta is None else ("all agree" if all(m["ok"] for m in meta) else "differs"),
        "metamorphic_class": "" if meta is None else ("agree" if all(m["ok"] for m in meta) else "unexplained"),
        "seconds": f"{s['timings'].get('total', 0):.1f}",
    }


def _columns(scene_summaries: list[dict]) -> list[dict[str, str]]:
    """One index column per renderer in the run (a user's too), by its label, in the order met."""
    columns: dict[str, str] = {}
    for s in scene_summaries:
        names = labels(s)
        for r in renderers_of(s):
            columns.setdefault(r, names.get(r, r))
    return [{"name": r, "label": label} for r, label in columns.items()]


def _cell(s: dict, r: str) -> dict[str, object]:
    """Renderer ``r``'s figures for one scene: ID agreement, SSIM and FLIP where measured, or
    that it failed."""
    c, sh = s.get("classification", {}).get(r), shadings(s).get(r)
    return {
        "failed": r in s.get("failures", {}),
        "not_checked": r in s.get("not_checked", {}).get("renderers", {}),
        "coverage": coverage_text(s, r),
        "agreement": None if c is None else f"{100 * c['agreement']:.3f} %",
        "ssim": None if sh is None else f"{sh['ssim']:.4f}",
        "flip": None if sh is None else f"{sh['flip']:.4f}",
        "flags": sum(1 for f in s["flags"] if f.get("renderer") == r),
    }


def _reasons(s: dict) -> list[dict[str, str]]:
    """Why a scene has the status it has, for its row: the distinct diagnoses of its
    explained and undecided flags (shortened), and whose flags are unexplained and who failed."""
    names, out = labels(s), []
    for verdict in ("explained", "undecided"):
        texts = dict.fromkeys(str(f["diagnosis"]) for f in s["flags"] if _verdict(f) == verdict)
        out += [{"class": verdict, "text": _shorten(t), "title": t} for t in texts]
    for verdict in ("unexplained",):
        who = dict.fromkeys(names.get(f["renderer"], f["renderer"]) for f in s["flags"] if _verdict(f) == verdict)
        out += [{"class": verdict, "text": f"unexplained against {w}", "title": ""} for w in who]
    out += [
        {"class": "failed", "text": f"{names.get(r, r)} failed", "title": e} for r, e in s.get("failures", {}).items()
    ]
    unchecked = s.get("not_checked", {})
    if unchecked.get("scene"):
        out.append({"class": "notchecked", "text": "not checked", "title": unchecked["scene"]})
    out += [
        {"class": "notchecked", "text": f"{names.get(r, r)} not checked", "title": why}
        for r, why in unchecked.get("renderers", {}).items()
    ]
    return out


def _regression_reasons(found: Sequence[dict]) -> list[dict[str, str]]:
    """A reason per regression of the scene against the baseline (the message its tooltip)."""
    regress = triage.regressions_of(found)
    return [{"class": "regression", "text": f"regression: {c['kind']}", "title": c["message"]} for c in regress]


def _shorten(text: str) -> str:
    """A diagnosis for the index: without its parenthesis, at most :data:`MAX_REASON` characters."""
    short = re.sub(r"\s*\([^)]*\)", "", text).strip() or text
    return short if len(short) <= MAX_REASON else short[: MAX_REASON - 1].rstrip() + "…"


def _tally(scene_summaries: list[dict]) -> list[tuple[str, int, str]]:
    """How many scenes have each status: (status, count, CSS class), the statuses present only."""
    counts: dict[str, int] = {}
    for s in scene_summaries:
        counts[s["status"]] = counts.get(s["status"], 0) + 1
    order = tuple(reversed(Status))
    ranked = sorted(counts, key=lambda st: order.index(st) if st in order else len(order))
    return [(st, counts[st], _status_class(st)) for st in ranked]


def now() -> str:
    return datetime.datetime.now(datetime.UTC).strftime("%Y-%m-%d %H:%M UTC")


def _verdict(flag: dict) -> str:
    """A summary flag's verdict (a summary written before issue 22 has only ``explained``)."""
    return triage.verdict_of(flag).value
