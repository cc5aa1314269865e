"""The baseline's pictures: a small PNG of the reference's and of each renderer's colour of
every scene, kept beside the baseline file (``ci/baseline.json`` and
``ci/baseline/SCENE/NAME.png``), so that the diff a reviewer approves shows what the pictures
looked like before and after (GitHub's rich diff shows a changed PNG side by side, swiped or
as an onion skin), and a report's scene page shows each renderer's picture against the
baseline's.

Each scene's page folder gets this run's small pictures (``thumb-NAME.png``, always: they are
what ``--update-baseline`` copies) and, when the baseline has one, the baseline's
(``baseline-NAME.png``), side by side and in a wipe widget (``templates/baseline_pictures.html``).

A small picture is the colour averaged over ``k`` x ``k`` pixels in linear light (``k`` the
least whole factor that brings the width to :data:`THUMB_WIDTH` or under), quantised to 8
bits with no gamma as the report's own pictures are (:func:`csgcheck.scenes.images.quantize`)
and encoded by :func:`csgcheck.scenes.images.encode` (zlib at a fixed level, no time chunk):
the same picture is always the same bytes, so accepting the same run twice changes no file.
"""

from __future__ import annotations

import math
import os
import re
import stat
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from csgcheck.harness.errors import UsageError
from csgcheck.harness.report.output_dir import OutputFolder
from csgcheck.scenes import images

#: Widest a small picture is (pixels): 160 x 100 for the thesis scenes' 800 x 500, a few
#: kilobytes a picture in a repository.
THUMB_WIDTH = 160
#: Largest baseline picture read (bytes): a small picture is a few kilobytes; anything far
#: larger is not one csgcheck wrote.
MAX_PICTURE_BYTES = 4 << 20
#: Widest the before/after pair is shown on the scene page (CSS pixels; a small picture of a
#: small scene is shown 4 times its size, its pixels square: ``image-rendering: pixelated``).
SHOWN_WIDTH = 320


def file_name(renderer: str) -> str:
    """Renderer ``renderer``'s picture's file name (``pov.png``): its name with anything but
    ``[A-Za-z0-9._-]`` as ``_`` and no leading dot."""
    return (re.sub(r"[^A-Za-z0-9._-]+", "_", renderer).lstrip(".") or "renderer") + ".png"


def thumbnail(colour: np.ndarray) -> bytes:
    """Linear float colour ``(H, W, 3)`` as a small PNG (module docstring)."""
    h, w = colour.shape[:2]
    k = max(1, math.ceil(w / THUMB_WIDTH))
    hh, ww = max(1, h // k), max(1, w // k)
    block = np.asarray(colour, np.float64)[: hh * k, : ww * k]
    if k > 1 and h >= k:
        block = block.reshape(hh, k, ww, k, -1).mean(axis=(1, 3))
    return images.encode(images.quantize(block))


@dataclass(frozen=True)
class BeforeAfter:
    """One renderer's baseline picture and this run's, for the scene page's partial."""

    renderer: str
    label: str
    before: str
    after: str
    width: int
    height: int


def write_thumbnails(folder: OutputFolder, colours: Mapping[str, np.ndarray]) -> dict[str, str]:
    """This run's small pictures (``thumb-NAME.png``) of ``colours`` (renderer -> linear
    colour) into a scene's page folder; returns the files by renderer (the scene summary's
    ``pictures``)."""
    out = {}
    for r, colour in colours.items():
        name = f"thumb-{file_name(r)}"
        folder.write(name, thumbnail(colour))
        out[r] = name
    return out


def before_after(
    folder: OutputFolder,
    thumbs: Mapping[str, str],
    before: Mapping[str, bytes] | None,
    labels: Mapping[str, str],
    size: tuple[int, int],
) -> list[BeforeAfter]:
    """The baseline's pictures (``before``, renderer -> PNG bytes) written beside this run's
    (``thumbs``) as ``baseline-NAME.png``; one :class:`BeforeAfter` per renderer that has both."""
    out = []
    w, h = size
    shown_w = min(SHOWN_WIDTH, 4 * max(1, w // max(1, math.ceil(w / THUMB_WIDTH))))  # 4x a small one, at most
    shown_h = max(1, round(shown_w * h / w))
    for r, after in thumbs.items():
        data = (before or {}).get(r)
        if data is None:
            continue
        name = f"baseline-{file_name(r)}"
        folder.write(name, data)
        out.append(BeforeAfter(r, labels.get(r, r), name, after, shown_w, shown_h))
    return out


# ------------------------------------------------------------------ the baseline's folder
def folder_of(baseline: str | Path) -> Path:
    """The folder of the pictures of baseline file ``baseline``: ``ci/baseline.json`` ->
    ``ci/baseline/`` (a name with no suffix gets ``.pictures``)."""
    p = Path(baseline)
    return p.with_suffix("") if p.suffix else p.with_name(p.name + ".pictures")


def picture_error(where: str, pictures: object) -> str | None:
    """What is wrong with a scene's ``pictures`` (renderer -> ``SCENE/NAME.png`` under
    :func:`folder_of`), or None: two plain names, so that no path leads out of the folder."""
    if not isinstance(pictures, dict):
        return f"{where} is {type(pictures).__name__}, expected an object of renderer -> SCENE/NAME.png"
    for r, rel in pictures.items():
        parts = rel.split("/") if isinstance(rel, str) else []
        if len(parts) != 2 or any(p in ("", ".", "..") or "\0" in p or "\\" in p for p in parts):
            return f"{where}.{r} is {rel!r}, expected SCENE/NAME.png inside the baseline's picture folder"
    return None


def read(folder: Path, rel: str) -> bytes | None:
    """Baseline picture ``rel`` (``SCENE/NAME.png``) under ``folder``, or None when it is
    missing or not a PNG: a regular file (a link is not followed, a device not read) of at most
    :data:`MAX_PICTURE_BYTES`."""
    flags = os.O_RDONLY | getattr(os, "O_NOFOLLOW", 0) | getattr(os, "O_NONBLOCK", 0) | getattr(os, "O_CLOEXEC", 0)
    try:
        fd = os.open(folder / rel, flags)
    except OSError:
        return None
    try:
        st = os.fstat(fd)
        if not stat.S_ISREG(st.st_mode) or st.st_size > MAX_PICTURE_BYTES:
            return None
        data = os.read(fd, MAX_PICTURE_BYTES + 1)
    except OSError:
        return None
    finally:
        os.close(fd)
    try:
        images.png_size(data)
    except images.ImageError:
        return None
    return data


def read_thumbnail(scene_folder: Path, name: str) -> bytes:
    """This run's small picture ``name`` from its scene's page folder (the report's ``-o``),
    for the baseline; a UsageError if it is gone or replaced by something else."""
    data = read(scene_folder.parent, f"{scene_folder.name}/{name}")
    if data is None:
        raise UsageError(f"{scene_folder / name}: this run's picture is missing or not a PNG; baseline not written")
    return data


def scene_folders(scenes: list[dict], names: list[str]) -> dict[str, str]:
    """The picture folder of each scene of ``names`` (the baseline's and the run's): the one
    its pictures are in already, else its name made a plain folder name, unique (ignoring
    case) among the others."""
    used: dict[str, str] = {}
    for s in scenes:
        for rel in (s.get("pictures") or {}).values():
            used.setdefault(s["scene"], rel.split("/")[0])
    taken = {v.lower() for v in used.values()}
    for name in sorted(names):
        if name in used:
            continue
        base = re.sub(r"[^A-Za-z0-9._-]+", "_", name).lstrip(".") or "scene"
        candidate, k = base, 2
        while candidate.lower() in taken:
            candidate, k = f"{base}-{k}", k + 1
        taken.add(candidate.lower())
        used[name] = candidate
    return used
