"""CSG subtrees that are convex polyhedra: an intersection (``*`` only) of PLANE and GROUND
leaves whose intersection is bounded, found in a scene's forest and written as that exact
polyhedron, its vertices and faces computed from the half-spaces, instead of one finite
slab per half-space (``csgcheck import --reading meshed`` writes every OpenSCAD sphere and
cylinder so: hundreds of PLANEs joined by ``*``; docs/translators.md, "Convex polyhedra of
PLANEs").

A subtree qualifies when every leaf is a PLANE or the GROUND and every operator ``*``; the
largest such subtree is taken, and only if its intersection is bounded (a frustum's cone
``*`` its cutting PLANE is not PLANE-only, and ``*`` of a few PLANEs that leave a direction
open is unbounded: both keep their slabs). An intersection with no interior is the empty
solid (:attr:`PlanePolyhedron.empty`).

The vertices come from polar duality: about a point ``c`` strictly inside, the half-space
``a . x + d <= 0`` (``|a| = 1``) is the point ``a / h`` of the dual, ``h = -(a . c + d)``
its distance from ``c``; the polyhedron's faces are the dual points' convex hull's vertices,
its vertices the hull's facets [1]_ [2]_. ``c`` is the Chebyshev centre, the point farthest
inside every plane, a linear programme [3]_. Each vertex is then solved in float64 from
every plane through it (least squares), so it lies on them to rounding, and each face's
vertices are ordered by walking the hull's facets around its dual point: the order is the
hull's combinatorics, never an angle sort that close vertices could swap.

References
----------
.. [1] G. M. Ziegler, *Lectures on Polytopes*, Springer GTM 152, 1995, section 2.3 (polarity:
   the face lattice of the polar is the original's turned upside down).
.. [2] C. B. Barber, D. P. Dobkin, H. Huhdanpaa, "The Quickhull Algorithm for Convex Hulls",
   ACM Trans. Math. Softw. 22(4), 1996, pp. 469-483 (doi:10.1145/235815.235821); qhull's
   ``qhalf`` is this duality, and scipy.spatial.HalfspaceIntersection wraps it.
.. [3] S. Boyd, L. Vandenberghe, *Convex Optimization*, Cambridge University Press, 2004,
   section 8.5.1 (the Chebyshev centre of a polyhedron as a linear programme).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from csgcheck.scenes import Scene, csg
from csgcheck.scenes.model import Ground, Plane

#: A set of unit normals leaves no direction open (the intersection is bounded) when the
#: origin lies this far inside their convex hull: nearer, the polyhedron may reach out
#: about the inverse of it times its inradius, and it keeps its slabs.
BOUNDED_MARGIN = 1e-6
#: An intersection whose Chebyshev radius is at most this share of its planes' distances
#: from their least-squares point has no interior: the empty solid. The radius is measured
#: in float64 at the solver's point, which HiGHS' feasibility tolerance (1e-7 of the
#: problem's scale) may put off the centre: a solid thinner than that may read as empty.
EMPTY_RADIUS = 1e-9
#: Two neighbouring vertices nearer than this share of the polyhedron's size (its reach
#: from the Chebyshev centre) are one (:func:`_vertex_groups`): rounding splits a vertex of
#: four planes by about 1e-15 of it, and the shortest edge of an OpenSCAD sphere of 200
#: fragments is 5e-4 of its radius.
MERGE = 1e-10


@dataclass(frozen=True, eq=False)
class PlanePolyhedron:
    """A PLANE-only ``*`` subtree as its convex polyhedron.

    Attributes
    ----------
    root : csg.Node
        The subtree's root (its leaves are the half-spaces).
    planes : tuple of int
        Every leaf's primitive index, left to right.
    vertices : numpy.ndarray
        ``(V, 3)`` float64; no rows for an empty intersection.
    faces : tuple of tuple of int
        Each face's vertex indices, counter-clockwise seen from outside (a convex polygon
        in one plane).
    face_plane : numpy.ndarray
        ``(F,)`` the primitive index of the PLANE (or GROUND) each face lies in. A plane
        that touches the polyhedron in an edge, a vertex or not at all holds no face.
    subtracted : bool
        Whether it is a subtrahend an odd number of times (the right operand of ``-``):
        then its surface is seen where rays leave it, else where they enter it.
    """

    root: csg.Node
    planes: tuple[int, ...]
    vertices: np.ndarray
    faces: tuple[tuple[int, ...], ...]
    face_plane: np.ndarray
    subtracted: bool = False

    @property
    def empty(self) -> bool:
        """Whether the half-spaces have no interior in common (nothing is written)."""
        return len(self.vertices) == 0

    @property
    def name(self) -> str:
        return self.root.name

    def triangles(self) -> tuple[np.ndarray, np.ndarray]:
        """Every face fanned from its first vertex: ``(T, 3)`` vertex indices (counter-
        clockwise seen from outside) and the ``(T,)`` primitive index of each."""
        tris = [(f[0], f[k], f[k + 1]) for f in self.faces for k in range(1, len(f) - 1)]
        owner = [p for f, p in zip(self.faces, self.face_plane, strict=True) for _ in range(len(f) - 2)]
        return np.array(tris, np.int64).reshape(-1, 3), np.array(owner, np.int64)


def half_spaces(scene: Scene, indices) -> np.ndarray:
    """The ``(k, 4)`` rows ``(a, d)`` of the primitives ``indices`` (PLANEs or the GROUND):
    the half-space ``a . x + d <= 0``, ``a`` the unit outward normal."""
    out = np.empty((len(indices), 4))
    for row, i in enumerate(indices):
        p = scene.primitives[i]
        out[row] = (0.0, 0.0, 1.0, 0.0) if isinstance(p, Ground) else (*p.normal, p.offset)
    return out


def _is_half_space(scene: Scene, leaf: csg.Leaf) -> bool:
    return isinstance(scene.primitives[leaf.index], (Ground, Plane))


def candidates(scene: Scene, tree: csg.Tree) -> list[tuple[csg.Node, bool]]:
    """The largest subtrees of ``tree`` whose operators are all ``*`` and whose leaves are
    all PLANEs or the GROUND (a lone leaf is no candidate: one half-space is unbounded),
    each with whether it is subtracted an odd number of times (:attr:`PlanePolyhedron.subtracted`)."""
    only: dict[int, bool] = {}
    for n in csg.postorder(tree):
        if isinstance(n, csg.Leaf):
            only[id(n)] = _is_half_space(scene, n)
        else:
            only[id(n)] = n.op == "*" and only[id(n.left)] and only[id(n.right)]
    out = []
    todo: list[tuple[csg.Tree, bool]] = [(tree, False)]
    while todo:
        n, negative = todo.pop()
        if isinstance(n, csg.Leaf):
            continue
        if only[id(n)]:
            out.append((n, negative))
            continue
        todo += [(n.right, negative != (n.op == "-")), (n.left, negative)]
    return out


def find(scene: Scene, trees: tuple[csg.Tree, ...] | None = None) -> dict[csg.Node, PlanePolyhedron]:
    """Every bounded PLANE-only ``*`` subtree of the scene's forest (or of ``trees``) as its
    polyhedron, by its root node; unbounded ones (and any the hull cannot take) are not
    listed and keep their slabs."""
    out: dict[csg.Node, PlanePolyhedron] = {}
    for tree in csg.forest(scene) if trees is None else trees:
        for root, negative in candidates(scene, tree):
            planes = tuple(leaf.index for leaf in csg.leaves(root))
            solved = convex_polyhedron(half_spaces(scene, planes))
            if solved is None:
                continue
            vertices, faces, face_row = solved
            face_plane = np.array([planes[r] for r in face_row], np.int64)
            out[root] = PlanePolyhedron(root, planes, vertices, faces, face_plane, negative)
    return out


def polyhedron_planes(polys) -> set[int]:
    """The primitive indices of every half-space that is part of one of ``polys``."""
    return {i for poly in polys for i in poly.planes}


def bounded(normals: np.ndarray) -> bool:
    """Whether half-spaces of these ``(k, 3)`` unit outward normals have a bounded
    intersection: no direction ``v`` with ``a . v <= 0`` for every normal, i.e. the origin
    strictly inside the normals' convex hull (Gordan's alternative), by
    :data:`BOUNDED_MARGIN`."""
    from scipy.spatial import ConvexHull, QhullError

    if len(normals) < 4:
        return False
    try:
        hull = ConvexHull(normals)
    except (QhullError, ValueError):  # the normals lie in a plane: a prism, open along it
        return False
    return bool(np.all(hull.equations[:, 3] < -BOUNDED_MARGIN))


def chebyshev_centre(rows: np.ndarray) -> tuple[np.ndarray, float] | None:
    """The point farthest inside every half-space of ``rows`` (``(k, 4)``, unit normals) and
    its distance from the nearest plane [3]_; None for an empty intersection (ValueError
    where the solver gives no answer). Solved about
    the least-squares point of the planes and in units of their distances from it, so the
    solver's tolerance is relative to the polyhedron, not to its coordinates. The
    intersection must be bounded (:func:`bounded`)."""
    from scipy.optimize import linprog

    a, d = rows[:, :3], rows[:, 3]
    centre = np.linalg.lstsq(a, -d, rcond=None)[0]
    h = -(a @ centre + d)
    scale = float(np.abs(h).max()) or 1.0
    res = linprog(
        c=[0.0, 0.0, 0.0, -1.0],
        A_ub=np.column_stack([a, np.ones(len(a))]),
        b_ub=h / scale,
        bounds=[(None, None)] * 3 + [(0.0, None)],
        method="highs",
    )
    if res.status == 2:  # infeasible: the half-spaces share no point
        return None
    if res.status != 0:
        raise ValueError(f"the Chebyshev centre of {len(a)} half-spaces: linprog status {res.status} ({res.message})")
    point = centre + scale * np.asarray(res.x[:3])
    radius = float((-(a @ point + d)).min())
    return (point, radius) if radius > EMPTY_RADIUS * scale else None


def convex_polyhedron(
    rows: np.ndarray,
) -> tuple[np.ndarray, tuple[tuple[int, ...], ...], tuple[int, ...]] | None:
    """The intersection of the half-spaces ``rows`` (``(k, 4)``: ``a . x + d <= 0``, ``a``
    unit) as its vertices ``(V, 3)``, faces (vertex indices counter-clockwise seen from
    outside) and the row of each face; no vertices and no faces when it has no interior;
    None when it is unbounded or qhull cannot take it.

    Notes
    -----
    The dual points ``a_i / h_i`` about the Chebyshev centre ``c`` (``h_i`` the distance of
    plane i from it) have a convex hull whose vertices are the planes holding a face and
    whose facets are the polyhedron's vertices [1]_; a vertex where four or more planes meet (every
    ring vertex of an OpenSCAD sphere, a cone's apex) is several of qhull's triangles, a
    rounding apart, and one vertex here (:func:`_vertex_groups`). A vertex ``v`` on planes ``S``
    solves ``a_S (v - c) = h_S`` by least squares (the pseudo-inverse, stacked by ``|S|``).
    """
    from scipy.spatial import ConvexHull, QhullError

    rows = np.asarray(rows, float)
    if rows.ndim != 2 or rows.shape[1] != 4:
        raise ValueError(f"half-spaces of shape {rows.shape}, expected (k, 4)")
    if not bounded(rows[:, :3]):
        return None
    try:
        found = chebyshev_centre(rows)
    except ValueError:  # the solver gave up: leave it to the slabs
        return None
    if found is None:
        return np.zeros((0, 3)), (), ()
    centre, _ = found
    a = rows[:, :3]
    h = -(a @ centre + rows[:, 3])
    try:
        hull = ConvexHull(a / h[:, None])
    except (QhullError, ValueError):
        return None
    simplices = hull.simplices.copy()
    # orient every dual triangle counter-clockwise seen from outside the dual hull
    p = hull.points[simplices]
    normal = np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0])
    flip = np.einsum("ij,ij->i", normal, hull.equations[:, :3]) < 0
    simplices[flip] = simplices[flip][:, ::-1]
    neighbours = hull.neighbors.copy()
    neighbours[flip] = neighbours[flip][:, ::-1]
    vertex_of = _vertex_groups(a, h, simplices, neighbours)
    members: list[set[int]] = [set() for _ in range(int(vertex_of.max()) + 1)]
    tris, across, vertex_of = simplices.tolist(), neighbours.tolist(), vertex_of.tolist()
    for t, v in enumerate(vertex_of):
        members[v].update(tris[t])
    vertices = _solve_vertices(a, h, members) + centre
    # each face: the triangles around its dual point, walked counter-clockwise
    around: dict[int, int] = {}
    for t, tri in enumerate(tris):
        for i in tri:
            around.setdefault(i, t)
    faces, face_rows = [], []
    for i, start in sorted(around.items()):
        cycle, t = [], start
        for _ in range(len(tris)):
            cycle.append(vertex_of[t])
            # the triangle (i, b, c) is followed, counter-clockwise about i, by the one
            # across its edge (i, c): the neighbour opposite b
            t = across[t][(tris[t].index(i) + 1) % 3]
            if t == start:
                break
        ring = [v for k, v in enumerate(cycle) if v != cycle[k - 1]]
        if len(ring) >= 3:
            faces.append(tuple(ring))
            face_rows.append(i)
    if not _closed(faces):  # vertices merged across a face: leave it to the slabs
        return None
    faces = _outward(vertices, faces)
    return vertices, tuple(faces), tuple(face_rows)


def _closed(faces: list[tuple[int, ...]]) -> bool:
    """Whether the faces are a closed surface oriented one way: each vertex at most once in a
    face, and every edge walked once in each direction."""
    edges = [(f[k - 1], f[k]) for f in faces for k in range(len(f))]
    if any(len(set(f)) != len(f) for f in faces) or len(set(edges)) != len(edges):
        return False
    return set(edges) == {(b, a) for a, b in edges}


def _vertex_groups(a: np.ndarray, h: np.ndarray, simplices: np.ndarray, neighbours: np.ndarray) -> np.ndarray:
    """Which polyhedron vertex each dual triangle is: neighbouring triangles whose
    vertices (each solved from its three planes) lie within :data:`MERGE` of the
    polyhedron's size of each other are one vertex (qhull splits a vertex of four or
    more planes into triangles a rounding apart, an OpenSCAD cone's apex into dozens)."""
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components

    own = np.einsum("tij,tj->ti", np.linalg.pinv(a[simplices]), h[simplices])
    size = float(np.abs(own).max()) or 1.0
    t = np.repeat(np.arange(len(simplices)), 3)
    u = neighbours.reshape(-1)
    close = np.linalg.norm(own[t] - own[u], axis=1) <= MERGE * size
    graph = coo_matrix((np.ones(int(close.sum())), (t[close], u[close])), shape=(len(simplices),) * 2)
    return connected_components(graph, directed=False)[1]


def _solve_vertices(a: np.ndarray, h: np.ndarray, members: list[set[int]]) -> np.ndarray:
    """Each vertex ``u`` (relative to the centre) from its planes: ``a_S u = h_S`` by least
    squares, the vertices of one plane count stacked into one pseudo-inverse."""
    out = np.empty((len(members), 3))
    by_count: dict[int, list[int]] = {}
    for v, s in enumerate(members):
        by_count.setdefault(len(s), []).append(v)
    for count, vs in by_count.items():
        idx = np.array([sorted(members[v]) for v in vs], np.int64).reshape(len(vs), count)
        out[vs] = np.einsum("vij,vj->vi", np.linalg.pinv(a[idx]), h[idx])
    return out


def _outward(vertices: np.ndarray, faces: list[tuple[int, ...]]) -> list[tuple[int, ...]]:
    """The faces as walked, or all reversed where that walk turned them inward (one rule
    orients every face alike: the signed volume of their fans decides for all at once)."""
    fan = np.array([(f[0], f[k], f[k + 1]) for f in faces for k in range(1, len(f) - 1)], np.int64)
    p = vertices[fan] - vertices.mean(axis=0)
    volume = float(np.einsum("ij,ij->", p[:, 0], np.cross(p[:, 1], p[:, 2])))
    return faces if volume > 0 else [tuple(reversed(f)) for f in faces]


def seen_faces(poly: PlanePolyhedron, scene: Scene, eye, directions: np.ndarray, chunk: int = 1 << 22) -> np.ndarray:
    """Per ray ``eye + t d`` (``directions`` ``(m, 3)``), the primitive index of the face of
    ``poly`` it sees: where it enters the polyhedron (the entering plane met last), or for a
    subtracted one where it leaves it (the leaving plane met first). A convex polyhedron
    is entered and left once, so the face a picture shows of it follows from the ray alone."""
    rows = half_spaces(scene, sorted(set(poly.face_plane.tolist())))
    index = np.array(sorted(set(poly.face_plane.tolist())), np.int64)
    a, d = rows[:, :3], rows[:, 3]
    s0 = a @ np.asarray(eye, float) + d
    out = np.empty(len(directions), np.int64)
    step = max(1, chunk // max(len(a), 1))
    for lo in range(0, len(directions), step):
        sd = directions[lo : lo + step] @ a.T
        with np.errstate(divide="ignore", invalid="ignore"):
            t = -s0 / sd
        if poly.subtracted:
            best = np.argmin(np.where(sd > 0, t, np.inf), axis=1)
        else:
            best = np.argmax(np.where(sd < 0, t, -np.inf), axis=1)
        out[lo : lo + step] = index[best]
    return out
