"""Running the comparison of one scene end to end (render, compare, metamorphic checks,
pictures and page): the unit of work of ``csgcheck report``, a task of the Dask engine
(:mod:`csgcheck.harness.engine.cluster`) with ``--jobs``."""

from __future__ import annotations

from collections.abc import Callable, Sequence
from pathlib import Path

from csgcheck.harness.judge.compare import compare
from csgcheck.harness.renderers import Renderer, openscad
from csgcheck.harness.report.output_dir import OutputFolder
from csgcheck.harness.report.pages import write_scene
from csgcheck.harness.studies import metamorphic
from csgcheck.scenes.request import RenderRequest


def scene_report(
    spec: str,
    folder: str | Path | OutputFolder,
    request: RenderRequest,
    renderers: Sequence[Renderer],
    with_metamorphic: bool = True,
    progress: Callable[[str], None] | None = None,
    before: dict[str, bytes] | None = None,
) -> dict[str, object]:
    """Compare one scene and write its pictures and page into ``folder`` (the scene's own
    folder); returns its summary. ``request`` is what every renderer is asked for (its size
    None: the scene's); ``renderers`` the reference (its memory limit) and the others;
    ``before`` the baseline's small pictures of the scene by renderer, for its page."""
    scene, witnesses = openscad.scene_and_witnesses(spec)  # a model, or a scene imported from one
    cmp = compare(scene, request, renderers, progress=progress, witnesses=witnesses)
    meta = metamorphic.check(scene, cmp.request, cmp.renderers["ref"], cmp.cache) if with_metamorphic else None
    if progress:
        progress("metamorphic")
    summary = write_scene(cmp, OutputFolder.of(folder), meta, before)
    summary["source"] = _source(scene.path)
    return summary


def _source(path: str | None) -> str | None:
    """The scene's file as CI annotations name it: relative to the working folder (a
    repository's root) when inside it."""
    if path is None:
        return None
    try:
        return Path(path).resolve().relative_to(Path.cwd().resolve()).as_posix()
    except ValueError:
        return str(path)
