"""``csgcheck compare SCENE``: render one scene every way, compare, flag and explain."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from csgcheck.harness.commands.common import (
    SSIM_MIN_SIDE,
    add_fail_undecided,
    add_fault_option,
    add_max_memory,
    add_precision,
    add_renderer_options,
    check_output_folder,
    chosen_renderers,
    require_ssim_size,
    ssim_size_arg,
)
from csgcheck.harness.judge.compare import compare
from csgcheck.harness.judge.flags import Status
from csgcheck.harness.renderers import openscad
from csgcheck.harness.report.log_text import log_json, log_line
from csgcheck.harness.report.output_dir import OutputFolder
from csgcheck.harness.report.pages import EXIT_FAIL, EXIT_NOT_CHECKED, EXIT_OK, EXIT_RENDERER, write_scene
from csgcheck.scenes import openscad_csg
from csgcheck.scenes.request import RenderRequest


def say(line: str) -> None:
    """Print one line of the comparison: a plain line, never a workflow command (the scene's
    name is its file's, a failure's text a tool's: :func:`~csgcheck.harness.report.log_text.log_line`)."""
    print(log_line(line))


def run(args: argparse.Namespace) -> int:
    scene, witnesses = openscad.scene_and_witnesses(args.scene, frozenset(args.import_fault))
    for w in witnesses:  # a model's empty primitives, left out as OpenSCAD leaves them out
        for line in getattr(getattr(w, "imported", None), "warnings", ()):
            print(log_line(line), file=sys.stderr)
    if args.size is None:
        require_ssim_size((scene.resolution.xres, scene.resolution.yres), f"scene {scene.name}")
    if args.out:
        check_output_folder(args.out, "--out")
        OutputFolder.of(args.out).check()  # a link planted there: refused before anything is rendered
    renderers = chosen_renderers(args)
    request = RenderRequest(size=args.size, precision=args.precision, faults=frozenset(args.fault))
    cmp = compare(scene, request, renderers, witnesses=witnesses)
    if args.out:
        write_scene(cmp, Path(args.out))
    if args.json:
        print(log_json(json.dumps(cmp.to_json(), indent=2)))
    else:
        say(f"{scene.name} at {cmp.size[0]}x{cmp.size[1]}: {cmp.status}")
        if cmp.unchecked_reason:
            say(f"  not checked: {cmp.unchecked_reason}")
        for r, why in cmp.not_checked.items():
            say(f"  {cmp.label(r)} not checked: {why}")
        for r, c in cmp.classification.items():
            say(
                f"  {cmp.label(r):<28} ID agreement {100 * c.agreement:7.3f} %  silhouette IoU {c.silhouette_iou:.5f}"
                f"  compared {100 * c.coverage.share:5.1f} % of {c.coverage.shown} px" + _witnessed(c.witnessed)
            )
        for o in cmp.outputs.values():  # a square-pixel renderer rendered on a grid of its own
            if isinstance(note := o.timings.get("square_grid"), dict):
                say(f"  {note['note']}")
        for r, s in cmp.shading.items():
            say(
                f"  shading vs {cmp.label(r)}: SSIM {s.ssim:.5f}  FLIP {s.flip:.5f}  mean |d| {s.stats['mean']:.5f}"
                f"  compared {100 * s.coverage.share:5.1f} %" + _witnessed(s.witnessed)
            )
        for r, e in cmp.failures.items():
            first, *tail = e.splitlines() or [""]
            say(f"  {cmp.label(r)} FAILED: {first}")
            for line in tail[-8:]:  # the tail of its stderr (process.ToolError)
                say(f"    | {line[:200]}")
        for k, f in enumerate(cmp.flags, 1):
            side = f.sides[0] if f.sides else {}
            say(
                f"  flag {k}: {f.category.value} vs {cmp.label(f.renderer)}, {f.area} px at {f.box}: "
                f"reference {side.get('reference')} / {side.get('other')} -> {f.diagnosis_text}"
                + {"explained": "", "undecided": " (UNDECIDED)", "unexplained": " (UNEXPLAINED)"}[f.verdict.value]
            )
            if f.witness_detail:
                say(f"    {f.witness_detail}")
            for hint in f.hints:
                say(f"    hint: {hint}")
        if args.out:
            say(f"  pictures and page: {Path(args.out) / 'index.html'}")
    if cmp.unexplained or (args.fail_undecided and cmp.undecided):
        return EXIT_FAIL
    if cmp.failures:
        return EXIT_RENDERER
    return EXIT_NOT_CHECKED if cmp.status is Status.NOT_CHECKED else EXIT_OK


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "compare",
        help="compare one scene across renderers",
        description="Render SCENE with each renderer at one size, compare (SSIM, FLIP, ID agreement), flag the "
        "disagreements and diagnose them. Exit 0 agree/explained/undecided, 1 unexplained (or undecided with "
        "--fail-undecided), 2 usage, 3 a renderer failed, 4 not checked (too little of the picture compared to say).",
        epilog="example: csgcheck compare goruntu1 --size 640x400 --out out/g1; with a renderer of your own: "
        "csgcheck compare goruntu1 --renderers ref,pov,mine --renderer 'mine=my-renderer {scene} {width} {height} "
        "{out}' (README: Put your renderer under test)",
    )
    p.add_argument("scene", metavar="SCENE")
    p.add_argument(
        "--size",
        type=ssim_size_arg,
        help=f"WxH (default the scene's XRES x YRES; at least {SSIM_MIN_SIDE}x{SSIM_MIN_SIDE} for SSIM)",
    )
    add_renderer_options(p)
    add_precision(p, "of the reference renderer (default fp64)")
    p.add_argument("--out", metavar="DIR", help="write the pictures, maps and a page there")
    p.add_argument("--json", action="store_true", help="print the comparison as JSON")
    add_fail_undecided(p)
    add_max_memory(p)
    add_fault_option(p, "to see a fuzz finding of a planted fault again")
    p.add_argument(
        "--import-fault",
        action="append",
        default=[],
        choices=sorted(openscad_csg.IMPORT_FAULTS),
        metavar="NAME",
        help="plant a fault in the import of an OpenSCAD model (SCENE a .scad or .csg file): "
        + "; ".join(f"{k}: {v}" for k, v in openscad_csg.IMPORT_FAULTS.items()),
    )
    p.set_defaults(run=run)


def _witnessed(seen) -> str:
    """The share of the explained pixels an independent renderer witnesses (judge/cross.py)."""
    if seen is None or not seen.explained:
        return ""
    return f"  explanations witnessed {100 * seen.share:.0f} % of {seen.explained} px"
