"""Shared fixtures and helpers for the test suite."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

from csgcheck import scenes

ROOT = Path(__file__).resolve().parent.parent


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
