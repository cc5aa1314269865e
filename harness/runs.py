"""Running the comparison of one scene end to end (render, compare, metamorphic checks,
pictures and page): the unit of work of ``csgcheck report``, run in worker processes
with ``--jobs``."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import scenes

from . import metamorphic
from .compare import compare
from .report import write_scene


def scene_report(
    spec: str,
    folder: str,
    size: tuple[int, int] | None,
    renderers: tuple[str, ...],
    precision: str,
    with_metamorphic: bool = True,
    progress: Callable[[str], None] | None = None,
) -> dict[str, object]:
    """Compare one scene and write its page under ``folder/<name>/``; returns its summary."""
    scene = scenes.resolve(spec)
    cmp = compare(scene, size, renderers, precision, progress=progress)
    meta = metamorphic.check(scene, cmp.size, precision) if with_metamorphic else None
    if progress:
        progress("metamorphic")
    return write_scene(cmp, Path(folder) / scene.name, meta)
