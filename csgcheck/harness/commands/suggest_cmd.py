"""``csgcheck suggest NAME [SCENE...]``: which declared model renderer NAME's pictures match
best (csgcheck/harness/studies/suggest.py), printed as a ``[renderers.NAME.model]`` table to copy; nothing is
applied."""

from __future__ import annotations

import argparse
import sys

from csgcheck.harness.commands.common import add_renderer_options, chosen_renderers, load_scene, require, ssim_size_arg
from csgcheck.harness.renderers import BUILTIN
from csgcheck.harness.renderers.model import KEYS
from csgcheck.harness.studies import suggest
from csgcheck.scenes.request import RenderRequest

#: Scenes measured when none is named: the bundled thesis scenes and the one with every feature.
DEFAULT_SCENES = ("goruntu1", "goruntu2", "goruntu3", "features")


def run(args: argparse.Namespace) -> int:
    loaded = [load_scene(spec) for spec in (args.scenes or DEFAULT_SCENES)]
    args.renderers = [args.name]
    require(args.name not in BUILTIN, f"suggest: {args.name} is a built-in renderer; name one of your own")
    renderer = chosen_renderers(args)[-1]
    request = RenderRequest(size=args.size or (160, 100))

    def report(f: suggest.Fit) -> None:
        print(
            f"  {100 * f.disagree:7.3f} % disagree, mean |d| {f.mean_diff:.5f}: {f.model.describe()}", file=sys.stderr
        )

    print(
        f"measuring {renderer.label} on {', '.join(s.name for s in loaded)} at {request.size[0]}x{request.size[1]}",
        file=sys.stderr,
    )
    fits = suggest.suggest(loaded, renderer, request, progress=report)
    best = fits[0]
    print(
        f"best model for {args.name}: {best.model.describe()} ({100 * best.disagree:.3f} % of the pixels off the "
        f"edges disagree, mean |d| {best.mean_diff:.5f}); declare it if it is what {args.name} means to model:"
    )
    same = [
        ", ".join(f"{k} = {getattr(f.model, k)}" for k in KEYS if getattr(f.model, k) != getattr(best.model, k))
        for f in fits[1:]
        if (f.disagree, f.mean_diff) == (best.disagree, best.mean_diff)
    ]
    if same:
        print(f"(these scenes cannot tell it from: {'; '.join(same)}: add scenes that show what they change)")
    print()
    print(best.model.to_toml(args.name), end="")
    return 0


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "suggest",
        help="measure which declared model a renderer of your own matches best",
        description="Render SCENEs (default: the thesis scenes and features) with your renderer NAME and the "
        "reference's variants of the model keys, and print the model whose pictures match best with its residual, "
        "as a [renderers.NAME.model] table; nothing is applied.",
        epilog="example: csgcheck suggest mine goruntu1 --renderer 'mine=my-renderer {scene} {width} {height} {out}'",
    )
    p.add_argument("name", metavar="NAME", help="your renderer, declared with --renderer or in csgcheck.toml")
    p.add_argument("scenes", nargs="*", metavar="SCENE")
    p.add_argument("--size", type=ssim_size_arg, help="WxH (default 160x100)")
    add_renderer_options(p)
    p.set_defaults(run=run)
