"""The one engine that runs many scenes: Dask (``dask.distributed``), for ``csgcheck fuzz`` and
``csgcheck report --jobs N`` alike.

By default an embedded ``LocalCluster`` of worker processes, one thread each (PoCL uses the
cores); with ``--scheduler ADDRESS`` an existing cluster. Its dashboard's address is printed
(bokeh serves it). Every worker carries :class:`ToolsPlugin`: when the cluster closes (the run
ended, was stopped by Ctrl-C or SIGTERM), each worker's tasks end their outside tools and
remove their temporary folders before the worker goes; Ctrl-C and SIGHUP reaching a worker
(the whole terminal's process group gets them) are left to the process that started the run.
Should the run's process die at once (SIGKILL), its workers die with it, and
:mod:`csgcheck.harness.engine.watchdog` ends the tools they leave.
"""

from __future__ import annotations

import contextlib
import logging
import os
import shutil
import signal
import ssl
import sys
import tempfile
import uuid
from collections.abc import Iterator
from dataclasses import dataclass
from subprocess import Popen, TimeoutExpired

from distributed.diagnostics.plugin import WorkerPlugin

from csgcheck.harness.engine.watchdog import ENGINE_MARK
from csgcheck.harness.errors import Terminated, UsageError
from csgcheck.harness.renderers import process
from csgcheck.scenes.images import exception_text

#: Seconds to wait for a ``--scheduler`` to answer.
CONNECT_SECONDS = 10
#: Seconds a closing worker gives its tasks to end their tools (Dask's nanny kills a worker
#: that has not closed after 0.8 of its 5 s timeout: ``distributed/nanny.py``, ``WorkerProcess.kill``).
TOOL_GRACE = 3.0


class ToolsPlugin(WorkerPlugin):
    """A Dask worker plugin. At set-up (in the worker's main thread), Ctrl-C and SIGHUP are left
    to the run's own process (``own_signals``: not on someone else's cluster); at tear-down
    (``Worker.close`` removes its plugins before it shuts its executor down) every tool run of
    the worker is stopped (:func:`csgcheck.harness.renderers.process.stop_all`) and given
    :data:`TOOL_GRACE` seconds to end."""

    name = "csgcheck-tools"

    def __init__(self, own_signals: bool = True):
        self.own_signals = own_signals

    def setup(self, worker) -> None:
        import threading

        if self.own_signals and threading.current_thread() is threading.main_thread():
            for sig in (signal.SIGINT, signal.SIGHUP):
                signal.signal(sig, _leave_to_parent)

    def teardown(self, worker) -> None:
        process.stop_all(Terminated(signal.SIGTERM), TOOL_GRACE)


def _leave_to_parent(_signum: int, _frame) -> None:
    """A Python handler, not SIG_IGN, which tools would inherit."""


@dataclass
class Engine:
    """A Dask client and, when embedded, its cluster and scratch folder."""

    client: object
    cluster: object | None = None
    scratch: str | None = None
    watchdog: Popen | None = None

    @property
    def workers(self) -> int:
        return len(self.client.scheduler_info().get("workers", {}))

    @property
    def dashboard(self) -> str | None:
        """The dashboard's address, or None when it is not served."""
        link = getattr(self.client, "dashboard_link", None)
        return link or None


#: Schemes whose connector needs a TLS context from Dask's security settings
#: (distributed/comm/tcp.py ``_expect_tls_context``; distributed/comm/ws.py ``WSSConnector``).
TLS_SCHEMES = frozenset({"tls", "wss"})


def check_scheduler(address: str) -> None:
    """A UsageError (one line, exit 2) unless Dask can connect by ``address``'s scheme here.

    Dask decides: its registry's backend for the scheme must give a connector
    (``distributed.comm.registry.get_backend(scheme).get_connector()``; distributed 2026.8's
    ``ucx`` backend cannot be instantiated without UCX-Py: a TypeError), and a ``tls://`` or
    ``wss://`` scheduler needs the TLS context Dask's security settings make
    (``distributed.security.Security().get_connection_args("client")["ssl_context"]``; without
    one its connector raises a TypeError, distributed/comm/tcp.py ``_expect_tls_context``).
    Both were tracebacks from ``Client(address)``.
    """
    from distributed.comm.addressing import parse_address
    from distributed.comm.registry import get_backend
    from distributed.security import Security

    scheme, _ = parse_address(address)
    try:
        get_backend(scheme).get_connector()
    except (TypeError, ValueError, ImportError, RuntimeError) as exc:
        raise UsageError(
            f"--scheduler {address}: Dask cannot connect by {scheme}:// here ({exception_text(exc)}); use tcp://"
        ) from None
    if scheme not in TLS_SCHEMES:
        return
    try:
        context = Security().get_connection_args("client").get("ssl_context")
    except (OSError, ValueError, TypeError) as exc:  # a certificate file missing or not PEM
        raise UsageError(f"--scheduler {address}: Dask's TLS settings cannot be used ({exception_text(exc)})") from None
    if not isinstance(context, ssl.SSLContext):
        raise UsageError(
            f"--scheduler {address}: a {scheme}:// scheduler needs Dask's TLS settings (distributed.comm.tls: "
            "ca-file, client.cert and client.key, e.g. $DASK_DISTRIBUTED__COMM__TLS__CA_FILE); none are set"
        )


def connect(address: str):
    """A Dask client of the scheduler at ``address`` (:func:`check_scheduler` first; OSError
    when it does not answer within :data:`CONNECT_SECONDS`). A scheduler with no worker yet is
    said so on stderr, once: the run waits for one, and would otherwise wait without a word."""
    from dask.distributed import Client

    check_scheduler(address)
    client = Client(address, timeout=CONNECT_SECONDS)
    if not client.scheduler_info().get("workers"):
        print(
            f"csgcheck: the scheduler at {address} has no worker yet; waiting for one (start one with "
            f"`dask worker {address}`)",
            file=sys.stderr,
            flush=True,
        )
    return client


def _watchdog(scratch: str) -> tuple[Popen, str]:
    """Start :mod:`csgcheck.harness.engine.watchdog`; returns it and its mark, for the workers' environment
    only (every tool a worker runs inherits it; this process's own helpers, its
    multiprocessing resource tracker among them, must not)."""
    mark = uuid.uuid4().hex
    return process.start_own("csgcheck.harness.engine.watchdog", [mark, str(os.getpid()), scratch]), mark


def _release(dog: Popen) -> None:
    """Close the watchdog's pipe (it ends whatever still carries the mark) and wait for it."""
    with contextlib.suppress(OSError):
        dog.stdin.close()
    try:
        dog.wait(timeout=30)
    except TimeoutExpired:  # pragma: no cover
        dog.kill()
        dog.wait()


def _thread_shares(workers: int) -> dict[str, str]:
    """Each worker's share of the cores for the threads its libraries start, unless the
    user has set them: PoCL's CPU device starts a thread per core in every process
    (``POCL_MAX_PTHREAD_COUNT``, read by PoCL 3.1's pthread device and, by its old name,
    by later versions' ``lib/CL/devices/cpu_common.c``), and OpenBLAS likewise, so
    ``workers`` processes would run ``workers`` times as many threads as there are cores."""
    share = str(max(1, (os.cpu_count() or 1) // workers))
    names = ("POCL_MAX_PTHREAD_COUNT", "OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS")
    return {name: share for name in names if name not in os.environ}


def _has_bokeh() -> bool:
    try:
        import bokeh  # noqa: F401
    except ImportError:
        return False
    return True


@contextlib.contextmanager
def engine(
    scheduler: str | None = None, workers: int | None = None, announce: bool = True, threads: int = 1
) -> Iterator[Engine]:
    """The engine of one run: a client of the cluster at ``scheduler``, or of an embedded
    LocalCluster of ``workers`` processes (default one per core) of ``threads`` threads each,
    closed after the block. ``announce``: print the dashboard's address on stderr."""
    import dask
    from dask.distributed import Client, LocalCluster

    if scheduler:  # someone else's workers: their signals stay theirs
        eng, plugin = Engine(connect(scheduler)), ToolsPlugin(own_signals=False)
    else:
        scratch = tempfile.mkdtemp(prefix="csgcheck-dask-")
        n = workers or os.cpu_count() or 1
        dog, mark = _watchdog(scratch)
        try:
            # silence_logs: Dask's warnings of tasks cancelled and workers killed when a run
            # is stopped, and its "Compute Failed" log of a task's error, are not the user's
            # business: a stop is one line (issue 23), and a task's error comes back to the
            # run, which says it once
            with dask.config.set({"temporary-directory": scratch}):  # every scratch file in one folder
                cluster = LocalCluster(
                    n_workers=n,
                    threads_per_worker=threads,
                    processes=True,
                    dashboard_address=":0" if _has_bokeh() else None,
                    silence_logs=logging.CRITICAL,
                    local_directory=scratch,
                    # the workers' temporary folders (removed whatever happens) and the mark by
                    # which the watchdog finds what they started (Nanny sets both in the worker)
                    env={"TMPDIR": scratch, ENGINE_MARK: mark, **_thread_shares(n)},
                )
        except BaseException:
            _release(dog)
            shutil.rmtree(scratch, ignore_errors=True)
            raise
        eng, plugin = Engine(None, cluster, scratch, dog), ToolsPlugin()
    try:
        if eng.client is None:
            eng.client = Client(cluster)
        eng.client.register_plugin(plugin, name=ToolsPlugin.name)
        if announce:
            where = eng.dashboard or "not served (install bokeh)"
            print(f"csgcheck: Dask dashboard: {where}", file=sys.stderr, flush=True)
        yield eng
    finally:
        if eng.client is not None:
            with contextlib.suppress(Exception):
                eng.client.close()
        if eng.cluster is not None:
            with contextlib.suppress(Exception):
                eng.cluster.close()
        if eng.watchdog is not None:
            _release(eng.watchdog)
        if eng.scratch:
            shutil.rmtree(eng.scratch, ignore_errors=True)
