"""Running outside programs (POV-Ray, OpenSCAD, a user's renderer) from Python: timeouts,
and every failure raised as a ToolError naming the tool, the scene and its stderr tail. The
renderer modules beside this one build the command lines and check the outputs; no other
module of the project starts a process.

Each tool runs under a supervisor of its own (:mod:`csgcheck.harness.renderers.supervisor`,
a small Python process started from the thread that waits for the run), in a session of its
own: the supervisor is a child subreaper (``PR_SET_CHILD_SUBREAPER``, prctl(2)), so whatever
the tool starts stays below it, found by parentage even after it cleared its environment and
left the session (``env -i setsid``); it ends that tree when the tool ends or when the run
ends it (timeout, Ctrl-C, the CLI's SIGTERM handler: SIGTERM to the session's group, which
reaches the tool and the supervisor), and dies with csgcheck (``PR_SET_PDEATHSIG``), SIGKILL
of csgcheck included, when no cleanup of csgcheck's can run. So neither the tool nor
anything it started (``xvfb-run``'s Xvfb, a daemon a tool forked) outlives the run.

Two nets stay under it: every tool run carries a mark in its environment (:data:`RUN_MARK`,
inherited by what does not clear it), and what still carries it when the run ends is ended
(:func:`end_strays`); and csgcheck itself is a child subreaper too, so that the tree of a
supervisor killed by someone else's SIGKILL comes to csgcheck, to be ended by its mark and
reaped, not left to an init that may never reap it.

A tool's stdout and stderr go to files in its temporary folder, not to pipes: a child that
keeps them open cannot hold a finished run, and only their first and last kilobytes are read
back (:data:`OUTPUT_KEEP`), however much a tool writes. Every output is checked (format, bit
depth, size, and for OpenSCAD's preview that it is not blank) before anyone reads its pixels.
"""

from __future__ import annotations

import contextlib
import ctypes
import functools
import math
import os
import re
import shutil
import signal
import subprocess
import sys
import tempfile
import threading
import time
import uuid
from collections.abc import Callable, Sequence
from concurrent.futures import ThreadPoolExecutor, wait
from dataclasses import dataclass
from pathlib import Path
from typing import TypeVar

import numpy as np

from csgcheck.harness.renderers import scratch, supervisor
from csgcheck.scenes.errors import SettingError, shown_setting

T = TypeVar("T")

#: Debian packages that provide each tool.
PACKAGES = {"povray": "povray", "openscad": "openscad", "xvfb-run": "xvfb (and xauth)"}
#: Seconds before a tool run is abandoned (``$CSGCHECK_TOOL_TIMEOUT`` overrides it:
#: :func:`default_timeout`).
DEFAULT_TIMEOUT = 300.0
#: Longest ``$CSGCHECK_TOOL_TIMEOUT`` accepted (a day).
MAX_TIMEOUT = 86400.0
#: The environment variable every tool run carries, with a value of its own: what a tool
#: starts inherits it, so its strays are found even outside its process group.
RUN_MARK = "CSGCHECK_TOOL_RUN"
#: Bytes of a tool's stdout and of its stderr read back: this many from its start and as many
#: from its end (the statistics and errors a tool prints come last).
OUTPUT_KEEP = 64 << 10
#: Seconds a tool's process group gets between SIGTERM and SIGKILL.
KILL_GRACE = 1.0
#: Seconds a tool's supervisor is given, past its own :data:`supervisor.GRACE`, to end the
#: tool's tree and exit once asked to, before csgcheck kills that tree itself.
SUPERVISOR_SLACK = 2.0
#: The supervisor's program, run by path with ``python -I -S`` (standard library only).
SUPERVISOR = Path(supervisor.__file__).resolve()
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


def default_timeout() -> float:
    """The tools' timeout in seconds: ``$CSGCHECK_TOOL_TIMEOUT`` if set (a finite number of
    seconds above 0, at most :data:`MAX_TIMEOUT`), else :data:`DEFAULT_TIMEOUT`.

    Raises SettingError for any other value (``abc``, ``nan``, ``-5``)."""
    text = os.environ.get("CSGCHECK_TOOL_TIMEOUT")
    if text is None or not text.strip():
        return DEFAULT_TIMEOUT
    try:
        value = float(text) if text.strip().isascii() else math.nan
    except ValueError:
        value = math.nan
    if not (math.isfinite(value) and 0 < value <= MAX_TIMEOUT):
        raise SettingError(
            f"{shown_setting('CSGCHECK_TOOL_TIMEOUT', text)}: expected seconds, a number above 0 and at most "
            f"{MAX_TIMEOUT:g}"
        )
    return value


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
    return any(state != "Z" and group == pgid for _, state, group in _processes())


def _processes():
    """``(pid, state, process group)`` of every process in ``/proc`` (proc(5), ``stat``),
    zombies too; one that has just gone is left out."""
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            text = stat.read_text()
        except OSError:
            continue
        state, _, group = text[text.rindex(")") + 2 :].split()[:3]
        yield int(stat.parent.name), state, int(group)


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


def _tool_env(tmp: str, mark: str) -> dict[str, str]:
    """The tool's environment: temporary files (``xvfb-run``'s auth folder among them) go into
    the run's own temporary folder, which is removed even when the tool is killed; the run's
    :data:`RUN_MARK`."""
    return {**os.environ, "TMPDIR": tmp, RUN_MARK: mark}


#: PR_SET_CHILD_SUBREAPER of <linux/prctl.h>.
_PR_SET_CHILD_SUBREAPER = 36


@functools.cache
def become_subreaper() -> bool:
    """Make this process a child subreaper (prctl(2) ``PR_SET_CHILD_SUBREAPER``): an orphan
    among its descendants becomes its child, not init's, and is reaped by :func:`end_strays`.
    Once per process (the setting is not inherited across fork); False where it is not
    available (not Linux)."""
    try:
        libc = ctypes.CDLL(None, use_errno=True)
        return libc.prctl(_PR_SET_CHILD_SUBREAPER, 1, 0, 0, 0) == 0
    except (OSError, AttributeError):  # pragma: no cover - not Linux
        return False


def marked(mark: str, var: str = RUN_MARK) -> list[int]:
    """The live processes (not zombies) whose environment holds ``var=mark``."""
    needle = f"{var}={mark}".encode()
    found = []
    for d in Path("/proc").glob("[0-9]*"):
        try:
            if needle in (d / "environ").read_bytes().split(b"\0"):
                found.append(int(d.name))
        except (OSError, ValueError):  # gone, a zombie, or not readable
            continue
    return found


def end_strays(mark: str, grace: float = KILL_GRACE, var: str = RUN_MARK, spare: int | None = None) -> None:
    """End every process still carrying the run's mark ``var=mark`` (SIGTERM, then SIGKILL
    after ``grace`` seconds), but this one and ``spare``, and reap those that became this
    process's children."""
    strays = found = [pid for pid in marked(mark, var) if pid not in (os.getpid(), spare)]
    for sig in (signal.SIGTERM, signal.SIGKILL):
        for pid in strays:
            with contextlib.suppress(ProcessLookupError, PermissionError):
                os.kill(pid, sig)
        deadline = time.monotonic() + (grace if sig == signal.SIGTERM else 5.0)
        while strays and time.monotonic() < deadline:
            _reap(strays)
            strays = [pid for pid in strays if pid in set(marked(mark, var))]
            if strays:
                time.sleep(0.02)
        if not strays:
            break
    _reap(found)  # the dead are zombies, no longer marked: reaped by the pids found first


def _reap(pids: list[int]) -> None:
    """Reap those of ``pids`` that are this process's children and have ended."""
    for pid in pids:
        with contextlib.suppress(ChildProcessError, OSError):
            os.waitpid(pid, os.WNOHANG)


class _StartGuard(threading.local):
    """While a thread starts a tool, a stop signal's exception is held back until the tool's
    process group is known and can be ended: raised inside ``Popen()`` it would leave the
    tool running with nobody to end it. Its state is the thread's own (signal handlers run
    in the main thread, and hold back only what would interrupt the main thread's start)."""

    def __init__(self):
        self.starting = False
        self.pending: BaseException | None = None

    def enter(self) -> None:
        self.starting, self.pending = True, None

    def leave(self) -> None:
        """Stop holding back; raise what was held back, if anything."""
        pending, self.starting, self.pending = self.pending, False, None
        if pending is not None:
            raise pending


_START = _StartGuard()


class _Stop:
    """A stop asked of the tool runs of the threads :func:`concurrently` started."""

    def __init__(self) -> None:
        self.exc: BaseException | None = None


class _ToolRuns:
    """The tool runs under way in this process, and a stop asked of all of them from another
    thread (:func:`stop_all`: a Dask worker being closed, whose tasks run in threads that no
    signal reaches), or of those of one :func:`concurrently` call (its thread's ``token``)."""

    def __init__(self) -> None:
        self.cond = threading.Condition()
        self.active = 0
        self.stop: BaseException | None = None
        self.local = threading.local()

    def enter(self) -> None:
        with self.cond:
            self.check()
            self.active += 1

    def leave(self) -> None:
        with self.cond:
            self.active -= 1
            self.cond.notify_all()

    def check(self) -> None:
        """Raise the stop asked for, if any (in the thread that waits for a tool)."""
        if self.stop is not None:
            raise self.stop
        token = getattr(self.local, "token", None)
        if token is not None and token.exc is not None:
            raise token.exc


_RUNS = _ToolRuns()


def stop_all(exc: BaseException, grace: float) -> bool:
    """Stop every tool run of this process: each raises ``exc`` in its own thread within
    :data:`POLL_SECONDS` (ending its tool and removing its temporary folder on the way out),
    and no tool starts after. Waits at most ``grace`` seconds for them; True when none is left."""
    deadline = time.monotonic() + grace
    with _RUNS.cond:
        _RUNS.stop = exc
        while _RUNS.active and time.monotonic() < deadline:
            _RUNS.cond.wait(max(0.0, deadline - time.monotonic()))
        return _RUNS.active == 0


def concurrently(calls: Sequence[Callable[[], T]]) -> list[T]:
    """The results of ``calls``, made at once: the first in this thread, each other in a
    thread of its own (``concurrent.futures``), for work that mostly waits on a tool (a
    POV-Ray run sleeps in its own polling most of its wall time: 0.7 s for an empty scene,
    0.07 s of it CPU, measured). The first exception of a call, in their order, is raised
    once all have ended.

    A stop (Ctrl-C, the CLI's SIGTERM handler, :func:`stop_all`) that reaches this thread
    while the others run, or an exception of the first call, is asked of their tool runs
    too: each ends its tool and raises within :data:`POLL_SECONDS`, and it is raised here
    once they have."""
    if len(calls) <= 1:
        return [call() for call in calls]
    token = _Stop()

    def in_thread(call: Callable[[], T]) -> T:
        _RUNS.local.token = token
        try:
            return call()
        finally:
            _RUNS.local.token = None

    with ThreadPoolExecutor(len(calls) - 1, thread_name_prefix="csgcheck-tools") as pool:
        futures = [pool.submit(in_thread, call) for call in calls[1:]]
        try:
            first = calls[0]()
            wait(futures)
        except BaseException as exc:
            token.exc = exc
            wait(futures)
            raise
    return [first, *(f.result() for f in futures)]


def hold_back(exc: BaseException) -> bool:
    """For signal handlers: True when ``exc`` (KeyboardInterrupt, a termination) should not be
    raised now because this thread is starting a tool; it is raised as soon as the tool can be
    ended. False: raise it now."""
    if _START.starting:
        _START.pending = _START.pending or exc
        return True
    return False


class _Supervised(subprocess.Popen):
    """The supervisor of a tool run (:mod:`.supervisor`)."""


def _supervised(channel: int, report: int) -> list[str]:
    """The argv of a tool's supervisor: it reads the tool's argv from the file descriptor
    ``channel`` and writes to ``report`` the errno of an exec that failed. ``-I``: none of the
    user's ``PYTHON*`` variables, which are the tool's; ``-S``: no site, the standard library
    is all it uses."""
    return [sys.executable, "-I", "-S", str(SUPERVISOR), str(os.getpid()), str(channel), str(report)]


def _start(
    cmd: list[str], tool: str, scene: str, cwd: str, workdir: str | None, mark: str, outputs
) -> subprocess.Popen:
    """``cmd`` started under its supervisor in a session of its own, stop signals held back
    (see :func:`hold_back`); the caller must call ``_START.leave()`` inside the block that ends
    the process group. ``cwd`` is the run's temporary folder (``$TMPDIR``); ``workdir`` the
    folder it runs in, when not that one (a user's renderer runs in its configuration's
    folder); ``outputs`` the open files its stdout and stderr go to.

    The call returns once the tool has been executed (the supervisor says whether through a
    pipe, as ``subprocess`` learns it from its child), so that a command that cannot be run
    is a ToolMissingError, as it was when csgcheck executed tools itself."""
    _START.enter()
    try:
        proc = _popen(cmd, cwd, workdir, mark, outputs)
    except OSError as exc:
        _START.leave()  # a stop held back goes first
        hint = f"; install the Debian package {PACKAGES[tool]}" if tool in PACKAGES else ""
        raise ToolMissingError(tool, scene, f"cannot run {cmd[0]} ({exc.strerror}){hint}") from None
    except BaseException:
        _START.starting = False
        raise
    return proc


def _popen(cmd: list[str], cwd: str, workdir: str | None, mark: str, outputs) -> subprocess.Popen:
    """The supervisor of ``cmd``, once it has executed it (see :func:`_start`); OSError with the
    errno of an exec that failed. Without a Python to run it (``sys.executable`` empty: an
    embedded interpreter), ``cmd`` itself."""
    options = {"stdin": subprocess.DEVNULL, "stdout": outputs[0], "stderr": outputs[1], "cwd": workdir or cwd}
    env = _tool_env(cwd, mark)
    if not sys.executable:  # pragma: no cover - an embedded interpreter
        return subprocess.Popen(cmd, env=env, start_new_session=True, **options)
    argv = supervisor.encode_argv(cmd)
    (argv_in, argv_out), (report_in, report_out) = os.pipe(), os.pipe()
    try:
        proc = _Supervised(
            _supervised(argv_in, report_out), env=env, start_new_session=True, pass_fds=(argv_in, report_out), **options
        )
    except BaseException:
        os.close(argv_out)
        os.close(report_in)
        raise
    finally:
        os.close(argv_in)
        os.close(report_out)
    try:
        with os.fdopen(argv_out, "wb") as channel:
            channel.write(argv)
        with os.fdopen(report_in, "rb") as report:
            failure = report.read()
    except BaseException:  # BrokenPipeError; not a stop signal of csgcheck's (held back), a library user's Ctrl-C
        _end_supervisor(proc)
        raise
    if failure:
        proc.wait()
        errno = int(failure)
        raise OSError(errno, os.strerror(errno))
    return proc


def run(
    cmd: list[str], tool: str, scene: str, timeout: float, cwd: str, workdir: str | None = None
) -> tuple[subprocess.CompletedProcess, float]:
    """Run ``cmd`` in ``cwd`` (its temporary folder, also ``$TMPDIR``; ``workdir`` the folder it
    runs in when another) in its own session; a ToolError when it cannot start or times out.

    Whatever way the run ends (finished, timed out, interrupted), no process it started is
    left behind, in its group or out of it (:func:`end_strays`). Its stdout and stderr come
    back as text, at most :data:`OUTPUT_KEEP` bytes from each end.
    """
    become_subreaper()
    mark = uuid.uuid4().hex
    t0 = time.perf_counter()
    _RUNS.enter()
    try:
        with tempfile.TemporaryFile(dir=cwd) as out, tempfile.TemporaryFile(dir=cwd) as err:
            proc = _start(cmd, tool, scene, cwd, workdir, mark, (out, err))
            try:
                _START.leave()
                _wait(proc, timeout)
            except subprocess.TimeoutExpired:
                _end(proc, mark)
                raise ToolError(tool, scene, f"timed out after {timeout:g} s", _text(err)) from None
            except BaseException:  # KeyboardInterrupt, the CLI's Terminated, stop_all: end the tool, go on
                _end(proc, mark)
                raise
            # the tool has finished; what it started may still be ending (xvfb-run does not wait
            # for its Xvfb, which removes its lock file), or may have left its group
            _end(proc, mark)
            stdout, stderr = _text(out), _text(err)
    finally:
        _RUNS.leave()
    return subprocess.CompletedProcess(cmd, proc.returncode, stdout, stderr), time.perf_counter() - t0


def start_own(module: str, args: list[str]) -> subprocess.Popen:
    """Start one of csgcheck's own helper processes (``python -m MODULE ARGS...``: the engine's
    watchdog) in a session of its own, out of reach of the terminal's Ctrl-C, its stdin a pipe
    the caller holds."""
    root = Path(__file__).resolve().parents[3]  # the folder that holds the csgcheck package
    return subprocess.Popen(
        [sys.executable, "-m", module, *args], stdin=subprocess.PIPE, start_new_session=True, cwd=root
    )


def _end(proc: subprocess.Popen, mark: str) -> None:
    """End the run: its supervisor and the tool's tree (:func:`_end_supervisor`), then
    whatever is left in its process group or carries its mark; reap the members of the group
    that became this process's children (orphans, through csgcheck's own subreaper), zombies
    among them: nobody else waits for them."""
    members = _group_members(proc.pid)
    if isinstance(proc, _Supervised) and proc.poll() is None:
        _end_supervisor(proc)
    if proc.poll() is None or _group_alive(proc.pid):
        end_group(proc)
    end_strays(mark)
    _reap([pid for pid in members + _group_members(proc.pid) if pid != proc.pid])


def _end_supervisor(proc: subprocess.Popen) -> None:
    """SIGTERM to the supervisor's process group (the tool gets it at once, the supervisor
    ends the tool's whole tree and exits: :func:`supervisor.end_tree`); should it not have
    exited within :data:`supervisor.GRACE` + :data:`SUPERVISOR_SLACK` seconds, or an
    interruption come meanwhile, its tree is killed from here, then it."""
    _signal_group(proc.pid, signal.SIGTERM)
    try:
        proc.wait(timeout=supervisor.GRACE + SUPERVISOR_SLACK)
    except subprocess.TimeoutExpired:
        pass
    finally:
        if proc.poll() is None:
            for pid in supervisor.descendants(proc.pid):
                with contextlib.suppress(ProcessLookupError, PermissionError):
                    os.kill(pid, signal.SIGKILL)
            _signal_group(proc.pid, signal.SIGKILL)
            proc.wait()


def _group_members(pgid: int) -> list[int]:
    """Every process of group ``pgid``, zombies too."""
    return [pid for pid, _, group in _processes() if group == pgid]


def _wait(proc: subprocess.Popen, timeout: float) -> None:
    """``proc.wait(timeout)`` in slices of :data:`POLL_SECONDS`, so that Python handles
    pending signals while it waits, and a :func:`stop_all` from another thread is seen."""
    deadline = time.monotonic() + timeout
    while True:
        _RUNS.check()
        left = deadline - time.monotonic()
        try:
            proc.wait(timeout=max(0.0, min(POLL_SECONDS, left)))
            return
        except subprocess.TimeoutExpired:
            if left <= POLL_SECONDS:
                raise


def _text(f) -> str:
    """What a tool wrote to the file ``f``: all of it up to twice :data:`OUTPUT_KEEP` bytes,
    else its first and last :data:`OUTPUT_KEEP` bytes with a line saying how much was left out."""
    size = os.fstat(f.fileno()).st_size
    f.seek(0)
    if size <= 2 * OUTPUT_KEEP:
        data = f.read()
    else:
        head = f.read(OUTPUT_KEEP)
        f.seek(size - OUTPUT_KEEP)
        data = head + f"\n[... {size - 2 * OUTPUT_KEEP} bytes left out ...]\n".encode() + f.read()
    return data.decode(errors="replace")


def read_picture(tool: str, scene: str, path: Path, size: tuple[int, int] | None, stderr: str, what: str):
    """A tool's PNG ``path`` (:func:`csgcheck.scenes.images.read`: checked by its kind, file size and
    header before it is decoded); a ToolError naming ``what`` when it cannot be read, or
    :func:`check_size`'s when it is of another size than ``size``."""
    from csgcheck.scenes import images

    try:
        return images.read(path, size)
    except images.SizeMismatchError as exc:
        check_size(tool, scene, exc.width, exc.height, size, stderr)
        raise  # pragma: no cover - check_size raised
    except images.ImageError as exc:
        raise ToolError(tool, scene, f"{what} ({exc})", stderr) from None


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
    with scratch.folder("version") as tmp:
        try:
            proc, _ = run([exe, "--version"], tool, "--version", min(10.0, default_timeout()), tmp)
        except ToolError:
            return f"{label} (did not answer --version)"
    m = re.search(pattern, proc.stdout + proc.stderr)
    return f"{label} {m.group(1)}" if m else f"{label} (unknown version)"
