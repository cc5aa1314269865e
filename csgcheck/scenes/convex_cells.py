"""A closed polyhedral mesh as a union of convex cells, each the intersection of the
half-spaces of some of its face planes (issue 44): what ``.RT`` holds exactly of any
polyhedral solid, as ``PLANE``s joined by ``*`` within a cell and the cells by ``+``.

The cells are the inside leaves of a binary space partition over the mesh's own face planes
(an autopartition) [1]_: the faces are split recursively by one face's plane; a region that no
face crosses any more lies wholly inside or wholly outside, and which one follows from the
face whose plane bounded it last (behind a face, its normal pointing out, is inside; in front
of it, outside). A region is the intersection of the half-spaces on its path from the root,
so an inside leaf is a convex cell of the solid, and the inside leaves tile it. Three things
keep the cells few:

- coplanar neighbouring triangles are one face plane (:func:`face_planes`), so one split
  takes them all;
- the splitting plane is, of a handful of candidates, the one that cuts fewest faces and
  parts the rest most evenly [1]_ (section 4, "choosing a partitioning plane");
- a region whose remaining faces are each behind every other one's plane (they bound one
  convex piece) is that piece at once, the intersection with all their half-spaces: a convex
  mesh is one cell, whatever its number of faces.

Each cell keeps only the planes it has a face on (the others on its path are redundant),
found from its vertices, which qhull's half-space intersection gives [2]_.

References
----------
.. [1] W. C. Thibault, B. F. Naylor, "Set operations on polyhedra using binary space
   partitioning trees", SIGGRAPH '87, Computer Graphics 21(4), 1987, pp. 153-162
   (doi:10.1145/37401.37421).
.. [2] C. B. Barber, D. P. Dobkin, H. Huhdanpaa, "The Quickhull Algorithm for Convex Hulls",
   ACM Trans. Math. Softw. 22(4), 1996, pp. 469-483; scipy.spatial.HalfspaceIntersection.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

#: A vertex this near a plane (a share of the mesh's extent) lies on it: OpenSCAD writes its
#: meshes' coordinates (OFF, STL) and a polyhedron's points (.csg) to 6 significant digits
#: (src/value.cc:52-65; the OFF and STL exports likewise, measured), so faces that are one
#: plane in OpenSCAD's exact arithmetic come back up to about 5e-7 of a coordinate apart.
COPLANAR = 2e-6
#: Splitting planes tried per region (the best of them is taken, [1]_ section 4).
CANDIDATES = 12
#: The convexity shortcut is tried where (faces x planes) stays under this many products.
CONVEX_CHECK = 4_000_000


class MeshError(ValueError):
    """A mesh that is no closed solid (the message says why, for the caller's one line)."""


@dataclass(frozen=True)
class Cell:
    """One convex cell of the solid.

    Attributes
    ----------
    planes : numpy.ndarray
        ``(k, 4)`` rows ``(a, d)``: the half-space ``a . x + d <= 0``, ``a`` the unit outward
        normal; only the planes the cell has a face on.
    vertices : numpy.ndarray
        ``(m, 3)`` its corners (for its bounds).
    """

    planes: np.ndarray
    vertices: np.ndarray


def closed_triangles(vertices: np.ndarray, faces, what: str = "the mesh") -> np.ndarray:
    """The faces (polygons of vertex indices) as ``(T, 3)`` triangles wound outward, checked to
    bound a solid: every edge walked once each way (an oriented closed surface).

    OpenSCAD 2021.01 renders a polyhedron only so: one face wound against the others, or an
    edge of one face alone, is ``ERROR: The given mesh is not closed!`` and nothing of it is
    drawn (src/cgalutils.cc, ``createNefPolyhedronFromGeometry``: ``P.is_closed()``; measured
    here for a convex cube and a non-convex L prism with one face turned); every face turned
    alike is accepted (CGAL orients the closed polyhedron), so here the orientation is taken
    from the signed volume. A face of more than three vertices is cut into triangles in its own
    plane (ear clipping), as OpenSCAD tessellates one (``PolysetUtils::tessellate_faces``).

    Raises
    ------
    MeshError
        A face of fewer than 3 vertices, an index out of range, an edge not walked once each
        way, or no volume.
    """
    vertices = np.asarray(vertices, float)
    edges: dict[tuple[int, int], int] = {}
    tris: list[tuple[int, int, int]] = []
    for k, face in enumerate(faces):
        f = [int(i) for i in face]
        if len(f) >= 2 and f[0] == f[-1]:
            f = f[:-1]
        if len(f) < 3 or len(set(f)) != len(f):
            raise MeshError(f"{what}: face {k} has {len(set(f))} distinct vertices, expected 3 or more")
        if min(f) < 0 or max(f) >= len(vertices):
            raise MeshError(
                f"{what}: face {k} names vertex {max(f) if max(f) >= 0 else min(f)}, expected 0 to {len(vertices) - 1}"
            )
        for a, b in zip(f, f[1:] + f[:1], strict=True):
            if (a, b) in edges:
                raise MeshError(
                    _not_closed(
                        what,
                        f"edge {a}-{b} is walked twice the same way (faces "
                        f"{edges[a, b]} and {k}: one of them wound against the other)",
                    )
                )
            edges[a, b] = k
        tris += _triangulated(vertices, f)
    for (a, b), k in edges.items():
        if (b, a) not in edges:
            raise MeshError(_not_closed(what, f"edge {a}-{b} of face {k} borders no other face"))
    out = np.array(tris, np.int64).reshape(-1, 3)
    volume = _signed_volume(vertices, out)
    if not abs(volume) > 0.0:
        raise MeshError(f"{what}: its faces enclose no volume, expected a solid")
    return out if volume > 0 else out[:, ::-1].copy()


def _not_closed(what: str, why: str) -> str:
    return (
        f"{what} is not closed: {why}; OpenSCAD 2021.01 refuses such a mesh ('The given mesh is not "
        "closed!', src/cgalutils.cc) and draws nothing of it"
    )


def _signed_volume(vertices: np.ndarray, tris: np.ndarray) -> float:
    p = vertices[tris] - vertices.mean(axis=0)
    return float(np.einsum("ij,ij->", p[:, 0], np.cross(p[:, 1], p[:, 2]))) / 6.0


def _triangulated(vertices: np.ndarray, face: list[int]) -> list[tuple[int, int, int]]:
    """A face's triangles, wound as the face: itself if a triangle, else ear clipping in the
    plane of its Newell normal (a non-convex face, an L-shaped cap, needs it: a fan is wrong)."""
    if len(face) == 3:
        return [(face[0], face[1], face[2])]
    pts = vertices[face]
    normal = np.cross(pts, np.roll(pts, -1, axis=0)).sum(axis=0)
    if not np.linalg.norm(normal) > 0:
        return [(face[0], face[k], face[k + 1]) for k in range(1, len(face) - 1)]
    normal /= np.linalg.norm(normal)
    u = np.cross(normal, [1.0, 0.0, 0.0] if abs(normal[0]) < 0.9 else [0.0, 1.0, 0.0])
    u /= np.linalg.norm(u)
    v = np.cross(normal, u)
    xy = np.column_stack([pts @ u, pts @ v])  # counter-clockwise about the normal
    left = list(range(len(face)))
    out = []
    guard = 0
    while len(left) > 3 and guard < 4 * len(face) ** 2:
        guard += 1
        n = len(left)
        for k in range(n):
            a, b, c = left[k - 1], left[k], left[(k + 1) % n]
            if _cross2(xy[a], xy[b], xy[c]) <= 0:
                continue  # a reflex (or flat) corner is no ear
            if any(_inside2(xy[p], xy[a], xy[b], xy[c]) for p in left if p not in (a, b, c)):
                continue
            out.append((face[a], face[b], face[c]))
            del left[k]
            break
        else:  # no ear (a face that crosses itself): fan the rest
            break
    out += [(face[left[0]], face[left[k]], face[left[k + 1]]) for k in range(1, len(left) - 1)]
    return out


def _cross2(a, b, c) -> float:
    return float((b[0] - a[0]) * (c[1] - a[1]) - (b[1] - a[1]) * (c[0] - a[0]))


def _inside2(p, a, b, c) -> bool:
    return _cross2(a, b, p) >= 0 and _cross2(b, c, p) >= 0 and _cross2(c, a, p) >= 0


def face_planes(vertices: np.ndarray, tris: np.ndarray, tolerance: float) -> tuple[np.ndarray, np.ndarray]:
    """The planes of the mesh's faces and each triangle's: neighbouring triangles (sharing an
    edge) whose vertices lie within ``tolerance`` of one plane are one face. Returns ``(G, 4)``
    planes (unit outward normal, fitted to the face's vertices: Newell's normal of the face's
    triangles, through their area-weighted centroid) and ``(T,)`` the plane of each triangle."""
    p = vertices[tris]
    cross = np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0])
    area2 = np.linalg.norm(cross, axis=1)
    normal = cross / np.where(area2 > 0, area2, 1.0)[:, None]
    parent = np.arange(len(tris))

    def root(i: int) -> int:
        while parent[i] != i:
            parent[i] = parent[parent[i]]
            i = parent[i]
        return i

    owner: dict[tuple[int, int], int] = {}
    for t, (a, b, c) in enumerate(tris.tolist()):
        for e in ((a, b), (b, c), (c, a)):
            owner[e] = t
    for (a, b), t in owner.items():
        u = owner.get((b, a))
        if u is None or u <= t or area2[t] == 0 or area2[u] == 0:
            continue
        if normal[t] @ normal[u] < 0.5:
            continue
        far = vertices[tris[u]] - p[t, 0]
        if np.abs(far @ normal[t]).max() <= tolerance and np.abs((p[t] - p[u, 0]) @ normal[u]).max() <= tolerance:
            parent[root(u)] = root(t)
    roots = np.array([root(i) for i in range(len(tris))])
    groups, plane_of = np.unique(roots, return_inverse=True)
    planes = np.empty((len(groups), 4))
    for g in range(len(groups)):
        members = np.flatnonzero(plane_of == g)
        n = cross[members].sum(axis=0)
        length = np.linalg.norm(n)
        n = n / length if length > 0 else normal[members[0]]
        centre = (p[members].mean(axis=1) * area2[members, None]).sum(axis=0) / max(area2[members].sum(), 1e-300)
        planes[g] = (*n, -float(n @ centre))
    return planes, plane_of


def convex_cells(vertices: np.ndarray, tris: np.ndarray, what: str = "the mesh") -> list[Cell]:
    """The closed mesh (``tris`` wound outward, :func:`closed_triangles`) as convex cells whose
    union is the solid (see the module docstring). Raises MeshError where a cell reaches the
    box around the mesh (the mesh is not closed after all, or crosses itself)."""
    vertices = np.asarray(vertices, float)
    lo, hi = vertices.min(axis=0), vertices.max(axis=0)
    extent = float(np.max(hi - lo)) or 1.0
    eps = COPLANAR * extent
    planes, plane_of = face_planes(vertices, tris, eps)
    keep = (
        np.linalg.norm(
            np.cross(vertices[tris[:, 1]] - vertices[tris[:, 0]], vertices[tris[:, 2]] - vertices[tris[:, 0]]), axis=1
        )
        > 0
    )
    box = _box_rows(lo - 0.25 * extent, hi + 0.25 * extent)
    cells: list[Cell] = []
    todo: list[tuple[np.ndarray, np.ndarray, list[np.ndarray]]] = [(vertices[tris[keep]], plane_of[keep], [])]
    rng = np.random.default_rng(0)  # the candidates' draw, fixed: one mesh, one set of cells
    while todo:
        tri, ids, path = todo.pop()
        uniq = np.unique(ids)
        if len(uniq) * len(tri) <= CONVEX_CHECK:
            d = tri.reshape(-1, 3) @ planes[uniq, :3].T + planes[uniq, 3]
            if d.max() <= eps:  # every face behind every other's plane: one convex piece
                _emit(cells, path + [planes[uniq]], box, eps, what)
                continue
        picks = uniq if len(uniq) <= CANDIDATES else rng.choice(uniq, CANDIDATES, replace=False)
        best = None
        for c in picks:
            d = tri @ planes[c, :3] + planes[c, 3]
            on = (np.abs(d) <= eps).all(axis=1) | (ids == c)
            front = ~on & (d >= -eps).all(axis=1)
            back = ~on & (d <= eps).all(axis=1)
            span = ~(on | front | back)
            score = 4 * int(span.sum()) + abs(int(front.sum()) - int(back.sum()))
            if best is None or score < best[0]:
                best = (score, c, d, front, back, span)
        _, c, d, front, back, span = best
        f_tri, f_ids, b_tri, b_ids = [tri[front]], [ids[front]], [tri[back]], [ids[back]]
        for k in np.flatnonzero(span):
            fr, bk = _split(tri[k], d[k], eps)
            f_tri.append(fr)
            f_ids.append(np.full(len(fr), ids[k]))
            b_tri.append(bk)
            b_ids.append(np.full(len(bk), ids[k]))
        row = planes[c][None, :]
        f_tri, b_tri = np.concatenate(f_tri), np.concatenate(b_tri)
        if len(b_tri):
            todo.append((b_tri, np.concatenate(b_ids), path + [row]))
        else:  # behind the splitting face, and no face beyond: inside
            _emit(cells, path + [row], box, eps, what)
        if len(f_tri):  # in front of it with no face left is outside: nothing
            todo.append((f_tri, np.concatenate(f_ids), path + [-row]))
    return cells


def _box_rows(lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    eye = np.eye(3)
    return np.concatenate([np.column_stack([eye, -hi]), np.column_stack([-eye, lo])])


def _split(tri: np.ndarray, d: np.ndarray, eps: float) -> tuple[np.ndarray, np.ndarray]:
    """A triangle (``(3, 3)``, its vertices' signed distances ``d``) cut by the plane: its
    triangles in front and behind (a vertex within ``eps`` lies on the plane, on both sides)."""
    front, back = [], []
    for k in range(3):
        a, b, da, db = tri[k], tri[(k + 1) % 3], d[k], d[(k + 1) % 3]
        if da >= -eps:
            front.append(a)
        if da <= eps:
            back.append(a)
        if (da > eps and db < -eps) or (da < -eps and db > eps):
            x = a + (b - a) * (da / (da - db))
            front.append(x)
            back.append(x)
    return _fan(front), _fan(back)


def _fan(poly: list[np.ndarray]) -> np.ndarray:
    if len(poly) < 3:
        return np.zeros((0, 3, 3))
    return np.array([(poly[0], poly[k], poly[k + 1]) for k in range(1, len(poly) - 1)])


def _emit(cells: list[Cell], path: list[np.ndarray], box: np.ndarray, eps: float, what: str) -> None:
    """The cell of the half-spaces ``path`` (rows) added to ``cells`` with its own planes only;
    nothing where it has no interior (a sliver thinner than ``eps``)."""
    from scipy.optimize import linprog
    from scipy.spatial import HalfspaceIntersection, QhullError

    rows = np.concatenate(path + [box])
    rows = rows / np.linalg.norm(rows[:, :3], axis=1)[:, None]
    res = linprog(
        c=[0.0, 0.0, 0.0, -1.0],
        A_ub=np.column_stack([rows[:, :3], np.ones(len(rows))]),
        b_ub=-rows[:, 3],
        bounds=[(None, None)] * 3 + [(0.0, None)],
        method="highs",
    )
    if res.status != 0 or res.x[3] <= eps:
        return
    centre = np.asarray(res.x[:3])
    try:
        verts = HalfspaceIntersection(rows, centre).intersections
    except QhullError:
        return
    dist = np.abs(verts @ rows[:, :3].T + rows[:, 3])
    face = (dist <= eps).sum(axis=0) >= 3
    if face[len(rows) - len(box) :].any():
        raise MeshError(
            f"{what}: a part of its inside reaches beyond its faces (a mesh that is not closed or "
            "that crosses itself), expected a closed solid"
        )
    own = rows[: len(rows) - len(box)][face[: len(rows) - len(box)]]
    own = np.unique(np.round(own, 15), axis=0)
    cells.append(Cell(own, verts))
