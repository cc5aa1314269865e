"""Which declared model a renderer's pictures match best (``csgcheck suggest``): a starting
declaration for a newcomer, measured, printed, never applied.

The reference renders any :class:`~csgcheck.harness.renderers.model.RendererModel` exactly, so the
model that explains a renderer's pictures best is found by measuring: render the renderer
once per scene, then the reference's variants, and keep the model with the smallest
residual. The search is coordinate descent over the keys (start from the full thesis model;
each round, change the one key whose change lowers the residual most; stop when none does):
at most a few dozen reference renders instead of every combination. The residual is the
share of pixels that disagree, by ID or by colour over the shading threshold, off the
reference's one-pixel edge band (where pixels legitimately differ), summed over the scenes.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

from csgcheck.harness.judge.flags import SHADING_THRESHOLD
from csgcheck.harness.judge.regions import edge_band
from csgcheck.harness.renderers import (
    FULL,
    Reference,
    RenderCache,
    Renderer,
    RendererModel,
    RenderOutput,
    SpecularModel,
)
from csgcheck.scenes import Scene
from csgcheck.scenes.ids import LAMP
from csgcheck.scenes.request import RenderRequest


@dataclass(frozen=True)
class Fit:
    """One model's residual against a renderer's pictures.

    Attributes
    ----------
    model : RendererModel
    disagree : float
        Share of the compared pixels (all scenes) whose ID or colour disagrees.
    mean_diff : float
        Mean absolute colour difference (largest channel) where the IDs agree.
    """

    model: RendererModel
    disagree: float
    mean_diff: float


def alternatives(model: RendererModel, scenes: Sequence[Scene]) -> list[RendererModel]:
    """The models one key away from ``model`` that can change these scenes' pictures."""
    out = []
    for key in ("shadows", "local_weight", "lamps_visible", "ambient", "checker"):
        out.append(dataclasses.replace(model, **{key: not getattr(model, key)}))
    out += [dataclasses.replace(model, specular=s) for s in SpecularModel if s is not model.specular]
    deepest = max(s.environment.rdepth for s in scenes) - 1
    for depth in sorted({0, deepest} - {model.reflection if model.reflection is not None else deepest}):
        out.append(dataclasses.replace(model, reflection=None if depth == deepest else depth))
    return out


def residual(ref: RenderOutput, out: RenderOutput) -> tuple[int, int, float]:
    """Pixels compared, pixels disagreeing, and the summed colour difference where IDs agree.

    Compared: the pixels off the reference's edge band, and every pixel where either picture
    draws a lamp. A lamp far away covers a few pixels, all of them edge band (operators at
    160x100: 6 px), so without them no scene tells ``lamps_visible`` (a renderer that draws
    no lamps was told "true")."""
    lamps = (ref.ids == LAMP) | (out.ids == LAMP if out.ids is not None else False)
    compared = ~edge_band(ref.ids) | lamps
    same = (ref.ids == out.ids) if out.ids is not None else np.ones_like(compared)
    diff = np.abs(np.clip(ref.colour, 0, 1) - out.colour).max(axis=2)
    bad = compared & (~same | (diff > SHADING_THRESHOLD))
    return int(compared.sum()), int(bad.sum()), float(diff[compared & same].sum())


def fit(
    model: RendererModel, scenes: Sequence[Scene], outputs: Sequence[RenderOutput], request: RenderRequest, cache
) -> Fit:
    """``model``'s residual over ``scenes`` against the renderer's ``outputs``."""
    from csgcheck.harness.judge.compare import in_window

    ref = Reference()
    n = bad = 0
    total = 0.0
    for scene, out in zip(scenes, outputs, strict=True):
        s, r = model.apply(scene, request.resolved(scene))
        rendered = in_window(cache.render(ref, s, r), scene, r.size)
        a, b, c = residual(rendered, out)
        n, bad, total = n + a, bad + b, total + c
    return Fit(model, bad / max(n, 1), total / max(n, 1))


def suggest(
    scenes: Sequence[Scene],
    renderer: Renderer,
    request: RenderRequest | None = None,
    progress: Callable[[Fit], None] | None = None,
) -> list[Fit]:
    """Every model tried, best first (see the module docstring). A failed render of
    ``renderer`` raises ``process.ToolError`` with its message."""
    from csgcheck.harness.judge.compare import in_window
    from csgcheck.harness.renderers.process import ToolError

    request = request or RenderRequest()
    cache = RenderCache()
    outputs = []
    for scene in scenes:
        r = request.resolved(scene)
        out = renderer.render(scene, r)
        if not out.ok or out.colour is None:
            raise ToolError(renderer.name, scene.name, out.failure or "gave no colour")
        outputs.append(in_window(out, scene, r.size))
    tried: dict[RendererModel, Fit] = {}

    def score(model: RendererModel) -> Fit:
        if model not in tried:
            tried[model] = fit(model, scenes, outputs, request, cache)
            if progress:
                progress(tried[model])
        return tried[model]

    best = score(FULL)
    while True:
        candidates = [score(m) for m in alternatives(best.model, scenes)]
        better = min(candidates, key=lambda f: (f.disagree, f.mean_diff))
        if (better.disagree, better.mean_diff) >= (best.disagree, best.mean_diff):
            break
        best = better
    return sorted(tried.values(), key=lambda f: (f.disagree, f.mean_diff))


def undetermined(fits: Sequence[Fit]) -> dict[str, list[object]]:
    """Per key of the best model (``fits[0]``) that these scenes cannot tell (another model
    with that key changed fits exactly as well), the values that fit alike: ``suggest``
    prints "cannot tell" for it and declares nothing, rather than the full model's value
    (a renderer that draws no lamps was told ``lamps_visible = true`` where no lamp shows)."""
    from csgcheck.harness.renderers.model import KEYS

    best = fits[0]
    out: dict[str, list[object]] = {}
    for f in fits[1:]:
        if (f.disagree, f.mean_diff) != (best.disagree, best.mean_diff):
            continue
        for key in KEYS:
            mine, theirs = getattr(best.model, key), getattr(f.model, key)
            if mine != theirs:
                values = out.setdefault(key, [mine])
                if theirs not in values:
                    values.append(theirs)
    return out
