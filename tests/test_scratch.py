"""A scratch folder left by a killed run is swept by the next one, and nothing else is
(``csgcheck.harness.renderers.scratch``); the whole flow with a real SIGKILL is in
tests/test_supervision.py."""

from __future__ import annotations

import os
import subprocess
import sys

from csgcheck.harness.renderers import scratch


def _stamp(pid: int, start: int) -> str:
    return f"csgcheck-pov-{pid}.{start}-abc_123x"


def test_the_sweep_removes_a_dead_owners_folder_and_keeps_a_live_ones(tmp_path):
    dead = subprocess.run([sys.executable, "-c", "import os; print(os.getpid())"], capture_output=True, text=True)
    dead_pid = int(dead.stdout)
    me, my_start = os.getpid(), scratch._start(os.getpid())
    gone = tmp_path / _stamp(dead_pid, 12345)
    reused = tmp_path / _stamp(me, my_start - 1000)  # this process id, another process's start
    mine = tmp_path / _stamp(me, my_start)
    for folder in (gone, reused, mine):
        (folder / "inner").mkdir(parents=True)
    assert sorted(scratch.sweep(tmp_path)) == sorted([gone, reused])
    assert mine.is_dir() and not gone.exists() and not reused.exists()


def test_the_sweep_follows_no_link_and_leaves_what_it_did_not_make(tmp_path):
    target = tmp_path / "precious"
    (target / "data").mkdir(parents=True)
    link = tmp_path / _stamp(1, 1)  # named like a dead owner's folder
    link.symlink_to(target)
    plain = tmp_path / _stamp(2, 2)
    plain.write_text("a file")
    other = tmp_path / "csgcheck-dask-abcdef"
    other.mkdir()
    assert scratch.sweep(tmp_path) == []
    assert (target / "data").is_dir() and link.is_symlink() and plain.is_file() and other.is_dir()


def test_a_scratch_folder_is_named_for_its_owner_and_removed_after_the_block(tmp_path, monkeypatch):
    monkeypatch.setattr("tempfile.tempdir", str(tmp_path))
    with scratch.folder("my renderer/2") as tmp:
        m = scratch.NAME.fullmatch(os.path.basename(tmp))
        assert m and m["kind"] == "my_renderer_2" and int(m["pid"]) == os.getpid()
        assert scratch.owner_alive(int(m["pid"]), int(m["start"]))
    assert not os.path.exists(tmp)
