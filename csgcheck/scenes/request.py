"""What a picture of a scene is asked to be: one frozen set of render options, with one set
of defaults, shared by every renderer (the reference, POV-Ray, OpenSCAD, the mesh caster, a
user's own). It lives beside the scene model because every layer reads it: the reference
renderer (``csgcheck.reference_renderer.raycast.render``), the translators' emitters (nudge,
tessellation) and the harness's renderers (``csgcheck/harness/renderers``).

A renderer reads only the fields it can honour and says which (``Renderer.honoured``), so
that one cache keyed by (renderer, scene, honoured request) serves every consumer: POV-Ray's
picture does not depend on the reference's precision or its planted faults.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from enum import StrEnum

from csgcheck.scenes.model import Scene


class Precision(StrEnum):
    """The reference kernel's real type."""

    FP32 = "fp32"
    FP64 = "fp64"


class Specular(StrEnum):
    """The specular term: the thesis's, cut at N.H <= 0.6 (thesis §3.3), or plain Blinn
    (what POV-Ray computes)."""

    THESIS = "thesis"
    BLINN = "blinn"


class Term(StrEnum):
    """Shading terms the reference can leave out (run-time switches of its program): to attribute a
    disagreement to one of them, and to render a renderer's declared model
    (``csgcheck.harness.renderers.model``). ``LAMPS``: the lamps' spheres are not drawn (they still
    light the scene)."""

    SHADOWS = "shadows"
    AMBIENT = "ambient"
    LAMPS = "lamps"


#: Most N of N x N samples per pixel.
MAX_SAMPLES = 16


def _frozen(values, kind=None) -> frozenset:
    if isinstance(values, str):
        values = (values,)
    return frozenset(kind(v) if kind else str(v) for v in values)


@dataclass(frozen=True)
class RenderRequest:
    """The options of one render (every renderer's defaults are these).

    Attributes
    ----------
    size : (width, height), optional
        Pixel grid; None is the scene's XRES x YRES (:meth:`resolved` fills it in).
    precision : Precision
        The reference's real type (fp64 by default: the harness trades speed for accuracy).
    samples : int
        N for N x N stratified samples per pixel (box filter); 1 is the pixel centre.
    specular : Specular
        The thesis's cut specular or plain Blinn.
    csg_tolerance : float, optional
        CSG tolerance relative to the scene's size (None: the precision's default, 0: off;
        ``csgcheck.reference_renderer.program.csg_tolerance``).
    nudge : float
        Coincident faces moved apart by this share of the scene's size (the translators'
        ``--nudge``: a difference's subtrahend and an intersection's operand grow).
    terms_off : frozenset of Term
        Shading terms left out.
    faults : frozenset of str
        Planted faults of the self-test (``csgcheck.reference_renderer.faults.FAULTS``).
    timeout : float, optional
        Seconds an outside program may run (None: ``$CSGCHECK_TOOL_TIMEOUT`` or 300).
    pov_tolerances : bool
        The reference emulates POV-Ray's absolute tolerances (to predict where POV-Ray must
        differ; never for its own picture).
    pov_inside : bool
        The reference shades what is seen from inside a solid as POV-Ray does: every
        normal turned towards the ray that meets it (source/backend/render/trace.cpp:
        464-467), a shadow feeler blocked only by a surface it crosses (trace.cpp:
        1969-1975), where the thesis's reading keeps normals outward and blocks a feeler by
        any solid it runs through (to predict where POV-Ray must differ; never for its own
        picture).
    aovs : bool
        Whether the ID map (and surface, depth, normal where the renderer has them) is wanted.
    shaded : bool
        Whether the shaded picture is wanted (POV-Ray renders it in a pass of its own).
    tessellation_px : float
        Largest deviation of a tessellated surface from the true one, in pixels on screen
        (OpenSCAD and the mesh caster).
    antialias : float, optional
        POV-Ray's adaptive anti-aliasing threshold (``+A``), None for none.
    pixel_offset : (dx, dy)
        The reference's samples moved by this many pixels, right and down: every edge of its
        picture, a shadow's and a reflection's among them, moves the other way (the
        light-path band's evidence, ``csgcheck.harness.judge.compare``; never for its own picture).
    """

    size: tuple[int, int] | None = None
    precision: Precision = Precision.FP64
    samples: int = 1
    specular: Specular = Specular.THESIS
    csg_tolerance: float | None = None
    nudge: float = 0.0
    terms_off: frozenset[Term] = field(default_factory=frozenset)
    faults: frozenset[str] = field(default_factory=frozenset)
    timeout: float | None = None
    pov_tolerances: bool = False
    pov_inside: bool = False
    aovs: bool = True
    shaded: bool = True
    tessellation_px: float = 0.25
    antialias: float | None = None
    pixel_offset: tuple[float, float] = (0.0, 0.0)

    def __post_init__(self):
        set_ = object.__setattr__
        try:
            set_(self, "precision", Precision(self.precision))
            set_(self, "specular", Specular(self.specular))
            set_(self, "terms_off", _frozen(self.terms_off, Term))
        except ValueError as exc:
            raise ValueError(f"render request: {exc}") from None
        set_(self, "faults", _frozen(self.faults))
        if self.size is not None:
            set_(self, "size", (int(self.size[0]), int(self.size[1])))
            if min(self.size) < 1:
                raise ValueError(f"render request: size {self.size[0]}x{self.size[1]}, expected at least 1x1")
        if not 1 <= self.samples <= MAX_SAMPLES:
            raise ValueError(f"render request: samples {self.samples}, expected 1 to {MAX_SAMPLES}")
        for name in ("csg_tolerance", "timeout", "antialias"):
            value = getattr(self, name)
            if value is not None and not (math.isfinite(value) and value >= 0):
                raise ValueError(f"render request: {name} {value}, expected a finite number >= 0")
        if not (math.isfinite(self.nudge) and self.nudge >= 0):
            raise ValueError(f"render request: nudge {self.nudge}, expected a finite number >= 0")
        set_(self, "pixel_offset", (float(self.pixel_offset[0]), float(self.pixel_offset[1])))
        if not all(math.isfinite(v) and abs(v) <= 1 for v in self.pixel_offset):
            raise ValueError(f"render request: pixel_offset {self.pixel_offset}, expected two numbers in [-1, 1]")
        if not (math.isfinite(self.tessellation_px) and self.tessellation_px > 0):
            raise ValueError(f"render request: tessellation_px {self.tessellation_px}, expected > 0")

    def resolved(self, scene: Scene) -> RenderRequest:
        """This request with ``size`` filled in from the scene's XRES x YRES when it is None."""
        if self.size is not None:
            return self
        return dataclasses.replace(self, size=(scene.resolution.xres, scene.resolution.yres))

    def replace(self, **changes) -> RenderRequest:
        """A copy with ``changes`` (``dataclasses.replace``)."""
        return dataclasses.replace(self, **changes)

    def only(self, fields: frozenset[str]) -> RenderRequest:
        """This request with every field not in ``fields`` back at its default: what a
        renderer that reads only ``fields`` sees (its cache key)."""
        defaults = RenderRequest()
        return dataclasses.replace(
            self, **{f.name: getattr(defaults, f.name) for f in dataclasses.fields(self) if f.name not in fields}
        )
