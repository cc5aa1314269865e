"""The one renderer interface every consumer uses (compare, report, the studies, convert):
``renderer.render(scene, request) -> RenderOutput``, as pbrt-v4 has one interface for its
shapes. A renderer is the reference, an outside program driven through a translation
(POV-Ray, OpenSCAD), the mesh caster, or a user's own program (``external``).

A renderer says which fields of a :class:`~csgcheck.scenes.request.RenderRequest` it honours
(:attr:`Renderer.honours`): the rest cannot change its picture, so they are left out of its
cache key (:mod:`.cache`), and POV-Ray rendered once serves every reference variant.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field
from typing import Protocol, runtime_checkable

import numpy as np

from csgcheck.scenes import Scene
from csgcheck.scenes.ids import BACKGROUND, LAMP, UNDECIDED  # noqa: F401  (re-exported: the ID map's special values)
from csgcheck.scenes.request import RenderRequest

#: How an adapter reports a blank picture (the background colour everywhere, exit code 0)
#: where the reference shows primitives: the judge words the failure with it.
BLANK = "blank image (the background colour everywhere) with exit code 0"


@dataclass
class RenderOutput:
    """One renderer's pictures of a scene, or why there are none.

    Attributes
    ----------
    renderer : str
        The renderer's name (``ref``, ``pov``, ``scad``, ``mesh`` or a user's).
    colour : (H, W, 3) float32 or None
        Linear colour in [0, 1] (None: the renderer has none, or it was not asked for).
    ids : (H, W) int32 or None
        Index in ``Scene.primitives`` of the visible primitive per pixel; -1 background,
        :data:`LAMP` (-2) a lamp, :data:`UNDECIDED` not known for sure. None: the renderer has no ID map.
    surface, depth, normal, path : arrays or None
        Where the renderer has them (the reference: see ``reference_renderer.RenderResult``;
        ``path`` is its light-path signature, whose edges the light-path band marks).
    seconds : float
        Wall time of the whole render.
    timings : dict
        The renderer's own timings (build, trace, BVH) and counts (triangles, passes).
    version : str
        The tool and its version (``POV-Ray 3.7.0.10``), for the report.
    tolerance_px : float or None
        A tessellated renderer's: the largest deviation from the true surface, in pixels,
        it was asked to tessellate to (``RenderRequest.tessellation_px``); None: exact.
    meshes : dict
        A tessellated renderer's: per curved primitive, the mesh it drew (vertices ``(n, 3)``
        in scene coordinates, triangles ``(m, 3)``), which the judge measures against the
        scene's true surface (``csgcheck.harness.judge.allowance``).
    deviation_px : dict
        Per curved primitive, the deviation in pixels its silhouette may move by: what the
        judge grants (``allowance.granted``, from the scene, the tolerance asked and the
        meshes measured), never what the renderer says.
    deviation : dict
        The same in scene units: the inscribed surface lies within it of the true one.
    slabs : dict
        Per half-space primitive, its finite stand-in and so its reach (OpenSCAD, mesh:
        ``csgcheck.translators.mesh.Slab``).
    failure : str or None
        Why there is no picture: the tool's message and stderr tail.
    """

    renderer: str
    colour: np.ndarray | None = None
    ids: np.ndarray | None = None
    surface: np.ndarray | None = None
    depth: np.ndarray | None = None
    normal: np.ndarray | None = None
    path: np.ndarray | None = None
    seconds: float = 0.0
    timings: dict[str, object] = field(default_factory=dict)
    version: str = ""
    tolerance_px: float | None = None
    meshes: dict[int, tuple[np.ndarray, np.ndarray]] = field(default_factory=dict, repr=False)
    deviation_px: dict[int, float] = field(default_factory=dict)
    deviation: dict[int, float] = field(default_factory=dict)
    slabs: dict[int, object] = field(default_factory=dict)
    failure: str | None = None

    @property
    def ok(self) -> bool:
        return self.failure is None


@dataclass
class WitnessOutput:
    """What a witness of the scene's geometry saw: where its own evaluation of the model the
    scene was made from shows a surface, and how far along each ray (issue 39: an importer's
    fault is drawn alike by every renderer of the scene, and only the model's own evaluation
    can see it).

    Attributes
    ----------
    hit : (H, W) bool
        Pixels whose ray meets the witness's surface.
    depth : (H, W) float
        Distance along the ray to it (where ``hit``).
    deviation : dict
        Per primitive index of the scene, how far the witness's own surface may lie from the
        primitive's (scene units; its documented tessellation, never its output).
    deviation_px : dict
        The same in pixels at the primitive's nearest distance from the eye.
    nodes : dict
        Per primitive index, what the model calls it (``S3 (model.csg:12:5)``).
    failure : str or None
        Why there is nothing to compare.
    """

    hit: np.ndarray | None = None
    depth: np.ndarray | None = None
    deviation: dict[int, float] = field(default_factory=dict)
    deviation_px: dict[int, float] = field(default_factory=dict)
    nodes: dict[int, str] = field(default_factory=dict)
    failure: str | None = None


@runtime_checkable
class Witness(Protocol):
    """What the judge asks of a witness of the scene's geometry (:class:`WitnessOutput`):
    ``name`` and ``label`` as a renderer's, and ``witness(scene, request)``, which returns a
    failure, never raises."""

    name: str
    label: str

    def witness(self, scene: Scene, request: RenderRequest) -> WitnessOutput: ...


@runtime_checkable
class Renderer(Protocol):
    """What the harness asks of a renderer.

    Attributes
    ----------
    name : str
        Short name used on the command line and in reports (``pov``).
    label : str
        Name for people (``POV-Ray``).
    honours : frozenset of str
        The :class:`RenderRequest` fields that can change this renderer's output.
    has_ids : bool
        Whether it gives an ID map (classification flags) besides colour (shading flags).
    waits : bool
        Whether its render is mostly waiting on an outside program (POV-Ray's run is 0.65 s
        of wall time for 0.04 s of CPU on an empty scene): the engine then runs more than
        one scene at a time in each worker (``csgcheck.harness.fuzz.campaign.threads_per_worker``).

    A renderer may also declare (the judge reads each with a default, so it is no member of
    the protocol): ``model``, ``predictors``, ``relative_precision``, ``hints``, and
    ``lineage``, a frozenset of str naming what it shares with other renderers, the code or
    library a fault could sit in for both (``{"manifold-mesh"}`` for the mesh caster and any
    renderer of the manifold3d mesh, ``{"openscad"}``, ``{"pov-translation"}``,
    ``{"reference"}``). Two renderers whose lineages are disjoint are independent: one
    witnesses the other's explanations, and a disagreement both share against the reference
    is a likely reference bug (``csgcheck.harness.judge.cross``). Undeclared, it is the
    renderer's own name (``predictor.lineage_of``): independent of every other.
    """

    name: str
    label: str
    honours: frozenset[str]
    has_ids: bool
    waits: bool

    def render(self, scene: Scene, request: RenderRequest) -> RenderOutput:
        """Render ``scene`` as ``request`` asks; a failure is returned, never raised."""
        ...

    def version(self) -> str:
        """The tool and its version, or why it is not known (``POV-Ray missing``)."""
        ...


@contextmanager
def attempt(
    renderer: Renderer, catch: type[BaseException] | tuple = (), describe: Callable[[BaseException], str] = str
) -> Iterator[RenderOutput]:
    """A new :class:`RenderOutput` of ``renderer``, filled in by the ``with`` block and timed
    over it; an exception of ``catch`` (default ``process.ToolError``) raised in the block
    becomes its failure (``describe(exc)``), so that a render returns a failure, never raises."""
    from csgcheck.harness.renderers.process import ToolError

    catch = catch or ToolError
    out = RenderOutput(renderer.name, version=renderer.version())
    t0 = time.perf_counter()
    try:
        yield out
    except catch as exc:
        out.failure = describe(exc)
    finally:
        out.seconds = time.perf_counter() - t0


def key(renderer: Renderer, scene: Scene, request: RenderRequest) -> tuple:
    """The cache key of a render: the renderer, the scene (by value) and the request reduced
    to what the renderer honours, its size filled in."""
    return renderer.name, scene, request.resolved(scene).only(renderer.honours)
