"""The report's pictures, made for looking (issue: "a report page built for looking"): flags
outlined and numbered legibly, ID disagreement drawn over a faint copy of the scene, heat maps
with their colour bars, and a crop of every flag.

Every picture here is a float RGB array in [0, 1] (written as 8-bit, no gamma, as
:func:`csgcheck.scenes.images.quantize` does) or an 8-bit array ready to write.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from csgcheck.harness.judge.flags import Category, Flag, Verdict
from csgcheck.scenes import images

#: How each verdict is drawn (8-bit RGB): amber explained, blue undecided, red unexplained.
VERDICT_COLOURS = {
    Verdict.EXPLAINED: (255, 176, 0),
    Verdict.UNDECIDED: (110, 140, 255),
    Verdict.UNEXPLAINED: (255, 40, 40),
}
#: The ID-difference picture: agreeing pixels show the scene faintly, predicted mismatches cyan.
PREDICTED_COLOUR = (0.0, 0.8, 0.85)
#: How much of the scene shows under the ID-difference picture (the rest is :data:`FAINT_GREY`).
FAINT_SHARE = 0.25
FAINT_GREY = 0.12
#: The heat maps' colour stops (value share, CSS colour): black, red, yellow, white, as :func:`heat`.
HEAT_STOPS = ((0.0, "#000000"), (1 / 3, "#ff0000"), (2 / 3, "#ffff00"), (1.0, "#ffffff"))
#: Flag numbers on the outlined picture: this many CSS pixels high as the page shows it.
LABEL_PX = 16
#: A flag's crop: its box plus this share of its size (at least :data:`CROP_MIN_MARGIN` pixels)
#: each side, enlarged to about :data:`CROP_PX` pixels, at most :data:`CROP_MAX_ZOOM` times.
CROP_MARGIN, CROP_MIN_MARGIN, CROP_PX, CROP_MAX_ZOOM = 0.5, 4, 112, 8
#: Widest a crop is shown (CSS pixels); a larger one is scaled down by the page.
CROP_MAX_SHOWN = 160


def enlarge(img: np.ndarray, scale: int):
    """A linear float picture as an 8-bit PIL image enlarged ``scale`` times (nearest)."""
    from PIL import Image

    big = (img.shape[1] * scale, img.shape[0] * scale)
    return Image.fromarray(images.quantize(img)).resize(big, Image.NEAREST)


def heat(values: np.ndarray, top: float) -> np.ndarray:
    """0 black to ``top`` white through red and yellow (:data:`HEAT_STOPS`)."""
    v = np.clip(values / top, 0, 1)[..., None]
    return np.concatenate([np.clip(3 * v, 0, 1), np.clip(3 * v - 1, 0, 1), np.clip(3 * v - 2, 0, 1)], axis=-1)


@dataclass(frozen=True)
class ColourBar:
    """A heat map's scale as the page draws it: a CSS gradient and tick labels."""

    gradient: str
    #: (position in percent, label)
    ticks: tuple[tuple[float, str], ...]
    title: str


def colour_bar(top: float, title: str, n_ticks: int = 5) -> ColourBar:
    """The colour bar of :func:`heat` with ``top``: 0 ... top (the last tick ``≥ top``).

    Parameters
    ----------
    top : float
        The value drawn white.
    title : str
        What the bar measures (``|Δ|``, ``1 − SSIM``).
    n_ticks : int
        Tick labels, evenly spaced from 0 to ``top``.
    """
    stops = ", ".join(f"{colour} {100 * at:.2f}%" for at, colour in HEAT_STOPS)
    ticks = tuple(
        (100 * k / (n_ticks - 1), _tick(top * k / (n_ticks - 1), last=k == n_ticks - 1)) for k in range(n_ticks)
    )
    return ColourBar(f"linear-gradient(to right, {stops})", ticks, title)


def _tick(value: float, last: bool) -> str:
    text = "0" if value == 0 else f"{value:.3g}"
    return f"≥ {text}" if last else text


def faint(colour: np.ndarray) -> np.ndarray:
    """``colour`` (linear RGB) as a faint backdrop: :data:`FAINT_SHARE` of it over :data:`FAINT_GREY`."""
    return FAINT_SHARE * np.clip(colour, 0, 1) + (1 - FAINT_SHARE) * FAINT_GREY


def id_diff(
    mismatch: np.ndarray, predicted: np.ndarray, backdrop: np.ndarray, flags: list[Flag], renderer: str
) -> np.ndarray:
    """Agreeing pixels the scene faintly (:func:`faint` of ``backdrop``), predicted mismatches
    cyan, flagged mismatches in their verdict's colour.

    Parameters
    ----------
    mismatch, predicted : numpy.ndarray
        Boolean maps of the classification against ``renderer``.
    backdrop : numpy.ndarray
        The reference's colour, drawn faintly under everything.
    flags : list of Flag
        Every flag of the scene; those of ``renderer`` on IDs with a mask are drawn.
    renderer : str
        The renderer compared.
    """
    out = faint(backdrop)
    out[mismatch & predicted] = PREDICTED_COLOUR
    for f in flags:
        if f.renderer == renderer and f.category is Category.CLASSIFICATION and f.mask is not None:
            out[f.mask] = np.array(VERDICT_COLOURS[f.verdict]) / 255
    return out


def _font(px: int):
    from PIL import ImageFont

    try:
        return ImageFont.load_default(size=px)
    except TypeError:  # a Pillow before 10.1 has one bitmap size only
        return ImageFont.load_default()


def outline(img: np.ndarray, flags: list[tuple[int, Flag]], scale: int, label_px: int = LABEL_PX) -> np.ndarray:
    """``img`` enlarged ``scale`` times with every flag's box drawn in its verdict's colour
    (:data:`VERDICT_COLOURS`) and its number on a dark box above it (inside, at the top edge).

    Parameters
    ----------
    img : numpy.ndarray
        Linear float RGB.
    flags : list of (int, Flag)
        Each flag with the number the page gives it.
    scale : int
        Enlargement.
    label_px : int
        The numbers' height in the enlarged picture's pixels.
    """
    from PIL import ImageDraw

    big = enlarge(img, scale)
    draw = ImageDraw.Draw(big)
    font = _font(label_px)
    for _, f in flags:  # every box first, so that no box is drawn over a number
        x0, y0, x1, y1 = f.box
        box = [x0 * scale - 1, y0 * scale - 1, (x1 + 1) * scale, (y1 + 1) * scale]
        draw.rectangle(box, outline=VERDICT_COLOURS[f.verdict], width=2)
    placed: list[tuple[int, int, int, int]] = []
    for k, f in flags:
        placed.append(_label(draw, font, str(k), f, scale, big.size, placed))
    return np.asarray(big)


def _overlaps(a: tuple[int, int, int, int], b: tuple[int, int, int, int]) -> bool:
    return a[0] < b[2] and b[0] < a[2] and a[1] < b[3] and b[1] < a[3]


def _label(
    draw, font, text: str, f: Flag, scale: int, size: tuple[int, int], placed: list
) -> tuple[int, int, int, int]:
    """Flag number ``text`` on a dark box at the top-left corner of ``f``'s box (above it where
    the picture has room), moved right (then down) off the numbers ``placed`` already, kept
    inside the picture; returns where it went (x0, y0, x1, y1, exclusive)."""
    left, top, right, bottom = draw.textbbox((0, 0), text, font=font)
    pad = 2
    w, h = right - left + 2 * pad, bottom - top + 2 * pad
    x = min(max(f.box[0] * scale - 1, 0), size[0] - w)
    y = f.box[1] * scale - 1 - h
    y = min(y if y >= 0 else f.box[1] * scale + 1, size[1] - h)
    for _ in range(4 * len(placed) + 1):
        hit = next((r for r in placed if _overlaps((x, y, x + w, y + h), r)), None)
        if hit is None:
            break
        x = hit[2] + 1
        if x + w > size[0]:  # no room on this row: the next row, from the box's left edge
            x, y = min(max(f.box[0] * scale - 1, 0), size[0] - w), min(hit[3] + 1, size[1] - h)
    colour = VERDICT_COLOURS[f.verdict]
    draw.rectangle([x, y, x + w - 1, y + h - 1], fill=(0, 0, 0), outline=colour)
    draw.text((x + pad - left, y + pad - top), text, fill=colour, font=font)
    return x, y, x + w, y + h


@dataclass(frozen=True)
class Crop:
    """Where a flag's crop lies in its picture (``x0, y0, x1, y1``, x1 and y1 exclusive) and
    how much it is enlarged."""

    x0: int
    y0: int
    x1: int
    y1: int
    zoom: int

    @property
    def shown_width(self) -> int:
        """The crop's width on the page (CSS pixels): its enlarged width, at most :data:`CROP_MAX_SHOWN`."""
        return min((self.x1 - self.x0) * self.zoom, CROP_MAX_SHOWN)


def crop_of(box: tuple[int, int, int, int], size: tuple[int, int]) -> Crop:
    """The crop around a flag's ``box`` (inclusive) in a picture of ``size`` (W, H): the box
    with its margin (:data:`CROP_MARGIN`), its short side grown to at least half its long
    side (a thin flag keeps some of its surroundings), inside the picture, and its enlargement
    to about :data:`CROP_PX` pixels."""
    x0, y0, x1, y1 = box
    w, h = x1 - x0 + 1, y1 - y0 + 1
    w, h = w + 2 * max(CROP_MIN_MARGIN, round(CROP_MARGIN * w)), h + 2 * max(CROP_MIN_MARGIN, round(CROP_MARGIN * h))
    w, h = max(w, h // 2), max(h, w // 2)
    cx0, cx1 = _span(x0, x1, w, size[0])
    cy0, cy1 = _span(y0, y1, h, size[1])
    zoom = int(np.clip(math.ceil(CROP_PX / max(cx1 - cx0, cy1 - cy0, 1)), 1, CROP_MAX_ZOOM))
    return Crop(cx0, cy0, cx1, cy1, zoom)


def _span(lo: int, hi: int, length: int, limit: int) -> tuple[int, int]:
    """``length`` pixels centred on ``lo`` ... ``hi`` (inclusive), inside 0 ... ``limit`` (exclusive end)."""
    start = lo - (length - (hi - lo + 1)) // 2
    start = max(0, min(start, limit - length))
    return start, min(limit, start + length)


def crop(img: np.ndarray, f: Flag, where: Crop) -> np.ndarray:
    """The crop ``where`` of ``img`` (linear float RGB) enlarged, ``f``'s box outlined just
    outside its pixels in its verdict's colour (edged in black); 8-bit RGB."""
    from PIL import ImageDraw

    part = enlarge(img[where.y0 : where.y1, where.x0 : where.x1], where.zoom)
    z = where.zoom
    x0, y0 = (f.box[0] - where.x0) * z - 1, (f.box[1] - where.y0) * z - 1
    x1, y1 = (f.box[2] + 1 - where.x0) * z, (f.box[3] + 1 - where.y0) * z
    width, draw = (2 if z >= 3 else 1), ImageDraw.Draw(part)
    # a black line around the coloured one: the box shows on a picture of its own colour (red IDs)
    draw.rectangle([x0 - 1, y0 - 1, x1 + 1, y1 + 1], outline=(0, 0, 0), width=1)
    draw.rectangle([x0, y0, x1, y1], outline=VERDICT_COLOURS[f.verdict], width=width)
    return np.asarray(part)


def hotspot(box: tuple[int, int, int, int], size: tuple[int, int]) -> dict[str, float]:
    """A flag's box (inclusive) in percent of a picture of ``size``: ``left``, ``top``,
    ``width``, ``height``, for a link laid over the picture at any displayed size."""
    x0, y0, x1, y1 = box
    return {
        "left": 100 * x0 / size[0],
        "top": 100 * y0 / size[1],
        "width": 100 * (x1 - x0 + 1) / size[0],
        "height": 100 * (y1 - y0 + 1) / size[1],
    }
