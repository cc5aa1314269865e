"""Building the kernel: the OpenCL context, the scene-specialised source and an on-disk
cache of built programs keyed by a hash of the source and its defines.

On PoCL the cache holds a record per program, not its binary: PoCL keeps every build in
its own kernel cache, keyed by the source and options, and asking it for the binary costs
a second compile of the work-group function (measured: 1.08 s of a 3.4 s build of thesis
scene 1). Other platforms get the binary, checksummed.

Habit from PyOpenCL: one function makes every ``-D`` define (here written into the
source itself, so the hash covers them); a failed build says its options and where the
source was saved.
"""

from __future__ import annotations

import atexit
import contextlib
import hashlib
import json
import os
import shutil
import stat
import sys
import tempfile
import threading
import time
import warnings
from dataclasses import dataclass
from pathlib import Path

from csgcheck.reference_renderer import pocl_cache

KERNEL_DIR = Path(__file__).resolve().parent / "kernels"
INSTALL_HINT = (
    "no OpenCL platform found: install PoCL's CPU device (Debian: apt-get install pocl-opencl-icd "
    "ocl-icd-libopencl1; `make setup` does it) and check with `clinfo -l`"
)


#: Extra OpenCL build options for experiments (``$CSGCHECK_CL_OPTIONS``); part of the cache key.
EXTRA_OPTIONS = os.environ.get("CSGCHECK_CL_OPTIONS", "").split()

#: Keep program binaries in the cache even where the platform caches its builds itself
#: (``$CSGCHECK_KERNEL_BINARIES=1``): for a PoCL whose kernel cache is on, a cost without a gain.
KEEP_BINARIES_ENV = "CSGCHECK_KERNEL_BINARIES"


class OpenCLUnavailableError(RuntimeError):
    """No usable OpenCL platform or device; the message says what to install."""


class BuildError(RuntimeError):
    """The kernel did not compile; the message names the options and the saved source."""


def cache_dir() -> Path:
    """Where built programs are kept: ``$CSGCHECK_CACHE`` or ``~/.cache/csgcheck/kernels``."""
    root = os.environ.get("CSGCHECK_CACHE") or os.path.join(
        os.environ.get("XDG_CACHE_HOME", os.path.expanduser("~/.cache")), "csgcheck", "kernels"
    )
    return Path(root)


def source(defines: dict[str, str], files: list[str]) -> str:
    """The complete kernel source: the defines, then each file (headers inlined)."""
    lines = [f"#define {k} {v}" for k, v in sorted(defines.items())]
    parts = ["\n".join(lines)]
    for name in files:
        parts.append(f"/* ---- {name} ---- */\n" + (KERNEL_DIR / name).read_text())
    return "\n".join(parts) + "\n"


@dataclass
class Device:
    """An OpenCL context with one device and its queue."""

    context: object
    device: object
    queue: object

    @property
    def description(self) -> str:
        """The platform, its own version and the OpenCL version it implements, and the
        device: the platform version string is ``OpenCL<space><major.minor><space><platform-
        specific information>`` (OpenCL 1.2 specification, table 4.1, CL_PLATFORM_VERSION),
        e.g. "Portable Computing Language PoCL 3.1+debian (OpenCL 3.0): pthread-haswell-AMD
        EPYC"."""
        d = self.device
        version = d.platform.version.split()
        opencl = version[1] if len(version) > 1 else "?"
        platform = " ".join([d.platform.name, *version[2:4]])
        return f"{platform} (OpenCL {opencl}): {d.name}"


_lock = threading.Lock()
_devices: dict[str, Device] = {}
_programs: dict[tuple[str, str], object] = {}


def _prepare_caches() -> None:
    """Make both caches usable before PoCL reads ``$POCL_CACHE_DIR``: csgcheck's
    (:func:`cache_dir`) and PoCL's (csgcheck's own ``pocl`` folder in it, :func:`.pocl_cache.own`,
    or the user's).

    PoCL finds no device at all where it cannot make its cache folder (PoCL 3.1
    lib/CL/pocl_cache.c:506-521, ``pocl_cache_init_topdir`` failing, which
    lib/CL/devices/devices.c:492 turns into CL_DEVICE_NOT_FOUND), so a cache folder that cannot
    be made or written (``/dev/null/x``, a path under a regular file, in ``/proc``, a read-only
    mount) would stop every render. A cache only saves time, a render's pixels do not depend on
    it: the render goes on with each unusable cache replaced by a temporary folder for this run
    (its processes too: the variables are set, so the engine's workers inherit them; removed at
    exit) and one warning line, as pip does with a cache folder it cannot write ("The cache has
    been disabled", pip 23.2.1 pip/_internal/cli/base_command.py:161-171). csgcheck's own ``pocl`` folder, where
    something other than a folder lies in its place, is removed and made again."""
    own_pocl = "POCL_CACHE_DIR" not in os.environ
    why = _unusable(cache_dir())
    if why is not None:
        _warn(f"kernel cache {cache_dir()} is unusable ({why}): kernels are built uncached for this run")
        os.environ["CSGCHECK_CACHE"] = str(_temporary_folder() / "kernels")
    pocl_cache.own(cache_dir())
    if own_pocl and os.path.lexists(pocl_cache.root()) and not pocl_cache.root().is_dir():
        _discard(pocl_cache.root())
    why = _unusable(pocl_cache.root())
    if why is not None:
        _warn(f"PoCL's kernel cache {pocl_cache.root()} is unusable ({why}): PoCL builds uncached for this run")
        os.environ["POCL_CACHE_DIR"] = str(_temporary_folder() / "pocl")


def _unusable(folder: Path) -> str | None:
    """Why ``folder`` cannot hold a cache (it cannot be made, or a file cannot be written in
    it), or None."""
    try:
        folder.mkdir(parents=True, exist_ok=True)
        fd, probe = tempfile.mkstemp(prefix=".probe.", dir=folder)
        os.close(fd)
        os.unlink(probe)
    except FileExistsError:
        return "not a folder"
    except OSError as exc:
        return exc.strerror or type(exc).__name__
    return None


_temporary: list[Path] = []


def _temporary_folder() -> Path:
    """This process's temporary cache folder, removed when it exits."""
    if not _temporary:
        _temporary.append(Path(tempfile.mkdtemp(prefix="csgcheck-cache-")))
        atexit.register(shutil.rmtree, _temporary[0], ignore_errors=True)
    return _temporary[0]


def _warn(message: str) -> None:
    print(f"csgcheck: warning: {message}", file=sys.stderr, flush=True)


def get_device(spec: str | None = None) -> Device:
    """The OpenCL device: ``spec`` is ``PLATFORM:DEVICE`` indices (default: PoCL's CPU,
    else the first device). Raises :class:`OpenCLUnavailableError` with what to install."""
    key = spec or ""
    with _lock:
        if key in _devices:
            return _devices[key]
        try:
            import pyopencl as cl
        except ImportError as exc:  # pragma: no cover - the venv always has it
            raise OpenCLUnavailableError(f"pyopencl is not installed ({exc}); run `make setup`") from None
        _prepare_caches()  # before PoCL reads $POCL_CACHE_DIR, at the platform's first query
        try:
            platforms = cl.get_platforms()
        except cl.Error:
            platforms = []
        if not platforms:
            raise OpenCLUnavailableError(INSTALL_HINT)
        if spec:
            try:
                pi, di = (int(x) for x in spec.split(":"))
                dev = platforms[pi].get_devices()[di]
            except (ValueError, IndexError, cl.Error):
                listing = "; ".join(
                    f"{i}:{j} {d.name}" for i, p in enumerate(platforms) for j, d in enumerate(p.get_devices())
                )
                raise OpenCLUnavailableError(
                    f"no OpenCL device '{spec}', expected PLATFORM:DEVICE, one of: {listing}"
                ) from None
        else:
            pocl = [p for p in platforms if "Portable Computing Language" in p.name]
            found = (pocl or platforms)[0].get_devices()
            if not found:  # PoCL lists none where it cannot make its cache folder (devices.c:492)
                raise OpenCLUnavailableError(f"{INSTALL_HINT} (the platform lists no device)")
            dev = found[0]
        ctx = cl.Context([dev])
        device = Device(ctx, dev, cl.CommandQueue(ctx))
        _devices[key] = device
        return device


#: The cache entry's header: the sha256 of the binary that follows it.
_CHECKSUM_BYTES = 32


def _options() -> list[str]:
    """The build options: OpenCL C 1.2, and no warnings (``-w``, OpenCL 1.2 section
    5.6.4.4): on a CPU without AVX-512, PoCL 3.1's clang warns of each 512-bit vector
    argument that it "changes the ABI" (hundreds in an fp64 build, whose packets are
    double8) and prints "N warnings generated." to the process's standard error, outside
    the build log; caller and callee are compiled together, so the ABI is the same on
    both sides. Errors still fail the build with their log (:class:`BuildError`)."""
    return ["-cl-std=CL1.2", "-w", *EXTRA_OPTIONS]


def _digest(device: Device, src: str) -> str:
    """The cache key of ``src`` built for ``device``: a hash of the device, the options and
    the source (whose defines are written into it)."""
    parts = [device.device.name, device.device.platform.version, " ".join(_options()), src]
    return hashlib.sha256("\0".join(parts).encode()).hexdigest()


def platform_caches_builds(device: Device) -> bool:
    """Whether the platform keeps built programs itself, so that the cache needs only a
    record of each: PoCL with its kernel cache on. That cache is on (in Debian's build: a
    second build of thesis scene 1's source took 0.05 s against 1.2 s) unless
    ``$POCL_KERNEL_CACHE`` is set to a value not starting with 1 (PoCL 3.1
    lib/CL/pocl_runtime_config.c:85-91, pocl_cache.c:453), is keyed by the source and
    options (pocl_cache.c:364-400, ``build_program_compute_hash``) and writes each entry
    to a temporary file renamed into place (lib/CL/pocl_file_util.c:206-277), so a killed
    run leaves no broken entry. ``$CSGCHECK_KERNEL_BINARIES=1`` keeps binaries anyway."""
    if os.environ.get(KEEP_BINARIES_ENV, "").startswith("1"):
        return False
    if "Portable Computing Language" not in device.device.platform.name:
        return False
    setting = os.environ.get("POCL_KERNEL_CACHE")
    return setting is None or setting.startswith("1")


def _entry(device: Device, digest: str) -> Path:
    """The cache entry of a program: a record (``.built``) where the platform keeps the
    build, else the checksummed binary (``.bin``)."""
    return cache_dir() / f"{digest}.{'built' if platform_caches_builds(device) else 'bin'}"


def is_cached(device: Device, src: str) -> bool:
    """Whether ``src`` is built already (in this process, or on disk): its build costs nothing."""
    digest = _digest(device, src)
    with _lock:
        if (str(id(device.context)), digest) in _programs:
            return True
    return _is_regular(_entry(device, digest))


def build(device: Device, src: str, warm_up=None) -> tuple[object, bool]:
    """The built program for ``src`` and whether it came from a cache (memory or disk).

    ``warm_up(cl, device, program)``, if given, runs once after a program is built or
    loaded (a first launch, so that PoCL's compile of the work-group function counts as
    build time). A damaged disk entry (truncated, or not what its checksum says) is
    removed and rebuilt: PoCL crashes the process on a broken binary, so an entry is
    only loaded after its checksum is verified.
    """
    import pyopencl as cl

    # the compiler's remarks are not the user's business (PoCL on a CPU without AVX-512
    # warns that the packet tracer's 8- and 16-wide vectors change the ABI); a failed build
    # still names its saved source (_compile). For the whole process: the warnings module's
    # catch_warnings "is not thread-safe" (Python's documentation of it), and a worker of
    # the engine builds on several threads at once
    warnings.filterwarnings("ignore", category=cl.CompilerWarning)
    options = _options()
    digest = _digest(device, src)
    mem_key = (str(id(device.context)), digest)
    with _lock:
        if mem_key in _programs:
            return _programs[mem_key], True
    with _one_build_at_a_time(digest):
        with _lock:  # another thread of this process may have built it while this one waited
            if mem_key in _programs:
                return _programs[mem_key], True
        program, cached = _on_big_stack(lambda: _build_or_load(cl, device, src, digest, options, warm_up))
    with _lock:
        _programs[mem_key] = program
    return program, cached


def lock_folders() -> list[Path]:
    """The folders a build writes into, each holding the build's lock: csgcheck's cache
    (:func:`cache_dir`) and, where the platform keeps builds, PoCL's (``$POCL_CACHE_DIR``,
    :func:`.pocl_cache.root`). The two are set apart (a test's or a user's own
    ``$CSGCHECK_CACHE`` beside a shared ``$POCL_CACHE_DIR``): a lock in the first alone let two
    processes build one source into one PoCL cache at once (CI, stop 46: "1 error generated",
    a kernel build failed with an empty log). Sorted, so that every process takes them in
    one order."""
    folders = {cache_dir()}
    if os.environ.get("POCL_CACHE_DIR"):
        folders.add(pocl_cache.root())
    return sorted(folders)


@contextlib.contextmanager
def _one_build_at_a_time(digest: str):
    """Hold the lock of one program across processes (``flock`` on ``<digest>.lock`` in each
    of :func:`lock_folders`) while it is built or loaded: the engine's workers start on scenes
    of the same program together, and two PoCL builds of one source into the same kernel cache
    race (found by fuzzing on 2 workers with a fresh ``$POCL_CACHE_DIR``: "Final linking of
    kernel render failed", then a rebuild); each also costs a core. The second to come
    waits, then finds the build done. Where no lock file can be made (a read-only folder),
    that folder's lock is skipped, as before."""
    with contextlib.ExitStack() as held:
        for folder in lock_folders():
            held.enter_context(_folder_lock(folder / f"{digest}.lock"))
        yield


@contextlib.contextmanager
def _folder_lock(path: Path):
    """An exclusive ``flock`` on ``path`` while the block runs; none where it cannot be made.
    Only a regular file is locked: something else in its place (a FIFO, whose opening would
    wait for a writer; a link) is removed and the lock file made again."""
    import fcntl

    fd = None
    for _ in range(2):
        try:
            path.parent.mkdir(parents=True, exist_ok=True)
            fd = _open_regular(path, os.O_CREAT | os.O_RDWR)
        except OSError:
            fd = None
        if fd is not None:
            break
        _discard_unless_regular(path)  # never another process's lock file
    if fd is None:
        yield
        return
    try:
        fcntl.flock(fd, fcntl.LOCK_EX)
        yield
    finally:
        os.close(fd)  # and with it the lock


#: Stack of the thread a kernel is built on. PoCL's LLVM recurses deeply on a large kernel,
#: and a thread's default stack (8 MB here) overflowed building the generic program in a
#: Dask worker's thread: a segmentation fault, where the main thread built it (measured on
#: generated scene 7 of seed 5; csgcheck/harness/fuzz/generate.py). Only the pages touched are committed.
BUILD_STACK_BYTES = 512 << 20


def _on_big_stack(fn):
    """``fn()`` on a thread of :data:`BUILD_STACK_BYTES` of stack, its result or exception."""
    out: dict[str, object] = {}

    def run() -> None:
        try:
            out["value"] = fn()
        except BaseException as exc:  # handed to the caller's thread
            out["error"] = exc

    previous = threading.stack_size(BUILD_STACK_BYTES)
    try:
        worker = threading.Thread(target=run, name="csgcheck-kernel-build", daemon=True)
        worker.start()
    finally:
        threading.stack_size(previous)
    worker.join()
    if "error" in out:
        raise out["error"]
    return out["value"]


def _build_or_load(cl, device: Device, src: str, digest: str, options: list[str], warm_up) -> tuple[object, bool]:
    """The program from the disk cache or built (and stored), warmed up once."""
    path = _entry(device, digest)
    if path.suffix == ".built":
        return _build_recorded(cl, device, src, digest, options, warm_up, path)
    program, cached = None, False
    binary = _load(path)
    if binary is not None:
        try:
            program = cl.Program(device.context, [device.device], [binary]).build()
            cached = True
        except cl.Error:
            program = None
    if program is None:
        program = _compile(cl, device, src, digest, options)
        _store(path, program.get_info(cl.program_info.BINARIES)[0])
    if warm_up is not None:
        warm_up(cl, device, program)
    return program, cached


def _build_recorded(cl, device: Device, src: str, digest: str, options: list[str], warm_up, path: Path):
    """Build from source where the platform keeps its builds (it serves a program it has
    built from its own cache), then record the build: ``cached`` says the record was there.

    The record lists the files of the PoCL entries the build used (:mod:`.pocl_cache`); an
    entry whose recorded file has changed since is removed before the build, so that PoCL
    builds it again instead of aborting the process on it, and so is one of its entries that
    is :func:`.pocl_cache.unsound` (a FIFO for ``last_accessed``, a kernel file added since).
    Without a whole record every entry is checked so (:func:`.pocl_cache.sweep`): the one PoCL
    would serve this source from is not known (its name is a hash of the preprocessed source,
    pocl_cache.c:363-441)."""
    recorded = _recorded_files(path, digest)
    if recorded:
        broken = pocl_cache.damaged(recorded)
        pocl_cache.remove(broken)
        swept = pocl_cache.sweep(pocl_cache.entries_of(recorded))
        if broken or swept or pocl_cache.missing(recorded):
            recorded = None
    elif pocl_cache.sweep():  # no record vouches for an entry: PoCL may serve this build from any
        recorded = None
    cached = recorded is not None
    t0 = time.time()
    program = _compile(cl, device, src, digest, options)
    if warm_up is not None:
        warm_up(cl, device, program)
    if not recorded:
        files = pocl_cache.manifest(pocl_cache.touched_since(t0))
        _store(path, json.dumps({"digest": digest, "pocl": files}, sort_keys=True).encode())
    return program, cached


def _recorded_files(path: Path, digest: str) -> dict[str, list] | None:
    """The PoCL files a build record lists ({} for a record of before issue 23, which lists
    none), or None where there is no whole record of ``digest`` (a record that is no JSON
    object of that digest, or whose files are not ``path: [size, sha256]``, is removed)."""
    data = _load(path)
    if data is None:
        return None
    try:
        record = json.loads(data)
    except (UnicodeDecodeError, json.JSONDecodeError):
        record = None
    if not isinstance(record, dict) or record.get("digest") != digest:
        _discard(path)
        return None
    files = record.get("pocl", {})
    if not isinstance(files, dict) or not all(_is_size_and_hash(v) for v in files.values()):
        _discard(path)
        return None
    return files


def _is_size_and_hash(value: object) -> bool:
    return isinstance(value, list) and len(value) == 2 and isinstance(value[0], int) and isinstance(value[1], str)


def _compile(cl, device: Device, src: str, digest: str, options: list[str]):
    """``src`` built from source; a failure raises :class:`BuildError` naming the options
    and the saved source."""
    try:
        return cl.Program(device.context, src).build(options=options)
    except cl.Error as exc:
        saved = Path(tempfile.gettempdir()) / f"csgcheck-kernel-{digest[:12]}.cl"
        saved.write_text(src)
        raise BuildError(
            f"kernel build failed (options {' '.join(options)}, source saved as {saved}):\n{exc}"
        ) from None


def _load(path: Path) -> bytes | None:
    """The binary of a cache entry whose checksum holds, else None (a damaged entry is
    removed so that the rebuild replaces it). Only a regular file is read
    (:func:`_read_regular`)."""
    data = _read_regular(path)
    if data is None:
        return None
    body = data[_CHECKSUM_BYTES:]
    if len(data) > _CHECKSUM_BYTES and hashlib.sha256(body).digest() == data[:_CHECKSUM_BYTES]:
        return body
    _discard(path)
    return None


def _open_regular(path: Path, flags: int = os.O_RDONLY) -> int | None:
    """A descriptor of ``path`` where it is a regular file, None where it is something else
    (a FIFO, a device, a folder, a link: none is followed or waited on, ``O_NOFOLLOW`` and
    ``O_NONBLOCK``, open(2)); OSError where it cannot be opened."""
    fd = os.open(path, flags | os.O_NOFOLLOW | os.O_NONBLOCK | os.O_CLOEXEC, 0o644)
    if stat.S_ISREG(os.fstat(fd).st_mode):
        return fd
    os.close(fd)
    return None


def _read_regular(path: Path) -> bytes | None:
    """The bytes of the regular file ``path``; None where there is none. Anything else in its
    place (a FIFO, whose opening or reading would wait for ever; a device such as /dev/zero,
    endless; a folder; a link) is removed, so that the rebuild can store a good entry there."""
    try:
        fd = _open_regular(path)
    except OSError:  # gone, a link (ELOOP), an unreadable file
        fd = None
    if fd is None:
        _discard_unless_regular(path)
        return None
    with os.fdopen(fd, "rb") as f:
        try:
            return f.read()
        except OSError:
            return None


def _is_regular(path: Path) -> bool:
    """Whether ``path`` is a regular file itself (not a link to one)."""
    try:
        return stat.S_ISREG(os.lstat(path).st_mode)
    except OSError:
        return False


def _discard_unless_regular(path: Path) -> None:
    """:func:`_discard` what is at ``path`` unless it is a regular file (that one, unreadable
    to this process, may be another's)."""
    if os.path.lexists(path) and not _is_regular(path):
        _discard(path)


def _discard(path: Path) -> None:
    """Remove whatever is at ``path`` (a folder with what is in it), if anything."""
    with contextlib.suppress(OSError):
        if stat.S_ISDIR(os.lstat(path).st_mode):
            shutil.rmtree(path, ignore_errors=True)
        else:
            path.unlink()


def _store(path: Path, binary: bytes) -> None:
    """Write a cache entry (checksum, then binary) through a unique temporary file."""
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
        try:
            with os.fdopen(fd, "wb") as f:
                f.write(hashlib.sha256(binary).digest() + binary)
            os.replace(tmp, path)
        except OSError:
            os.unlink(tmp)
            raise
    except OSError:
        pass  # a read-only cache only costs a rebuild
