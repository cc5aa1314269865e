"""Sub-pixel displacement of each primitive's silhouette between two ID maps (issue 10).

A primitive drawn 1 % too large moves its edges by a fraction of a pixel: a few per cent
of the one-pixel edge band disagree, under the band's limit (regions.EDGE_BAND_RATE), and
no region is flagged. The band's share of disagreeing pixels counts *how many* edges
moved, not *how far* or *which way*. This module measures the distance.

For primitive ``k``, the pixels that the reference gives to ``k`` and the other renderer
does not, minus those the other renderer gives to ``k`` and the reference does not, is
the signed area between the two silhouettes, in pixels; divided by the length of ``k``'s
silhouette, it is the mean displacement of the edge along its normal, positive where the
reference's ``k`` is the larger. This is the area-over-perimeter estimate of a mean
boundary displacement (as in the boundary displacement error of image segmentation,
Freixenet et al., ECCV 2002; here signed, so that edges moving both ways cancel, as
they do between two exact renderers that sample the same pixel centres). Its unsigned
twin, the area of the two silhouettes' symmetric difference over the same length
(:attr:`Shift.unsigned`), is the mean distance between them whichever way each part moved:
a primitive drawn as an ellipse, or moved sideways by a fraction of a pixel, has a signed
mean near zero and an unsigned one of its true displacement (issue 39). The length is
Cauchy-Crofton's estimate from the pixel grid: pi/4 times the number of horizontal and
vertical neighbour pairs that the silhouette separates (exact on average over
directions: a disc's is its perimeter within 2 %; a straight edge's within +-21 %, so a
displacement is known to that factor). Both renderers sample the pixel centres, so two
exact renderers agree to rounding and a systematic displacement of 0.1 px along 100 px
of edge is ten pixels of net area.

Pixels under a predicted region (a tessellation band, a documented limit) or a flagged
region are left out of both the area and the length; a tessellated renderer draws curved
primitives inside the true surface, by up to its deviation (the sagitta), which widens
the band of displacements allowed for it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy import ndimage

#: Largest mean displacement (pixels) of a silhouette between two exact renderers.
#: Measured between the reference and POV-Ray on the 14 scenes of ``make report`` at
#: 320x200: 0.000 px for every primitive (both sample the pixel centres exactly). A sphere
#: 1 % larger than it should be moved its edge by 0.1 to 0.25 px on the bundled scenes.
MAX_SHIFT_PX = 0.05
#: Shortest silhouette (pixels of boundary) whose mean displacement is judged: along a
#: shorter one, one pixel of rounding is a large share.
MIN_LENGTH = 40


@dataclass(frozen=True)
class Shift:
    """One primitive's silhouette displacement between the reference and another renderer."""

    prim: int
    #: mean displacement along the edge's normal, pixels (positive: the reference's is larger)
    pixels: float
    #: silhouette length judged, pixels
    length: int
    #: net area between the silhouettes, pixels
    area: int
    #: mean displacement whichever way: the symmetric difference's area over the length (pixels)
    unsigned: float = 0.0

    def beyond(self, limit: float) -> bool:
        """Whether the silhouette moved farther than ``limit`` pixels, on balance or apart."""
        return abs(self.pixels) > limit or self.unsigned > limit


def boundary(ids: np.ndarray, k: int) -> np.ndarray:
    """Pixels of ``k`` with a 4-neighbour of another ID (image borders excluded)."""
    inside = ids == k
    p = np.pad(ids, 1, mode="edge")
    h, w = ids.shape
    other = np.zeros_like(inside)
    for dy, dx in ((-1, 0), (1, 0), (0, -1), (0, 1)):
        other |= p[1 + dy : 1 + dy + h, 1 + dx : 1 + dx + w] != k
    return inside & other


def length(ids: np.ndarray, k: int, keep: np.ndarray) -> float:
    """Cauchy-Crofton length (pixels) of ``k``'s silhouette: pi/4 times the horizontal and
    vertical neighbour pairs it separates, counting pairs of two kept pixels only."""
    inside = ids == k
    pairs = 0
    for a, b, ka, kb in (
        (inside[:, 1:], inside[:, :-1], keep[:, 1:], keep[:, :-1]),
        (inside[1:, :], inside[:-1, :], keep[1:, :], keep[:-1, :]),
    ):
        pairs += int(((a != b) & ka & kb).sum())
    return math.pi / 4 * pairs


def shifts(ref: np.ndarray, other: np.ndarray, ignore: np.ndarray) -> list[Shift]:
    """Per primitive seen by the reference, the mean displacement of its silhouette in
    ``other`` (pixels under ``ignore`` left out); primitives with a silhouette shorter than
    :data:`MIN_LENGTH` are not judged."""
    keep = ~ignore
    out = []
    for k in np.unique(ref[ref >= 0]).tolist():
        edge = length(ref, k, keep)
        if edge < MIN_LENGTH:
            continue
        grow = int(((ref == k) & (other != k) & keep).sum())
        shrink = int(((other == k) & (ref != k) & keep).sum())
        out.append(Shift(int(k), (grow - shrink) / edge, round(edge), grow - shrink, (grow + shrink) / edge))
    return out


def neighbour_deviation(ref: np.ndarray, other: np.ndarray, k: int, deviation_px: dict[int, float]) -> float:
    """The largest tessellation deviation (pixels) among ``k`` and the primitives its
    silhouette meets, in either map: an edge shared with a tessellated neighbour moves
    with the neighbour's polygons (the ground grows where a tessellated sphere on it
    shrinks)."""
    if not deviation_px:
        return 0.0
    edge = ndimage.binary_dilation(boundary(ref, k), iterations=1)
    near = set(np.unique(ref[edge]).tolist()) | set(np.unique(other[edge]).tolist()) | {k}
    return max((deviation_px.get(i, 0.0) for i in near), default=0.0)


#: The most by which the Cauchy-Crofton length of a straight edge falls short (an edge
#: along the pixel grid: pi/4 of its length), so the most by which a displacement read
#: over it exceeds the true one.
CROFTON_SHORTFALL = 4 / math.pi


def allowed(deviation_px: float) -> float:
    """The largest mean displacement (pixels, either way) allowed for a primitive whose
    other rendering is tessellated with deviation ``deviation_px`` (0 for an exact
    renderer): an inscribed tessellation draws a solid smaller and a subtracted one's
    hole smaller, so the sign depends on the primitive's place in the tree. A straight
    silhouette (a cylinder's side) can lie the whole deviation inside all along, read up
    to :data:`CROFTON_SHORTFALL` times too far (found by fuzzing: a cylinder of deviation
    0.23 px read 0.283 px)."""
    return CROFTON_SHORTFALL * deviation_px + MAX_SHIFT_PX
