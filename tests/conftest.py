"""Shared fixtures and helpers for the test suite."""

from __future__ import annotations

import os
import subprocess
import sys
import time
from pathlib import Path

import pytest

from csgcheck import scenes

ROOT = Path(__file__).resolve().parent.parent


def alive(pid: int) -> bool:
    """Whether ``pid`` is a live process (a zombie is not: nobody may ever reap it here)."""
    try:
        stat = Path(f"/proc/{pid}/stat").read_text()
    except OSError:
        return False
    return stat[stat.rindex(")") + 2] != "Z"


def wait_until(predicate, timeout: float, step: float = 0.1) -> bool:
    """Whether ``predicate()`` holds within ``timeout`` seconds, asked every ``step``."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if predicate():
            return True
        time.sleep(step)
    return predicate()


def run_csgcheck(
    args: list[str], env: dict[str, str] | None = None, timeout: float = 400
) -> subprocess.CompletedProcess:
    """``python -m csgcheck ARGS`` from the project's root, text out, the test's environment
    with ``env`` over it."""
    return subprocess.run(
        [sys.executable, "-m", "csgcheck", *args],
        capture_output=True,
        text=True,
        cwd=ROOT,
        timeout=timeout,
        env={**os.environ, **(env or {})},
    )


BUNDLED = scenes.bundled()


@pytest.fixture(params=BUNDLED)
def bundled_scene(request) -> scenes.Scene:
    """Each bundled scene in turn."""
    return scenes.load(request.param)
