"""Running the comparison of one scene end to end (render, compare, metamorphic checks,
pictures and page): the unit of work of ``csgcheck report``, run in worker processes
with ``--jobs``; and those workers' set-up, so that they end with the report that started them."""

from __future__ import annotations

import contextlib
import ctypes
import os
import signal
import sys
from collections.abc import Callable, Sequence
from pathlib import Path

import scenes
from scenes.request import RenderRequest

from . import metamorphic
from .compare import compare
from .errors import Terminated, stop_handler
from .renderers import Renderer
from .report import write_scene

#: ``prctl`` option: the signal a process gets when its parent ends (linux/prctl.h).
PR_SET_PDEATHSIG = 1
#: The signal that stops a worker (from the report, and from the kernel when the report ends).
#: Not SIGTERM: PoCL's LLVM hooks SIGTERM with a one-shot (SA_RESETHAND) handler, so a
#: second SIGTERM soon after the first (a dying parent signals once per thread) would kill
#: the worker before it has ended its tools. Real-time signals queue and nothing else hooks them.
WORKER_STOP = signal.SIGRTMIN + 2


def scene_report(
    spec: str,
    folder: str | Path,
    request: RenderRequest,
    renderers: Sequence[Renderer],
    with_metamorphic: bool = True,
    progress: Callable[[str], None] | None = None,
) -> dict[str, object]:
    """Compare one scene and write its pictures and page into ``folder`` (the scene's own
    folder); returns its summary. ``request`` is what every renderer is asked for (its size
    None: the scene's); ``renderers`` the reference (its memory limit) and the others."""
    scene = scenes.resolve(spec)
    cmp = compare(scene, request, renderers, progress=progress)
    meta = metamorphic.check(scene, cmp.request, cmp.renderers["ref"], cmp.cache) if with_metamorphic else None
    if progress:
        progress("metamorphic")
    return write_scene(cmp, Path(folder), meta)


def _ignore(_signum: int, _frame) -> None:
    """Ctrl-C and a hang-up reach the whole terminal's process group; the parent decides, and
    stops the workers (:func:`stop_worker`). A Python handler, not SIG_IGN, which tools would
    inherit."""


def _die_with_parent(parent_pid: int) -> None:
    """Have the kernel send :data:`WORKER_STOP` when the parent ends, however it ends (SIGKILL too)."""
    if sys.platform.startswith("linux"):
        try:
            libc = ctypes.CDLL(None, use_errno=True)
            libc.prctl(PR_SET_PDEATHSIG, int(WORKER_STOP), 0, 0, 0)
        except (OSError, AttributeError):  # pragma: no cover - no prctl: the parent's handlers still stop us
            pass
    if os.getppid() != parent_pid:  # the parent ended before prctl took effect
        os._exit(128 + signal.SIGTERM)


def init_worker(parent_pid: int) -> None:
    """Initializer of a ``--jobs`` worker: :data:`WORKER_STOP` (and SIGTERM) unwinds the current
    scene (ending its outside tools) and ends the worker; Ctrl-C and SIGHUP are left to the
    parent; the worker ends with its parent."""
    signal.signal(WORKER_STOP, stop_handler)
    signal.signal(signal.SIGTERM, stop_handler)
    signal.signal(signal.SIGINT, _ignore)
    signal.signal(signal.SIGHUP, _ignore)
    _die_with_parent(parent_pid)


def stop_worker(pid: int) -> None:
    """Ask the worker ``pid`` to stop (see :func:`init_worker`)."""
    with contextlib.suppress(ProcessLookupError):
        os.kill(pid, WORKER_STOP)


def scene_job(*args, **kwargs) -> dict[str, object]:
    """:func:`scene_report` in a worker: when the worker is told to stop, it ends as soon as
    the scene has unwound (its tools ended, its temporary folders removed) instead of taking
    the next scene."""
    try:
        return scene_report(*args, **kwargs)
    except Terminated as exc:
        sys.stdout.flush()
        os._exit(int(exc.code))
