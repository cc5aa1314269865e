"""Speed against accuracy, measured: ``csgcheck tradeoff SCENE``.

Every setting is timed (median of repeated runs) and its picture compared with a
high-accuracy render (the reference in fp64 with 16 x 16 samples per pixel): SSIM,
FLIP and the share of pixels showing another primitive. The settings swept:

- the reference renderer: fp32 / fp64 x 1, 2, 4, 8 samples per side;
- the CSG tolerance (relative, fp32, 1 sample): 0, 1e-7, 1e-6 (default), 1e-5, 1e-4;
- POV-Ray antialiasing: none, ``+A0.3 +AM2 +R3``, ``+A0.05 +AM2 +R3`` (against the
  high-accuracy render at ``--specular blinn``, what POV-Ray computes);
- the mesh tessellation tolerance in pixels (ID map only): 2, 1, 0.5, 0.25, 0.1.

The Pareto plot shows error against time; the cheapest setting within an error budget
(``--budget flip=0.02``, ``ssim=0.99`` or ``id=0.001``) is named.
"""

from __future__ import annotations

import json
import math
import statistics
import time
from dataclasses import dataclass
from pathlib import Path

from csgcheck.harness.judge import metrics
from csgcheck.harness.renderers import MeshCaster, PovRay, Reference
from csgcheck.harness.report.output_dir import OutputFolder
from csgcheck.harness.report.pages import _env
from csgcheck.scenes import Scene
from csgcheck.scenes.request import RenderRequest

TRUTH_SAMPLES = 16
REFERENCE, POVRAY, MESH = Reference(), PovRay(), MeshCaster()


@dataclass
class Setting:
    """One setting measured: its median time, every run's time and its errors against the truth."""

    family: str
    label: str
    seconds: float
    ssim: float | None
    flip: float | None
    id_disagreement: float
    #: every timed run's seconds (``seconds`` is their median)
    times: tuple[float, ...] = ()

    def error(self, metric: str) -> float | None:
        return {"ssim": None if self.ssim is None else 1 - self.ssim, "flip": self.flip, "id": self.id_disagreement}[
            metric
        ]

    @property
    def spread(self) -> tuple[float, float]:
        """The fastest and the slowest run (the median twice when the runs are not known)."""
        return (min(self.times), max(self.times)) if self.times else (self.seconds, self.seconds)

    def to_json(self) -> dict[str, object]:
        out = self.__dict__.copy()
        out["times"] = list(self.times)
        return out


def _timed(fn, repeats: int) -> tuple[list[float], object]:
    """Every run's seconds of ``repeats`` calls of ``fn`` and the last call's result."""
    times, out = [], None
    for _ in range(repeats):
        t0 = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - t0)
    return times, out


def _setting(family: str, label: str, times: list[float], *errors: float | None) -> Setting:
    return Setting(family, label, statistics.median(times), *errors, times=tuple(times))


def sweep(
    scene: Scene, size: tuple[int, int], repeats: int = 3, progress=None
) -> tuple[list[Setting], dict[str, float]]:
    """Measure every setting; returns the settings and the truth renders' own cost."""
    tick = progress or (lambda _: None)
    t0 = time.perf_counter()
    base = RenderRequest(size=size)
    truth = REFERENCE.render(scene, base.replace(precision="fp64", samples=TRUTH_SAMPLES))
    truth_blinn = REFERENCE.render(scene, base.replace(precision="fp64", samples=TRUTH_SAMPLES, specular="blinn"))
    info = {"truth_seconds": time.perf_counter() - t0}
    tick("truth")
    out: list[Setting] = []

    def shade(colour, ref, ids) -> tuple[float, float, float]:
        return metrics.ssim(ref.colour, colour)[0], metrics.flip(ref.colour, colour)[0], float((ids != ref.ids).mean())

    def timed(renderer, request):
        renderer.render(scene, request)  # build and warm
        return _timed(lambda: renderer.render(scene, request), repeats)

    for precision in ("fp32", "fp64"):
        for n in (1, 2, 4, 8):
            times, r = timed(REFERENCE, base.replace(precision=precision, samples=n))
            out.append(_setting("reference", f"{precision} {n}x{n}", times, *shade(r.colour, truth, r.ids)))
            tick(out[-1].label)
    for rel in (0.0, 1e-7, 1e-6, 1e-5, 1e-4):
        times, r = timed(REFERENCE, base.replace(precision="fp32", csg_tolerance=rel))
        out.append(_setting("CSG tolerance", f"fp32 tol {rel:g}", times, *shade(r.colour, truth, r.ids)))
        tick(out[-1].label)
    ids = POVRAY.render(scene, base.replace(shaded=False))
    if ids.ok:
        for label, aa in (("POV no AA", None), ("POV +A0.3", 0.3), ("POV +A0.05", 0.05)):
            request = base.replace(aovs=False, antialias=aa)
            times, run = _timed(lambda request=request: POVRAY.render(scene, request), repeats)
            if not run.ok:
                info["povray_error"] = run.failure.splitlines()[0]
                break
            out.append(_setting("POV-Ray", label, times, *shade(run.colour, truth_blinn, ids.ids)))
            tick(label)
    else:
        info["povray_error"] = ids.failure.splitlines()[0]
    for tol in (2.0, 1.0, 0.5, 0.25, 0.1):
        times, c = _timed(lambda tol=tol: MESH.render(scene, base.replace(tessellation_px=tol)), repeats)
        out.append(_setting("mesh", f"mesh {tol:g} px", times, None, None, float((c.ids != truth.ids).mean())))
        tick(out[-1].label)
    return out, info


def pareto(settings: list[Setting], metric: str) -> list[Setting]:
    """The settings no other setting beats on both time and error."""
    pts = sorted((s for s in settings if s.error(metric) is not None), key=lambda s: (s.seconds, s.error(metric)))
    front, best = [], float("inf")
    for s in pts:
        if s.error(metric) < best:
            front.append(s)
            best = s.error(metric)
    return front


def cheapest(settings: list[Setting], budget: tuple[str, float]) -> Setting | None:
    """The fastest setting whose error meets the budget (``("ssim", 0.99)`` means SSIM >= 0.99)."""
    metric, value = budget
    ok = []
    for s in settings:
        if metric == "ssim":
            if s.ssim is not None and s.ssim >= value:
                ok.append(s)
        elif s.error(metric) is not None and s.error(metric) <= value:
            ok.append(s)
    return min(ok, key=lambda s: s.seconds) if ok else None


#: Where an error of 0 (or under it) is drawn on the log axes; the plot says so.
FLOOR = 1e-7
#: The plot's panels: (metric, axis label, title).
PANELS = (
    ("ssim", "1 − SSIM", "colour: 1 − SSIM against the truth"),
    ("flip", "mean FLIP", "colour: mean FLIP against the truth"),
    ("id", "ID disagreement", "IDs: share of pixels showing another primitive"),
)
COLOURS = {"reference": "tab:blue", "CSG tolerance": "tab:green", "POV-Ray": "tab:red", "mesh": "tab:purple"}
#: Candidate label offsets (points) from a point, nearest first: rings of 16 directions.
_RADII = (10.0, 16.0, 23.0, 31.0, 40.0, 52.0, 66.0)
_LABEL_PT = 9.0


def budget_error(budget: tuple[str, float]) -> float:
    """The budget as an error on the plot's axis (``ssim=0.99`` is ``1 - SSIM <= 0.01``)."""
    metric, value = budget
    return 1 - value if metric == "ssim" else value


def budget_text(budget: tuple[str, float]) -> str:
    """``flip ≤ 0.02``, ``ssim ≥ 0.99``."""
    return f"{budget[0]} {'≥' if budget[0] == 'ssim' else '≤'} {budget[1]:g}"


def _shown(error: float) -> float:
    return max(error, FLOOR)


def _place_labels(ax, points: list[tuple[float, float, str, str]], avoid=()) -> None:
    """Number each point beside it where no other label, point or ``avoid`` box (display
    pixels) is: a greedy search over rings of offsets, a thin leader line to a label pushed
    away from its point."""
    scale = 72.0 / ax.figure.dpi
    xy = [tuple(v * scale for v in ax.transData.transform((x, y))) for x, y, _, _ in points]
    x0, y0, x1, y1 = (v * scale for v in ax.bbox.extents)
    taken = [(px - 4.5, py - 4.5, px + 4.5, py + 4.5) for px, py in xy]  # the markers
    taken += [tuple(v * scale for v in box) for box in avoid]
    for (x, y, text, colour), (px, py) in zip(points, xy, strict=True):
        w, h = 0.62 * _LABEL_PT * len(text) + 2, _LABEL_PT + 1
        best = None
        for r in _RADII:
            for k in range(16):
                a = math.pi / 8 * k + math.pi / 4
                cx, cy = px + r * math.cos(a), py + r * math.sin(a)
                box = (cx - w / 2, cy - h / 2, cx + w / 2, cy + h / 2)
                inside = x0 <= box[0] and box[2] <= x1 and y0 <= box[1] and box[3] <= y1
                if inside and not any(_overlap(box, t) for t in taken):
                    best = (cx - px, cy - py, box)
                    break
            if best:
                break
        if best is None:  # crowded out: on the first ring anyway
            best = (0.0, _RADII[0], (px - w / 2, py + _RADII[0] - h / 2, px + w / 2, py + _RADII[0] + h / 2))
        dx, dy, box = best
        taken.append(box)
        far = math.hypot(dx, dy) > _RADII[0] + 0.1
        ax.annotate(
            text,
            (x, y),
            xytext=(dx, dy),
            textcoords="offset points",
            ha="center",
            va="center",
            fontsize=_LABEL_PT,
            color=colour,
            fontweight="bold",
            arrowprops={"arrowstyle": "-", "lw": 0.5, "color": colour, "shrinkA": 4, "shrinkB": 3} if far else None,
        )


def _overlap(a: tuple[float, ...], b: tuple[float, ...]) -> bool:
    return a[0] < b[2] and b[0] < a[2] and a[1] < b[3] and b[1] < a[3]


def _limits(ax, settings: list[Setting], metric: str, extra: list[float]) -> None:
    """Log limits with room for the labels around the outermost points."""
    lo = min(s.spread[0] for s in settings)
    hi = max(s.spread[1] for s in settings)
    ax.set_xlim(lo / 2.2, hi * 2.2)
    errors = [_shown(s.error(metric)) for s in settings] + extra
    ax.set_ylim(min(errors) / (12 if min(errors) <= FLOOR else 4), max(errors) * 4)  # room for the floor's note


def _panel(ax, settings: list[Setting], panel: tuple[str, str, str], budget, best: Setting | None) -> None:
    """One metric's panel: points with their time spread, the Pareto front, the floor, the
    budget and the chosen setting."""
    metric, label, title = panel
    numbered = [(k, s) for k, s in enumerate(settings, 1) if s.error(metric) is not None]
    shown = [s for _, s in numbered]
    if not shown:
        ax.text(0.5, 0.5, f"no setting measures {label}", ha="center", va="center", transform=ax.transAxes)
        ax.set_axis_off()
        return
    for fam, c in COLOURS.items():
        pts = [s for s in shown if s.family == fam]
        if not pts:
            continue
        xs, ys = [s.seconds for s in pts], [_shown(s.error(metric)) for s in pts]
        xerr = [[s.seconds - s.spread[0] for s in pts], [s.spread[1] - s.seconds for s in pts]]
        ax.errorbar(xs, ys, xerr=xerr, fmt="none", ecolor=c, elinewidth=1.0, capsize=2.5, alpha=0.8)
        faces = ["white" if s.error(metric) <= 0 else c for s in pts]
        ax.scatter(xs, ys, facecolors=faces, edgecolors=c, s=30, linewidths=1.3, label=fam, zorder=3)
    front = pareto(settings, metric)
    if front:
        ax.plot(
            [s.seconds for s in front],
            [_shown(s.error(metric)) for s in front],
            "k--",
            lw=0.8,
            label="Pareto front",
            zorder=2,
        )
    extra = []
    if budget and budget[0] == metric:
        level = budget_error(budget)
        extra.append(_shown(level))
        ax.axhline(_shown(level), color="tab:orange", lw=1.4, ls="-.", label=f"budget: {budget_text(budget)}")
    ax.set_xscale("log")
    ax.set_yscale("log")
    _limits(ax, shown, metric, extra)
    avoid = []
    if any(s.error(metric) <= FLOOR for s in shown):
        ax.axhline(FLOOR, color="0.5", lw=0.7, ls=":")
        note = ax.annotate(
            f"0 drawn at {FLOOR:g} (hollow)",
            (0.01, FLOOR),
            xycoords=ax.get_yaxis_transform(),
            xytext=(0, -13),  # under the markers drawn on the floor
            textcoords="offset points",
            fontsize=8,
            color="0.25",
            va="top",
            ha="left",
            style="italic",
        )
        avoid.append(note.get_window_extent(ax.figure.canvas.get_renderer()).extents)
    if best is not None and best.error(metric) is not None:
        ax.scatter(
            [best.seconds],
            [_shown(best.error(metric))],
            marker="*",
            s=320,
            facecolors="gold",
            edgecolors="k",
            linewidths=0.9,
            zorder=5,
            label=f"chosen: {best.label}",
        )
        star = ax.transData.transform((best.seconds, _shown(best.error(metric))))
        r = 10 * ax.figure.dpi / 72  # the star's half width, kept clear of labels
        avoid.append((star[0] - r, star[1] - r, star[0] + r, star[1] + r))
    ax.set_xlabel("median wall time (s); bars: fastest to slowest run")
    ax.set_ylabel(label)
    ax.set_title(title, fontsize=10.5)
    ax.grid(True, which="both", alpha=0.25)
    points = [(s.seconds, _shown(s.error(metric)), str(k), COLOURS.get(s.family, "k")) for k, s in numbered]
    _place_labels(ax, points, avoid)


def _key(ax, settings: list[Setting], start: float) -> None:
    """The numbers' key under the panels: a column per family, from ``start`` (axes
    coordinates) to the right edge."""
    families = [f for f in COLOURS if any(s.family == f for s in settings)]
    width = (1.0 - start) / max(len(families), 1)
    for col, fam in enumerate(families):
        x = start + col * width
        ax.text(x, 1.0, fam, transform=ax.transAxes, color=COLOURS[fam], fontweight="bold", va="top", fontsize=10)
        rows = [(k, s) for k, s in enumerate(settings, 1) if s.family == fam]
        for j, (k, s) in enumerate(rows, 1):
            ax.text(
                x,
                1.0 - 0.105 * j,
                f"{k:>2}  {s.label}",
                transform=ax.transAxes,
                va="top",
                fontsize=9.5,
                family="monospace",
                color="0.1",
            )


def _legend(ax, panels: list, budget: tuple[str, float] | None, best: Setting | None) -> float:
    """One legend for every panel at the left of ``ax``; returns its right edge (axes coordinates)."""
    from matplotlib.lines import Line2D

    handles = {}
    for panel in panels:
        handles.update(zip(*reversed(panel.get_legend_handles_labels()), strict=True))
    families = {  # filled: a family's hollow points are its errors of 0
        k: Line2D([], [], ls="", marker="o", color=c, label=k) for k, c in COLOURS.items() if handles.pop(k, None)
    }
    handles = {**families, **handles}
    handles[f"error 0, drawn at {FLOOR:g}"] = Line2D(
        [], [], ls="", marker="o", markerfacecolor="white", markeredgecolor="0.3"
    )
    if budget and best is None:
        handles[f"no setting within {budget_text(budget)}"] = Line2D([], [], ls="")
    legend = ax.legend(
        list(handles.values()),
        list(handles),
        loc="upper left",
        bbox_to_anchor=(0.0, 1.02),
        fontsize=9.5,
        title="legend",
        title_fontsize=10,
        ncol=2,
    )
    box = legend.get_window_extent(ax.figure.canvas.get_renderer())
    return float(ax.transAxes.inverted().transform((box.x1, box.y1))[0])


def figure(settings: list[Setting], title: str, budget: tuple[str, float] | None = None, best: Setting | None = None):
    """The Pareto plot: error against time per metric, each family in its colour, every
    setting numbered (the key below), its time as the median with the fastest and slowest
    run, errors of 0 hollow at :data:`FLOOR`, the budget and the chosen setting marked.

    Returns
    -------
    matplotlib.figure.Figure
        The figure (not closed: :func:`plot` saves and closes it).
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig = plt.figure(figsize=(16, 7.4), dpi=110)
    grid = fig.add_gridspec(
        2, 3, height_ratios=(4.6, 1.9), left=0.05, right=0.99, top=0.91, bottom=0.02, wspace=0.22, hspace=0.3
    )
    axes = [fig.add_subplot(grid[0, k]) for k in range(3)]
    for ax, panel in zip(axes, PANELS, strict=True):
        _panel(ax, settings, panel, budget, best)
    key = fig.add_subplot(grid[1, :])
    key.set_axis_off()
    _key(key, settings, _legend(key, axes, budget, best) + 0.03)
    runs = max((len(s.times) for s in settings), default=0)
    spread = f"median of {runs} runs, bars fastest to slowest" if runs > 1 else "one run each: no spread"
    fig.suptitle(f"{title} ({spread})", fontsize=12)
    return fig


def plot(
    settings: list[Setting],
    folder: OutputFolder,
    file: str,
    title: str,
    budget: tuple[str, float] | None = None,
    best: Setting | None = None,
) -> None:
    """:func:`figure` saved as ``file`` in ``folder``."""
    folder.write_figure(file, figure(settings, title, budget, best))


def _row(k: int, s: Setting, best: Setting | None) -> dict[str, object]:
    """A table row of the page: every figure formatted."""
    lo, hi = s.spread
    return {
        "number": k,
        "family": s.family,
        "label": s.label,
        "seconds": f"{s.seconds:.4f}",
        "spread": f"{lo:.4f} – {hi:.4f}",
        "runs": len(s.times),
        "ssim": "—" if s.ssim is None else f"{s.ssim:.5f}",
        "flip": "—" if s.flip is None else f"{s.flip:.5f}",
        "id": f"{100 * s.id_disagreement:.3f} %",
        "chosen": s is best,
    }


def write(scene: Scene, size, settings: list[Setting], info, folder: Path | OutputFolder, budget) -> Setting | None:
    """tradeoff.png, tradeoff.json and index.html under ``folder`` (through no link: :mod:`.output_dir`)."""
    folder = OutputFolder.of(folder).make()
    best = cheapest(settings, budget) if budget else None
    plot(settings, folder, "tradeoff.png", f"{scene.name} at {size[0]}x{size[1]}: error against time", budget, best)
    data = {"scene": scene.name, "size": list(size), "settings": [s.to_json() for s in settings], **info}
    if budget:
        data["budget"] = {"metric": budget[0], "value": budget[1], "cheapest": best.label if best else None}
    folder.write("tradeoff.json", json.dumps(data, indent=2))
    page = (
        _env()
        .get_template("tradeoff.html")
        .render(
            title=f"Speed against accuracy: {scene.name}",
            size=size,
            truth_samples=TRUTH_SAMPLES,
            runs=max((len(s.times) for s in settings), default=0),
            budget=budget_text(budget) if budget else None,
            best=best.label if best else None,
            rows=[_row(k, s, best) for k, s in enumerate(settings, 1)],
            povray_error=info.get("povray_error"),
            floor=f"{FLOOR:g}",
        )
    )
    folder.write("index.html", page)
    return best


def parse_budget(text: str) -> tuple[str, float]:
    """``flip=0.02``, ``ssim=0.99`` or ``id=0.001``."""
    import argparse

    try:
        metric, value = text.split("=")
        if metric not in ("flip", "ssim", "id"):
            raise ValueError
        return metric, float(value)
    except ValueError:
        raise argparse.ArgumentTypeError(f"'{text}' is not METRIC=VALUE with METRIC flip, ssim or id") from None
