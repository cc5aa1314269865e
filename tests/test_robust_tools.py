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
import re
import signal
import subprocess
import sys
import tempfile
import threading
import time
import uuid
from pathlib import Path

import numpy as np
import pytest

from csgcheck.harness.cli import main
from csgcheck.harness.renderers import openscad, process
from csgcheck.harness.report.pages import EXIT_NOT_CHECKED, write_atomic
from csgcheck.scenes import images
from tests.conftest import alive, wait_until

from .contract import DASHBOARD, apart_from_dashboard
from .strategies import png_declaring

ROOT = Path(__file__).resolve().parent.parent
SIZE = (32, 20)
SIZE_ARG = f"{SIZE[0]}x{SIZE[1]}"


# ------------------------------------------------------------------ helpers
def _colourful(width: int, height: int, dtype=np.uint8) -> np.ndarray:
    """A picture with many colours (so never 'blank')."""
    top = np.iinfo(dtype).max
    return np.random.default_rng(1).integers(0, top, (height, width, 3), endpoint=True).astype(dtype)


def _fake_tool(folder: Path, name: str, payload: bytes, target: str) -> Path:
    """A tool that copies ``payload`` to its outputs and exits 0: ``target`` is how the
    script names them (``"$2"`` for OpenSCAD's ``-o FILE``; for POV-Ray :data:`POV_NAMES`)."""
    data = folder / f"{name}.payload"
    data.write_bytes(payload)
    script = folder / f"{name}.sh"
    script.write_text(f'#!/bin/sh\nfor f in {target}; do cp "{data}" "$f"; done\nexit 0\n')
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


def _parent(pid: int) -> int | None:
    """The parent of process ``pid`` (proc(5), ``stat`` field 4), None once it is gone."""
    try:
        stat = Path(f"/proc/{pid}/stat").read_text()
    except OSError:
        return None
    return int(stat.rsplit(")", 1)[1].split()[1])


def _csgcheck(args: list[str], env: dict[str, str], **kw) -> subprocess.Popen:
    """``csgcheck ARGS`` started with SIGHUP and SIGINT at their default dispositions, whatever
    this test run's are: a run that inherits one ignored (the suite under ``nohup``, as this
    project's own fresh-clone CI runs were started, or as a shell's background job, which
    ignores SIGINT) rightly keeps ignoring it (``cli.stop_signals_unwind``), and the SIGHUP
    stop test then waited 90 s for nothing."""
    previous = {sig: signal.signal(sig, signal.SIG_DFL) for sig in (signal.SIGHUP, signal.SIGINT)}
    try:
        return subprocess.Popen(
            [sys.executable, "-m", "csgcheck", *args],
            cwd=ROOT,
            env={**os.environ, **env},
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
            **kw,
        )
    finally:
        for sig, handler in previous.items():
            signal.signal(sig, handler)


# ------------------------------------------------------------------ (3) outputs checked
#: What POV-Ray writes for ``+Oout.png``: ``out.png``, or one file a frame (``out1.png``,
#: ``out2.png``: the adapter renders the ID pass and the shaded picture as two frames).
POV_NAMES = "out.png out1.png out2.png"
POV_OUTPUTS = {
    "8-bit PNG": (images.encode(_colourful(*SIZE)), "3 channel(s) of 8 bits, expected 16-bit RGB"),
    "wrong size": (images.encode(_colourful(20, 20, np.uint16)), f"output is 20x20, expected {SIZE_ARG}"),
    "truncated": (images.encode(_colourful(*SIZE, np.uint16))[:500], "unreadable output"),
    "garbage": (b"Segmentation fault (core dumped)\n" * 8, "unreadable output"),
    # a picture declaring 30000 x 30000 in a few kilobytes: refused from its header, undecoded
    "bomb": (png_declaring(30000, 30000), "unreadable output (refused by the decompression-bomb check of Pillow"),
    "large": (png_declaring(12000, 12000), "output is 12000x12000, expected"),
}
SCAD_OUTPUTS = {
    "garbage": (b"this is not a PNG file\n" * 8, "unreadable output"),
    "truncated": (images.encode(_colourful(*SIZE))[:900], "unreadable output"),
    "wrong size": (images.encode(_colourful(20, 20)), f"output is 20x20, expected {SIZE_ARG}"),
    "16-bit": (images.encode(_colourful(*SIZE, np.uint16)), "3 channel(s) of 16 bits; expected 8-bit RGB"),
    "bomb": (png_declaring(30000, 30000), "unreadable output (refused by the decompression-bomb check of Pillow"),
    # within Pillow's limit, the size is checked before the pixels are decoded
    "large": (png_declaring(12000, 12000), "output is 12000x12000, expected"),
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
    code, data, out = _compare_with_fake(tmp_path, monkeypatch, capsys, "povray", payload, POV_NAMES)
    assert code == 3
    assert message in data["failures"]["pov"]
    assert "pov" not in data["classification"] and data["shading"] == {}  # nothing compared with it
    assert "mesh" in data["classification"]  # the others still ran
    page = (out / "index.html").read_text()
    assert "Renderers that failed" in page and message in page


def test_povray_writing_no_picture_is_a_renderer_failure_naming_it(tmp_path, monkeypatch, capsys):
    code, data, _ = _compare_with_fake(tmp_path, monkeypatch, capsys, "povray", b"", "/dev/null")
    assert code == 3
    assert "exit code 0, no out1.png or out2.png written" in data["failures"]["pov"]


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
    assert not out.with_name(out.name + ".png").exists()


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
    assert wait_until(lambda: not _marked(mark), 3.0), _marked(mark)
    assert list(tmpdir.iterdir()) == []
    assert _stale_x_locks(since) == []  # Xvfb ended on SIGTERM, cleaning up after itself


def _script(folder: Path, name: str, body: str) -> str:
    script = folder / f"{name}.sh"
    script.write_text("#!/bin/sh\n" + body)
    script.chmod(0o755)
    return str(script)


def test_a_child_that_leaves_the_group_is_ended_and_cannot_hold_the_run(tmp_path, monkeypatch):
    """A tool whose child calls ``setsid`` (out of reach of the process group) and keeps the
    tool's stdout and stderr open: the finished run returns at once, not at its timeout, and
    the child is ended with the tool's tree by the run's supervisor (a subreaper of its own,
    renderers/supervisor.py), the run's mark the second net."""
    mark = uuid.uuid4().hex
    monkeypatch.setenv("CSGCHECK_TEST_MARK", mark)
    before = set(_zombie_children())  # other tests' orphans may have been reaped by nobody
    tool = _script(tmp_path, "daemonising", "setsid sleep 300 &\necho done\nexit 0\n")
    t0 = time.monotonic()
    proc, _ = process.run([tool], "tool", "scene", 60.0, str(tmp_path))
    assert time.monotonic() - t0 < 10 and proc.returncode == 0 and proc.stdout == "done\n"
    assert wait_until(lambda: not _marked(mark), 3.0), _marked(mark)
    # the orphan was this process's child once its parent had gone, and it has been reaped
    # (only sleeps are counted: a helper process of an earlier test, a Dask watchdog, may end
    # and wait for its reaping meanwhile: seen once in a run of this file with -n 2)
    assert process.become_subreaper()
    assert {z for z in _zombie_children() if z.endswith("(sleep)")} <= before


def _zombie_children() -> list[str]:
    """This process's children that have ended and not been reaped (``pid (name)``)."""
    found = []
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            text = stat.read_text()
        except OSError:
            continue
        state, ppid = text[text.rindex(")") + 2 :].split()[:2]
        if state == "Z" and int(ppid) == os.getpid():
            found.append(text[: text.rindex(")") + 1])
    return found


def test_an_orphan_that_ends_during_the_run_is_reaped(tmp_path):
    """A tool's grandchild orphaned (its parent ended) becomes csgcheck's child through the
    subreaper; when it ends before the tool, it is reaped with the run, not left a zombie
    (a fuzz run of thousands of scenes would pile them up)."""
    process.become_subreaper()
    before = set(_zombie_children())
    tool = _script(tmp_path, "orphaning", "( sleep 0.3 & )\nsleep 1\nexit 0\n")
    proc, _ = process.run([tool], "tool", "scene", 60.0, str(tmp_path))
    assert proc.returncode == 0
    assert set(_zombie_children()) <= before


def test_a_flood_of_output_is_read_back_by_its_ends_only(tmp_path):
    """A tool that prints 50 MB: only the first and last OUTPUT_KEEP bytes come back."""
    tool = _script(tmp_path, "chatty", "echo first; head -c 50000000 /dev/zero | tr '\\0' x; echo; echo last >&1\n")
    proc, _ = process.run([tool], "tool", "scene", 60.0, str(tmp_path))
    assert proc.returncode == 0
    assert proc.stdout.startswith("first\n") and proc.stdout.endswith("last\n")
    assert len(proc.stdout) < 2 * process.OUTPUT_KEEP + 100 and "bytes left out" in proc.stdout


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
        if not alive(pid):
            stale.append(lock.name)
    return stale


def test_real_openscad_run_leaves_no_xvfb_behind(tmp_path, capsys):
    since = time.time() - 1
    out = tmp_path / "g2.scad"
    for _ in range(2):
        assert main(["convert", "goruntu2", "--to", "scad", "--size", "64x40", "-o", str(out), "--render"]) == 0
    assert images.read(out.with_name(out.name + ".png")).shape[:2] == (40, 64)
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


def _stop_when(proc: subprocess.Popen, under_way, sig: signal.Signals, timeout: float) -> str:
    """Once ``under_way()`` has returned (it asserts the run has got where it should be),
    send ``sig`` to the run and return its stderr, less the Dask engine's line that gives its
    dashboard's address (asserted to be there and served); a run left over is killed."""
    try:
        under_way()
        proc.send_signal(sig)
        err = proc.communicate(timeout=timeout)[1]
        dashboard, rest = apart_from_dashboard(err)
        assert len(dashboard) == 1 and dashboard[0].startswith(f"{DASHBOARD}http://"), err
        return rest
    finally:
        if proc.poll() is None:
            proc.kill()


@pytest.mark.parametrize("sig", list(STOPS), ids=lambda s: s.name)
def test_stopped_report_leaves_no_worker_tool_or_tracker(tmp_path, sig):
    mark, fake, tmpdir, env = _hanging_povray(tmp_path)
    out = tmp_path / "rep"
    # three scenes on two workers: one waits in the pool when the stop comes (on e86e542 the
    # pool's manager thread then printed an InvalidStateError traceback)
    args = ["report", "goruntu1", "goruntu2", "goruntu3", "-o", str(out), "--jobs", "2", "--size", SIZE_ARG]
    proc = _csgcheck([*args, "--renderers", "ref,pov"], env)

    def under_way() -> None:
        # both workers are inside POV-Ray (each tool: the script and its two sleeps; a worker
        # runs POV-Ray's two passes at once, so the tools' parents are counted, not the tools):
        # past their kernel builds, which a stop cannot break off
        def workers_in_povray() -> int:
            return len({_parent(pid) for pid, cmd in _marked(mark) if str(fake) in cmd})

        started = wait_until(lambda: workers_in_povray() >= 2, 90.0)
        assert started, _marked(mark)
        workers = [p for p, cmd in _marked(mark) if "multiprocessing" in cmd]
        assert len(workers) >= 2  # the two Dask workers (and the resource tracker)

    # a stop takes seconds; on a machine busy with other work, closing the cluster took over 30
    err = _stop_when(proc, under_way, sig, 90)
    code, word = STOPS[sig]
    assert proc.returncode == code
    if word is not None:
        assert err.strip().splitlines() == [err.strip()] and word in err and "Traceback" not in err
    assert wait_until(lambda: not _marked(mark), 10.0), _marked(mark)
    assert list(tmpdir.iterdir()) == []  # each worker removed its tools' temporary folders
    if out.exists():
        assert not [p for p in out.rglob("*") if p.name.endswith(".tmp")]


def test_a_run_started_with_sighup_ignored_keeps_ignoring_it(tmp_path):
    """Under ``nohup`` a hang-up is not a stop (``cli.stop_signals_unwind`` keeps an ignored
    signal ignored): the compare finishes as if nothing had come."""
    previous = signal.signal(signal.SIGHUP, signal.SIG_IGN)
    try:
        proc = subprocess.Popen(
            [sys.executable, "-m", "csgcheck", "compare", "goruntu2", "--size", SIZE_ARG, "--renderers", "ref"],
            cwd=ROOT,
            env={**os.environ, "TMPDIR": str(tmp_path)},
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
        )
    finally:
        signal.signal(signal.SIGHUP, previous)
    try:
        time.sleep(1.5)
        proc.send_signal(signal.SIGHUP)
        out, err = proc.communicate(timeout=120)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == EXIT_NOT_CHECKED, err  # the reference alone compares nothing: exit 4
    assert "hung up" not in err and "terminated" not in err and "goruntu2" in out


def test_terminated_compare_ends_its_tool(tmp_path):
    mark, fake, tmpdir, env = _hanging_povray(tmp_path)
    proc = _csgcheck(["compare", "goruntu2", "--size", SIZE_ARG, "--renderers", "ref,pov"], env)
    try:
        assert wait_until(lambda: any(str(fake) in cmd for _, cmd in _marked(mark)), 60.0)
        proc.send_signal(signal.SIGTERM)
        _, err = proc.communicate(timeout=30)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 143 and err == "csgcheck: terminated (SIGTERM)\n"
    assert wait_until(lambda: not _marked(mark), 5.0), _marked(mark)
    assert list(tmpdir.iterdir()) == []


def test_a_compare_stopped_at_any_moment_never_crashes(tmp_path):
    """SIGTERM at moments spread over a compare's start (imports, the OpenCL platform, the
    kernel's build and first launch): exit code 143, or 4 (done first: the reference alone
    is not checked), or killed by the
    signal (still importing, before its handler), never the C++ runtime's abort (134), which
    2 of 5 such stops gave before the CLI ended with os._exit."""
    codes = []
    for delay in (0.9, 1.1, 1.3, 1.5, 1.7, 1.9):
        proc = _csgcheck(["compare", "goruntu2", "--size", SIZE_ARG, "--renderers", "ref"], {"TMPDIR": str(tmp_path)})
        time.sleep(delay)
        proc.send_signal(signal.SIGTERM)
        proc.communicate(timeout=60)
        codes.append(proc.returncode)
    assert set(codes) <= {EXIT_NOT_CHECKED, 143, -signal.SIGTERM}, codes


def _hang_in(folder: Path, fake: Path):
    """A call that runs the hanging tool ``fake`` in a folder of its own under ``folder``."""

    def call() -> None:
        run_dir = Path(tempfile.mkdtemp(dir=folder))
        process.run([str(fake)], "povray", "scene", 120.0, str(run_dir))

    return call


def test_concurrent_calls_give_results_in_order_and_the_first_error_after_all_end():
    ended = []

    def slow(value: int, seconds: float):
        def call():
            time.sleep(seconds)
            ended.append(value)
            if value == 2:
                raise ValueError("two")
            return value

        return call

    assert process.concurrently([slow(1, 0.2), slow(3, 0.0), slow(4, 0.1)]) == [1, 3, 4]
    ended.clear()
    with pytest.raises(ValueError, match="two"):
        process.concurrently([slow(1, 0.0), slow(2, 0.0), slow(5, 0.3)])
    assert sorted(ended) == [1, 2, 5]  # the slow third had ended before the error came


@pytest.mark.parametrize("stop", [KeyboardInterrupt, ValueError], ids=["Ctrl-C", "an error"])
def test_a_stop_of_the_caller_ends_the_tools_of_its_concurrent_calls(tmp_path, monkeypatch, stop):
    """Ctrl-C in the calling thread, or an exception of its own call, ends the tools the other
    threads run (each within process.POLL_SECONDS) before it is raised."""
    mark, fake, _, _ = _hanging_povray(tmp_path)
    monkeypatch.setenv("CSGCHECK_TEST_MARK", mark)

    def stop_once_both_run() -> None:
        assert wait_until(lambda: sum(str(fake) in cmd for _, cmd in _marked(mark)) >= 2, 60.0), _marked(mark)
        raise stop()

    t0 = time.monotonic()
    with pytest.raises(stop):
        process.concurrently([stop_once_both_run, _hang_in(tmp_path, fake), _hang_in(tmp_path, fake)])
    assert not _marked(mark)  # both tools and their children were ended before it was raised
    assert time.monotonic() - t0 < 60.0  # not at their timeout (120 s)


# ------------------------------------------------------------------ (9) unique temporary names
WRITER = """
import sys
import numpy as np
from csgcheck.scenes import images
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


def test_an_empty_csg_result_is_a_picture_of_nothing_for_every_renderer():
    """Issue 23: a valid scene whose CSG is empty (here a sphere minus a larger one around
    it, with no lamp: nothing at all to mesh) crashed the mesh renderer ("index -1 is out of
    bounds for axis 0 with size 0", exit 3); it is a picture of nothing, as for the others."""
    from csgcheck.harness.judge.compare import compare
    from csgcheck.scenes.model import CsgLine, Sphere
    from csgcheck.scenes.request import RenderRequest
    from tests.strategies import simple_scene

    inner = Sphere((0.0, 0.0, 0.0), 50.0, "M", "A")
    outer = Sphere((0.0, 0.0, 0.0), 80.0, "M", "B")
    scene = simple_scene([inner, outer], csg=[CsgLine("A", "P", "B", "P", "-", "C")], size=(48, 30))
    cmp = compare(scene, RenderRequest(), ["ref", "mesh", "pov", "scad"])
    assert cmp.failures == {}
    assert (cmp.ref.ids == -1).all()
    for name in ("mesh", "pov", "scad"):
        assert (cmp.render(name).ids == -1).all(), name
    assert cmp.unexplained == []


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM], ids=lambda s: s.name)
def test_a_stopped_fuzz_run_is_one_line_and_leaves_no_worker(tmp_path, sig):
    """Issue 23: a fuzz run stopped while its Dask workers render printed Dask's warnings of
    cancelled tasks and killed workers (and, before, CommClosedError tracebacks)."""
    mark = uuid.uuid4().hex
    proc = _csgcheck(
        ["fuzz", "--count", "200", "--seed", "5", "--workers", "2", "-o", str(tmp_path / "f")],
        {"CSGCHECK_TEST_MARK": mark},
    )

    def under_way() -> None:
        workers = lambda: [p for p, cmd in _marked(mark) if "multiprocessing" in cmd]  # noqa: E731
        assert wait_until(lambda: len(workers()) >= 2, 90.0), _marked(mark)
        log = tmp_path / "f" / "scenes.jsonl"
        assert wait_until(lambda: log.is_file() and log.stat().st_size > 0, 120.0)  # scenes under way

    err = _stop_when(proc, under_way, sig, 60)
    code, word = STOPS[sig]
    # the run's progress lines are its log (a scene that finished before the stop), not the stop's
    stop = [line for line in err.strip().splitlines() if not re.match(r"fuzz: \d+/200 scenes, ", line)]
    assert proc.returncode == code and len(stop) == 1 and word in stop[0], err
    assert wait_until(lambda: not _marked(mark), 15.0), _marked(mark)


def test_pictures_are_read_by_libraries_exactly_whatever_their_filters_and_depth(tmp_path):
    """Issue 23: the project's own PNG decoder took 52.5 s for a Paeth-filtered 640x400 PNG.
    Reading is now Pillow's header and libpng's pixels: a PNG Pillow writes with every filter
    (Paeth among them) and interlaced, and the 16-bit RGB csgcheck writes, read back exactly."""
    from PIL import Image

    rng = np.random.default_rng(3)
    smooth = np.cumsum(rng.integers(0, 3, (400, 640, 3)), axis=1).astype(np.uint8)  # Paeth-friendly
    for options in ({"optimize": True}, {"interlace": 1}):
        path = tmp_path / f"pillow-{len(options)}-{next(iter(options))}.png"
        Image.fromarray(smooth).save(path, **options)
        assert np.array_equal(images.read(path), smooth)
    deep = rng.integers(0, 65536, (40, 64, 3)).astype(np.uint16)
    images.write(tmp_path / "deep.png", deep)
    back = images.read(tmp_path / "deep.png", (64, 40))
    assert back.dtype == np.uint16 and np.array_equal(back, deep)
    with pytest.raises(images.SizeMismatchError, match="the picture is 64x40, expected 32x20"):
        images.read(tmp_path / "deep.png", (32, 20))
