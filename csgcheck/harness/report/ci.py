"""What a CI system reads from a report besides the exit code: JUnit XML, GitHub Actions
annotations and a Markdown job summary.

- **JUnit XML** (``report --junit FILE``): one ``<testcase>`` per scene and renderer compared
  with the reference (``classname`` ``csgcheck.SCENE``, ``name`` the renderer), and one per
  scene for the reference's own metamorphic checks. A case *fails* on an unexplained flag of its
  renderer (each flag in the failure's text: where, how many pixels, which primitives, the
  diagnosis), on an undecided one with ``--fail-undecided``, and on a regression against the
  baseline; it is an *error* when the renderer failed to run; it fails too when its scene was
  not checked (the model on too few pixels, or no renderer checked: ``flags.Status``), and is
  *skipped*, never passed, when its renderer alone was not checked (it compared too little of
  the model's pixels: ``compare.Coverage``). A scene or renderer lost since the baseline is a
  failed case of its own. Written with ``junitparser`` (the schema Jenkins,
  GitLab and the GitHub test-report actions read).
- **Annotations** (under ``GITHUB_ACTIONS=true``): a workflow command per unexplained flag,
  regression and failed renderer (``::error``) and per undecided flag and drift (``::warning``),
  pointing at the scene's ``.rt`` file: GitHub's "Workflow commands" documentation,
  ``::error file={name},title={title}::{message}``, with ``%``, CR and LF escaped as
  ``%25``, ``%0D``, ``%0A`` (and ``:`` and ``,`` in properties as ``%3A``, ``%2C``), as
  ``@actions/core`` ``command.ts`` escapes them.
- **Job summary**: a Markdown table appended to the file ``$GITHUB_STEP_SUMMARY`` names.
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TextIO

from csgcheck.harness.judge.flags import Verdict
from csgcheck.harness.report.baseline import (
    Change,
    ChangeKind,
    Severity,
    coverage_text,
    labels,
    renderers_of,
    shadings,
)

#: Most annotations of each kind GitHub shows for a step (10 errors and 10 warnings per step,
#: 50 per job: GitHub's documentation of annotations' limits); the rest are summed up in one.
MAX_ANNOTATIONS = 10


@dataclass(frozen=True)
class CiOptions:
    """What the report gives CI besides its pages.

    Attributes
    ----------
    junit : Path or None
        Where to write JUnit XML.
    annotations : bool
        Print GitHub Actions workflow commands (default: when ``GITHUB_ACTIONS`` is ``true``).
    step_summary : Path or None
        A Markdown file to append the job summary to (default: ``$GITHUB_STEP_SUMMARY``).
    fail_undecided : bool
        An undecided flag fails its case too.
    """

    junit: Path | None = None
    annotations: bool = False
    step_summary: Path | None = None
    fail_undecided: bool = False

    @classmethod
    def from_environment(cls, junit: Path | None, fail_undecided: bool) -> CiOptions:
        github = os.environ.get("GITHUB_ACTIONS") == "true"
        summary = os.environ.get("GITHUB_STEP_SUMMARY") if github else None
        return cls(junit, github, Path(summary) if summary else None, fail_undecided)


# ------------------------------------------------------------------ what fails, per case
@dataclass(frozen=True)
class Outcome:
    """One scene and renderer (or the scene's metamorphic checks, renderer ``ref``)."""

    scene: str
    renderer: str
    label: str
    seconds: float
    source: str | None
    problems: tuple[str, ...] = ()
    error: str | None = None
    warnings: tuple[str, ...] = ()
    notes: tuple[str, ...] = ()
    #: why the case says nothing (its renderer compared too little), or None
    skipped: str | None = None

    @property
    def failed(self) -> bool:
        return bool(self.problems)


def flag_line(f: dict, label: str) -> str:
    """One flag (as ``Flag.to_json`` writes it) on one line, against the renderer ``label``:
    its verdict and category, where, its key, the primitives on either side, the diagnosis.
    The JUnit failures, the annotations and ``csgcheck.Check.assert_clean`` all say it so."""
    x0, y0, x1, y1 = f["box"]
    sides = "; ".join(f"{s['reference']} / {s['other']} ({s['pixels']} px)" for s in f.get("sides", []))
    return (
        f"{f['verdict']} {f['category']} flag against {label}: {f['area']} px at ({x0},{y0})-({x1},{y1}), "
        f"{f['key']}; reference / other: {sides}; {f['diagnosis']}"
    )


def outcomes(summary: dict, found: Sequence[Change], fail_undecided: bool = False) -> list[Outcome]:
    """Every case of the run: each scene's renderers, its metamorphic checks, and what the
    baseline has that the run lost."""
    out: list[Outcome] = []
    by_case: dict[tuple[str, str | None], list[Change]] = {}
    for c in found:
        by_case.setdefault((c.scene, c.renderer), []).append(c)
    for s in summary["scenes"]:
        out += _scene_outcomes(s, by_case, fail_undecided)
    for c in found:
        if c.kind is ChangeKind.LOST_SCENE:
            out.append(Outcome(c.scene, "baseline", "baseline", 0.0, None, (c.message,)))
        elif c.kind is ChangeKind.LOST_RENDERER:
            out.append(Outcome(c.scene, c.renderer or "?", c.renderer or "?", 0.0, None, (c.message,)))
    return out


def _scene_outcomes(s: dict, by_case: dict, fail_undecided: bool) -> list[Outcome]:
    name, source = s["scene"], s.get("source")
    names = labels(s)
    scene_wide = [c.message for c in by_case.get((name, None), []) if c.severity is Severity.REGRESSION]
    timings = s.get("timings", {})
    unchecked = s.get("not_checked", {})
    if unchecked.get("scene"):
        scene_wide.append(f"not checked: {unchecked['scene']}")
    out = []
    for r in renderers_of(s):
        mine = [f for f in s["flags"] if f.get("renderer") == r]
        bad = [f for f in mine if f["verdict"] == Verdict.UNEXPLAINED.value]
        if fail_undecided:
            bad += [f for f in mine if f["verdict"] == Verdict.UNDECIDED.value]
        changes = by_case.get((name, r), [])
        label = names.get(r, r)
        problems = [flag_line(f, label) for f in bad] + [
            c.message for c in changes if c.severity is Severity.REGRESSION
        ]
        warnings = [flag_line(f, label) for f in mine if f not in bad and f["verdict"] == Verdict.UNDECIDED.value]
        warnings += [c.message for c in changes if c.severity is Severity.WARNING]
        notes = [flag_line(f, label) for f in mine if f not in bad and f["verdict"] == Verdict.EXPLAINED.value]
        failure = s.get("failures", {}).get(r)
        why = unchecked.get("renderers", {}).get(r)
        skipped = f"{label} not checked on {name}: {why}" if why else None
        if skipped:
            warnings.append(skipped)
        out.append(
            Outcome(
                name,
                r,
                label,
                float(timings.get(r, 0.0)),
                source,
                tuple(scene_wide + problems),
                failure,
                tuple(warnings),
                tuple(notes),
                skipped,
            )
        )
    if scene_wide and not out:  # the reference alone: the scene's own changes get a case of their own
        out.append(Outcome(name, "baseline", "baseline", 0.0, source, tuple(scene_wide)))
    meta = s.get("metamorphic")
    if meta is not None:
        problems = tuple(
            f"metamorphic check {m['name']} differs ({m['outside_band']} px outside the band)"
            for m in meta
            if not m["ok"]
        )
        out.append(
            Outcome(name, "ref", "reference (metamorphic checks)", float(timings.get("ref", 0.0)), source, problems)
        )
    return out


# ------------------------------------------------------------------ JUnit
def junit_xml(summary: dict, found: Sequence[Change], fail_undecided: bool = False) -> bytes:
    """The run as JUnit XML (module docstring)."""
    from junitparser import Error, Failure, JUnitXml, Skipped, TestCase, TestSuite

    suite = TestSuite("csgcheck report")
    suite.add_property("tools", str(summary.get("tools", "")))
    suite.add_property("generated", str(summary.get("generated", "")))
    for o in outcomes(summary, found, fail_undecided):
        case = TestCase(o.label, f"csgcheck.{o.scene}", o.seconds)
        if o.error is not None:
            err = Error((o.error.splitlines() or ["failed"])[0], "renderer-failed")
            err.text = o.error
            case.result = [err]
        elif o.problems:
            fail = Failure(f"{len(o.problems)} problem(s): {o.problems[0][:200]}", "csgcheck")
            fail.text = "\n".join(o.problems)
            case.result = [fail]
        elif o.skipped is not None:
            case.result = [Skipped(o.skipped, "not-checked")]
        if o.warnings or o.notes:
            case.system_out = "\n".join(o.warnings + o.notes)
        suite.add_testcase(case)
    suite.update_statistics()
    xml = JUnitXml("csgcheck")
    xml.add_testsuite(suite)
    xml.update_statistics()
    return b'<?xml version="1.0" encoding="utf-8"?>\n' + xml.tostring()


# ------------------------------------------------------------------ GitHub Actions
def _escape_data(text: str) -> str:
    return text.replace("%", "%25").replace("\r", "%0D").replace("\n", "%0A")


def _escape_property(text: str) -> str:
    return _escape_data(text).replace(":", "%3A").replace(",", "%2C")


def command(kind: str, message: str, title: str, file: str | None = None) -> str:
    """One workflow command line (``::error file=F,title=T::MESSAGE``)."""
    props = ([f"file={_escape_property(file)}"] if file else []) + [f"title={_escape_property(title)}"]
    return f"::{kind} {','.join(props)}::{_escape_data(message)}"


def annotations(summary: dict, found: Sequence[Change], fail_undecided: bool = False) -> list[str]:
    """The workflow commands of the run: errors first, at most :data:`MAX_ANNOTATIONS` of each
    kind, then one that counts the rest."""
    errors: list[str] = []
    warnings: list[str] = []
    sources = {s["scene"]: s.get("source") for s in summary["scenes"]}
    for o in outcomes(summary, found, fail_undecided):
        title = f"csgcheck {o.scene} / {o.label}"
        if o.error is not None:
            errors.append(command("error", f"{o.label} failed: {o.error.splitlines()[0]}", title, o.source))
        for p in o.problems:
            errors.append(command("error", p, title, o.source or sources.get(o.scene)))
        warnings += [command("warning", w, title, o.source) for w in o.warnings]
    return _capped(errors, "error") + _capped(warnings, "warning")


def _capped(lines: list[str], kind: str) -> list[str]:
    if len(lines) <= MAX_ANNOTATIONS:
        return lines
    more = len(lines) - MAX_ANNOTATIONS + 1
    return lines[: MAX_ANNOTATIONS - 1] + [command(kind, f"and {more} more: see the report", "csgcheck")]


def step_summary(summary: dict, found: Sequence[Change], report_index: str) -> str:
    """The job summary in GitHub-flavoured Markdown: the verdict, a row per scene, the
    regressions."""
    code = summary.get("exit_code")
    verdict = {0: "pass", 1: "fail", 3: "a renderer failed", 4: "not checked"}.get(code, str(code))
    lines = [f"## csgcheck report: {verdict} (exit {code})", ""]
    lines += [
        "| scene | status | flags (unexplained) | ID agreement | SSIM | compared |",
        "|---|---|---|---|---|---|",
    ]
    for s in summary["scenes"]:
        names = labels(s)
        agreement = ", ".join(f"{names.get(r, r)} {100 * c['agreement']:.2f} %" for r, c in s["classification"].items())
        ssim = ", ".join(f"{names.get(r, r)} {v['ssim']:.4f}" for r, v in shadings(s).items())
        n_un = sum(1 for f in s["flags"] if f["verdict"] == Verdict.UNEXPLAINED.value)
        unchecked = s.get("not_checked", {}).get("renderers", {})
        compared = "; ".join(
            f"{names.get(r, r)} {'not checked, ' if r in unchecked else ''}{text.removeprefix('compared ')}"
            for r in renderers_of(s)
            if (text := coverage_text(s, r))
        )
        lines.append(
            f"| {_cell(s['scene'])} | {s['status']} | {len(s['flags'])} ({n_un}) | {_cell(agreement) or '—'} | "
            f"{_cell(ssim) or '—'} | {_cell(compared) or '—'} |"
        )
    regress = [c.message for c in found if c.severity is Severity.REGRESSION]
    drifts = [c.message for c in found if c.severity is Severity.WARNING]
    for title, items in (("Regressions against the baseline", regress), ("Drifts within tolerance", drifts)):
        if items:
            lines += ["", f"### {title}", ""] + [f"- {_cell(m)}" for m in items]
    lines += ["", f"Report: `{report_index}`", ""]
    return "\n".join(lines)


def _cell(text: str) -> str:
    return text.replace("|", "\\|").replace("\n", " ")


def emit(options: CiOptions, summary: dict, found: Sequence[Change], report_index: str, stream: TextIO, write) -> None:
    """Everything ``options`` asks for: the JUnit file (through ``write(path, bytes)``, an
    atomic writer), the annotations on ``stream``, the job summary appended."""
    if options.junit is not None:
        write(options.junit, junit_xml(summary, found, options.fail_undecided))
    if options.annotations:
        for line in annotations(summary, found, options.fail_undecided):
            print(line, file=stream)
        stream.flush()
    if options.step_summary is not None:
        with open(options.step_summary, "a", encoding="utf-8") as f:
            f.write(step_summary(summary, found, report_index))
