"""``csgcheck tradeoff SCENE`` and ``csgcheck stress SCENE``: the two studies."""

from __future__ import annotations

import argparse
import sys

from csgcheck.harness.commands.common import (
    SSIM_MIN_SIDE,
    budget_arg,
    check_output_folder,
    int_range,
    load_scene,
    require_ssim_size,
    say,
    size_arg,
    ssim_size_arg,
)
from csgcheck.harness.report.log_text import log_line
from csgcheck.harness.report.output_dir import STUDY_FILES, OutputFolder
from csgcheck.harness.report.pages import slug
from csgcheck.harness.studies import stress, tradeoff


def _progress(label: str):
    def tick(step: str) -> None:
        if sys.stderr.isatty():
            print(f"\r{log_line(label)}: {log_line(step):<40}", end="", file=sys.stderr, flush=True)

    return tick


def run_tradeoff(args: argparse.Namespace) -> int:
    scene = load_scene(args.scene)
    size = args.size or (scene.resolution.xres, scene.resolution.yres)
    require_ssim_size(size, f"scene {scene.name}")
    out = check_output_folder(args.output, "-o")
    folder, written = out / f"tradeoff-{slug(scene.name)}", OutputFolder.of(out) / f"tradeoff-{slug(scene.name)}"
    written.check(STUDY_FILES)  # a link planted there: refused before the sweep
    settings, info = tradeoff.sweep(scene, size, args.repeats, _progress("tradeoff"))
    best = tradeoff.write(scene, size, settings, info, written, args.budget)
    say(f"\n{'family':<14} {'setting':<18} {'seconds':>8} {'SSIM':>8} {'FLIP':>8} {'ID diff':>8}")
    for s in settings:
        ssim = "—" if s.ssim is None else f"{s.ssim:.5f}"
        flip = "—" if s.flip is None else f"{s.flip:.5f}"
        say(f"{s.family:<14} {s.label:<18} {s.seconds:8.4f} {ssim:>8} {flip:>8} {100 * s.id_disagreement:7.3f}%")
    if args.budget:
        say(f"cheapest within {args.budget[0]} {args.budget[1]:g}: {best.label if best else 'none'}")
    say(f"plot and table: {folder / 'index.html'}")
    return 0


def run_stress(args: argparse.Namespace) -> int:
    scene = load_scene(args.scene)
    size = args.size or (scene.resolution.xres, scene.resolution.yres)
    out = check_output_folder(args.output, "-o")
    folder, written = out / f"stress-{slug(scene.name)}", OutputFolder.of(out) / f"stress-{slug(scene.name)}"
    written.check(STUDY_FILES)  # a link planted there: refused before the sweep
    points = stress.sweep(scene, size, not args.no_povray, _progress("stress"))
    extremes = stress.extreme_cases(size, not args.no_povray)
    data = stress.write(scene, size, points, written, extremes)
    say()
    for r, b in data["breakdown"].items():
        say(
            f"{r:<22} breaks down at scale {b['scale'] if b['scale'] is not None else 'never'}, "
            f"translation {b['translation'] if b['translation'] is not None else 'never'}"
        )
    fp64 = [p for p in points if p.renderer == "fp64"]
    unchanged = all(p.outside_band == 0 for p in fp64)
    say(
        f"fp64 unchanged across the sweep: {'yes' if unchanged else 'NO'}; NaN/Inf values: "
        f"{sum(p.nonfinite for p in points) + sum(e['nonfinite'] for e in extremes)}"
    )
    say(f"plots and tables: {folder / 'index.html'}")
    return 0 if unchanged else 1


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "tradeoff",
        help="measure speed against accuracy",
        description=tradeoff.__doc__.split("\n\n")[0].replace("``", ""),
        epilog="example: csgcheck tradeoff goruntu1 --budget flip=0.02",
    )
    p.add_argument("scene", metavar="SCENE")
    p.add_argument("--size", type=ssim_size_arg, help=f"WxH (at least {SSIM_MIN_SIDE}x{SSIM_MIN_SIDE} for SSIM)")
    p.add_argument(
        "--repeats",
        type=int_range(1, 1000, "repeats"),
        default=3,
        metavar="N",
        help="runs per setting (the median is kept)",
    )
    p.add_argument(
        "--budget", type=budget_arg, help="METRIC=VALUE with VALUE from 0 to 1: flip=0.02, ssim=0.99 or id=0.001"
    )
    p.add_argument("-o", "--output", default="reports", help="folder for tradeoff-SCENE/ (default reports)")
    p.set_defaults(run=run_tradeoff)
    q = sub.add_parser(
        "stress",
        help="numerical stability at extreme scales and offsets",
        description=stress.__doc__.split("\n\n")[0].replace("``", ""),
        epilog="example: csgcheck stress goruntu2",
    )
    q.add_argument("scene", metavar="SCENE")
    q.add_argument("--size", type=size_arg)
    q.add_argument("--no-povray", action="store_true", help="leave POV-Ray out")
    q.add_argument("-o", "--output", default="reports", help="folder for stress-SCENE/ (default reports)")
    q.set_defaults(run=run_stress)
