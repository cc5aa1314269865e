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
  ``@actions/core`` ``command.ts`` escapes them, after a name's control characters are shown
  escaped (:func:`csgcheck.harness.report.log_text.workflow_command`). Every other line a run
  prints is a plain line GitHub cannot read as a command (``log_text.log_line``).
- **Job summary**: a Markdown table appended to the file ``$GITHUB_STEP_SUMMARY`` names
  (checked before the run: :meth:`CiOptions.step_summary_error`), its text Markdown-escaped
  (``log_text.markdown_text``).

JUnit's text goes through ``log_text.xml_text`` and its names through ``log_text.printable``:
one escaping function per grammar, in :mod:`csgcheck.harness.report.log_text`.
"""

from __future__ import annotations

import os
import stat
import sys
import tempfile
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
from csgcheck.harness.report.log_text import (
    log_line,
    markdown_code,
    markdown_text,
    printable,
    workflow_command,
    xml_text,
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

    def step_summary_error(self) -> str | None:
        """Why the job summary could not be appended to :attr:`step_summary`, or None: checked
        before a run (like ``-o``), so that a folder, a missing folder or a device there is one
        line (exit 2) before any scene is rendered, not a failure that replaces the run's
        verdict at its end. GitHub's runner gives a regular file
        (``$RUNNER_TEMP/_runner_file_commands/step_summary_*``); a device such as ``/dev/full``
        is refused, as no write can be tried on it without writing."""
        if self.step_summary is None:
            return None
        path = self.step_summary
        try:
            mode = os.stat(path).st_mode  # through a link: the file it names is appended to
        except FileNotFoundError:
            return _creatable_error(path.absolute().parent)
        except OSError as exc:
            return f"cannot read it ({exc.strerror})"
        if stat.S_ISDIR(mode):
            return "is a folder, expected a file to append the job summary to"
        if not stat.S_ISREG(mode):
            return "is not a regular file (a device, a FIFO or a socket), expected a file to append the job summary to"
        try:
            with open(path, "a", encoding="utf-8"):
                pass
        except OSError as exc:
            return f"cannot append to it ({exc.strerror})"
        return None


def _creatable_error(folder: Path) -> str | None:
    """Why no file can be made in ``folder``, or None: tried with a file removed at once
    (``os.access`` says yes to root on a read-only mount)."""
    if not folder.is_dir():
        return f"the folder {folder} does not exist"
    try:
        fd, probe = tempfile.mkstemp(prefix=".csgcheck-probe-", dir=folder)
    except OSError as exc:
        return f"cannot make a file in {folder} ({exc.strerror})"
    os.close(fd)
    os.unlink(probe)
    return None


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
    """The run as JUnit XML (module docstring), every text through
    :func:`~csgcheck.harness.report.log_text.xml_text` (a character XML 1.0 cannot hold is shown
    escaped, ``\\x1b``, where lxml would refuse it). Linear in the cases: each is appended, and
    the counts are taken once at the end (``TestSuite.add_testcase`` recounts every case it
    holds each time it adds one, junitparser 5.0 ``junitparser.py``; 4000 cases took 67 s)."""
    from junitparser import JUnitXml, TestSuite

    suite = TestSuite("csgcheck report")
    suite.add_property("tools", xml_text(str(summary.get("tools", ""))))
    suite.add_property("generated", xml_text(str(summary.get("generated", ""))))
    for o in outcomes(summary, found, fail_undecided):
        suite.append(_case(o))
    suite.update_statistics()
    xml = JUnitXml("csgcheck")
    xml.add_testsuite(suite)
    xml.update_statistics()
    return b'<?xml version="1.0" encoding="utf-8"?>\n' + xml.tostring()


def _case(o: Outcome):
    """One outcome as a JUnit test case: an error, a failure, skipped, or passed. Its names and
    one-line messages are :func:`~csgcheck.harness.report.log_text.printable` (a name is one
    line), its texts :func:`~csgcheck.harness.report.log_text.xml_text` (they keep their
    lines)."""
    from junitparser import Error, Failure, Skipped, TestCase

    case = TestCase(printable(o.label), printable(f"csgcheck.{o.scene}"), o.seconds)
    if o.error is not None:
        err = Error(printable((o.error.splitlines() or ["failed"])[0]), "renderer-failed")
        err.text = xml_text(o.error)
        case.result = [err]
    elif o.problems:
        fail = Failure(printable(f"{len(o.problems)} problem(s): {o.problems[0][:200]}"), "csgcheck")
        fail.text = xml_text("\n".join(o.problems))
        case.result = [fail]
    elif o.skipped is not None:
        case.result = [Skipped(printable(o.skipped), "not-checked")]
    if o.warnings or o.notes:
        case.system_out = xml_text("\n".join(o.warnings + o.notes))
    return case


# ------------------------------------------------------------------ GitHub Actions
#: One workflow command line (:func:`csgcheck.harness.report.log_text.workflow_command`).
command = workflow_command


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
            f"| {_cell(s['scene'])} | {_cell(s['status'])} | {len(s['flags'])} ({n_un}) | {_cell(agreement) or '—'} | "
            f"{_cell(ssim) or '—'} | {_cell(compared) or '—'} |"
        )
    regress = [c.message for c in found if c.severity is Severity.REGRESSION]
    drifts = [c.message for c in found if c.severity is Severity.WARNING]
    for title, items in (("Regressions against the baseline", regress), ("Drifts within tolerance", drifts)):
        if items:
            lines += ["", f"### {title}", ""] + [f"- {_cell(m)}" for m in items]
    lines += ["", f"Report: {markdown_code(report_index)}", ""]
    return "\n".join(lines)


def _cell(text: str) -> str:
    """Text for a table cell or list item of the summary (:func:`~csgcheck.harness.report.log_text.markdown_text`)."""
    return markdown_text(text)


def emit(options: CiOptions, summary: dict, found: Sequence[Change], report_index: str, stream: TextIO, write) -> bool:
    """Everything ``options`` asks for: the JUnit file (through ``write(path, bytes)``, an
    atomic writer), the annotations on ``stream``, the job summary appended. False when the
    job summary could not be appended after all (checked before the run,
    :meth:`CiOptions.step_summary_error`; a disk that fills up meanwhile): one line on stderr,
    and the run's verdict stands."""
    if options.junit is not None:
        write(options.junit, junit_xml(summary, found, options.fail_undecided))
    if options.annotations:
        for line in annotations(summary, found, options.fail_undecided):
            print(line, file=stream)
        stream.flush()
    if options.step_summary is None:
        return True
    try:
        with open(options.step_summary, "a", encoding="utf-8") as f:
            f.write(step_summary(summary, found, report_index))
    except OSError as exc:
        why = f"cannot append the job summary ({exc.strerror})"
        print(log_line(f"csgcheck: error: $GITHUB_STEP_SUMMARY {options.step_summary}: {why}"), file=sys.stderr)
        return False
    return True
