"""The kernel cache survives any damage (issue 40): each kind of file in csgcheck's cache and
in PoCL's entry of a build, cut short, changed, emptied, or replaced by a FIFO, a folder, a link
to /dev/zero (or, a folder, by a file), with the build record lost or garbled besides, and the
render still works, draws the same picture and leaves a cache whose next render is a hit.

Before: a FIFO as the record hung the render (it was read with ``Path.read_bytes``), a
``program.bc`` cut short with its record gone aborted every later render (PoCL asserting,
pocl_llvm_build.cc:637-638, exit 134), a cache folder that could not be made ended in an
IndexError (PoCL lists no device without its cache folder).

PoCL's builds are slow (seconds each), so the cache is built once (:func:`pristine`) and each
case copies it, damages the copy and renders it twice; the cases here are a chosen few of every
kind of file and of damage. ``python tools/cache_damage_fuzz.py --seed S --count N`` runs N
seeded ones of all (:func:`seeded_cases`)."""

from __future__ import annotations

import enum
import hashlib
import os
import random
import shutil
import subprocess
import sys
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import pytest

from tests.conftest import ROOT

#: A render's time limit: a build takes seconds, a hang takes this long to fail.
RENDER_TIMEOUT_S = 120


class Damage(enum.Enum):
    """What is done to a file (or a folder) of the cache."""

    TRUNCATE = "truncate"  # its first third kept
    FLIP = "flip"  # 64 bytes in its middle inverted
    EMPTY = "empty"
    FIFO = "fifo"
    FOLDER = "folder"  # a folder with a file in it
    DEV_ZERO = "dev-zero"  # a link to /dev/zero
    GARBLE = "garble"  # a record whose checksum holds over bytes that are no JSON
    DELETE = "delete"
    FILE = "file"  # a folder replaced by a regular file


#: Damage that a regular file can take, and a folder.
FILE_DAMAGE = (Damage.TRUNCATE, Damage.FLIP, Damage.EMPTY, Damage.FIFO, Damage.FOLDER, Damage.DEV_ZERO, Damage.DELETE)
FOLDER_DAMAGE = (Damage.FILE, Damage.FIFO, Damage.DEV_ZERO, Damage.DELETE)


def _one(paths: list[Path], what: str) -> Path:
    assert len(paths) == 1, f"expected one {what}, found {paths}"
    return paths[0]


#: The files of a built cache, by name: where each is in a cache folder (PoCL's in its ``pocl``).
TARGETS: dict[str, Callable[[Path], Path]] = {
    "record": lambda c: _one(list(c.glob("*.built")), "build record"),
    "binary": lambda c: _one(list(c.glob("*.bin")), "program binary"),
    "lock": lambda c: _one(list(c.glob("*.lock")), "lock"),
    "pocl-lock": lambda c: _one(list((c / "pocl").glob("*.lock")), "lock in PoCL's cache"),
    "program.bc": lambda c: _one(list((c / "pocl").rglob("program.bc")), "program.bc"),
    "kernel.so": lambda c: _one(list((c / "pocl").rglob("*.so")), "kernel's shared object"),
    "last_accessed": lambda c: _one(list((c / "pocl").rglob("last_accessed")), "last_accessed"),
    "entry": lambda c: _one(list((c / "pocl").rglob("program.bc")), "program.bc").parent,
    "pocl": lambda c: c / "pocl",
}
FOLDERS = {"entry", "pocl"}


class Mode(enum.Enum):
    """How csgcheck keeps a build: a record beside PoCL's cache, or the binary."""

    RECORD = "record"
    BINARY = "binary"  # $CSGCHECK_KERNEL_BINARIES=1, as on a platform that keeps no builds


@dataclass(frozen=True)
class Case:
    """One damaged cache: each (target, damage) applied in turn to a copy of the pristine one."""

    mode: Mode
    damages: tuple[tuple[str, Damage], ...]

    @property
    def name(self) -> str:
        return "+".join(f"{t}:{d.value}" for t, d in self.damages) + ("" if self.mode is Mode.RECORD else "/bin")


def _remove(path: Path) -> None:
    if path.is_dir() and not path.is_symlink():
        shutil.rmtree(path)
    elif os.path.lexists(path):
        path.unlink()


def damage(path: Path, kind: Damage) -> None:
    """Do ``kind`` to ``path``."""
    if kind in (Damage.TRUNCATE, Damage.FLIP, Damage.EMPTY):
        data = path.read_bytes()
        if kind is Damage.TRUNCATE:
            data = data[: len(data) // 3]
        elif kind is Damage.FLIP:
            mid = len(data) // 2
            data = data[:mid] + bytes(b ^ 0xFF for b in data[mid : mid + 64]) + data[mid + 64 :]
        else:
            data = b""
        path.write_bytes(data)
        return
    if kind is Damage.GARBLE:
        body = b'{"digest": "0123'  # the checksum (build._store's header) holds; the JSON does not
        path.write_bytes(hashlib.sha256(body).digest() + body)
        return
    _remove(path)
    if kind is Damage.FIFO:
        os.mkfifo(path)
    elif kind is Damage.FOLDER:
        path.mkdir()
        (path / "inside").write_bytes(b"x")
    elif kind is Damage.DEV_ZERO:
        path.symlink_to("/dev/zero")
    elif kind is Damage.FILE:
        path.write_bytes(b"not a folder")


def render(cache: Path, out: Path, mode: Mode) -> subprocess.CompletedProcess:
    """``csgcheck render goruntu2 --size 40x25`` with ``cache`` as csgcheck's cache (and PoCL's
    in it); a hang fails the test."""
    env = {k: v for k, v in os.environ.items() if k not in ("POCL_CACHE_DIR", "CSGCHECK_KERNEL_BINARIES")}
    env["CSGCHECK_CACHE"] = str(cache)
    if mode is Mode.BINARY:
        env["CSGCHECK_KERNEL_BINARIES"] = "1"
    cmd = [sys.executable, "-m", "csgcheck", "render", "goruntu2", "--size", "40x25", "-o", str(out)]
    try:
        return subprocess.run(cmd, env=env, capture_output=True, text=True, timeout=RENDER_TIMEOUT_S, cwd=ROOT)
    except subprocess.TimeoutExpired:
        pytest.fail(f"the render hung (over {RENDER_TIMEOUT_S} s) on the cache {cache}")


@dataclass(frozen=True)
class Pristine:
    """A cache built once, and the picture rendered with it."""

    cache: Path
    png: bytes


def build_pristine(folder: Path, mode: Mode) -> Pristine:
    """A fresh cache in ``folder``, built by one render, whose picture is kept (that an
    undamaged cache makes a hit is test_kernel_cache's)."""
    cache = folder / "cache"
    first = render(cache, folder / "first.png", mode)
    assert first.returncode == 0, first.stderr
    return Pristine(cache, (folder / "first.png").read_bytes())


def check_case(case: Case, pristine: Pristine, work: Path) -> None:
    """Copy the pristine cache, damage it as ``case`` says, render twice: the first render
    draws the same picture without a traceback, the second is a hit (the cache repaired)."""
    cache = work / "cache"
    shutil.copytree(pristine.cache, cache, symlinks=True)
    for target, kind in case.damages:
        damage(TARGETS[target](cache), kind)
    first = render(cache, work / "first.png", case.mode)
    assert first.returncode == 0, f"{case.name}: exit {first.returncode}\n{first.stderr}"
    assert "Traceback" not in first.stderr, first.stderr
    assert (work / "first.png").read_bytes() == pristine.png, f"{case.name}: another picture"
    second = render(cache, work / "second.png", case.mode)
    assert second.returncode == 0, f"{case.name}: exit {second.returncode}\n{second.stderr}"
    assert "build cached" in second.stdout, f"{case.name}: the cache was not repaired\n{second.stdout}"
    assert (work / "second.png").read_bytes() == pristine.png


def all_cases() -> list[Case]:
    """Every damage of every file alone, in its mode, and with the record lost or garbled
    besides where the damage is to PoCL's entry (then no record vouches for it), but for bytes
    changed inside a well-formed file of PoCL's with no record: only a record can tell those
    (pocl_cache.unsound checks a file's form, not its contents)."""
    out = []
    for target in TARGETS:
        mode = Mode.BINARY if target == "binary" else Mode.RECORD
        kinds = FOLDER_DAMAGE if target in FOLDERS else FILE_DAMAGE + ((Damage.GARBLE,) if target == "record" else ())
        for kind in kinds:
            out.append(Case(mode, ((target, kind),)))
            if target in ("program.bc", "kernel.so", "last_accessed", "entry") and kind is not Damage.FLIP:
                out += [Case(mode, (("record", lost), (target, kind))) for lost in (Damage.DELETE, Damage.GARBLE)]
    return out


def seeded_cases(seed: int, count: int) -> list[Case]:
    """``count`` of :func:`all_cases`, drawn with ``seed``."""
    cases = all_cases()
    return random.Random(seed).sample(cases, min(count, len(cases)))


#: The cases of ``make test``: each kind of file and each kind of damage at least once, the
#: record lost beside damage to PoCL's entry (the issue's abort), a FIFO or a link to /dev/zero
#: where a hang was. Damage to files that do not depend on one another is done in one case, and
#: only a few cases remove PoCL's entry (each then costs a compile), to keep within a minute.
SUITE = [
    Case(Mode.RECORD, (("record", Damage.FIFO), ("lock", Damage.FIFO), ("pocl-lock", Damage.DEV_ZERO))),
    Case(Mode.RECORD, (("record", Damage.DELETE), ("program.bc", Damage.TRUNCATE))),
    Case(Mode.RECORD, (("record", Damage.GARBLE), ("kernel.so", Damage.TRUNCATE))),
    Case(Mode.RECORD, (("record", Damage.DEV_ZERO), ("program.bc", Damage.FIFO))),
    Case(Mode.RECORD, (("record", Damage.FOLDER), ("entry", Damage.FILE))),
    Case(Mode.RECORD, (("program.bc", Damage.FLIP), ("kernel.so", Damage.EMPTY))),
    Case(Mode.RECORD, (("last_accessed", Damage.FIFO),)),
    Case(Mode.RECORD, (("pocl", Damage.FILE),)),
    Case(Mode.BINARY, (("binary", Damage.FIFO),)),
]


@pytest.fixture(scope="module")
def pristine(tmp_path_factory) -> Callable[[Mode], Pristine]:
    """The pristine cache of each mode, built at its first use."""
    built: dict[Mode, Pristine] = {}

    def get(mode: Mode) -> Pristine:
        if mode not in built:
            built[mode] = build_pristine(tmp_path_factory.mktemp(f"pristine-{mode.value}"), mode)
        return built[mode]

    return get


@pytest.mark.parametrize("case", SUITE, ids=lambda c: c.name)
def test_a_damaged_cache_is_repaired(case, pristine, tmp_path):
    check_case(case, pristine(case.mode), tmp_path)


def test_the_suite_covers_every_file_and_damage():
    """Each file of the cache and each kind of damage is in :data:`SUITE`, and every case of
    it is one of :func:`all_cases` (which the longer run draws from)."""
    assert {t for c in SUITE for t, _ in c.damages} == set(TARGETS)
    assert {d for c in SUITE for _, d in c.damages} == set(Damage)
    assert {pair for c in SUITE for pair in c.damages} <= {pair for c in all_cases() for pair in c.damages}


def _unusable_render(tmp_path: Path, **env_changes: str) -> subprocess.CompletedProcess:
    env = {k: v for k, v in os.environ.items() if k not in ("POCL_CACHE_DIR", "CSGCHECK_KERNEL_BINARIES")}
    cmd = [sys.executable, "-m", "csgcheck", "render", "goruntu2", "--size", "40x25", "-o", str(tmp_path / "u.png")]
    try:
        return subprocess.run(
            cmd, env={**env, **env_changes}, capture_output=True, text=True, timeout=RENDER_TIMEOUT_S, cwd=ROOT
        )
    except subprocess.TimeoutExpired:
        pytest.fail(f"the render hung (over {RENDER_TIMEOUT_S} s)")


@pytest.mark.parametrize("which", ["csgcheck", "pocl"])
def test_an_unusable_cache_folder_is_one_warning_and_the_render_works(which, pristine, tmp_path):
    """``$CSGCHECK_CACHE=/dev/null/x`` ended in an IndexError (PoCL lists no device where it
    cannot make its cache folder, and csgcheck put PoCL's in its own); a ``$POCL_CACHE_DIR``
    that is a regular file the same. A cache only saves time: the render goes on uncached,
    draws the same picture and says so in one warning line, exit 0."""
    blocker = tmp_path / "a-file"
    blocker.write_text("not a folder")
    if which == "csgcheck":
        result = _unusable_render(tmp_path, CSGCHECK_CACHE="/dev/null/x")
        named = "kernel cache /dev/null/x is unusable (Not a directory)"
    else:
        result = _unusable_render(tmp_path, CSGCHECK_CACHE=str(tmp_path / "cache"), POCL_CACHE_DIR=str(blocker))
        named = f"PoCL's kernel cache {blocker} is unusable (not a folder)"
    assert result.returncode == 0, result.stderr
    assert "Traceback" not in result.stderr
    warnings = [line for line in result.stderr.splitlines() if line.strip()]
    assert len(warnings) == 1 and warnings[0].startswith(f"csgcheck: warning: {named}"), result.stderr
    assert (tmp_path / "u.png").read_bytes() == pristine(Mode.RECORD).png
    assert blocker.read_text() == "not a folder"  # a folder the user named is never removed


def test_which_cache_folders_are_unusable(tmp_path):
    """What :func:`build._unusable` says of a folder: it cannot be made under a regular file,
    in /proc, where a file is; a folder that can be written is usable (run as root here,
    so a folder without write permission cannot be tried)."""
    from csgcheck.reference_renderer import build

    (tmp_path / "file").write_text("x")
    assert build._unusable(tmp_path / "file" / "cache") == "Not a directory"
    assert build._unusable(tmp_path / "file") == "not a folder"
    assert build._unusable(Path("/proc/csgcheck-cache")) is not None
    assert build._unusable(tmp_path / "new" / "cache") is None
    assert list((tmp_path / "new" / "cache").iterdir()) == []  # the probe leaves nothing


def _pristine_files(pristine: Pristine) -> tuple[bytes, bytes]:
    return TARGETS["program.bc"](pristine.cache).read_bytes(), TARGETS["kernel.so"](pristine.cache).read_bytes()


def test_the_form_checks_find_every_cut_and_pass_the_whole_files(pristine):
    """PoCL's ``program.bc`` and kernel ``.so`` as PoCL 3.1 wrote them pass
    (:func:`.pocl_cache.bitcode_problem`, :func:`.pocl_cache.elf_problem`); each of them cut
    short at any of 400 lengths and at each of its first 80 does not: that is
    what no record can tell PoCL otherwise, and what made it abort."""
    import io

    from csgcheck.reference_renderer import pocl_cache

    bitcode, elf = _pristine_files(pristine(Mode.RECORD))
    assert pocl_cache.bitcode_problem(io.BytesIO(bitcode), len(bitcode)) is None
    assert pocl_cache.elf_problem(io.BytesIO(elf), len(elf)) is None
    for data, check in ((bitcode, pocl_cache.bitcode_problem), (elf, pocl_cache.elf_problem)):
        cuts = sorted(set(random.Random(40).sample(range(len(data)), 400)) | set(range(0, 80)) | {len(data) - 4})
        passing = [n for n in cuts if check(io.BytesIO(data[:n]), n) is None]
        assert passing == [], f"{check.__name__} passes {data[:4]!r} cut to {passing[:5]}"
    # the bitcode wrapper (docs/BitCodeFormat.rst): its offset and size are honoured
    wrapped = pocl_cache.WRAPPER_MAGIC + (0).to_bytes(4, "little") + (20).to_bytes(4, "little")
    wrapped += len(bitcode).to_bytes(4, "little") + (0).to_bytes(4, "little") + bitcode
    assert pocl_cache.bitcode_problem(io.BytesIO(wrapped), len(wrapped)) is None
    assert pocl_cache.bitcode_problem(io.BytesIO(wrapped[:-8]), len(wrapped) - 8) is not None
