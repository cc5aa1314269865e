"""Numerical stability at the extremes: ``csgcheck stress SCENE``.

Scene and eye are scaled together (1e-6 ... 1e6) and moved together (1e3 ... 1e9); each
version is rendered by the reference in fp64, in fp32, in fp32 with the textbook sphere
formula (``b^2 - 4ac``, beside the robust one of RT Gems ch. 7), and by POV-Ray's ID pass.
For every setting: the share of pixels showing the same primitive as the base-scale fp64
render, for the reference's renders the share of those pixels (off the edge band) whose
colour agrees with it too (within the shading threshold: every precision the reference
ships is checked in colour as well as IDs, issue 21; the reference's colour does not depend
on the scale or the offset once its checker, fixed in the world, is left out), and the
count of NaN/Inf values. A renderer's breakdown
magnitude is the first magnitude at which its agreement (or, its colour breakdown, its
colour agreement) falls under :data:`BREAKDOWN`.

Built cases beside the sweep (``csgcheck/scenes/extreme/`` holds them as files for the tests):
grazing views (the eye nearly in a face's plane), tangencies (a sphere on the ground, two
spheres touching), a thin slab (1e-6 of the scene's size), and coincident faces moved
by ±k ulp.
"""

from __future__ import annotations

import dataclasses
import json
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from csgcheck.harness.judge.flags import SHADING_THRESHOLD
from csgcheck.harness.judge.regions import edge_band
from csgcheck.harness.renderers import PovRay, Reference
from csgcheck.harness.report.output_dir import OutputFolder
from csgcheck.harness.report.pages import _env
from csgcheck.reference_renderer.raycast import Program
from csgcheck.scenes import Scene, transform
from csgcheck.scenes.request import RenderRequest

SCALES = (1e-6, 1e-4, 1e-2, 1.0, 1e2, 1e4, 1e6)
SHIFTS = (0.0, 1e3, 1e5, 1e6, 1e7, 1e8, 1e9)
#: A renderer breaks down when its ID agreement with the base fp64 render falls below this.
BREAKDOWN = 0.99
RENDERS = {
    "fp64": RenderRequest(precision="fp64"),
    "fp32": RenderRequest(precision="fp32"),
    "fp32 textbook sphere": RenderRequest(precision="fp32", faults={"naive-sphere"}),
}
#: The shipped tracer's precision is what is measured, the textbook sphere's too: the
#: scene's own program for every render (a faulty render otherwise takes the generic one).
REFERENCE, POVRAY = Reference(program=Program.SPECIALISED), PovRay()
#: POV-Ray's ID pass only.
POV_IDS = RenderRequest(shaded=False)


@dataclass
class Point:
    sweep: str
    magnitude: float
    renderer: str
    agreement: float
    outside_band: int
    nonfinite: int
    #: share of the pixels with the base's IDs, off its edge band, whose colour agrees with
    #: the base's (None: no colour, POV-Ray's ID pass)
    colour_agreement: float | None = None

    def to_json(self) -> dict[str, object]:
        return self.__dict__.copy()


def colour_agreement(base, render, band: np.ndarray) -> float:
    """Share of the pixels where ``render`` shows ``base``'s primitive, off ``band``, whose
    colour agrees with ``base``'s within the shading threshold (largest channel)."""
    same = (render.ids == base.ids) & ~band
    if not same.any():
        return 0.0
    with np.errstate(invalid="ignore"):
        close = np.abs(render.colour - base.colour).max(axis=2) <= SHADING_THRESHOLD
    return float((close & same).sum() / same.sum())


def _measure(scene: Scene, size, base, band: np.ndarray, sweep: str, magnitude: float, povray: bool) -> list[Point]:
    out = []
    for name, request in RENDERS.items():
        r = REFERENCE.render(scene, request.replace(size=size))
        bad = int((~np.isfinite(r.colour)).sum() + (~np.isfinite(r.depth)).sum())
        differ = r.ids != base.ids
        agreement, outside = float((~differ).mean()), int((differ & ~band).sum())
        out.append(Point(sweep, magnitude, name, agreement, outside, bad, colour_agreement(base, r, band)))
    if povray:
        pov = POVRAY.render(scene, POV_IDS.replace(size=size))
        if pov.ok:
            differ = pov.ids != base.ids
            out.append(Point(sweep, magnitude, "POV-Ray", float((~differ).mean()), int((differ & ~band).sum()), 0))
        else:
            out.append(Point(sweep, magnitude, "POV-Ray", 0.0, int(base.ids.size), 0))
    return out


def sweep(scene: Scene, size: tuple[int, int], povray: bool = True, progress=None) -> list[Point]:
    """The scale and translation sweeps (see the module docstring). The checker is left out
    (its tiles are cubes of side 2/TILE at fixed world positions: scaling or moving the scene
    moves it across them, a picture of its own, not a numerical change)."""
    tick = progress or (lambda _: None)
    scene = without_checker(scene)
    base = REFERENCE.render(scene, RENDERS["fp64"].replace(size=size))
    band = edge_band(base.ids)
    points: list[Point] = []
    for s in SCALES:
        points += _measure(transform.similarity(scene, s), size, base, band, "scale", s, povray)
        tick(f"scale {s:g}")
    for t in SHIFTS:
        points += _measure(
            transform.similarity(scene, 1.0, (t, 0.75 * t, 0.0)), size, base, band, "translation", t, povray
        )
        tick(f"translation {t:g}")
    return points


def breakdown(points: list[Point], sweep_name: str, renderer: str, colour: bool = False) -> float | None:
    """First magnitude (moving away from 1 for scale, upwards for translation) where the
    agreement (``colour``: the colour agreement) falls under BREAKDOWN; None if it never
    does (or the renderer has no colour)."""
    pts = [p for p in points if p.sweep == sweep_name and p.renderer == renderer]
    if colour:
        pts = [dataclasses.replace(p, agreement=p.colour_agreement) for p in pts if p.colour_agreement is not None]
    if sweep_name == "scale":
        up = sorted((p for p in pts if p.magnitude >= 1), key=lambda p: p.magnitude)
        down = sorted((p for p in pts if p.magnitude <= 1), key=lambda p: -p.magnitude)
        found = [next((p.magnitude for p in side if p.agreement < BREAKDOWN), None) for side in (down, up)]
        found = [f for f in found if f is not None]
        return min(found, key=lambda m: abs(math.log10(m))) if found else None
    for p in sorted(pts, key=lambda p: p.magnitude):
        if p.agreement < BREAKDOWN:
            return p.magnitude
    return None


def plot(points: list[Point], folder: OutputFolder, file: str, title: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 2, figsize=(12, 4.4))
    for ax, name, xlabel in (
        (axes[0], "scale", "scale of scene and eye"),
        (axes[1], "translation", "offset of scene and eye"),
    ):
        renderers = sorted({p.renderer for p in points})
        styles = ["o-", "s--", "^-.", "d:", "v-"]
        for k, r in enumerate(renderers):
            pts = sorted((p for p in points if p.sweep == name and p.renderer == r), key=lambda p: p.magnitude)
            xs = [max(p.magnitude, 1.0 if name == "translation" else p.magnitude) for p in pts]
            ax.plot(xs, [max(1 - p.agreement, 1e-6) for p in pts], styles[k % len(styles)], label=r, alpha=0.8)
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.axhline(1 - BREAKDOWN, color="k", lw=0.6, ls="--")
        ax.set_xlabel(xlabel + (" (0 plotted at 1)" if name == "translation" else ""))
        ax.set_ylabel("ID disagreement with the base fp64 render\n(0 drawn at 1e-6)")
        ax.grid(True, which="both", alpha=0.3)
    axes[0].legend(fontsize=8)
    fig.suptitle(title)
    fig.tight_layout()
    folder.write_figure(file, fig)


def write(
    scene: Scene,
    size,
    points: list[Point],
    folder: Path | OutputFolder,
    extremes: list[dict[str, object]] | None = None,
) -> dict:
    """stress.png, stress.json and index.html under ``folder`` (through no link: :mod:`.output_dir`)."""
    folder = OutputFolder.of(folder).make()
    plot(points, folder, "stress.png", f"{scene.name} at {size[0]}x{size[1]}: agreement against magnitude")
    renderers = sorted({p.renderer for p in points})
    breaks = {
        r: {
            **{s: breakdown(points, s, r) for s in ("scale", "translation")},
            **{f"{s} colour": breakdown(points, s, r, colour=True) for s in ("scale", "translation")},
        }
        for r in renderers
    }
    data = {
        "scene": scene.name,
        "size": list(size),
        "points": [p.to_json() for p in points],
        "breakdown": breaks,
        "extremes": extremes or [],
    }
    folder.write("stress.json", json.dumps(data, indent=2))
    page = (
        _env()
        .get_template("stress.html")
        .render(
            title=f"Stability at the extremes: {scene.name}",
            size=size,
            breakdown=f"{100 * BREAKDOWN:.0f} %",
            breaks=[{"renderer": r, **{k: _magnitude(m) for k, m in b.items()}} for r, b in breaks.items()],
            extremes=[_extreme_row(e) for e in extremes or []],
            points=[_point_row(p) for p in points],
        )
    )
    folder.write("index.html", page)
    return data


EXTREME = Path(__file__).resolve().parents[2] / "scenes" / "extreme"


def extreme_cases(size: tuple[int, int] = (320, 200), povray: bool = True) -> list[dict[str, object]]:
    """Every scene in csgcheck/scenes/extreme/ by fp32, the fp32 textbook sphere and POV-Ray, each
    against the fp64 render: ID agreement, colour agreement (the reference's renders) and
    NaN/Inf count."""
    from csgcheck import scenes

    out = []
    for path in sorted(EXTREME.glob("*.rt")):
        s = scenes.read(path)
        r64 = REFERENCE.render(s, RENDERS["fp64"].replace(size=size))
        out.append(
            {
                "case": path.stem,
                "renderer": "fp64",
                "agreement": 1.0,
                "colour_agreement": 1.0,
                "nonfinite": _nonfinite(r64),
            }
        )
        for name, request in list(RENDERS.items())[1:]:
            r = REFERENCE.render(s, request.replace(size=size))
            out.append(
                {
                    "case": path.stem,
                    "renderer": name,
                    "agreement": float((r.ids == r64.ids).mean()),
                    "colour_agreement": colour_agreement(r64, r, edge_band(r64.ids)),
                    "nonfinite": _nonfinite(r),
                }
            )
        if povray:
            pov = POVRAY.render(s, POV_IDS.replace(size=size))
            agreement = float((pov.ids == r64.ids).mean()) if pov.ok else 0.0
            out.append({"case": path.stem, "renderer": "POV-Ray", "agreement": agreement, "nonfinite": 0})
    return out


def without_checker(scene: Scene) -> Scene:
    """``scene`` with every CHECKER material plain (DUZ), as a renderer declaring
    ``checker = false`` is rendered (renderers/model.py)."""
    from csgcheck.harness.renderers.model import RendererModel

    return RendererModel(checker=False).apply(scene, RenderRequest())[0]


def _magnitude(m: float | None) -> str:
    return "none" if m is None else f"{m:g}"


def _point_row(p: Point) -> dict[str, object]:
    """A row of the page's table of every setting, formatted."""
    return {
        "sweep": p.sweep,
        "magnitude": f"{p.magnitude:g}",
        "renderer": p.renderer,
        "agreement": f"{100 * p.agreement:.3f} %",
        "agreement_bad": p.agreement < BREAKDOWN,
        "colour": _percent(p.colour_agreement),
        "colour_bad": p.colour_agreement is not None and p.colour_agreement < BREAKDOWN,
        "outside_band": p.outside_band,
        "nonfinite": p.nonfinite,
    }


def _extreme_row(e: dict[str, object]) -> dict[str, object]:
    """A row of the page's table of built extreme cases, formatted."""
    return {
        "case": e["case"],
        "renderer": e["renderer"],
        "agreement": f"{100 * e['agreement']:.3f} %",
        "colour": _percent(e.get("colour_agreement")),
        "nonfinite": e["nonfinite"],
    }


def _percent(share: float | None) -> str:
    return "—" if share is None else f"{100 * share:.3f} %"


def _nonfinite(r) -> int:
    return int((~np.isfinite(r.colour)).sum() + (~np.isfinite(r.depth)).sum() + (~np.isfinite(r.normal)).sum())
