"""Writing under an output folder (``report -o``, ``compare --out``) without following a link
that csgcheck did not make.

The output folder itself and the folders above it are the user's: they are opened by the path
the user gave, links and all. Below it every folder is created with ``mkdir`` and then opened
relative to its parent's open descriptor with ``O_DIRECTORY | O_NOFOLLOW`` (open(2): "If the
trailing component ... of pathname is a symbolic link, then the open fails, with the error
ELOOP"), and every file is written through a temporary file made with ``O_CREAT | O_EXCL``
in that descriptor and renamed onto its name (:func:`csgcheck.scenes.images.atomic_output`;
rename(2) replaces a link, it never writes through one). A link planted at a scene's folder
or at a picture's name, before the run or during it, therefore cannot send a byte outside the
output folder: the write is refused, one line naming the path (:class:`OutputLinkError`, a
usage error: exit 2). csgcheck itself makes no links there, so every link met is foreign.

:meth:`OutputFolder.check` does the same walk creating nothing, before any work, so that a
planted link is refused before a scene is rendered (the walk at each write still guards what
changes during the run).
"""

from __future__ import annotations

import contextlib
import fnmatch
import io
import os
import stat
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import BinaryIO, TextIO

import numpy as np

from csgcheck.harness.errors import UsageError
from csgcheck.scenes import images

#: Flags of a folder opened to walk through: a link at its name fails with ELOOP (open(2)).
_DIR_FLAGS = os.O_RDONLY | os.O_DIRECTORY | os.O_NOFOLLOW | getattr(os, "O_CLOEXEC", 0)
#: The files csgcheck writes into a scene's page folder (``fnmatch`` patterns): a link of such
#: a name found there is refused before any work (:meth:`OutputFolder.check`).
PAGE_FILES = ("index.html", "summary.json", "*.png")
#: Those of a report's own folder (``-o``): the index and its failures view.
INDEX_FILES = ("index.html", "failures.html", "summary.json")
#: Those of a study's folder (``tradeoff-SCENE``, ``stress-SCENE``).
STUDY_FILES = ("index.html", "*.json", "*.png")
#: Those of a fuzz run's folder.
FUZZ_FILES = ("index.html", "findings.json", "scenes.jsonl")


class OutputLinkError(UsageError):
    """A symbolic link, or something not a folder, where csgcheck writes under its output folder."""


def _refusal(path: Path, root: Path, mode: int | None) -> OutputLinkError:
    """The one line for a foreign ``path`` under the output folder ``root`` (``mode``: its lstat)."""
    if mode is not None and stat.S_ISLNK(mode):
        what = "is a symbolic link"
    elif mode is not None and stat.S_ISDIR(mode):
        what = "is a folder, where a file is written"
    else:
        what = "is not a folder" if mode is not None else "cannot be opened"
    return OutputLinkError(
        f"{path} {what} inside the output folder {root}; csgcheck follows no link it did not make there "
        "and writes nothing outside it (remove it, or choose another folder)"
    )


def _lstat_mode(name: str, dir_fd: int) -> int | None:
    """The mode of ``name`` in the open folder ``dir_fd``, links not followed (None: absent)."""
    try:
        return os.lstat(name, dir_fd=dir_fd).st_mode
    except FileNotFoundError:
        return None


def _plain_name(name: str) -> str:
    """``name`` as one component of a path: not empty, no ``/``, not ``.`` or ``..`` (the
    names come from :func:`csgcheck.harness.report.pages.slug` and the page's own files)."""
    if not name or "/" in name or name in (".", "..") or "\0" in name:
        raise ValueError(f"not a plain file or folder name: {name!r}")
    return name


@dataclass(frozen=True)
class OutputFolder:
    """A folder at ``parts`` below the output folder ``root`` (an absolute path, the user's).

    Picklable, so a Dask worker writes a scene's page into it as the client would.
    """

    root: str
    parts: tuple[str, ...] = ()

    @classmethod
    def of(cls, folder: str | os.PathLike[str] | OutputFolder) -> OutputFolder:
        """``folder`` as an output folder: itself the root when given as a path."""
        if isinstance(folder, OutputFolder):
            return folder
        return cls(str(Path(folder).absolute()))

    def __truediv__(self, name: str) -> OutputFolder:
        return OutputFolder(self.root, (*self.parts, _plain_name(name)))

    @property
    def path(self) -> Path:
        """Where the folder is, for messages and links (never opened by this path)."""
        return Path(self.root, *self.parts)

    @property
    def name(self) -> str:
        return self.path.name

    def __str__(self) -> str:
        return str(self.path)

    @contextlib.contextmanager
    def _opened(self, create: bool) -> Iterator[int | None]:
        """The folder open (a descriptor), walked to from the root without following a link;
        each missing folder made on the way when ``create``, else None when one is missing."""
        root = Path(self.root)
        if create:
            root.mkdir(parents=True, exist_ok=True)  # the user's own path: links in it are theirs
        elif not root.is_dir():
            yield None
            return
        fd = os.open(root, os.O_RDONLY | os.O_DIRECTORY | getattr(os, "O_CLOEXEC", 0))
        try:
            for k, part in enumerate(self.parts):
                if create:
                    with contextlib.suppress(FileExistsError):
                        os.mkdir(part, 0o777, dir_fd=fd)
                try:
                    inner = os.open(part, _DIR_FLAGS, dir_fd=fd)
                except FileNotFoundError:
                    if create:
                        raise
                    yield None
                    return
                except OSError:  # ELOOP: a link; ENOTDIR: a file, a FIFO...
                    raise _refusal(Path(self.root, *self.parts[: k + 1]), root, _lstat_mode(part, fd)) from None
                os.close(fd)
                fd = inner
            yield fd
        finally:
            os.close(fd)

    def check(self, files: tuple[str, ...] = PAGE_FILES) -> None:
        """Refuse (:class:`OutputLinkError`) a link or a non-folder on the way to this folder, or
        a link among its entries at a name csgcheck writes there (``files``: ``fnmatch``
        patterns; the user's other links are left alone); nothing is created. Called before
        any work, so a planted link stops the run before it starts."""
        with self._opened(create=False) as fd:
            if fd is None:
                return
            for entry in sorted(os.listdir(fd)):
                if any(fnmatch.fnmatchcase(entry, p) for p in files) and stat.S_ISLNK(_lstat_mode(entry, fd) or 0):
                    raise _refusal(self.path / entry, Path(self.root), stat.S_IFLNK)

    def make(self) -> OutputFolder:
        """Create the folder (and those between it and the root), following no link; returns it."""
        with self._opened(create=True):
            return self

    @contextlib.contextmanager
    def output(self, file: str) -> Iterator[BinaryIO]:
        """A binary file to write ``file``'s new content into, renamed onto ``file`` in this
        folder at the end (:func:`csgcheck.scenes.images.atomic_output` in the folder's
        descriptor): readers see the old file or the whole new one; a link at ``file`` is
        refused, never replaced or written through."""
        name = _plain_name(file)
        with self._opened(create=True) as fd:
            mode = _lstat_mode(name, fd)
            if mode is not None and not stat.S_ISREG(mode):
                raise _refusal(self.path / name, Path(self.root), mode)
            with images.atomic_output(name, dir_fd=fd) as f:
                yield f

    def write(self, file: str, data: str | bytes) -> None:
        """Write ``data`` (text as UTF-8) to ``file`` in this folder (see :meth:`output`)."""
        with self.output(file) as f:
            f.write(data.encode("utf-8") if isinstance(data, str) else data)

    def read_text(self, file: str) -> str | None:
        """``file`` in this folder as UTF-8 text (a page csgcheck wrote, to be rewritten), None
        where it or the folder is not there. Opened with ``O_NOFOLLOW | O_NONBLOCK`` (a link
        fails with ELOOP; a FIFO opens without waiting for a writer) and refused
        (:class:`OutputLinkError`) unless it is a plain file."""
        name = _plain_name(file)
        with self._opened(create=False) as folder:
            if folder is None:
                return None
            flags = os.O_RDONLY | os.O_NOFOLLOW | os.O_NONBLOCK | getattr(os, "O_CLOEXEC", 0)
            try:
                fd = os.open(name, flags, dir_fd=folder)
            except FileNotFoundError:
                return None
            except OSError:
                raise _refusal(self.path / name, Path(self.root), _lstat_mode(name, folder)) from None
            with os.fdopen(fd, "rb") as f:
                mode = os.fstat(f.fileno()).st_mode
                if not stat.S_ISREG(mode):
                    raise _refusal(self.path / name, Path(self.root), mode)
                return f.read().decode("utf-8", errors="replace")

    def write_png(self, file: str, image: np.ndarray) -> None:
        """Write ``image`` (uint8 or uint16, see :func:`csgcheck.scenes.images.encode`) as ``file``."""
        self.write(file, images.encode(image))

    def write_figure(self, file: str, fig, dpi: int = 110) -> None:
        """Save a matplotlib figure as ``file`` (its format from the ending) and close it."""
        import matplotlib.pyplot as plt

        buf = io.BytesIO()
        try:
            fig.savefig(buf, dpi=dpi, format=Path(file).suffix.lstrip(".") or "png")
        finally:
            plt.close(fig)
        self.write(file, buf.getvalue())

    def remove(self, file: str) -> None:
        """Remove ``file`` from this folder when it is a regular file there (a link at it, or
        at a folder on the way, is refused as :meth:`output` refuses it; a missing one is no
        error): the baseline's pictures of a scene it no longer keeps."""
        name = _plain_name(file)
        with self._opened(create=False) as fd:
            if fd is None:
                return
            mode = _lstat_mode(name, fd)
            if mode is None:
                return
            if not stat.S_ISREG(mode):
                raise _refusal(self.path / name, Path(self.root), mode)
            with contextlib.suppress(FileNotFoundError):
                os.unlink(name, dir_fd=fd)

    def open_new(self, file: str) -> TextIO:
        """``file`` made anew, empty, and open for writing as text: a log kept open for a run
        (``fuzz``'s ``scenes.jsonl``). Made as :meth:`output` makes a file and renamed onto
        ``file`` at once, so a link there is refused and a file hard-linked elsewhere is
        replaced, not truncated (``open(path, "w")`` did both)."""
        name = _plain_name(file)
        with self._opened(create=True) as folder:
            mode = _lstat_mode(name, folder)
            if mode is not None and not stat.S_ISREG(mode):
                raise _refusal(self.path / name, Path(self.root), mode)
            fd, tmp = images.create_unique(Path(name), folder)
            try:
                os.replace(tmp, name, src_dir_fd=folder, dst_dir_fd=folder)
            except BaseException:
                os.close(fd)
                with contextlib.suppress(OSError):
                    os.unlink(tmp, dir_fd=folder)
                raise
        return os.fdopen(fd, "w", encoding="utf-8")
