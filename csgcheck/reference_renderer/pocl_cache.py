"""csgcheck's own PoCL kernel cache, checked before PoCL reads it.

PoCL keeps every program it builds under ``$POCL_CACHE_DIR`` (PoCL 3.1
lib/CL/pocl_cache.c:453-497, ``pocl_cache_init``: read once, when the platform is first
asked for), one folder per program hash with its ``program.bc`` and a shared object per
kernel and work-group size. A damaged ``program.bc`` there (truncated by a full disk or by
hand) aborts every later process that builds the same source: PoCL asserts while loading it
(``pocl_llvm_build.cc:638``, exit 134), which no Python code can catch, and only deleting
the file helps.

So csgcheck points ``$POCL_CACHE_DIR`` at a folder of its own (:func:`own`, beside its
build records) and records, with each build (``build._build_recorded``), the files of the
PoCL entries the build touched, with their sizes and sha256 (:func:`manifest`). Before a
recorded program is built again, its files are checked (:func:`damaged`); an entry whose
file differs from its record is removed (:func:`remove`), so that PoCL builds it afresh
instead of aborting. A file PoCL adds later (a new work-group size) is not in the record and
is not checked.
"""

from __future__ import annotations

import contextlib
import hashlib
import os
import shutil
import time
from pathlib import Path

#: The file PoCL touches each time it serves an entry (pocl_cache.c,
#: ``pocl_cache_update_program_last_access``): its mtime says which entries a build used;
#: it is not recorded (it is rewritten on every use).
LAST_ACCESSED = "last_accessed"


def own(kernels: Path) -> None:
    """Point ``$POCL_CACHE_DIR`` at ``pocl`` in csgcheck's kernel cache folder ``kernels``
    (``build.cache_dir()``), before the OpenCL platform is first asked for: PoCL reads it
    once. A folder the user chose is kept."""
    os.environ.setdefault("POCL_CACHE_DIR", str(kernels / "pocl"))


def root() -> Path:
    """The cache PoCL uses in this process (``$POCL_CACHE_DIR``, set by :func:`own`)."""
    return Path(os.environ["POCL_CACHE_DIR"])


def _entries(base: Path) -> list[Path]:
    """PoCL's program folders, ``XX/REST`` under ``$POCL_CACHE_DIR`` (pocl_cache.c,
    ``program_device_dir``; ``kcache/`` comes between only where the variable is unset)."""
    if not base.is_dir():
        return []
    return [e for top in base.iterdir() if top.is_dir() and len(top.name) == 2 for e in top.iterdir() if e.is_dir()]


def _entry_of(base: Path, rel: str) -> Path:
    """The entry folder a recorded file's path lies in."""
    parts = Path(rel).parts
    return base / parts[0] / parts[1]


def touched_since(t0: float) -> list[Path]:
    """The entries PoCL served or wrote since ``t0`` (``time.time()``)."""
    out = []
    for entry in _entries(root()):
        stamp = entry / LAST_ACCESSED
        with contextlib.suppress(OSError):
            if max(stamp.stat().st_mtime if stamp.exists() else 0.0, entry.stat().st_mtime) >= t0 - 1.0:
                out.append(entry)
    return out


def _sha256(path: Path) -> str:
    with path.open("rb") as f:
        return hashlib.file_digest(f, "sha256").hexdigest()


def manifest(entries: list[Path]) -> dict[str, list]:
    """Every file of ``entries`` but :data:`LAST_ACCESSED`, by its path relative to
    :func:`root`: ``[size, sha256]``."""
    base, out = root(), {}
    for entry in entries:
        for path in sorted(entry.rglob("*")):
            if path.is_file() and path.name != LAST_ACCESSED:
                with contextlib.suppress(OSError):
                    out[str(path.relative_to(base))] = [path.stat().st_size, _sha256(path)]
    return out


def damaged(recorded: dict[str, list]) -> list[Path]:
    """The entries of which a file recorded in ``recorded`` is there but differs (its size,
    then its sha256): what PoCL would load and crash on. A file that has gone is not damage
    (PoCL builds what is missing)."""
    base, bad = root(), set()
    for rel, (size, digest) in recorded.items():
        path = base / rel
        try:
            if path.stat().st_size != size or _sha256(path) != digest:
                bad.add(_entry_of(base, rel))
        except FileNotFoundError:
            continue
        except OSError:  # unreadable: PoCL could not read it either
            bad.add(_entry_of(base, rel))
    return sorted(bad)


def remove(entries: list[Path]) -> None:
    """Remove PoCL entries (renamed aside first, so that a process building the same program
    at that moment never sees half a folder)."""
    for entry in entries:
        aside = entry.with_name(f".{entry.name}.removed.{os.getpid()}.{time.monotonic_ns()}")
        with contextlib.suppress(OSError):
            entry.rename(aside)
            shutil.rmtree(aside, ignore_errors=True)
