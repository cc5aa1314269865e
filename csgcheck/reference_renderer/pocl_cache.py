"""csgcheck's own PoCL kernel cache, checked before PoCL reads it.

PoCL keeps every program it builds under ``$POCL_CACHE_DIR`` (PoCL 3.1
lib/CL/pocl_cache.c:446-547, ``pocl_cache_init_topdir``: read once, when the platform is
first asked for), one folder per program hash with its ``program.bc`` and a shared object per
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
is checked as an unrecorded one is.

Where no record vouches for an entry (the record lost or garbled, or a program not yet
recorded: every miss), the entries are checked for what PoCL cannot survive
(:func:`unsound`): anything but a folder or a regular file (PoCL ``fopen``s and reads each
file it serves whole, pocl_file_util.c:139-147 and 154-204: a FIFO hangs it), a
``program.bc`` that is not whole LLVM bitcode (read whole and parsed,
pocl_llvm_build.cc:613-638, the parse asserted) and a kernel's shared object that is not
a whole ELF file (opened with ``dlopen``, its failure an abort, devices/common.c:1072-1083;
a cut one was a SIGBUS). Bytes changed inside a well-formed file are found only against a
record.
"""

from __future__ import annotations

import contextlib
import hashlib
import os
import re
import shutil
import stat
import struct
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


#: The two levels of an entry's folder: PoCL writes the program's SHA1 as 40 letters ``A``-``P``
#: (a nibble each) with a ``/`` for the third (pocl_cache.c:429-440, ``build_program_compute_hash``).
_TOP, _REST = re.compile(r"[A-P]{2}"), re.compile(r"[A-P]{37}")


def _entries(base: Path) -> list[Path]:
    """PoCL's program folders, ``XX/REST`` under ``$POCL_CACHE_DIR`` (pocl_cache.c:70-85,
    ``program_device_dir``; ``kcache/`` comes between only where the variable is unset)."""
    if not base.is_dir():
        return []
    return [e for top in base.iterdir() if top.is_dir() and len(top.name) == 2 for e in top.iterdir() if e.is_dir()]


def _is_dir(path: Path) -> bool:
    """Whether ``path`` is a folder itself, not a link to one."""
    try:
        return stat.S_ISDIR(os.lstat(path).st_mode)
    except OSError:
        return False


def _names(folder: Path) -> list[str]:
    try:
        return sorted(os.listdir(folder))
    except OSError:
        return []


def hash_folders(base: Path) -> tuple[list[Path], list[Path]]:
    """PoCL's entries under ``base`` and what lies where an entry or its first level should be
    but is no folder (a file, a link, a FIFO in the place of ``XX`` or ``XX/REST``: PoCL's
    ``mkdir -p`` of the entry fails there, pocl_cache.c:584, and the build with it)."""
    entries, blocking = [], []
    for top in _names(base):
        if not _TOP.fullmatch(top):
            continue
        if not _is_dir(base / top):
            blocking.append(base / top)
            continue
        for rest in _names(base / top):
            if _REST.fullmatch(rest):
                (entries if _is_dir(base / top / rest) else blocking).append(base / top / rest)
    return entries, blocking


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
    """The sha256 of the file ``path``, opened without following a link or waiting on a FIFO."""
    fd = os.open(path, os.O_RDONLY | os.O_NONBLOCK | os.O_NOFOLLOW | os.O_CLOEXEC)
    with os.fdopen(fd, "rb") as f:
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
    """The entries of which a file recorded in ``recorded`` is there but differs (no regular
    file, or its size, then its sha256): what PoCL would load and crash or hang on. A file that
    has gone is not damage (PoCL builds what is missing, :func:`missing`)."""
    base, bad = root(), set()
    for rel, (size, digest) in recorded.items():
        path = base / rel
        try:
            info = os.lstat(path)
            if not stat.S_ISREG(info.st_mode) or info.st_size != size or _sha256(path) != digest:
                bad.add(_entry_of(base, rel))
        except FileNotFoundError:
            continue
        except OSError:  # unreadable: PoCL could not read it either
            bad.add(_entry_of(base, rel))
    return sorted(bad)


def missing(recorded: dict[str, list]) -> bool:
    """Whether a file of ``recorded`` has gone: PoCL builds it again, its bytes may differ
    (LLVM's bitcode of one source was not byte-stable in test_kernel_cache), so the record is
    made again; kept, it would find the new file changed at the next build and remove it,
    each time (a rebuild on every render, found by tests/test_cache_damage.py)."""
    base = root()
    return not all(os.path.lexists(base / rel) for rel in recorded)


def entries_of(recorded: dict[str, list]) -> list[Path]:
    """The entry folders of the files in a build record."""
    base = root()
    return sorted({_entry_of(base, rel) for rel in recorded})


def remove(entries: list[Path]) -> None:
    """Remove PoCL entries (renamed aside first, so that a process building the same program
    at that moment never sees half a folder); one that is no folder is unlinked."""
    for entry in entries:
        if not _is_dir(entry):
            with contextlib.suppress(OSError):
                entry.unlink()
            continue
        aside = entry.with_name(f".{entry.name}.removed.{os.getpid()}.{time.monotonic_ns()}")
        with contextlib.suppress(OSError):
            entry.rename(aside)
            shutil.rmtree(aside, ignore_errors=True)


def sweep(entries: list[Path] | None = None) -> list[Path]:
    """Remove the :func:`unsound` ones of ``entries`` (default: all of :func:`root`'s, and what
    blocks an entry's folder) and return what was removed. Safe beside a process writing an
    entry: PoCL renames each file into place whole (pocl_file_util.c:206-277), so a file
    under its own name is never half written."""
    if entries is None:
        entries, bad = hash_folders(root())
    else:
        folders = dict.fromkeys(f for e in entries for f in (e.parent, e))
        bad = [f for f in folders if os.path.lexists(f) and not _is_dir(f)]
        entries = [e for e in entries if _is_dir(e)]
    bad += [entry for entry in entries if unsound(entry) is not None]
    remove(bad)
    return bad


def unsound(entry: Path) -> str | None:
    """Why PoCL would hang or abort on the entry folder ``entry``, or None: each thing in it
    a folder or a regular file, each ``*.bc`` whole bitcode (:func:`bitcode_problem`), each
    ``*.so`` a whole ELF file (:func:`elf_problem`). Links are not followed."""
    for name in _names(entry):
        path = entry / name
        try:
            info = os.lstat(path)
        except FileNotFoundError:
            continue  # removed meanwhile
        except OSError as exc:
            return f"{path}: {exc.strerror}"
        mode = info.st_mode
        if stat.S_ISDIR(mode):
            why = unsound(path)
            if why is not None:
                return why
        elif not stat.S_ISREG(mode):
            return f"{path}: not a regular file"
        elif name.endswith((".bc", ".so")):
            seen = (str(path), info.st_ino, info.st_size, info.st_mtime_ns)
            if seen in _SOUND:
                continue
            why = _checked(path, bitcode_problem if name.endswith(".bc") else elf_problem)
            if why is not None:
                return f"{path}: {why}"
            _SOUND.add(seen)
    return None


#: The files found whole in this process, by path, inode, size and mtime: a worker builds
#: many programs, each miss checking every entry, and PoCL never rewrites a file in place.
_SOUND: set[tuple[str, int, int, int]] = set()


def _checked(path: Path, check) -> str | None:
    """``check(f, size)`` on the regular file ``path``, opened without following a link or
    waiting on a FIFO put there meanwhile."""
    try:
        fd = os.open(path, os.O_RDONLY | os.O_NONBLOCK | os.O_NOFOLLOW | os.O_CLOEXEC)
    except FileNotFoundError:
        return None
    except OSError as exc:
        return exc.strerror or str(exc)
    with os.fdopen(fd, "rb") as f:
        info = os.fstat(fd)
        if not stat.S_ISREG(info.st_mode):
            return "not a regular file"
        try:
            return check(f, info.st_size)
        except (OSError, struct.error) as exc:
            return f"unreadable ({exc})"


def _read_at(f, offset: int, count: int) -> bytes:
    f.seek(offset)
    return f.read(count)


#: LLVM's bitcode magic, and the wrapper's (llvm/Bitcode/BitcodeReader.cpp,
#: ``isBitcodeWrapper``/``isRawBitcode``; LLVM's docs/BitCodeFormat.rst, "Bitcode Wrapper Format").
BITCODE_MAGIC, WRAPPER_MAGIC = b"BC\xc0\xde", b"\xde\xc0\x17\x0b"
#: The top-level blocks LLVM 5 and later write for a module: MODULE_BLOCK (8) and STRTAB_BLOCK
#: (23), besides IDENTIFICATION (13) and SYMTAB (25) (llvm/Bitcode/LLVMBitCodes.h, ``BlockIDs``).
_NEEDED_BLOCKS = {8: "module", 23: "string table"}


def bitcode_problem(f, size: int) -> str | None:
    """What keeps the bitcode file ``f`` of ``size`` bytes from being whole, or None.

    A bitcode file is its magic, then top-level blocks, each opening with ENTER_SUBBLOCK (abbrev
    id 1 in 2 bits), its block id (VBR-8), its abbrev width (VBR-4), alignment to 32 bits and
    its length in 32-bit words (docs/BitCodeFormat.rst, "Blocks"; bits are read from the low end
    of little-endian words). So the lengths say where each block ends: a file cut short ends
    inside one, or lacks the module or its string table. That reads a few bytes per block
    (of 4 blocks), not the file."""
    start, end = 0, size
    head = _read_at(f, 0, 20)
    if head[:4] == WRAPPER_MAGIC:
        if len(head) < 20:
            return "bitcode wrapper cut short"
        _, _, start, length, _ = struct.unpack("<5I", head)
        end = start + length
        if end > size:
            return f"bitcode wrapper says {end} bytes, the file has {size}"
        head = _read_at(f, start, 4)
    if head[:4] != BITCODE_MAGIC:
        return "no LLVM bitcode magic"
    pos, seen = start + 4, set()
    while pos < end:
        word = int.from_bytes(_read_at(f, pos, min(16, end - pos)), "little")
        if word & 3 != 1:
            return f"no block at byte {pos}"
        bit, block = _vbr(word, 2, 8)
        bit, _ = _vbr(word, bit, 4)
        bit = -(-bit // 32) * 32
        words = (word >> bit) & 0xFFFFFFFF
        pos += bit // 8 + 4 + 4 * words
        if pos > end:
            return f"block {block} ends at byte {pos}, the file at {end}"
        seen.add(block)
    missing = [name for block, name in _NEEDED_BLOCKS.items() if block not in seen]
    return f"no {' or '.join(missing)} block" if missing else None


def _vbr(word: int, bit: int, width: int) -> tuple[int, int]:
    """A VBR-``width`` number at ``bit`` of ``word``: the bit after it and its value."""
    value, shift, top = 0, 0, 1 << (width - 1)
    while True:
        chunk = (word >> bit) & ((1 << width) - 1)
        bit += width
        value |= (chunk & (top - 1)) << shift
        shift += width - 1
        if not chunk & top or shift > 32:
            return bit, value


#: Where the ELF header keeps the program and section header tables, by class (32, 64 bits):
#: struct formats from e_phoff to e_shnum (/usr/include/elf.h, ``Elf32_Ehdr``/``Elf64_Ehdr``),
#: then the offset and size fields of a program header (p_offset, p_filesz) and of a section
#: header (sh_type, sh_offset, sh_size).
_ELF = {
    1: ("IIIHHHHHH", 28, "4xI8xI", "4xI8xII"),
    2: ("QQIHHHHHH", 32, "8xQ16xQ", "4xI16xQQ"),
}
_SHT_NOBITS = 8


def elf_problem(f, size: int) -> str | None:
    """What keeps the ELF file ``f`` of ``size`` bytes from being whole, or None: its header,
    its program and section header tables, each segment's and section's bytes within the file
    (the section header table comes last in what the linker writes, so a cut-off file loses
    it; System V gABI, "ELF Header" and "Sections")."""
    head = _read_at(f, 0, 64)
    if head[:4] != b"\x7fELF" or len(head) < 6 or head[4] not in _ELF or head[5] not in (1, 2):
        return "no ELF header"
    if len(head) < (52, 64)[head[4] - 1]:
        return "ELF header cut short"
    order = "<" if head[5] == 1 else ">"
    fields, at, phdr, shdr = _ELF[head[4]]
    phoff, shoff, _, _, phentsize, phnum, shentsize, shnum, _ = struct.unpack_from(order + fields, head, at)
    for what, offset, entsize, count, layout in (
        ("program", phoff, phentsize, phnum, phdr),
        ("section", shoff, shentsize, shnum, shdr),
    ):
        if offset + entsize * count > size:
            return f"{what} headers end past the file's {size} bytes"
        table = _read_at(f, offset, entsize * count)
        for i in range(count):
            parts = struct.unpack_from(order + layout, table, i * entsize)
            kind, start, length = (None, *parts) if what == "program" else parts
            if kind != _SHT_NOBITS and start + length > size:
                return f"{what} {i} ends past the file's {size} bytes"
    return None
