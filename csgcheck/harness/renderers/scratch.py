"""Scratch folders for an outside tool's run, and the sweep of those a killed run left.

A tool's run writes its input and output in a temporary folder that ``with`` removes when
the run ends, however it ends, except when csgcheck itself is killed by a signal it cannot
catch (SIGKILL, the OOM killer): the tool dies with it (``supervisor``: PR_SET_PDEATHSIG),
and its folder stays in ``$TMPDIR``. So every scratch folder's name carries its owner, the
process id and that process's start time (``csgcheck-pov-1234.170000123456-x8k2``; the
start time tells a reused process id from the owner), and the first scratch folder a
process makes sweeps the folders of owners that are no longer running.

The sweep removes only what csgcheck made: a folder (``lstat``: no link is followed) in the
temporary folder itself, of this user, named by :data:`NAME`; ``shutil.rmtree`` removes its
contents without following a link in them (its fd-based walk, Python 3.11 shutil.py
``_rmtree_safe_fd``).
"""

from __future__ import annotations

import contextlib
import functools
import os
import re
import shutil
import stat
import tempfile
import threading
from collections.abc import Iterator
from pathlib import Path

import psutil

#: A scratch folder's name: ``csgcheck-KIND-PID.START-RANDOM`` (START: the owner's start time
#: in centiseconds since the epoch, psutil's ``create_time``; RANDOM: tempfile's suffix).
NAME = re.compile(r"csgcheck-(?P<kind>[a-z0-9_]+)-(?P<pid>\d+)\.(?P<start>\d+)-[a-z0-9_]+")

_swept = threading.Event()


def _start(pid: int) -> int | None:
    """``pid``'s start time in centiseconds (None: no such process)."""
    try:
        return round(psutil.Process(pid).create_time() * 100)
    except (psutil.NoSuchProcess, psutil.AccessDenied, ProcessLookupError):
        return None


@functools.cache
def _stamp(pid: int) -> str:
    """``PID.START`` of this process (keyed by its id: a forked child stamps its own)."""
    return f"{pid}.{_start(pid)}"


def _kind(text: str) -> str:
    """``text`` as the folder name's KIND (a user's renderer may be named anything)."""
    return re.sub(r"[^a-z0-9_]", "_", text.lower())[:32] or "tool"


def owner_alive(pid: int, start: int) -> bool:
    """Whether the process that made a folder stamped ``pid.start`` still runs (a process of
    that id started within a tick of it: the stamp and the check both read /proc's start
    time through psutil)."""
    now = _start(pid)
    return now is not None and abs(now - start) <= 1


def sweep(folder: str | os.PathLike[str] | None = None) -> list[Path]:
    """Remove the scratch folders in ``folder`` (default ``tempfile.gettempdir()``) whose
    owner has ended; returns those removed. Never raises: a folder it cannot remove stays."""
    root = Path(folder or tempfile.gettempdir())
    removed = []
    try:
        names = os.listdir(root)
    except OSError:
        return removed
    uid = os.getuid()
    for name in names:
        m = NAME.fullmatch(name)
        if not m or owner_alive(int(m["pid"]), int(m["start"])):
            continue
        path = root / name
        try:
            st = os.lstat(path)
        except OSError:
            continue
        if not stat.S_ISDIR(st.st_mode) or st.st_uid != uid:
            continue
        with contextlib.suppress(OSError):
            shutil.rmtree(path)
            removed.append(path)
    return removed


@contextlib.contextmanager
def folder(kind: str) -> Iterator[str]:
    """A temporary folder for one run of a tool (``kind``: ``pov``, ``scad``, a renderer's
    name), removed after the block; the first one of a process sweeps those killed runs left."""
    if not _swept.is_set():
        _swept.set()
        sweep()
    with tempfile.TemporaryDirectory(prefix=f"csgcheck-{_kind(kind)}-{_stamp(os.getpid())}-") as tmp:
        yield tmp
