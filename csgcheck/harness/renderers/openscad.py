"""OpenSCAD as a renderer: the scene translated to an OpenSCAD program
(``csgcheck.translators.scad``), previewed by the real ``openscad`` under ``xvfb-run`` once per colour
pass of the ID palette, and decoded to primitive indices. This is the one module that starts
OpenSCAD (its exports too: ``csgcheck convert --render``, the benchmarks).
"""

from __future__ import annotations

import functools
import re
import tempfile
from pathlib import Path

import numpy as np

from csgcheck.harness.renderers import openscad_limits, process
from csgcheck.harness.renderers.interface import BLANK, RenderOutput, attempt
from csgcheck.harness.renderers.model import RendererModel
from csgcheck.scenes import Scene, images
from csgcheck.scenes.request import RenderRequest
from csgcheck.translators import scad


def openscad_image(
    data: bytes, size: tuple[int, int] | None, scene: str = "scene", stderr: str = "", allow_blank: bool = False
) -> np.ndarray:
    """OpenSCAD's preview checked and decoded: an ``(H, W, 3)`` uint8 RGB array.

    Raises process.ToolError unless ``data`` is a whole, uncorrupted 8-bit RGB or RGBA PNG of
    ``size`` (width, height; None: any) with more than one colour (OpenSCAD writes a blank
    picture with exit code 0 when it has nothing to show).
    """
    try:
        width, height = images.png_size(data)
    except images.ImageError as exc:
        raise process.ToolError("openscad", scene, f"unreadable output ({exc})", stderr) from None
    process.check_size("openscad", scene, width, height, size, stderr)
    try:
        img = images.decode(data)
    except images.ImageError as exc:
        raise process.ToolError("openscad", scene, f"unreadable output PNG ({exc})", stderr) from None
    if img.dtype != np.uint8 or img.shape[2] not in (3, 4):
        raise process.ToolError(
            "openscad",
            scene,
            f"output PNG has {img.shape[2]} channel(s) of {img.dtype.itemsize * 8} bits; expected 8-bit RGB or RGBA",
            stderr,
        )
    img = np.ascontiguousarray(img[..., :3])
    if not allow_blank and is_blank(img):
        raise process.ToolError("openscad", scene, BLANK, stderr)
    return img


def _check_mesh(data: bytes, suffix: str, scene: str, stderr: str) -> None:
    """An STL (ASCII or binary) or OFF export that is whole, as far as its framing tells."""
    if suffix == ".stl":
        if data.lstrip().startswith(b"solid") and b"endsolid" in data[-1024:]:
            return
        if len(data) >= 84 and len(data) == 84 + 50 * int.from_bytes(data[80:84], "little"):
            return
        raise process.ToolError("openscad", scene, f"output is not a whole STL file ({len(data)} bytes)", stderr)
    if suffix == ".off" and not data.lstrip().startswith(b"OFF"):
        raise process.ToolError("openscad", scene, "output is not an OFF file", stderr)


def is_blank(img: np.ndarray) -> bool:
    """The background colour everywhere: what OpenSCAD writes, with exit code 0, when it
    draws nothing. One colour of the model everywhere is a picture (found by fuzzing: a lone
    PLANE filling the view)."""
    from csgcheck.translators.scad import BACKGROUND

    return bool(np.all(img == np.array(BACKGROUND, img.dtype)))


def run_openscad(
    source: str,
    output: str,
    scene: str = "scene",
    args: list[str] | None = None,
    timeout: float | None = None,
    allow_empty: bool = False,
) -> tuple[bytes, float, str]:
    """Run OpenSCAD on ``source`` writing ``output`` (its suffix picks the format: .png
    preview under ``xvfb-run``, .stl/.off export); returns (bytes, wall seconds, stderr).

    Raises process.ToolError on a non-zero exit, a missing or empty file, an ``ERROR:`` or
    ``WARNING:`` about an empty top-level object, and an output that is not what was asked
    for: a PNG that is not a whole 8-bit RGB(A) picture of the ``--imgsize`` in ``args``, or
    a blank (one-colour) one, which OpenSCAD also produces with exit code 0
    (:func:`openscad_image`); an STL or OFF that is cut short. ``allow_empty``: an empty
    result and a blank preview are returned, not raised (the harness judges them against
    the reference: a scene whose CSG result is empty shows nothing).
    """
    exe = process.find("openscad")
    timeout = timeout or process.default_timeout()
    suffix = Path(output).suffix.lower()
    with tempfile.TemporaryDirectory(prefix="csgcheck-scad-") as tmp:
        Path(tmp, "scene.scad").write_text(source)
        cmd = [exe, "-o", f"out{suffix}", *(args or []), "scene.scad"]
        if suffix == ".png":
            cmd = [process.find("xvfb-run"), "-a", "-s", "-screen 0 1024x768x24", *cmd]
        proc, wall = process.run(cmd, "openscad", scene, timeout, tmp)
        out = Path(tmp, f"out{suffix}")
        if proc.returncode != 0:
            raise process.ToolError("openscad", scene, f"exit code {proc.returncode}", proc.stderr)
        if not out.is_file() or out.stat().st_size == 0:
            raise process.ToolError("openscad", scene, "no output file (or an empty one)", proc.stderr)
        if re.search(r"^ERROR:", proc.stderr, re.M) or (
            not allow_empty
            and re.search(r"^WARNING: (No top level geometry|Current top level object is empty)", proc.stderr, re.M)
        ):
            raise process.ToolError("openscad", scene, "empty result", proc.stderr)
        data = out.read_bytes()
    if suffix == ".png":
        openscad_image(data, _imgsize(args or []), scene, proc.stderr, allow_blank=allow_empty)
    else:
        _check_mesh(data, suffix, scene, proc.stderr)
    return data, wall, proc.stderr


class ModelError(process.ToolError):
    """OpenSCAD refused the user's model: its first ``ERROR:`` line is the message."""


def export_csg(model: Path, timeout: float | None = None) -> str:
    """OpenSCAD's CSG export of the user's ``model`` (a ``.scad`` file): its own evaluator
    runs the program in the model's folder (so its ``include``/``use`` of relative files
    resolve) and writes the flattened tree (docs/openscad-csg-export.md). Raises
    :class:`ModelError` for a mistake in the model (OpenSCAD's first ``ERROR:`` line is its
    message), process.ToolError for a failed run (a crash, a timeout)."""
    exe = process.find("openscad")
    timeout = timeout or process.default_timeout()
    with tempfile.TemporaryDirectory(prefix="csgcheck-scad-") as tmp:
        out = Path(tmp, "out.csg")
        cmd = [exe, "-o", str(out), str(model.absolute())]
        proc, _ = process.run(cmd, "openscad", model.name, timeout, tmp, str(model.absolute().parent))
        first_error = re.search(r"^ERROR: (.*)$", proc.stderr, re.M)
        if first_error:
            raise ModelError("openscad", model.name, first_error.group(1), proc.stderr)
        if proc.returncode != 0 or not out.is_file():
            raise process.ToolError("openscad", model.name, f"exit code {proc.returncode}", proc.stderr)
        return out.read_text(encoding="utf-8", errors="replace")


def _imgsize(args: list[str]) -> tuple[int, int] | None:
    """The (width, height) of an ``--imgsize=W,H`` argument, if any."""
    for a in args:
        m = re.fullmatch(r"--imgsize=(\d+),(\d+)", a)
        if m:
            return int(m.group(1)), int(m.group(2))
    return None


@functools.cache
def version() -> str:
    """``OpenSCAD 2021.01`` or similar, asked once per process."""
    return process.version("openscad", "OpenSCAD", r"version\s+(\S+)")


def preview(
    scene: Scene, request: RenderRequest, id_pass: int = 0, tr: scad.ScadTranslation | None = None
) -> tuple[np.ndarray, float, scad.ScadTranslation]:
    """One preview of ``scene`` (colour pass ``id_pass`` of the palette, or the translation
    ``tr`` of it where the caller has made it) as an (H, W, 3) uint8 array, its wall seconds
    and the translation; raises ``process.ToolError``."""
    size = request.resolved(scene).size
    if tr is None:
        tr = scad.translate(scene, request.tessellation_px, size, request.nudge, id_pass=id_pass)
    args = [f"--imgsize={size[0]},{size[1]}", *tr.camera_args]
    png, seconds, _ = run_openscad(tr.text, "out.png", scene.name, args, timeout=request.timeout, allow_empty=True)
    return openscad_image(png, size, scene.name, allow_blank=True), seconds, tr


class OpenScad:
    """OpenSCAD 2021's preview through the program translation (:mod:`csgcheck.translators.scad`).

    A scene of more solids than the palette tells apart is previewed once per base-16
    digit of the index (``csgcheck.translators.palette.passes``); pixels that no colour names for
    sure are ``UNDECIDED``, left out of the comparison. A bounded intersection of PLANEs is
    one ``polyhedron()`` of one colour, and its pixels are given the PLANE whose face their
    ray sees (``csgcheck.translators.scad.decode_ids``); those PLANEs have no slab."""

    name = "scad"
    label = "OpenSCAD"
    has_ids = True
    waits = True
    honours = frozenset({"size", "nudge", "timeout", "tessellation_px"})
    #: its preview's colours name primitives: they are no shading to compare
    model = RendererModel(shaded=False)
    #: its preview's pixels are square: its perspective is ``gluPerspective(fov, W/H, ...)``
    #: with ``fov`` the vertical angle (shared/docs/openscad-manifold.md, "Matching a pinhole
    #: camera"), so the width follows ``--imgsize`` and a size of another aspect than the
    #: scene's frames another picture (csgcheck.harness.commands.common.check_aspect refuses one)
    square_pixels = True
    #: its documented behaviour (``openscad_limits.py``) and its precision, for the judge
    predictors = openscad_limits.PREDICTORS
    relative_precision = openscad_limits.FLOAT32_ERROR
    #: what its colour is, for the report
    colour_caption = "OpenSCAD preview (colours name primitives)"

    def version(self) -> str:
        return version()

    def render(self, scene: Scene, request: RenderRequest) -> RenderOutput:
        request = request.resolved(scene)
        with attempt(self) as out:
            programs = scad.translate_passes(scene, request.tessellation_px, request.size, request.nudge)
            shots = [preview(scene, request, k, tr) for k, tr in enumerate(programs)]
            previews = [img for img, _, _ in shots]
            # a slot per written solid; a polyhedron of PLANEs names the face its ray sees
            out.ids = scad.decode_ids(programs[0], previews, request.size)
            out.colour = previews[0].astype(np.float32) / 255.0
            out.timings = {
                "wall_seconds": sum(s for _, s, _ in shots),
                "passes": len(previews),
                "polyhedra": len(programs[0].polyhedra),
                "undecided": int((out.ids == scad.UNDECIDED).sum()),
                # drew nothing: right for a scene that shows nothing (compare decides)
                "blank": all(is_blank(img) for img in previews),
            }
            tr = shots[-1][2]
            # the allowance is the deviation of the vertices OpenSCAD was given, measured
            out.deviation = tr.measured_deviation()  # the passes share one geometry: measured once
            out.deviation_px = {i: tr.tessellation[i].pixels(d) for i, d in out.deviation.items()}
            out.slabs = dict(tr.slabs)
        return out
