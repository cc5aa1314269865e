"""``csgcheck suggest NAME [SCENE...]``: which declared model renderer NAME's pictures match
best (csgcheck/harness/studies/suggest.py), printed as a ``[renderers.NAME.model]`` table to copy; nothing is
applied."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from csgcheck import scenes
from csgcheck.harness.commands.common import (
    add_renderer_options,
    chosen_renderers,
    load_scene,
    require,
    say,
    ssim_size_arg,
)
from csgcheck.harness.renderers import BUILTIN
from csgcheck.harness.renderers.model import toml_text
from csgcheck.harness.studies import suggest
from csgcheck.scenes.request import RenderRequest

#: What a ``lamps_visible`` that cannot be told needs: a lamp in the picture.
LAMP_NOTE = ", a lamp in view, e.g. csgcheck/scenes/own/operators.rt"
#: Scenes measured when none is named: the bundled thesis scenes, the one with every feature,
#: and the own scene operators, the one whose lamp is in view (6 px at 160x100): none of the
#: others shows a lamp, so without it ``lamps_visible`` could not be told.
DEFAULT_SCENES = (
    "goruntu1",
    "goruntu2",
    "goruntu3",
    "features",
    str(Path(scenes.__file__).parent / "own" / "operators.rt"),
)


def run(args: argparse.Namespace) -> int:
    loaded = [load_scene(spec) for spec in (args.scenes or DEFAULT_SCENES)]
    args.renderers = [args.name]
    require(args.name not in BUILTIN, f"suggest: {args.name} is a built-in renderer; name one of your own")
    renderer = chosen_renderers(args)[-1]
    request = RenderRequest(size=args.size or (160, 100))

    def report(f: suggest.Fit) -> None:
        say(f"  {100 * f.disagree:7.3f} % disagree, mean |d| {f.mean_diff:.5f}: {f.model.describe()}", file=sys.stderr)

    say(
        f"measuring {renderer.label} on {', '.join(s.name for s in loaded)} at {request.size[0]}x{request.size[1]}",
        file=sys.stderr,
    )
    fits = suggest.suggest(loaded, renderer, request, progress=report)
    best = fits[0]
    say(
        f"best model for {args.name}: {best.model.describe()} ({100 * best.disagree:.3f} % of the pixels off the "
        f"edges disagree, mean |d| {best.mean_diff:.5f}); declare it if it is what {args.name} means to model:"
    )
    unknown = suggest.undetermined(fits)
    for key, values in unknown.items():
        say(
            f"{key}: cannot tell ({' and '.join(toml_text(v) for v in values)} fit these scenes alike; "
            f"add a scene that shows what it changes{LAMP_NOTE if key == 'lamps_visible' else ''}); nothing suggested"
        )
    say()
    say(best.model.to_toml(args.name, unknown=set(unknown)), end="")
    return 0


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "suggest",
        help="measure which declared model a renderer of your own matches best",
        description="Render SCENEs (default: the thesis scenes, features and operators) with your renderer NAME and "
        "the reference's variants of the model keys, and print the model whose pictures match best with its residual, "
        "as a [renderers.NAME.model] table; nothing is applied.",
        epilog="example: csgcheck suggest mine goruntu1 --renderer 'mine=my-renderer {scene} {width} {height} {out}'",
    )
    p.add_argument("name", metavar="NAME", help="your renderer, declared with --renderer or in csgcheck.toml")
    p.add_argument("scenes", nargs="*", metavar="SCENE")
    p.add_argument("--size", type=ssim_size_arg, help="WxH (default 160x100)")
    add_renderer_options(p)
    p.set_defaults(run=run)
