"""What is wrong with a scene, in the order a reader needs it (issue 41): the scene page's
summary of problems at its top, the order of its renderer sections and of their flags, and
which scenes the index's failures view lists.

Everything here reads a scene's JSON summary (``Comparison.to_json``, as ``summary.json``
holds it) and the changes against the baseline as ``Change.to_json`` writes them, so the page
written with the scene (no baseline yet) and the one ``write_index`` rewrites with the
baseline's changes come from the same function. A user who opened a failing page had to
scroll 9,700 px (of 14,800; Chromium at 1280 px wide) to the first unexplained flag: the
failing renderer's section came last, its unexplained flags after thirteen explained ones.
"""

from __future__ import annotations

import re
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from enum import Enum

from csgcheck.harness.judge.flags import Status, Verdict
from csgcheck.harness.report.baseline import labels

#: Flags within a renderer's section: what fails the run first, what a known cause explains last.
VERDICT_ORDER = (Verdict.UNEXPLAINED, Verdict.UNDECIDED, Verdict.EXPLAINED)
#: A scene status that fails a run by itself (``pages.exit_code``: 1, 3 or 4).
FAILING_STATUSES = frozenset(s.value for s in (Status.FAILED, Status.UNEXPLAINED, Status.NOT_CHECKED))
#: (by value: an ``Enum`` hashes by its name, so a ``StrEnum`` is no key for its plain string)
#: Where a scene's row goes on the index: the worst status first (``flags.Status`` is worst first).
STATUS_ORDER = tuple(Status)


class Standing(Enum):
    """Where a renderer's section goes on its scene's page, first to last: it failed or has an
    unexplained flag; it was not checked (compared too little); it has an undecided flag; its
    flags are all explained; it agrees."""

    FAILING = "failing"
    NOT_CHECKED = "not checked"
    UNDECIDED = "undecided"
    EXPLAINED = "explained"
    AGREES = "agrees"

    @property
    def rank(self) -> int:
        return list(Standing).index(self)


def verdict_of(flag: dict) -> Verdict:
    """A summary flag's verdict (a summary written before issue 22 has only ``explained``)."""
    return Verdict(flag.get("verdict") or ("explained" if flag["explained"] else "unexplained"))


def standing(summary: dict, renderer: str) -> Standing:
    """Renderer ``renderer``'s standing on the scene ``summary`` describes."""
    verdicts = {verdict_of(f) for f in summary["flags"] if f.get("renderer") == renderer}
    if renderer in summary.get("failures", {}) or Verdict.UNEXPLAINED in verdicts:
        return Standing.FAILING
    if renderer in (summary.get("not_checked") or {}).get("renderers", {}):
        return Standing.NOT_CHECKED
    if Verdict.UNDECIDED in verdicts:
        return Standing.UNDECIDED
    return Standing.EXPLAINED if verdicts else Standing.AGREES


def in_page_order(summary: dict, renderers: Iterable[str]) -> list[str]:
    """``renderers`` by :class:`Standing`, the run's order kept within each (a stable sort)."""
    return sorted(renderers, key=lambda r: standing(summary, r).rank)


def flag_order(flags: Sequence[dict]) -> list[int]:
    """The numbers (1-based, as the outlined picture and the console name them) of ``flags`` in
    :data:`VERDICT_ORDER`, by number within each verdict: numbers stay the flags' names."""
    return sorted(range(1, len(flags) + 1), key=lambda k: VERDICT_ORDER.index(verdict_of(flags[k - 1])))


def renderer_anchor(name: str) -> str:
    """The HTML id of renderer ``name``'s section (a declared name is ``[a-z][a-z0-9_-]*``,
    ``external.NAME``; anything else is replaced, as ``pages.slug`` does)."""
    return "renderer-" + re.sub(r"[^A-Za-z0-9_-]", "_", name)


def failure_anchor(name: str) -> str:
    """The HTML id of renderer ``name``'s failure (its error and the tail of its stderr)."""
    return "failure-" + re.sub(r"[^A-Za-z0-9_-]", "_", name)


@dataclass(frozen=True)
class Link:
    """A link on the page: its text and ``#anchor``."""

    text: str
    href: str


@dataclass(frozen=True)
class Problem:
    """One line of a scene page's summary: ``text`` (linked to ``href``), in the CSS class of
    its kind (``failed``, ``unexplained``, ``regression``...), with a link per flag it counts."""

    css: str
    text: str
    href: str
    flags: tuple[Link, ...] = ()


def _flag_links(summary: dict, renderer: str, verdict: Verdict) -> tuple[Link, ...]:
    return tuple(
        Link(str(k), f"#flag-{k}")
        for k, f in enumerate(summary["flags"], 1)
        if f.get("renderer") == renderer and verdict_of(f) is verdict
    )


def _plural(n: int, what: str) -> str:
    return f"{n} {what}" + ("" if n == 1 else "s")


def _first_line(text: str) -> str:
    return (str(text).strip().splitlines() or [""])[0]


def problems(summary: dict, found: Sequence[dict] | None = None) -> list[Problem]:
    """What fails (or may fail) the scene, worst first, each linked to where the page shows it:
    the renderers that failed, the baseline's regressions, each renderer's unexplained flags,
    the failed metamorphic checks, what was not checked, then the undecided flags (they fail a
    run only with ``--fail-undecided``). ``found``: this scene's changes against the baseline
    (``Change.to_json``), None where none was compared."""
    names, out = labels(summary), []
    out += [
        Problem("failed", f"{names.get(r, r)} failed: {_first_line(why)}", f"#{failure_anchor(r)}")
        for r, why in summary.get("failures", {}).items()
    ]
    out += [
        Problem("regression", f"regression against the baseline: {c['message']}", f"#regression-{k}")
        for k, c in enumerate(regressions_of(found), 1)
    ]
    out += _verdict_problems(summary, Verdict.UNEXPLAINED, names)
    out += [
        Problem("unexplained", f"metamorphic check {m['name']} differs", "#metamorphic")
        for m in summary.get("metamorphic") or []
        if not m["ok"]
    ]
    unchecked = summary.get("not_checked") or {}
    if unchecked.get("scene"):
        out.append(Problem("notchecked", f"not checked: {unchecked['scene']}", "#not-checked"))
    out += [
        Problem("notchecked", f"{names.get(r, r)} not checked: {why}", f"#{renderer_anchor(r)}")
        for r, why in unchecked.get("renderers", {}).items()
    ]
    return out + _verdict_problems(summary, Verdict.UNDECIDED, names)


def _verdict_problems(summary: dict, verdict: Verdict, names: dict[str, str]) -> list[Problem]:
    """A line per renderer with flags of ``verdict``: how many, and a link to each."""
    out = []
    for r in dict.fromkeys(f.get("renderer") for f in summary["flags"] if verdict_of(f) is verdict):
        links = _flag_links(summary, r, verdict)
        text = f"{names.get(r, r)}: {_plural(len(links), f'{verdict.value} flag')}"
        if verdict is Verdict.UNDECIDED:
            text += " (the renderer's precision cannot decide; exit 0 unless --fail-undecided)"
        out.append(Problem(verdict.value, text, f"#{renderer_anchor(r)}", links))
    return out


def notes(summary: dict, found: Sequence[dict] | None = None) -> list[str]:
    """What the summary says that is not a problem: the explained flags (collapsed under their
    renderers) and the drifts within tolerance."""
    n = sum(1 for f in summary["flags"] if verdict_of(f) is Verdict.EXPLAINED)
    out = [f"{_plural(n, 'explained flag')} (a known cause), collapsed under their renderers"] if n else []
    drifts = [c for c in found or () if c["severity"] == "warning"]
    return out + ([f"{_plural(len(drifts), 'drift')} within tolerance against the baseline"] if drifts else [])


def regressions_of(found: Sequence[dict] | None) -> list[dict]:
    """The changes among ``found`` that fail the run (``baseline.Severity.REGRESSION``)."""
    return [c for c in found or () if c["severity"] == "regression"]


def of_scene(found: Iterable[dict], summary: dict) -> list[dict]:
    """The changes (``Change.to_json``) about the scene ``summary`` describes: by its name,
    as ``baseline.changes`` matches a run's scenes with the baseline's."""
    return [c for c in found if c["scene"] == summary["scene"]]


def fails(summary: dict, found: Sequence[dict] = (), fail_undecided: bool = False) -> bool:
    """Whether the scene fails the run (``pages.exit_code``): a failing status, a failed
    metamorphic check, a regression against the baseline, or an undecided flag with
    ``fail_undecided``."""
    meta = summary.get("metamorphic") or []
    return (
        summary["status"] in FAILING_STATUSES
        or not all(m["ok"] for m in meta)
        or bool(regressions_of(found))
        or (fail_undecided and any(verdict_of(f) is Verdict.UNDECIDED for f in summary["flags"]))
    )


def scene_rank(summary: dict, found: Sequence[dict] = (), fail_undecided: bool = False) -> tuple[int, int]:
    """Sort key of a scene's row on the index: the failing first, then by status worst first."""
    status = summary["status"]
    at = STATUS_ORDER.index(status) if status in STATUS_ORDER else len(STATUS_ORDER)
    return (0 if fails(summary, found, fail_undecided) else 1, at)
