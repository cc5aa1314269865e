"""The on-disk cache of built kernels survives damage (issue 9): an entry that is
truncated or altered is detected by its checksum, removed and rebuilt, never handed to
PoCL (which crashes the process on a broken binary)."""

from __future__ import annotations

import hashlib
import os
import subprocess
import sys
from pathlib import Path

import pytest

from tests.conftest import ROOT


def _render(cache: Path, out: Path) -> subprocess.CompletedProcess:
    env = dict(os.environ, CSGCHECK_CACHE=str(cache))
    cmd = [sys.executable, "-m", "harness", "render", "goruntu2", "--size", "40x25", "-o", str(out)]
    return subprocess.run(cmd, env=env, capture_output=True, text=True, timeout=300, cwd=ROOT)


def _entry_ok(path: Path) -> bool:
    data = path.read_bytes()
    return len(data) > 32 and hashlib.sha256(data[32:]).digest() == data[:32]


@pytest.mark.parametrize("damage", ["truncated", "flipped", "empty"])
def test_damaged_cache_entry_is_rebuilt(tmp_path, damage):
    cache = tmp_path / "cache"
    first = _render(cache, tmp_path / "a.png")
    assert first.returncode == 0, first.stderr
    (entry,) = cache.glob("*.bin")
    assert _entry_ok(entry)
    data = entry.read_bytes()
    if damage == "truncated":
        entry.write_bytes(data[: len(data) // 2])
    elif damage == "flipped":
        entry.write_bytes(data[:-100] + bytes(b ^ 0xFF for b in data[-100:]))
    else:
        entry.write_bytes(b"")
    second = _render(cache, tmp_path / "b.png")
    assert second.returncode == 0, second.stderr
    assert "Traceback" not in second.stderr
    assert (tmp_path / "a.png").read_bytes() == (tmp_path / "b.png").read_bytes()
    assert _entry_ok(entry), "the damaged entry should have been replaced by a good one"
    assert "build cached" not in second.stdout, "a damaged entry must not count as a cache hit"
    third = _render(cache, tmp_path / "c.png")
    assert third.returncode == 0 and "build cached" in third.stdout
