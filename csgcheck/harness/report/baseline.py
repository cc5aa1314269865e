"""The baseline: the accepted runs' scene summaries, kept where they can be committed (the
README's CI workflow keeps them at ``ci/baseline.json``, their small pictures beside it:
:mod:`.baseline_pictures`), what a new run changed against it, and how a run is accepted.

Accepting (``--update-baseline``, :func:`updated`) replaces only what the run covered, the
scenes and in them the renderers it ran, and writes a file made to be diffed (:func:`dumps`):
keys and scenes sorted, no time stamp or timings, numbers rounded to :data:`DECIMALS`, short
lists and objects on one line; the same accept twice is the same bytes.

A run *regresses* (exit 1) when, against the baseline,

- a scene of the baseline was not run, a renderer of a baseline scene is gone, or a metric
  the baseline has (an ID agreement, an SSIM/FLIP, the metamorphic checks) is missing:
  a check that silently stopped is a lost check (pytest-mpl and reg-suit fail the same way
  on a missing baseline image);
- a scene was rendered at another size or precision (its numbers are no longer comparable);
- a metric got worse by more than its tolerance, a flag is new, a renderer failed.

A metric that got worse within its tolerance is a *drift*: reported (a CI warning), not a
failure. Tolerances are the baseline's ``tolerances`` object: run-wide defaults
(:data:`DEFAULT_TOLERANCES`) and per scene, e.g.
``{"agreement": 1e-3, "scenes": {"goruntu1": {"agreement": 0}}}``; ``--update-baseline``
keeps them.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from enum import Enum

from csgcheck.harness.report.baseline_pictures import picture_error
from csgcheck.harness.report.log_text import printable

#: How much worse than the baseline a metric may get before it is a regression.
DEFAULT_TOLERANCES = {"agreement": 1e-3, "ssim": 5e-3, "flip": 5e-3}
#: Metrics where higher is better (FLIP is an error: lower is better).
HIGHER_IS_BETTER = {"agreement": True, "ssim": True, "flip": False}


class Severity(Enum):
    """A regression fails the run; a warning (a drift within tolerance) is only reported."""

    REGRESSION = "regression"
    WARNING = "warning"


class ChangeKind(Enum):
    """What changed against the baseline."""

    LOST_SCENE = "lost scene"
    LOST_RENDERER = "lost renderer"
    LOST_METRIC = "lost metric"
    REQUEST = "request changed"
    WORSE = "metric worse"
    DRIFT = "metric drift"
    NEW_FLAG = "new flag"
    FAILED = "renderer failed"
    #: a renderer the baseline's scene did not run: one warning, its flags not compared (they
    #: have nothing to be new against; its unexplained flags fail the run as flags)
    NEW_RENDERER = "new renderer"


@dataclass(frozen=True)
class Change:
    """One change against the baseline.

    Attributes
    ----------
    scene : str
        The scene's name.
    renderer : str or None
        The renderer it concerns (None: the whole scene).
    kind : ChangeKind
    message : str
        One line for a person (``goruntu1: ID agreement with POV-Ray fell from ...``).
    key : str or None
        A new flag's key (``Flag.key``), so that a flag both new and unexplained is one
        problem (``ci.outcomes``), not two.
    """

    scene: str
    renderer: str | None
    kind: ChangeKind
    message: str
    key: str | None = None

    def __post_init__(self) -> None:
        # one printable line wherever it goes (a log, the index page, JUnit, the job summary):
        # it names a scene, whose name is its file's and may hold a newline or bytes that are
        # not UTF-8 (log_text.printable)
        object.__setattr__(self, "message", printable(self.message))

    @property
    def severity(self) -> Severity:
        return Severity.WARNING if self.kind in (ChangeKind.DRIFT, ChangeKind.NEW_RENDERER) else Severity.REGRESSION

    def to_json(self) -> dict[str, object]:
        return {
            "scene": self.scene,
            "renderer": self.renderer,
            "kind": self.kind.value,
            "severity": self.severity.value,
            "message": self.message,
        }


# ------------------------------------------------------------------ the file's shape
def _shape_error(where: str, value: object, expected: str) -> str:
    return f"{where} is {type(value).__name__}, expected {expected}"


def _number(value: object) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool)


def _finite(value: object) -> bool:
    """A number a metric can be compared with: not NaN (Python's ``json`` reads ``NaN`` and
    ``Infinity``), against which every difference is neither worse nor better."""
    return _number(value) and math.isfinite(value)


def shadings(summary: dict) -> dict[str, dict]:
    """A scene summary's shading figures by renderer (a summary written before issue 21 had
    one, against POV-Ray, the only renderer then compared in colour)."""
    shading = summary.get("shading") or {}
    return {"pov": shading} if "ssim" in shading else shading


def _tolerance_error(where: str, table: object) -> str | None:
    if not isinstance(table, dict):
        return _shape_error(where, table, "an object of tolerances")
    for key, value in table.items():
        if key == "scenes" and where == "tolerances":
            continue
        if key not in DEFAULT_TOLERANCES:
            return f"{where}.{key} is not a tolerance (expected one of {', '.join(DEFAULT_TOLERANCES)})"
        if not (_number(value) and math.isfinite(value) and value >= 0):
            return f"{where}.{key} is {value!r}, expected a finite number >= 0"
    return None


def baseline_error(baseline: object) -> str | None:
    """What is wrong with the shape of a baseline, or None: checked before a run, so that a
    baseline of the wrong shape is one line (exit 2), not a failure once every scene has been
    rendered. Checks what :func:`changes` reads."""
    if not isinstance(baseline, dict):
        return _shape_error("the file", baseline, "an object with a 'scenes' list (a summary.json)")
    scenes_ = baseline.get("scenes")
    if not isinstance(scenes_, list):
        return _shape_error("'scenes'", scenes_, "a list of scene summaries")
    tolerances = baseline.get("tolerances", {})
    wrong = _tolerance_error("tolerances", tolerances)
    if wrong:
        return wrong
    per_scene = tolerances.get("scenes", {})
    if not isinstance(per_scene, dict):
        return _shape_error("tolerances.scenes", per_scene, "an object of scene names")
    for name, table in per_scene.items():
        wrong = _tolerance_error(f"tolerances.scenes.{name}", table)
        if wrong:
            return wrong
    for i, s in enumerate(scenes_):
        wrong = _scene_error(f"scenes[{i}]", s)
        if wrong:
            return wrong
    return None


def _scene_error(at: str, s: object) -> str | None:
    if not isinstance(s, dict):
        return _shape_error(at, s, "an object")
    if not isinstance(s.get("scene"), str):
        return _shape_error(f"{at}.scene", s.get("scene"), "the scene's name")
    for key, kind in (("classification", dict), ("shading", dict), ("flags", list), ("failures", dict)):
        if key in s and not isinstance(s[key], kind):
            return _shape_error(f"{at}.{key}", s[key], "an object" if kind is dict else "a list")
    for key in ("renderers",):
        if key in s and not isinstance(s[key], dict):
            return _shape_error(f"{at}.{key}", s[key], "an object")
    for r, v in s.get("renderers", {}).items():
        if not isinstance(v, dict):
            return _shape_error(f"{at}.renderers.{printable(r)}", v, "an object (with the renderer's 'label')")
        if not isinstance(v.get("label", ""), str):
            return _shape_error(f"{at}.renderers.{printable(r)}.label", v["label"], "the renderer's name as text")
    for r, c in s.get("classification", {}).items():
        if not (isinstance(c, dict) and _number(c.get("agreement"))):
            return f"{at}.classification.{printable(r)} has no numeric 'agreement'"
        if not _finite(c["agreement"]):
            return f"{at}.classification.{printable(r)}.agreement is {c['agreement']!r}, expected a finite number"
    for r, f in shadings(s).items():
        if not (isinstance(f, dict) and _number(f.get("ssim")) and _number(f.get("flip"))):
            return f"{at}.shading.{printable(r)} has no numeric 'ssim' and 'flip'"
        for metric in ("ssim", "flip"):
            if not _finite(f[metric]):
                return f"{at}.shading.{printable(r)}.{metric} is {f[metric]!r}, expected a finite number"
    for j, f in enumerate(s.get("flags", [])):
        if not (isinstance(f, dict) and isinstance(f.get("key"), str)):
            return f"{at}.flags[{j}] has no 'key'"
    if "metamorphic" in s and not isinstance(s["metamorphic"], (list, type(None))):
        return _shape_error(f"{at}.metamorphic", s["metamorphic"], "a list or null")
    if "pictures" in s:
        return picture_error(f"{at}.pictures", s["pictures"])
    return None


# ------------------------------------------------------------------ what changed
def tolerance(baseline: dict, scene: str, metric: str) -> float:
    """The tolerance of ``metric`` in ``scene``: the scene's own, else the baseline's, else
    :data:`DEFAULT_TOLERANCES`."""
    tolerances = baseline.get("tolerances", {})
    own = tolerances.get("scenes", {}).get(scene, {})
    return float(own.get(metric, tolerances.get(metric, DEFAULT_TOLERANCES[metric])))


def renderers_of(summary: dict, reference: bool = False) -> list[str]:
    """The renderers a scene summary ran, in its order (the reference too with ``reference``):
    those it names, and any with figures only (a summary written before the renderers were
    named lists them only through its metrics and failures)."""
    named = [*summary.get("renderers", {}), *summary.get("classification", {}), *shadings(summary)]
    return [r for r in dict.fromkeys([*named, *summary.get("failures", {})]) if reference or r != "ref"]


def labels(*summaries: dict) -> dict[str, str]:
    """Each renderer's label (``POV-Ray``) by its name, from scene summaries (a later one wins)."""
    return {r: v.get("label", r) for s in summaries for r, v in s.get("renderers", {}).items()}


def changes(current: dict[str, object], baseline: dict[str, object]) -> list[Change]:
    """Every change of ``current`` (this run's summary) against ``baseline`` (module docstring)."""
    out: list[Change] = []
    now_scenes = {s["scene"]: s for s in current["scenes"]}
    for b in baseline.get("scenes", []):
        if b["scene"] not in now_scenes:
            out.append(
                Change(
                    b["scene"],
                    None,
                    ChangeKind.LOST_SCENE,
                    f"{b['scene']}: in the baseline but not in this run (run it; or, its file gone, accept its "
                    "removal with --update-baseline)",
                )
            )
    base_scenes = {s["scene"]: s for s in baseline.get("scenes", [])}
    for s in current["scenes"]:
        b = base_scenes.get(s["scene"])
        if b is not None:
            out += _scene_changes(s, b, baseline)
    return out


def _scene_changes(s: dict, b: dict, baseline: dict) -> list[Change]:
    name = s["scene"]
    names = labels(b, s)
    out: list[Change] = []
    for key in ("size", "precision"):
        if key in b and key in s and b[key] != s[key]:
            out.append(
                Change(
                    name,
                    None,
                    ChangeKind.REQUEST,
                    f"{name}: {key} {_shown(b[key])} in the baseline, {_shown(s[key])} now",
                )
            )
    failed = set(s.get("failures", {}))
    for r in sorted(set(renderers_of(b, True)) - set(renderers_of(s, True))):
        out.append(
            Change(name, r, ChangeKind.LOST_RENDERER, f"{name}: {names.get(r, r)} is in the baseline, not run now")
        )
    for r in sorted(failed - set(b.get("failures", {}))):
        first = (s["failures"][r].splitlines() or [""])[0]
        out.append(Change(name, r, ChangeKind.FAILED, f"{name}: {names.get(r, r)} failed ({first})"))
    present = set(renderers_of(s, True)) - failed
    out += _metric_changes(
        name,
        "agreement",
        "ID agreement",
        b.get("classification", {}),
        s.get("classification", {}),
        present,
        names,
        baseline,
    )
    old_shading, new_shading = shadings(b), shadings(s)
    for metric, title in (("ssim", "SSIM"), ("flip", "FLIP")):
        out += _metric_changes(name, metric, title, old_shading, new_shading, present, names, baseline)
    if b.get("metamorphic") and s.get("metamorphic") is None:
        out.append(
            Change(
                name, "ref", ChangeKind.LOST_METRIC, f"{name}: the metamorphic checks are in the baseline, not run now"
            )
        )
    new_renderers = sorted(set(renderers_of(s, True)) - set(renderers_of(b, True)))
    for r in new_renderers:
        out.append(
            Change(
                name,
                r,
                ChangeKind.NEW_RENDERER,
                f"{name}: {names.get(r, r)} is new since the baseline (its flags are not compared with it; "
                "accept it with --update-baseline)",
            )
        )
    old_keys = {f["key"] for f in b.get("flags", [])}
    for f in s.get("flags", []):
        if f["key"] not in old_keys and f.get("renderer") not in new_renderers:
            out.append(
                Change(
                    name,
                    f.get("renderer"),
                    ChangeKind.NEW_FLAG,
                    f"{name}: new flag {f['key']} ({f['area']} pixels, {f['diagnosis']})",
                    f["key"],
                )
            )
    return out


def _metric_changes(
    scene: str,
    metric: str,
    title: str,
    old: dict[str, dict],
    new: dict[str, dict],
    present: set[str],
    labels: dict[str, str],
    baseline: dict,
) -> list[Change]:
    """The changes of one metric of one scene, renderer by renderer."""
    out = []
    allowed = tolerance(baseline, scene, metric)
    for r, was in old.items():
        who = labels.get(r, r)
        if r not in present:
            continue  # lost or failed: said once above
        now = new.get(r)
        if now is None or metric not in now:
            out.append(
                Change(
                    scene,
                    r,
                    ChangeKind.LOST_METRIC,
                    f"{scene}: {title} against {who} is in the baseline, not measured now",
                )
            )
            continue
        # both as the baseline file keeps them (:data:`DECIMALS`): the run that was accepted
        # compares equal to its own rounded figures, never as a drift of its rounding
        old_value, new_value = rounded(was[metric]), rounded(now[metric])
        worse = old_value - new_value if HIGHER_IS_BETTER[metric] else new_value - old_value
        if worse <= 0:  # better or the same (NaN is neither: it goes on, to a regression)
            continue
        verb = "fell" if HIGHER_IS_BETTER[metric] else "rose"
        towards = "with" if metric == "agreement" else "against"
        text = f"{scene}: {title} {towards} {who} {verb} from {old_value:.5f} to {new_value:.5f}"
        if worse <= allowed:
            out.append(Change(scene, r, ChangeKind.DRIFT, f"{text}, within its tolerance {allowed:g}"))
        else:  # worse than allowed, or not a number now (a NaN metric measured nothing)
            out.append(Change(scene, r, ChangeKind.WORSE, f"{text} (tolerance {allowed:g})"))
    return out


def _shown(value: object) -> str:
    if isinstance(value, list) and len(value) == 2:
        return f"{value[0]}x{value[1]}"
    return str(value)


def regressions(current: dict[str, object], baseline: dict[str, object]) -> list[str]:
    """The messages of the changes that fail the run."""
    return [c.message for c in changes(current, baseline) if c.severity is Severity.REGRESSION]


def coverage_text(s: dict, r: str) -> str | None:
    """Renderer ``r``'s coverage on scene summary ``s`` (``classification.R.coverage``, the same
    under ``shading``, and a witness's under ``witnesses``): ``compared 93.5 % (IDs), 97.1 %
    (colour)``, then the share of its explained pixels an independent renderer witnesses
    (``witnessed``, judge/cross.py: ``; explanations witnessed 80 % of 37 px (IDs)``), or None."""
    parts, seen = [], []
    figures_of = ((s.get("classification", {}), "IDs"), (shadings(s), "colour"), (s.get("witnesses", {}), "the model"))
    for figures, what in figures_of:
        cov = figures.get(r, {}).get("coverage")
        if cov is not None:
            parts.append(f"{100 * cov['share']:.1f} % ({what})")
        witnessed = figures.get(r, {}).get("witnessed")  # judge/cross.py: of the explained pixels
        if witnessed is not None and witnessed.get("explained"):
            seen.append(f"{100 * witnessed['share']:.0f} % of {witnessed['explained']} px ({what})")
    text = f"compared {', '.join(parts)}" if parts else None
    if text and seen:
        text += f"; explanations witnessed {', '.join(seen)}"
    return text


# ------------------------------------------------------------------ the file as kept
#: Decimals the baseline keeps of every number that is not a count. The comparison tells
#: apart no less than its smallest default tolerance, 1e-3 (:data:`DEFAULT_TOLERANCES`; the
#: judge's thresholds, ``csgcheck/harness/judge/thresholds.py``, never reach the baseline),
#: and a tolerance of 0 (a scene's own) should still see one pixel: an ID agreement is a
#: share of pixels, one pixel of a 10-megapixel picture is 1e-7. Seven decimals keep both;
#: what they drop (the 17 digits a float64 prints) is below anything a comparison can
#: tell, so the same accept twice writes the same digits.
DECIMALS = 7
#: Widest line of the file (a list or object short enough is written on one line, so that a
#: change of one number is a change of one line, not of an object of numbers one per line).
LINE_WIDTH = 120
#: What a run's summary holds that the baseline does not keep: when it ran, its verdict
#: against the previous baseline and the tools of that run alone (each scene keeps the
#: versions of its renderers, ``renderers.NAME.version``; the report's ``summary.json``
#: keeps all of them).
RUN_ONLY = ("generated", "regressions", "changes", "exit_code", "tools")
#: What a scene's summary holds that the baseline does not keep: its timings (which change
#: every run) and its folder in the report (which depends on the other scenes run with it).
SCENE_ONLY = ("timings", "folder")


def rounded(value: object) -> object:
    """``value`` with every finite float rounded to :data:`DECIMALS` (``round``: half to
    even, the same on every machine), inside lists and objects too; counts, booleans and
    text as they are."""
    if isinstance(value, float):
        return round(value, DECIMALS) if math.isfinite(value) else value
    if isinstance(value, dict):
        return {k: rounded(v) for k, v in value.items()}
    if isinstance(value, list):
        return [rounded(v) for v in value]
    return value


def _flag_order(flag: dict) -> tuple:
    return (str(flag.get("renderer")), str(flag.get("key")), str(flag.get("box")), str(flag.get("area")))


def stable_scene(s: dict) -> dict:
    """Scene summary ``s`` as the baseline keeps it: no timings or report folder
    (:data:`SCENE_ONLY`), its numbers :func:`rounded`, its flags and predictions sorted (by
    renderer, key and box: the judge lists them in the order it found them, which a change
    elsewhere in the picture reorders) and its shading by renderer (:func:`shadings`)."""
    out = {k: v for k, v in s.items() if k not in SCENE_ONLY}
    if "shading" in out:
        out["shading"] = shadings(s)
    if isinstance(out.get("flags"), list):
        out["flags"] = sorted(out["flags"], key=_flag_order)
    if isinstance(out.get("predictions"), list):
        out["predictions"] = sorted(out["predictions"], key=lambda p: (str(p.get("renderer")), str(p.get("limit"))))
    return rounded(out)


def stable(baseline: dict) -> dict:
    """A baseline as it is written: no time stamp or verdict of the run (:data:`RUN_ONLY`),
    its scenes sorted by name, each :func:`stable_scene`."""
    out = {k: v for k, v in baseline.items() if k not in RUN_ONLY}
    out["scenes"] = sorted((stable_scene(s) for s in baseline.get("scenes", [])), key=lambda s: s["scene"])
    return out


def dumps(baseline: dict) -> str:
    """The text of a baseline file: :func:`stable`, keys sorted, two spaces a level, every
    list or object that fits in :data:`LINE_WIDTH` on one line, a newline at the end. The
    same baseline is always the same bytes."""
    return _formatted(stable(baseline), 0, 0) + "\n"


def _formatted(value: object, level: int, taken: int) -> str:
    """``value`` as JSON at indent ``level``, ``taken`` characters of its line already used."""
    inline = json.dumps(value, sort_keys=True, separators=(", ", ": "))
    if not isinstance(value, (dict, list)) or not value or 2 * level + taken + len(inline) <= LINE_WIDTH:
        return inline
    pad, end = "  " * (level + 1), "  " * level
    if isinstance(value, dict):
        items = []
        for k in sorted(value):
            head = f"{json.dumps(k)}: "
            items.append(f"{pad}{head}{_formatted(value[k], level + 1, len(head))}")
        return "{\n" + ",\n".join(items) + f"\n{end}}}"
    return "[\n" + ",\n".join(f"{pad}{_formatted(v, level + 1, 0)}" for v in value) + f"\n{end}]"


# ------------------------------------------------------------------ updating
class Verb(Enum):
    """What ``--update-baseline`` did to a scene of the baseline."""

    ADDED = "added"
    CHANGED = "changed"
    UNCHANGED = "unchanged"
    KEPT = "kept"
    REMOVED = "removed"


@dataclass(frozen=True)
class SceneUpdate:
    """One scene's line of an update (``baseline: changed goruntu2 (pov: classification)``)."""

    scene: str
    verb: Verb
    detail: str = ""

    def line(self) -> str:
        return f"baseline: {self.verb.value} {self.scene}" + (f" ({self.detail})" if self.detail else "")


@dataclass(frozen=True)
class Update:
    """The new baseline and what changed, scene by scene (in the file's order)."""

    baseline: dict
    scenes: tuple[SceneUpdate, ...]


#: The parts of a scene summary that are objects by renderer name.
RENDERER_PARTS = ("renderers", "failures", "classification", "shading", "witnesses", "pictures")
#: The parts of a scene summary that are lists of objects naming their ``renderer``.
RENDERER_LISTS = ("flags", "predictions")


def _renderer_part(s: dict, r: str) -> dict:
    """Everything scene summary ``s`` says of renderer ``r``."""
    part = {k: (shadings(s) if k == "shading" else s.get(k, {})).get(r) for k in RENDERER_PARTS}
    part.update({k: [x for x in s.get(k, []) if x.get("renderer") == r] for k in RENDERER_LISTS})
    part["not_checked"] = (s.get("not_checked") or {}).get("renderers", {}).get(r)
    return {k: v for k, v in part.items() if v not in (None, [])}


def _with_renderer(s: dict, r: str, part: dict) -> None:
    """Put renderer ``r``'s ``part`` (:func:`_renderer_part` of another summary) into ``s``."""
    for k in RENDERER_PARTS:
        if k in part:
            s[k] = {**(shadings(s) if k == "shading" else s.get(k, {})), r: part[k]}
    for k in RENDERER_LISTS:
        s[k] = [*s.get(k, []), *part.get(k, [])]
    if "not_checked" in part:
        nc = dict(s.get("not_checked") or {"scene": None})
        nc["renderers"] = {**nc.get("renderers", {}), r: part["not_checked"]}
        s["not_checked"] = nc


def _status(s: dict) -> str:
    """A merged scene's status, the worst that holds (as ``Comparison.status`` decides it,
    ``csgcheck/harness/judge/compare.py``), from its parts: the renderers kept from the old
    baseline count as they were accepted."""
    verdicts = {f.get("verdict") for f in s.get("flags", [])}
    if s.get("failures"):
        return "renderer failed"
    for verdict in ("unexplained", "undecided"):
        if verdict in verdicts:
            return verdict
    if (s.get("not_checked") or {}).get("scene"):
        return "not checked"
    return "explained" if s.get("flags") else "agree"


def _merged(new: dict, old: dict) -> tuple[dict, list[str]]:
    """Scene summary ``new`` (this run's) with the renderers of ``old`` it did not run kept,
    and what was dropped: when the scene was rendered at another size or precision, the old
    renderers' figures are not comparable with the new ones, and go."""
    ran = set(renderers_of(new, True))
    others = [r for r in renderers_of(old, True) if r not in ran]
    if not others:
        return new, []
    request = [k for k in ("size", "precision") if old.get(k) != new.get(k)]
    if request:
        return new, [f"{r} dropped: rendered at another {' and '.join(request)}" for r in others]
    out = {**new, "shading": shadings(new)}
    for r in others:
        _with_renderer(out, r, _renderer_part(old, r))
    out["status"] = _status(out)
    return out, []


def _what_changed(new: dict, old: dict, redrawn: list[str]) -> str:
    """The parts of a scene that changed: scene-wide keys (the size and precision with their
    values), then each renderer's (``redrawn``: those whose small picture changed)."""
    new_s, old_s = stable_scene(new), stable_scene(old)
    by_renderer = set(RENDERER_PARTS) | set(RENDERER_LISTS) | {"not_checked"}
    parts = []
    for k in sorted(set(new_s) | set(old_s)):
        if k in by_renderer or new_s.get(k) == old_s.get(k):
            continue
        parts.append(f"{k} {_shown(old_s.get(k))} -> {_shown(new_s.get(k))}" if k in ("size", "precision") else k)
    if (new_s.get("not_checked") or {}).get("scene") != (old_s.get("not_checked") or {}).get("scene"):
        parts.append("not_checked")
    for r in sorted(set(renderers_of(new_s, True)) | set(renderers_of(old_s, True))):
        a, b = _renderer_part(new_s, r), _renderer_part(old_s, r)
        if not b:
            parts.append(f"{r} added")
        elif not a:
            parts.append(f"{r} removed")
        else:
            what = [k for k in sorted(set(a) | set(b)) if k != "pictures" and a.get(k) != b.get(k)]
            what += ["picture"] if r in redrawn or a.get("pictures") != b.get("pictures") else []
            if what:
                parts.append(f"{r}: {', '.join(what)}")
    return "; ".join(parts)


def updated(summary: dict, old: dict | None, gone=lambda s: None, redrawn: dict | None = None) -> Update:
    """The baseline after accepting this run (``summary``, its ``summary.json``) over ``old``.

    Only what the run covered is replaced: each scene it ran, and in it each renderer it
    ran; a renderer of the old baseline the run did not run on a scene is kept (unless the
    scene was rendered at another size or precision: :func:`_merged`), and a scene it did not
    run is kept, unless ``gone(scene_summary)`` gives why it goes (its file deleted:
    :func:`~csgcheck.harness.commands.report_cmd` asks). The old baseline's tolerances are
    kept. ``redrawn``: the renderers of each scene whose small picture changed (the picture
    is not in the summary). Returns the new baseline and a :class:`SceneUpdate` per scene,
    old and new."""
    base = {**(old or {}), **{k: v for k, v in summary.items() if k not in RUN_ONLY and k != "scenes"}}
    if old and "tolerances" in old:
        base["tolerances"] = old["tolerances"]
    before = {s["scene"]: s for s in (old or {}).get("scenes", [])}
    now = {s["scene"]: s for s in summary["scenes"]}
    scenes_, lines = [], []
    for name in sorted(set(before) | set(now)):
        if name not in now:
            why = gone(before[name])
            if why:
                lines.append(SceneUpdate(name, Verb.REMOVED, why))
            else:
                scenes_.append(before[name])
                lines.append(SceneUpdate(name, Verb.KEPT, "not run"))
            continue
        if name not in before:
            scenes_.append(now[name])
            lines.append(SceneUpdate(name, Verb.ADDED))
            continue
        merged, dropped = _merged(now[name], before[name])
        scenes_.append(merged)
        what = _what_changed(merged, before[name], (redrawn or {}).get(name, []))
        changed = "; ".join(filter(None, [what, *dropped]))
        lines.append(SceneUpdate(name, Verb.CHANGED, changed) if changed else SceneUpdate(name, Verb.UNCHANGED))
    base["scenes"] = scenes_
    return Update(stable(base), tuple(lines))
