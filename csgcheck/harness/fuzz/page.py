"""A fuzz run's index page (issue 24): ``DIR/index.html`` lists every finding with its
signature, seed and scene index, the commands that reproduce it (the scene again, by
``csgcheck fuzz --seed S --index I``, and the reduced scene by ``csgcheck compare``), a link
to its page and its pictures enlarged (nearest neighbour) to a legible size. It is rewritten
atomically as findings come in.
"""

from __future__ import annotations

import math
import shlex
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from csgcheck.harness.fuzz import generate
from csgcheck.harness.renderers import FULL, ExternalRenderer, Renderer
from csgcheck.harness.report.output_dir import OutputFolder
from csgcheck.harness.report.pages import _env, page_link
from csgcheck.scenes import images
from csgcheck.translators.palette import id_colours

#: The index's pictures are enlarged (an integer factor) to at least this many pixels wide.
PREVIEW_WIDTH = 320
#: How a flag's box is drawn on the previews (8-bit RGB): yellow inside a black line, seen on any colour.
BOX_COLOURS = ((0, 0, 0), (255, 230, 0))
#: Signatures whose reduced scene ``csgcheck compare`` shows again.
COMPARED = ("flag", "failure", "nan", "crash")


# ------------------------------------------------------------------ commands
def renderer_args(renderers: Sequence[Renderer]) -> list[str]:
    """The CLI options naming ``renderers`` (``--renderers ref,mesh``, a renderer of one's
    own declared again by ``--renderer NAME:ENC=COMMAND`` and ``--model``)."""
    out = ["--renderers", ",".join(r.name for r in renderers)]
    for r in renderers:
        if isinstance(r, ExternalRenderer):
            out += ["--renderer", f"{r.name}:{r.colour.value}={shlex.join(r.argv)}"]
            if r.model != FULL:
                out += ["--model", f"{r.name}:{_model_pairs(r.model)}"]
    return out


def _model_pairs(model) -> str:
    """A renderer model as ``--model``'s ``KEY=VALUE,...`` (the keys that differ from the full model)."""
    pairs = []
    for key, value in model.to_json().items():
        if value != FULL.to_json()[key]:
            pairs.append(f"{key}={str(value).lower() if isinstance(value, bool) else value}")
    return ",".join(pairs)


def _fault_args(faults) -> list[str]:
    return [a for f in sorted(faults) for a in ("--fault", f)]


def fuzz_command(options, seed: int, index: int, out: Path) -> str:
    """``csgcheck fuzz`` checking scene ``index`` of ``seed`` alone, as the run did (no
    reduction), into ``out``."""
    gen, default = options.generator, generate.GeneratorOptions()
    args = ["csgcheck", "fuzz", "--seed", str(seed), "--index", str(index), "--size", "x".join(map(str, gen.size))]
    if gen.max_primitives != default.max_primitives:
        args += ["--max-primitives", str(gen.max_primitives)]
    args += renderer_args(options.renderers) + _fault_args(options.faults)
    if not options.metamorphic:
        args.append("--no-metamorphic")
    return shlex.join([*args, "--reduce-budget", "0", "--workers", "1", "-o", str(out)])


def reduced_command(options, signature: Sequence[str], renderers, scene: Path, size) -> str | None:
    """The command showing the reduced scene's finding again: ``csgcheck compare`` (exit 1 on
    an unexplained flag, 3 on a failed renderer), ``csgcheck metamorphic`` for a metamorphic
    finding; None where no command takes what the run used (a metamorphic finding of a
    planted fault)."""
    where = ["--size", f"{size[0]}x{size[1]}"]
    if signature[0] in COMPARED:
        args = ["csgcheck", "compare", str(scene), *where, *renderer_args(renderers), *_fault_args(options.faults)]
        return shlex.join([*args, "--out", str(scene.parent / "repro")])
    if signature[0] == "metamorphic" and not options.faults:
        return shlex.join(["csgcheck", "metamorphic", str(scene), *where])
    return None


# ------------------------------------------------------------------ pictures
def _enlarged(img: np.ndarray, boxes, scale: int) -> np.ndarray:
    """Linear float RGB as 8-bit, enlarged ``scale`` times (nearest), ``boxes`` outlined."""
    from PIL import Image, ImageDraw

    big = Image.fromarray(images.quantize(img)).resize((img.shape[1] * scale, img.shape[0] * scale), Image.NEAREST)
    draw = ImageDraw.Draw(big)
    for x0, y0, x1, y1 in boxes:
        for inset, colour in enumerate(BOX_COLOURS):
            d = 2 - inset
            draw.rectangle(
                [x0 * scale - d, y0 * scale - d, (x1 + 1) * scale - 1 + d, (y1 + 1) * scale - 1 + d], outline=colour
            )
    return np.asarray(big)


def write_previews(cmp, folder: OutputFolder, signature: Sequence[str]) -> list[dict[str, object]]:
    """The reduced scene's pictures for the index (``preview-*.png``): the reference's colour,
    and for a flag the other renderer's colour where it has one, else both ID maps; each
    flag's box outlined, enlarged to at least :data:`PREVIEW_WIDTH` pixels wide."""
    width = cmp.ref.ids.shape[1]
    scale = max(1, math.ceil(PREVIEW_WIDTH / width))
    other = signature[1].split("/")[1] if signature[0] == "flag" else None
    out = cmp.outputs.get(other) if other else None
    n = len(cmp.scene.primitives)
    boxes = [f.box for f in cmp.flags if f.box is not None and (other is None or f.renderer == other)]
    shown = [("ref", "colour", cmp.ref.colour)]
    if out is not None and out.colour is not None:
        shown.append((other, "colour", out.colour))
    elif out is not None and out.ids is not None:
        shown += [("ref", "IDs", id_colours(cmp.ref.ids, n)), (other, "IDs", id_colours(out.ids, n))]
    previews = []
    for k, (name, what, img) in enumerate(shown):
        file = f"preview-{k}-{name}.png"
        folder.write_png(file, _enlarged(img, boxes, scale).astype(np.uint8))
        caption = f"{cmp.label(name)}: {what} (×{scale}; flags boxed in yellow)"
        previews.append({"file": file, "caption": caption, "width": width * scale})
    return previews


# ------------------------------------------------------------------ the page
def _row(k: int, entry: dict[str, object], out: Path) -> dict[str, object]:
    folder = entry.get("folder")
    link = (lambda file: page_link(str(folder), file)) if folder else None
    state = "reduced" if "primitives_after" in entry else ("reducing…" if "seed" in entry else "")
    return {
        "number": k,
        "key": entry["key"],
        "detail": entry.get("detail", ""),
        "count": entry.get("count", 1),
        "seed": entry.get("seed"),
        "index": entry.get("index"),
        "state": state,
        "primitives": (
            f"{entry['primitives_before']} → {entry['primitives_after']}" if "primitives_after" in entry else None
        ),
        "size": "x".join(map(str, entry["size_after"])) if "size_after" in entry else None,
        "page": link("index.html") if link and "primitives_after" in entry and "page_error" not in entry else None,
        "page_error": entry.get("page_error"),
        "original": link("original.rt") if link and (out / str(folder) / "original.rt").is_file() else None,
        "reduced": link("reduced.rt") if link and "primitives_after" in entry else None,
        "fuzz_command": entry.get("reproduce"),
        "reduced_command": entry.get("reproduce_reduced"),
        "previews": [
            {**p, "src": page_link(str(folder), p["file"])} for p in entry.get("previews", []) if folder is not None
        ],
    }


def write_index(out: Path, options, result, reducing: dict[str, dict[str, object]], finished: bool) -> None:
    """``out/index.html``: the run so far and every finding (those being reduced too)."""
    entries = [*result.findings.values(), *(e for k, e in reducing.items() if k not in result.findings)]
    rate = result.scenes / result.seconds if result.seconds else 0.0
    page = (
        _env()
        .get_template("fuzz.html")
        .render(
            seed=options.seed,
            finished=finished,
            scenes=result.scenes,
            count=options.count,
            seconds=f"{result.seconds:.1f}",
            rate=f"{rate:.2f}",
            workers=result.workers,
            size="x".join(map(str, options.generator.size)),
            renderers=[getattr(r, "label", r.name) for r in options.renderers],
            faults=sorted(options.faults),
            metamorphic=options.metamorphic,
            findings=[_row(k, e, out) for k, e in enumerate(entries, 1)],
        )
    )
    OutputFolder.of(out).write("index.html", page)
