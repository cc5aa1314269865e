"""Running each renderer on a scene for the harness: the reference, POV-Ray (ID pass and
shaded), the manifold3d mesh cast by Embree, and the OpenSCAD preview. A failure of an
outside tool is recorded in the output (the report still gets written), never raised."""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from scenes import Scene
from translators import mesh, meshcast, pov, scad, tools
from translators.palette import passes

RENDERERS = ("ref", "pov", "scad", "mesh")
LABELS = {"ref": "reference", "pov": "POV-Ray", "scad": "OpenSCAD", "mesh": "mesh (manifold3d + Embree)"}


@dataclass
class Output:
    """One renderer's pictures of a scene, or why there are none."""

    name: str
    ids: np.ndarray | None = None
    colour: np.ndarray | None = None
    seconds: float = 0.0
    detail: dict[str, object] = field(default_factory=dict)
    error: str | None = None
    #: per primitive, the tessellation's deviation in pixels (mesh, scad)
    deviation_px: dict[int, float] = field(default_factory=dict)
    #: per half-space primitive, how far its finite stand-in reaches (mesh, scad)
    slab_radius: dict[int, float] = field(default_factory=dict)

    @property
    def ok(self) -> bool:
        return self.error is None


def run_pov(
    scene: Scene, size: tuple[int, int], nudge: float = 0.0, shaded: bool = True, timeout: float | None = None
) -> Output:
    """POV-Ray's ID pass (and its shaded render) of ``scene``."""
    out = Output("pov")
    timeout = timeout or tools.DEFAULT_TIMEOUT
    t0 = time.perf_counter()
    try:
        run = tools.run_povray(pov.translate(scene, "id", size, nudge).text, size, scene.name, timeout=timeout)
        out.ids = pov.decode_ids((run.image >> 8).astype(np.uint8))
        if shaded:
            sh = tools.run_povray(pov.translate(scene, "shaded", size, nudge).text, size, scene.name, timeout=timeout)
            out.colour = sh.image.astype(np.float32) / 65535.0
            out.detail = {"trace_seconds": sh.trace_seconds, "wall_seconds": sh.wall_seconds}
    except tools.ToolError as exc:
        out.error = str(exc)
    out.seconds = time.perf_counter() - t0
    return out


def run_mesh(scene: Scene, size: tuple[int, int], tol_px: float = 0.25, nudge: float = 0.0) -> Output:
    """The manifold3d mesh of ``scene`` cast by Embree."""
    from scenes import transform
    from scenes.geometry import scene_extent

    out = Output("mesh")
    t0 = time.perf_counter()
    try:
        s = transform.nudge(scene, nudge, scene_extent(scene)[0]) if nudge else scene
        ms = mesh.build(s, tol_px, size)
        tm = mesh.triangles(ms)
        cast = meshcast.cast(s, tm, size)
        out.ids = cast.prim
        out.detail = {"triangles": tm.count, "bvh_seconds": cast.build_seconds, "trace_seconds": cast.trace_seconds}
        _record_tessellation(out, ms)
    except Exception as exc:  # manifold or Embree failing on a scene is a renderer failure
        out.error = f"mesh failed on {scene.name}: {exc}"
    out.seconds = time.perf_counter() - t0
    return out


def run_scad(
    scene: Scene, size: tuple[int, int], tol_px: float = 0.25, nudge: float = 0.0, timeout: float | None = None
) -> Output:
    """OpenSCAD's preview of ``scene``, decoded to primitive indices: one preview per
    colour pass (``translators.palette.passes``: a scene of more primitives than the
    palette tells apart is previewed once per base-16 digit of the index); pixels that no
    colour names for sure are ``scad.UNDECIDED``, left out of the comparison."""
    out = Output("scad")
    timeout = timeout or tools.DEFAULT_TIMEOUT
    t0 = time.perf_counter()
    try:
        previews, wall = [], 0.0
        for k in range(passes(len(scene.primitives))):
            tr = scad.translate(scene, tol_px, size, nudge, id_pass=k)
            png, seconds, _ = tools.run_openscad(
                tr.text, "out.png", scene.name, [f"--imgsize={size[0]},{size[1]}", *tr.camera_args], timeout=timeout
            )
            previews.append(tools.openscad_image(png, size, scene.name))
            wall += seconds
        img = previews[0]
        out.ids = scad.decode_passes(previews, len(scene.primitives))
        out.colour = img.astype(np.float32) / 255.0
        out.detail = {
            "wall_seconds": wall,
            "passes": len(previews),
            "undecided": int((out.ids == scad.UNDECIDED).sum()),
        }
        for i, t in enumerate(tr.tessellation):
            if t is not None:
                out.deviation_px[i] = t.deviation_px
        far = 0.9 * float(scad.view(scene, size)["far"])
        for i, p in enumerate(scene.primitives):
            if p.kind in ("GROUND", "PLANE"):
                out.slab_radius[i] = far
    except tools.ToolError as exc:
        out.error = str(exc)
    out.seconds = time.perf_counter() - t0
    return out


def _record_tessellation(out: Output, ms: mesh.MeshScene) -> None:
    for i, t in enumerate(ms.tessellation):
        if t is not None:
            out.deviation_px[i] = t.deviation_px
    for i, slab in ms.slabs.items():
        out.slab_radius[i] = float(np.linalg.norm(slab.v1) / 2)
