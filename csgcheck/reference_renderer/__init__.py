"""The reference renderer: the thesis's CSG ray casting in OpenCL C on PoCL, fp32 and fp64.

``render(scene, ...)`` returns the colour and the AOVs as arrays; see
:mod:`csgcheck.reference_renderer.raycast`. The kernel sources are in ``kernels/``.
"""

from csgcheck.reference_renderer.raycast import RenderResult, render

__all__ = ["RenderResult", "render"]
