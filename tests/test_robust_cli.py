"""A user's mistake on the command line is one line on stderr with exit code 2, never a
traceback; output stays inside the folder asked for, and scene names cannot put script or
paths into the report."""

from __future__ import annotations

import json
import re
import shutil
import subprocess
import sys
from html.parser import HTMLParser
from pathlib import Path
from urllib.parse import unquote, urlsplit

import numpy as np
import pytest

from csgcheck import scenes
from csgcheck.harness.cli import main
from csgcheck.harness.commands.common import SSIM_MIN_SIDE, finite_float, memory_size
from csgcheck.harness.judge import metrics
from csgcheck.harness.report.pages import EXIT_NOT_CHECKED, slug, unique_slugs
from csgcheck.scenes import images

from .contract import apart_from_dashboard

ROOT = Path(__file__).resolve().parent.parent
G2 = scenes.LIBRARY / "goruntu2.rt"


def _one_line_error(capsys, argv: list[str], code: int = 2) -> str:
    """Run the CLI; it must exit ``code`` with exactly one line on stderr."""
    assert main(argv) == code
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.endswith("\n"), err
    assert "Traceback" not in err
    return err


# ------------------------------------------------------------------ (7) usage errors
def _cases(tmp_path: Path) -> dict[str, tuple[list[str], str]]:
    """argv and a fragment of the message, by case (``tmp_path / "a-file"`` is a regular file)."""
    a_file = tmp_path / "a-file"
    missing = tmp_path / "missing" / "x.png"
    return {
        "render -o in a missing folder": (["render", "goruntu2", "-o", str(missing)], "does not exist"),
        "render -o a folder": (["render", "goruntu2", "-o", str(tmp_path)], "is a folder"),
        "render --aov in a missing folder": (
            ["render", "goruntu2", "-o", str(tmp_path / "x.png"), "--aov", str(missing.with_suffix(".npz"))],
            "does not exist",
        ),
        "compare --out under a file": (["compare", "goruntu2", "--out", str(a_file / "out")], "is not a folder"),
        "compare --out a file": (["compare", "goruntu2", "--out", str(a_file)], "is a file"),
        "report -o under a file": (["report", "goruntu2", "-o", str(a_file / "rep")], "is not a folder"),
        "report --update-baseline under a file": (  # a missing folder is made (tests/test_ci.py)
            ["report", "goruntu2", "-o", str(tmp_path / "r"), "--baseline", str(a_file / "b.json")]
            + ["--update-baseline"],
            "cannot make its folder",
        ),
        "convert -o a folder": (["convert", "goruntu2", "--to", "pov", "-o", str(tmp_path)], "is a folder"),
        "convert --tolerance-px 0": (["convert", "goruntu2", "--to", "stl", "--tolerance-px", "0"], "out of range"),
        "convert --tolerance-px -1": (["convert", "goruntu2", "--to", "scad", "--tolerance-px", "-1"], "out of range"),
        "convert --tolerance-px nan": (["convert", "goruntu2", "--to", "stl", "--tolerance-px", "nan"], "not finite"),
        "convert --nudge nan": (["convert", "goruntu2", "--to", "pov", "--nudge", "nan"], "not finite"),
        "convert --nudge inf": (["convert", "goruntu2", "--to", "pov", "--nudge", "inf"], "not finite"),
        "convert --nudge -0.05": (["convert", "goruntu2", "--to", "scad", "--nudge", "-0.05"], "out of range"),
        "render --csg-tolerance nan": (["render", "goruntu2", "--csg-tolerance", "nan"], "not finite"),
        "render --csg-tolerance -inf": (["render", "goruntu2", "--csg-tolerance=-inf"], "not finite"),
        "render --csg-tolerance -1e-6": (["render", "goruntu2", "--csg-tolerance=-1e-6"], "out of range"),
        "render --samples 0": (["render", "goruntu2", "--samples", "0"], "samples 0 is out of range"),
        "render --samples 17": (["render", "goruntu2", "--samples", "17"], "samples 17 is out of range"),
        "render --max-memory lots": (["render", "goruntu2", "--max-memory", "lots"], "is not a size"),
        "render --max-memory 0": (["render", "goruntu2", "--max-memory", "0"], "less than one byte"),
        "compare --size 16x10": (["compare", "goruntu2", "--size", "16x10"], f"{SSIM_MIN_SIDE}x{SSIM_MIN_SIDE}"),
        "report --size 1x1": (["report", "goruntu2", "--size", "1x1"], f"{SSIM_MIN_SIDE}x{SSIM_MIN_SIDE}"),
        "tradeoff --size 10x40": (["tradeoff", "goruntu2", "--size", "10x40"], f"{SSIM_MIN_SIDE}x{SSIM_MIN_SIDE}"),
        "report --jobs 0": (["report", "goruntu2", "--jobs", "0"], "jobs 0 is out of range"),
        "render --samples of 5000 digits": (["render", "goruntu2", "--samples", "9" * 5000], "(5000 characters)"),
        "report --jobs of 400 digits": (
            ["report", "goruntu2", "--jobs", "7" * 400],
            "(400 characters) is out of range",
        ),
        "report --jobs -2": (["report", "goruntu2", "--jobs", "-2"], "jobs -2 is out of range"),
        "tradeoff --repeats 0": (["tradeoff", "goruntu2", "--repeats", "0"], "repeats 0 is out of range"),
        "tradeoff --budget flip=nan": (["tradeoff", "goruntu2", "--budget", "flip=nan"], "from 0 to 1"),
        "tradeoff -o under a file": (["tradeoff", "goruntu2", "-o", str(a_file / "t")], "is not a folder"),
        "stress -o under a file": (["stress", "goruntu2", "-o", str(a_file / "s")], "is not a folder"),
        "a folder as SCENE": (["compare", str(tmp_path)], "directory"),
        # issue 23: what a traceback or a clobbered node answered on e86e542
        "render -o a symbolic link": (["render", "goruntu2", "-o", str(tmp_path / "a-link")], "a symbolic link"),
        "render -o a character device": (["render", "goruntu2", "-o", "/dev/full"], "not a regular file"),
        "report -o under /proc": (["report", "goruntu2", "-o", "/proc/csgcheck-report"], "cannot write into /proc"),
        "validate /dev/zero": (["validate", "/dev/zero"], "not a regular file"),
        "render --max-memory of 400 digits": (["render", "goruntu2", "--max-memory", "9" * 400], "(400 characters)"),
        "render --size of 5000 digits": (["render", "goruntu2", "--size", "9" * 5000 + "x2"], "(5002 characters)"),
        "render --size in Arabic-Indic digits": (["render", "goruntu2", "--size=\u0663\u0663x\u0663\u0663"], "not WxH"),
        "render --samples in Arabic-Indic digits": (["render", "goruntu2", "--samples", "\u0663"], "not an integer"),
        "fuzz --scheduler notanaddress": (["fuzz", "--scheduler", "notanaddress"], "not a scheduler address"),
        "fuzz --scheduler tcp://[::1": (["fuzz", "--scheduler", "tcp://[::1"], "not a scheduler address"),
        "fuzz --scheduler inproc://x": (["fuzz", "--scheduler", "inproc://x"], "not a scheduler address"),
        "report --scheduler tls://x": (["report", "goruntu2", "--scheduler", "tls://x"], "not a scheduler address"),
        # compare and report at another aspect: OpenSCAD on a square grid (tests/test_import_framing.py)
        "convert --to scad --size of another aspect": (
            ["convert", "goruntu2", "--to", "scad", "--size", "64x64", "-o", str(tmp_path / "g.scad")],
            "leave scad out",
        ),
        "report --baseline a list": (
            ["report", "goruntu2", "-o", str(tmp_path / "r"), "--baseline", str(tmp_path / "list.json")],
            "the file is list",
        ),
        "report --baseline of scenes 5": (
            ["report", "goruntu2", "-o", str(tmp_path / "r"), "--baseline", str(tmp_path / "five.json")],
            "'scenes' is int",
        ),
        "report --baseline with a flag without key": (
            ["report", "goruntu2", "-o", str(tmp_path / "r"), "--baseline", str(tmp_path / "flagless.json")],
            "scenes[0].flags[0] has no 'key'",
        ),
    }


CASE_NAMES = list(_cases(Path("/nonexistent")))


@pytest.mark.parametrize("case", CASE_NAMES)
def test_usage_error_is_one_line_with_exit_2(tmp_path, capsys, case):
    (tmp_path / "a-file").write_text("x")
    (tmp_path / "a-link").symlink_to(tmp_path / "a-file")
    (tmp_path / "list.json").write_text("[1, 2]")
    (tmp_path / "five.json").write_text('{"scenes": 5}')
    (tmp_path / "flagless.json").write_text('{"scenes": [{"scene": "goruntu2", "flags": [{"area": 3}]}]}')
    argv, fragment = _cases(tmp_path)[case]
    before = sorted(p.name for p in tmp_path.iterdir())
    err = _one_line_error(capsys, argv)
    assert fragment in err
    assert len(err) < 1000  # a long argument is shown by its start and length
    assert sorted(p.name for p in tmp_path.iterdir()) == before  # nothing written
    assert (tmp_path / "a-link").is_symlink() and Path("/dev/full").is_char_device()  # nothing replaced


def test_usage_error_in_a_subprocess_is_one_line(tmp_path):
    proc = subprocess.run(
        [sys.executable, "-m", "csgcheck", "render", "goruntu2", "-o", str(tmp_path / "no" / "x.png")],
        capture_output=True,
        text=True,
        cwd=ROOT,
        timeout=120,
    )
    assert proc.returncode == 2
    assert proc.stderr.count("\n") == 1 and "does not exist" in proc.stderr and "Traceback" not in proc.stderr


def test_scene_smaller_than_the_ssim_window_needs_a_size(tmp_path, capsys):
    small = tmp_path / "small.rt"
    text = G2.read_text()
    small.write_text(re.sub(r"YRES = 200", "YRES = 8", re.sub(r"XRES = 320", "XRES = 12", text)))
    err = _one_line_error(capsys, ["compare", str(small), "--renderers", "ref"])
    assert "12x8" in err and "--size" in err
    size = f"{SSIM_MIN_SIDE}x{SSIM_MIN_SIDE}"
    assert main(["compare", str(small), "--renderers", "ref", "--size", size]) == EXIT_NOT_CHECKED  # ref alone


def test_render_takes_any_size_from_1x1(tmp_path, capsys):
    out, aov = tmp_path / "one.png", tmp_path / "one.npz"
    assert main(["render", "goruntu2", "--size", "1x1", "-o", str(out), "--aov", str(aov), "--max-memory", "1.5G"]) == 0
    assert images.read(out).shape == (1, 1, 3)
    assert np.load(aov)["prim"].shape == (1, 1)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["one.npz", "one.png"]


def test_ssim_minimum_is_what_the_metric_needs():
    rng = np.random.default_rng(0)
    ok = rng.random((SSIM_MIN_SIDE, SSIM_MIN_SIDE + 5, 3))
    assert metrics.ssim(ok, ok)[0] == pytest.approx(1.0)
    small = rng.random((SSIM_MIN_SIDE - 1, SSIM_MIN_SIDE + 5, 3))
    with pytest.raises(ValueError):
        metrics.ssim(small, small)


# ------------------------------------------------------------------ (2) --max-memory
def test_memory_sizes():
    assert memory_size("2G") == 2 << 30
    assert memory_size("512M") == 512 << 20
    assert memory_size("1.5G") == 3 << 29
    assert memory_size("64kiB") == 64 << 10
    assert memory_size("1000000") == 1000000
    assert memory_size(" 3 MB ") == 3 << 20


def test_finite_float_bounds():
    half_open = finite_float(0.0, 1.0, high_inclusive=False)
    assert half_open("0") == 0.0 and half_open("0.5") == 0.5
    for bad in ("1", "nan", "-inf", "1e400", "x"):
        with pytest.raises(Exception, match=r"expected 0 <= x < 1"):
            half_open(bad)


@pytest.mark.parametrize("command", ["render", "compare", "report"])
def test_render_over_max_memory_is_one_line_exit_2(tmp_path, capsys, command):
    argv = {
        "render": ["render", "goruntu2", "-o", str(tmp_path / "x.png")],
        "compare": ["compare", "goruntu2", "--renderers", "ref", "--out", str(tmp_path / "cmp")],
        "report": ["report", "goruntu2", "--renderers", "ref", "-o", str(tmp_path / "rep")],
    }[command]
    err = _one_line_error(capsys, [*argv, "--size", "64x40", "--max-memory", "1K"])
    assert "--max-memory" in err and "limit" in err
    assert not (tmp_path / "x.png").exists()


def test_report_jobs_worker_error_is_one_line_exit_2(tmp_path):
    args = ["report", "goruntu1", "goruntu2", "--renderers", "ref", "--jobs", "2", "--size", "64x40"]
    proc = subprocess.run(
        [sys.executable, "-m", "csgcheck", *args, "-o", str(tmp_path / "rep"), "--max-memory", "1K"],
        capture_output=True,
        text=True,
        cwd=ROOT,
        timeout=300,
    )
    assert proc.returncode == 2, proc.stderr
    err = apart_from_dashboard(proc.stderr)[1]
    assert err.count("\n") == 1 and "limit" in err and "Traceback" not in err


def test_render_asks_for_aovs_only_with_aov(tmp_path, capsys):
    argv = ["render", "goruntu2", "--size", "64x40", "-o", str(tmp_path / "x.png"), "--max-memory", "1K"]
    assert "with AOVs" not in _one_line_error(capsys, argv)
    assert "with AOVs" in _one_line_error(capsys, [*argv, "--aov", str(tmp_path / "x.npz")])


# ------------------------------------------------------------------ (5) names and paths
class _Links(HTMLParser):
    def __init__(self):
        super().__init__()
        self.links: list[str] = []

    def handle_starttag(self, tag, attrs):
        self.links += [v for k, v in attrs if k in ("href", "src") and v is not None]


HOSTILE = ["...rt", "javascript:alert(5).rt", "<img src=x onerror=alert(1)>.rt", "index.html.rt", ".hidden.rt"]


def test_report_keeps_every_file_inside_its_folder(tmp_path):
    src = tmp_path / "scenes"
    src.mkdir()
    files = [src / name for name in HOSTILE]
    for f in files:
        shutil.copy(G2, f)
    parent = tmp_path / "parent"
    parent.mkdir()
    out = parent / "rep"
    proc = subprocess.run(
        [sys.executable, "-m", "csgcheck", "report", *map(str, files), "-o", str(out)]
        + ["--renderers", "ref", "--size", "32x20"],
        capture_output=True,
        text=True,
        cwd=ROOT,
        timeout=600,
    )
    assert proc.returncode == EXIT_NOT_CHECKED, proc.stdout + proc.stderr  # the reference alone: not checked
    assert [p.name for p in parent.iterdir()] == ["rep"]  # nothing beside the report folder
    assert sorted(p.name for p in src.iterdir()) == sorted(HOSTILE)
    summary = json.loads((out / "summary.json").read_text())
    assert [s["scene"] for s in summary["scenes"]] == [Path(n).stem for n in HOSTILE]
    folders = [s["folder"] for s in summary["scenes"]]
    assert len(set(folders)) == len(HOSTILE) and all(re.fullmatch(r"[A-Za-z0-9_-][A-Za-z0-9._-]*", f) for f in folders)
    assert "index.html" not in folders and ".." not in folders
    page = (out / "index.html").read_text()
    parser = _Links()
    parser.feed(page)
    scene_links = [link for link in parser.links if link.startswith("./")]
    assert len(scene_links) == 3 * len(HOSTILE)  # each scene: its name and thumbnail linked, the thumbnail
    for link in parser.links:
        assert "javascript:" not in link.lower() and not urlsplit(link).scheme, link
        assert ".." not in unquote(link).split("/"), link
        assert (out / unquote(link)).resolve().is_relative_to(out.resolve())
    for link in scene_links:
        assert (out / unquote(link)).is_file(), link
    assert "<img src=x" not in page and "&lt;img src=x onerror=alert(1)&gt;" in page
    scene_page = (out / folders[2] / "index.html").read_text()
    assert "<img src=x" not in scene_page and "&lt;img src=x" in scene_page


def test_slugs_are_safe_and_unique():
    assert slug("..") == "scene" and slug("") == "scene" and slug(".hidden") == "hidden"
    assert slug("javascript:alert(5)") == "javascript_alert_5_"
    assert unique_slugs(["a b", "a_b", "A_B", "index.html", "tradeoff-x"]) == [
        "a_b",
        "a_b-2",
        "A_B-3",
        "index.html-2",
        "scene-tradeoff-x",
    ]


SETTINGS = {
    "CSGCHECK_TOOL_TIMEOUT=abc": ("CSGCHECK_TOOL_TIMEOUT", "abc", "expected seconds"),
    "CSGCHECK_TOOL_TIMEOUT=nan": ("CSGCHECK_TOOL_TIMEOUT", "nan", "expected seconds"),
    "CSGCHECK_TOOL_TIMEOUT=-5": ("CSGCHECK_TOOL_TIMEOUT", "-5", "expected seconds"),
    "CSGCHECK_MAX_MEMORY=abc": ("CSGCHECK_MAX_MEMORY", "abc", "expected a whole number of bytes"),
    "CSGCHECK_MAX_MEMORY=-5": ("CSGCHECK_MAX_MEMORY", "-5", "expected a whole number of bytes"),
    "CSGCHECK_MAX_MEMORY=1e400": ("CSGCHECK_MAX_MEMORY", "1e400", "expected a whole number of bytes"),
    "CSGCHECK_MAX_MEMORY of 5000 digits": ("CSGCHECK_MAX_MEMORY", "9" * 5000, "(5000 characters)"),
}


@pytest.mark.parametrize("case", SETTINGS)
def test_a_wrong_environment_setting_is_one_line_before_any_work(tmp_path, capsys, monkeypatch, case):
    """Issue 23: ``$CSGCHECK_TOOL_TIMEOUT=abc`` was a traceback at import, ``nan`` and ``-5``
    were taken, and a wrong ``$CSGCHECK_MAX_MEMORY`` was silently ignored."""
    name, value, fragment = SETTINGS[case]
    monkeypatch.setenv(name, value)
    err = _one_line_error(capsys, ["render", "goruntu2", "--size", "32x20", "-o", str(tmp_path / "x.png")])
    assert name in err and fragment in err and len(err) < 300
    assert list(tmp_path.iterdir()) == []


def test_fuzzed_options_settings_configs_and_baselines_give_only_one_line_errors():
    """2000 inputs of ``tools/fuzz_inputs.py`` (seed 23; ``--count 100000`` is the long run):
    mutated command lines, environment settings, renderer configurations and declarations,
    and baselines give a result or the one-line error of their kind, nothing else; and some of
    each kind are refused (the mutations reach the checks)."""
    sys.path.insert(0, str(ROOT / "tools"))
    import fuzz_inputs

    escapes, refused = fuzz_inputs.run(2000, seed=23, quiet=True)
    assert escapes == 0
    assert all(n > 50 for n in refused.values()), refused
