"""``csgcheck render SCENE``: the reference renderer to a PNG (and AOVs to an .npz)."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

from csgcheck.harness.commands.common import (
    add_fault_option,
    add_max_memory,
    add_precision,
    check_output_file,
    finite_float,
    int_range,
    load_scene,
    require,
    say,
    size_arg,
)
from csgcheck.harness.errors import UsageError
from csgcheck.reference_renderer import raycast as reference
from csgcheck.reference_renderer.build import BuildError, OpenCLUnavailableError
from csgcheck.reference_renderer.program import ProgramError
from csgcheck.reference_renderer.raycast import Program
from csgcheck.scenes import images
from csgcheck.scenes.ids import LAMP, LAMP_PNG
from csgcheck.scenes.request import RenderRequest


def default_output(scene) -> Path:
    """OUTFILE with a .png suffix, else the scene's name; in the current directory."""
    name = scene.resolution.outfile or f"{scene.name}.png"
    return Path(Path(name).stem.lower() + ".png") if scene.resolution.outfile else Path(name)


class _Bar:
    """A one-line progress bar on stderr for renders of many rows."""

    def __init__(self, enabled: bool):
        self.enabled = enabled and sys.stderr.isatty()

    def __call__(self, done: int, total: int) -> None:
        if self.enabled:
            filled = 30 * done // total
            print(
                f"\rrendering [{'#' * filled}{'.' * (30 - filled)}] {done}/{total} rows",
                end="",
                file=sys.stderr,
            )
            if done == total:
                say(file=sys.stderr)


def save_aov(path: Path, result: reference.RenderResult) -> None:
    """The AOVs as an .npz (written atomically, under a unique temporary name)."""
    with images.atomic_output(path) as f:
        np.savez_compressed(
            f,
            prim=result.ids,
            surface=result.surface,
            depth=result.depth,
            normal=result.normal,
            path=result.path,
            colour=result.colour,
        )


def save_ids(path: Path, prim: np.ndarray) -> None:
    """The ID map as the external-renderer contract reads it (csgcheck/harness/renderers/external.py):
    a 16-bit grey PNG of the primitive index + 1 (0 background, 65535 a lamp), or an .npy of
    the index itself (-1 background, -2 a lamp)."""
    if path.suffix.lower() == ".npy":
        with images.atomic_output(path) as f:
            np.save(f, prim.astype(np.int32))
        return
    ids = np.where(prim == LAMP, LAMP_PNG, prim + 1).astype(np.uint16)
    images.write(path, ids)


def run(args: argparse.Namespace) -> int:
    scene = load_scene(args.scene)
    out = check_output_file(args.output if args.output else default_output(scene), "-o")
    if args.aov:
        check_output_file(args.aov, "--aov")
    if args.ids:
        check_output_file(args.ids, "--ids")
        require(Path(args.ids).suffix.lower() in (".png", ".npy"), f"--ids {args.ids}: expected a .png or .npy file")
        require(
            Path(args.ids).suffix.lower() == ".npy" or len(scene.primitives) < LAMP_PNG - 1,
            f"--ids {args.ids}: {len(scene.primitives)} primitives do not fit a 16-bit PNG; write a .npy",
        )
    size = args.size or (scene.resolution.xres, scene.resolution.yres)
    try:
        result = reference.render(
            scene,
            RenderRequest(
                size=size,
                precision=args.precision,
                samples=args.samples,
                specular=args.specular,
                csg_tolerance=args.csg_tolerance,
                faults=args.fault,
                aovs=bool(args.aov or args.ids),
            ),
            device=args.device,
            progress=_Bar(size[0] * size[1] * args.samples**2 > 2_000_000),
            max_memory=args.max_memory,
            kind=Program(args.program),
        )
    except (OpenCLUnavailableError, ProgramError, ValueError) as exc:
        raise UsageError(str(exc)) from None
    except BuildError as exc:
        raise UsageError(str(exc).splitlines()[0]) from None
    images.write_colour(out, result.colour, 16 if args.sixteen else 8)
    if args.aov:
        save_aov(Path(args.aov), result)
    if args.ids:
        save_ids(Path(args.ids), result.ids)
    w, h = size
    say(
        f"{out}: {w}x{h} {args.precision} {args.samples}x{args.samples} spp, "
        f"{result.seconds:.3f} s ({w * h / result.seconds / 1e6:.2f} Mpixel/s), "
        f"build {'cached' if result.cached else f'{result.build_seconds:.2f} s'}, {result.device}"
        + (f"; AOVs {args.aov}" if args.aov else "")
    )
    return 0


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "render",
        help="render a scene with the reference renderer",
        description="Render SCENE (a .rt file or a bundled name) with the thesis algorithm on OpenCL "
        "(PoCL). Linear colour clamped to [0, 1], no gamma.",
        epilog="example: csgcheck render goruntu1 -o g1.png --size 640x400 --aov g1.npz; as a renderer "
        "under test (README): csgcheck render {scene} --size {width}x{height} -o {out}/colour.png --16bit "
        "--ids {out}/ids.png",
    )
    p.add_argument("scene", metavar="SCENE")
    p.add_argument("-o", "--output", help="PNG to write (default: OUTFILE with .png, lower case)")
    p.add_argument("--size", type=size_arg, help="WxH (default: the scene's XRES x YRES)")
    add_precision(p)
    p.add_argument(
        "--samples",
        type=int_range(1, reference.MAX_SAMPLES, "samples"),
        default=1,
        metavar="N",
        help=f"N for N x N stratified samples per pixel (1..{reference.MAX_SAMPLES})",
    )
    p.add_argument(
        "--specular",
        choices=reference.SPECULARS,
        default="thesis",
        help="thesis: cut at N.H <= 0.6 (default); blinn: no cut, as POV-Ray",
    )
    p.add_argument(
        "--csg-tolerance",
        type=finite_float(0.0, 1.0, high_inclusive=False),
        default=None,
        metavar="REL",
        help="CSG tolerance relative to the scene size, 0 <= REL < 1 (default 1e-6 fp32, 1e-9 fp64; 0 = off)",
    )
    p.add_argument("--16bit", dest="sixteen", action="store_true", help="16-bit PNG")
    p.add_argument("--aov", metavar="NPZ", help="also write the AOVs (prim, surface, depth, normal, colour)")
    p.add_argument(
        "--ids",
        metavar="FILE",
        help="also write the ID map: .png (16-bit, primitive index + 1, 0 background, 65535 a lamp) or .npy",
    )
    add_fault_option(p, "to see that a harness catches it")
    p.add_argument(
        "--program",
        choices=[k.value for k in Program],
        default=Program.SPECIALISED.value,
        help="the scene's own kernel (default), a generic one built once for many scenes, or auto: the "
        "generic one when the specialised build would take longer than the render",
    )
    p.add_argument("--device", metavar="P:D", help="OpenCL platform:device indices (default PoCL CPU)")
    add_max_memory(p)
    p.set_defaults(run=run)
