"""Mitsuba 3 as a renderer: the scene's manifold3d mesh (``csgcheck.translators.mesh``, as the
mesh caster's, :mod:`.mesh`) rendered by Mitsuba 3 (``pip install 'csgcheck[mitsuba]'``) in
colour under the model it can express (:attr:`Mitsuba.model`), with its ``aov`` integrator's
``shape_index`` giving the IDs. This is the one module that imports Mitsuba.

How each term of the thesis's shading (thesis.md §3, ``reference_renderer/kernels/shade.cl``
``local_colour``) is made Mitsuba's own radiance (sources: mitsuba3 tag v3.9.1):

- Diffuse, per lamp ``k``: one pass with a ``point`` emitter at the lamp (intensity
  ``pi INTENS``) and a ``diffuse`` BSDF of reflectance ``LOCLWGT DIFRFL`` on every surface,
  rendered by the ``direct`` integrator with ``emitter_samples`` 1 and ``bsdf_samples`` 0.
  ``direct`` adds ``bsdf_val * emitter_val`` of the one sampled emitter
  (src/integrators/direct.cpp:159-183; a point light is a delta: MIS weight 1), the
  diffuse BSDF's value is ``reflectance / pi * cos`` (src/bsdfs/diffuse.cpp:126-139), the
  point emitter's ``intensity / r^2`` (src/emitters/point.cpp:134-145), and its shadow ray
  (``test_visibility``) is Mitsuba's feeler. The thesis's lamps have no fall-off, so each
  pass is multiplied per pixel by ``r^2``, ``r`` the distance from the lamp to the hit
  point Mitsuba shaded (its ``position`` AOV of the same pass, src/integrators/aov.cpp:271-274):
  the one step that is not Mitsuba's, exact to float32 (the ``r^2`` it divided by is the
  same point's). One pass per lamp, since each has its own ``r``; the passes are summed.
- Ambient ``LOCLWGT AMBIENT AMBRFL``, a constant per material: an ``area`` emitter of that
  radiance on each primitive's mesh, rendered by the ``path`` integrator with ``max_depth``
  1, which adds the emission of the surface a camera ray meets and nothing else
  (src/integrators/path.cpp:204-230: the direct emission, then no further bounce). The
  ``area`` emitter is one-sided (src/emitters/area.cpp:83-87): the mesh's triangles face
  out of their solid, and a camera outside every solid sees no back face.
- Lamps drawn, ``LOCLWGT INTENS``: analytic ``sphere`` shapes with an ``area`` emitter of that
  radiance in the same emission pass. The lit passes leave them out (the reference's
  feelers pass through lamps: ``render.cl`` ``nearest_hit`` puts lamps in camera rays only)
  and count only where the emission pass's ``shape_index`` is their own (a lamp hides what
  lies behind it).
- Not expressible, declared (:attr:`Mitsuba.model`): the specular term (thesis's cut or
  plain Blinn: no BSDF of Mitsuba's is ``SPCRFL (N.H)^GLOSS``), mirror reflection, and the
  ``CHECKER`` texture (Mitsuba's ``checkerboard`` lies in a shape's UV space, not the 3-D
  cubes of the project's reading).

Geometry: the mesh caster's mesh (``translators.mesh.build``, each top-level solid's own,
one Mitsuba ``mesh`` per primitive's share of it), with each triangle corner's normal the
primitive's exact one there (:func:`corner_normals`): Mitsuba interpolates them
(``has_vertex_normals``), so N.L is off only by the facet's distance from the surface,
which the build tolerance keeps to :data:`SHADING_SAGITTA` of each radius
(:func:`build_tolerance`; the faceted normal of features' spheres at 96x60 is a median 7 to 12
degrees off). The
allowance the judge grants is that tolerance's (``RenderOutput.tolerance_px``).

Sampling: the ``stratified`` sampler with ``jitter`` false and ``sample_count`` 1 puts every
sample at the stratum's centre, 0.5 (src/samplers/stratified.cpp:126, 145-149), and the
integrator's sample position is the pixel plus that (src/render/integrator.cpp:464-465), so
each pixel's one ray goes through its centre as the reference's does; the ``box`` filter
puts it in its own pixel only (integrator.cpp:519).

Camera: ``perspective`` with ``fov`` along x from the plane width and ``FLENGTH``, and
``to_world`` ``look_at`` the eye, forward and up (src/sensors/perspective.cpp: its pixels
are square, a ``to_world`` with a scale is refused, :144). So a size of another aspect than
the scene's framing is refused (:attr:`Mitsuba.square_pixels`), as OpenSCAD's is.

Precision: Mitsuba is float32. The mesh is moved to the eye and scaled by a power of two
(exact) so that the scene is :data:`SCENE_UNITS` across: Mitsuba's secondary rays leave a
surface offset by ``(1 + max|p|) * 1500 * 2^-24`` (include/mitsuba/render/interaction.h:
165-169, ``RayEpsilon``, include/mitsuba/core/math.h:18), relative to the distance from the
eye once ``|p|`` is large, and a shadow ray stops ``10 RayEpsilon`` of its length short of
the lamp (interaction.h:145-151).
"""

from __future__ import annotations

import functools
import math
import os
import time
from dataclasses import dataclass
from enum import Enum

import numpy as np

from csgcheck.harness.renderers import mitsuba_limits
from csgcheck.harness.renderers.interface import LAMP, RenderOutput, attempt
from csgcheck.harness.renderers.mesh import MAX_SLAB_RADIUS
from csgcheck.harness.renderers.mitsuba_mesh import CAP_COSINE, SHADING_SAGITTA, build_tolerance, corner_normals  # noqa: F401
from csgcheck.harness.renderers.model import RendererModel, SpecularModel
from csgcheck.scenes import Camera, Scene, transform
from csgcheck.scenes.geometry import scene_extent
from csgcheck.scenes.request import RenderRequest
from csgcheck.translators import mesh as meshes
from csgcheck.translators.mesh import TriangleMesh

#: The variant used: ``scalar_rgb``, which runs on any CPU. ``llvm_ad_rgb`` needs libLLVM at
#: run time (the wheel ships none), and drjit 1.5.0 emits ``llvm.minimum``, which the
#: x86 backend of the system's libLLVM 15 cannot select: the process aborts
#: (``LLVM ERROR: Cannot select: f32 = fminimum``) on the first render, past any handler.
#: With a newer libLLVM (``DRJIT_LIBLLVM_PATH``) it is faster once its kernels are compiled
#: (goruntu1 at 320x200: 0.26 s against scalar's 2.2 s, after 1.5 s of compiling per
#: process) and gives the same IDs: ``CSGCHECK_MITSUBA_VARIANT=llvm_ad_rgb`` picks it.
VARIANTS = ("scalar_rgb", "llvm_ad_rgb")
#: The environment variable that picks another of :data:`VARIANTS`.
VARIANT_ENV = "CSGCHECK_MITSUBA_VARIANT"

#: What to install where Mitsuba is missing.
INSTALL = "pip install 'csgcheck[mitsuba]'"

#: Relative precision of the geometry: float32 vertices and float32 ray tests (ulp 2^-23),
#: as the mesh caster's.
RELATIVE_PRECISION = 2.0**-23

#: The scene's size after scaling (a power of two near it): large enough that Mitsuba's
#: ray offset ``(1 + max|p|) RayEpsilon`` is relative to the hit's distance from the eye
#: (8.9e-5 of it), not an absolute length that a small scene would feel.
SCENE_UNITS = 1024.0

#: Mitsuba's near clip, in scaled units (the reference has none; perspective.cpp's default
#: 1e-2 would clip a scene near the eye) and far clip (the slabs reach 1000 scene sizes).
NEAR_CLIP = 1e-4
FAR_CLIP = 1e9


class Pass(Enum):
    """The renders one picture takes (module docstring): the emission (ambient and lamps,
    with the IDs), and one lit pass per lamp."""

    EMISSION = "emission"
    LIT = "lit"


class MitsubaMissingError(RuntimeError):
    """Mitsuba 3 (or every variant of :data:`VARIANTS`) cannot be loaded."""


@functools.cache
def variant() -> str:
    """The variant of :data:`VARIANTS` chosen (:data:`VARIANT_ENV`, else the first), set as
    Mitsuba's; raises :class:`MitsubaMissingError` (with :data:`INSTALL`) where Mitsuba or
    that variant does not load."""
    chosen = os.environ.get(VARIANT_ENV) or VARIANTS[0]
    if chosen not in VARIANTS:
        raise MitsubaMissingError(f"{VARIANT_ENV}={chosen!r}, expected one of {', '.join(VARIANTS)}")
    try:
        import mitsuba as mi
    except ImportError as exc:
        raise MitsubaMissingError(f"Mitsuba 3 missing ({exc.name}): {INSTALL}") from None
    try:
        mi.set_variant(chosen)
        mi.load_dict({"type": "scene"})  # llvm_ad_rgb fails here without libLLVM
    except Exception as exc:  # Mitsuba raises ImportError, RuntimeError or its own
        why = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        raise MitsubaMissingError(f"Mitsuba variant {chosen} does not load ({why})") from None
    return chosen


def _mi():
    """Mitsuba with its variant set (every call: another module may have set another)."""
    import mitsuba as mi

    name = variant()
    if mi.variant() != name:
        mi.set_variant(name)
    return mi


@functools.cache
def version() -> str:
    """``Mitsuba 3.9.1 (llvm_ad_rgb) + manifold3d X``, or ``Mitsuba missing: pip install ...``."""
    from importlib.metadata import PackageNotFoundError
    from importlib.metadata import version as package_version

    try:
        name = variant()
        return f"Mitsuba {package_version('mitsuba')} ({name}) + manifold3d {package_version('manifold3d')}"
    except MitsubaMissingError as exc:
        return str(exc)
    except PackageNotFoundError as exc:
        return f"Mitsuba missing ({exc.name}): {INSTALL}"


@dataclass(frozen=True)
class Frame:
    """The scene moved to the eye and scaled by a power of two (both exact in float64, and
    the power of two keeps float32's relative precision): ``local = (world - eye) * scale``."""

    eye: np.ndarray
    scale: float

    @classmethod
    def of(cls, scene: Scene) -> Frame:
        size = scene_extent(scene)[0]
        return cls(np.array(scene.observer.obspos, float), 2.0 ** round(math.log2(SCENE_UNITS / size)))

    def local(self, points) -> np.ndarray:
        return (np.asarray(points, float) - self.eye) * self.scale


def _material_of(scene: Scene, i: int):
    return scene.material(scene.primitives[i].matl)


def _mesh(mi, name: str, corners: np.ndarray, normals: np.ndarray, props):
    """A Mitsuba ``Mesh`` of triangles given by their corners (``(m, 3, 3)``, one vertex each,
    so that each corner carries its own normal)."""
    m = len(corners)
    shape = mi.Mesh(name, vertex_count=3 * m, face_count=m, has_vertex_normals=True, props=props)
    params = mi.traverse(shape)
    for key, values in (
        ("vertex_positions", corners.astype(np.float32).ravel()),
        ("vertex_normals", normals.astype(np.float32).ravel()),
        ("faces", np.arange(3 * m, dtype=np.uint32)),
    ):
        params[key] = type(params[key])(values)
    params.update()
    return shape


def _rgb(values) -> dict:
    return {"type": "rgb", "value": [float(x) for x in values]}


def diffuse_reflectance(scene: Scene, i: int) -> np.ndarray:
    """``LOCLWGT DIFRFL`` of primitive ``i``: the diffuse BSDF's reflectance (before the
    pass's common scale, :func:`_lit_scale`). A CHECKER material is drawn as DUZ (the model
    declares ``checker = false``: the reference renders it so)."""
    return np.array(scene.environment.loclwgt) * np.array(_material_of(scene, i).difrfl)


def ambient_radiance(scene: Scene, i: int) -> np.ndarray:
    """``LOCLWGT AMBIENT AMBRFL`` of primitive ``i``: its area emitter's radiance."""
    env, amb = scene.environment, scene.ambient
    return np.array(env.loclwgt) * np.array(amb.intens) * np.array(_material_of(scene, i).ambrfl)


def _lit_scale(scene: Scene, labels) -> float:
    """The factor every reflectance is divided by and the lamp's intensity multiplied by,
    so that each reflectance lies in [0, 1] as Mitsuba's ``rgb`` reflectance must
    (src/spectra/srgb.cpp:56 refuses another): the pass is the same, scaled by nothing."""
    rho = [diffuse_reflectance(scene, i).max() for i in labels if i >= 0]
    return max([1.0, *rho])


@dataclass
class Geometry:
    """The scene's mesh in Mitsuba's frame: per shape name, its label (primitive index, -1
    for an unlabelled triangle, :data:`LAMP` for a lamp) and its corners and normals."""

    frame: Frame
    parts: dict[str, tuple[int, np.ndarray, np.ndarray]]
    triangles: int


def geometry(scene: Scene, tm: TriangleMesh) -> Geometry:
    """One shape per primitive's share of the CSG result (its labelled triangles), in the
    eye's scaled frame (:class:`Frame`)."""
    frame = Frame.of(scene)
    normals = corner_normals(scene, tm) if tm.count else np.zeros((0, 3, 3))
    corners = frame.local(tm.vertices)[tm.triangles] if tm.count else np.zeros((0, 3, 3))
    parts = {}
    for label in np.unique(tm.primitive):
        sel = tm.primitive == label
        name = f"prim{label}" if label >= 0 else "unlabelled"
        parts[name] = (int(label), corners[sel], normals[sel])
    return Geometry(frame, parts, tm.count)


def _shapes(mi, scene: Scene, g: Geometry, which: Pass, lamp: int | None = None) -> dict:
    """The Mitsuba shapes (and emitter) of one pass (:class:`Pass`)."""
    out: dict = {}
    labels = [label for label, _, _ in g.parts.values()]
    scale = _lit_scale(scene, labels)
    for name, (label, corners, normals) in g.parts.items():
        props = mi.Properties()
        if which is Pass.LIT:
            rho = diffuse_reflectance(scene, label) / scale if label >= 0 else np.zeros(3)
            props["bsdf"] = mi.load_dict({"type": "diffuse", "reflectance": _rgb(rho)})
        elif label >= 0 and ambient_radiance(scene, label).any():
            props["emitter"] = mi.load_dict({"type": "area", "radiance": _rgb(ambient_radiance(scene, label))})
        out[name] = _mesh(mi, name, corners, normals, props)
    if which is Pass.EMISSION:
        loclwgt = np.array(scene.environment.loclwgt)
        for k, lp in enumerate(scene.lamps):
            out[f"lamp{k}"] = {
                "type": "sphere",
                "center": [float(x) for x in g.frame.local(lp.loc)],
                "radius": float(lp.radius * g.frame.scale),
                "emitter": {"type": "area", "radiance": _rgb(loclwgt * np.array(lp.intens))},
            }
    else:
        lp = scene.lamps[lamp]
        out["light"] = {
            "type": "point",
            "position": [float(x) for x in g.frame.local(lp.loc)],
            "intensity": _rgb(math.pi * scale * np.array(lp.intens)),
        }
    return out


def _sensor(mi, cam: Camera) -> dict:
    """The ``perspective`` sensor of the scene's camera at the eye (the frame's origin): the
    x field of view from the plane's width and ``FLENGTH``, one pixel-centre sample."""
    f, u = np.array(cam.forward), np.array(cam.up)
    return {
        "type": "perspective",
        "fov_axis": "x",
        "fov": math.degrees(2.0 * math.atan(0.5 * cam.width / cam.flength)),
        "to_world": mi.ScalarTransform4f().look_at(origin=[0.0, 0.0, 0.0], target=f.tolist(), up=u.tolist()),
        "near_clip": NEAR_CLIP,
        "far_clip": FAR_CLIP,
        "film": {
            "type": "hdrfilm",
            "width": cam.xres,
            "height": cam.yres,
            "rfilter": {"type": "box"},
            "pixel_format": "rgba",
            "component_format": "float32",
        },
        "sampler": {"type": "stratified", "sample_count": 1, "jitter": False},
    }


#: The AOVs every pass writes after its RGBA: the shape index and the hit position.
AOVS = "si:shape_index,pp:position"


def _integrator(which: Pass) -> dict:
    inner = (
        {"type": "path", "max_depth": 1}
        if which is Pass.EMISSION
        else {"type": "direct", "emitter_samples": 1, "bsdf_samples": 0}
    )
    return {"type": "aov", "aovs": AOVS, "inner": inner}


@dataclass
class PassImage:
    """One pass: its radiance ``(H, W, 3)``, the label of the shape each pixel shows
    (``(H, W)``; -1 none) and the hit position in the scaled frame ``(H, W, 3)``."""

    rgb: np.ndarray
    labels: np.ndarray
    position: np.ndarray


def render_pass(scene: Scene, g: Geometry, cam: Camera, which: Pass, lamp: int | None = None) -> PassImage:
    """Mitsuba's render of one pass, its shape indices turned into labels: in a scalar
    variant 1 + the shape's place in ``scene.shapes()`` (0 background), in a JIT variant
    the shape's registry id (src/integrators/aov.cpp:235-239, 330-343)."""
    mi = _mi()
    import drjit as dr

    desc = {"type": "scene", "sensor": _sensor(mi, cam), "integrator": _integrator(which)}
    desc.update(_shapes(mi, scene, g, which, lamp))
    ms = mi.load_dict(desc)
    img = np.array(mi.render(ms), dtype=np.float64)
    by_name = {name: label for name, (label, _, _) in g.parts.items()}
    by_name.update({f"lamp{k}": LAMP for k in range(len(scene.lamps))})
    index = {}
    for k, shape in enumerate(ms.shapes(), 1):
        if dr.is_jit_v(mi.Float):
            k = int(dr.reinterpret_array(mi.UInt32, mi.ShapePtr(shape))[0])
        index[k] = by_name[shape.id()]
    raw = np.rint(img[..., 4]).astype(np.int64)
    labels = np.full(raw.shape, -1, np.int32)
    for k, label in index.items():
        labels[raw == k] = label
    return PassImage(img[..., :3], labels, img[..., 5:8])


def composite(scene: Scene, g: Geometry, emission: PassImage, lit: list[PassImage]) -> np.ndarray:
    """The picture: the emission pass plus each lamp's lit pass times ``pi r^2`` (in the
    intensity: ``r^2`` here), ``r`` from the lamp to the point that pass shaded, where that
    pass shows what the emission pass shows (not where a lamp hides it)."""
    colour = emission.rgb.copy()
    for lp, image in zip(scene.lamps, lit, strict=True):
        r2 = np.sum((image.position - g.frame.local(lp.loc)) ** 2, axis=2)
        same = (image.labels == emission.labels) & (emission.labels != -1)
        colour += np.where(same[..., None], image.rgb * r2[..., None], 0.0)
    return colour.astype(np.float32)


class Mitsuba:
    """Mitsuba 3 rendering the manifold mesh (module docstring): colour under
    :attr:`model`, IDs from its ``shape_index`` AOV."""

    name = "mitsuba"
    label = "Mitsuba 3 (manifold3d mesh)"
    has_ids = True
    waits = False
    honours = frozenset({"size", "nudge", "tessellation_px"})
    #: what Mitsuba renders exactly (module docstring): no specular, no reflection, no checker
    model = RendererModel(specular=SpecularModel.NONE, reflection=0, checker=False)
    #: its documented behaviour (``mitsuba_limits.py``), for the judge
    predictors = mitsuba_limits.PREDICTORS
    #: its pixels are square (perspective.cpp: one field of view, no scale in ``to_world``)
    square_pixels = True
    relative_precision = RELATIVE_PRECISION
    #: what a fault could sit in for it and another renderer (judge/cross.py): the manifold
    #: mesh it draws is the mesh caster's, so it is no independent witness of the mesh
    lineage = frozenset({"manifold-mesh", "mitsuba"})
    #: what its colour is, for the report
    colour_caption = "Mitsuba 3, diffuse and ambient (linear)"

    def version(self) -> str:
        return version()

    def render(self, scene: Scene, request: RenderRequest) -> RenderOutput:
        request = request.resolved(scene)
        with attempt(self, Exception, lambda exc: f"mitsuba failed on {scene.name}: {exc}") as out:
            variant()  # MitsubaMissingError: the failure names the extra to install
            t0 = time.perf_counter()
            s = transform.nudge(scene, request.nudge, scene_extent(scene)[0]) if request.nudge else scene
            tol = build_tolerance(s, request)
            ms = meshes.build(s, tol, request.size, MAX_SLAB_RADIUS * scene_extent(s)[0])
            tm = meshes.triangles(ms, separate=True)
            g = geometry(s, tm)
            cam = Camera.from_scene(s, request.size)
            t1 = time.perf_counter()
            emission = render_pass(s, g, cam, Pass.EMISSION)
            lit = [render_pass(s, g, cam, Pass.LIT, k) for k in range(len(s.lamps))]
            out.ids = emission.labels
            out.colour = composite(s, g, emission, lit)
            out.timings = {
                "triangles": g.triangles,
                "passes": 1 + len(lit),
                "build_seconds": t1 - t0,
                "render_seconds": time.perf_counter() - t1,
                "variant": variant(),
            }
            # what was asked and what was drawn: the judge grants the allowance (judge/allowance.py)
            out.tolerance_px = tol
            out.meshes = meshes.leaf_meshes(ms)
            out.slabs = dict(ms.slabs)
        return out
