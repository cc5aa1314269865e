"""The supervisor of one tool run: a small process between csgcheck and the tool that owns the
tool's whole tree of processes, so that nothing the tool starts outlives the run, however it
hides and however csgcheck ends.

:func:`csgcheck.harness.renderers.process.run` starts this file (``python -I -S supervisor.py``:
the standard library only, no site, so it starts in milliseconds) in a session of its own; it
runs the tool as its child and

* is a *child subreaper* (prctl(2) ``PR_SET_CHILD_SUBREAPER``): a descendant of the tool whose
  parent ends (a daemon's double fork, ``env -i setsid CMD &``) becomes this process's child,
  not init's, so the tool's tree is always this process's descendants (``/proc/*/stat``'s
  parent field, proc(5)), whatever the processes did to their session, group or environment;
* ends that tree when the tool has ended, or when it is asked to stop (SIGTERM, SIGHUP or
  SIGINT: csgcheck's end of a run, a timeout, a stop): SIGTERM to every descendant, SIGKILL
  after :data:`GRACE` seconds to what is left, every one reaped; only then it exits, with the
  tool's exit status (its signal re-raised: ``subprocess`` sees ``-N`` as before);
* dies with csgcheck: prctl(2) ``PR_SET_PDEATHSIG`` sends it SIGTERM when the *thread* that
  started it ends ("the parent-death signal is sent upon subsequent termination of the parent
  thread", prctl(2)); csgcheck starts it from the thread that then waits for the run, which
  outlives it, and a process killed by SIGKILL ends all its threads. Its parent is checked
  after the call, for a csgcheck that died before it. Should this process itself be killed
  by someone else's SIGKILL, the tool comes to csgcheck (a subreaper too), which ends the
  tool's process group and what carries the run's mark.

Cgroups would hold the tree with no cooperation at all, but an unprivileged user cannot in
general create one (a delegated cgroup v2 subtree is a systemd user session's, not a CI
container's), so csgcheck does not depend on them. Nothing leaves the tree of a subreaper
(an orphan goes to its nearest subreaper ancestor, this one or one below it); what the tool
has started *for* it by a process outside the tree (a D-Bus-activated service, ``systemd-run``)
is not in it, and only a cgroup would hold that. The environment mark (``process.RUN_MARK``)
stays as a second net, for a tree whose supervisor was killed by someone else's SIGKILL.

Usage: ``python -I -S supervisor.py PARENT ARGV REPORT``: PARENT is csgcheck's pid, ARGV a
file descriptor csgcheck writes the tool's argv to (NUL-separated, then closed; not on the
command line, so that ``ps``, and a test that looks for a tool by its command line, find the
tool once), REPORT one the supervisor writes ``errno`` to if the tool cannot be executed
(nothing: it was), then closes. Only modules that cost little to import: this process
starts for every tool run (28 ms of CPU a run on the project's 2-core CI machine, 18 of them
the interpreter's own start, measured with ``getrusage(RUSAGE_CHILDREN)`` over 20 runs of ``true``).
"""

from __future__ import annotations

import ctypes
import os
import signal
import sys
import time

#: prctl(2) options, from <linux/prctl.h>.
PR_SET_PDEATHSIG = 1
PR_SET_CHILD_SUBREAPER = 36
#: Seconds the tool's leftovers get between SIGTERM and SIGKILL.
GRACE = 1.0
#: What asks the supervisor to stop: csgcheck's SIGTERM, the parent-death signal, and the two
#: a user may send by hand.
STOP_SIGNALS = frozenset({signal.SIGTERM, signal.SIGHUP, signal.SIGINT})
#: The signals the supervisor waits for (blocked, taken with sigtimedwait(2)): no handler runs
#: in the middle of its work, and none is left blocked in the tool (posix_spawn resets its mask).
WATCHED = STOP_SIGNALS | {signal.SIGCHLD}
#: The dispositions Python changes at start-up that a tool must get back at their defaults
#: (``subprocess``'s ``restore_signals``: SIGPIPE ignored, SIGXFSZ too).
RESTORED = (signal.SIGPIPE, signal.SIGXFSZ)


def prctl(option: int, value: int) -> bool:
    """prctl(2) through libc (ctypes); False where it fails or there is none (not Linux)."""
    try:
        libc = ctypes.CDLL(None, use_errno=True)
        return libc.prctl(option, value, 0, 0, 0) == 0
    except (OSError, AttributeError):  # pragma: no cover - not Linux
        return False


def parents() -> dict[int, int]:
    """Every process's parent (proc(5), ``/proc/PID/stat``, field 4); one gone meanwhile is left
    out. ``/proc/PID/task/TID/children`` would name them directly, but needs a kernel built with
    ``CONFIG_PROC_CHILDREN``, which not every one is (this project's CI machine's is not)."""
    found = {}
    with os.scandir("/proc") as entries:
        for entry in entries:
            if not entry.name.isdigit():
                continue
            try:
                with open(f"/proc/{entry.name}/stat", "rb") as f:
                    text = f.read()
            except OSError:
                continue
            found[int(entry.name)] = int(text[text.rindex(b")") + 2 :].split()[1])
    return found


def descendants(root: int) -> list[int]:
    """The processes below ``root`` (children, theirs, ...), zombies too, in the order found."""
    children: dict[int, list[int]] = {}
    for pid, parent in parents().items():
        children.setdefault(parent, []).append(pid)
    found, todo = [], list(children.get(root, ()))
    while todo:
        pid = todo.pop()
        found.append(pid)
        todo.extend(children.get(pid, ()))
    return found


def _signal_all(pids: list[int], sig: int) -> None:
    for pid in pids:
        try:
            os.kill(pid, sig)
        except (ProcessLookupError, PermissionError):
            continue


def _reap(tool: int, status: int | None) -> tuple[int | None, bool]:
    """Reap every ended child; returns the tool's wait status (``status`` if it came before)
    and whether any child is left."""
    while True:
        try:
            pid, st = os.waitpid(-1, os.WNOHANG)
        except ChildProcessError:
            return status, False
        if pid == 0:
            return status, True
        if pid == tool:
            status = st


def end_tree(tool: int, status: int | None, grace: float = GRACE) -> int | None:
    """End every descendant of this process (SIGTERM, then SIGKILL after ``grace`` seconds) and
    reap them all; returns the tool's wait status, if it has come.

    With no child left there is no descendant either (the tool's own children came to this
    process when it ended), so the usual end of a run costs no look through ``/proc``."""
    status, left = _reap(tool, status)
    if not left:
        return status
    for sig, seconds in ((signal.SIGTERM, grace), (signal.SIGKILL, 30.0)):
        _signal_all(descendants(os.getpid()), sig)
        deadline = time.monotonic() + seconds
        while True:
            status, left = _reap(tool, status)
            if not left:
                return status
            if time.monotonic() > deadline:
                break
            if sig == signal.SIGKILL:  # a child forked meanwhile: it gets it too
                _signal_all(descendants(os.getpid()), sig)
            signal.sigtimedwait({signal.SIGCHLD}, 0.02)
    return status  # pragma: no cover - a process SIGKILL did not end in 30 s (in the kernel)


def _start_tool(argv: list[str], report: int) -> int | None:
    """The tool started (``posix_spawnp``: no fork of this interpreter; the executable found on
    ``$PATH`` as ``subprocess`` finds it, its errors raised as OSError) with the signal mask and
    dispositions a program expects; its pid, or None (its errno written to ``report``) when it
    could not be executed."""
    try:
        return os.posix_spawnp(argv[0], argv, os.environ, setsigmask=(), setsigdef=RESTORED)
    except OSError as exc:
        os.write(report, str(exc.errno or 0).encode())
        return None


def _exit_like(status: int | None, stop: int | None) -> None:
    """Exit as the tool did: its code, or its signal re-raised (no core file of this process);
    128 + the stop signal when it was never reaped."""
    if status is not None and os.WIFSIGNALED(status):
        import resource

        sig = os.WTERMSIG(status)
        resource.setrlimit(resource.RLIMIT_CORE, (0, 0))
        signal.signal(sig, signal.SIG_DFL)
        signal.pthread_sigmask(signal.SIG_UNBLOCK, {sig})
        os.kill(os.getpid(), sig)
        os._exit(128 + sig)  # pragma: no cover - a signal that does not end a process
    if status is not None:
        os._exit(os.waitstatus_to_exitcode(status))
    os._exit(128 + (stop or signal.SIGTERM))


def read_argv(fd: int) -> list[str]:
    """The tool's argv, read from ``fd`` to its end (NUL-separated, :func:`encode_argv`)."""
    with os.fdopen(fd, "rb") as f:
        return [os.fsdecode(a) for a in f.read().split(b"\0")]


def encode_argv(argv: list[str]) -> bytes:
    """``argv`` as :func:`read_argv` reads it; ValueError for an argument that holds a NUL, as
    ``subprocess`` raises (none can: execve(2) takes C strings)."""
    data = [os.fsencode(a) for a in argv]
    if any(b"\0" in a for a in data):
        raise ValueError("embedded null byte")
    return b"\0".join(data)


def main(argv: list[str]) -> None:
    """Run the tool (``argv``: see the module's docstring), end its tree, exit as it did."""
    parent, report = int(argv[0]), int(argv[2])
    os.set_inheritable(report, False)
    signal.pthread_sigmask(signal.SIG_BLOCK, WATCHED)
    prctl(PR_SET_CHILD_SUBREAPER, 1)
    prctl(PR_SET_PDEATHSIG, signal.SIGTERM)
    tool_argv = read_argv(int(argv[1]))  # all of it, or what came before csgcheck died
    if os.getppid() != parent:  # csgcheck died before the call took effect: nothing to run
        os._exit(128 + signal.SIGTERM)
    tool = _start_tool(tool_argv, report)
    os.close(report)
    if tool is None:
        os._exit(127)
    status, stop = None, None
    while status is None and stop is None:
        info = signal.sigtimedwait(WATCHED, 1.0)
        if info is not None and info.si_signo in STOP_SIGNALS:
            stop = info.si_signo
        status, _ = _reap(tool, status)  # orphans that ended are reaped as they come
    _exit_like(end_tree(tool, status), stop)


if __name__ == "__main__":
    main(sys.argv[1:])
