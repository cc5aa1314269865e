"""``csgcheck convert SCENE --to FORMAT``: a scene as POV-Ray SDL, an OpenSCAD program, a
manifold3d mesh or a STEP file, optionally rendered by the real tool.

``--to scad`` writes, by default, the scene's solids in OpenSCAD's own primitives
(``csgcheck.translators.scad_native``: ``sphere``, ``cylinder``, ``cube`` under ``multmatrix``, a
``color`` per material), the program a person reads and edits; ``--scad-style preview`` writes
the program the OpenSCAD adapter previews (``csgcheck.translators.scad``: spheres as the
polyhedra manifold3d makes, a colour per primitive that names it, lamps), which is what the
judge compares. ``--render`` writes ``OUTPUT.png`` beside ``OUTPUT`` (``g2.pov.png``,
``g2.scad.png``): the POV-Ray and the OpenSCAD picture of one scene do not overwrite each other.

``--to step`` writes the scene's exact B-rep (``csgcheck.translators.brep``, OpenCASCADE) as
ISO 10303-21 (``csgcheck.translators.step``), one scene unit as one millimetre; a half-space
is written clipped to the builder's box, said in one warning line (and a deviation: ``--strict``
refuses it). ``--check`` reads the file's bytes back with OpenCASCADE and compares volumes and
a point sample with the scene itself (``csgcheck.translators.step_check``) before writing.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from csgcheck.harness.commands.common import check_aspect, check_output_file, finite_float, load_scene, say, size_arg
from csgcheck.harness.errors import UsageError
from csgcheck.harness.renderers import MeshCaster, OpenScad, PovRay, RenderOutput
from csgcheck.harness.report.log_text import log_json
from csgcheck.scenes import Scene, images
from csgcheck.scenes.request import RenderRequest
from csgcheck.translators import escape, mesh, palette, pov, scad, scad_native
from csgcheck.translators.tessellation import tessellate

FORMATS = ("pov", "scad", *mesh.EXPORT_FORMATS, "step")
#: ``--scad-style``: OpenSCAD's own primitives (the default), or the adapter's preview program.
SCAD_STYLES = ("native", "preview")
#: Largest --nudge: operands grown by a tenth of the scene's size.
MAX_NUDGE = 0.1


def _write_text(path: Path, text: str) -> None:
    images.write_bytes_atomic(path, text.encode("utf-8"))


def run(args: argparse.Namespace) -> int:
    """Convert a scene; its numbers written for a person to read (``escape.readable_numbers``):
    the file, and the picture ``--render`` makes of it."""
    with escape.readable_numbers():
        try:
            return _convert(args)
        except StepCheckError as exc:
            say(f"csgcheck: error: {exc}; nothing written", file=sys.stderr)
            return 1


def _convert(args: argparse.Namespace) -> int:
    scene = load_scene(args.scene)
    fmt = args.to
    if args.check and fmt != "step":
        raise UsageError(f"--check reads a STEP file back; it is for --to step, not --to {fmt}")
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
    elif fmt == "scad" and args.scad_style == "preview":
        check_aspect(scene, args.size, [OpenScad()])
        tr = scad.translate(scene, args.tolerance_px, size, args.nudge)
        report.update(
            style="preview", deviations=tr.deviations, notes=tr.notes, tessellation=_tess(scene, tr.tessellation)
        )
        _refuse_if_strict(args, tr.deviations)
        rendered = _render(OpenScad(), scene, request, args.render)
        _write_text(out, tr.text)
    elif fmt == "scad":
        check_aspect(scene, args.size, [OpenScad()])
        program, camera, tess, deviations = _native(scene, size, args.tolerance_px, args.nudge, out)
        report.update(style="native", deviations=deviations, notes=list(program.notes), tessellation=tess)
        _refuse_if_strict(args, deviations)
        rendered = None  # OpenSCAD's preview of this program, not the adapter's: below
        picture = _render_native(program.text, camera, size, scene.name) if args.render else None
        _write_text(out, program.text)
        if picture is not None:
            png = _picture_path(out)
            images.write(png, picture)
            report.update(rendered=str(png))
    elif fmt == "step":
        data = _step(scene, args, report)
        rendered = None
        images.write_bytes_atomic(out, data)
    else:
        ms = mesh.build(scene, args.tolerance_px, size)
        tm = mesh.triangles(ms)
        report.update(triangles=tm.count, tessellation=_tess(scene, ms.tessellation), deviations=[])
        rendered = _render(MeshCaster(), scene, request, args.render)
        mesh.export(tm, out, fmt)
    _write_rendered(report, out, scene, rendered)
    if args.json:
        print(log_json(json.dumps(report, indent=2)))
    else:
        extra = f"; rendered {report['rendered']}" if "rendered" in report else ""
        devs = report.get("deviations") or []
        say(f"{out}: {scene.name} as {fmt}" + (f", {len(devs)} deviation(s)" if devs else "") + extra)
        for d in devs if fmt != "step" else ():  # step: its one deviation was the warning line
            say(f"  deviation: {d}")
        if "check" in report:
            say(f"  check: {report['check']}")
    return 0


def _step(scene: Scene, args: argparse.Namespace, report: dict[str, object]) -> bytes:
    """The STEP file's bytes of the scene (nudged as ``--nudge`` asks); its deviation, a
    half-space clipped to the builder's box, goes into ``report`` (``--strict`` refuses it) and
    is said in one warning line on stderr.
    With ``--check``, the bytes read back are compared with the scene first. Everything that
    can fail fails here, before anything is written: OCP missing or a Boolean failing
    (UsageError, exit 2), a round trip that disagrees (:class:`StepCheckError`, exit 1)."""
    from csgcheck.scenes import transform
    from csgcheck.scenes.geometry import scene_extent

    if args.render:
        raise UsageError("--render: no renderer draws a STEP file here; open it in a CAD tool")
    from csgcheck.translators import brep, step, step_check

    try:
        brep.require_ocp()
    except brep.BrepError:  # OCP, or a library of it, missing
        raise UsageError(_MISSING_OCCT) from None
    if args.nudge:
        scene = transform.nudge(scene, args.nudge, scene_extent(scene)[0])
    try:
        built = brep.build(scene)
    except brep.BrepError as exc:
        raise UsageError(f"{scene.name}: {str(exc).splitlines()[0]}; nothing written") from None
    clipped = [f"{p.kind} '{p.name}'" for p in scene.primitives if p.kind in ("GROUND", "PLANE")]
    deviations, notes = [], []
    if clipped:
        box = " to ".join(f"({', '.join(escape.number(x) for x in c)})" for c in (built.bounds.lo, built.bounds.hi))
        deviations.append(f"clipped: {', '.join(clipped)} written clipped to the box {box} (STEP holds finite solids)")
        notes.append(f"half-spaces {', '.join(clipped)} clipped to the box {box}")
    _refuse_if_strict(args, deviations)
    if deviations:
        say(f"csgcheck: warning: {deviations[0].split(': ', 1)[1]}", file=sys.stderr)
    try:
        data = step.to_bytes(built, scene.name, notes)
        checked = step_check.check(scene, step.read_bytes(data), built.bounds) if args.check else None
    except step.StepError as exc:
        raise UsageError(f"{scene.name}: {exc}; nothing written") from None
    report.update(unit=step.UNIT_NAME, deviations=deviations, opencascade=brep.version())
    if checked is not None:
        report.update(check=checked.summary(), check_ok=checked.ok)
        if not checked.ok:
            raise StepCheckError(f"--check: the STEP read back is not the scene: {checked.problems()[0]}")
    return data


class StepCheckError(Exception):
    """``--check`` found the STEP read back unlike the scene (exit 1, nothing written)."""


#: What to install for ``--to step`` (the ``occt`` extra of pyproject.toml).
_MISSING_OCCT = "--to step needs OpenCASCADE (pip install 'csgcheck[occt]')"


def _picture_path(out: Path) -> Path:
    """Where ``--render`` writes the picture of ``out``: ``OUT.EXT.png`` beside it, so that
    the pictures of one scene's POV-Ray and OpenSCAD translations are two files."""
    return out.with_name(out.name + ".png")


def _write_rendered(report: dict[str, object], out: Path, scene: Scene, rendered: RenderOutput | None) -> None:
    """The PNG of an adapter's render (its colour, or its IDs in palette colours)."""
    if rendered is None:
        return
    png = _picture_path(out)
    picture = (
        rendered.colour if rendered.colour is not None else palette.id_colours(rendered.ids, len(scene.primitives))
    )
    images.write(png, images.quantize(picture))
    report.update(rendered=str(png), seconds=rendered.seconds, **rendered.timings)


def _native(
    scene: Scene, size: tuple[int, int], tol_px: float, nudge: float, out: Path
) -> tuple[scad_native.NativeProgram, list[str], list[dict[str, object]], list[str]]:
    """The program in OpenSCAD's own primitives (nudged as ``--nudge`` asks), the camera
    arguments that frame it as the scene's camera (``scad.view``), its tessellation and its
    deviations. Each curved primitive gets the ``$fn`` of the tessellation the mesh and the
    adapter use for ``size`` and ``tol_px`` (csgcheck.translators.tessellation), not OpenSCAD's
    ``$fa = 12, $fs = 2`` default, under which a sphere of radius 1 has 5 fragments."""
    from csgcheck.scenes import transform
    from csgcheck.scenes.geometry import scene_extent

    if nudge:
        scene = transform.nudge(scene, nudge, scene_extent(scene)[0])
    tess = tessellate(scene, tol_px, size)
    vp = scad.view(scene, size)
    picture = _picture_path(out).name
    header = [f"preview: {scad.preview_command(vp, size, out.name, picture)}"]
    if nudge:
        header.append(f"nudge {nudge:g}: every subtracted or intersected operand grown by it of the scene's size")
    fragments = {i: t.segments for i, t in enumerate(tess) if t is not None}
    program = scad_native.translate(scene, fragments, header)
    res = scene.resolution
    deviations = []
    if res.xpitch != res.ypitch:
        deviations.append("pitch: OpenSCAD's preview has square pixels; XPITCH != YPITCH distorts it")
    return program, scad._camera_args(vp), _tess(scene, tess), deviations


def _render_native(text: str, camera: list[str], size: tuple[int, int], name: str):
    """OpenSCAD's preview of the native program (``openscad.run_openscad``, under
    ``xvfb-run``), an (H, W, 3) uint8 array; a failure is a UsageError before anything is
    written, as :func:`_render`'s."""
    from csgcheck.harness.renderers import process
    from csgcheck.harness.renderers.openscad import openscad_image, run_openscad

    try:
        data, _, stderr = run_openscad(text, "out.png", name, [f"--imgsize={size[0]},{size[1]}", *camera])
        return openscad_image(data, size, name, stderr)
    except process.ToolError as exc:
        raise UsageError(str(exc).splitlines()[0]) from None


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
        help="translate a scene to POV-Ray, OpenSCAD, a mesh or STEP",
        description="Translate SCENE to POV-Ray SDL (pov), an OpenSCAD program (scad), a manifold3d mesh "
        "(stl, obj, glb, 3mf) or STEP (step: the exact B-rep by OpenCASCADE, ISO 10303-21 AP214, one scene "
        "unit written as 1 mm; GROUND and PLANE clipped to a box, said in a warning). Deviations (what the "
        "target cannot express) are listed; --strict refuses them. Exit 0 written, 1 --check failed "
        "(nothing written), 2 usage or a failed Boolean (nothing written).",
        epilog="examples: csgcheck convert goruntu2 --to pov -o g2.pov --render; "
        "csgcheck convert goruntu1 --to step -o g1.step --check (needs pip install 'csgcheck[occt]')",
    )
    p.add_argument("scene", metavar="SCENE")
    p.add_argument("--to", required=True, choices=FORMATS)
    p.add_argument("-o", "--output", help="file to write (default SCENE.FORMAT)")
    p.add_argument("--mode", choices=pov.MODES, default="shaded", help="POV-Ray: shaded (default) or id")
    p.add_argument(
        "--scad-style",
        choices=SCAD_STYLES,
        default="native",
        help="OpenSCAD: native (default: its own sphere, cylinder, cube, a colour per material) or preview "
        "(the program the OpenSCAD renderer previews: spheres as polyhedra, a colour per primitive, lamps)",
    )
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
    p.add_argument(
        "--render",
        action="store_true",
        help="also run the tool (or the mesh caster) and write OUTPUT.png beside OUTPUT",
    )
    p.add_argument(
        "--check",
        action="store_true",
        help="step: read the file back with OpenCASCADE and compare its volume and a point sample with the "
        "scene before writing it",
    )
    p.add_argument("--json", action="store_true", help="print what was done as JSON")
    p.add_argument("--strict", action="store_true", help="refuse to write a translation with deviations")
    p.set_defaults(run=run)
