"""``csgcheck convert SCENE --to FORMAT``: a scene as POV-Ray SDL, an OpenSCAD program or a
manifold3d mesh, optionally rendered by the real tool."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from csgcheck.harness.commands.common import check_aspect, check_output_file, finite_float, load_scene, size_arg
from csgcheck.harness.errors import UsageError
from csgcheck.harness.renderers import MeshCaster, OpenScad, PovRay, RenderOutput
from csgcheck.scenes import images
from csgcheck.scenes.request import RenderRequest
from csgcheck.translators import mesh, palette, pov, scad

FORMATS = ("pov", "scad", *mesh.EXPORT_FORMATS)
#: Largest --nudge: operands grown by a tenth of the scene's size.
MAX_NUDGE = 0.1


def _write_text(path: Path, text: str) -> None:
    images.write_bytes_atomic(path, text.encode("utf-8"))


def run(args: argparse.Namespace) -> int:
    scene = load_scene(args.scene)
    fmt = args.to
    out = check_output_file(args.output if args.output else f"{scene.name}.{fmt}", "-o")
    size = args.size or (scene.resolution.xres, scene.resolution.yres)
    report: dict[str, object] = {"scene": scene.name, "format": fmt, "output": str(out), "size": list(size)}
    request = RenderRequest(size=size, nudge=args.nudge, tessellation_px=args.tolerance_px)
    if fmt == "pov":
        tr = pov.translate(scene, args.mode, size, args.nudge)
        report.update(mode=args.mode, deviations=tr.deviations, notes=tr.notes)
        _refuse_if_strict(args, tr.deviations)
        ids_only = args.mode == "id"
        rendered = _render(PovRay(), scene, request.replace(aovs=ids_only, shaded=not ids_only), args.render)
        _write_text(out, tr.text)
    elif fmt == "scad":
        check_aspect(scene, args.size, [OpenScad()])
        tr = scad.translate(scene, args.tolerance_px, size, args.nudge)
        report.update(deviations=tr.deviations, notes=tr.notes, tessellation=_tess(scene, tr.tessellation))
        _refuse_if_strict(args, tr.deviations)
        rendered = _render(OpenScad(), scene, request, args.render)
        _write_text(out, tr.text)
    else:
        ms = mesh.build(scene, args.tolerance_px, size)
        tm = mesh.triangles(ms)
        report.update(triangles=tm.count, tessellation=_tess(scene, ms.tessellation), deviations=[])
        rendered = _render(MeshCaster(), scene, request, args.render)
        mesh.export(tm, out, fmt)
    if rendered is not None:
        png = out.with_suffix(".png")
        picture = (
            rendered.colour if rendered.colour is not None else palette.id_colours(rendered.ids, len(scene.primitives))
        )
        images.write(png, images.quantize(picture))
        report.update(rendered=str(png), seconds=rendered.seconds, **rendered.timings)
    if args.json:
        json.dump(report, sys.stdout, indent=2)
        print()
    else:
        extra = f"; rendered {report['rendered']}" if "rendered" in report else ""
        devs = report.get("deviations") or []
        print(f"{out}: {scene.name} as {fmt}" + (f", {len(devs)} deviation(s)" if devs else "") + extra)
        for d in devs:
            print(f"  deviation: {d}")
    return 0


def _render(renderer, scene, request: RenderRequest, wanted: bool) -> RenderOutput | None:
    """``renderer``'s render of the scene when ``--render`` asks for one (None otherwise);
    a failure is a UsageError (one line, exit 2), raised before anything is written."""
    if not wanted:
        return None
    rendered = renderer.render(scene, request)
    if not rendered.ok:
        raise UsageError(rendered.failure.splitlines()[0])
    return rendered


def _tess(scene, tess) -> list[dict[str, object]]:
    return [
        {
            "primitive": scene.primitives[i].name,
            "segments": t.segments,
            "deviation_px": round(t.deviation_px, 4),
        }
        for i, t in enumerate(tess)
        if t is not None
    ]


def _refuse_if_strict(args: argparse.Namespace, deviations: list[str]) -> None:
    if args.strict and deviations:
        names = ", ".join(d.split(":", 1)[0] for d in deviations)
        raise UsageError(f"--strict: the translation deviates from the scene ({names}); nothing written")


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "convert",
        help="translate a scene to POV-Ray, OpenSCAD or a mesh",
        description="Translate SCENE to POV-Ray SDL (pov), an OpenSCAD program (scad) or a manifold3d mesh "
        "(stl, obj, glb, 3mf). Deviations (what the target cannot express) are listed; "
        "--strict refuses them.",
        epilog="example: csgcheck convert goruntu2 --to pov -o g2.pov --render",
    )
    p.add_argument("scene", metavar="SCENE")
    p.add_argument("--to", required=True, choices=FORMATS)
    p.add_argument("-o", "--output", help="file to write (default SCENE.FORMAT)")
    p.add_argument("--mode", choices=pov.MODES, default="shaded", help="POV-Ray: shaded (default) or id")
    p.add_argument("--size", type=size_arg, help="WxH (default the scene's XRES x YRES)")
    p.add_argument(
        "--tolerance-px",
        type=finite_float(0.0, low_inclusive=False),
        default=0.25,
        metavar="PX",
        help="surface deviation allowed on screen, pixels (> 0; default 0.25)",
    )
    p.add_argument(
        "--nudge",
        type=finite_float(0.0, MAX_NUDGE),
        default=0.0,
        metavar="EPS",
        help=f"grow subtracted/intersected operands by EPS of the scene size (0 <= EPS <= {MAX_NUDGE:g})",
    )
    p.add_argument("--render", action="store_true", help="also run the tool (or the mesh caster) and write a PNG")
    p.add_argument("--json", action="store_true", help="print what was done as JSON")
    p.add_argument("--strict", action="store_true", help="refuse to write a translation with deviations")
    p.set_defaults(run=run)
