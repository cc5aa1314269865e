"""What CI prints cannot be hijacked, and no input crashes JUnit (issue 40).

A scene's name is its file's name. Here names of every kind (control characters, ESC, CR, LF,
``::`` and ``::stop-commands::``, ``##[``, ``%``, bytes that are not UTF-8, U+FFFE, bidi
overrides, Unicode spaces before ``::``, very long) are given to the real CLI as scene files,
under ``GITHUB_ACTIONS=true`` with ``--junit`` and ``$GITHUB_STEP_SUMMARY``, and what comes
out is read as GitHub's runner and an XML parser read it (``actions/runner``
``src/Runner.Common/ActionCommand.cs``: a line is a command when it starts with ``::`` after
leading white space, or holds ``##[`` anywhere; log_text's docstring).
"""

from __future__ import annotations

import json
import math
import os
import re
import subprocess
import sys
import unicodedata
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest
from hypothesis import HealthCheck, Phase, given, settings
from hypothesis import strategies as st
from junitparser import TestSuite

from csgcheck.harness.report import baseline as bl
from csgcheck.harness.report import ci
from csgcheck.harness.report.log_text import log_line, markdown_text, printable, workflow_command, xml_text

ROOT = Path(__file__).resolve().parent.parent
SCENE = (ROOT / "csgcheck" / "scenes" / "goruntu1.rt").read_bytes()
SIZE = ["--size", "40x25"]
#: Names every run takes, one of each kind the issue measured (as the bytes of a file name).
FIXED = [
    b"::error title=Injected::pwned",
    b"a\n::stop-commands::TOKEN\nb",
    b"cr\r::warning::x",
    b"esc\x1b[31mred\x1b[0m",
    b"bad\xff\xfe\xc3name",  # not UTF-8
    "nonchar\ufffe\uffff".encode(),
    b"old ##[error]form ##[stop-commands]T",
    "\u00a0\u3000::error::after unicode spaces".encode(),
    b"  ::error::after spaces",
    b"%0A%25 100% ::",
    "bidi\u202egnp.exe\u200b".encode(),
    b"tab\tbell\x07del\x7f",
    "c1\u0085\u2028line".encode(),
    b"md | pipe `tick` *star* <b>&amp; $x$",
    b"L" * 240,  # very long: the file's name is at the file system's 255 bytes
]
#: What GitHub reads as a line break or an instruction to a terminal, raw in output.
RAW_CATEGORIES = {"Cc", "Cf", "Cs", "Zl", "Zp"}
#: csgcheck's own annotations: ::error / ::warning, escaped properties, a message.
COMMAND = re.compile(r"::(error|warning) (?:file=([^,:]*),)?title=([^,:]*)::(.*)")


def _raw_controls(text: str) -> list[str]:
    """Characters of ``text`` no CI log should get raw (a line's own LF aside)."""
    return [
        c
        for c in text
        if c != "\n"
        and (unicodedata.category(c) in RAW_CATEGORIES or 0xFDD0 <= ord(c) <= 0xFDEF or ord(c) & 0xFFFE == 0xFFFE)
    ]


def _unescape_property(text: str) -> str:
    return text.replace("%3A", ":").replace("%2C", ",").replace("%0D", "\r").replace("%0A", "\n").replace("%25", "%")


def _run(args: list, env: dict[str, str], cwd: Path = ROOT) -> subprocess.CompletedProcess:
    """``python -m csgcheck ARGS`` (bytes or text) as a GitHub Actions step runs it (no job
    summary unless ``env`` names one: the test's own CI may have one)."""
    return subprocess.run(
        [sys.executable, "-m", "csgcheck", *args],
        capture_output=True,
        cwd=cwd,
        timeout=300,
        env={**os.environ, "GITHUB_ACTIONS": "true", "GITHUB_STEP_SUMMARY": "", "PYTHONPATH": str(ROOT), **env},
    )


def _scene_files(folder: Path, names: list[bytes]) -> list[bytes]:
    """Each name as a scene file in ``folder`` (its path, as bytes: not every name decodes)."""
    folder.mkdir(parents=True, exist_ok=True)
    paths = []
    for name in names:
        path = os.path.join(os.fsencode(folder), name + b".rt")
        with open(path, "wb") as f:
            f.write(SCENE)
        paths.append(path)
    return paths


def _check_log(out: bytes, titles: set[str]) -> list[str]:
    """The lines of a stream of csgcheck's output, each checked as GitHub's runner reads it:
    valid UTF-8, no raw control character, and no line csgcheck did not mean as a command
    that the runner would read as one. Returns the command lines."""
    text = out.decode("utf-8")  # strict: a byte that is not UTF-8 never reaches the log
    assert not _raw_controls(text), [hex(ord(c)) for c in _raw_controls(text)]
    commands = []
    for line in text.split("\n"):
        if line.lstrip().startswith("::"):
            m = COMMAND.fullmatch(line)
            assert m, f"an injected workflow command: {line!r}"
            title = _unescape_property(m.group(3))
            scene, _, label = title.removeprefix("csgcheck ").rpartition(" / ")
            assert (scene in titles and label) or title == "csgcheck", f"an annotation csgcheck did not make: {line!r}"
            commands.append(line)
        else:
            assert "##[" not in line, f"an old-form workflow command: {line!r}"
    return commands


def _check_report(tmp: Path, names: list[bytes]) -> set[str]:
    """One ``report`` of every name: the log, the JUnit, the job summary and the pages."""
    paths = _scene_files(tmp / "scenes", names)
    summary_md, junit, out = tmp / "step-summary.md", tmp / "junit.xml", tmp / "rep"
    args = ["report", *paths, "--renderers", "ref", *SIZE, "-o", str(out), "--junit", str(junit)]
    proc = _run(args, {"GITHUB_STEP_SUMMARY": str(summary_md)})
    assert proc.returncode == 4, proc.stderr.decode(errors="replace")  # the reference alone: not checked
    shown = {printable(os.fsdecode(n)) for n in names}
    commands = _check_log(proc.stdout, shown)
    _check_log(proc.stderr, shown)
    assert len(commands) == min(len(names), ci.MAX_ANNOTATIONS)  # a "not checked" error per scene, capped
    progress = [line for line in proc.stderr.decode().split("\n") if line.startswith("report: ")]
    assert len(progress) == len(names)  # a name's newline made no line of its own
    # JUnit: parses, a case per scene and kind, each name visible (escaped, not dropped)
    cases = list(ET.parse(junit).getroot().iter("testcase"))
    assert len(cases) == 2 * len(names)
    assert {c.get("classname") for c in cases} == {f"csgcheck.{s}" for s in shown}
    # the job summary: Markdown with a row per scene, nothing raw
    md = summary_md.read_bytes().decode("utf-8")
    assert not _raw_controls(md)
    rows = [line for line in md.split("\n") if line.startswith("| ") and "not checked" in line]
    assert len(rows) == len(names)
    assert all(line.count(" | ") == 5 for line in rows)  # six cells: a name's | is escaped
    # the pages: the index and every scene's page written, in UTF-8
    pages = sorted(out.glob("*/index.html"))
    assert len(pages) == len(names)
    for page in [out / "index.html", *pages]:
        page.read_bytes().decode("utf-8")
    assert len(json.loads((out / "summary.json").read_text())["scenes"]) == len(names)
    return {c.get("classname") for c in cases}


def test_hostile_scene_names_reach_no_log_raw_and_crash_nothing(tmp_path):
    classnames = _check_report(tmp_path, FIXED)
    # what XML cannot hold is shown, not dropped
    assert "csgcheck.esc\\x1b[31mred\\x1b[0m" in classnames and "csgcheck.bad\\xff\\xfe\\xc3name" in classnames


#: Pieces a generated name is made of: what a log or a terminal acts on, and plain text.
PIECES = st.one_of(
    st.sampled_from(
        [b"::", b"::stop-commands::", b"%", b"%0A", b"##[", b"#", b"[", b"\x1b[", b"\r", b"\n", b"\t", b"\xff", b"\xc3"]
        + [c.encode() for c in "\u0085\u00a0\u2028\u2029\u202e\u200b\u0301\ufeff\ufffe|`*_<>&$\\ "]
    ),
    st.text(st.characters(blacklist_characters="/\x00", blacklist_categories=("Cs",)), max_size=6).map(str.encode),
)
NAMES = st.lists(st.lists(PIECES, min_size=1, max_size=8).map(b"".join), min_size=6, max_size=10, unique=True).map(
    lambda names: [n[:200] for n in names if n[:200].strip(b" ")]
)


# each example is a run of the CLI: a few, the same ones each time, and no shrinking (minutes)
@settings(
    max_examples=2,
    deadline=None,
    derandomize=True,
    phases=(Phase.generate,),
    suppress_health_check=[HealthCheck.too_slow],
)
@given(names=NAMES)
def test_generated_scene_names_reach_no_log_raw(names, tmp_path_factory):
    names = list(dict.fromkeys(names))  # unique after the cut
    if not names:
        return
    _check_report(tmp_path_factory.mktemp("names"), names)


@pytest.mark.parametrize("name", [FIXED[0], FIXED[1], b"esc\x1b[31m bad\xff ##[error]x"], ids=repr)
def test_compare_prints_hostile_names_escaped_and_writes_the_page(tmp_path, name):
    (path,) = _scene_files(tmp_path, [name])
    proc = _run(["compare", path, "--renderers", "ref", *SIZE, "--out", str(tmp_path / "out")], {})
    assert proc.returncode == 4, proc.stderr.decode(errors="replace")
    assert _check_log(proc.stdout, set()) == [] and _check_log(proc.stderr, set()) == []
    first = proc.stdout.decode().split("\n")[0]
    assert first == log_line(f"{os.fsdecode(name)} at 40x25: not checked")
    (tmp_path / "out" / "index.html").read_bytes().decode("utf-8")


def test_validate_prints_hostile_file_names_plainly(tmp_path):
    """``csgcheck validate scenes/*.rt`` in a CI step: a line per file, each starting with its name."""
    paths = _scene_files(tmp_path, FIXED)
    proc = _run(["validate", *paths], {})
    assert proc.returncode == 0, proc.stderr.decode(errors="replace")
    assert _check_log(proc.stdout, set()) == []
    assert len(proc.stdout.decode().strip().split("\n")) == len(FIXED)


def test_a_scene_error_naming_a_hostile_file_is_one_plain_line(tmp_path):
    name = b"::error::x\nnext.rt"  # the error line starts with the file's name, relative here
    (tmp_path / os.fsdecode(name)).write_bytes(b"NOT A SCENE\n")
    proc = _run(["compare", name, "--renderers", "ref", *SIZE], {}, cwd=tmp_path)
    assert proc.returncode == 2
    assert _check_log(proc.stderr, set()) == [] and len(proc.stderr.decode().strip().split("\n")) == 1


# ------------------------------------------------------------------ the escaping functions
def test_log_lines_never_start_a_command_and_show_what_they_escape():
    for lead in ("", " ", "\t", "\u00a0", "\u3000 ", "\u0301", "\u200b"):
        line = log_line(f"{lead}::error::x")
        assert not line.lstrip().startswith("::"), line
    assert log_line("::error::x") == "\\x3a:error::x"
    assert log_line("a ##[error]b #\u0301#[x") == "a ##\\x5berror]b #\u0301#\\x5bx"
    assert log_line("report: 1/2 scenes, a::b") == "report: 1/2 scenes, a::b"  # no line start: no command
    assert printable("a\nb\r\x1b\x00\x7f\x85\u2028\ufffe\u202e") == "a\\nb\\r\\x1b\\x00\\x7f\\x85\\u2028\\ufffe\\u202e"
    assert printable(os.fsdecode(b"bad\xff")) == "bad\\xff"
    blocks = [(0, 0x3100), (0xD700, 0xE100), (0xFDC0, 0x10000), (0x1FFF0, 0x20000), (0xE0000, 0xE0100)]
    hostile = "".join(chr(c) for lo, hi in blocks for c in range(lo, hi))  # controls, lone surrogates, U+FFFE
    once = printable(hostile)
    assert printable(once) == once and not _raw_controls(once)


def test_workflow_commands_xml_and_markdown_escape_for_their_grammar():
    line = workflow_command("error", "a\nb %", "t:1,2", "x\x1b.rt")
    assert line == "::error file=x\\x1b.rt,title=t%3A1%2C2::a\\nb %25"
    assert xml_text("line 1\nline 2\x1b\ufffe\x00") == "line 1\nline 2\\x1b\\ufffe\\x00"
    ET.fromstring(f"<a b='{xml_text(chr(0xDCFF) + chr(0x1F))}'>{xml_text(chr(0xFFFF))}</a>")
    assert markdown_text("a|b\n`c` $d$") == "a\\|b\\\\n\\`c\\` \\$d\\$"


# ------------------------------------------------------------------ JUnit
def _summary(n: int) -> dict:
    scene = {
        "scene": "s",
        "status": "renderer failed",
        "renderers": {"ref": {"label": "reference"}, "pov": {"label": "POV-Ray"}},
        "failures": {"pov": "povray failed\n\x1b[31mParse Error\x1b[0m \ufffe"},
        "classification": {},
        "flags": [],
        "metamorphic": [{"name": "m", "ok": True, "outside_band": 0}],
    }
    return {"scenes": [{**scene, "scene": f"s{k}\x1b"} for k in range(n)]}


def test_junit_holds_what_xml_cannot_escaped_and_counts_its_cases_once(monkeypatch):
    calls = []
    count = TestSuite.update_statistics
    monkeypatch.setattr(TestSuite, "update_statistics", lambda self: calls.append(1) or count(self))
    root = ET.fromstring(ci.junit_xml(_summary(300), []))
    assert len(calls) <= 2  # not once per case: junitparser's add_testcase recounts them all
    cases = list(root.iter("testcase"))
    assert len(cases) == 600 and root.find("testsuite").get("tests") == "600"
    error = cases[0].find("error")
    assert "\\x1b[31mParse Error\\x1b[0m \\ufffe" in error.text and cases[0].get("classname") == "csgcheck.s0\\x1b"


def test_a_renderer_whose_stderr_is_coloured_fails_in_junit_and_the_log_plainly(tmp_path):
    fake = tmp_path / "povray"
    fake.write_text(
        "#!/bin/sh\n[ \"$1\" = --version ] && { echo 'POV-Ray 3.7.0.10'; exit 0; }\n"
        "printf '\\033[31mboom\\033[0m\\n::stop-commands::T\\n' >&2\nexit 7\n"
    )
    fake.chmod(0o755)
    junit = tmp_path / "junit.xml"
    args = ["report", "goruntu2", "--renderers", "ref,pov", *SIZE, "-o", str(tmp_path / "rep"), "--junit", str(junit)]
    proc = _run(args, {"CSGCHECK_POVRAY": str(fake)})
    assert proc.returncode == 3, proc.stderr.decode(errors="replace")
    _check_log(proc.stdout, {"goruntu2"})
    assert "\\x1b[31mboom" in proc.stdout.decode()
    error = next(ET.parse(junit).getroot().iter("error"))
    assert "\\x1b[31mboom" in error.text


# ------------------------------------------------------------------ the baseline and the job summary
def test_a_baseline_of_the_wrong_shape_or_with_nan_is_one_line_before_the_run(tmp_path):
    scene = {"scene": "goruntu1", "classification": {"pov": {"agreement": 0.9}}}
    for wrong, says in (
        ({**scene, "renderers": {"pov": "POV-Ray"}}, "scenes[0].renderers.pov is str, expected an object"),
        ({**scene, "renderers": {"pov": {"label": 3}}}, "scenes[0].renderers.pov.label is int"),
        ({**scene, "classification": {"pov": {"agreement": math.nan}}}, "agreement is nan, expected a finite"),
        ({**scene, "shading": {"pov": {"ssim": 1.0, "flip": math.inf}}}, "flip is inf, expected a finite"),
    ):
        assert says in bl.baseline_error({"scenes": [wrong]})
    path = tmp_path / "baseline.json"
    path.write_text(json.dumps({"scenes": [{**scene, "renderers": {"pov": "POV-Ray"}}]}))
    proc = _run(["report", "goruntu1", "--renderers", "ref", *SIZE, "-o", str(tmp_path / "r"), "--baseline", path], {})
    lines = proc.stderr.decode().strip().split("\n")
    assert proc.returncode == 2 and len(lines) == 1 and "renderers.pov is str" in lines[0], proc.stderr
    assert not (tmp_path / "r").exists()


def test_a_metric_that_is_nan_now_is_a_regression():
    base = {"scenes": [{"scene": "s", "renderers": {"pov": {}}, "classification": {"pov": {"agreement": 0.99}}}]}
    now = {"scenes": [{"scene": "s", "renderers": {"pov": {}}, "classification": {"pov": {"agreement": math.nan}}}]}
    assert [c.kind for c in bl.changes(now, base)] == [bl.ChangeKind.WORSE]


def test_a_regression_line_naming_a_hostile_scene_is_plain():
    base = {"scenes": [{"scene": "::stop-commands::T\n::error::x", "renderers": {}}]}
    (change,) = bl.changes({"scenes": []}, base)
    assert "\n" not in change.message and not log_line(f"regression: {change.message}").startswith("::")


@pytest.mark.parametrize("where", ["folder", "missing folder", "/dev/full"])
def test_a_bad_step_summary_is_one_line_before_any_work(tmp_path, where):
    target = {"folder": str(tmp_path), "missing folder": str(tmp_path / "no" / "s.md"), "/dev/full": "/dev/full"}[where]
    args = ["report", "goruntu1", "--renderers", "ref", *SIZE, "-o", str(tmp_path / "rep")]
    proc = _run(args, {"GITHUB_STEP_SUMMARY": target})
    lines = proc.stderr.decode().strip().split("\n")
    assert proc.returncode == 2 and len(lines) == 1 and "$GITHUB_STEP_SUMMARY" in lines[0], proc.stderr
    assert not (tmp_path / "rep").exists()  # nothing rendered, nothing written


def test_a_job_summary_that_cannot_be_appended_at_the_end_keeps_the_verdict(tmp_path, capsys):
    """Checked first (above); should it fail at the end all the same (a disk that filled up), the
    run's verdict stands and the failure is one line on stderr."""
    folder = tmp_path / "became-a-folder"
    folder.mkdir()
    options = ci.CiOptions(step_summary=folder)
    summary = {"exit_code": 1, "scenes": []}
    assert ci.emit(options, summary, [], "index.html", sys.stdout, None) is False
    err = capsys.readouterr().err.strip().split("\n")
    assert len(err) == 1 and "cannot append the job summary" in err[0]


def test_compare_json_holds_a_hostile_name_and_no_command(tmp_path):
    name = FIXED[6] + FIXED[1]  # ##[ and a newline
    (path,) = _scene_files(tmp_path, [name])
    proc = _run(["compare", path, "--renderers", "ref", *SIZE, "--json"], {})
    assert proc.returncode == 4 and _check_log(proc.stdout, set()) == []
    assert json.loads(proc.stdout)["scene"] == os.fsdecode(name)  # the same name to a JSON reader


@pytest.mark.parametrize("name", [b"::error::x\n##[warning]y", b"esc\x1b[31m\xff"])
def test_render_and_import_print_a_hostile_output_name_plainly(tmp_path, name):
    """The other commands print through the same function (``commands.common.say``): the
    picture ``render`` wrote, the scene ``import`` wrote and its conversion, named by a hostile
    file name (the scene's name is its file's)."""
    out = os.path.join(os.fsencode(tmp_path), name + b".png")
    proc = _run(["render", "goruntu2", *SIZE, "-o", out], {})
    assert proc.returncode == 0, proc.stderr.decode(errors="replace")
    assert _check_log(proc.stdout, set()) == [] and _check_log(proc.stderr, set()) == []
    model = tmp_path / "cube.csg"
    model.write_text("cube(size = [1, 2, 3], center = false);\n")
    rt = os.path.join(os.fsencode(tmp_path), name + b".rt")
    proc = _run(["import", str(model), "-o", rt], {})
    assert proc.returncode == 0, proc.stderr.decode(errors="replace")
    assert _check_log(proc.stdout, set()) == [] and proc.stdout.strip()
    pov_file = os.path.join(os.fsencode(tmp_path), name + b".pov")
    proc = _run(["convert", rt, "--to", "pov", "-o", pov_file], {})
    assert proc.returncode == 0, proc.stderr.decode(errors="replace")
    assert _check_log(proc.stdout, set()) == [] and proc.stdout.strip()
