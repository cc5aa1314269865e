"""The on-disk cache of built kernels survives damage (issue 9): an entry that is
truncated or altered is detected by its checksum, removed and rebuilt, never handed to
PoCL (which crashes the process on a broken binary). On PoCL, whose own kernel cache keeps
every build, the cache holds a record per program instead of its binary."""

from __future__ import annotations

import hashlib
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from tests.conftest import ROOT


def _render(cache: Path, out: Path, **env_changes: str) -> subprocess.CompletedProcess:
    env = dict(os.environ, CSGCHECK_CACHE=str(cache), **env_changes)
    cmd = [sys.executable, "-m", "csgcheck", "render", "goruntu2", "--size", "40x25", "-o", str(out)]
    return subprocess.run(cmd, env=env, capture_output=True, text=True, timeout=300, cwd=ROOT)


def _entry_ok(path: Path) -> bool:
    data = path.read_bytes()
    return len(data) > 32 and hashlib.sha256(data[32:]).digest() == data[:32]


#: Binaries in the cache, as on a platform that keeps no builds.
BINARIES = {"CSGCHECK_KERNEL_BINARIES": "1"}


@pytest.fixture(scope="module")
def built_binary(tmp_path_factory) -> tuple[Path, Path]:
    """A cache that one render has filled with its program's binary, and that render's
    picture: built once for the module, each damage test damages a copy (a build costs
    seconds)."""
    folder = tmp_path_factory.mktemp("built-binary")
    first = _render(folder / "cache", folder / "a.png", **BINARIES)
    assert first.returncode == 0, first.stderr
    (entry,) = (folder / "cache").glob("*.bin")
    assert _entry_ok(entry)
    return folder / "cache", folder / "a.png"


@pytest.mark.parametrize("damage", ["truncated", "flipped", "empty"])
def test_damaged_cache_entry_is_rebuilt(tmp_path, damage, built_binary):
    cache = tmp_path / "cache"
    shutil.copytree(built_binary[0], cache, symlinks=True)
    shutil.copy(built_binary[1], tmp_path / "a.png")
    (entry,) = cache.glob("*.bin")
    data = entry.read_bytes()
    if damage == "truncated":
        entry.write_bytes(data[: len(data) // 2])
    elif damage == "flipped":
        entry.write_bytes(data[:-100] + bytes(b ^ 0xFF for b in data[-100:]))
    else:
        entry.write_bytes(b"")
    second = _render(cache, tmp_path / "b.png", **BINARIES)
    assert second.returncode == 0, second.stderr
    assert "Traceback" not in second.stderr
    assert (tmp_path / "a.png").read_bytes() == (tmp_path / "b.png").read_bytes()
    assert _entry_ok(entry), "the damaged entry should have been replaced by a good one"
    assert "build cached" not in second.stdout, "a damaged entry must not count as a cache hit"
    third = _render(cache, tmp_path / "c.png", **BINARIES)
    assert third.returncode == 0 and "build cached" in third.stdout


def test_on_pocl_the_cache_records_builds_and_pocl_keeps_them(tmp_path):
    """No binary is asked of PoCL (that costs a second compile of the work-group function):
    the record makes the second render a cache hit, and PoCL's own cache (a fresh one here)
    holds the build."""
    cache, pocl = tmp_path / "cache", tmp_path / "pocl"
    first = _render(cache, tmp_path / "a.png", POCL_CACHE_DIR=str(pocl))
    assert first.returncode == 0, first.stderr
    assert not list(cache.glob("*.bin")) and len(list(cache.glob("*.built"))) == 1
    assert list(pocl.rglob("program.bc")), "PoCL's own cache keeps the build"
    second = _render(cache, tmp_path / "b.png", POCL_CACHE_DIR=str(pocl))
    assert second.returncode == 0 and "build cached" in second.stdout
    assert (tmp_path / "a.png").read_bytes() == (tmp_path / "b.png").read_bytes()


def _render_owning_pocl(cache: Path, out: Path) -> subprocess.CompletedProcess:
    """A render with ``cache`` as csgcheck's cache and PoCL's in it ($POCL_CACHE_DIR unset)."""
    env = {k: v for k, v in os.environ.items() if k != "POCL_CACHE_DIR"}
    return subprocess.run(
        [sys.executable, "-m", "csgcheck", "render", "goruntu2", "--size", "40x25", "-o", str(out)],
        env={**env, "CSGCHECK_CACHE": str(cache)},
        capture_output=True,
        text=True,
        timeout=300,
        cwd=ROOT,
    )


@pytest.fixture(scope="module")
def built_owning_pocl(tmp_path_factory) -> tuple[Path, Path]:
    """A cache (PoCL's in it) that one render has built, and that render's picture: built
    once for the module, each damage test damages a copy."""
    folder = tmp_path_factory.mktemp("built-pocl")
    first = _render_owning_pocl(folder / "cache", folder / "a.png")
    assert first.returncode == 0, first.stderr
    return folder / "cache", folder / "a.png"


@pytest.mark.parametrize("damage", ["truncated", "empty"])
def test_a_damaged_entry_of_pocl_s_own_cache_is_removed_and_rebuilt(tmp_path, damage, built_owning_pocl):
    """Issue 23: a ``program.bc`` cut short in PoCL's cache made every later render abort
    (pocl_llvm_build.cc:638, exit 134) until deleted by hand. csgcheck owns that cache (in
    its own folder: $POCL_CACHE_DIR unset) and checks a recorded entry before PoCL reads it."""
    cache = tmp_path / "cache"
    shutil.copytree(built_owning_pocl[0], cache, symlinks=True)
    shutil.copy(built_owning_pocl[1], tmp_path / "a.png")
    run = lambda out: _render_owning_pocl(cache, out)  # noqa: E731
    (bitcode,) = (cache / "pocl").rglob("program.bc")
    whole = bitcode.read_bytes()
    bitcode.write_bytes(whole[: len(whole) // 3] if damage == "truncated" else b"")
    second = run(tmp_path / "b.png")
    assert second.returncode == 0, second.stderr
    assert "build cached" not in second.stdout  # rebuilt, not served from the damaged entry
    assert (tmp_path / "a.png").read_bytes() == (tmp_path / "b.png").read_bytes()
    (again,) = (cache / "pocl").rglob("program.bc")  # built again (LLVM's bitcode is not byte-stable)
    assert again.read_bytes()[:4] == whole[:4] == b"BC\xc0\xde" and abs(again.stat().st_size - len(whole)) < 1024
    third = run(tmp_path / "c.png")
    assert third.returncode == 0 and "build cached" in third.stdout


_BUILD_TWICE = """
import json, sys, time
from pathlib import Path
from csgcheck.reference_renderer import build
start = float(sys.argv[1])
device = build.get_device()  # the platform's start is not part of the race
while time.time() < start:
    time.sleep(0.001)
_, cached = build.build(device, "__kernel void k(__global int *a) { a[get_global_id(0)] = 3; }")
print(json.dumps(cached))
"""


def test_two_processes_build_one_program_once(tmp_path):
    """Two processes asking for one program at the same moment (the engine's workers at
    their first scene): one builds it, the other waits on the program's lock and finds it
    built. Unlocked, both built it into one PoCL cache (which raced)."""
    import json
    import time

    env = dict(os.environ, CSGCHECK_CACHE=str(tmp_path / "cache"), POCL_CACHE_DIR=str(tmp_path / "pocl"))
    start = time.time() + 8.0  # both processes past their imports by then, on a busy machine too
    procs = [
        subprocess.Popen(
            [sys.executable, "-c", _BUILD_TWICE, str(start)], env=env, cwd=ROOT, stdout=subprocess.PIPE, text=True
        )
        for _ in range(2)
    ]
    outs = [p.communicate(timeout=300)[0] for p in procs]
    assert all(p.returncode == 0 for p in procs)
    assert sorted(json.loads(o) for o in outs) == [False, True], outs


_BUILD_ONCE = """
import sys, time
from csgcheck.reference_renderer import build
device = build.get_device()
src = "__kernel void k(__global int *a) { a[get_global_id(0)] = 5; }"
print(build._digest(device, src), flush=True)
sys.stdin.readline()  # the test holds the lock now
t0 = time.time()
build.build(device, src)
print(time.time() - t0, flush=True)
"""


def test_a_build_waits_on_the_lock_of_a_shared_pocl_cache(tmp_path):
    """CI, stop 46: a test with its own ``$CSGCHECK_CACHE`` and the shared ``$POCL_CACHE_DIR``
    built the program another process was building into that PoCL cache (the lock lay in
    csgcheck's folder alone) and the build failed. The lock is held in PoCL's folder too:
    a build with a cache of its own waits while another process holds it there."""
    import fcntl
    import time

    pocl = tmp_path / "pocl"
    env = dict(os.environ, CSGCHECK_CACHE=str(tmp_path / "own"), POCL_CACHE_DIR=str(pocl))
    proc = subprocess.Popen(
        [sys.executable, "-c", _BUILD_ONCE],
        env=env,
        cwd=ROOT,
        stdin=subprocess.PIPE,
        stdout=subprocess.PIPE,
        text=True,
    )
    try:
        digest = proc.stdout.readline().strip()
        pocl.mkdir(parents=True, exist_ok=True)
        fd = os.open(pocl / f"{digest}.lock", os.O_CREAT | os.O_RDWR, 0o644)
        fcntl.flock(fd, fcntl.LOCK_EX)  # as another process's build would
        proc.stdin.write("go\n")
        proc.stdin.flush()
        time.sleep(3.0)
        assert proc.poll() is None, "the build went ahead under another process's lock"
        os.close(fd)
        waited = float(proc.stdout.readline())
        assert proc.wait(timeout=300) == 0
    finally:
        if proc.poll() is None:
            proc.kill()
    assert waited >= 2.5  # it waited for the lock, then built
