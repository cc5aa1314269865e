"""``csgcheck selftest [SCENE ...]``: plant each fault and check that the harness flags it."""

from __future__ import annotations

import argparse
import json

from csgcheck import scenes
from csgcheck.harness.commands.common import check_aspect, load_scene, require, size_arg
from csgcheck.harness.renderers import BUILTIN, builtin
from csgcheck.harness.studies import selftest


def faults_arg(text: str) -> list[str]:
    faults = [f for f in text.split(",") if f]
    unknown = [f for f in faults if f not in selftest.ALL_FAULTS]
    if unknown or not faults:
        bad = unknown[0] if unknown else text
        raise argparse.ArgumentTypeError(
            f"fault {bad!r}, expected a comma-separated list of {', '.join(selftest.ALL_FAULTS)}"
        )
    return faults


def run(args: argparse.Namespace) -> int:
    specs = args.scenes or scenes.report_scenes()
    loaded = [load_scene(s) for s in specs]
    require(bool(loaded), "no scene to test")
    for scene in loaded:
        check_aspect(scene, args.size, [builtin(name) for name in BUILTIN])
    rows = []
    for scene in loaded:
        rows += selftest.run(
            scene,
            args.faults,
            args.size,
            args.precision,
            progress=None if args.json else lambda row: print(selftest.describe(row), flush=True),
        )
    missed = [r for r in rows if not r.ok]
    if args.json:
        print(json.dumps([r.to_json() for r in rows], indent=1))
    else:
        table = selftest.guards(rows)
        if table:
            print("\neach kind of explanation and the planted faults it could hide:")
            for guard in table:
                print(selftest.describe_guard(guard))
        seen = [r for r in rows if r.relevant]
        print(f"{len(seen) - len(missed)} of {len(seen)} planted faults caught where they change the picture")
    return 1 if missed else 0


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "selftest",
        help="plant faults in the reference and check that each is flagged",
        description="Plant each fault in the reference renderer and compare SCENE (default: every scene of "
        "'csgcheck report'); exit 1 if a fault that changes the picture (a region outside the edge band) is not "
        "flagged unexplained in its category (classification or shading).",
        epilog="example: csgcheck selftest goruntu1 --faults no-shadows,sphere-larger",
    )
    p.add_argument("scenes", metavar="SCENE", nargs="*")
    p.add_argument("--faults", type=faults_arg, default=list(selftest.ALL_FAULTS), help="comma-separated faults")
    p.add_argument("--size", type=size_arg, default=(320, 200), help="WxH (default 320x200)")
    p.add_argument("--precision", choices=("fp32", "fp64"), default="fp64")
    p.add_argument("--json", action="store_true", help="print the table as JSON")
    p.set_defaults(run=run)
