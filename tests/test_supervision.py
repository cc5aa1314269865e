"""Issue 40, "processes left behind": a tool run's whole tree of processes ends with the run, found
by its parentage, not only by the mark in its environment (``csgcheck.harness.renderers.supervisor``):
a user's renderer whose grandchild clears its environment and leaves the session
(``env -i setsid``), and the same renderer with ``csgcheck compare`` killed by SIGKILL; ``csgcheck
import`` killed by SIGKILL while OpenSCAD evaluates the model;
pytest stopped by SIGTERM while the plugin's fixture runs a renderer. Real processes throughout."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
from pathlib import Path

from csgcheck.harness.cli import main
from csgcheck.harness.renderers import process
from tests.conftest import alive, wait_until

ROOT = Path(__file__).resolve().parent.parent

#: A user's renderer that leaves a grandchild behind: ``sleep`` with an empty environment (no run
#: mark) in a session of its own (out of the run's process group), the shell's own pid and its
#: ``$TMPDIR`` (the run's temporary folder) written to STATE; with ``hang``, the renderer then
#: sleeps itself rather than exiting.
ESCAPING = """#!/bin/sh
env -i setsid sleep 1000 </dev/null >/dev/null 2>&1 &
echo "$! $$ $TMPDIR" > "{state}.part" && mv "{state}.part" "{state}"
{rest}
"""


def _kill(*pids: int) -> None:
    """End what a failing test left running (its own processes only)."""
    for pid in pids:
        if alive(pid):
            os.kill(pid, signal.SIGKILL)


def _escaping(folder: Path, hang: bool) -> tuple[Path, Path]:
    """The renderer script of :data:`ESCAPING` and its state file."""
    state, script = folder / "state", folder / "escaping.sh"
    script.write_text(ESCAPING.format(state=state, rest="exec sleep 1000" if hang else "exit 0"))
    script.chmod(0o755)
    return script, state


def _state(state: Path) -> tuple[int, int, Path]:
    grandchild, renderer, tmp = state.read_text().split()
    return int(grandchild), int(renderer), Path(tmp)


def test_a_renderers_grandchild_without_mark_and_session_is_gone_when_compare_returns(tmp_path, capsys):
    script, state = _escaping(tmp_path, hang=False)
    code = main(
        ["compare", "goruntu2", "--size", "32x20", "--renderers", "ref,mine"]
        + ["--renderer", f"mine:linear={script} {{out}}", "--out", str(tmp_path / "page")]
    )
    grandchild, _, tmp = _state(state)
    try:
        assert code == 3, capsys.readouterr()  # the renderer wrote no picture: a failed render
        assert not alive(grandchild)  # no waiting: it was gone before compare returned
        assert not tmp.exists()
    finally:
        _kill(grandchild)


def test_a_grandchild_of_one_concurrent_run_is_not_ended_by_another(tmp_path):
    """Each run supervises its own tree: a run that ends while another's tool (and the tool's own
    child) still works leaves that one alone."""
    script, state = _escaping(tmp_path, hang=True)
    (tmp_path / "a").mkdir()
    (tmp_path / "b").mkdir()
    quick = lambda: process.run(["true"], "tool", "quick", 60.0, str(tmp_path / "b"))  # noqa: E731

    def slow():
        try:
            process.run([str(script)], "tool", "slow", 2.0, str(tmp_path / "a"))
        except process.ToolError as exc:
            return str(exc)

    def quick_after_the_slow_one_started():
        assert wait_until(state.exists, 30.0, step=0.05)
        grandchild, renderer, _ = _state(state)
        for _ in range(3):
            quick()
        return alive(grandchild) and alive(renderer), grandchild, renderer

    (bothalive, grandchild, renderer), failure = process.concurrently([quick_after_the_slow_one_started, slow])
    try:
        assert bothalive  # three other runs came and went meanwhile
        assert "timed out after 2 s" in failure
        assert not alive(grandchild) and not alive(renderer)
    finally:
        _kill(grandchild, renderer)


def _openscad_of(model: Path) -> list[int]:
    """The live OpenSCAD processes working on ``model``."""
    found = []
    for d in Path("/proc").glob("[0-9]*"):
        try:
            if (d / "comm").read_text().strip() == "openscad" and str(model).encode() in (d / "cmdline").read_bytes():
                found.append(int(d.name))
        except OSError:
            continue
    return [pid for pid in found if alive(pid)]


#: A model whose evaluation takes days at constant memory (10^12 turns of a comprehension that
#: keeps nothing; 10^7 take 2.4 s with OpenSCAD 2021.01; a range of more than 10^6 elements is
#: refused with a warning), while its CSG export is asked for.
ENDLESS = "x = [for (i = [0:9999]) for (j = [0:9999]) for (k = [0:9999]) if (i < 0) i];\ncube(1);\n"


def test_openscad_dies_with_a_csgcheck_import_killed_by_sigkill(tmp_path):
    model = tmp_path / "endless.scad"
    model.write_text(ENDLESS)
    proc = subprocess.Popen(
        [sys.executable, "-m", "csgcheck", "import", str(model), "-o", str(tmp_path / "endless.rt")],
        cwd=ROOT,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    found: list[int] = []
    try:
        assert wait_until(lambda: bool(found.extend(_openscad_of(model)) or found), 60.0, step=0.05)
        proc.kill()  # SIGKILL: nothing of csgcheck's runs after it
        proc.wait()
        assert wait_until(lambda: not any(map(alive, found)), 5.0, step=0.05), found
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
        _kill(*found)


def test_a_renderer_and_its_escaped_grandchild_die_with_a_compare_killed_by_sigkill(tmp_path):
    script, state = _escaping(tmp_path, hang=True)
    declaration = f"mine:linear={script} {{out}}"
    proc = subprocess.Popen(
        [sys.executable, "-m", "csgcheck", "compare", "goruntu2", "--size", "32x20", "--renderers", "ref,mine"]
        + ["--renderer", declaration, "--out", str(tmp_path / "page")],
        cwd=ROOT,
        env={**os.environ, "TMPDIR": str(tmp_path)},
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    grandchild = renderer = -1
    try:
        assert wait_until(state.exists, 60.0, step=0.05)
        grandchild, renderer, scratch_folder = _state(state)
        proc.kill()
        proc.wait()
        assert wait_until(lambda: not alive(renderer) and not alive(grandchild), 5.0, step=0.05)
        # the killed run's scratch folder stays, and the next run's first scratch folder sweeps it
        assert scratch_folder.is_dir() and scratch_folder.parent == tmp_path
        sweeping = "from csgcheck.harness.renderers import scratch\nwith scratch.folder('pov'): pass"
        subprocess.run(
            [sys.executable, "-c", sweeping], cwd=ROOT, env={**os.environ, "TMPDIR": str(tmp_path)}, check=True
        )
        assert not scratch_folder.exists()
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
        _kill(grandchild, renderer)


#: A throwaway project's test, its renderer one that hangs after starting a grandchild.
PLUGIN_TEST = """
def test_hangs(csgcheck):
    csgcheck.check("goruntu2", ["slow"], size=(32, 20))


def test_never_reached():
    pass
"""


def test_sigterm_to_pytest_ends_the_fixtures_renderer_and_removes_its_folder(tmp_path):
    project = tmp_path / "their_project"
    project.mkdir()
    script, state = _escaping(tmp_path, hang=True)
    (project / "csgcheck.toml").write_text(f'[renderers.slow]\ncommand = ["{script}", "{{out}}"]\ncolour = "linear"\n')
    (project / "test_theirs.py").write_text(PLUGIN_TEST)
    env = {k: v for k, v in os.environ.items() if not k.startswith("PYTEST_")}
    env["PYTHONPATH"] = os.pathsep.join([str(ROOT), *filter(None, [os.environ.get("PYTHONPATH")])])  # this csgcheck
    env["TMPDIR"] = str(tmp_path)  # the renderer's temporary folder under it, whatever happens
    proc = subprocess.Popen(
        [sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider", "-o", "addopts=", "--rootdir", str(project)],
        cwd=project,
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
        env=env,
    )
    grandchild = renderer = -1
    try:
        assert wait_until(state.exists, 120.0, step=0.05)
        grandchild, renderer, tmp = _state(state)
        assert tmp.is_dir() and alive(renderer)
        proc.send_signal(signal.SIGTERM)
        out = proc.communicate(timeout=60)[0]
        assert not alive(renderer) and not alive(grandchild), out
        assert not tmp.exists(), out
        assert proc.returncode == 143, out  # as the CLI: 128 + SIGTERM, the session stopped
        assert "terminated (SIGTERM)" in out and "1 passed" not in out, out
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.communicate()
        _kill(grandchild, renderer)


def test_a_tool_that_cannot_start_or_dies_by_a_signal_is_reported_as_before(tmp_path):
    """Supervised, a command that cannot be executed is still the ToolMissingError it was, and a
    tool killed by a signal still has that signal's negative exit code (``subprocess``'s)."""
    missing = tmp_path / "nosuch"
    try:
        process.run([str(missing)], "tool", "scene", 10.0, str(tmp_path))
    except process.ToolMissingError as exc:
        assert f"cannot run {missing} (No such file or directory)" in str(exc)
    else:
        raise AssertionError("no ToolMissingError")
    proc, _ = process.run(["sh", "-c", "echo out; kill -USR1 $$"], "tool", "scene", 10.0, str(tmp_path))
    assert proc.returncode == -signal.SIGUSR1 and proc.stdout == "out\n"
    proc, _ = process.run(["sh", "-c", "exit 7"], "tool", "scene", 10.0, str(tmp_path))
    assert proc.returncode == 7
