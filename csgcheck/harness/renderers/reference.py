"""The reference renderer (``reference_renderer``: the thesis algorithm in OpenCL on PoCL)
behind the harness's renderer interface."""

from __future__ import annotations

import time

from csgcheck.harness.renderers.interface import RenderOutput
from csgcheck.reference_renderer import raycast
from csgcheck.reference_renderer.faults import kernel_defines
from csgcheck.scenes import Scene
from csgcheck.scenes.request import RenderRequest

#: What the reference reads of a request (the nudge, timeout, tessellation and
#: anti-aliasing belong to other renderers).
HONOURS = frozenset(
    {
        "size",
        "precision",
        "samples",
        "specular",
        "csg_tolerance",
        "terms_off",
        "faults",
        "pov_tolerances",
        "pov_inside",
        "aovs",
        "pixel_offset",
    }
)


class Reference:
    """The thesis's CSG ray casting; every AOV, fp32 or fp64.

    Parameters
    ----------
    device : str, optional
        ``PLATFORM:DEVICE`` OpenCL indices (default PoCL's CPU device).
    max_memory : int, optional
        Bytes one render may hold (None: ``raycast.default_max_memory``); a render over it
        raises ``csgcheck.reference_renderer.program.ResourceError`` (a user's limit, not a failure
        of the renderer).
    program : raycast.Program, optional
        The kernel program: the scene's own (SPECIALISED: the report's figures), the generic
        one, or the cheaper of the two for the render at hand (AUTO: what fuzzing uses, where
        every scene is new and the build would dominate). None (the default): the scene's
        own, except for a render with planted kernel faults, which is a one-off (a
        self-test's, once per scene and fault) and takes AUTO: one generic build of a fault
        serves every scene of the same options, where each scene's own would be a build.
    """

    name = "ref"
    label = "reference"
    has_ids = True
    waits = False
    honours = HONOURS
    #: what it shares with other renderers (interface.Renderer): the thesis kernel; a user's
    #: renderer that wraps ``csgcheck render`` declares it too
    lineage = frozenset({"reference"})

    def __init__(
        self,
        device: str | None = None,
        max_memory: int | None = None,
        program: raycast.Program | None = None,
    ):
        self.device, self.max_memory = device, max_memory
        self.program = None if program is None else raycast.Program(program)

    def version(self) -> str:
        from csgcheck.reference_renderer import build

        try:
            return f"csgcheck reference on {build.get_device(self.device).description}"
        except build.OpenCLUnavailableError as exc:
            return f"reference unavailable ({str(exc).splitlines()[0]})"

    def _kind(self, request: RenderRequest) -> raycast.Program:
        """The program for ``request``: :attr:`program`, or by default AUTO where ``request``
        plants a kernel fault and SPECIALISED otherwise."""
        if self.program is not None:
            return self.program
        return raycast.Program.AUTO if kernel_defines(request.faults) else raycast.Program.SPECIALISED

    def render(self, scene: Scene, request: RenderRequest) -> RenderOutput:
        t0 = time.perf_counter()
        r = raycast.render(scene, request, device=self.device, max_memory=self.max_memory, kind=self._kind(request))
        return RenderOutput(
            self.name,
            colour=r.colour,
            ids=r.ids,
            surface=r.surface,
            depth=r.depth,
            normal=r.normal,
            path=r.path,
            seconds=time.perf_counter() - t0,
            timings={
                "render_seconds": r.seconds,
                "build_seconds": r.build_seconds,
                "cached": r.cached,
                "tolerance": r.tolerance,
                "program": r.program.value,
            },
            version=f"csgcheck reference on {r.device}",
        )
