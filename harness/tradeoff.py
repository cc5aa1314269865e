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
import statistics
import time
from dataclasses import dataclass
from pathlib import Path

from scenes import Scene
from scenes.request import RenderRequest

from . import metrics
from .renderers import MeshCaster, PovRay, Reference
from .report import save_figure, study_page, write_atomic

TRUTH_SAMPLES = 16
REFERENCE, POVRAY, MESH = Reference(), PovRay(), MeshCaster()


@dataclass
class Setting:
    family: str
    label: str
    seconds: float
    ssim: float | None
    flip: float | None
    id_disagreement: float

    def error(self, metric: str) -> float | None:
        return {"ssim": None if self.ssim is None else 1 - self.ssim, "flip": self.flip, "id": self.id_disagreement}[
            metric
        ]

    def to_json(self) -> dict[str, object]:
        return self.__dict__.copy()


def _timed(fn, repeats: int):
    times, out = [], None
    for _ in range(repeats):
        t0 = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - t0)
    return statistics.median(times), out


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
            sec, r = timed(REFERENCE, base.replace(precision=precision, samples=n))
            out.append(Setting("reference", f"{precision} {n}x{n}", sec, *shade(r.colour, truth, r.ids)))
            tick(out[-1].label)
    for rel in (0.0, 1e-7, 1e-6, 1e-5, 1e-4):
        sec, r = timed(REFERENCE, base.replace(precision="fp32", csg_tolerance=rel))
        out.append(Setting("CSG tolerance", f"fp32 tol {rel:g}", sec, *shade(r.colour, truth, r.ids)))
        tick(out[-1].label)
    ids = POVRAY.render(scene, base.replace(shaded=False))
    if ids.ok:
        for label, aa in (("POV no AA", None), ("POV +A0.3", 0.3), ("POV +A0.05", 0.05)):
            request = base.replace(aovs=False, antialias=aa)
            sec, run = _timed(lambda request=request: POVRAY.render(scene, request), repeats)
            if not run.ok:
                info["povray_error"] = run.failure.splitlines()[0]
                break
            out.append(Setting("POV-Ray", label, sec, *shade(run.colour, truth_blinn, ids.ids)))
            tick(label)
    else:
        info["povray_error"] = ids.failure.splitlines()[0]
    for tol in (2.0, 1.0, 0.5, 0.25, 0.1):
        sec, c = _timed(lambda tol=tol: MESH.render(scene, base.replace(tessellation_px=tol)), repeats)
        out.append(Setting("mesh", f"mesh {tol:g} px", sec, None, None, float((c.ids != truth.ids).mean())))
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


def plot(settings: list[Setting], path: Path, title: str) -> None:
    """Error against time per metric, each family in its colour, the Pareto front joined."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 3, figsize=(15, 4.6))
    colours = {"reference": "tab:blue", "CSG tolerance": "tab:green", "POV-Ray": "tab:red", "mesh": "tab:purple"}
    for ax, (metric, label) in zip(
        axes, (("ssim", "1 - SSIM"), ("flip", "mean FLIP"), ("id", "ID disagreement")), strict=True
    ):
        for fam, c in colours.items():
            pts = [s for s in settings if s.family == fam and s.error(metric) is not None]
            if pts:
                ax.scatter([s.seconds for s in pts], [max(s.error(metric), 1e-7) for s in pts], color=c, label=fam)
                for s in pts:
                    ax.annotate(s.label, (s.seconds, max(s.error(metric), 1e-7)), fontsize=6, alpha=0.7)
        front = pareto(settings, metric)
        if front:
            ax.plot(
                [s.seconds for s in front],
                [max(s.error(metric), 1e-7) for s in front],
                "k--",
                lw=0.8,
                label="Pareto front",
            )
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.set_xlabel("median wall time (s)")
        ax.set_ylabel(label)
        ax.grid(True, which="both", alpha=0.3)
    axes[0].legend(fontsize=7)
    fig.suptitle(title)
    fig.tight_layout()
    save_figure(fig, path)


def write(scene: Scene, size, settings: list[Setting], info, folder: Path, budget) -> Setting | None:
    """tradeoff.png, tradeoff.json and index.html under ``folder``."""
    folder.mkdir(parents=True, exist_ok=True)
    plot(settings, folder / "tradeoff.png", f"{scene.name} at {size[0]}x{size[1]}: error against time")
    best = cheapest(settings, budget) if budget else None
    data = {"scene": scene.name, "size": list(size), "settings": [s.to_json() for s in settings], **info}
    if budget:
        data["budget"] = {"metric": budget[0], "value": budget[1], "cheapest": best.label if best else None}
    write_atomic(folder / "tradeoff.json", json.dumps(data, indent=2))
    rows = "\n".join(
        f"<tr><td>{s.family}</td><td>{s.label}</td><td class='num'>{s.seconds:.4f}</td>"
        f"<td class='num'>{'—' if s.ssim is None else f'{s.ssim:.5f}'}</td>"
        f"<td class='num'>{'—' if s.flip is None else f'{s.flip:.5f}'}</td><td class='num'>{100 * s.id_disagreement:.3f} %</td></tr>"
        for s in settings
    )
    pick = ""
    if budget:
        pick = f"<p>Cheapest within {budget[0]} {'≥' if budget[0] == 'ssim' else '≤'} {budget[1]:g}: <b>{best.label if best else 'none'}</b></p>"
    html = study_page(
        f"Speed against accuracy: {scene.name}",
        f"<p>Against the reference at fp64 with {TRUTH_SAMPLES}x{TRUTH_SAMPLES} samples ({size[0]}x{size[1]}); "
        f"POV-Ray against the same at --specular blinn. Median of repeated runs.</p>{pick}"
        f"<img src='tradeoff.png' width='1100' alt='Pareto plot'>"
        f"<table><tr><th>family</th><th>setting</th><th>seconds</th><th>SSIM</th><th>FLIP</th><th>ID disagreement</th></tr>{rows}</table>",
    )
    write_atomic(folder / "index.html", html)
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
