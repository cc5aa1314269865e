"""POV-Ray as a renderer: the scene translated to SDL (``translators.pov``), rendered twice by
the real ``povray`` (an ID pass, each primitive a flat colour, and the shaded picture), as a
linear 16-bit PNG (``+FN16 File_Gamma=1.0``). This is the one module that starts POV-Ray.
"""

from __future__ import annotations

import functools
import re
import tempfile
from pathlib import Path

import numpy as np

from scenes import Scene
from scenes.request import RenderRequest
from translators import pov

from . import povray_limits, process
from .interface import RenderOutput, attempt
from .model import FULL

_TRACE = re.compile(r"Trace Time:.*\(\s*([0-9.]+) seconds\)")


def trace_seconds(stderr: str) -> float | None:
    """POV-Ray's own trace time from its statistics (``Trace Time: ... (4.149 seconds)``)."""
    m = _TRACE.search(stderr)
    return float(m.group(1)) if m else None


def run_povray(
    source: str,
    size: tuple[int, int],
    scene: str = "scene",
    antialias: float | None = None,
    threads: int = 2,
    timeout: float | None = None,
) -> process.ToolRun:
    """Render SDL ``source`` at ``size`` to a linear 16-bit PNG (``+FN16``, no gamma).

    ``antialias`` is POV's ``+A`` threshold (e.g. 0.3, with ``+AM2 +R3 -J``) or None.
    """
    exe = process.find("povray")
    timeout = timeout or process.default_timeout()
    with tempfile.TemporaryDirectory(prefix="csgcheck-pov-") as tmp:
        Path(tmp, "scene.pov").write_text(source)
        aa = ["-A"] if antialias is None else [f"+A{antialias:g}", "+AM2", "+R3", "-J"]
        cmd = [
            exe,
            "-D",
            f"+W{size[0]}",
            f"+H{size[1]}",
            *aa,
            "+FN16",
            "File_Gamma=1.0",
            f"+WT{threads}",
            "+Oout.png",
            "+Iscene.pov",
        ]
        proc, wall = process.run(cmd, "povray", scene, timeout, tmp)
        out = Path(tmp, "out.png")
        if proc.returncode != 0 or not out.is_file():
            raise process.ToolError("povray", scene, f"exit code {proc.returncode}", proc.stderr)
        img = povray_image(out, size, scene, proc.stderr)
    return process.ToolRun(img, wall, trace_seconds(proc.stderr), proc.stderr, cmd)


def povray_image(path: Path, size: tuple[int, int] | None, scene: str = "scene", stderr: str = "") -> np.ndarray:
    """POV-Ray's ``+FN16`` output checked and decoded: an ``(H, W, 3)`` uint16 array.

    Raises ToolError unless ``path`` is a whole 16-bit RGB PNG of ``size`` (width, height;
    None: any), checked before it is read whole (:func:`scenes.images.read`). A blank picture
    is not refused: a scene may show nothing.
    """
    img = process.read_picture("povray", scene, path, size, stderr, "unreadable output")
    if img.dtype != np.uint16 or img.shape[2] != 3:
        raise process.ToolError(
            "povray",
            scene,
            f"output has {img.shape[2]} channel(s) of {img.dtype.itemsize * 8} bits, expected 16-bit RGB",
            stderr,
        )
    return img


@functools.cache
def version() -> str:
    """``POV-Ray 3.7.0.10`` or similar (``missing``, or a note when it does not answer),
    asked once per process."""
    return process.version("povray", "POV-Ray", r"POV-Ray\s+([0-9.]+\S*)")


def id_pass(scene: Scene, request: RenderRequest) -> np.ndarray:
    """POV-Ray's ID map of ``scene`` (raises ``process.ToolError``): the translation's ID
    pass, whose 8-bit colour code is the high byte of each 16-bit sample."""
    size = request.resolved(scene).size
    run = run_povray(pov.translate(scene, "id", size, request.nudge).text, size, scene.name, timeout=request.timeout)
    return pov.decode_ids((run.image >> 8).astype(np.uint8))


class PovRay:
    """POV-Ray 3.7 through the SDL translation (:mod:`translators.pov`)."""

    name = "pov"
    label = "POV-Ray"
    has_ids = True
    honours = frozenset({"size", "nudge", "timeout", "aovs", "shaded", "antialias"})
    #: its colour is the thesis's shading (with Blinn's specular: the cut is
    #: :class:`~.povray_limits.SpecularCut`'s to explain), every term of it
    model = FULL
    #: its documented behaviour (``povray_limits.py``) and its precision, for the judge
    predictors = povray_limits.PREDICTORS
    relative_precision = povray_limits.RELATIVE_PRECISION
    #: what its colour is, for the report
    colour_caption = "POV-Ray, shaded (linear 16-bit)"

    def version(self) -> str:
        return version()

    def render(self, scene: Scene, request: RenderRequest) -> RenderOutput:
        """The ID pass when ``request.aovs``, the shaded picture when ``request.shaded``, one
        run after the other (run at once, a report stopped by SIGHUP hung past 90 s in 2 of 2
        fresh-clone CI runs: not understood yet, so not done)."""
        request = request.resolved(scene)
        with attempt(self) as out:
            if request.aovs:
                out.ids = id_pass(scene, request)
            if request.shaded:
                run = _shaded(scene, request)
                out.colour = run.image.astype(np.float32) / 65535.0
                out.timings = {"trace_seconds": run.trace_seconds, "wall_seconds": run.wall_seconds}
        return out


def _shaded(scene: Scene, request: RenderRequest) -> process.ToolRun:
    """POV-Ray's shaded render of ``scene`` for the resolved ``request``."""
    source = pov.translate(scene, "shaded", request.size, request.nudge).text
    return run_povray(source, request.size, scene.name, request.antialias, timeout=request.timeout)
