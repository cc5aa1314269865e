"""``csgcheck report [SCENES...]``: compare every scene every way and write the HTML report,
its JSON summary and the comparison with a baseline."""

from __future__ import annotations

import argparse
import json
import multiprocessing
import sys
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import scenes

from ..errors import UsageError
from ..renderers import RENDERERS
from ..report import now, write_atomic, write_index
from ..runs import scene_report
from .common import renderers_arg, size_arg


def _tools() -> str:
    from translators import tools

    return f"{tools.povray_version()}, {tools.openscad_version()}"


def _device() -> str:
    from reference_renderer import build

    try:
        return build.get_device().description
    except build.OpenCLUnavailableError as exc:
        raise UsageError(str(exc)) from None


def run(args: argparse.Namespace) -> int:
    specs = args.scenes or scenes.bundled()
    for spec in specs:  # every scene must read before anything is written
        scenes.resolve(spec)
    out = Path(args.output)
    renderers = tuple(args.renderers)
    baseline = None
    if args.update_baseline and not args.baseline:
        raise UsageError("--update-baseline needs --baseline FILE (where to store this run's summary)")
    if args.baseline and Path(args.baseline).is_file() and not args.update_baseline:
        try:
            baseline = json.loads(Path(args.baseline).read_text())
        except (OSError, json.JSONDecodeError) as exc:
            raise UsageError(f"baseline {args.baseline}: cannot read it ({exc})") from None
    elif args.baseline and not args.update_baseline:
        raise UsageError(f"baseline {args.baseline} does not exist (make one with --update-baseline)")
    info = {"generated": now(), "tools": _tools(), "precision": args.precision, "device": _device()}
    summaries = _run_all(specs, out, args, renderers)
    result = write_index(out, summaries, info, baseline)
    if args.update_baseline and args.baseline:
        write_atomic(Path(args.baseline), json.dumps(result.summary, indent=2))
    for s in summaries:
        n_un = sum(1 for f in s["flags"] if not f["explained"])
        fails = f", {len(s['failures'])} renderer(s) failed" if s["failures"] else ""
        print(f"{s['scene']:<12} {s['status']:<15} {len(s['flags'])} flag(s), {n_un} unexplained{fails}")
    for r in result.regressions:
        print(f"regression: {r}")
    print(f"report: {result.index} (exit {result.exit_code})")
    return result.exit_code


def _run_all(specs, out: Path, args, renderers) -> list[dict[str, object]]:
    from tqdm import tqdm

    steps_per_scene = len(renderers) + 1
    bar = tqdm(
        total=len(specs) * steps_per_scene, desc="report", unit="step", file=sys.stderr, disable=not sys.stderr.isatty()
    )
    try:
        if args.jobs <= 1:
            summaries = []
            for spec in specs:
                bar.set_postfix_str(str(spec))
                summaries.append(
                    scene_report(spec, str(out), args.size, renderers, args.precision, progress=lambda _: bar.update())
                )
            return summaries
        ctx = multiprocessing.get_context("spawn")
        with ProcessPoolExecutor(max_workers=args.jobs, mp_context=ctx) as pool:
            futures = [
                pool.submit(scene_report, spec, str(out), args.size, renderers, args.precision) for spec in specs
            ]
            summaries = []
            for fut in futures:
                summaries.append(fut.result())
                bar.update(steps_per_scene)
            return summaries
    finally:
        bar.close()


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "report",
        help="compare scenes every way and write the HTML report",
        description="Render each scene (default: every bundled one) with the reference renderer, POV-Ray, "
        "OpenSCAD and the mesh caster, compare, flag and diagnose, and write an HTML report with a JSON summary. "
        "Exit 0 all agree or explained, 1 unexplained flag / metamorphic failure / regression, 2 usage or scene "
        "error, 3 a renderer failed.",
        epilog="example: csgcheck report -o reports --baseline reports/baseline.json --jobs 2",
    )
    p.add_argument("scenes", nargs="*", metavar="SCENE", help=".rt files or bundled names (default: all bundled)")
    p.add_argument("-o", "--output", default="reports", help="folder for the report (default: reports)")
    p.add_argument("--baseline", metavar="FILE", help="summary.json of an earlier run to compare with")
    p.add_argument("--update-baseline", action="store_true", help="write this run's summary to --baseline")
    p.add_argument("--jobs", type=int, default=1, help="scenes rendered in parallel processes")
    p.add_argument("--size", type=size_arg, help="WxH for every scene (default each scene's XRES x YRES)")
    p.add_argument(
        "--renderers", type=renderers_arg, default=list(RENDERERS), help="comma-separated subset of ref,pov,scad,mesh"
    )
    p.add_argument("--precision", choices=("fp32", "fp64"), default="fp64", help="of the reference renderer")
    p.set_defaults(run=run)
