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
  GitLab and the GitHub test-report actions read), valid against the Jenkins xUnit plugin's
  ``junit-10.xsd`` (:func:`junit_xml`).
- **One count** (:func:`outcomes`, :func:`problems`, :func:`count`): each thing that fails is
  one problem wherever it is said. A flag that is unexplained and new since the baseline is
  one problem whose message says both; a renderer new since the baseline is one warning
  (``ChangeKind.NEW_RENDERER``), its flags not "new"; a renderer that newly failed is its
  error; a scene's own problem (a changed size, not checked) fails each of its cases but is
  counted and annotated once. The console's count (``report: N problem(s)``), the ``::error``
  annotations (before their cap) and the job summary's heading give the same number, and the
  JUnit cases' failures and errors hold the same problems (a scene's own in each of its cases).
- **Annotations** (under ``GITHUB_ACTIONS=true``): a workflow command per unexplained flag,
  regression and failed renderer (``::error``) and per undecided flag and drift (``::warning``),
  pointing at the scene's ``.rt`` file, relative to ``$GITHUB_WORKSPACE`` (:func:`workspace_path`),
  and for a flag at the block of the primitive it is on (``line=`` and ``col=``,
  :func:`csgcheck.scenes.rt_reader.name_positions`): GitHub's "Workflow commands" documentation,
  ``::error file={name},line={line},col={col},title={title}::{message}``, with ``%``, CR and LF escaped as
  ``%25``, ``%0D``, ``%0A`` (and ``:`` and ``,`` in properties as ``%3A``, ``%2C``), as
  ``@actions/core`` ``command.ts`` escapes them, after a name's control characters are shown
  escaped (:func:`csgcheck.harness.report.log_text.workflow_command`). Every other line a run
  prints is a plain line GitHub cannot read as a command (``log_text.log_line``).
- **Job summary**: the count, a Markdown table, each failed renderer's reason and the
  problems (the first :data:`MAX_SUMMARY_PROBLEMS`, with or without a baseline), appended to
  the file ``$GITHUB_STEP_SUMMARY`` names
  (checked before the run: :meth:`CiOptions.step_summary_error`), its text Markdown-escaped
  (``log_text.markdown_text``).

JUnit's text goes through ``log_text.xml_text`` and its names through ``log_text.printable``:
one escaping function per grammar, in :mod:`csgcheck.harness.report.log_text`.
"""

from __future__ import annotations

import datetime
import os
import socket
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
class Finding:
    """One problem or warning of a case, said once.

    Attributes
    ----------
    message : str
        One line (a flag's :func:`flag_line`, a change's message).
    primitive : str or None
        The ``NAME`` of the primitive a flag is on (its first side's, ``P10 (ground)`` read as
        ``P10``), for the annotation's ``line=`` and ``col=`` (:class:`_Locator`).
    scene_wide : bool
        The scene's, not the case's (a changed size, a scene not checked): it fails each case
        of its scene, and is counted and annotated once.
    failing_flag, new_flag : bool
        A flag that fails as a flag; a flag new since the baseline (either, or both: one
        problem, :func:`count`).
    """

    message: str
    primitive: str | None = None
    scene_wide: bool = False
    #: a flag that fails as a flag (unexplained, or undecided with ``--fail-undecided``)
    failing_flag: bool = False
    #: a flag new since the baseline
    new_flag: bool = False


@dataclass(frozen=True)
class Outcome:
    """One scene and renderer (or the scene's metamorphic checks, renderer ``ref``)."""

    scene: str
    renderer: str
    label: str
    seconds: float
    source: str | None
    problems: tuple[Finding, ...] = ()
    error: str | None = None
    warnings: tuple[Finding, ...] = ()
    notes: tuple[str, ...] = ()
    #: why the case says nothing (its renderer compared too little), or None
    skipped: str | None = None
    #: the renderer failed now and not in the baseline (the baseline's ``renderer failed``
    #: change, said with the error, not as a problem of its own)
    newly_failed: bool = False

    @property
    def failed(self) -> bool:
        return bool(self.problems)

    @property
    def messages(self) -> tuple[str, ...]:
        return tuple(p.message for p in self.problems)

    @property
    def title(self) -> str:
        return f"csgcheck {self.scene} / {self.label}"


def flag_line(f: dict, label: str) -> str:
    """One flag (as ``Flag.to_json`` writes it) on one line, against the renderer ``label``:
    its verdict and category, where, its key, the primitives on either side, the diagnosis.
    The JUnit failures, the annotations and ``csgcheck.Check.assert_clean`` all say it so,
    with what the other renderers witness of it (``judge/cross.py``: witnessed, no witness,
    contradicted) where it was asked."""
    x0, y0, x1, y1 = f["box"]
    sides = "; ".join(f"{s['reference']} / {s['other']} ({s['pixels']} px)" for s in f.get("sides", []))
    return (
        f"{f['verdict']} {f['category']} flag against {label}: {f['area']} px at ({x0},{y0})-({x1},{y1}), "
        f"{f['key']}; reference / other: {sides}; {f['diagnosis']}"
        + (f"; {f['witness_detail']}" if f.get("witness_detail") else "")
    )


#: What a flag's message gains when the flag is new since the baseline too.
NEW_SINCE_BASELINE = "; new since the baseline"


def flag_primitive(f: dict) -> str | None:
    """The primitive a flag is on: its first side's reference primitive, else the other
    renderer's (``regions.describe`` writes ``NAME (what)``; ``background``, ``a lamp`` and a
    witness's node names are no primitive and are looked up in vain)."""
    for side in f.get("sides", [])[:1]:
        for who in (side.get("reference"), side.get("other")):
            if isinstance(who, str) and who not in ("background", "a lamp"):
                return who.split(" (", 1)[0]
    return None


def outcomes(summary: dict, found: Sequence[Change], fail_undecided: bool = False) -> list[Outcome]:
    """Every case of the run: each scene's renderers, its metamorphic checks, and what the
    baseline has that the run lost. Each change of ``found`` is said in one case only: a new
    flag with its flag, a renderer's new failure with its error, a change no case of the run
    takes (a lost scene or renderer, a scene's change with no renderer beside the reference)
    in a case of its own."""
    out: list[Outcome] = []
    by_case: dict[tuple[str, str | None], list[Change]] = {}
    for c in found:
        by_case.setdefault((c.scene, c.renderer), []).append(c)
    claimed: set[int] = set()
    for s in summary["scenes"]:
        out += _scene_outcomes(s, by_case, fail_undecided, claimed)
    left: dict[str, list[Change]] = {}
    for c in found:
        if id(c) in claimed:
            continue
        if c.kind is ChangeKind.LOST_SCENE:
            out.append(Outcome(c.scene, "baseline", "baseline", 0.0, None, (Finding(c.message),)))
        elif c.kind is ChangeKind.LOST_RENDERER:
            out.append(Outcome(c.scene, c.renderer or "?", c.renderer or "?", 0.0, None, (Finding(c.message),)))
        else:
            left.setdefault(c.scene, []).append(c)
    sources = {s["scene"]: s.get("source") for s in summary["scenes"]}
    for scene, rest in left.items():
        problems = tuple(Finding(c.message) for c in rest if c.severity is Severity.REGRESSION)
        warnings = tuple(Finding(c.message) for c in rest if c.severity is Severity.WARNING)
        out.append(Outcome(scene, "baseline", "baseline", 0.0, sources.get(scene), problems, warnings=warnings))
    return out


def _scene_outcomes(s: dict, by_case: dict, fail_undecided: bool, claimed: set[int]) -> list[Outcome]:
    name, source = s["scene"], s.get("source")
    names = labels(s)
    scene_changes = [c for c in by_case.get((name, None), []) if c.severity is Severity.REGRESSION]
    scene_wide = [Finding(c.message, scene_wide=True) for c in scene_changes]
    timings = s.get("timings", {})
    unchecked = s.get("not_checked", {})
    if unchecked.get("scene"):
        scene_wide.append(Finding(f"not checked: {unchecked['scene']}", scene_wide=True))
    out = [
        _renderer_outcome(s, r, names.get(r, r), by_case, fail_undecided, claimed, scene_wide) for r in renderers_of(s)
    ]
    if scene_wide and not out:  # the reference alone: the scene's own changes get a case of their own
        out.append(Outcome(name, "baseline", "baseline", 0.0, source, tuple(scene_wide)))
    claimed.update(id(c) for c in scene_changes)
    meta = s.get("metamorphic")
    ref_changes = by_case.get((name, "ref"), [])
    # the reference's own flags: its specular cut against its formula, the disagreements
    # independent renderers share against it (judge/cross.py)
    ref_flags = [f for f in s["flags"] if f.get("renderer") == "ref" and _fails(f["verdict"], fail_undecided)]
    if meta is not None or ref_changes or ref_flags:
        problems = [
            Finding(f"metamorphic check {m['name']} differs ({m['outside_band']} px outside the band)")
            for m in meta or []
            if not m["ok"]
        ]
        problems += [Finding(flag_line(f, "reference"), flag_primitive(f), failing_flag=True) for f in ref_flags]
        problems += [Finding(c.message) for c in ref_changes if c.severity is Severity.REGRESSION]
        warnings = tuple(Finding(c.message) for c in ref_changes if c.severity is Severity.WARNING)
        claimed.update(id(c) for c in ref_changes)
        label = "reference (metamorphic checks)"
        seconds = float(timings.get("ref", 0.0))
        out.append(Outcome(name, "ref", label, seconds, source, tuple(problems), warnings=warnings))
    return out


def _renderer_outcome(
    s: dict, r: str, label: str, by_case: dict, fail_undecided: bool, claimed: set[int], scene_wide: list[Finding]
) -> Outcome:
    """Renderer ``r``'s case on scene summary ``s``: each of its flags once (a flag new since
    the baseline and unexplained is one problem, its message saying both), then the
    baseline's other changes of it."""
    name = s["scene"]
    changes = by_case.get((name, r), [])
    new_keys = {c.key for c in changes if c.kind is ChangeKind.NEW_FLAG and c.key is not None}
    problems, warnings, notes = [], [], []
    for f in (f for f in s["flags"] if f.get("renderer") == r):
        line, verdict, new = flag_line(f, label), f["verdict"], f["key"] in new_keys
        bad = _fails(verdict, fail_undecided)
        if bad or new:
            text = line + (NEW_SINCE_BASELINE if new else "")
            problems.append(Finding(text, flag_primitive(f), failing_flag=bad, new_flag=new))
        elif verdict == Verdict.UNDECIDED.value:
            warnings.append(Finding(line, flag_primitive(f)))
        elif verdict == Verdict.EXPLAINED.value:
            notes.append(line)
    failure = s.get("failures", {}).get(r)
    newly_failed = False
    for c in changes:
        claimed.add(id(c))
        if c.kind is ChangeKind.NEW_FLAG and c.key in new_keys:
            continue  # said with its flag
        if c.kind is ChangeKind.FAILED and failure is not None:
            newly_failed = True  # said with the error
            continue
        (problems if c.severity is Severity.REGRESSION else warnings).append(Finding(c.message))
    why = s.get("not_checked", {}).get("renderers", {}).get(r)
    skipped = f"{label} not checked on {name}: {why}" if why else None
    if skipped:
        warnings.append(Finding(skipped))
    seconds = float(s.get("timings", {}).get(r, 0.0))
    return Outcome(
        name,
        r,
        label,
        seconds,
        s.get("source"),
        tuple(scene_wide + problems),
        failure,
        tuple(warnings),
        tuple(notes),
        skipped,
        newly_failed,
    )


def problems(outs: Sequence[Outcome]) -> list[tuple[Outcome, Finding]]:
    """Each problem of the run once, with the case it is said in (a scene-wide one with the
    first of its scene's cases, each of which it fails): what the console counts, the
    annotations annotate and the job summary lists, so that they all give one count."""
    seen: set[tuple[str, str]] = set()
    out = []
    for o in outs:
        for p in o.problems:
            if p.scene_wide:
                if (o.scene, p.message) in seen:
                    continue
                seen.add((o.scene, p.message))
            out.append((o, p))
    return out


@dataclass(frozen=True)
class Count:
    """How many problems a run has, as every CI output says it (:func:`count`)."""

    #: failed renderers (a JUnit ``<error>``)
    failed_renderers: int
    #: flags that fail (unexplained, or undecided with ``--fail-undecided``: "unexplained" for
    #: short), new or not
    failing_flags: int
    #: of those, new since the baseline too
    new_failing_flags: int
    #: everything else that fails: regressions against the baseline (a new explained flag
    #: among them), failed metamorphic checks, scenes not checked
    others: int

    @property
    def total(self) -> int:
        return self.failed_renderers + self.failing_flags + self.others

    def __str__(self) -> str:
        parts = []
        if self.failing_flags:
            new = f", {self.new_failing_flags} of them new since the baseline" if self.new_failing_flags else ""
            parts.append(f"{self.failing_flags} unexplained flag(s){new}")
        if self.others:
            parts.append(f"{self.others} more: regressions, failed metamorphic checks, scenes not checked")
        if self.failed_renderers:
            parts.append(f"{self.failed_renderers} failed renderer(s)")
        return f"{self.total} problem(s)" + (f" ({'; '.join(parts)})" if parts else "")


def count(outs: Sequence[Outcome]) -> Count:
    """The run's problems counted once each (:func:`problems`), with its failed renderers."""
    found = [p for _, p in problems(outs)]
    flags = [p for p in found if p.failing_flag]
    failed = sum(1 for o in outs if o.error is not None)
    return Count(failed, len(flags), sum(1 for p in flags if p.new_flag), len(found) - len(flags))


def _fails(verdict: str, fail_undecided: bool) -> bool:
    """A flag of this verdict fails its case."""
    return verdict == Verdict.UNEXPLAINED.value or (fail_undecided and verdict == Verdict.UNDECIDED.value)


def console_lines(summary: dict, found: Sequence[Change], fail_undecided: bool = False) -> list[str]:
    """What ``report`` prints after its scene lines: a line per change against the baseline
    (a new flag that fails as a flag too says so: it is one problem, not two), then the
    count (:func:`count`), the number the JUnit failures, the annotations and the job
    summary add up to."""
    failing = {
        (s["scene"], f.get("renderer"), f["key"])
        for s in summary["scenes"]
        for f in s["flags"]
        if _fails(f["verdict"], fail_undecided)
    }
    lines = []
    for c in found:
        both = c.kind is ChangeKind.NEW_FLAG and (c.scene, c.renderer, c.key) in failing
        lines.append(f"{c.severity.value}: {c.message}" + (" (an unexplained flag too: one problem)" if both else ""))
    return lines + [f"report: {count(outcomes(summary, found, fail_undecided))}"]


# ------------------------------------------------------------------ JUnit
def junit_xml(
    summary: dict, found: Sequence[Change], fail_undecided: bool = False, timestamp: str | None = None
) -> bytes:
    """The run as JUnit XML (module docstring), every text through
    :func:`~csgcheck.harness.report.log_text.xml_text` (a character XML 1.0 cannot hold is shown
    escaped, ``\\x1b``, where lxml would refuse it). Linear in the cases: each is appended, and
    the counts are taken once at the end (``TestSuite.add_testcase`` recounts every case it
    holds each time it adds one, junitparser 5.0 ``junitparser.py``; 4000 cases took 67 s).

    Valid against the Jenkins xUnit plugin's ``junit-10.xsd`` (vendored in ``tests/schemas``):
    ``<testsuites>`` has no ``skipped`` there (junitparser's ``JUnitXml.update_statistics``
    writes one; removed), times are milliseconds (its ``SUREFIRE_TIME`` allows three decimals),
    and the suite says when (``timestamp``, UTC, ``YYYY-MM-DDTHH:MM:SS`` with no zone as Ant's
    ``XMLJUnitResultFormatter`` writes it; default now) and where (``hostname``) it ran."""
    from junitparser import JUnitXml, TestSuite

    suite = TestSuite("csgcheck report")
    suite.timestamp = timestamp or datetime.datetime.now(datetime.UTC).strftime("%Y-%m-%dT%H:%M:%S")
    suite.hostname = xml_text(socket.gethostname())
    suite.add_property("tools", xml_text(str(summary.get("tools", ""))))
    suite.add_property("generated", xml_text(str(summary.get("generated", ""))))
    for o in outcomes(summary, found, fail_undecided):
        suite.append(_case(o))
    suite.update_statistics()
    xml = JUnitXml("csgcheck")
    xml.add_testsuite(suite)
    xml.update_statistics()
    root = xml._elem  # junitparser 5.0 keeps the lxml element there (JUnitXml.fromroot)
    root.attrib.pop("skipped", None)
    for elem in (root, suite._elem):
        elem.set("time", _seconds(float(elem.get("time") or 0.0)))
    return b'<?xml version="1.0" encoding="utf-8"?>\n' + xml.tostring()


def _seconds(t: float) -> str:
    """A duration in seconds to the millisecond (``SUREFIRE_TIME``: at most three decimals)."""
    return f"{max(t, 0.0):.3f}"


def _case(o: Outcome):
    """One outcome as a JUnit test case: an error, a failure, skipped, or passed. Its names and
    one-line messages are :func:`~csgcheck.harness.report.log_text.printable` (a name is one
    line), its texts :func:`~csgcheck.harness.report.log_text.xml_text` (they keep their
    lines)."""
    from junitparser import Error, Failure, Skipped, TestCase

    case = TestCase(printable(o.label), printable(f"csgcheck.{o.scene}"), round(o.seconds, 3))
    case._elem.set("time", _seconds(o.seconds))
    if o.error is not None:
        first = (o.error.splitlines() or ["failed"])[0]
        err = Error(printable(first + (" (new since the baseline)" if o.newly_failed else "")), "renderer-failed")
        err.text = xml_text(o.error)
        case.result = [err]
    elif o.problems:
        fail = Failure(printable(f"{len(o.problems)} problem(s): {o.problems[0].message[:200]}"), "csgcheck")
        fail.text = xml_text("\n".join(o.messages))
        case.result = [fail]
    elif o.skipped is not None:
        case.result = [Skipped(printable(o.skipped), "not-checked")]
    if o.warnings or o.notes:
        case.system_out = xml_text("\n".join([w.message for w in o.warnings] + list(o.notes)))
    return case


# ------------------------------------------------------------------ GitHub Actions
#: One workflow command line (:func:`csgcheck.harness.report.log_text.workflow_command`).
command = workflow_command


@dataclass(frozen=True)
class Location:
    """Where an annotation points: a file relative to the workspace, a line and column."""

    file: str | None = None
    line: int | None = None
    column: int | None = None


def workspace_path(source: str | None) -> str | None:
    """``source`` (a scene's file, relative to the folder the report ran in, or absolute) as
    GitHub maps an annotation's ``file``: relative to ``$GITHUB_WORKSPACE`` (the checkout;
    GitHub's "Variables" reference), else to the working folder; None for a file outside it
    (a bundled scene of an installed csgcheck: GitHub could point at no file of the
    repository, and the annotation names none)."""
    if not source:
        return None
    root = Path(os.environ.get("GITHUB_WORKSPACE") or os.getcwd())
    try:
        return Path(source).resolve().relative_to(root.resolve()).as_posix()
    except (ValueError, OSError):
        return None


class _Locator:
    """Annotations' locations, each scene's file read once for its primitives' lines
    (:func:`csgcheck.scenes.rt_reader.name_positions`)."""

    def __init__(self) -> None:
        self._positions: dict[str, dict[str, tuple[int, int]]] = {}

    def __call__(self, source: str | None, primitive: str | None = None) -> Location:
        file = workspace_path(source)
        if file is None or primitive is None or source is None:
            return Location(file)
        if source not in self._positions:
            from csgcheck.scenes.rt_reader import name_positions

            self._positions[source] = name_positions(source)
        line, column = self._positions[source].get(primitive, (None, None))
        return Location(file, line, column)


def annotations(summary: dict, found: Sequence[Change], fail_undecided: bool = False) -> list[str]:
    """The workflow commands of the run: errors first, at most :data:`MAX_ANNOTATIONS` of each
    kind, then one that counts the rest. An error per failed renderer and per problem, each
    once (:func:`problems`), on the flagged primitive's line where a flag names one."""
    where = _Locator()
    outs = outcomes(summary, found, fail_undecided)
    errors: list[str] = []
    warnings: list[str] = []
    for o in outs:
        if o.error is not None:
            new = " (new since the baseline)" if o.newly_failed else ""
            text = f"{o.label} failed{new}: {(o.error.splitlines() or [''])[0]}"
            errors.append(_annotation("error", text, o.title, where(o.source)))
    for o, p in problems(outs):
        title = f"csgcheck {o.scene} / scene" if p.scene_wide else o.title
        errors.append(_annotation("error", p.message, title, where(o.source, p.primitive)))
    for o in outs:
        warnings += [_annotation("warning", w.message, o.title, where(o.source, w.primitive)) for w in o.warnings]
    return _capped(errors, "error") + _capped(warnings, "warning")


def _annotation(kind: str, message: str, title: str, at: Location) -> str:
    return command(kind, message, title, at.file, at.line, at.column)


def _capped(lines: list[str], kind: str) -> list[str]:
    if len(lines) <= MAX_ANNOTATIONS:
        return lines
    more = len(lines) - MAX_ANNOTATIONS + 1
    return lines[: MAX_ANNOTATIONS - 1] + [command(kind, f"and {more} more: see the report", "csgcheck")]


#: Most problems the job summary lists (the rest are counted; the report has them all).
MAX_SUMMARY_PROBLEMS = 20


def step_summary(summary: dict, found: Sequence[Change], report_index: str, fail_undecided: bool = False) -> str:
    """The job summary in GitHub-flavoured Markdown: the verdict and the count of problems,
    a row per scene, each failed renderer's reason, the problems (the first
    :data:`MAX_SUMMARY_PROBLEMS`, with or without a baseline) and the warnings."""
    outs = outcomes(summary, found, fail_undecided)
    code = summary.get("exit_code")
    verdict = {0: "pass", 1: "fail", 3: "a renderer failed", 4: "not checked"}.get(code, str(code))
    lines = [f"## csgcheck report: {verdict} (exit {code}), {_cell(str(count(outs)))}", ""]
    lines += [
        "| scene | status | flags (unexplained) | ID agreement | SSIM | compared |",
        "|---|---|---|---|---|---|",
    ]
    for s in summary["scenes"]:
        lines.append(_scene_row(s))
    failed = [o for o in outs if o.error is not None]
    if failed:
        lines += ["", "### Failed renderers", ""]
        for o in failed:
            new = " (new since the baseline)" if o.newly_failed else ""
            lines.append(f"- {_cell(o.scene)} / {_cell(o.label)}{new}: {_cell(_reason(o.error))}")
    found_problems = problems(outs)
    if found_problems:
        lines += ["", f"### Problems ({len(found_problems)})", ""]
        for o, p in found_problems[:MAX_SUMMARY_PROBLEMS]:
            who = _cell(o.scene) if p.scene_wide else f"{_cell(o.scene)} / {_cell(o.label)}"
            lines.append(f"- {who}: {_cell(p.message)}")
        if len(found_problems) > MAX_SUMMARY_PROBLEMS:
            lines.append(f"- and {len(found_problems) - MAX_SUMMARY_PROBLEMS} more: see the report")
    warned = [(o, w) for o in outs for w in o.warnings]
    if warned:
        lines += ["", "### Warnings", ""] + [
            f"- {_cell(o.scene)} / {_cell(o.label)}: {_cell(w.message)}" for o, w in warned
        ]
    lines += ["", f"Report: {markdown_code(report_index)}", ""]
    return "\n".join(lines)


def _reason(error: str) -> str:
    """A failed renderer's reason on one line: its first line, and its last (the tail of the
    tool's stderr, where the cause usually is) when it has more."""
    rows = [r for r in error.splitlines() if r.strip()] or ["failed"]
    return rows[0] if len(rows) == 1 else f"{rows[0]} … {rows[-1].strip()[:200]}"


def _scene_row(s: dict) -> str:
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
    return (
        f"| {_cell(s['scene'])} | {_cell(s['status'])} | {len(s['flags'])} ({n_un}) | {_cell(agreement) or '—'} | "
        f"{_cell(ssim) or '—'} | {_cell(compared) or '—'} |"
    )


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
            f.write(step_summary(summary, found, report_index, options.fail_undecided))
    except OSError as exc:
        why = f"cannot append the job summary ({exc.strerror})"
        print(log_line(f"csgcheck: error: $GITHUB_STEP_SUMMARY {options.step_summary}: {why}"), file=sys.stderr)
        return False
    return True
