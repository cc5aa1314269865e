"""``csgcheck selftest [SCENE ...]``: plant each fault and check that the harness flags it."""

from __future__ import annotations

import argparse
import json

from csgcheck import scenes
from csgcheck.harness.commands.common import (
    add_renderer_options,
    chosen_renderers,
    load_scene,
    require,
    say,
    size_arg,
)
from csgcheck.harness.renderers import RenderCache
from csgcheck.harness.report.log_text import log_json
from csgcheck.harness.studies import pipeline, selftest

#: Every fault the self-test plants: the reference's, then the rest of the pipeline's.
EVERY_FAULT = (*selftest.ALL_FAULTS, *pipeline.BY_NAME)


def faults_arg(text: str) -> list[str]:
    faults = [f for f in text.split(",") if f]
    unknown = [f for f in faults if f not in EVERY_FAULT]
    if unknown or not faults:
        bad = unknown[0] if unknown else text
        raise argparse.ArgumentTypeError(f"fault {bad!r}, expected a comma-separated list of {', '.join(EVERY_FAULT)}")
    return faults


def run(args: argparse.Namespace) -> int:
    specs = args.scenes or scenes.report_scenes()
    loaded = [load_scene(s) for s in specs]
    require(bool(loaded), "no scene to test")
    rows, stage_rows = [], []
    reference = [f for f in args.faults if f in selftest.ALL_FAULTS]
    stages = [pipeline.BY_NAME[f] for f in args.faults if f in pipeline.BY_NAME]
    # the reference's faults are judged against these (--renderers: the second witnesses
    # occt and mitsuba among them); the pipeline's each against its own stage's renderer
    renderers = chosen_renderers(args)
    for scene in loaded:
        cache = RenderCache()
        if reference:
            rows += selftest.run(
                scene,
                reference,
                args.size,
                args.precision,
                cache=cache,
                progress=None if args.json else lambda row: say(selftest.describe(row), flush=True),
                renderers=renderers,
            )
        if stages:
            stage_rows += pipeline.run(
                scene,
                stages,
                args.size,
                args.precision,
                cache=cache,
                progress=None if args.json else lambda row: say(pipeline.describe(row), flush=True),
            )
    missed = [r for r in [*rows, *stage_rows] if not r.ok]
    if args.json:
        print(log_json(json.dumps([r.to_json() for r in [*rows, *stage_rows]], indent=1)))
    else:
        table = selftest.guards(rows)
        if table:
            say("\neach kind of explanation and the planted faults it could hide:")
            for guard in table:
                say(selftest.describe_guard(guard))
        if stage_rows:
            say("\nfaults planted in the rest of the pipeline, by stage:")
            for stage in pipeline.Stage:
                mine = [r for r in stage_rows if r.stage is stage]
                if mine:
                    seen = [r for r in mine if r.relevant]
                    say(f"{stage.value:12s} {sum(r.caught for r in seen)} of {len(seen)} caught where they show")
        seen = [r for r in [*rows, *stage_rows] if r.relevant]
        say(f"{len(seen) - len(missed)} of {len(seen)} planted faults caught where they change the picture")
    return 1 if missed else 0


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "selftest",
        help="plant faults in the reference and the pipeline and check that each is flagged",
        description="Plant each fault in the reference renderer, and each of the pipeline's in its stage (the "
        "translators, the adapters, the mesh builder, the importer), and compare SCENE (default: every scene of "
        "'csgcheck report'); exit 1 if a fault that changes the picture (a region outside the edge band) is not "
        "flagged unexplained (a reference fault in its category, classification or shading; a stage's against "
        "that stage's renderer, or the importer's witness). Prints the tables of both, and of the explanations "
        "and the faults they could hide.",
        epilog="example: csgcheck selftest goruntu1 --faults no-shadows,sphere-larger",
    )
    p.add_argument("scenes", metavar="SCENE", nargs="*")
    p.add_argument(
        "--faults",
        type=faults_arg,
        default=list(EVERY_FAULT),
        help="comma-separated faults: the reference's and the pipeline's ("
        + ", ".join(f"{f.name}: {f.stage.value}" for f in pipeline.STAGE_FAULTS)
        + ")",
    )
    p.add_argument("--size", type=size_arg, default=(320, 200), help="WxH (default 320x200)")
    p.add_argument("--precision", choices=("fp32", "fp64"), default="fp64")
    p.add_argument("--json", action="store_true", help="print the table as JSON")
    add_renderer_options(p)
    p.set_defaults(run=run)
