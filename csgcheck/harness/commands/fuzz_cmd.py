"""``csgcheck fuzz``: random scenes rendered every way, findings reduced, on a Dask cluster."""

from __future__ import annotations

import argparse
import secrets
from pathlib import Path

from csgcheck.harness.commands.common import (
    SSIM_MIN_SIDE,
    add_fault_option,
    add_renderer_options,
    check_output_folder,
    chosen_renderers,
    finite_float,
    int_range,
    say,
    scheduler_arg,
    ssim_size_arg,
)
from csgcheck.harness.errors import UsageError
from csgcheck.harness.fuzz import campaign as fuzz
from csgcheck.harness.fuzz import generate
from csgcheck.harness.renderers import Reference
from csgcheck.harness.report.output_dir import FUZZ_FILES, OutputFolder
from csgcheck.harness.report.progress import Progress
from csgcheck.reference_renderer.raycast import Program

#: Least seconds between two progress lines of a fuzz run in a log (not a terminal).
LOG_EVERY = 10.0


def _bar(total: int | None):
    """Progress as scenes finish (:class:`csgcheck.harness.report.progress.Progress`: a bar on a terminal, a
    line every :data:`LOG_EVERY` seconds in a log) and the callback that advances it."""
    progress = Progress(total, "fuzz", "scene", every=LOG_EVERY)

    def tick(result: fuzz.FuzzResult) -> None:
        rate = result.scenes / result.seconds if result.seconds else 0.0
        note = f"{rate:.2f} scenes/s, {len(result.findings)} finding(s)"
        if result.scenes > progress.done:
            progress.advance(result.scenes - progress.done, note)
        else:
            progress.note(note)

    return progress, tick


def run(args: argparse.Namespace) -> int:
    if args.seed is None:
        if args.index is not None:
            raise UsageError("--index I checks scene I of a seed: give its --seed S too (a finding's command has both)")
        # a fresh seed each run (issue 43): a run finds what no earlier run looked at; printed
        # first, so that the run can be made again
        args.seed = secrets.randbelow(2**63)
        say(f"seed {args.seed} (drawn at random; --seed {args.seed} makes this run again)")
    if args.index is not None:  # one scene, as a finding's command on the run's index page reruns it
        args.count = 1
    elif args.count is None and args.minutes is None:
        args.count = 200
    out = check_output_folder(args.output, "-o")
    OutputFolder.of(out).check(FUZZ_FILES)  # a link planted there: refused before any scene is drawn
    renderers = chosen_renderers(args)
    renderers[0] = Reference(max_memory=None, program=Program.AUTO)  # every scene is new: no build for each
    options = fuzz.FuzzOptions(
        seed=args.seed,
        count=args.count,
        minutes=args.minutes,
        renderers=tuple(renderers),
        generator=generate.GeneratorOptions(size=args.size, max_primitives=args.max_primitives),
        faults=frozenset(args.fault),
        metamorphic=not args.no_metamorphic,
        reduce_budget=args.reduce_budget,
        stop_after=args.stop_after,
        start=args.index or 0,
    )
    bar, tick = _bar(args.count)
    try:
        result = fuzz.run(options, Path(out), args.scheduler, args.workers, tick)
    except OSError as exc:
        raise UsageError(f"--scheduler {args.scheduler}: cannot reach it ({exc})") from None
    finally:
        bar.close()
    rate = result.scenes / result.seconds if result.seconds else 0.0
    say(
        f"{result.scenes} scenes in {result.seconds:.1f} s ({rate:.2f} scenes/s on {result.workers} worker(s)), "
        f"{len(result.findings)} distinct finding(s): {Path(out) / 'findings.json'}"
    )
    for entry in result.findings.values():
        size = ""
        if "primitives_after" in entry:
            size = f", reduced {entry['primitives_before']} -> {entry['primitives_after']} primitives"
        say(f"  {entry['key']}: {entry.get('count', 1)} scene(s){size}")
    return 1 if result.findings else 0


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "fuzz",
        help="random scenes every way; findings reduced (on Dask)",
        description="Generate random valid scenes (every kind, CSG trees to depth 8, PLANE and POLYGON, DUZ and "
        "CHECKER, 1-3 lamps, RDEPTH to 4, windows, scales over twelve orders of magnitude, coincident, tangent, "
        "grazing and nested configurations), render each every way and compare as 'compare' does. A crash, a NaN, "
        "a failed render, a metamorphic failure or an unexplained flag is a finding; each new one is reduced to a "
        "small scene with the same signature and written to DIR/findings.json with its .rt files and page. The "
        "scenes run on an embedded Dask LocalCluster (one worker per core) or on --scheduler. Exit 0 no finding, "
        "1 findings, 2 usage.",
        epilog="example: csgcheck fuzz --count 200 --seed 1 -o out/fuzz; on a cluster: dask scheduler, then "
        "dask worker tcp://HOST:8786 on each machine, then csgcheck fuzz --minutes 60 --scheduler tcp://HOST:8786",
    )
    how_many = p.add_mutually_exclusive_group()
    how_many.add_argument("--count", type=int_range(1, 10**7, "count"), metavar="N", help="scenes (default 200)")
    how_many.add_argument(
        "--minutes", type=finite_float(0.0, low_inclusive=False), metavar="M", help="start scenes for M minutes"
    )
    how_many.add_argument(
        "--index", type=int_range(0, None, "index"), metavar="I", help="check scene I of the seed alone (a finding's)"
    )
    p.add_argument(
        "--seed",
        type=int_range(0, 2**63 - 1, "seed"),
        default=None,
        metavar="S",
        help="the run's seed (default: a fresh one drawn at random and printed)",
    )
    add_renderer_options(p)
    p.add_argument(
        "--size",
        type=ssim_size_arg,
        default=generate.GeneratorOptions().size,
        help=f"WxH of every scene (default 96x60; at least {SSIM_MIN_SIDE}x{SSIM_MIN_SIDE})",
    )
    p.add_argument(
        "--max-primitives",
        type=int_range(1, 64, "max-primitives"),
        default=generate.GeneratorOptions().max_primitives,
        metavar="N",
        help="most primitives a scene is drawn with (default 8; special configurations add up to 2)",
    )
    p.add_argument(
        "--scheduler", type=scheduler_arg, metavar="ADDRESS", help="a running Dask scheduler (tcp://HOST:8786)"
    )
    p.add_argument(
        "--workers", type=int_range(1, 256, "workers"), metavar="N", help="embedded cluster's workers (default: cores)"
    )
    add_fault_option(p, "to see that fuzzing finds it")
    p.add_argument("--no-metamorphic", action="store_true", help="leave out the metamorphic checks")
    p.add_argument(
        "--reduce-budget",
        type=int_range(0, 10000, "reduce-budget"),
        default=40,
        metavar="N",
        help="most checks a reduction may take (default 40; 0: no reduction)",
    )
    p.add_argument("--stop-after", type=int_range(1, None, "stop-after"), metavar="K", help="stop after K findings")
    p.add_argument("-o", "--output", default="out/fuzz", help="folder for findings.json and the cases")
    p.set_defaults(run=run)
