"""The engine's watchdog: ends what an embedded Dask cluster's workers started when the run's
process is gone, however it went (SIGKILL too).

A worker of an embedded cluster exits at once when the run's process dies
(``distributed/process.py``, ``_immediate_exit_when_closed``: ``os._exit(-1)``), before it can
end the outside tools its tasks run; those run in sessions of their own, so nothing else ends
them. Every process the run starts carries ``CSGCHECK_ENGINE=MARK`` in its environment; this
process, started by the run without it, waits until its stdin closes (the run ended or died)
and then ends every process still carrying the mark.

Each of those tools runs under a supervisor that ends the tool's tree by itself when the worker
thread that started it dies (``csgcheck.harness.renderers.supervisor``: ``PR_SET_PDEATHSIG``),
so the mark is the second net, for what a supervisor could not reach.

The workers' temporary folders (``$TMPDIR``: their tools' folders among them) and Dask's
scratch space are all in the engine's scratch folder, which it then removes.

Usage: ``python -m csgcheck.harness.engine.watchdog MARK PID FOLDER`` (stdin: a pipe the run, process PID,
holds open; PID itself is never ended; FOLDER the engine's scratch folder).
"""

from __future__ import annotations

import shutil
import sys

from csgcheck.harness.renderers.process import end_strays

#: The environment variable of an engine's mark.
ENGINE_MARK = "CSGCHECK_ENGINE"


def main(argv: list[str]) -> int:
    mark, run_pid, scratch = argv[0], int(argv[1]), argv[2]
    try:
        while sys.stdin.buffer.read(4096):
            pass
    except KeyboardInterrupt:  # pragma: no cover - in a session of its own, not reached by Ctrl-C
        pass
    end_strays(mark, var=ENGINE_MARK, spare=run_pid)
    shutil.rmtree(scratch, ignore_errors=True)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
