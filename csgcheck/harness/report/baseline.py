"""The baseline: an accepted run's ``summary.json``, kept where it can be committed (the
README's CI workflow keeps it at ``ci/baseline.json``), and what a new run changed against it.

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

import math
from dataclasses import dataclass
from enum import Enum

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
                    f"{b['scene']}: in the baseline but not in this run (run it, or accept its removal with "
                    "--update-baseline)",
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
        worse = was[metric] - now[metric] if HIGHER_IS_BETTER[metric] else now[metric] - was[metric]
        if worse <= 0:  # better or the same (NaN is neither: it goes on, to a regression)
            continue
        verb = "fell" if HIGHER_IS_BETTER[metric] else "rose"
        towards = "with" if metric == "agreement" else "against"
        text = f"{scene}: {title} {towards} {who} {verb} from {was[metric]:.5f} to {now[metric]:.5f}"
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


def updated(summary: dict[str, object], old: dict[str, object] | None) -> dict[str, object]:
    """This run's summary as the new baseline, keeping the old one's tolerances."""
    new = dict(summary)
    new.pop("changes", None)
    if old and "tolerances" in old:
        new["tolerances"] = old["tolerances"]
    return new


def coverage_text(s: dict, r: str) -> str | None:
    """Renderer ``r``'s coverage on scene summary ``s`` (``classification.R.coverage``, the same
    under ``shading``, and a witness's under ``witnesses``): ``compared 93.5 % (IDs), 97.1 %
    (colour)``, or None."""
    parts = []
    figures_of = ((s.get("classification", {}), "IDs"), (shadings(s), "colour"), (s.get("witnesses", {}), "the model"))
    for figures, what in figures_of:
        cov = figures.get(r, {}).get("coverage")
        if cov is not None:
            parts.append(f"{100 * cov['share']:.1f} % ({what})")
    return f"compared {', '.join(parts)}" if parts else None
