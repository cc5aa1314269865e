"""Running outside programs (POV-Ray, OpenSCAD, a user's renderer) from Python: timeouts,
and every failure raised as a ToolError naming the tool, the scene and its stderr tail. The
renderer modules beside this one build the command lines and check the outputs; no other
module of the project starts a process.

Each tool runs in a process group of its own (a new session), and the whole group is
ended when the run times out or is interrupted (KeyboardInterrupt, or the CLI's SIGTERM
handler), so that neither the tool nor anything it started (``xvfb-run``'s Xvfb, a child a
tool forked) outlives the run. Every output is checked (format, bit depth, size, and for
OpenSCAD's preview that it is not blank) before anyone reads its pixels.
"""

from __future__ import annotations

import contextlib
import os
import re
import shutil
import signal
import subprocess
import tempfile
import threading
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

#: Debian packages that provide each tool.
PACKAGES = {"povray": "povray", "openscad": "openscad", "xvfb-run": "xvfb (and xauth)"}
#: Seconds before a tool run is abandoned (``$CSGCHECK_TOOL_TIMEOUT`` overrides).
DEFAULT_TIMEOUT = float(os.environ.get("CSGCHECK_TOOL_TIMEOUT", "300"))
#: Seconds a tool's process group gets between SIGTERM and SIGKILL.
KILL_GRACE = 1.0
#: Longest wait for a tool without going back to Python: a signal that reached another
#: thread (PoCL's) is acted on within this time, not at the end of the run.
POLL_SECONDS = 0.25


class ToolError(RuntimeError):
    """A tool failed: ``tool``, ``scene`` and the tail of its stderr."""

    def __init__(self, tool: str, scene: str, message: str, stderr: str = ""):
        self.tool, self.scene, self.stderr = tool, scene, stderr
        tail = "\n".join(stderr.strip().splitlines()[-8:])
        super().__init__(f"{tool} failed on {scene}: {message}" + (f"\n{tail}" if tail else ""))


class ToolMissingError(ToolError):
    """The tool is not installed: the message names the Debian package."""


@dataclass
class ToolRun:
    """A finished tool run: its output image and timings."""

    image: np.ndarray
    wall_seconds: float
    trace_seconds: float | None
    stderr: str
    command: list[str]


def find(tool: str) -> str:
    """Absolute path of ``tool`` (``$CSGCHECK_POVRAY`` / ``$CSGCHECK_OPENSCAD`` override)."""
    override = os.environ.get(f"CSGCHECK_{tool.upper().replace('-', '_')}")
    path = override or shutil.which(tool)
    if not path:
        raise ToolMissingError(tool, "-", f"'{tool}' is not installed; install the Debian package {PACKAGES[tool]}")
    return path


def _group_alive(pgid: int) -> bool:
    """Whether a process other than a zombie is left in process group ``pgid``.

    Zombies are left out (read from ``/proc`` where there is one): a container's init
    may never reap the orphans, and they hold nothing.
    """
    try:
        os.killpg(pgid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # pragma: no cover - a member changed its credentials
        return True
    if not Path("/proc/self/stat").is_file():  # pragma: no cover - not Linux
        return True
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            text = stat.read_text()
        except OSError:  # it has just gone
            continue
        state, _, group = text[text.rindex(")") + 2 :].split()[:3]
        if state != "Z" and int(group) == pgid:
            return True
    return False


def _signal_group(pgid: int, sig: signal.Signals) -> None:
    with contextlib.suppress(ProcessLookupError, PermissionError):
        os.killpg(pgid, sig)


def end_group(proc: subprocess.Popen, grace: float = KILL_GRACE) -> None:
    """End ``proc`` and every process of its group: SIGTERM, then SIGKILL after ``grace``
    seconds for what is left; ``proc`` is reaped.

    ``proc`` must have been started with ``start_new_session=True`` (its pid is its group's id).
    An interruption while waiting still sends the SIGKILL.
    """
    pgid = proc.pid
    _signal_group(pgid, signal.SIGTERM)
    try:
        deadline = time.monotonic() + grace
        while time.monotonic() < deadline:
            if proc.poll() is not None and not _group_alive(pgid):
                return
            time.sleep(0.02)
    finally:
        if proc.poll() is None or _group_alive(pgid):
            _signal_group(pgid, signal.SIGKILL)
            proc.wait()


def _tool_env(tmp: str) -> dict[str, str]:
    """The tool's environment: temporary files (``xvfb-run``'s auth folder among them) go into
    the run's own temporary folder, which is removed even when the tool is killed."""
    return {**os.environ, "TMPDIR": tmp}


class _StartGuard:
    """While a thread starts a tool, a stop signal's exception is held back until the tool's
    process group is known and can be ended: raised inside ``Popen()`` it would leave the
    tool running with nobody to end it."""

    def __init__(self):
        self.thread: int | None = None
        self.pending: BaseException | None = None

    def enter(self) -> None:
        self.thread, self.pending = threading.get_ident(), None

    def leave(self) -> None:
        """Stop holding back; raise what was held back, if anything."""
        pending, self.thread, self.pending = self.pending, None, None
        if pending is not None:
            raise pending


_START = _StartGuard()


def hold_back(exc: BaseException) -> bool:
    """For signal handlers: True when ``exc`` (KeyboardInterrupt, a termination) should not be
    raised now because this thread is starting a tool; it is raised as soon as the tool can be
    ended. False: raise it now."""
    if _START.thread == threading.get_ident():
        _START.pending = _START.pending or exc
        return True
    return False


def _start(cmd: list[str], tool: str, scene: str, cwd: str, workdir: str | None = None) -> subprocess.Popen:
    """``cmd`` started in a session of its own, stop signals held back (see :func:`hold_back`);
    the caller must call ``_START.leave()`` inside the block that ends the process group.
    ``cwd`` is the run's temporary folder (``$TMPDIR``); ``workdir`` the folder it runs in, when
    not that one (a user's renderer runs in its configuration's folder)."""
    _START.enter()
    try:
        return subprocess.Popen(
            cmd,
            stdin=subprocess.DEVNULL,
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
            errors="replace",
            cwd=workdir or cwd,
            env=_tool_env(cwd),
            start_new_session=True,
        )
    except OSError as exc:
        _START.leave()  # a stop held back goes first
        hint = f"; install the Debian package {PACKAGES[tool]}" if tool in PACKAGES else ""
        raise ToolMissingError(tool, scene, f"cannot run {cmd[0]} ({exc.strerror}){hint}") from None
    except BaseException:
        _START.thread = None
        raise


def run(
    cmd: list[str], tool: str, scene: str, timeout: float, cwd: str, workdir: str | None = None
) -> tuple[subprocess.CompletedProcess, float]:
    """Run ``cmd`` in ``cwd`` (its temporary folder, also ``$TMPDIR``; ``workdir`` the folder it
    runs in when another) in its own session; a ToolError when it cannot start or times out.

    Whatever way the run ends (finished, timed out, interrupted), no process of its group
    is left behind.
    """
    t0 = time.perf_counter()
    proc = _start(cmd, tool, scene, cwd, workdir)
    try:
        _START.leave()
        stdout, stderr = _communicate(proc, timeout)
    except subprocess.TimeoutExpired:
        end_group(proc)
        stdout, stderr = _leftover_output(proc)
        raise ToolError(tool, scene, f"timed out after {timeout:g} s", stderr) from None
    except BaseException:  # KeyboardInterrupt, the CLI's Terminated: end the tool, then go on
        end_group(proc)
        raise
    if _group_alive(proc.pid):  # the tool has finished; what it started may still be ending
        end_group(proc)  # (xvfb-run does not wait for its Xvfb, which removes its lock file)
    return subprocess.CompletedProcess(cmd, proc.returncode, stdout, stderr), time.perf_counter() - t0


def _communicate(proc: subprocess.Popen, timeout: float) -> tuple[str, str]:
    """``proc.communicate(timeout=timeout)`` in slices of :data:`POLL_SECONDS` (no output is
    lost between them), so that Python handles pending signals while it waits."""
    deadline = time.monotonic() + timeout
    while True:
        left = deadline - time.monotonic()
        try:
            return proc.communicate(timeout=max(0.0, min(POLL_SECONDS, left)))
        except subprocess.TimeoutExpired:
            if left <= POLL_SECONDS:
                raise


def _leftover_output(proc: subprocess.Popen) -> tuple[str, str]:
    """What a killed tool wrote before it was killed (empty if a pipe stays open)."""
    try:
        return proc.communicate(timeout=KILL_GRACE)
    except subprocess.TimeoutExpired:  # a process outside the group holds the pipe
        for pipe in (proc.stdout, proc.stderr):
            if pipe is not None:
                pipe.close()
        return "", ""


def check_size(tool: str, scene: str, width: int, height: int, size: tuple[int, int] | None, stderr: str) -> None:
    """A ToolError unless an output of ``width`` x ``height`` is of ``size`` (None: any)."""
    if size is not None and (width, height) != tuple(size):
        raise ToolError(tool, scene, f"output is {width}x{height}, expected {size[0]}x{size[1]}", stderr)


def version(tool: str, label: str, pattern: str) -> str:
    """``label`` and the version ``pattern`` finds in ``tool --version`` (or why there is none)."""
    try:
        exe = find(tool)
    except ToolMissingError:
        return f"{label} missing"
    with tempfile.TemporaryDirectory(prefix="csgcheck-version-") as tmp:
        try:
            proc, _ = run([exe, "--version"], tool, "--version", min(10.0, DEFAULT_TIMEOUT), tmp)
        except ToolError:
            return f"{label} (did not answer --version)"
    m = re.search(pattern, proc.stdout + proc.stderr)
    return f"{label} {m.group(1)}" if m else f"{label} (unknown version)"
