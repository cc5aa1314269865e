"""Errors the CLI reports on one line: a user's mistake (exit 2) and a stop asked for by a
signal (exit 128 + the signal's number), with the handler that raises the latter."""

from __future__ import annotations

import signal

from csgcheck.harness.renderers import process as tools


class UsageError(Exception):
    """A wrong argument or a missing tool: the message says what to do."""


class Terminated(SystemExit):
    """SIGTERM (or another stop signal) arrived: unwind, ending what was started, then exit.

    A ``SystemExit`` so that, raised anywhere, it ends a process quietly with ``code``
    (128 + the signal number, as a shell reports it); ``except Exception`` does not catch it.
    """

    def __init__(self, signum: int = signal.SIGTERM):
        self.signum = int(signum)
        super().__init__(128 + self.signum)

    @property
    def signal_name(self) -> str:
        """``SIGTERM`` and the like."""
        return signal.Signals(self.signum).name


class _StopState:
    """Whether a stop signal has already been turned into an exception in this process."""

    raised = False


_STOP = _StopState()


def reset_stop() -> None:
    """Forget an earlier stop (for a new run in the same process)."""
    _STOP.raised = False


def stop_handler(signum: int, _frame) -> None:
    """A signal handler for SIGTERM and SIGHUP (:class:`Terminated`) and SIGINT
    (KeyboardInterrupt).

    The first stop signal raises its exception, unless an outside tool is being started: then
    it comes as soon as the tool can be ended with it (:func:`csgcheck.harness.renderers.process.hold_back`).
    Later ones are ignored, so that they cannot break off the unwinding that ends the tools
    and workers (a second Ctrl-C comes quickly).
    """
    if _STOP.raised:
        return
    _STOP.raised = True
    if signum == signal.SIGINT:
        exc: BaseException = KeyboardInterrupt()
    else:  # SIGTERM, SIGHUP
        exc = Terminated(signum if signum in (signal.SIGTERM, signal.SIGHUP) else signal.SIGTERM)
    if not tools.hold_back(exc):
        raise exc
