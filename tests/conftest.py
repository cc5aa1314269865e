"""Shared fixtures and helpers for the test suite."""

from __future__ import annotations

from pathlib import Path

import pytest

from csgcheck import scenes

ROOT = Path(__file__).resolve().parent.parent
BUNDLED = scenes.bundled()


@pytest.fixture(params=BUNDLED)
def bundled_scene(request) -> scenes.Scene:
    """Each bundled scene in turn."""
    return scenes.load(request.param)
