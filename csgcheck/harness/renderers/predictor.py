"""What a renderer knows about itself, in the form the judge asks for it (issue 21).

The judge (``csgcheck/harness/judge/compare.py``) compares every renderer the same way and holds no
renderer's name. What differs between them lives with each adapter, as two things:

- its **relative precision** (``relative_precision``: how far, as a share of the scene's
  coordinates, it may misplace a surface; ``csgcheck.harness.judge.limits.precision_units``), and
- its **predictors** (``predictors``: a tuple of :class:`Predictor`), each one documented
  behaviour of the tool with its evidence: POV-Ray's distance cut-off and absolute
  tolerances, OpenSCAD's clipping planes and float32 geometry, ...

A predictor answers three questions, each from the scene, the reference's AOVs and renders
(the reference's or its own renderer's), never from the disagreement alone:

1. :meth:`Predictor.regions`, before comparing: where must this renderer differ from an
   exact one? (:class:`~csgcheck.harness.judge.limits.Prediction`: a disagreement there is predicted, not
   flagged, and the renderer is not required to show anything there.)
2. :meth:`Predictor.explain_ids`, after the ID maps are compared: which of the pixels left
   does this behaviour account for, and with what evidence? (:class:`Explanation`)
3. :meth:`Predictor.explain_colour`, after the colours are compared: likewise, given a
   :class:`ColourCase`; a predictor may also say which render of the reference the rest is
   to be compared with (``ColourCase.base``, ``ColourCase.changes``): the one that emulates
   the behaviour it explained, so later explanations and the term diagnosis see only what
   is left.

An explanation must rest on a render that reproduces the cause (the reference with the
tool's rule, or the tool on a scene where the cause is absent) agreeing with the renderer
there: never on position alone (issue 22). A renderer of your own gets the same machinery:
:class:`CoincidentShadowRays` serves every renderer that honours ``{nudge}``.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from typing import Protocol

import numpy as np

from csgcheck.harness.judge.flags import SHADING_THRESHOLD, Diagnosis
from csgcheck.harness.judge.limits import Prediction
from csgcheck.harness.renderers.interface import RenderOutput
from csgcheck.harness.renderers.model import RendererModel
from csgcheck.scenes import Scene
from csgcheck.scenes.request import RenderRequest


class Judged(Protocol):
    """What a predictor sees of a comparison (``csgcheck.harness.judge.compare.Comparison`` is one; the
    judge imports the renderers, never the other way round)."""

    scene: Scene
    request: RenderRequest
    ref: RenderOutput
    model: RendererModel
    predictions: list[Prediction]

    @property
    def size(self) -> tuple[int, int]: ...

    def reference(self, scene: Scene | None = None, **changes) -> RenderOutput:
        """The reference's render of the declared model (cached)."""
        ...

    def render(self, name: str, scene: Scene | None = None, **changes) -> RenderOutput:
        """Renderer ``name``'s render, in the scene's window (cached)."""
        ...

    def label(self, name: str) -> str: ...

    def nudge_of(self, name: str) -> float: ...


@dataclass(frozen=True)
class Explanation:
    """Pixels a documented behaviour accounts for, and the evidence."""

    mask: np.ndarray = field(repr=False)
    diagnosis: Diagnosis
    detail: str


@dataclass
class ColourCase:
    """One renderer's colour as the judge compares it, handed to each predictor in turn.

    Attributes
    ----------
    colour, ids : arrays
        The renderer's colour and IDs (its nudged render's where coincident surfaces were
        found: there the question is the surface the reference shows).
    rest : (H, W) bool
        The disagreeing pixels no explanation has taken yet (the judge removes each
        explanation's pixels before asking the next predictor).
    base : (H, W, 3)
        The reference's colour the rest is compared with: its render of the model, or one
        a predictor has chosen (:attr:`changes`).
    changes : dict
        The request changes that make :attr:`base` (the term variants use them too).
    """

    colour: np.ndarray = field(repr=False)
    ids: np.ndarray = field(repr=False)
    rest: np.ndarray = field(repr=False)
    base: np.ndarray = field(repr=False)
    changes: dict[str, object] = field(default_factory=dict)


class Predictor:
    """One documented behaviour of a renderer (see the module docstring); each method's
    default predicts and explains nothing."""

    def regions(self, cmp: Judged, name: str) -> list[Prediction]:
        """Where renderer ``name`` must differ from an exact renderer on this scene."""
        return []

    def explain_ids(self, cmp: Judged, name: str, rest: np.ndarray) -> list[Explanation]:
        """The pixels of ``rest`` (IDs disagreeing, unpredicted) this behaviour accounts for."""
        return []

    def explain_colour(self, cmp: Judged, name: str, case: ColourCase) -> list[Explanation]:
        """The pixels of ``case.rest`` (IDs agreeing, colours not) this behaviour accounts for."""
        return []


class CoincidentShadowRays(Predictor):
    """Shadow feelers that pass coincident faces: where the renderer's render of the nudged
    scene changes there and agrees with the reference, which of two coincident faces a
    feeler meets first decided the colour (the same test as the coincidence of visible
    surfaces, ``diagnose.diagnose_classification``). Any renderer that honours ``nudge``."""

    def explain_colour(self, cmp: Judged, name: str, case: ColourCase) -> list[Explanation]:
        if not case.rest.any():
            return []
        nudge = cmp.nudge_of(name)
        nudged = cmp.render(name, nudge=nudge)
        if not nudged.ok or nudged.colour is None:
            return []
        mask = case.rest & ~differ(case.base, nudged.colour) & differ(case.colour, nudged.colour)
        detail = f"{cmp.label(name)} with --nudge {nudge:.3g} agrees: shadow feelers pass coincident faces differently"
        return [Explanation(mask, Diagnosis.COINCIDENT_SHADOW_RAYS, detail)]


def differ(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Pixels whose colours differ by more than the shading threshold (largest channel)."""
    return np.abs(np.clip(a, 0, 1) - np.clip(b, 0, 1)).max(axis=2) > SHADING_THRESHOLD


def direct(scene: Scene) -> Scene:
    """``scene`` without reflection (RDEPTH 1): the visible hit's light alone."""
    if scene.environment.rdepth <= 1:
        return scene
    return dataclasses.replace(scene, environment=dataclasses.replace(scene.environment, rdepth=1))


def predictors_of(renderer: object) -> tuple[Predictor, ...]:
    """The renderer's predictors (none for a renderer that declares none)."""
    return tuple(getattr(renderer, "predictors", ()))


def lineage_of(renderer: object) -> frozenset[str]:
    """What the renderer shares with others (its ``lineage``, :class:`~.interface.Renderer`):
    the code, library or translation a fault could sit in for both. A renderer that declares
    none shares nothing: its lineage is its own name. Two renderers are independent witnesses
    of each other when their lineages are disjoint (``csgcheck.harness.judge.cross``)."""
    declared = getattr(renderer, "lineage", None)
    return frozenset(declared) if declared else frozenset({str(getattr(renderer, "name", ""))})


def relative_precision_of(renderer: object) -> float:
    """The renderer's relative precision (0: exact as far as the judge knows)."""
    return float(getattr(renderer, "relative_precision", 0.0))
