"""OpenSCAD nodes that are polyhedral solids, read as unions of convex PLANE cells (issue 44):
``polyhedron()`` from its own points and faces, in both readings; and, in the reading *as
OpenSCAD meshes it*, any subtree ``.RT`` holds no other way (``hull``, ``minkowski``,
``linear_extrude``, ``rotate_extrude``, ``surface``, ``text``, ``import``, ``resize``,
``projection`` extruded) through OpenSCAD's own mesh of it: the subtree is written back as
OpenSCAD code (a ``.csg`` node is OpenSCAD code, docs/openscad-csg-export.md section 1c) and
rendered to an OFF mesh by a *mesher* the caller hands in (``openscad -o sub.off``; scenes
start no tools), in the subtree's own frame, then mapped by the frame around it.

Each solid becomes the convex cells of :mod:`csgcheck.scenes.convex_cells`: per cell the PLANEs
of its faces joined by ``*`` (a balanced tree), the cells joined by ``+``. The translators
then see each cell as a bounded PLANE-only intersection (``translators/polyhedra.py``) and
write it as its exact polyhedron.
"""

from __future__ import annotations

import math
import os
from collections.abc import Callable

import numpy as np

from csgcheck.scenes import convex_cells

#: A mesher: OpenSCAD code of one solid and the folder its relative file names resolve in, to
#: that solid's mesh ``(vertices (V, 3), faces: lists of vertex indices)``. Raises
#: :class:`convex_cells.MeshError` with OpenSCAD's reason where it makes no 3D solid.
Mesher = Callable[[str, str | None], tuple[np.ndarray, list[list[int]]]]

#: Nodes whose subtree the meshed reading takes through OpenSCAD's mesh (every node of
#: OpenSCAD 2021.01 that is not CSG structure or a cube, sphere, cylinder or polyhedron;
#: docs/openscad-csg-export.md section 1c). 2D nodes are among them: OpenSCAD makes no 3D
#: solid of one alone, and the mesher says so.
MESHED_NODES = frozenset(
    {
        "linear_extrude", "rotate_extrude", "hull", "minkowski", "resize", "import", "surface",
        "text", "projection", "offset", "square", "circle", "polygon",
    }
)  # fmt: skip


def polyhedron(node, build, mat: np.ndarray) -> tuple[np.ndarray, list[list[int]], str]:
    """``polyhedron(points, faces)`` under the frame ``mat``: its vertices, faces and their name
    for messages, checked to be numbers and indices (``build.refused`` words a refusal); the
    caller makes its convex PLANE cells, its faces' winding checked as OpenSCAD checks it
    (:func:`convex_cells.closed_triangles`)."""
    points, faces = node.args.get("points"), node.args.get("faces", node.args.get("triangles"))
    if not (isinstance(points, list) and all(_point(p) for p in points) and len(points) >= 4):
        raise build.refused(f"points = {_short(points)}, expected a list of 4 or more [x, y, z] numbers")
    if not (isinstance(faces, list) and faces and all(_face(f) for f in faces)):
        raise build.refused(f"faces = {_short(faces)}, expected a list of faces, each a list of point indices")
    if np.linalg.det(mat[:3, :3]) == 0.0:
        raise build.refused("its frame flattens it (a singular matrix)")
    local = np.array(points, float)
    verts = local @ mat[:3, :3].T + mat[:3, 3]
    return verts, [[int(i) for i in f] for f in faces], "its faces"


def meshed(node, build, mat: np.ndarray) -> tuple[np.ndarray, list[list[int]], str] | None:
    """A subtree as OpenSCAD meshes it (``build.mesher``, its code :func:`scad_text`), under the
    frame ``mat``: vertices, faces and their name for messages; None where OpenSCAD makes
    nothing of it. The caller makes its convex PLANE cells."""
    if np.linalg.det(mat[:3, :3]) == 0.0:
        raise build.refused("its frame flattens it (a singular matrix)")
    code = scad_text(node, build.folder)
    try:
        verts, faces = build.mesher(code, build.folder)
    except convex_cells.MeshError as exc:
        raise build.refused(str(exc)) from None
    if not len(faces):
        return None  # OpenSCAD makes nothing of it
    verts, faces = merged(np.asarray(verts, float), faces)
    return verts @ mat[:3, :3].T + mat[:3, 3], faces, "OpenSCAD's mesh of it"


def merged(verts: np.ndarray, faces) -> tuple[np.ndarray, list[list[int]]]:
    """The mesh with each point written twice one vertex: OpenSCAD exports a lone primitive's
    mesh (a ``linear_extrude`` with ``scale``, not through CGAL) with its top ring written once
    per face that meets it (measured: ``linear_extrude(10, scale = 0.01) square(5)`` writes 12
    vertices, 8 points), so its faces share no edge by index. A face's repeated vertex in a row
    is one; a face left with fewer than 3 is dropped (it had no area)."""
    unique, index = np.unique(verts, axis=0, return_inverse=True)
    index = index.reshape(-1)
    out = []
    for face in faces:
        f = [int(index[i]) for i in face]
        f = [v for k, v in enumerate(f) if v != f[k - 1]] if len(f) > 1 else f
        if len(set(f)) >= 3:
            out.append(f)
    return unique, out


def _point(p) -> bool:
    return isinstance(p, list) and len(p) == 3 and all(_finite(x) for x in p)


def _face(f) -> bool:
    return isinstance(f, list) and len(f) >= 3 and all(_finite(x) and float(x).is_integer() for x in f)


def _finite(x) -> bool:
    return isinstance(x, float) and not isinstance(x, bool) and math.isfinite(x)


def _short(value) -> str:
    text = repr(value)
    return text if len(text) <= 60 else text[:57] + "..."


# ------------------------------------------------------------------ back to OpenSCAD code
def scad_text(node, folder: str | None = None) -> str:
    """The subtree of ``node`` as OpenSCAD code: each node as the ``.csg`` wrote it (every
    argument named, or positional in its place), ``%`` and ``#`` kept. A ``file`` argument is
    made absolute against ``folder`` (the ``.csg`` names files relative to the model's folder,
    src/openscad.cc:500), so the code can be run from anywhere."""
    out: list[str] = []
    todo: list[tuple[object, int, bool]] = [(node, 0, False)]
    while todo:
        n, depth, closing = todo.pop()
        pad = "\t" * depth
        if closing:
            out.append(pad + "}")
            continue
        mods = "".join(m for m in n.modifiers if m in "%#")
        args = ", ".join(
            _value(v) if isinstance(k, int) else f"{k} = {_value(_file(v, folder) if k == 'file' else v)}"
            for k, v in n.args.items()
        )
        if n.children:
            out.append(f"{mods}{pad}{n.name}({args}) {{")
            todo.append((n, depth, True))
            todo.extend((c, depth + 1, False) for c in reversed(n.children))
        else:
            out.append(f"{mods}{pad}{n.name}({args});")
    return "\n".join(out) + "\n"


def _file(value, folder: str | None):
    if isinstance(value, str) and value and folder is not None and not os.path.isabs(value):
        return os.path.join(folder, value)
    return value


def _value(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if v is None:
        return "undef"
    if isinstance(v, float):
        if math.isnan(v):
            return "(0/0)"
        if math.isinf(v):
            return "(1/0)" if v > 0 else "(-1/0)"
        return repr(v)
    if isinstance(v, str):
        return f'"{v}"'  # as the .csg wrote it: the tokenizer keeps a string's text raw
    if isinstance(v, list):
        return "[" + ", ".join(_value(x) for x in v) + "]"
    raise TypeError(f"no OpenSCAD value for {v!r}")


# ------------------------------------------------------------------ mesh files
def read_off(data: bytes, where: str) -> tuple[np.ndarray, list[list[int]]]:
    """An OFF mesh (``OFF``, counts, vertices, faces as ``k i1 .. ik``; comments after ``#``)
    as vertices and faces; raises MeshError for a file that is not one."""
    words: list[str] = []
    for line in data.decode("ascii", "replace").splitlines():
        words += line.split("#", 1)[0].split()
    try:
        if not words or not words[0].endswith("OFF"):
            raise ValueError("no OFF header")
        nv, nf = int(words[1]), int(words[2])
        at = 4
        verts = np.array([float(x) for x in words[at : at + 3 * nv]], float).reshape(nv, 3)
        at += 3 * nv
        faces = []
        for _ in range(nf):
            k = int(words[at])
            faces.append([int(x) for x in words[at + 1 : at + 1 + k]])
            if len(faces[-1]) != k:
                raise ValueError("cut short")
            at += 1 + k
    except (ValueError, IndexError) as exc:
        raise convex_cells.MeshError(f"{where}: not a whole OFF mesh ({exc})") from None
    return verts, faces


def load_mesh(path, where: str) -> tuple[np.ndarray, list[list[int]]]:
    """A mesh file's vertices and faces: OFF by :func:`read_off` (its polygons kept whole), STL
    and 3MF by trimesh (an STL's vertices, written once per facet, merged where they are one
    point; a 3MF's objects concatenated). Raises SceneError (one line) for a file that is none."""
    from csgcheck.scenes.errors import SceneError

    suffix = os.path.splitext(str(path))[1].lower()
    try:
        with open(path, "rb") as f:
            data = f.read(MAX_MESH_BYTES + 1)
    except OSError as exc:
        raise SceneError(f"cannot read the mesh ({exc.strerror})", where) from None
    if len(data) > MAX_MESH_BYTES:
        raise SceneError(
            f"the file is larger than {MAX_MESH_BYTES} bytes, expected at most "
            f"{MAX_MESH_BYTES >> 20} MiB (openscad_meshes.MAX_MESH_BYTES)",
            where,
        )
    if suffix == ".off":
        try:
            return read_off(data, where)
        except convex_cells.MeshError as exc:
            raise SceneError(str(exc).split(": ", 1)[-1], where) from None
    import io

    import trimesh

    try:
        mesh = trimesh.load(io.BytesIO(data), file_type=suffix[1:], process=True, force="mesh")
    except Exception as exc:  # trimesh raises what its parsers raise: any of them is "not a mesh"
        raise SceneError(
            f"not a {suffix[1:].upper()} mesh trimesh can read ({type(exc).__name__}: "
            f"{str(exc).splitlines()[0] if str(exc) else ''})",
            where,
        ) from None
    verts = np.asarray(getattr(mesh, "vertices", np.zeros((0, 3))), float)
    faces = np.asarray(getattr(mesh, "faces", np.zeros((0, 3))), np.int64)
    if not len(faces):
        raise SceneError(f"no faces in the {suffix[1:].upper()} file, expected a closed mesh", where)
    return verts, faces.tolist()


#: The largest mesh file read: as large as the largest ``.csg`` (``openscad_csg.MAX_MODEL_BYTES``).
MAX_MESH_BYTES = 32 << 20
