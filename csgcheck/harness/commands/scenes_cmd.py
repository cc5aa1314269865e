"""``csgcheck scenes``: list the bundled scenes."""

from __future__ import annotations

import argparse

from csgcheck import scenes
from csgcheck.harness.commands.common import say
from csgcheck.scenes import csg


def run(args: argparse.Namespace) -> int:
    for name in scenes.bundled():
        scene = scenes.load(name)
        roots = [t.name for t in csg.forest(scene) if isinstance(t, csg.Node)]
        res = scene.resolution
        say(
            f"{name:<12} {scenes.LIBRARY / (name + '.rt')}  {len(scene.primitives)} primitives, "
            f"CSG roots {', '.join(roots) or 'none'}, {res.xres}x{res.yres}"
        )
    return 0


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "scenes",
        help="list the bundled scenes",
        description="List the bundled scenes (usable by name wherever a SCENE is asked for).",
        epilog="example: csgcheck scenes",
    )
    p.set_defaults(run=run)
