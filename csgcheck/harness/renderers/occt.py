"""OpenCASCADE as a renderer: the scene as an exact B-rep (``csgcheck.translators.brep``), one ray
per pixel centre cast by OpenCASCADE's ``IntCurvesFace_ShapeIntersector``, and the thesis's
shading (thesis.md §1 and §3; ``reference_renderer/kernels/shade.cl``, ``render.cl``,
``reflect.cl``) computed in numpy from that exact geometry: ambient, Lambert diffuse per
lamp with shadow feelers cast by OpenCASCADE the same way, the specular term (cut at
N.H <= 0.6 or plain Blinn, as the request asks), CHECKER tiles, lamps drawn as spheres (an
OpenCASCADE sphere each) and mirror reflection to RDEPTH with LOCLWGT, REFLWGT, MINWGT and
MAXWGT. The reference is the specification; nothing here calls it.

Its limits, with their sources, live in :mod:`.occt_limits`.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from csgcheck.harness.renderers import occt_limits
from csgcheck.harness.renderers.interface import LAMP, RenderOutput, attempt
from csgcheck.harness.renderers.model import FULL
from csgcheck.scenes import Camera, Scene, transform
from csgcheck.scenes.geometry import scene_extent
from csgcheck.scenes.model import Polygon
from csgcheck.scenes.request import RenderRequest, Specular, Term
from csgcheck.translators import brep

#: The thesis's specular cut (thesis.md §3: ``index > 0.6``).
SPECULAR_CUT = 0.6
#: Rounding-error bound of a hit point in ulps of its coordinates (shade.cl ``OFFSET_ULPS``
#: and ``CHECKER_ULPS``, the reference's own): secondary rays start this far off the
#: surface, a checker's boundary takes the + side within the smaller one.
OFFSET_ULPS = 64.0
CHECKER_ULPS = 4.0
EPS = float(np.finfo(np.float64).eps)


def version() -> str:
    """``OpenCASCADE 8.0.1 (cadquery-ocp-novtk 8.0.1.1.0)`` or what to install."""
    return brep.version()


# ------------------------------------------------------------------------ ray casting
class Caster:
    """Nearest hits of rays with a shape's faces, each face by its own
    ``IntCurvesFace_Intersector`` (exact: planes and quadrics are intersected analytically,
    IntCurvesFace_Intersector.cxx:142-146), with each face's outward normal from its surface
    and orientation.

    OpenCASCADE's own ``IntCurvesFace_ShapeIntersector::PerformNearest`` tries every face
    for every ray (IntCurvesFace_ShapeIntersector.cxx:58-110): linear in the faces, 5 ms a
    ray on the 612 faces of flake_chain. Here a numpy slab test of every ray against every
    face's box (``BRepBndLib``) picks the faces a ray can meet, and they are tried nearest
    box first until the next box starts beyond the nearest hit: the same hit (the least
    parameter over the faces), a few faces a ray.

    The shape lies in OpenCASCADE's frame (``brep.Frame``); rays, distances and planes are
    given and returned in scene units, mapped here."""

    #: Most ray-face pairs per numpy slab test (a few arrays of 8 bytes each: tens of MB).
    PAIRS = 1 << 19

    def __init__(self, shape, labels: brep.FaceLabels, frame: brep.Frame):
        from OCP.Bnd import Bnd_Box
        from OCP.BRepBndLib import BRepBndLib
        from OCP.IntCurvesFace import IntCurvesFace_Intersector

        self.labels = labels
        self.frame = frame
        self.inters, lo, hi = [], [], []
        for k in range(len(labels)):
            face = labels.face(k)
            self.inters.append(IntCurvesFace_Intersector(face, occt_limits.CLASSIFY_TOLERANCE))
            box = Bnd_Box()
            BRepBndLib.Add_s(face, box, False)
            a, b = box.CornerMin(), box.CornerMax()
            lo.append((a.X(), a.Y(), a.Z()))
            hi.append((b.X(), b.Y(), b.Z()))
        self.empty = not self.inters
        self.lo = np.array(lo, float).reshape(-1, 3)
        self.hi = np.array(hi, float).reshape(-1, 3)
        self._faces: dict[int, tuple] = {}
        self.calls = 0

    def _slabs(self, o: np.ndarray, d: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Entry and exit parameters ``(rays, faces)`` of rays ``o + t d`` (frame units)
        through every face's box (entry > exit: missed)."""
        with np.errstate(divide="ignore", invalid="ignore"):
            inv = 1.0 / d
            ta = (self.lo[None, :, :] - o[:, None, :]) * inv[:, None, :]
            tb = (self.hi[None, :, :] - o[:, None, :]) * inv[:, None, :]
        inside = (o[:, None, :] >= self.lo[None]) & (o[:, None, :] <= self.hi[None])
        flat = (d == 0)[:, None, :]
        t0 = np.where(flat, np.where(inside, -np.inf, np.inf), np.minimum(ta, tb)).max(axis=2)
        t1 = np.where(flat, np.where(inside, np.inf, -np.inf), np.maximum(ta, tb)).min(axis=2)
        return t0, t1

    def nearest(self, o: np.ndarray, d: np.ndarray, t_min: float, t_max=None, any_hit: bool = False):
        """Per ray: distance (inf for none), face index in :attr:`labels` (-1), parameters
        ``(u, v)`` on it, of the nearest hit at ``t_min < t < t_max`` (scene units); with
        ``any_hit`` the first found, not the nearest."""
        from OCP.gp import gp_Dir, gp_Lin, gp_Pnt

        n = len(d)
        t = np.full(n, np.inf)
        face = np.full(n, -1, np.int64)
        uv = np.zeros((n, 2))
        if self.empty or not n:
            return t, face, uv
        scale = self.frame.scale
        far = np.full(n, np.inf) if t_max is None else np.asarray(t_max, float) * scale
        local, lmin = self.frame.to_local(o), t_min * scale
        chunk = max(1, self.PAIRS // len(self.inters))
        for c0 in range(0, n, chunk):
            rows = slice(c0, min(c0 + chunk, n))
            t0, t1 = self._slabs(local[rows], d[rows])
            meet = (t0 <= t1) & (t1 >= lmin) & (t0 <= far[rows, None])
            hit_rows = np.flatnonzero(meet.any(axis=1))
            if not len(hit_rows):
                continue
            # each ray's candidate faces nearest box first, sorted for the whole chunk at
            # once (a sort and two index lists per ray in numpy were 2 s of a 7 s render)
            key = np.where(meet[hit_rows], t0[hit_rows], np.inf)
            order = np.argsort(key, axis=1, kind="stable")
            counts = meet[hit_rows].sum(axis=1).tolist()
            width = max(counts)
            entries = np.take_along_axis(key, order[:, :width], axis=1).tolist()
            faces = order[:, :width].tolist()
            starts, dirs = local[rows][hit_rows].tolist(), d[rows][hit_rows].tolist()
            for i, r in enumerate(hit_rows.tolist()):
                k = c0 + r
                best, top = -1, float(far[k]) if np.isfinite(far[k]) else 1e300
                line = gp_Lin(gp_Pnt(*starts[i]), gp_Dir(*dirs[i]))
                for j in range(counts[i]):
                    if entries[i][j] > top:
                        break
                    f = faces[i][j]
                    it = self.inters[f]
                    self.calls += 1
                    it.Perform(line, lmin, top)
                    if not it.IsDone():
                        raise brep.BrepError("IntCurvesFace_Intersector::Perform failed (not done)")
                    for q in range(1, it.NbPnt() + 1):
                        w = it.WParameter(q)
                        if w < top:
                            top, best = w, f
                            uv[k] = it.UParameter(q), it.VParameter(q)
                    if any_hit and best >= 0:
                        break
                if best >= 0:
                    t[k], face[k] = top / scale, best
        return t, face, uv

    def blocked(self, o: np.ndarray, d: np.ndarray, t_min: float, t_max: np.ndarray) -> np.ndarray:
        """Per ray: whether any face lies at ``t_min < t < t_max``."""
        t, _, _ = self.nearest(o, d, t_min, t_max, any_hit=True)
        return np.isfinite(t) & (t < t_max)

    def normal(self, k: int, uv: tuple[float, float]) -> np.ndarray:
        """The outward normal of face ``k`` at ``(u, v)``: ``dS/du x dS/dv`` of its surface,
        turned where the face is REVERSED in the shape; a plane's once per face; at a
        degenerate point (a sphere's pole, a cone's apex) from a point beside it."""
        from OCP.gp import gp_Pnt, gp_Vec

        surf, sign, plane, mid = self._face(k)
        if plane is not None:
            return plane
        u, v = uv
        for step in (0.0, 1e-9, 1e-6):
            p, du, dv = gp_Pnt(), gp_Vec(), gp_Vec()
            uu, vv = u + step * (mid[0] - u), v + step * (mid[1] - v)
            surf.D1(uu, vv, p, du, dv)
            c = np.array(
                [
                    du.Y() * dv.Z() - du.Z() * dv.Y(),
                    du.Z() * dv.X() - du.X() * dv.Z(),
                    du.X() * dv.Y() - du.Y() * dv.X(),
                ]
            )
            norm = float(np.linalg.norm(c))
            if norm > 1e-12 * max(du.Magnitude() * dv.Magnitude(), 1e-300):
                return sign * c / norm
        return np.zeros(3)

    def plane_of(self, k: int) -> tuple[np.ndarray, float] | None:
        """``(n, offset)`` with ``n . p + offset = 0`` (scene coordinates) on face ``k`` if it
        is planar."""
        surf, sign, plane, _ = self._face(k)
        if plane is None:
            return None
        loc = surf.Plane().Location()
        return plane, -float(plane @ self.frame.to_scene([loc.X(), loc.Y(), loc.Z()]))

    def _face(self, k: int):
        if k not in self._faces:
            from OCP.BRepAdaptor import BRepAdaptor_Surface
            from OCP.BRepTools import BRepTools
            from OCP.GeomAbs import GeomAbs_Plane
            from OCP.TopAbs import TopAbs_REVERSED
            from OCP.TopoDS import TopoDS

            face = TopoDS.Face(self.labels.face(k))
            surf = BRepAdaptor_Surface(face)
            sign = -1.0 if face.Orientation() == TopAbs_REVERSED else 1.0
            u0, u1, v0, v1 = BRepTools.UVBounds_s(face)
            mid = ((u0 + u1) / 2, (v0 + v1) / 2)
            self._faces[k] = (surf, sign, None, mid)
            if surf.GetType() == GeomAbs_Plane:
                self._faces[k] = (surf, sign, self.normal(k, mid), mid)
        return self._faces[k]


def lamp_shape(scene: Scene):
    """The lamps as OpenCASCADE spheres in one compound and the lamp index of each face
    (``scene`` in OpenCASCADE's frame)."""
    from OCP.BRepPrimAPI import BRepPrimAPI_MakeSphere

    parts = []
    for k, lp in enumerate(scene.lamps):
        s = BRepPrimAPI_MakeSphere(brep._pnt(lp.loc), float(lp.radius)).Shape()
        parts.append((s, [(f, (LAMP, k)) for f in brep.faces_of(s)]))
    shape, labelled = brep._compound(parts)
    return shape, brep._labels(shape, labelled)


# --------------------------------------------------------------------------- shading
@dataclass
class Trace:
    """The AOVs and colour of one render (arrays over the image's pixels, flattened)."""

    colour: np.ndarray
    ids: np.ndarray
    surface: np.ndarray
    depth: np.ndarray
    normal: np.ndarray
    rays: int
    shadow_rays: int


class Shader:
    """The thesis's ray tree over a :class:`Caster` of the scene and one of its lamps."""

    def __init__(self, scene: Scene, model: brep.Brep, request: RenderRequest):
        self.scene = scene
        self.frame = model.frame
        self.local_scene = model.frame.scene_in(scene)
        self.shape = model.local.shape
        self.solids = list(model.local.solids.values())
        self.caster = Caster(model.local.shape, model.local.face_labels, model.frame)
        self.lamps_drawn = bool(scene.lamps) and Term.LAMPS not in request.terms_off
        if self.lamps_drawn:
            self.lamp_caster = Caster(*lamp_shape(self.local_scene), model.frame)
        self.shadows = Term.SHADOWS not in request.terms_off
        self.ambient = Term.AMBIENT not in request.terms_off
        self.cut = SPECULAR_CUT if request.specular is Specular.THESIS else 0.0
        size = scene_extent(scene)[0]
        self.offset_abs = 4.0 * EPS * size  # program.py OFFSET_ABS (fp64)
        #: distance along a secondary ray within which OpenCASCADE's hits are its own origin's
        self.self_hit = occt_limits.self_hit_distance(scene)
        labels = model.local.face_labels.labels
        self.prim = np.array([lab[0] for lab in labels], np.int64)
        self.surf = np.array([lab[1] for lab in labels], np.int64)
        self.polygon = np.array([isinstance(scene.primitives[p], Polygon) for p in self.prim], bool)
        self._materials()
        self.lamp_clear = [self._lamp_clear(k) for k in range(len(scene.lamps))]
        self.lamp_inside = [not clear and self._lamp_inside(k) for k, clear in enumerate(self.lamp_clear)]

    def _materials(self) -> None:
        sc = self.scene
        mats = [sc.material(p.matl) for p in sc.primitives]
        self.amb = np.array([m.ambrfl for m in mats], float).reshape(-1, 3)
        self.dif = np.array([m.difrfl for m in mats], float).reshape(-1, 3)
        self.spc = np.array([m.spcrfl for m in mats], float).reshape(-1, 3)
        self.gloss = np.array([m.gloss for m in mats], float)
        self.checker = np.array([m.check is not None for m in mats], bool)
        self.tile = np.array([m.check.tile if m.check else 1.0 for m in mats], float)
        self.tile1 = np.array([m.check.tile1 if m.check else (1, 1, 1) for m in mats], float).reshape(-1, 3)
        self.tile2 = np.array([m.check.tile2 if m.check else (1, 1, 1) for m in mats], float).reshape(-1, 3)
        self.lamp_loc = np.array([lp.loc for lp in sc.lamps], float).reshape(-1, 3)
        self.lamp_r = np.array([lp.radius for lp in sc.lamps], float)
        self.lamp_i = np.array([lp.intens for lp in sc.lamps], float).reshape(-1, 3)

    def _lamp_clear(self, k: int) -> bool:
        """Whether lamp k's sphere lies outside every solid (its centre outside, and farther
        from the solid than its radius): then a feeler that crosses no face ends outside
        every solid and is not blocked. Else a feeler that crosses none is classified at its
        end (the reference blocks a feeler by any solid it runs through: csg.cl MODE_ANY).
        A solid whose bounding box the lamp's sphere misses is clear without asking
        OpenCASCADE (its distance computation took 7 s on flake_chain's 612 faces)."""
        from OCP.Bnd import Bnd_Box
        from OCP.BRepBndLib import BRepBndLib
        from OCP.BRepBuilderAPI import BRepBuilderAPI_MakeVertex
        from OCP.BRepExtrema import BRepExtrema_DistShapeShape

        lp = self.local_scene.lamps[k]
        centre = np.array(lp.loc, float)
        for solid in self.solids:
            box = Bnd_Box()
            BRepBndLib.Add_s(solid, box, False)
            lo, hi = box.CornerMin(), box.CornerMax()
            gap = np.maximum(np.array([lo.X(), lo.Y(), lo.Z()]) - centre, centre - np.array([hi.X(), hi.Y(), hi.Z()]))
            if float(np.linalg.norm(np.maximum(gap, 0.0))) > lp.radius:
                continue
            dist = BRepExtrema_DistShapeShape(BRepBuilderAPI_MakeVertex(brep._pnt(lp.loc)).Vertex(), solid)
            if not (dist.IsDone() and dist.Value() > lp.radius and brep.classify(solid, centre[None])[0] < 0):
                return False
        return True

    def _lamp_inside(self, k: int) -> bool:
        """Whether lamp k's sphere lies wholly inside one top-level solid (its centre inside,
        farther from the solid's faces than its radius): then a feeler towards it that
        crosses no face ends inside that solid, blocked (csg.cl MODE_ANY), with no point to
        classify and no feeler to cast (casting and classifying them was most of
        slab_sliver_triangle's render: 8.6 s of 11, its three lamps inside a PLANE's
        half-space)."""
        from OCP.BRepBuilderAPI import BRepBuilderAPI_MakeVertex
        from OCP.BRepExtrema import BRepExtrema_DistShapeShape

        lp = self.local_scene.lamps[k]
        centre = np.array(lp.loc, float)[None]
        for solid in self.solids:
            if brep.classify(solid, centre)[0] <= 0:
                continue
            dist = BRepExtrema_DistShapeShape(BRepBuilderAPI_MakeVertex(brep._pnt(lp.loc)).Vertex(), solid)
            if dist.IsDone() and dist.Value() > lp.radius:
                return True
        return False

    def inside_any(self, pts: np.ndarray) -> np.ndarray:
        """Which points (OpenCASCADE's frame) lie in or on a top-level solid, each solid
        classified on its own. Not the compound of them all: the top-level solids overlap
        (a ground under a union; the reference traces them apart, csg.cl ``trace_scene``),
        and ``BRepClass3d_SolidClassifier`` classifies a point in one solid, from the faces a
        line from the point meets: on the compound of overlapping solids it took the faces
        of both, and points inside both came out outside (measured on fuzz case
        slab_sliver_triangle: its ground seen from inside a PLANE's union, lit by lamps
        inside that union, which the reference shadows: csg.cl MODE_ANY)."""
        out = np.zeros(len(pts), bool)
        for solid in self.solids:
            todo = np.flatnonzero(~out)
            if not len(todo):
                break
            out[todo] = brep.classify(solid, pts[todo]) >= 0
        return out

    def tile_colour(self, prim: np.ndarray, p: np.ndarray, err: np.ndarray) -> np.ndarray:
        """TILE1 or TILE2 (3-D checker of cubes of side 1/TILE, TILE1 where the index sum
        is even, the + side within ``err`` of a boundary: shade.cl ``tile_colour``), white
        for plain materials."""
        q = np.floor((p + err) * self.tile[prim][:, None])
        odd = (q.sum(axis=1).astype(np.int64) & 1).astype(bool)
        tile = np.where(odd[:, None], self.tile2[prim], self.tile1[prim])
        return np.where(self.checker[prim][:, None], tile, 1.0)

    def local(self, prim, p, n, d, o, t) -> tuple[np.ndarray, int]:
        """GETLOCLCOL at hits ``p`` with normals ``n`` of rays ``o + t d`` (shade.cl
        ``local_colour``); returns the colour and the shadow feelers cast."""
        err_c = CHECKER_ULPS * EPS * (np.abs(o) + np.abs(t[:, None] * d) + np.abs(p)) + self.offset_abs
        tile = self.tile_colour(prim, p, err_c)
        colour = np.zeros_like(p)
        if self.ambient:
            colour += np.array(self.scene.ambient.intens) * self.amb[prim] * tile
        origin = self._offset(p, n, o, t, d)
        feelers = 0
        for k in range(len(self.scene.lamps)):
            to_lamp = self.lamp_loc[k] - p
            dist = np.linalg.norm(to_lamp, axis=1)
            lvec = to_lamp / dist[:, None]
            cos = np.einsum("ij,ij->i", n, lvec)
            lit = cos > 0
            if self.shadows and lit.any():
                sel = np.flatnonzero(lit)
                towards = self.lamp_loc[k] - origin[sel]
                length = np.linalg.norm(towards, axis=1)
                reach = length - self.lamp_r[k]
                ok = reach > 0
                blocked = np.zeros(len(sel), bool)
                if ok.any() and self.lamp_inside[k]:
                    # every feeler ends inside the solid round the lamp: blocked, cast or not
                    blocked[ok] = True
                elif ok.any():
                    s2 = sel[ok]
                    dirs = towards[ok] / length[ok, None]
                    blocked[ok] = self.caster.blocked(origin[s2], dirs, self.self_hit, reach[ok])
                    feelers += len(s2)
                    if not self.lamp_clear[k]:
                        free = np.flatnonzero(ok)[~blocked[ok]]
                        if len(free):
                            ends = origin[sel[free]] + (reach[free, None]) * (towards[free] / length[free, None])
                            blocked[free] = self.inside_any(self.frame.to_local(ends))
                lit[sel] &= ~blocked
            h = lvec - d
            h /= np.linalg.norm(h, axis=1, keepdims=True)
            index = np.einsum("ij,ij->i", n, h)
            with np.errstate(divide="ignore", invalid="ignore"):
                spec = np.where(index > self.cut, np.power(np.maximum(index, 0.0), self.gloss[prim]), 0.0)
            term = cos[:, None] * self.dif[prim] * tile + spec[:, None] * self.spc[prim]
            colour += np.where(lit[:, None], term * self.lamp_i[k], 0.0)
        return colour, feelers

    def _offset(self, p, n, o, t, d) -> np.ndarray:
        """A secondary ray's origin off the surface by the hit's rounding bound (shade.cl
        ``offset_origin``: pbrt-v4's OffsetRayOrigin, then one ulp away)."""
        err = OFFSET_ULPS * EPS * (np.abs(o) + np.abs(t[:, None] * d) + np.abs(p)) + self.offset_abs
        q = p + np.einsum("ij,ij->i", np.abs(n), err)[:, None] * n
        return np.nextafter(q, np.where(n > 0, np.inf, -np.inf))

    def trace(self, eye: np.ndarray, dirs: np.ndarray) -> Trace:
        """TRACERAY for every primary ray (render.cl ``traceray``), level by level."""
        env = self.scene.environment
        m = len(dirs)
        colour = np.zeros((m, 3))
        ids = np.full(m, -1, np.int32)
        surface = np.zeros(m, np.int32)
        depth = np.zeros(m, np.float32)
        normal = np.zeros((m, 3), np.float32)
        pix = np.arange(m)
        o = np.broadcast_to(np.asarray(eye, float), (m, 3)).copy()
        d = np.asarray(dirs, float).copy()
        through = np.ones((m, 3))
        weight = np.broadcast_to(np.array(env.maxwgt, float), (m, 3)).copy()
        loclwgt, reflwgt, minwgt = (np.array(v, float) for v in (env.loclwgt, env.reflwgt, env.minwgt))
        rays = feelers = 0
        for level in range(1, env.rdepth + 1):
            if not len(pix):
                break
            t_min = 0.0 if level == 1 else self.self_hit
            t, face, uv = self.caster.nearest(o, d, t_min)
            # a clipping box's face is no surface of the scene: a ray that meets it runs on
            # inside a half-space to where the reference's span ends (BIG, NO_SURFACE:
            # halfspace.cl, csg.cl root_span), a miss
            beyond = (face >= 0) & (self.surf[np.maximum(face, 0)] == brep.CLIP_SURFACE)
            t, face = np.where(beyond, np.inf, t), np.where(beyond, -1, face)
            rays += len(pix)
            lamp = np.full(len(pix), -1)
            if self.lamps_drawn:
                tl, lf, _ = self.lamp_caster.nearest(o, d, t_min)
                nearer = np.isfinite(tl) & (tl < t)
                lamp = np.where(nearer, self.lamp_caster.labels_lamp(lf), -1)
                t = np.where(nearer, tl, t)
                face = np.where(nearer, -1, face)
            hit = face >= 0
            if level == 1:
                ids[pix[hit]] = self.prim[face[hit]]
                surface[pix[hit]] = self.surf[face[hit]]
                ids[pix[lamp >= 0]] = LAMP
                surface[pix[lamp >= 0]] = lamp[lamp >= 0]
                depth[pix[hit | (lamp >= 0)]] = t[hit | (lamp >= 0)]
            on_lamp = lamp >= 0
            colour[pix[on_lamp]] += through[on_lamp] * loclwgt * self.lamp_i[lamp[on_lamp]]
            keep = np.flatnonzero(hit)
            if not len(keep):
                break
            pix, o, d, t, face, uv = pix[keep], o[keep], d[keep], t[keep], face[keep], uv[keep]
            through, weight = through[keep], weight[keep]
            p, n = self._surface_at(o, d, t, face, uv)
            if level == 1:
                normal[pix] = n
            local, cast = self.local(self.prim[face], p, n, d, o, t)
            feelers += cast
            colour[pix] += through * loclwgt * local
            if level == env.rdepth:
                break
            go = ~np.all(weight < minwgt, axis=1)
            r = d - 2.0 * np.einsum("ij,ij->i", d, n)[:, None] * n
            side = np.where((np.einsum("ij,ij->i", r, n) >= 0)[:, None], n, -n)
            o = self._offset(p, side, o, t, d)
            d = r / np.linalg.norm(r, axis=1, keepdims=True)
            through, weight = through * reflwgt, weight * reflwgt
            pix, o, d, through, weight = pix[go], o[go], d[go], through[go], weight[go]
        return Trace(colour, ids, surface, depth, normal, rays, feelers)

    def _surface_at(self, o, d, t, face, uv) -> tuple[np.ndarray, np.ndarray]:
        """Hit points and outward normals. The point is put on its plane exactly for a planar
        face: a half-space's own plane (the scene's, as render.cl ``hit_point`` snaps it: the
        ground's checker needs z == 0), another planar face's plane as OpenCASCADE holds it
        (a box face on a tile boundary must not speckle). A polygon's normal is turned towards
        the ray (two-sided, render.cl ``surface_at``)."""
        p = o + t[:, None] * d
        n = np.zeros_like(p)
        for k in np.unique(face):
            rows = np.flatnonzero(face == k)
            plane = self.caster.plane_of(int(k))
            if plane is None:
                for r in rows:
                    n[r] = self.caster.normal(int(k), tuple(uv[r]))
                continue
            n[rows] = plane[0]
            half = self._half_space_plane(int(k))
            nk, off = half if half is not None else plane
            p[rows] -= (p[rows] @ nk + off)[:, None] * nk
            if nk[0] == 0.0 and nk[1] == 0.0:
                p[rows, 2] = -off / nk[2]
        flip = self.polygon[face] & (np.einsum("ij,ij->i", n, d) > 0)
        n[flip] = -n[flip]
        return p, n

    def _half_space_plane(self, k: int) -> tuple[np.ndarray, float] | None:
        """The scene's plane ``(n, offset)`` of face ``k`` when it is a half-space's surface 0."""
        p = self.scene.primitives[self.prim[k]]
        if self.surf[k] != 0 or p.kind not in ("GROUND", "PLANE"):
            return None
        if p.kind == "GROUND":
            return np.array([0.0, 0.0, 1.0]), 0.0
        return np.array(p.normal), float(p.offset)


def _labels_lamp(self: Caster, faces: np.ndarray) -> np.ndarray:
    """Lamp indices of a lamp caster's faces (-1 for none)."""
    idx = np.array([lab[1] for lab in self.labels.labels], np.int64)
    return np.where(faces >= 0, idx[np.maximum(faces, 0)], -1)


Caster.labels_lamp = _labels_lamp  # type: ignore[attr-defined]


# -------------------------------------------------------------------------- renderer
class OpenCascade:
    """The scene's exact B-rep (OpenCASCADE through OCP), cast and shaded here (IDs,
    surface, depth, normal and the thesis's colour)."""

    name = "occt"
    label = "OpenCASCADE (exact B-rep)"
    has_ids = True
    waits = False
    honours = frozenset({"size", "nudge", "aovs", "shaded", "specular", "terms_off"})
    #: every term of the thesis's shading, as the reference computes it
    model = FULL
    predictors = occt_limits.PREDICTORS
    relative_precision = occt_limits.RELATIVE_PRECISION
    colour_caption = "OpenCASCADE B-rep, shaded here (linear float)"
    #: what a fault could sit in for it and another renderer (judge/cross.py): OpenCASCADE's
    #: geometry and this adapter's shading, shared with no other renderer
    lineage = frozenset({"opencascade"})

    def version(self) -> str:
        return version()

    def render(self, scene: Scene, request: RenderRequest) -> RenderOutput:
        request = request.resolved(scene)
        # a BrepError (a Boolean failed, OCP missing) or any error of OpenCASCADE's is a failure
        with attempt(self, Exception, lambda exc: f"OpenCASCADE failed on {scene.name}: {exc}") as out:
            r = render_arrays(scene, request)
            out.colour, out.ids, out.surface, out.depth, out.normal = r.colour, r.ids, r.surface, r.depth, r.normal
            out.timings = r.timings
            # the half-spaces end at the clipping box: the judge's slab band (regions.slab_band)
            out.slabs = {i: r.bounds.slab() for i, p in enumerate(scene.primitives) if p.kind in ("GROUND", "PLANE")}
        return out


@dataclass
class Arrays:
    """One render's pictures (image-shaped), the clipping box and the timings."""

    colour: np.ndarray
    ids: np.ndarray
    surface: np.ndarray
    depth: np.ndarray
    normal: np.ndarray
    bounds: brep.Bounds
    timings: dict


def render_arrays(scene: Scene, request: RenderRequest, grow: dict[int, float] | None = None) -> Arrays:
    """Colour, ids, surface, depth, normal and timings of ``scene`` for a resolved ``request``
    (``grow``: ``brep.build``'s planted fault, for the self-tests)."""
    s = transform.nudge(scene, request.nudge, scene_extent(scene)[0]) if request.nudge else scene
    t0 = time.perf_counter()
    model = brep.build(s, grow=grow, fuse_roots=False)
    t1 = time.perf_counter()
    cam = Camera.from_scene(s, request.size)
    shader = Shader(s, model, request)
    tr = shader.trace(np.array(cam.eye, float), cam.ray_directions().reshape(-1, 3))
    t2 = time.perf_counter()
    h, w = cam.yres, cam.xres
    timings = {
        "build_seconds": t1 - t0,
        "trace_seconds": t2 - t1,
        "faces": len(model.local.face_labels),
        "rays": tr.rays,
        "shadow_rays": tr.shadow_rays,
        "occt_calls": shader.caster.calls,
    }
    return Arrays(
        tr.colour.reshape(h, w, 3).astype(np.float32),
        tr.ids.reshape(h, w),
        tr.surface.reshape(h, w),
        tr.depth.reshape(h, w),
        tr.normal.reshape(h, w, 3),
        model.bounds,
        timings,
    )
