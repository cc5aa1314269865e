"""Colours that name primitives: the false-colour ID pictures of the report and the
mesh exports, and the colours OpenSCAD's preview is given so that a pixel's
chromaticity names its primitive (one module, imported by both translators).

OpenSCAD's preview shades a colour as ``colour * (0.2 + |n.l|)`` (openscad-manifold.md):
the chromaticity survives shading, so with every channel at most 0.8 (no clipping) a
pixel's nearest palette chromaticity names its primitive. Chromaticities crowd as the
palette grows (48 golden-ratio hues come within 0.016 of each other), so the preview
is told apart with :data:`DIGITS` colours only, 0.13 apart: a scene of more
primitives is previewed in several passes, pass k colouring primitive i by the k-th
base-:data:`DIGITS` digit of i (:func:`pass_colours`), and the digits are put together
again by the decoder (``csgcheck.translators.scad.decode_passes``).
"""

from __future__ import annotations

import colorsys
import math

import numpy as np

from csgcheck.scenes.ids import LAMP, UNDECIDED

#: Grey of the lamps (never a palette colour: the palette has no grey).
LAMP_COLOUR = (0.5, 0.5, 0.5)
#: Colours told apart in one OpenSCAD preview pass (nearest chromaticities 0.13 apart).
DIGITS = 16


def palette(n: int) -> list[tuple[float, float, float]]:
    """``n`` colours of distinct chromaticity, every channel <= 0.8, none grey (hues by
    the golden ratio, two saturations): each prefix of the sequence is the palette of
    that many colours."""
    out = []
    for k in range(n):
        hue = (k * 0.618033988749895) % 1.0
        sat = (1.0, 0.55)[(k // 12) % 2]
        out.append(tuple(0.8 * c for c in colorsys.hsv_to_rgb(hue, sat, 1.0)))
    return out


def passes(n: int) -> int:
    """Preview passes needed to name ``n`` primitives with :data:`DIGITS` colours a pass."""
    return max(1, math.ceil(math.log(max(n, 1)) / math.log(DIGITS) - 1e-12)) if n > DIGITS else 1


def pass_colours(n: int, k: int) -> list[tuple[float, float, float]]:
    """The colour of each of ``n`` primitives in preview pass ``k``: the palette colour of
    its index's k-th base-DIGITS digit (in one pass, simply its own)."""
    digits = palette(min(n, DIGITS))
    return [digits[(i // DIGITS**k) % DIGITS] for i in range(n)]


def id_colours(ids: np.ndarray, n: int) -> np.ndarray:
    """False colours (float RGB) for an ID map: the palette brightened to full range, lamps
    grey, background black, an undecided pixel (-3) white."""
    pal = np.array([*(np.array(palette(max(n, 1))) / 0.8), LAMP_COLOUR, (0.0, 0.0, 0.0), (1.0, 1.0, 1.0)])
    lamp, background, undecided = len(pal) - 3, len(pal) - 2, len(pal) - 1
    idx = np.where(ids >= 0, ids, np.where(ids == LAMP, lamp, np.where(ids == UNDECIDED, undecided, background)))
    return pal[np.minimum(idx, len(pal) - 1)]
