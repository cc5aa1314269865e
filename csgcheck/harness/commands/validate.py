"""``csgcheck validate FILE...``: read each scene strictly and print a one-line summary."""

from __future__ import annotations

import argparse
import sys
from collections import Counter

from csgcheck import scenes
from csgcheck.harness.report.log_text import log_line
from csgcheck.scenes import Camera, Scene, SceneError, csg


def _fmt(v: tuple[float, ...]) -> str:
    return "(" + ", ".join(f"{x:.4g}" for x in v) + ")"


def summary(scene: Scene) -> str:
    """One line: primitives by kind, CSG roots with depth and leaves, standalone primitives,
    materials, lamps and camera."""
    kinds = Counter(p.kind.lower() for p in scene.primitives)
    parts = [f"{len(scene.primitives)} primitives (" + ", ".join(f"{n} {k}" for k, n in kinds.items()) + ")"]
    trees = csg.forest(scene)
    roots = [t for t in trees if isinstance(t, csg.Node)]
    alone = [t.name for t in trees if isinstance(t, csg.Leaf)]
    if roots:
        parts.append(
            "CSG "
            + "; ".join(
                f"root {t.name} depth {csg.depth(t)} over {', '.join(leaf.name for leaf in csg.leaves(t))}"
                for t in roots
            )
        )
    else:
        parts.append("no CSG")
    parts.append("standalone " + (", ".join(alone) if alone else "none"))
    mats = [m.type + (" checker" if m.texture == "CHECKER" else "") for m in scene.materials]
    parts.append(f"{len(mats)} materials ({', '.join(mats)})")
    parts.append(f"{len(scene.lamps)} lamp" + ("" if len(scene.lamps) == 1 else "s"))
    cam = Camera.from_scene(scene)
    parts.append(
        f"camera {cam.xres}x{cam.yres} eye {_fmt(cam.eye)} forward {_fmt(cam.forward)} "
        f"vfov {cam.vertical_fov_degrees:.2f} deg"
    )
    return "; ".join(parts)


def run(args: argparse.Namespace) -> int:
    """Validate every file; exit 2 if any is invalid."""
    status = 0
    for path in args.files:
        try:
            scene = scenes.read(path)
        except SceneError as exc:
            print(log_line(f"{exc.path}:{exc.line}:{exc.column}: error: {exc.message}"), file=sys.stderr)
            status = 2
            continue
        print(log_line(f"{path}: {summary(scene)}"))  # a file's name: log_text.log_line
    return status


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "validate",
        help="check .RT files strictly and summarise them",
        description="Read each .RT file strictly; print a one-line summary, or the first error as "
        "file:line:column. Exit 2 if any file is invalid.",
        epilog="example: csgcheck validate scenes/*.rt",
    )
    p.add_argument("files", nargs="+", metavar="FILE", help=".RT scene files")
    p.set_defaults(run=run)
