"""Progress of a long run, for a person at a terminal and for a CI log alike.

On a terminal: a tqdm bar (redrawn in place). Anywhere else (a CI job's log, a file): a plain
line per finished item, ``report: 3/14 scenes, goruntu2 agree (12.3 s)``, at most one every
``every`` seconds (the last always), so a log shows how far a run got, and a line is never
rewritten with carriage returns. Every line, and the bar's text, goes through
:mod:`csgcheck.harness.report.log_text` (a note names a scene, and a scene's name is its
file's: it must not start a workflow command or carry a terminal's escape sequence).
"""

from __future__ import annotations

import sys
import time
from typing import TextIO

from csgcheck.harness.report.log_text import log_line, printable


class Progress:
    """A run of ``total`` items (None: unknown) called ``desc``, counted in ``unit``.

    Parameters
    ----------
    total : int or None
        Items the run will have finished at the end.
    desc : str
        The run's name, first on each line (``report``, ``fuzz``).
    unit : str
        What an item is (``scene``): ``scenes`` in the lines.
    every : float
        Least seconds between two lines in a log (0: a line per item).
    stream : file, optional
        Where it goes (default stderr).
    """

    def __init__(self, total: int | None, desc: str, unit: str, every: float = 0.0, stream: TextIO | None = None):
        self.total, self.desc, self.unit, self.every = total, desc, unit, every
        self.stream = stream if stream is not None else sys.stderr
        self.done = 0
        self.t0 = self.last = time.monotonic()
        self.bar = None
        if self.stream.isatty():
            from tqdm import tqdm

            self.bar = tqdm(total=total, desc=desc, unit=unit, file=self.stream)

    def note(self, text: str) -> None:
        """What the run is doing now (the bar's postfix; nothing in a log)."""
        if self.bar is not None:
            self.bar.set_postfix_str(printable(text))

    def advance(self, n: int = 1, note: str = "") -> None:
        """``n`` more items finished; ``note`` says which (and how it went)."""
        self.done += n
        if self.bar is not None:
            self.bar.update(n)
            if note:
                self.bar.set_postfix_str(printable(note))
            return
        now = time.monotonic()
        last = self.total is not None and self.done >= self.total
        if last or now - self.last >= self.every:
            self.last = now
            of = f"/{self.total}" if self.total is not None else ""
            tail = f", {note}" if note else ""
            line = f"{self.desc}: {self.done}{of} {self.unit}s{tail} [{now - self.t0:.0f} s]"
            print(log_line(line), file=self.stream, flush=True)

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()
