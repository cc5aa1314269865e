"""POV-Ray as a renderer: the scene translated to SDL (``csgcheck.translators.pov``), rendered twice by
the real ``povray`` (an ID pass, each primitive a flat colour, and the shaded picture), as a
linear 16-bit PNG (``+FN16 File_Gamma=1.0``). This is the one module that starts POV-Ray.
"""

from __future__ import annotations

import functools
import re
from pathlib import Path

import numpy as np

from csgcheck.harness.renderers import povray_limits, process, scratch
from csgcheck.harness.renderers.interface import RenderOutput, attempt
from csgcheck.harness.renderers.model import FULL
from csgcheck.scenes import Scene
from csgcheck.scenes.request import RenderRequest
from csgcheck.translators import pov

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
    return run_povray_frames([source], size, scene, antialias, threads, timeout)[0]


def run_povray_frames(
    sources: list[str],
    size: tuple[int, int],
    scene: str = "scene",
    antialias: float | None = None,
    threads: int = 2,
    timeout: float | None = None,
) -> list[process.ToolRun]:
    """:func:`run_povray` of each of ``sources``, all in one run of POV-Ray: frame k of an
    animation (``+KFI1 +KFFn``) includes source k (``frame_number``, POV-Ray 3.7 reference
    3.2.1.3.5), and writes ``out<k>.png`` (animation output names, 3.2.1.3.1). A run of
    POV-Ray spends most of its wall time waiting in its own polling (an empty scene: 0.65 s,
    0.04 s of CPU), a frame after the first 0.25 s: the ID pass and the shaded picture as two
    frames of one run take 0.95 s against 1.3 s as two runs. Each result's wall time is the
    run's share (the run's over the frames); its trace time is its frame's own."""
    exe = process.find("povray")
    timeout = timeout or process.default_timeout()
    n = len(sources)
    with scratch.folder("pov") as tmp:
        if n == 1:
            Path(tmp, "scene.pov").write_text(sources[0])
            frames, outputs = [], [Path(tmp, "out.png")]
        else:
            for k, source in enumerate(sources, 1):
                Path(tmp, f"frame{k}.inc").write_text(source)
            Path(tmp, "scene.pov").write_text('#include concat("frame", str(frame_number, 0, 0), ".inc")\n')
            frames = ["+KFI1", f"+KFF{n}"]
            outputs = [Path(tmp, f"out{k:0{len(str(n))}d}.png") for k in range(1, n + 1)]
        aa = ["-A"] if antialias is None else [f"+A{antialias:g}", "+AM2", "+R3", "-J"]
        cmd = [
            exe,
            "-D",
            f"+W{size[0]}",
            f"+H{size[1]}",
            *aa,
            *frames,
            "+FN16",
            "File_Gamma=1.0",
            f"+WT{threads}",
            "+Oout.png",
            "+Iscene.pov",
        ]
        proc, wall = process.run(cmd, "povray", scene, timeout, tmp)
        missing = [out.name for out in outputs if not out.is_file()]
        if proc.returncode != 0 or missing:
            unwritten = f", no {' or '.join(missing)} written" if proc.returncode == 0 else ""
            raise process.ToolError("povray", scene, f"exit code {proc.returncode}{unwritten}", proc.stderr)
        images = [povray_image(out, size, scene, proc.stderr) for out in outputs]
    traces = [float(t) for t in _TRACE.findall(proc.stderr)]
    traces = traces if len(traces) == n else [None] * n
    return [process.ToolRun(img, wall / n, t, proc.stderr, cmd) for img, t in zip(images, traces, strict=True)]


def povray_image(path: Path, size: tuple[int, int] | None, scene: str = "scene", stderr: str = "") -> np.ndarray:
    """POV-Ray's ``+FN16`` output checked and decoded: an ``(H, W, 3)`` uint16 array.

    Raises ToolError unless ``path`` is a whole 16-bit RGB PNG of ``size`` (width, height;
    None: any), checked before it is read whole (:func:`csgcheck.scenes.images.read`). A blank picture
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
    request = request.resolved(scene)
    run = run_povray(_source(scene, request, "id"), request.size, scene.name, timeout=request.timeout)
    return pov.decode_ids((run.image >> 8).astype(np.uint8))


class PovRay:
    """POV-Ray 3.7 through the SDL translation (:mod:`csgcheck.translators.pov`)."""

    name = "pov"
    label = "POV-Ray"
    has_ids = True
    waits = True
    honours = frozenset({"size", "nudge", "timeout", "aovs", "shaded", "antialias"})
    #: its colour is the thesis's shading (with Blinn's specular: the cut is
    #: :class:`~.povray_limits.SpecularCut`'s to explain), every term of it
    model = FULL
    #: its documented behaviour (``povray_limits.py``) and its precision, for the judge
    predictors = povray_limits.PREDICTORS
    relative_precision = povray_limits.RELATIVE_PRECISION
    #: what it shares with other renderers (interface.Renderer): the SDL translation and POV-Ray
    lineage = frozenset({"pov-translation"})
    #: what its colour is, for the report
    colour_caption = "POV-Ray, shaded (linear 16-bit)"

    def version(self) -> str:
        return version()

    def render(self, scene: Scene, request: RenderRequest) -> RenderOutput:
        """The ID pass when ``request.aovs``, the shaded picture when ``request.shaded``: both
        as two frames of one run of POV-Ray where they share its options (no antialiasing),
        else one run after the other. (The SIGHUP stop test that failed when the two ran at
        once, in fresh-clone CI runs, failed because those runs were started under nohup:
        the CLI rightly kept ignoring the SIGHUP it inherited ignored; tests/test_robust_tools.py.)"""
        request = request.resolved(scene)
        with attempt(self) as out:
            if request.aovs and request.shaded and request.antialias is None:
                id_run, run = run_povray_frames(
                    [_source(scene, request, "id"), _source(scene, request, "shaded")],
                    request.size,
                    scene.name,
                    timeout=request.timeout,
                )
                out.ids = pov.decode_ids((id_run.image >> 8).astype(np.uint8))
            else:
                if request.aovs:
                    out.ids = id_pass(scene, request)
                run = _shaded(scene, request) if request.shaded else None
            if run is not None:
                out.colour = run.image.astype(np.float32) / 65535.0
                out.timings = {"trace_seconds": run.trace_seconds, "wall_seconds": run.wall_seconds}
        return out


def _source(scene: Scene, request: RenderRequest, mode: str) -> str:
    """The SDL of ``scene``'s ``mode`` pass (``id`` or ``shaded``) for the resolved ``request``."""
    return pov.translate(scene, mode, request.size, request.nudge).text


def _shaded(scene: Scene, request: RenderRequest) -> process.ToolRun:
    """POV-Ray's shaded render of ``scene`` for the resolved ``request``."""
    return run_povray(
        _source(scene, request, "shaded"), request.size, scene.name, request.antialias, timeout=request.timeout
    )
