"""Outside tools that misbehave never crash the harness nor outlive it: a wrong output (not
a picture, cut short, the wrong size or bit depth) is a renderer failure on the scene's
page with exit code 3; a hung tool, whatever it started, and ``report --jobs`` workers end
when the run times out or is stopped; files are written under unique temporary names.

The tools here are small fake scripts ($CSGCHECK_POVRAY, $CSGCHECK_OPENSCAD) that write
such files with exit code 0 or hang; OpenSCAD's still run under the real ``xvfb-run``.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import threading
import time
import uuid
from pathlib import Path

import numpy as np
import pytest

from harness.cli import main
from harness.renderers import openscad, process
from harness.report import write_atomic
from scenes import images

ROOT = Path(__file__).resolve().parent.parent
SIZE = (32, 20)
SIZE_ARG = f"{SIZE[0]}x{SIZE[1]}"


# ------------------------------------------------------------------ helpers
def _colourful(width: int, height: int, dtype=np.uint8) -> np.ndarray:
    """A picture with many colours (so never 'blank')."""
    top = np.iinfo(dtype).max
    return np.random.default_rng(1).integers(0, top, (height, width, 3), endpoint=True).astype(dtype)


def _ppm(img: np.ndarray) -> bytes:
    maxval = 65535 if img.dtype == np.uint16 else 255
    body = img.astype(">u2").tobytes() if img.dtype == np.uint16 else img.tobytes()
    return f"P6\n{img.shape[1]} {img.shape[0]}\n{maxval}\n".encode() + body


def _fake_tool(folder: Path, name: str, payload: bytes, target: str) -> Path:
    """A tool that copies ``payload`` to its output and exits 0: ``target`` is how the
    script names the output (``"$2"`` for OpenSCAD's ``-o FILE``, ``out.ppm`` for POV-Ray)."""
    data = folder / f"{name}.payload"
    data.write_bytes(payload)
    script = folder / f"{name}.sh"
    script.write_text(f'#!/bin/sh\ncp "{data}" {target}\nexit 0\n')
    script.chmod(0o755)
    return script


def _hanging_tool(folder: Path, version: str) -> Path:
    """A tool that answers --version but otherwise forks a sleeping child and hangs."""
    script = folder / "hanging-tool.sh"
    script.write_text(f"#!/bin/sh\n[ \"$1\" = --version ] && {{ echo '{version}'; exit 0; }}\nsleep 300 &\nsleep 300\n")
    script.chmod(0o755)
    return script


def _marked(mark: str) -> list[tuple[int, str]]:
    """Live processes (pid, command line) whose environment holds ``CSGCHECK_TEST_MARK=mark``:
    the CLI, its workers, the resource tracker, the tools and their children all inherit it.
    Zombies have no readable environment, so they are not counted."""
    needle = f"CSGCHECK_TEST_MARK={mark}".encode()
    found = []
    for d in Path("/proc").iterdir():
        if not d.name.isdigit():
            continue
        try:
            if needle in (d / "environ").read_bytes().split(b"\0"):
                found.append((int(d.name), (d / "cmdline").read_bytes().replace(b"\0", b" ").decode(errors="replace")))
        except OSError:  # gone, or not ours
            continue
    return found


def _wait_until(predicate, timeout: float) -> bool:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if predicate():
            return True
        time.sleep(0.1)
    return predicate()


def _csgcheck(args: list[str], env: dict[str, str], **kw) -> subprocess.Popen:
    return subprocess.Popen(
        [sys.executable, "-m", "harness", *args],
        cwd=ROOT,
        env={**os.environ, **env},
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        **kw,
    )


# ------------------------------------------------------------------ (3) outputs checked
POV_OUTPUTS = {
    "8-bit PPM": (_ppm(_colourful(*SIZE)), "maxval 255 (bit depth 8), expected 16-bit"),
    "wrong size": (_ppm(_colourful(20, 20, np.uint16)), f"output is 20x20, expected {SIZE_ARG}"),
    "truncated": (_ppm(_colourful(*SIZE, np.uint16))[:500], "unreadable output"),
    "garbage": (b"Segmentation fault (core dumped)\n" * 8, "unreadable output"),
}
SCAD_OUTPUTS = {
    "garbage": (b"this is not a PNG file\n" * 8, "unreadable output"),
    "truncated": (images.encode(_colourful(*SIZE))[:900], "unreadable output"),
    "wrong size": (images.encode(_colourful(20, 20)), f"output is 20x20, expected {SIZE_ARG}"),
    "16-bit": (images.encode(_colourful(*SIZE, np.uint16)), "bit depth 16"),
}


def _compare_with_fake(tmp_path, monkeypatch, capsys, tool: str, payload: bytes, target: str):
    fake = _fake_tool(tmp_path, tool, payload, target)
    monkeypatch.setenv(f"CSGCHECK_{tool.upper()}", str(fake))
    out = tmp_path / "cmp"
    name = {"povray": "pov", "openscad": "scad"}[tool]
    code = main(
        ["compare", "goruntu2", "--size", SIZE_ARG, "--renderers", f"ref,{name},mesh", "--out", str(out), "--json"]
    )
    return code, json.loads(capsys.readouterr().out), out


@pytest.mark.parametrize("case", POV_OUTPUTS)
def test_wrong_povray_output_is_a_renderer_failure(tmp_path, monkeypatch, capsys, case):
    payload, message = POV_OUTPUTS[case]
    code, data, out = _compare_with_fake(tmp_path, monkeypatch, capsys, "povray", payload, "out.ppm")
    assert code == 3
    assert message in data["failures"]["pov"]
    assert "pov" not in data["classification"] and data["shading"] == {}  # nothing compared with it
    assert "mesh" in data["classification"]  # the others still ran
    page = (out / "index.html").read_text()
    assert "Renderers that failed" in page and message in page


@pytest.mark.parametrize("case", SCAD_OUTPUTS)
def test_wrong_openscad_output_is_a_renderer_failure(tmp_path, monkeypatch, capsys, case):
    payload, message = SCAD_OUTPUTS[case]
    code, data, out = _compare_with_fake(tmp_path, monkeypatch, capsys, "openscad", payload, '"$2"')
    assert code == 3
    assert message in data["failures"]["scad"]
    assert "scad" not in data["classification"] and "mesh" in data["classification"]
    page = (out / "index.html").read_text()
    assert "Renderers that failed" in page and message in page


def test_convert_render_with_wrong_output_is_one_line_and_writes_no_picture(tmp_path, monkeypatch, capsys):
    payload, message = SCAD_OUTPUTS["truncated"]
    monkeypatch.setenv("CSGCHECK_OPENSCAD", str(_fake_tool(tmp_path, "openscad", payload, '"$2"')))
    out = tmp_path / "g2.scad"
    assert main(["convert", "goruntu2", "--to", "scad", "--size", SIZE_ARG, "-o", str(out), "--render"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and message in err
    assert not out.with_suffix(".png").exists()


def test_cut_short_mesh_export_is_a_tool_error(tmp_path, monkeypatch):
    whole = (80 * b"\0") + (2).to_bytes(4, "little") + 100 * b"\0"  # a binary STL of two triangles
    monkeypatch.setenv("CSGCHECK_OPENSCAD", str(_fake_tool(tmp_path, "whole", whole, '"$2"')))
    assert openscad.run_openscad("cube(1);", "out.stl", "cube")[0] == whole
    monkeypatch.setenv("CSGCHECK_OPENSCAD", str(_fake_tool(tmp_path, "cut", whole[:120], '"$2"')))
    with pytest.raises(process.ToolError, match="not a whole STL file"):
        openscad.run_openscad("cube(1);", "out.stl", "cube")


# ------------------------------------------------------------------ (4) nothing left running
@pytest.mark.parametrize("tool", ["povray", "openscad"])
def test_timed_out_tool_leaves_no_process_and_no_file(tmp_path, tool):
    mark = uuid.uuid4().hex
    version = "POV-Ray 3.7.0.10" if tool == "povray" else "OpenSCAD version 2021.01"
    tmpdir = tmp_path / "tmp"
    tmpdir.mkdir()
    env = {
        f"CSGCHECK_{tool.upper()}": str(_hanging_tool(tmp_path, version)),
        "CSGCHECK_TOOL_TIMEOUT": "2",
        "CSGCHECK_TEST_MARK": mark,
        "TMPDIR": str(tmpdir),  # every temporary file of the run, xvfb-run's among them
    }
    name = {"povray": "pov", "openscad": "scad"}[tool]
    since = time.time() - 1
    proc = _csgcheck(["compare", "goruntu2", "--size", SIZE_ARG, "--renderers", f"ref,{name}"], env)
    out, err = proc.communicate(timeout=120)
    assert proc.returncode == 3, out + err
    assert "timed out after 2 s" in out and "Traceback" not in err
    # the tool's forked child (and, for OpenSCAD, Xvfb) must be gone with it
    assert _wait_until(lambda: not _marked(mark), 3.0), _marked(mark)
    assert list(tmpdir.iterdir()) == []
    assert _stale_x_locks(since) == []  # Xvfb ended on SIGTERM, cleaning up after itself


def _stale_x_locks(since: float) -> list[str]:
    """X display lock files made since ``since`` whose Xvfb is gone (it removes its own lock
    when it ends on SIGTERM; a killed one leaves it behind)."""
    stale = []
    for lock in Path("/tmp").glob(".X*-lock"):
        try:
            if lock.stat().st_mtime < since:
                continue
            pid = int(lock.read_text().strip())
        except (OSError, ValueError):
            continue
        if not _alive(pid):
            stale.append(lock.name)
    return stale


def _alive(pid: int) -> bool:
    """Whether ``pid`` is a live process (a zombie is not: nobody may ever reap it here)."""
    try:
        stat = Path(f"/proc/{pid}/stat").read_text()
    except OSError:
        return False
    return stat[stat.rindex(")") + 2] != "Z"


def test_real_openscad_run_leaves_no_xvfb_behind(tmp_path, capsys):
    since = time.time() - 1
    out = tmp_path / "g2.scad"
    for _ in range(2):
        assert main(["convert", "goruntu2", "--to", "scad", "--size", "64x40", "-o", str(out), "--render"]) == 0
    assert images.read(out.with_suffix(".png")).shape[:2] == (40, 64)
    assert _stale_x_locks(since) == []


STOPS = {
    signal.SIGTERM: (143, "terminated"),
    signal.SIGINT: (130, "interrupted"),
    signal.SIGHUP: (129, "terminated"),
    signal.SIGKILL: (-9, None),
}


def _hanging_povray(tmp_path: Path) -> tuple[str, Path, Path, dict[str, str]]:
    """A marked run's hanging POV-Ray: the mark, the fake tool, the run's own TMPDIR and the
    environment that puts them in force."""
    mark = uuid.uuid4().hex
    fake = _hanging_tool(tmp_path, "POV-Ray 3.7.0.10")
    tmpdir = tmp_path / "tmp"
    tmpdir.mkdir()
    env = {
        "CSGCHECK_POVRAY": str(fake),
        "CSGCHECK_TOOL_TIMEOUT": "120",
        "CSGCHECK_TEST_MARK": mark,
        "TMPDIR": str(tmpdir),
    }
    return mark, fake, tmpdir, env


@pytest.mark.parametrize("sig", list(STOPS), ids=lambda s: s.name)
def test_stopped_report_leaves_no_worker_tool_or_tracker(tmp_path, sig):
    mark, fake, tmpdir, env = _hanging_povray(tmp_path)
    out = tmp_path / "rep"
    args = ["report", "goruntu1", "goruntu2", "-o", str(out), "--jobs", "2", "--size", SIZE_ARG]
    proc = _csgcheck([*args, "--renderers", "ref,pov"], env)
    try:
        # both workers are inside POV-Ray (each tool: the script and its two sleeps)
        started = _wait_until(lambda: sum(str(fake) in cmd for _, cmd in _marked(mark)) >= 2, 90.0)
        assert started, _marked(mark)
        workers = [p for p, cmd in _marked(mark) if "multiprocessing" in cmd]
        assert len(workers) >= 3  # two workers and the resource tracker
        proc.send_signal(sig)
        _, err = proc.communicate(timeout=30)
    finally:
        if proc.poll() is None:
            proc.kill()
    code, word = STOPS[sig]
    assert proc.returncode == code
    if word is not None:
        assert err.strip().splitlines() == [err.strip()] and word in err and "Traceback" not in err
    assert _wait_until(lambda: not _marked(mark), 10.0), _marked(mark)
    assert list(tmpdir.iterdir()) == []  # each worker removed its tools' temporary folders
    if out.exists():
        assert not [p for p in out.rglob("*") if p.name.endswith(".tmp")]


def test_terminated_compare_ends_its_tool(tmp_path):
    mark, fake, tmpdir, env = _hanging_povray(tmp_path)
    proc = _csgcheck(["compare", "goruntu2", "--size", SIZE_ARG, "--renderers", "ref,pov"], env)
    try:
        assert _wait_until(lambda: any(str(fake) in cmd for _, cmd in _marked(mark)), 60.0)
        proc.send_signal(signal.SIGTERM)
        _, err = proc.communicate(timeout=30)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 143 and err == "csgcheck: terminated (SIGTERM)\n"
    assert _wait_until(lambda: not _marked(mark), 5.0), _marked(mark)
    assert list(tmpdir.iterdir()) == []


# ------------------------------------------------------------------ (9) unique temporary names
WRITER = """
import sys
import numpy as np
from scenes import images
path, seed = sys.argv[1], int(sys.argv[2])
img = np.random.default_rng(seed).integers(0, 256, (100, 160, 3)).astype(np.uint8)  # slow enough to overlap
for _ in range(200):
    images.write(path, img)
"""


def test_two_processes_writing_one_png_never_fail(tmp_path):
    target = tmp_path / "shared.png"
    procs = [
        subprocess.Popen([sys.executable, "-c", WRITER, str(target), str(seed)], cwd=ROOT, stderr=subprocess.PIPE)
        for seed in (40, 200)
    ]
    errors = [p.communicate(timeout=120)[1].decode() for p in procs]
    assert [p.returncode for p in procs] == [0, 0], errors
    img = images.read(target)
    written = [np.random.default_rng(seed).integers(0, 256, (100, 160, 3)).astype(np.uint8) for seed in (40, 200)]
    assert any(np.array_equal(img, w) for w in written)
    assert [p.name for p in tmp_path.iterdir()] == ["shared.png"]  # no temporary file left


def test_threads_writing_one_file_never_fail(tmp_path):
    target = tmp_path / "summary.json"
    failures: list[BaseException] = []

    def write(k: int) -> None:
        try:
            for i in range(100):
                write_atomic(target, json.dumps({"writer": k, "i": i}))
        except BaseException as exc:  # noqa: BLE001 - collected for the assertion
            failures.append(exc)

    threads = [threading.Thread(target=write, args=(k,)) for k in range(4)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert failures == []
    assert json.loads(target.read_text())["i"] == 99
    assert [p.name for p in tmp_path.iterdir()] == ["summary.json"]


def test_atomic_write_keeps_the_usual_permissions_and_cleans_up(tmp_path):
    plain = tmp_path / "plain.png"
    plain.write_bytes(b"x")
    atomic = tmp_path / "atomic.png"
    images.write(atomic, _colourful(4, 3))
    assert atomic.stat().st_mode & 0o777 == plain.stat().st_mode & 0o777
    with pytest.raises(ValueError), images.atomic_output(atomic) as f:
        f.write(b"half a file")
        raise ValueError("interrupted")
    assert images.read(atomic).shape == (3, 4, 3)  # the old file is untouched
    assert sorted(p.name for p in tmp_path.iterdir()) == ["atomic.png", "plain.png"]
