"""Advice beside a renderer's unexplained flags, computed from its pictures: what a renderer
author's first run most likely got wrong in the declaration, not in the renderer.

A hint never explains, waives or changes a flag (its verdict and its key stay); it is a line
of ``Flag.hints``, printed under the flag on the console and shown on the scene's page. Each
is given only on evidence measured here:

- **encoding** (:func:`encoding_hint`): the renderer's colour differs from the reference's
  over most of the compared pixels, and the same file read in the other encoding
  (``colour = "linear"`` for ``"srgb"``, the IEC 61966-2-1 curve applied instead of undone)
  agrees at nearly all of them. A renderer that writes linear values into a ``colour.png``
  declared sRGB (the default) is the usual case: one flag over the whole lit picture.
- **model** (:func:`model_hint`): a shading flag over a large share of the picture, from a
  renderer that declares the full thesis model (the default when no ``[renderers.NAME.model]``
  is given). A renderer modelling less (no shadows, another specular term) differs so; what
  it models is measured by ``csgcheck suggest NAME`` (csgcheck/harness/studies/suggest.py),
  which the hint names. Not given where the encoding hint is (that difference is no model's).

The judge calls a renderer's ``hints`` (a tuple of callables, as it calls its ``predictors``)
with the comparison as the renderer is judged (the reference of its declared model) once its
flags are final; this module names no renderer and imports no judge stage above the flags'.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from csgcheck.harness.judge.flags import SHADING_THRESHOLD, Category, Flag, Verdict
from csgcheck.harness.judge.regions import edge_band
from csgcheck.harness.renderers.interface import RenderOutput
from csgcheck.harness.renderers.model import FULL

#: Share of the compared pixels that must differ for an encoding hint ("most of the picture").
ENCODING_DIFFERS = 0.5
#: Share that may still differ once the colour is read in the other encoding.
ENCODING_AGREES = 0.05
#: Share of the picture's foreground a shading flag must cover for a model hint.
MODEL_SHARE = 0.25


def linear_to_srgb(v: np.ndarray) -> np.ndarray:
    """The sRGB encoding (IEC 61966-2-1), the inverse of ``external.srgb_to_linear``."""
    v = np.clip(v, 0, 1)
    return np.where(v <= 0.0031308, 12.92 * v, 1.055 * v ** (1 / 2.4) - 0.055)


def srgb_to_linear(v: np.ndarray) -> np.ndarray:
    """The sRGB decoding (IEC 61966-2-1)."""
    return np.where(v <= 0.04045, v / 12.92, ((v + 0.055) / 1.055) ** 2.4)


def _compared(ref: RenderOutput, out: RenderOutput) -> np.ndarray:
    """Pixels whose colour says something about the encoding: IDs agree (the reference's
    where the renderer gives none), off the edge band, on a surface."""
    same = (ref.ids == out.ids) if out.ids is not None else np.ones(ref.ids.shape, bool)
    return same & ~edge_band(ref.ids) & (ref.ids >= 0)


def _differ_share(ref: np.ndarray, colour: np.ndarray, where: np.ndarray) -> float:
    diff = np.abs(np.clip(ref, 0, 1) - np.clip(colour, 0, 1)).max(axis=2)
    return float((diff[where] > SHADING_THRESHOLD).mean())


def encoding_hint(view, name: str, out: RenderOutput, flags: Sequence[Flag]) -> str | None:
    """The encoding hint (see the module docstring), or None without the evidence."""
    renderer = view.renderers[name]
    declared = str(getattr(renderer, "colour", "") or "")
    if declared not in ("srgb", "linear") or out.colour is None or view.ref.colour is None:
        return None
    where = _compared(view.ref, out)
    if where.sum() == 0:
        return None
    now = _differ_share(view.ref.colour, out.colour, where)
    if now < ENCODING_DIFFERS:
        return None
    other, looks = ("linear", "linear") if declared == "srgb" else ("srgb", "sRGB")
    # the file's values again (the harness undid the declared encoding), read the other way
    reread = linear_to_srgb(out.colour) if declared == "srgb" else srgb_to_linear(np.clip(out.colour, 0, 1))
    then = _differ_share(view.ref.colour, reread, where)
    if then > ENCODING_AGREES:
        return None
    return (
        f'its colour looks {looks}: declare colour = "{other}" ({100 * now:.0f} % of the compared pixels differ '
        f"read as {declared}, {100 * then:.1f} % read as {other})"
    )


def model_hint(view, name: str, out: RenderOutput, flags: Sequence[Flag]) -> str | None:
    """The model hint (see the module docstring) for the largest of ``flags``, or None."""
    if getattr(view.renderers[name], "model", FULL) != FULL:
        return None
    shading = [f for f in flags if f.category is Category.SHADING]
    foreground = int((view.ref.ids >= 0).sum()) if view.ref.ids is not None else 0
    if not shading or foreground == 0:
        return None
    share = max(f.area for f in shading) / foreground
    if share < MODEL_SHARE:
        return None
    return (
        f"a shading difference over {100 * share:.0f} % of the picture, and {name} declares no model (it is "
        f"compared with the full thesis model: shadows, the thesis's specular, reflection, LOCLWGT, lamps): if it "
        f"models less, run `csgcheck suggest {name}` to measure which model its pictures match, and declare it as "
        f"[renderers.{name}.model]"
    )


def advise(view, name: str, out: RenderOutput, flags: Sequence[Flag]) -> None:
    """Add the hints the evidence supports to ``flags`` (renderer ``name``'s unexplained
    shading flags; in place, ``Flag.hints``): the encoding's, else the model's. Nothing
    else of a flag changes."""
    mine = [f for f in flags if f.category is Category.SHADING and f.verdict is Verdict.UNEXPLAINED]
    if not mine or not out.ok:
        return
    hint = encoding_hint(view, name, out, mine) or model_hint(view, name, out, mine)
    if hint is None:
        return
    biggest = max(mine, key=lambda f: f.area)
    biggest.hints.append(hint)
