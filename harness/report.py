"""The regression report: per scene pictures, difference maps and flags, an index over
scenes, a JSON summary beside it, and the comparison with a stored baseline.

Exit codes (like OpenImageIO's ``idiff``): 0 everything agrees, is explained or undecided
(``flags.Verdict``: shown and counted apart; ``fail_undecided`` makes it 1), 1 an
unexplained flag, a failed metamorphic check or a regression against the baseline, 2 a
usage or scene error, 3 a renderer could not run (the report is still written).
"""

from __future__ import annotations

import datetime
import io
import json
import re
from collections.abc import Iterable
from dataclasses import dataclass, field
from pathlib import Path
from urllib.parse import quote

import numpy as np

from scenes import images
from translators.palette import id_colours

from .compare import Comparison, model_of
from .flags import Category, Verdict
from .renderers import BUILTIN, FULL

TEMPLATES = Path(__file__).resolve().parent / "templates"
#: A metric counts as worse than the baseline beyond these margins.
REGRESSION_MARGINS = {"agreement": 1e-3, "ssim": 5e-3, "flip": 5e-3}
EXIT_OK, EXIT_FAIL, EXIT_USAGE, EXIT_RENDERER = 0, 1, 2, 3
#: Names a scene's folder may not take in the report folder: the index's own files.
RESERVED_NAMES = frozenset({"index.html", "summary.json"})
#: Prefixes of the studies' folders (listed on the index as studies, not scenes).
STUDY_PREFIXES = ("tradeoff-", "stress-")
#: Longest folder name made from a scene's name.
MAX_SLUG = 100


def write_atomic(path: Path, data: str | bytes) -> None:
    """Write a file through a uniquely named temporary file in the same folder, renamed into
    place (:func:`scenes.images.atomic_output`): safe across processes and threads."""
    images.write_bytes_atomic(path, data.encode("utf-8") if isinstance(data, str) else data)


def slug(name: str) -> str:
    """A scene's name as a safe folder name: ``[A-Za-z0-9._-]`` only (anything else
    becomes ``_``), no leading dot (so never ``.`` or ``..``), not empty, at most
    :data:`MAX_SLUG` characters."""
    s = re.sub(r"[^A-Za-z0-9._-]+", "_", name).lstrip(".")[:MAX_SLUG]
    return s or "scene"


def unique_slugs(names: Iterable[str]) -> list[str]:
    """:func:`slug` of each name, made unique within one report (ignoring case, for
    case-insensitive file systems) by a ``-2``, ``-3``... suffix, and kept off the index's own
    files and the studies' folder names."""
    used: set[str] = set()
    out = []
    for name in names:
        base = slug(name)
        if base.lower().startswith(STUDY_PREFIXES):
            base = f"scene-{base}"
        candidate, k = base, 2
        while candidate.lower() in used or candidate.lower() in RESERVED_NAMES:
            candidate, k = f"{base}-{k}", k + 1
        used.add(candidate.lower())
        out.append(candidate)
    return out


def page_link(folder_name: str, file: str = "index.html") -> str:
    """A relative link from the index to ``file`` in a scene's or study's folder:
    ``./NAME/FILE`` with NAME percent-encoded, so that no name reads as a URL scheme."""
    return f"./{quote(folder_name, safe='')}/{quote(file)}"


def study_page(title: str, body_html: str) -> str:
    """A study's page (tradeoff, stress): ``body_html`` is made by the project, not a user."""
    return _env().get_template("study.html").render(title=title, body=body_html)


def save_figure(fig, path: Path) -> None:
    """Save a matplotlib figure atomically and close it."""
    import matplotlib.pyplot as plt

    buf = io.BytesIO()
    try:
        fig.savefig(buf, dpi=110, format=path.suffix.lstrip(".") or "png")
    finally:
        plt.close(fig)
    images.write_bytes_atomic(path, buf.getvalue())


def _env():
    import jinja2

    # every template is HTML: escape every value (scene names come from file names)
    return jinja2.Environment(loader=jinja2.FileSystemLoader(str(TEMPLATES)), autoescape=True)


# ------------------------------------------------------------------ pictures
def _enlarge(img: np.ndarray, scale: int):
    """A linear float picture as an 8-bit PIL image enlarged ``scale`` times (nearest)."""
    from PIL import Image

    return Image.fromarray(images.quantize(img)).resize((img.shape[1] * scale, img.shape[0] * scale), Image.NEAREST)


#: How each verdict is drawn (8-bit RGB): amber explained, blue undecided, red unexplained.
VERDICT_COLOURS = {
    Verdict.EXPLAINED: (255, 176, 0),
    Verdict.UNDECIDED: (110, 140, 255),
    Verdict.UNEXPLAINED: (255, 40, 40),
}


def _outline(img: np.ndarray, flags, scale: int) -> np.ndarray:
    """``img`` enlarged ``scale`` times with every flag's box drawn (red unexplained,
    amber explained, blue undecided) and numbered."""
    from PIL import ImageDraw

    big = _enlarge(img, scale)
    draw = ImageDraw.Draw(big)
    for k, f in enumerate(flags, 1):
        x0, y0, x1, y1 = f.box
        colour = VERDICT_COLOURS[f.verdict]
        draw.rectangle([x0 * scale - 1, y0 * scale - 1, (x1 + 1) * scale, (y1 + 1) * scale], outline=colour, width=2)
        draw.text((x0 * scale + 2, y0 * scale + 1), str(k), fill=colour)
    return np.asarray(big)


def _heat(values: np.ndarray, top: float) -> np.ndarray:
    """0 black to ``top`` white through red and yellow."""
    v = np.clip(values / top, 0, 1)[..., None]
    return np.concatenate([np.clip(3 * v, 0, 1), np.clip(3 * v - 1, 0, 1), np.clip(3 * v - 2, 0, 1)], axis=2)


def _id_diff(cmp: Comparison, name: str) -> np.ndarray:
    """Agreeing pixels dark grey, predicted mismatches blue, flagged mismatches red/amber."""
    c = cmp.classification[name]
    out = np.full(c.mismatch.shape + (3,), 0.12)
    out[c.mismatch & c.predicted] = (0.3, 0.5, 1.0)
    for f in cmp.flags:
        if f.renderer == name and f.category is Category.CLASSIFICATION and f.mask is not None:
            out[f.mask] = np.array(VERDICT_COLOURS[f.verdict]) / 255
    return out


@dataclass
class Picture:
    file: str
    caption: str
    width: int


def write_scene(cmp: Comparison, folder: Path, metamorphic=None) -> dict[str, object]:
    """The scene's pictures and page; returns the scene's JSON summary."""
    folder.mkdir(parents=True, exist_ok=True)
    n = len(cmp.scene.primitives)
    scale = 2 if cmp.size[0] <= 480 else 1
    w = min(480, cmp.size[0] * scale)  # shown at up to 480 px wide: two or three a row
    pics: list[Picture] = []

    def save(name: str, img: np.ndarray, caption: str, outline: bool = False) -> None:
        flags = [f for f in cmp.flags if f.mask is not None]
        data = _outline(img, flags, scale) if outline else np.asarray(_enlarge(img, scale))
        images.write(folder / f"{name}.png", data.astype(np.uint8))
        pics.append(Picture(f"{name}.png", caption, w))

    ref = cmp.ref
    # the index page's thumbnail: the plain reference picture
    images.write(folder / "ref.png", images.quantize(ref.colour))
    save("ref_flags", ref.colour, "Reference renderer (thesis specular), flagged regions outlined and numbered", True)
    save("ref_ids", id_colours(ref.ids, n), "Reference: visible primitive per pixel")
    for name in sorted(cmp.outputs, key=lambda k: (k not in BUILTIN, k)):
        out, label = cmp.outputs[name], cmp.label(name)
        if not out.ok:
            continue
        stem = _stem(name)
        caption = getattr(cmp.renderers[name], "colour_caption", None)
        if caption is not None and out.colour is not None:
            save(stem, out.colour, caption)
        elif out.colour is not None:
            model = model_of(cmp.renderers[name])
            if model != FULL:  # what it is compared with: the reference of its declared model
                view = cmp.under(model)
                save(f"{stem}_model_ref", view.ref.colour, f"the reference as {label} models it ({model.describe()})")
            save(stem, out.colour, f"{label}, its colour.png (decoded to linear)")
            if model != FULL:
                diff = np.abs(np.clip(view.ref.colour, 0, 1) - out.colour).max(axis=2)
                save(f"{stem}_absdiff", _heat(diff, 0.1), f"|reference of its model − {label}| (white = 0.1 or more)")
        if out.ids is not None:
            save(f"{stem}_ids", id_colours(out.ids, n), f"{label}: visible primitive per pixel")
        if name in cmp.classification:
            save(
                f"{stem}_iddiff",
                _id_diff(cmp, name),
                f"ID disagreement with {label}: blue predicted, red flagged, amber explained",
            )
    for name, shading in cmp.shading.items():
        label, stem = cmp.label(name), _stem(name)
        model = model_of(cmp.renderers[name])
        if model == FULL:  # a declared model has its |Δ| against the reference of that model above
            save(
                f"{stem}_absdiff",
                _heat(shading.diff_map, 0.1),
                f"|reference − {label}| (largest channel; white = 0.1 or more)",
            )
        save(f"{stem}_ssim", _heat(1 - shading.ssim_map, 0.5), f"1 − SSIM map against {label} (white = 0.5 or more)")
        save(f"{stem}_flip", _heat(shading.flip_map, 1.0), f"FLIP error map against {label}")
    summary = cmp.to_json()
    summary["folder"] = folder.name
    summary["metamorphic"] = [m.to_json() for m in metamorphic] if metamorphic is not None else None
    page = (
        _env()
        .get_template("scene.html")
        .render(
            name=cmp.scene.name,
            size=cmp.size,
            precision=cmp.precision,
            status=cmp.status,
            status_class=_status_class(cmp.status),
            failures=cmp.failures,
            labels=cmp.labels,
            renderers=summary["renderers"],
            pictures=pics,
            flags=[f.to_json() for f in cmp.flags],
            classification=cmp.classification,
            shading=summary["shading"],
            timings=cmp.timings,
            metamorphic=summary["metamorphic"],
            predictions=summary["predictions"],
        )
    )
    write_atomic(folder / "index.html", page)
    write_atomic(folder / "summary.json", json.dumps(summary, indent=2))
    return summary


def _stem(name: str) -> str:
    """The file stem of renderer ``name``'s pictures on its scene's page (a user's name
    cannot take a page file's: ``ref``, ``pov``...)."""
    return name if name in BUILTIN else f"renderer-{name}"


def _status_class(status: str) -> str:
    return {"agree": "agree", "explained": "explained", "undecided": "undecided"}.get(status, "unexplained")


# ------------------------------------------------------------------ baseline
def _shape_error(where: str, value: object, expected: str) -> str:
    return f"{where} is {type(value).__name__}, expected {expected}"


def baseline_error(baseline: object) -> str | None:
    """What is wrong with the shape of a baseline (an earlier run's ``summary.json``), or None:
    checked before a run, so that a baseline of the wrong shape is one line (exit 2), not a
    failure once every scene has been rendered. Checks what :func:`regressions` reads."""
    if not isinstance(baseline, dict):
        return _shape_error("the file", baseline, "an object with a 'scenes' list (a summary.json)")
    scenes_ = baseline.get("scenes")
    if not isinstance(scenes_, list):
        return _shape_error("'scenes'", scenes_, "a list of scene summaries")
    for i, s in enumerate(scenes_):
        at = f"scenes[{i}]"
        if not isinstance(s, dict):
            return _shape_error(at, s, "an object")
        if not isinstance(s.get("scene"), str):
            return _shape_error(f"{at}.scene", s.get("scene"), "the scene's name")
        for key, kind in (("classification", dict), ("shading", dict), ("flags", list), ("failures", dict)):
            if key in s and not isinstance(s[key], kind):
                return _shape_error(f"{at}.{key}", s[key], "an object" if kind is dict else "a list")
        for r, c in s.get("classification", {}).items():
            if not (isinstance(c, dict) and _number(c.get("agreement"))):
                return f"{at}.classification.{r} has no numeric 'agreement'"
        for r, f in shadings(s).items():
            if not (isinstance(f, dict) and _number(f.get("ssim")) and _number(f.get("flip"))):
                return f"{at}.shading.{r} has no numeric 'ssim' and 'flip'"
        for j, f in enumerate(s.get("flags", [])):
            if not (isinstance(f, dict) and isinstance(f.get("key"), str)):
                return f"{at}.flags[{j}] has no 'key'"
    return None


def _number(value: object) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool)


def regressions(current: dict[str, object], baseline: dict[str, object]) -> list[str]:
    """What got worse since the baseline: metrics beyond their margins, new flags, new failures."""
    out = []
    base_scenes = {s["scene"]: s for s in baseline.get("scenes", [])}
    for s in current["scenes"]:
        b = base_scenes.get(s["scene"])
        if b is None:
            continue
        name = s["scene"]
        labels = {r: v.get("label", r) for r, v in s.get("renderers", {}).items()}
        for r, c in s["classification"].items():
            old = b.get("classification", {}).get(r)
            if old and c["agreement"] < old["agreement"] - REGRESSION_MARGINS["agreement"]:
                out.append(
                    f"{name}: ID agreement with {labels.get(r, r)} fell from {old['agreement']:.4f} "
                    f"to {c['agreement']:.4f}"
                )
        old_shading = shadings(b)
        for r, now in shadings(s).items():
            was, who = old_shading.get(r), labels.get(r, r)
            if was and now["ssim"] < was["ssim"] - REGRESSION_MARGINS["ssim"]:
                out.append(f"{name}: SSIM against {who} fell from {was['ssim']:.4f} to {now['ssim']:.4f}")
            if was and now["flip"] > was["flip"] + REGRESSION_MARGINS["flip"]:
                out.append(f"{name}: FLIP against {who} rose from {was['flip']:.4f} to {now['flip']:.4f}")
        old_keys = {f["key"] for f in b.get("flags", [])}
        for f in s["flags"]:
            if f["key"] not in old_keys:
                out.append(f"{name}: new flag {f['key']} ({f['area']} pixels, {f['diagnosis']})")
        for r in s["failures"]:
            if r not in b.get("failures", {}):
                out.append(f"{name}: {labels.get(r, r)} failed ({s['failures'][r].splitlines()[0]})")
    return out


# ------------------------------------------------------------------ the whole report
@dataclass
class ReportResult:
    exit_code: int
    summary: dict[str, object]
    index: Path
    regressions: list[str] = field(default_factory=list)


def exit_code(scene_summaries: list[dict[str, object]], regress: list[str], fail_undecided: bool = False) -> int:
    """0, 1 or 3 as in the module docstring."""
    bad = any(s["status"] == "unexplained" for s in scene_summaries)
    bad |= fail_undecided and any(f.get("verdict") == "undecided" for s in scene_summaries for f in s["flags"])
    bad |= any(m and not all(x["ok"] for x in m) for m in (s.get("metamorphic") for s in scene_summaries))
    if bad or regress:
        return EXIT_FAIL
    if any(s["failures"] for s in scene_summaries):
        return EXIT_RENDERER
    return EXIT_OK


def write_index(
    folder: Path,
    scene_summaries: list[dict[str, object]],
    info: dict[str, str],
    baseline=None,
    fail_undecided: bool = False,
) -> ReportResult:
    """The index page and ``summary.json``, with the baseline comparison (``fail_undecided``:
    an undecided flag fails the run too)."""
    summary = {"generated": info["generated"], "tools": info["tools"], "scenes": scene_summaries}
    regress = regressions(summary, baseline) if baseline else []
    code = exit_code(scene_summaries, regress, fail_undecided)
    summary["regressions"] = regress
    summary["exit_code"] = code
    rows = []
    for s in scene_summaries:
        flags = s["flags"]
        meta = s.get("metamorphic")
        folder_name = s.get("folder") or slug(s["scene"])
        rows.append(
            {
                "name": s["scene"],
                "href": page_link(folder_name),
                "thumbnail": page_link(folder_name, "ref.png"),
                "status": s["status"],
                "status_class": _status_class(s["status"]),
                "agreement": {r: f"{100 * c['agreement']:.3f} %" for r, c in s["classification"].items()},
                "ssim": _per_renderer(s, "ssim"),
                "flip": _per_renderer(s, "flip"),
                "explained": sum(1 for f in flags if _verdict(f) == "explained"),
                "unexplained": sum(1 for f in flags if _verdict(f) == "unexplained"),
                "undecided": sum(1 for f in flags if _verdict(f) == "undecided"),
                "metamorphic": "—" if meta is None else ("all agree" if all(m["ok"] for m in meta) else "differs"),
                "metamorphic_class": "" if meta is None else ("agree" if all(m["ok"] for m in meta) else "unexplained"),
                "seconds": f"{s['timings'].get('total', 0):.1f}",
            }
        )
    overall = {EXIT_OK: "pass", EXIT_FAIL: "fail", EXIT_RENDERER: "a renderer failed"}[code]
    studies = [
        {"href": page_link(p.parent.name), "name": p.parent.name}
        for p in sorted(folder.glob("tradeoff-*/index.html")) + sorted(folder.glob("stress-*/index.html"))
    ]
    page = (
        _env()
        .get_template("index.html")
        .render(
            generated=info["generated"],
            tools=info["tools"],
            precision=info["precision"],
            device=info["device"],
            scenes=rows,
            regressions=regress,
            overall=overall,
            overall_class="agree" if code == EXIT_OK else "unexplained",
            exit_code=code,
            studies=studies,
        )
    )
    folder.mkdir(parents=True, exist_ok=True)
    write_atomic(folder / "index.html", page)
    write_atomic(folder / "summary.json", json.dumps(summary, indent=2))
    return ReportResult(code, summary, folder / "index.html", regress)


def now() -> str:
    return datetime.datetime.now(datetime.UTC).strftime("%Y-%m-%d %H:%M UTC")


def shadings(summary: dict) -> dict[str, dict]:
    """A scene summary's shading figures by renderer (a summary written before issue 21 had
    one, against POV-Ray, the only renderer then compared in colour)."""
    shading = summary.get("shading") or {}
    return {"pov": shading} if "ssim" in shading else shading


def _per_renderer(summary: dict, key: str) -> str:
    """One shading figure of a scene for the index: the value, after each renderer's label
    when more than one renderer's colour was compared."""
    figures = shadings(summary)
    if len(figures) == 1:
        return f"{next(iter(figures.values()))[key]:.4f}"
    labels = {r: v.get("label", r) for r, v in summary.get("renderers", {}).items()}
    return ", ".join(f"{labels.get(r, r)} {f[key]:.4f}" for r, f in figures.items()) or "—"


def _verdict(flag: dict) -> str:
    """A summary flag's verdict (a summary written before issue 22 has only ``explained``)."""
    return flag.get("verdict") or ("explained" if flag["explained"] else "unexplained")
