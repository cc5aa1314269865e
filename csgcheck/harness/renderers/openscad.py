"""OpenSCAD as a renderer: the scene translated to an OpenSCAD program
(``csgcheck.translators.scad``), previewed by the real ``openscad`` under ``xvfb-run`` once per colour
pass of the ID palette, and decoded to primitive indices. This is the one module that starts
OpenSCAD (its exports too: ``csgcheck convert --render``, the benchmarks).
"""

from __future__ import annotations

import dataclasses
import functools
import math
import re
from pathlib import Path

import numpy as np

from csgcheck.harness.renderers import openscad_limits, process, scratch
from csgcheck.harness.renderers.interface import BLANK, RenderOutput, WitnessOutput, attempt
from csgcheck.harness.renderers.model import RendererModel
from csgcheck.scenes import Scene, images
from csgcheck.scenes.request import RenderRequest
from csgcheck.translators import scad


def openscad_image(
    data: bytes, size: tuple[int, int] | None, scene: str = "scene", stderr: str = "", allow_blank: bool = False
) -> np.ndarray:
    """OpenSCAD's preview checked and decoded: an ``(H, W, 3)`` uint8 RGB array.

    Raises process.ToolError unless ``data`` is a whole, uncorrupted 8-bit RGB or RGBA PNG of
    ``size`` (width, height; None: any) with more than one colour (OpenSCAD writes a blank
    picture with exit code 0 when it has nothing to show).
    """
    try:
        width, height = images.png_size(data)
    except images.ImageError as exc:
        raise process.ToolError("openscad", scene, f"unreadable output ({exc})", stderr) from None
    process.check_size("openscad", scene, width, height, size, stderr)
    try:
        img = images.decode(data)
    except images.ImageError as exc:
        raise process.ToolError("openscad", scene, f"unreadable output PNG ({exc})", stderr) from None
    if img.dtype != np.uint8 or img.shape[2] not in (3, 4):
        raise process.ToolError(
            "openscad",
            scene,
            f"output PNG has {img.shape[2]} channel(s) of {img.dtype.itemsize * 8} bits; expected 8-bit RGB or RGBA",
            stderr,
        )
    img = np.ascontiguousarray(img[..., :3])
    if not allow_blank and is_blank(img):
        raise process.ToolError("openscad", scene, BLANK, stderr)
    return img


def _check_mesh(data: bytes, suffix: str, scene: str, stderr: str) -> None:
    """An STL (ASCII or binary) or OFF export that is whole, as far as its framing tells."""
    if suffix == ".stl":
        if data.lstrip().startswith(b"solid") and b"endsolid" in data[-1024:]:
            return
        if len(data) >= 84 and len(data) == 84 + 50 * int.from_bytes(data[80:84], "little"):
            return
        raise process.ToolError("openscad", scene, f"output is not a whole STL file ({len(data)} bytes)", stderr)
    if suffix == ".off" and not data.lstrip().startswith(b"OFF"):
        raise process.ToolError("openscad", scene, "output is not an OFF file", stderr)


def is_blank(img: np.ndarray) -> bool:
    """The background colour everywhere: what OpenSCAD writes, with exit code 0, when it
    draws nothing. One colour of the model everywhere is a picture (found by fuzzing: a lone
    PLANE filling the view)."""
    from csgcheck.translators.scad import BACKGROUND

    return bool(np.all(img == np.array(BACKGROUND, img.dtype)))


def run_openscad(
    source: str,
    output: str,
    scene: str = "scene",
    args: list[str] | None = None,
    timeout: float | None = None,
    allow_empty: bool = False,
) -> tuple[bytes, float, str]:
    """Run OpenSCAD on ``source`` writing ``output`` (its suffix picks the format: .png
    preview under ``xvfb-run``, .stl/.off export); returns (bytes, wall seconds, stderr).

    Raises process.ToolError on a non-zero exit, a missing or empty file, an ``ERROR:`` or
    ``WARNING:`` about an empty top-level object, and an output that is not what was asked
    for: a PNG that is not a whole 8-bit RGB(A) picture of the ``--imgsize`` in ``args``, or
    a blank (one-colour) one, which OpenSCAD also produces with exit code 0
    (:func:`openscad_image`); an STL or OFF that is cut short. ``allow_empty``: an empty
    result and a blank preview are returned, not raised (the harness judges them against
    the reference: a scene whose CSG result is empty shows nothing).
    """
    exe = process.find("openscad")
    timeout = timeout or process.default_timeout()
    suffix = Path(output).suffix.lower()
    with scratch.folder("scad") as tmp:
        Path(tmp, "scene.scad").write_text(source)
        cmd = [exe, "-o", f"out{suffix}", *(args or []), "scene.scad"]
        if suffix == ".png":
            cmd = [process.find("xvfb-run"), "-a", "-s", "-screen 0 1024x768x24", *cmd]
        proc, wall = process.run(cmd, "openscad", scene, timeout, tmp)
        out = Path(tmp, f"out{suffix}")
        if proc.returncode != 0:
            raise process.ToolError("openscad", scene, f"exit code {proc.returncode}", proc.stderr)
        if not out.is_file() or out.stat().st_size == 0:
            raise process.ToolError("openscad", scene, "no output file (or an empty one)", proc.stderr)
        if re.search(r"^ERROR:", proc.stderr, re.M) or (
            not allow_empty
            and re.search(r"^WARNING: (No top level geometry|Current top level object is empty)", proc.stderr, re.M)
        ):
            raise process.ToolError("openscad", scene, "empty result", proc.stderr)
        data = out.read_bytes()
    if suffix == ".png":
        openscad_image(data, _imgsize(args or []), scene, proc.stderr, allow_blank=allow_empty)
    else:
        _check_mesh(data, suffix, scene, proc.stderr)
    return data, wall, proc.stderr


class ModelError(process.ToolError):
    """OpenSCAD refused the user's model: its first ``ERROR:`` line is the message."""


def _export(model: Path, suffix: str, read, timeout: float | None = None, args: tuple[str, ...] = ()):
    """``read(path)`` of OpenSCAD's export of the user's ``model`` to a file of ``suffix``
    (``.csg``, ``.stl``): its own evaluator runs the program in the model's folder (so its
    ``include``/``use`` of relative files resolve). Raises :class:`ModelError` for a mistake
    in the model (OpenSCAD's first ``ERROR:`` line is its message), process.ToolError for a
    failed run (a crash, a timeout)."""
    exe = process.find("openscad")
    timeout = timeout or process.default_timeout()
    with scratch.folder("scad") as tmp:
        out = Path(tmp, "out" + suffix)
        cmd = [exe, "-o", str(out), *args, str(model.absolute())]
        proc, _ = process.run(cmd, "openscad", model.name, timeout, tmp, str(model.absolute().parent))
        first_error = re.search(r"^ERROR: (.*)$", proc.stderr, re.M)
        if first_error:
            raise ModelError("openscad", model.name, first_error.group(1), proc.stderr)
        if proc.returncode != 0 or not out.is_file():
            raise process.ToolError("openscad", model.name, f"exit code {proc.returncode}", proc.stderr)
        return read(out)


def export_csg(model: Path, timeout: float | None = None) -> str:
    """OpenSCAD's CSG export of the user's ``model`` (a ``.scad`` file): the flattened tree
    (docs/openscad-csg-export.md; :func:`_export`)."""
    from csgcheck.scenes import openscad_csg

    where = f"{model.name} (OpenSCAD's CSG export)"
    return _export(model, ".csg", lambda out: openscad_csg.read_file(out, where), timeout)


#: What ``compare`` and ``report`` take as an OpenSCAD model instead of a scene.
MODEL_SUFFIXES = (".scad", ".csg")


def model_text(model: Path) -> tuple[str, str]:
    """The CSG text of ``model`` (a ``.scad`` program, through OpenSCAD's CSG export, or a
    ``.csg`` tree) and its name for messages."""
    if model.suffix.lower() == ".scad":
        return export_csg(model), f"{model.name} (OpenSCAD's CSG export)"
    from csgcheck.scenes import openscad_csg

    return openscad_csg.read_file(model, str(model)), str(model)


def import_model(model: Path, reading=None, faults: frozenset[str] = frozenset(), text=None):
    """``model`` read as a scene (``csgcheck.scenes.openscad_csg.read_model``, as meant by
    default): the :class:`~csgcheck.scenes.openscad_csg.Imported` scene with its primitives'
    nodes. ``text``: :func:`model_text` of it, where the caller has it already."""
    from csgcheck.scenes import openscad_csg

    text, where = text or model_text(model)
    reading = reading or openscad_csg.Reading.MEANT
    return openscad_csg.read_model(
        text,
        where,
        name=model.stem,
        reading=reading,
        faults=faults,
        mesher=mesher(),
        folder=str(model.absolute().parent),
    )


#: The relative rounding of a vertex of OpenSCAD's binary STL (float32, src/export_stl.cc
#: write_vector: half an ulp, 2^-24 of the coordinate at most, per coordinate).
STL_ROUNDING = 2.0**-24


def export_mesh(model: Path, timeout: float | None = None) -> tuple[np.ndarray, np.ndarray]:
    """OpenSCAD's own mesh of ``model`` (``openscad -o out.stl --export-format binstl``: its
    CGAL render of the original program; :func:`_export`): vertices ``(n, 3)`` and triangles
    ``(m, 3)``. Binary: the ASCII STL writes each coordinate to 6 significant digits and
    leaves out a triangle two of whose vertices then read alike (OpenSCAD 2021.01
    src/export_stl.cc:39-42, 107-109): a model 0.01 across at 1e4 came out empty (issue 44)."""
    import trimesh

    def read(out: Path) -> tuple[np.ndarray, np.ndarray]:
        mesh = trimesh.load(str(out), file_type="stl", process=False, force="mesh")
        return np.asarray(mesh.vertices, float), np.asarray(mesh.faces, np.int64)

    return _export(model, ".stl", read, timeout, ("--export-format", "binstl"))


def mesher(cache: dict | None = None):
    """A mesher for the meshed reading (``scenes.openscad_meshes.Mesher``): OpenSCAD's own OFF
    export of one subtree's code (``openscad -o sub.off sub.scad``, its CGAL render), read as
    vertices and faces. ``cache``: per code text, its mesh (a model repeats subtrees)."""
    cache = {} if cache is None else cache

    def mesh(code: str, folder: str | None) -> tuple[np.ndarray, list[list[int]]]:
        if code not in cache:
            cache[code] = _mesh_code(code)
        return cache[code]

    return mesh


def _mesh_code(code: str) -> tuple[np.ndarray, list[list[int]]]:
    """OpenSCAD's OFF mesh of ``code``: no faces where it renders nothing ("Current top level
    object is empty.", exit 1, no file: src/export.cc), MeshError where it renders no 3D solid
    (a 2D one: "Current top level object is not a 3D object.") or fails."""
    from csgcheck.scenes.convex_cells import MeshError
    from csgcheck.scenes.openscad_meshes import read_off

    exe = process.find("openscad")
    with scratch.folder("scad") as tmp:
        Path(tmp, "sub.scad").write_text(code)
        try:
            proc, _ = process.run(
                [exe, "-o", "sub.off", "sub.scad"], "openscad", "subtree", process.default_timeout(), tmp
            )
        except process.ToolError as exc:  # a timeout, a tool that would not start
            raise MeshError(f"OpenSCAD's mesh of it failed ({str(exc).splitlines()[0]})") from None
        out = Path(tmp, "sub.off")
        said = [s.strip() for s in proc.stderr.splitlines() if s.strip()]
        error = next((s for s in said if s.startswith("ERROR:")), None)
        if error is not None:
            raise MeshError(f"OpenSCAD's mesh of it failed ({error})")
        if any(s.startswith("Current top level object is empty") for s in said):
            return np.zeros((0, 3)), []
        if proc.returncode != 0 or not out.is_file():
            why = next((s for s in said if "top level object" in s), f"exit code {proc.returncode}")
            raise MeshError(f"OpenSCAD makes no 3D solid of it ({why.rstrip('.')})")
        return read_off(out.read_bytes(), "OpenSCAD's OFF export")


class ModelWitness:
    """OpenSCAD's own evaluation of the model a scene was imported from (issue 39): its CGAL
    mesh of the original program (:func:`export_mesh`), cast by Embree from the scene's camera
    (``renderers.mesh.cast``). Every renderer of the scene draws what the importer made of the
    model; this sees what OpenSCAD makes of it. Its allowance is OpenSCAD's documented
    faceting of each node (``$fn``, ``$fa``, ``$fs``: ``openscad_csg.facet_deviation``), never
    its mesh."""

    name = "scad-model"
    label = "OpenSCAD's own mesh of the model"

    def __init__(self, model: Path, imported):
        self.source, self.imported = Path(model), imported  # not "model": a renderer's declared model
        self._mesh: tuple[np.ndarray, np.ndarray] | None = None

    def witness(self, scene: Scene, request: RenderRequest) -> WitnessOutput:
        from csgcheck.harness.renderers.mesh import cast
        from csgcheck.scenes import Camera
        from csgcheck.scenes.geometry import bounding_sphere, box_sphere, primitive_bounds
        from csgcheck.translators.mesh import TriangleMesh
        from csgcheck.translators.tessellation import nearest_distance, pixels_per_unit

        request = request.resolved(scene)
        try:
            if self._mesh is None:
                self._mesh = export_mesh(self.source)
        except process.ToolError as exc:
            return WitnessOutput(failure=f"{self.label} failed on {self.source.name}: {exc}")
        verts, tris = self._mesh
        if not len(tris):
            hit = np.zeros((request.size[1], request.size[0]), bool)
            depth = np.zeros(hit.shape)
        else:
            hits = cast(scene, TriangleMesh(verts, tris, np.zeros(len(tris), np.int32)), request.size, lamps=False)
            hit, depth = hits.ids >= 0, hits.depth
        cam = Camera.from_scene(scene, request.size)
        out = WitnessOutput(hit, depth)
        # the STL's float32 vertices: each moved by up to sqrt(3) STL_ROUNDING of the largest coordinate
        rounding = math.sqrt(3.0) * STL_ROUNDING * float(np.abs(verts).max()) if len(verts) else 0.0
        # an unbounded primitive (a polyhedron's PLANEs) is seen where the model is: the
        # witness mesh's own bounding sphere, whose nearest point gives the most pixels a unit
        model_sphere = box_sphere(verts.min(axis=0), verts.max(axis=0)) if len(verts) else None
        for i, p in enumerate(scene.primitives):
            out.nodes[i] = self.imported.node(p.name)
            if p.name in self.imported.deviations or rounding > 0:
                d = out.deviation[i] = self.imported.deviations.get(p.name, 0.0) + rounding
                if np.all(np.isfinite(primitive_bounds(p))):
                    sphere = bounding_sphere(p)
                elif model_sphere is not None:
                    sphere = model_sphere
                else:
                    continue
                out.deviation_px[i] = d * pixels_per_unit(cam, nearest_distance(cam, *sphere))
        return out


#: The ``.rt`` header line ``csgcheck import`` writes naming the model (relative to the scene's
#: folder, percent-encoded by ``rt_writer.path_text``) and the reading: ``# model: ../models/part.scad (meant)``.
MODEL_LINE = re.compile(r"^#\s*model:\s*(?P<path>.+?)\s+\((?P<reading>meant|meshed)\)\s*$")


def model_line(model: Path, scene_file: Path, reading) -> str:
    """The header line naming ``model`` for the scene written to ``scene_file``."""
    import os

    from csgcheck.scenes import rt_writer

    where = os.path.relpath(model.absolute(), scene_file.absolute().parent)
    return f"model: {rt_writer.path_text(where)} ({reading.value})"


def scene_and_witnesses(spec: str, faults: frozenset[str] = frozenset()) -> tuple[Scene, list]:
    """The scene of a command-line argument and the witnesses of the model it comes from: a
    ``.scad`` or ``.csg`` model is imported as meant and witnessed by OpenSCAD's own mesh of it
    (:class:`ModelWitness`); a scene ``csgcheck import`` wrote, whose model still exists
    (its :data:`MODEL_LINE`), is witnessed by that model; any other scene has none. ``faults``:
    planted in the import of a model (``openscad_csg.IMPORT_FAULTS``), never in its witness."""
    from csgcheck import scenes
    from csgcheck.scenes import openscad_csg

    path = Path(spec)
    if path.suffix.lower() in MODEL_SUFFIXES:
        if not path.is_file():
            raise scenes.SceneError("cannot read the model (no such file)", spec)
        text = _guarded(model_text, path)  # exported once, read clean and, with faults, again
        imported = _guarded(import_model, path, text=text)
        scene = _guarded(import_model, path, faults=faults, text=text).scene if faults else imported.scene
        return dataclasses.replace(scene, path=str(path)), [ModelWitness(path, imported)]
    scene = scenes.resolve(spec)
    model, reading = _model_of(scene.path)
    if model is None:
        return scene, []
    try:
        return scene, [ModelWitness(model, _guarded(import_model, model, openscad_csg.Reading(reading)))]
    except (scenes.SceneError, process.ToolError) as exc:  # the scene stands; its witness failed
        return scene, [UnreadModel(model, str(exc).splitlines()[0])]


class UnreadModel:
    """The witness of a scene whose model could not be read now (changed since the import,
    OpenSCAD missing): the scene is compared all the same, and the witness reports its failure."""

    name, label = ModelWitness.name, ModelWitness.label

    def __init__(self, model: Path, why: str):
        self.source, self.why = model, why

    def witness(self, scene: Scene, request: RenderRequest) -> WitnessOutput:
        return WitnessOutput(failure=f"{self.label} failed: {self.source} could not be read: {self.why}")


def _guarded(read, model: Path, *args, **kwargs):
    """``read(model, ...)`` (:func:`model_text`, :func:`import_model`), a mistake of the model a
    SceneError (one line, as ``import`` says it)."""
    from csgcheck.scenes import SceneError

    try:
        return read(model, *args, **kwargs)
    except ModelError as exc:
        raise SceneError(f"OpenSCAD: {str(exc).splitlines()[0].split(': ', 1)[-1]}", str(model), 1, 1) from None


def _model_of(scene_path: str | None) -> tuple[Path | None, str]:
    """The model a scene's header names (:data:`MODEL_LINE`) if it still exists, and its reading."""
    from csgcheck.scenes import rt_writer

    if scene_path is None or not Path(scene_path).is_file():
        return None, ""
    with open(scene_path, encoding="utf-8", errors="replace") as f:
        for line in f:
            if not line.startswith("#"):
                break
            m = MODEL_LINE.match(line.strip())
            if m:
                model = Path(scene_path).parent / rt_writer.text_path(m.group("path"))
                return (model, m.group("reading")) if model.is_file() else (None, "")
    return None, ""


def _imgsize(args: list[str]) -> tuple[int, int] | None:
    """The (width, height) of an ``--imgsize=W,H`` argument, if any."""
    for a in args:
        m = re.fullmatch(r"--imgsize=(\d+),(\d+)", a)
        if m:
            return int(m.group(1)), int(m.group(2))
    return None


@functools.cache
def version() -> str:
    """``OpenSCAD 2021.01`` or similar, asked once per process."""
    return process.version("openscad", "OpenSCAD", r"version\s+(\S+)")


def preview(
    scene: Scene, request: RenderRequest, id_pass: int = 0, tr: scad.ScadTranslation | None = None
) -> tuple[np.ndarray, float, scad.ScadTranslation]:
    """One preview of ``scene`` (colour pass ``id_pass`` of the palette, or the translation
    ``tr`` of it where the caller has made it) as an (H, W, 3) uint8 array, its wall seconds
    and the translation; raises ``process.ToolError``."""
    size = request.resolved(scene).size
    if tr is None:
        tr = scad.translate(scene, request.tessellation_px, size, request.nudge, id_pass=id_pass)
    args = [f"--imgsize={size[0]},{size[1]}", *tr.camera_args]
    png, seconds, _ = run_openscad(tr.text, "out.png", scene.name, args, timeout=request.timeout, allow_empty=True)
    return openscad_image(png, size, scene.name, allow_blank=True), seconds, tr


class OpenScad:
    """OpenSCAD 2021's preview through the program translation (:mod:`csgcheck.translators.scad`).

    A scene of more solids than the palette tells apart is previewed once per base-16
    digit of the index (``csgcheck.translators.palette.passes``); pixels that no colour names for
    sure are ``UNDECIDED``, left out of the comparison. A bounded intersection of PLANEs is
    one ``polyhedron()`` of one colour, and its pixels are given the PLANE whose face their
    ray sees (``csgcheck.translators.scad.decode_ids``); those PLANEs have no slab."""

    name = "scad"
    label = "OpenSCAD"
    has_ids = True
    waits = True
    honours = frozenset({"size", "nudge", "timeout", "tessellation_px"})
    #: its preview's colours name primitives: they are no shading to compare
    model = RendererModel(shaded=False)
    #: its preview's pixels are square: its perspective is ``gluPerspective(fov, W/H, ...)``
    #: with ``fov`` the vertical angle (shared/docs/openscad-manifold.md, "Matching a pinhole
    #: camera"), so the width follows ``--imgsize`` and a size of another aspect than the
    #: scene's frames another picture (csgcheck.harness.commands.common.check_aspect refuses one)
    square_pixels = True
    #: its documented behaviour (``openscad_limits.py``) and its precision, for the judge
    predictors = openscad_limits.PREDICTORS
    relative_precision = openscad_limits.FLOAT32_ERROR
    #: what it shares with other renderers (interface.Renderer): the program translation and OpenSCAD
    lineage = frozenset({"openscad"})
    #: what its colour is, for the report
    colour_caption = "OpenSCAD preview (colours name primitives)"

    def version(self) -> str:
        return version()

    def render(self, scene: Scene, request: RenderRequest) -> RenderOutput:
        request = request.resolved(scene)
        with attempt(self) as out:
            programs = scad.translate_passes(scene, request.tessellation_px, request.size, request.nudge)
            shots = [preview(scene, request, k, tr) for k, tr in enumerate(programs)]
            previews = [img for img, _, _ in shots]
            # a slot per written solid; a polyhedron of PLANEs names the face its ray sees
            out.ids = scad.decode_ids(programs[0], previews, request.size)
            out.colour = previews[0].astype(np.float32) / 255.0
            out.timings = {
                "wall_seconds": sum(s for _, s, _ in shots),
                "passes": len(previews),
                "polyhedra": len(programs[0].polyhedra),
                "undecided": int((out.ids == scad.UNDECIDED).sum()),
                # drew nothing: right for a scene that shows nothing (compare decides)
                "blank": all(is_blank(img) for img in previews),
            }
            tr = shots[-1][2]
            # what was asked and the vertices OpenSCAD was given (the passes share one geometry):
            # the judge grants the allowance (judge/allowance.py)
            out.tolerance_px = request.tessellation_px
            out.meshes = tr.leaf_meshes()
            out.slabs = dict(tr.slabs)
        return out
