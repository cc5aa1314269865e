"""``csgcheck metamorphic SCENE``: transformations that must not change the ID map."""

from __future__ import annotations

import argparse

from csgcheck.harness.commands.common import load_scene, say, size_arg
from csgcheck.harness.studies import metamorphic
from csgcheck.scenes.request import Precision, RenderRequest


def run(args: argparse.Namespace) -> int:
    scene = load_scene(args.scene)
    results = metamorphic.check(scene, RenderRequest(size=args.size, precision=args.precision))
    say(metamorphic.describe(results))
    return 0 if all(r.ok for r in results) else 1


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "metamorphic",
        help="check the reference renderer against transformed scenes",
        description="Render SCENE and transformed versions that must show the same primitives (moved or scaled "
        "with the eye, union operands swapped or regrouped, a sphere split in halves, an object behind the eye); "
        f"exit 1 if any differs outside the one-pixel edge band (or on more than {100 * metamorphic.BAND_SHARE:.0f} "
        "% of it).",
        epilog="example: csgcheck metamorphic goruntu2",
    )
    p.add_argument("scene", metavar="SCENE")
    p.add_argument("--size", type=size_arg)
    p.add_argument("--precision", choices=[p.value for p in Precision], default=RenderRequest().precision.value)
    p.set_defaults(run=run)
