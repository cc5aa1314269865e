"""A CSG ray caster written outside csgcheck, as a renderer author would write one, put under
test through csgcheck's renderer contract (README, "Put your renderer under test").

It shares no geometry with csgcheck: its camera is the README's formula, its intersections
its own (numpy, float64), its CSG an event sweep (every primitive's entry and exit along a
ray, the tree evaluated just before and just after each), not span lists. It reads the scene
with csgcheck's ``.RT`` reader only (``scenes.read``), as a user with Python would.

What it models is less than the thesis (its ``csgcheck.toml`` says so): no reflection, no
lamps drawn, and by default no shadows, no specular term and no LOCLWGT weighting; the
options turn shadows (``--shadows``), the thesis's specular (``--specular thesis``) and
LOCLWGT (``--local-weight``) on. ``--bug NAME`` plants a bug of the kind a renderer author
makes, to watch csgcheck catch it:

``difference-normal``
    the normal of a surface a difference carves is not turned (the carved face is unlit);
``ambient-twice``
    the ambient term counted twice;
``sphere-larger``
    every sphere 1 % larger;
``specular-gloss``
    the specular exponent halved.

Usage: ``render.py SCENE.rt WIDTH HEIGHT OUT_DIR [options]``; writes ``OUT_DIR/colour.png``
(8-bit sRGB, by Pillow) and ``OUT_DIR/ids.npy``.
"""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path

import numpy as np
from PIL import Image

sys.path.insert(0, str(Path(__file__).resolve().parents[2]))  # the .RT reader only
from csgcheck import scenes

BUGS = ("difference-normal", "ambient-twice", "sphere-larger", "specular-gloss")


def camera_rays(scene, width: int, height: int) -> tuple[np.ndarray, np.ndarray]:
    """The eye and one unit direction per pixel centre (README: the camera reading)."""
    ob, res = scene.observer, scene.resolution
    r, t = math.radians(ob.rotate), math.radians(ob.tilt)
    forward = np.array([math.sin(r) * math.cos(t), math.cos(r) * math.cos(t), -math.sin(t)])
    right = np.cross(forward, [0.0, 0.0, 1.0])
    right /= np.linalg.norm(right)
    up = np.cross(right, forward)
    plane_h = 2.0
    plane_w = 2.0 * (res.xres * res.xpitch) / (res.yres * res.ypitch)
    x = ((np.arange(width) + 0.5) / width - 0.5) * plane_w
    y = (0.5 - (np.arange(height) + 0.5) / height) * plane_h
    xx, yy = np.meshgrid(x, y)
    d = ob.flength * forward + xx[..., None] * right + yy[..., None] * up
    d /= np.linalg.norm(d, axis=-1, keepdims=True)
    return np.array(ob.obspos, float), d.reshape(-1, 3)


# --- one primitive: the interval of the ray inside it, and the normals at its ends ----------


def dot(a, b):
    """Row-wise dot product (an origin may be one point or one per ray)."""
    return np.sum(a * b, axis=-1)


def half_space(o, d, normal, offset):
    """Inside ``normal . p + offset <= 0``."""
    normal = np.asarray(normal, float)
    n = len(d)
    f0 = o @ normal + offset
    dn = d @ normal
    with np.errstate(divide="ignore", invalid="ignore"):
        t = -f0 / dn
    always = np.where(f0 <= 0, -np.inf, np.inf)  # a ray parallel to the plane: all inside or none
    t_in = np.where(dn < 0, t, np.where(dn > 0, -np.inf, always))
    t_out = np.where(dn > 0, t, np.where(dn < 0, np.inf, -always))
    nn = np.broadcast_to(normal, (n, 3)).copy()
    return t_in, t_out, nn, nn.copy()


def sphere(o, d, centre, radius):
    oc = o - centre
    b = dot(d, oc)
    c = dot(oc, oc) - radius * radius
    disc = b * b - c
    ok = disc >= 0
    s = np.sqrt(np.where(ok, disc, 0.0))
    q = -b - np.copysign(s, b)  # the stable pair of roots
    with np.errstate(divide="ignore", invalid="ignore"):
        t1, t2 = q, np.where(q != 0, c / q, -b)
    t_in, t_out = np.minimum(t1, t2), np.maximum(t1, t2)
    t_in, t_out = np.where(ok, t_in, np.inf), np.where(ok, t_out, -np.inf)
    p_in = o + np.where(ok, t_in, 0)[:, None] * d
    p_out = o + np.where(ok, t_out, 0)[:, None] * d
    return t_in, t_out, (p_in - centre) / radius, (p_out - centre) / radius


def _slabs(o, d, planes):
    """Intersection of slabs, each ``(normal, low, high)`` (``low <= normal . p <= high``)."""
    n = len(d)
    t_in, t_out = np.full(n, -np.inf), np.full(n, np.inf)
    n_in, n_out = np.zeros((n, 3)), np.zeros((n, 3))
    for normal, low, high in planes:
        normal = np.asarray(normal, float)
        po, dn = o @ normal, d @ normal
        with np.errstate(divide="ignore", invalid="ignore"):
            ta, tb = (low - po) / dn, (high - po) / dn
        parallel = dn == 0
        inside = (po >= low) & (po <= high)
        near = np.where(parallel, np.where(inside, -np.inf, np.inf), np.minimum(ta, tb))
        far = np.where(parallel, np.where(inside, np.inf, -np.inf), np.maximum(ta, tb))
        n_near = np.where((dn > 0)[:, None], -normal, normal)  # entering at the low side when dn > 0
        upd = near > t_in
        t_in = np.where(upd, near, t_in)
        n_in = np.where(upd[:, None], n_near, n_in)
        upd = far < t_out
        t_out = np.where(upd, far, t_out)
        n_out = np.where(upd[:, None], -n_near, n_out)
    return t_in, t_out, n_in, n_out


def box(o, d, loc, v1, v2, v3):
    loc, vs = np.asarray(loc, float), [np.asarray(v, float) for v in (v1, v2, v3)]
    planes = []
    for k in range(3):
        a, b = vs[(k + 1) % 3], vs[(k + 2) % 3]
        normal = np.cross(a, b)
        normal /= np.linalg.norm(normal)
        if normal @ vs[k] < 0:
            normal = -normal
        planes.append((normal, normal @ loc, normal @ (loc + vs[k])))
    return _slabs(o, d, planes)


def _axis(direct):
    u = np.asarray(direct, float)
    return u / np.linalg.norm(u)


def _quadric_interval(a, b, c):
    """Where ``a t^2 + 2 b t + c <= 0``: (t1, t2, inside_between)."""
    disc = b * b - a * c
    s = np.sqrt(np.maximum(disc, 0))
    with np.errstate(divide="ignore", invalid="ignore"):
        q = -b - np.copysign(s, b)
        r1, r2 = q / a, np.where(q != 0, c / q, 0)
    return np.minimum(r1, r2), np.maximum(r1, r2), disc


def _narrow(t_in, t_out, n_in, n_out, lo, hi, side_normal):
    """The slab interval (``t_in``, ``t_out`` and their normals) cut by a side surface's
    interval ``lo``..``hi``, whose normals ``side_normal(t)`` gives."""
    upd = lo > t_in
    n_in = np.where(upd[:, None], side_normal(lo), n_in)
    t_in = np.where(upd, lo, t_in)
    upd = hi < t_out
    n_out = np.where(upd[:, None], side_normal(hi), n_out)
    t_out = np.where(upd, hi, t_out)
    return t_in, t_out, n_in, n_out


def cylinder(o, d, base, direct, radius, height):
    u = _axis(direct)
    base = np.asarray(base, float)
    t_in, t_out, n_in, n_out = _slabs(o, d, [(u, u @ base, u @ base + height)])
    oc = o - base
    dp = d - np.outer(d @ u, u)
    op = oc - (oc @ u)[..., None] * u
    a, b, c = dot(dp, dp), dot(dp, op), dot(op, op) - radius * radius
    t1, t2, disc = _quadric_interval(a, b, c)
    hit = disc >= 0
    side_in = np.where(hit, t1, np.where(c <= 0, -np.inf, np.inf))
    side_out = np.where(hit, t2, np.where(c <= 0, np.inf, -np.inf))
    parallel = a == 0
    side_in = np.where(parallel, np.where(c <= 0, -np.inf, np.inf), side_in)
    side_out = np.where(parallel, np.where(c <= 0, np.inf, -np.inf), side_out)

    def side_normal(t):
        p = oc + np.where(np.isfinite(t), t, 0)[:, None] * d
        r = p - np.outer(p @ u, u)
        return r / np.maximum(np.linalg.norm(r, axis=1, keepdims=True), 1e-300)

    return _narrow(t_in, t_out, n_in, n_out, side_in, side_out, side_normal)


def cone(o, d, apex, direct, radius, height):
    """Apex at ``apex``, pointing along ``direct``, base disc at ``apex - height * axis``."""
    u = _axis(direct)
    apex = np.asarray(apex, float)
    w = -u  # from the apex towards the base: s = w . (p - apex) in [0, height]
    k2 = (radius / height) ** 2
    t_in, t_out, n_in, n_out = _slabs(o, d, [(w, w @ apex, w @ apex + height)])
    oa = o - apex
    ds, os_ = d @ w, oa @ w
    # |p - apex|^2 - s^2 (1 + k2) <= 0 is the double cone
    a = 1.0 - ds * ds * (1 + k2)
    b = dot(d, oa) - ds * os_ * (1 + k2)
    c = dot(oa, oa) - os_ * os_ * (1 + k2)
    t1, t2, disc = _quadric_interval(a, b, c)
    hit = disc >= 0
    between = a > 0  # the double cone's inside lies between the roots, else outside them
    lo = np.where(hit & between, t1, -np.inf)
    hi = np.where(hit & between, t2, np.inf)
    # outside the roots: the nappe with s >= 0 is the one on the slab's side
    first = np.where(hit & ~between, t1, np.nan)
    nappe_first = os_ + np.where(np.isfinite(first), first - 1e-9 * np.abs(first), 0) * ds >= 0
    lo = np.where(hit & ~between & ~nappe_first, t2, lo)
    hi = np.where(hit & ~between & nappe_first, t1, hi)
    missing = ~hit & (c > 0)
    lo, hi = np.where(missing, np.inf, lo), np.where(missing, -np.inf, hi)

    def side_normal(t):
        p = oa + np.where(np.isfinite(t), t, 0)[:, None] * d
        s = p @ w
        g = p - np.outer(s * (1 + k2), w)
        return g / np.maximum(np.linalg.norm(g, axis=1, keepdims=True), 1e-300)

    return _narrow(t_in, t_out, n_in, n_out, lo, hi, side_normal)


def intervals(p, o, d, bug: str | None):
    kind = p.kind
    if kind == "GROUND":
        return half_space(o, d, (0.0, 0.0, 1.0), 0.0)
    if kind == "PLANE":
        return half_space(o, d, p.normal, p.offset)
    if kind == "SPHERE":
        return sphere(o, d, np.asarray(p.loc, float), p.radius * (1.01 if bug == "sphere-larger" else 1.0))
    if kind == "BOX":
        return box(o, d, p.loc, p.v1, p.v2, p.v3)
    if kind == "CYLINDER":
        return cylinder(o, d, p.loc, p.direct, p.radius, p.height)
    if kind == "CONE":
        return cone(o, d, p.loc, p.direct, p.radius, p.height)
    raise SystemExit(f"render.py: {kind} is not supported")


def polygon(o, d, vertices):
    """A planar polygon, two-sided (its normal faces the ray): the hit's t (inf for none) and
    normal, by the even-odd rule in the plane's own 2-D frame."""
    v = np.asarray(vertices, float)
    normal = np.sum(np.cross(v, np.roll(v, -1, axis=0)), axis=0)  # Newell's method
    normal /= np.linalg.norm(normal)
    dn = d @ normal
    with np.errstate(divide="ignore", invalid="ignore"):
        t = ((v[0] - o) @ normal) / dn
    ok = np.isfinite(t) & (t > 0)
    p = o + np.where(ok, t, 0)[:, None] * d
    a = np.cross(normal, [1.0, 0.0, 0.0] if abs(normal[0]) < 0.9 else [0.0, 1.0, 0.0])
    a /= np.linalg.norm(a)
    b = np.cross(normal, a)
    pu, pv = (p - v[0]) @ a, (p - v[0]) @ b
    vu, vv = (v - v[0]) @ a, (v - v[0]) @ b
    odd = np.zeros(len(d), bool)
    for i in range(len(v)):
        j = (i + 1) % len(v)
        crosses = (vv[i] > pv) != (vv[j] > pv)
        with np.errstate(divide="ignore", invalid="ignore"):
            u = vu[i] + (pv - vv[i]) * (vu[j] - vu[i]) / (vv[j] - vv[i])
        odd ^= crosses & (u > pu)
    hit = ok & odd
    facing = np.where((dn > 0)[:, None], -normal, normal)
    return np.where(hit, t, np.inf), facing


# --- the CSG tree by an event sweep -----------------------------------------------------------


def trees(scene):
    """The tree of each top-level solid: ('P', index) or (op, left, right); polygons left out."""
    index = {p.name: i for i, p in enumerate(scene.primitives)}
    made, used = {}, set()
    for line in scene.csg:

        def node(name, cls):
            used.add(name)
            return ("P", index[name]) if cls == "P" else made.pop(name)

        made[line.result] = (line.op, node(line.left, line.left_class), node(line.right, line.right_class))
    alone = [("P", i) for i, p in enumerate(scene.primitives) if p.name not in used and p.kind != "POLYGON"]
    return [*made.values(), *alone]


def evaluate(tree, inside):
    """The tree's membership from the primitives' (..., N) membership array."""
    if tree[0] == "P":
        return inside[..., tree[1]]
    op, a, b = tree
    x, y = evaluate(a, inside), evaluate(b, inside)
    return x | y if op == "+" else x & y if op == "*" else x & ~y


def subtracted(tree, flip=False, out=None):
    """Per primitive, whether its surface bounds the solid from the other side (an odd number
    of differences' right operands above it)."""
    out = {} if out is None else out
    if tree[0] == "P":
        out[tree[1]] = flip
    else:
        subtracted(tree[1], flip, out)
        subtracted(tree[2], flip ^ (tree[0] == "-"), out)
    return out


def trace(scene, o, d, bug, t_min=0.0):
    """Per ray: the nearest hit's t, primitive and outward normal (t inf, -1 on a miss)."""
    n, prims = len(d), scene.primitives
    solids = [i for i, p in enumerate(prims) if p.kind != "POLYGON"]
    forest = trees(scene)
    flips = {}
    for tree in forest:
        subtracted(tree, out=flips)
    ts_in, ts_out = np.full((n, len(prims)), np.inf), np.full((n, len(prims)), -np.inf)
    ns_in, ns_out = np.zeros((n, len(prims), 3)), np.zeros((n, len(prims), 3))
    for i in solids:
        ts_in[:, i], ts_out[:, i], ns_in[:, i], ns_out[:, i] = intervals(prims[i], o, d, bug)
    empty = ts_in > ts_out
    ts_in[empty], ts_out[empty] = np.inf, -np.inf
    # events: every finite entry and exit after t_min
    events = np.concatenate([ts_in, ts_out], axis=1)
    owner = np.concatenate([np.arange(len(prims))] * 2)
    entering = np.concatenate([np.ones(len(prims), bool), np.zeros(len(prims), bool)])
    events = np.where(np.isfinite(events) & (events > t_min), events, np.inf)
    order = np.argsort(events, axis=1, kind="stable")
    events = np.take_along_axis(events, order, axis=1)
    best_t, best_p = np.full(n, np.inf), np.full(n, -1)
    best_n = np.zeros((n, 3))
    for tree in forest:
        for k in range(events.shape[1]):
            t = events[:, k]
            live = np.isfinite(t) & (t < best_t)
            if not live.any():
                continue
            tt = t[live, None]
            after = evaluate(tree, (ts_in[live] <= tt) & (tt < ts_out[live]))
            before = evaluate(tree, (ts_in[live] < tt) & (tt <= ts_out[live]))
            enter = after & ~before
            rows = np.nonzero(live)[0][enter]
            j = order[rows, k]
            prim, ent = owner[j], entering[j]
            normal = np.where(ent[:, None], ns_in[rows, prim], -ns_out[rows, prim])
            if bug == "difference-normal":  # the carved face keeps the subtrahend's own normal
                carved = np.array([flips.get(int(q), False) for q in prim], bool)
                normal = np.where(carved[:, None], -normal, normal)
            best_t[rows], best_p[rows], best_n[rows] = t[rows], prim, normal
    for i, p in enumerate(prims):  # polygons: surfaces outside the CSG
        if p.kind == "POLYGON":
            t, nrm = polygon(o, d, p.vertices)
            nearer = (t > t_min) & (t < best_t)
            best_t, best_p = np.where(nearer, t, best_t), np.where(nearer, i, best_p)
            best_n = np.where(nearer[:, None], nrm, best_n)
    return best_t, best_p, best_n


# --- shading: the thesis's terms this renderer has --------------------------------------------


def shade(scene, o, d, t, prim, normal, args) -> np.ndarray:
    colour = np.zeros((len(d), 3))
    hit = prim >= 0
    if not hit.any():
        return colour
    p = o + t[hit, None] * d[hit]
    nrm, dirs = normal[hit], d[hit]
    mats = [scene.material(q.matl) for q in scene.primitives]
    pick = prim[hit]
    amb = np.array([m.ambrfl for m in mats])[pick]
    dif = np.array([m.difrfl for m in mats])[pick]
    spc = np.array([m.spcrfl for m in mats])[pick]
    gloss = np.array([m.gloss for m in mats])[pick] * (0.5 if args.bug == "specular-gloss" else 1.0)
    tile = np.ones((len(p), 3))
    for k, m in enumerate(mats):
        sel = pick == k
        if m.check is not None and sel.any():
            cube = np.floor(p[sel] * m.check.tile + 1e-10)
            even = (cube.sum(axis=1).astype(np.int64) % 2) == 0
            tile[sel] = np.where(even[:, None], m.check.tile1, m.check.tile2)
    local = np.array(scene.ambient.intens) * amb * tile * (2.0 if args.bug == "ambient-twice" else 1.0)
    for lamp in scene.lamps:
        to_lamp = np.array(lamp.loc) - p
        dist = np.linalg.norm(to_lamp, axis=1)
        lvec = to_lamp / dist[:, None]
        cos = np.einsum("ij,ij->i", nrm, lvec)
        lit = cos > 0
        if args.shadows and lit.any():
            start = p + nrm * (1e-9 * (np.abs(p).max() + dist.max()))
            bt, _, _ = trace(scene, start[lit], lvec[lit], None)
            lit[np.nonzero(lit)[0][bt < dist[lit] - lamp.radius]] = False
        intens = np.array(lamp.intens)
        local += np.where(lit, cos, 0)[:, None] * dif * tile * intens
        if args.specular == "thesis":
            h = lvec - dirs
            h /= np.linalg.norm(h, axis=1, keepdims=True)
            index = np.einsum("ij,ij->i", nrm, h)
            on = lit & (index > 0.6)
            power = np.where(on, np.where(on, index, 1.0) ** gloss, 0.0)
            local += power[:, None] * spc * intens
    if args.local_weight:
        local *= np.array(scene.environment.loclwgt)
    colour[hit] = local
    return colour


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("scene")
    ap.add_argument("width", type=int)
    ap.add_argument("height", type=int)
    ap.add_argument("out")
    ap.add_argument("--shadows", action="store_true")
    ap.add_argument("--specular", choices=("none", "thesis"), default="none")
    ap.add_argument("--local-weight", action="store_true")
    ap.add_argument("--bug", choices=BUGS)
    args = ap.parse_args(argv)
    scene = scenes.read(args.scene)
    o, d = camera_rays(scene, args.width, args.height)
    t = np.full(len(d), np.inf)
    prim = np.full(len(d), -1)
    normal = np.zeros((len(d), 3))
    for s in range(0, len(d), 4096):  # rays in chunks: the sweep holds (rays, 2N, N) arrays
        t[s : s + 4096], prim[s : s + 4096], normal[s : s + 4096] = trace(scene, o, d[s : s + 4096], args.bug)
    colour = shade(scene, o, d, t, prim, normal, args).reshape(args.height, args.width, 3)
    srgb = np.where(colour <= 0.0031308, 12.92 * colour, 1.055 * np.clip(colour, 0, 1) ** (1 / 2.4) - 0.055)
    out = Path(args.out)
    Image.fromarray(np.round(np.clip(srgb, 0, 1) * 255).astype(np.uint8)).save(out / "colour.png")
    np.save(out / "ids.npy", prim.reshape(args.height, args.width).astype(np.int32))
    return 0


if __name__ == "__main__":
    sys.exit(main())
