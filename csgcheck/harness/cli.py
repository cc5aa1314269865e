"""The ``csgcheck`` command line: ``main(argv)`` dispatches to one module per subcommand.

Exit codes: 0 success, 1 a check found a disagreement (later commands), 2 a usage or
scene error, 3 an outside tool failed where a command needs it, 130 interrupted (Ctrl-C),
143 terminated (SIGTERM; 129 for SIGHUP). A user's mistake is one line on stderr, never a
traceback; so is a stop.
"""

from __future__ import annotations

import argparse
import contextlib
import os
import signal
import sys
import threading
from collections.abc import Iterator, Sequence
from typing import NoReturn

from csgcheck.harness import commands
from csgcheck.harness.errors import Terminated, UsageError, reset_stop, stop_handler
from csgcheck.harness.renderers.process import ToolError
from csgcheck.harness.report.log_text import log_line
from csgcheck.scenes import SceneError, SettingError


class Parser(argparse.ArgumentParser):
    """An argument parser whose usage errors are one line on stderr (exit 2)."""

    def error(self, message: str):
        self.exit(2, f"{self.prog}: error: {message} (see '{self.prog} --help' for the usage)\n")


def build_parser(command: str | None = None) -> argparse.ArgumentParser:
    """The argument parser with every registered subcommand, or with ``command``'s alone
    (``main`` knows which one is run before it parses: only its module is imported)."""
    parser = Parser(
        prog="csgcheck",
        description="Cross-check CSG ray casting: the thesis reference renderer, POV-Ray and OpenSCAD.",
    )
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)
    for module in commands.modules(command):
        module.add_parser(sub)
    return parser


#: Signals that stop a run (unless the caller ignores them, as ``nohup`` does): SIGTERM and
#: SIGHUP as :class:`Terminated`, SIGINT as KeyboardInterrupt.
STOP_SIGNALS = (signal.SIGTERM, signal.SIGHUP, signal.SIGINT)
#: The exit codes of a run so stopped (128 + the signal's number, as a shell reports it).
STOPPED = frozenset(128 + int(s) for s in STOP_SIGNALS)


@contextlib.contextmanager
def stop_signals_unwind() -> Iterator[None]:
    """While the block runs, SIGTERM and SIGHUP raise :class:`Terminated` in the main thread,
    so that they unwind like Ctrl-C does: outside tools (which run in sessions of their own,
    out of the terminal's reach) and worker processes are ended on the way out. None of the
    three is raised while a tool is being started, and only the first stop counts
    (:func:`errors.stop_handler`). A signal the caller ignores stays ignored; elsewhere than in
    the main thread nothing changes."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    reset_stop()
    previous = {sig: signal.getsignal(sig) for sig in STOP_SIGNALS}
    for sig, handler in previous.items():
        if handler is not signal.SIG_IGN:
            signal.signal(sig, stop_handler)
    try:
        yield
    finally:
        for sig, handler in previous.items():
            signal.signal(sig, handler if handler is not None else signal.SIG_DFL)


def _reference_errors() -> tuple[type[Exception], ...]:
    """The reference renderer's errors a command reports as a usage error: a scene it cannot
    take (ProgramError, its ResourceError among them), no OpenCL, a failed kernel build."""
    from csgcheck.reference_renderer.build import BuildError, OpenCLUnavailableError
    from csgcheck.reference_renderer.program import ProgramError

    return ProgramError, OpenCLUnavailableError, BuildError


def check_settings() -> None:
    """Read every environment setting once before a command starts (SettingError for one it
    cannot use), so that a wrong value is one line, not a failure in the middle of a run."""
    from csgcheck.harness.renderers.process import default_timeout
    from csgcheck.reference_renderer.raycast import default_max_memory

    default_timeout()
    default_max_memory()


def _fail(message: str) -> int:
    print(log_line(f"csgcheck: error: {message}"), file=sys.stderr)  # it may quote a file's name
    return 2


def main(argv: Sequence[str] | None = None) -> int:
    """Run ``csgcheck`` with ``argv`` (default ``sys.argv[1:]``) and return the exit code."""
    argv = list(sys.argv[1:] if argv is None else argv)
    parser = build_parser(argv[0] if argv else None)
    try:
        args = parser.parse_args(argv)
    except SystemExit as exc:  # argparse: --help (0) or a usage error (2)
        return int(exc.code or 0)
    reference_errors = _reference_errors()
    try:
        check_settings()
        with stop_signals_unwind():
            return int(args.run(args) or 0)
    except SettingError as exc:
        return _fail(str(exc))
    except SceneError as exc:
        print(log_line(f"{exc.path}:{exc.line}:{exc.column}: error: {exc.message}"), file=sys.stderr)
        return 2
    except UsageError as exc:
        return _fail(str(exc))
    except reference_errors as exc:
        return _fail((str(exc).strip().splitlines() or [type(exc).__name__])[0])
    except ToolError as exc:  # POV-Ray or OpenSCAD failing where a command needs it (convert, studies)
        print(log_line(f"csgcheck: error: {(str(exc).splitlines() or [''])[0]}"), file=sys.stderr)
        return 3
    except OSError as exc:  # a file the command could not read or write
        where = f": {exc.filename}" if exc.filename else ""
        return _fail(f"{exc.strerror or exc}{where}")
    except KeyboardInterrupt:
        print("csgcheck: interrupted", file=sys.stderr)
        return 130
    except Terminated as exc:
        print(f"csgcheck: terminated ({exc.signal_name})", file=sys.stderr)
        return int(exc.code)


def console() -> NoReturn:
    """``csgcheck`` as a command: :func:`main` on ``sys.argv``, then the process ends with its
    exit code. A run stopped by a signal ends without the interpreter's finalization: every
    tool was ended and every temporary folder removed as the run unwound, but PoCL may still
    be compiling, on a thread of its own, a kernel launched before the stop; the C++ static
    destructors run under it made the runtime abort the process ("terminate called without
    an active exception", exit code 134: a SIGTERM 1.4 s into ``csgcheck compare goruntu2``,
    2 of 5 tries; with ``os._exit``, 143, 6 of 6)."""
    code = main()
    if code in STOPPED:
        sys.stdout.flush()
        sys.stderr.flush()
        os._exit(code)
    sys.exit(code)


if __name__ == "__main__":
    console()
