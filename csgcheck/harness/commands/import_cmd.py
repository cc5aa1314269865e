"""``csgcheck import MODEL -o SCENE.rt [--reading meant|meshed]``: a user's OpenSCAD model as
an ``.RT`` scene, its primitives as meant or as OpenSCAD meshes them (``csgcheck.scenes.openscad_csg``),
with a camera, a lamp and materials that frame it, for the user to edit."""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path

from csgcheck.harness.commands.common import check_output_file, say, shown
from csgcheck.harness.errors import UsageError
from csgcheck.harness.renderers import openscad
from csgcheck.scenes import openscad_csg, rt_writer

#: What ``import`` reads: an OpenSCAD program (run through OpenSCAD's own evaluator) or the
#: CSG tree OpenSCAD exported from one.
SUFFIXES = (".scad", ".csg")
#: Meshes ``import`` reads directly (issue 44), each a closed solid written as convex PLANE cells.
MESH_SUFFIXES = (".stl", ".off", ".3mf")


def run(args: argparse.Namespace) -> int:
    model = Path(args.model)
    if model.suffix.lower() not in SUFFIXES + MESH_SUFFIXES:
        raise UsageError(
            f"{shown(_shown_path(args.model))}: expected an OpenSCAD model (a .scad or .csg file) or a mesh "
            "(.stl, .off, .3mf)"
        )
    if not model.is_file():
        raise UsageError(f"{shown(_shown_path(args.model))}: no such file")
    out = check_output_file(args.output or model.with_suffix(".rt").name, "-o")
    if model.suffix.lower() in MESH_SUFFIXES:
        return _mesh(model, Path(out))
    if model.suffix.lower() == ".scad":
        try:
            text = openscad.export_csg(model)
        except openscad.ModelError as exc:  # the model's own mistake, as OpenSCAD words it
            raise UsageError(f"{_shown_path(model)}: OpenSCAD: {str(exc).splitlines()[0].split(': ', 1)[-1]}") from None
        where, by = f"{_shown_path(model)} (OpenSCAD's CSG export)", f" through {openscad.version()}"
    else:
        where, by = _shown_path(model), ""
        text = openscad_csg.read_file(model, where)
    reading = openscad_csg.Reading(args.reading)
    meshing = {"mesher": openscad.mesher(), "folder": str(model.absolute().parent)} if args.reading == "meshed" else {}
    imported = openscad_csg.read_model(text, where, name=model.stem, reading=reading, **meshing)
    scene = imported.scene
    for line in imported.warnings:  # an empty primitive, left out as OpenSCAD leaves it out
        say(line, file=sys.stderr)
    del text  # the model's text is not needed while the scene is written
    header = f"imported by csgcheck from {_shown_path(model.name)}{by}, {reading.described}\n"
    header += openscad.model_line(model, Path(out), reading)
    rt_writer.write(scene, out, header=header)
    say(
        f"{_shown_path(out)}: {len(scene.primitives)} primitive(s), {len(scene.csg)} CSG line(s), "
        f"{len(scene.materials)} material(s)"
    )
    return 0


def _mesh(model: Path, out: Path) -> int:
    """A closed mesh file as the scene of its convex PLANE cells (``openscad_meshes.read_mesh``)."""
    from csgcheck.scenes import openscad_meshes

    where = _shown_path(model)
    verts, faces = openscad_meshes.load_mesh(model, where)
    scene = openscad_csg.read_mesh(verts, faces, where, name=model.stem)
    header = f"imported by csgcheck from {_shown_path(model.name)}, a mesh as convex cells of PLANEs\n"
    rt_writer.write(scene, out, header=header)
    say(
        f"{_shown_path(out)}: {len(scene.primitives)} primitive(s), {len(scene.csg)} CSG line(s), "
        f"{len(scene.materials)} material(s)"
    )
    return 0


def _shown_path(path: str | os.PathLike) -> str:
    """``path`` for a message or the header: a byte of a name that is not UTF-8 as ``\\xe9``
    and a control character (ESC, a line feed) as its escape, so that the line stays one line
    and printing it cannot fail (stdout encodes strictly: a lone surrogate raised
    UnicodeEncodeError); a UTF-8 name is shown as it is."""
    text = os.fsencode(path).decode("utf-8", "backslashreplace")
    return "".join(c if c.isprintable() else c.encode("unicode_escape").decode("ascii") for c in text)


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "import",
        help="an OpenSCAD model (.scad or .csg) or a mesh (.stl, .off, .3mf) as an .RT scene",
        description="Read an OpenSCAD model: a .scad program (run through OpenSCAD's own evaluator, "
        "'openscad -o model.csg') or the .csg tree it exports; write its cubes, spheres, cylinders and "
        "cones as the .RT scene's BOX, SPHERE, CYLINDER and CONE (a frustum: a CONE cut by a PLANE) "
        "with its union, difference and intersection as CSG lines, and a camera, a lamp and materials "
        "that frame it. With --reading meshed each sphere and cylinder is instead the convex polyhedron "
        "OpenSCAD meshes it into ($fn, $fa, $fs), as the PLANEs of its faces joined by '*', under any "
        "frame. A polyhedron is a union ('+') of convex cells, each its PLANEs joined by '*', in both "
        "readings; with --reading meshed so is every other solid (extrusions, hull, minkowski, text, "
        "import, surface, resize), from OpenSCAD's own mesh of it. A closed mesh (.stl, .off, .3mf) is "
        "read the same way. A node the reading cannot hold (as meant an extrusion, a sphere scaled "
        "unevenly; a 2D shape alone) is one error naming it and its line in the .csg; nothing is written.",
        epilog="example: csgcheck import /usr/share/openscad/examples/Old/example001.scad -o example001.rt",
    )
    p.add_argument("model", metavar="MODEL")
    p.add_argument("-o", "--output", help="the .rt file to write (default MODEL's name with .rt, here)")
    p.add_argument(
        "--reading",
        choices=[r.value for r in openscad_csg.Reading],
        default=openscad_csg.Reading.MEANT.value,
        help="meant: spheres and cylinders as the true SPHERE, CYLINDER and CONE (the default); meshed: "
        "as the convex polyhedra OpenSCAD renders, PLANEs",
    )
    p.set_defaults(run=run)
