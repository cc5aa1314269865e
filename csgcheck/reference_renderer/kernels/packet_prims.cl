/* packet_prims.cl: the primitives' spans for a packet of rays (issue 13): the formulas of
 * sphere.cl, box.cl, axial.cl, cylinder.cl, cone.cl, halfspace.cl and polygon.cl, each
 * branch of theirs a lane mask here. Each returns the mask of the lanes whose ray meets
 * the primitive and sets their span and its surface ids as those files do; the other
 * lanes' values are meaningless. tests/test_csg_combine.py compares the packet tracer's
 * span lists with the interpreter's, which calls the scalar files. */

PACKET_INLINE void stable_roots_v(realV a, realV b, realV c, realV disc, realV *t0, realV *t1) {
    realV q = -(b + copysign(sqrt(disc), b));
    realV r0 = c / q, r1 = q / a;
    maskV flat = q == R(0.0);
    r0 = select(r0, -b / a, flat);
    r1 = select(r1, r0, flat);
    *t0 = fmin(r0, r1);
    *t1 = fmax(r0, r1);
}

PACKET_INLINE maskV sphere_span_v(__global const real *s, V3 o, V3 d, realV *t0, realV *t1) {
    V3 f = v3sub(o, v3b(load3(s)));
    real r = s[3];
    realV b = v3dot(f, d);
#ifdef FAULT_NAIVE_SPHERE
    realV c = v3dot(f, f) - r * r;
    realV disc = b * b - c;
#else
    V3 l = v3sub(f, v3scale(b, d));
    realV disc = r * r - v3dot(l, l);
    realV c = v3dot(f, f) - r * r;
#endif
    /* the roots' square root and division only where a lane meets the sphere: most of the
     * spheres a packet tests in a BVH's leaf, and the lamps it tests, it misses */
    maskV hit = disc > R(0.0);
    *t0 = BIG;
    *t1 = BIG;
    if (any(hit)) stable_roots_v((realV)(R(1.0)), b, c, disc, t0, t1);
    return hit;
}

/* One slab of the box: face ids 2i (a_i = 0) and 2i + 1 (a_i = 1). */
PACKET_INLINE maskV box_slab_v(__global const real *row_at, int i, V3 q, V3 d, realV *enter, realV *leave, intV *fin,
                               intV *fout) {
    real3 row = load3(row_at);
    realV a = v3dotb(row, q), b = v3dotb(row, d);
    maskV parallel = b == R(0.0); /* parallel to the slab: in it or not; no 0 * inf NaN */
    realV ta = -a / b, tb = (R(1.0) - a) / b;
    maskV swap = ta > tb;
    realV lo = select(ta, tb, swap), hi = select(tb, ta, swap);
    intV fa = select((intV)(2 * i), (intV)(2 * i + 1), IM(swap));
    intV fb = select((intV)(2 * i + 1), (intV)(2 * i), IM(swap));
    maskV in = ~parallel & (lo > *enter), out = ~parallel & (hi < *leave);
    *enter = select(*enter, lo, in);
    *fin = select(*fin, fa, IM(in));
    *leave = select(*leave, hi, out);
    *fout = select(*fout, fb, IM(out));
    return ~(parallel & (a < R(0.0) | a > R(1.0)));
}

PACKET_INLINE maskV box_span_v(__global const real *s, V3 o, V3 d, realV *t0, realV *t1, intV *f0, intV *f1) {
    V3 q = v3sub(o, v3b(load3(s)));
    realV enter = -BIG, leave = BIG;
    intV fin = 0, fout = 1;
    maskV ok = box_slab_v(s + 3, 0, q, d, &enter, &leave, &fin, &fout);
    ok &= box_slab_v(s + 6, 1, q, d, &enter, &leave, &fin, &fout);
    ok &= box_slab_v(s + 9, 2, q, d, &enter, &leave, &fin, &fout);
    *t0 = enter; *t1 = leave; *f0 = fin; *f1 = fout;
    return ok & (enter < leave);
}

PACKET_INLINE V3 to_local_v(__global const real *s, V3 p) {
    return v3(v3dotb(load3(s + 3), p), v3dotb(load3(s + 6), p), v3dotb(load3(s + 9), p));
}

PACKET_INLINE maskV cap_slab_v(realV oz, realV dz, real h, realV *t0, realV *t1, intV *f0, intV *f1) {
    maskV flat = dz == R(0.0);
    realV ta = -oz / dz, tb = (h - oz) / dz;
    maskV up = ta < tb;
    *t0 = select(select(tb, ta, up), (realV)(-BIG), flat);
    *t1 = select(select(ta, tb, up), (realV)(BIG), flat);
    *f0 = select((intV)(2), (intV)(1), IM(up | flat));
    *f1 = select((intV)(1), (intV)(2), IM(up | flat));
    return ~(flat & (oz < R(0.0) | oz > h));
}

PACKET_INLINE maskV cylinder_span_v(__global const real *s, V3 o, V3 d, realV *t0, realV *t1, intV *f0, intV *f1) {
    V3 lo = to_local_v(s, v3sub(o, v3b(load3(s)))), ld = to_local_v(s, d);
    real r = s[12], h = s[13];
    realV zs0, zs1;
    intV zf0, zf1;
    maskV ok = cap_slab_v(lo.z, ld.z, h, &zs0, &zs1, &zf0, &zf1);
    realV a = ld.x * ld.x + ld.y * ld.y;
    maskV axial = a == R(0.0);
    ok &= ~(axial & (lo.x * lo.x + lo.y * lo.y > r * r));
    realV b = lo.x * ld.x + lo.y * ld.y;
    realV cr = lo.x * ld.y - lo.y * ld.x;
    realV disc = a * r * r - cr * cr;
    ok &= axial | (disc > R(0.0));
    realV s0, s1;
    stable_roots_v(a, b, lo.x * lo.x + lo.y * lo.y - r * r, disc, &s0, &s1);
    s0 = select(s0, (realV)(-BIG), axial);
    s1 = select(s1, (realV)(BIG), axial);
    maskV side0 = s0 >= zs0, side1 = s1 <= zs1;
    *t0 = select(zs0, s0, side0);
    *f0 = select(zf0, (intV)(0), IM(side0));
    *t1 = select(zs1, s1, side1);
    *f1 = select(zf1, (intV)(0), IM(side1));
    return ok & (*t0 < *t1);
}

PACKET_INLINE maskV cone_span_v(__global const real *s, V3 o, V3 d, realV *t0, realV *t1, intV *f0, intV *f1) {
    V3 lo = to_local_v(s, v3sub(o, v3b(load3(s)))), ld = to_local_v(s, d);
    real r = s[12], h = s[13];
    realV zs0, zs1;
    intV zf0, zf1;
    maskV ok = cap_slab_v(lo.z, ld.z, h, &zs0, &zs1, &zf0, &zf1);
    real k2 = (r / h) * (r / h);
    realV w0 = h - lo.z;
    realV a = ld.x * ld.x + ld.y * ld.y - k2 * ld.z * ld.z;
    realV b = lo.x * ld.x + lo.y * ld.y + k2 * w0 * ld.z;
    realV c = lo.x * lo.x + lo.y * lo.y - k2 * w0 * w0;
    realV lo0 = -BIG, hi0 = BIG, lo1 = BIG, hi1 = -BIG; /* up to two pieces */
    /* a == 0: one root of the linear equation, or none */
    maskV linear = a == R(0.0);
    maskV flat = linear & (b == R(0.0));
    ok &= ~(flat & (c > R(0.0)));
    realV root = -c / (R(2.0) * b);
    hi0 = select(hi0, root, linear & ~flat & (b > R(0.0)));
    lo0 = select(lo0, root, linear & ~flat & (b < R(0.0)));
    /* a != 0: a > 0 one piece between the roots, a < 0 two pieces outside them */
    /* b^2 - a c without its cancellation (cone.cl) */
    realV lx = lo.x * ld.z + w0 * ld.x, ly = lo.y * ld.z + w0 * ld.y, lxy = lo.x * ld.y - lo.y * ld.x;
    realV disc = k2 * (lx * lx + ly * ly) - lxy * lxy;
    realV r0, r1;
    stable_roots_v(a, b, c, disc, &r0, &r1);
    maskV open = ~linear & (a > R(0.0));
    ok &= ~(open & ~(disc > R(0.0)));
    lo0 = select(lo0, r0, open);
    hi0 = select(hi0, r1, open);
    maskV nappes = ~linear & ~(a > R(0.0)) & (disc > R(0.0));
    hi0 = select(hi0, r0, nappes);
    lo1 = select(lo1, r1, nappes);
    hi1 = select(hi1, (realV)(BIG), nappes);
    /* the slab 0 <= z <= h keeps one nappe: take the piece that overlaps it */
    realV a0 = fmax(lo0, zs0), a1 = fmin(hi0, zs1);
    realV b0 = fmax(lo1, zs0), b1 = fmin(hi1, zs1);
    maskV first = a1 - a0 >= b1 - b0;
    realV e0 = select(b0, a0, first), e1 = select(b1, a1, first);
    *t0 = e0; *t1 = e1;
    *f0 = select((intV)(0), (intV)(1), (zf0 == 1) & IM(e0 == zs0));
    *f1 = select((intV)(0), (intV)(1), (zf1 == 1) & IM(e1 == zs1));
#ifdef FAULT_CONE_EXIT
    *f1 = 1 - *f1;
#endif
    return ok & (e0 < e1);
}

PACKET_INLINE maskV halfspace_span_v(__global const real *s, V3 o, V3 d, realV *t0, realV *t1) {
    real3 n = load3(s);
    realV so = v3dotb(n, o) + s[3], sd = v3dotb(n, d);
    maskV parallel = sd == R(0.0);
    realV t = -so / sd;
    maskV entering = sd < R(0.0);
    *t0 = select(select((realV)(-BIG), t, entering), (realV)(-BIG), parallel);
    *t1 = select(select(t, (realV)(BIG), entering), (realV)(BIG), parallel);
    return ~(parallel & (so > R(0.0)));
}

PACKET_INLINE maskV polygon_hit_v(__global const real *s, V3 o, V3 d, realV tmin, realV tmax, realV *t) {
    real3 n = load3(s);
    realV sd = v3dotb(n, d);
    realV th = -(v3dotb(n, o) + s[3]) / sd;
    maskV ok = (sd != R(0.0)) & (th > tmin) & (th < tmax);
    if (!any(ok)) return ok;
    V3 p = v3add(o, v3scale(th, d));
    int drop = (int)s[4], count = (int)s[5];
    realV pu = drop == 0 ? p.y : p.x, pv = drop == 2 ? p.y : p.z;
    intV crossings = 0;
    __global const real *v = s + 6;
    for (int i = 0; i < count; ++i) {
        int j = (i + 1 == count) ? 0 : i + 1;
        realV u0 = v[2 * i] - pu, v0 = v[2 * i + 1] - pv;
        realV u1 = v[2 * j] - pu, v1 = v[2 * j + 1] - pv;
        maskV spans = (v0 < R(0.0)) ^ (v1 < R(0.0));
        realV u = u0 - v0 * (u1 - u0) / (v1 - v0);
        crossings += select((intV)(0), (intV)(1), IM(spans & (u > R(0.0))));
    }
    *t = th;
    return ok & RM((crossings & 1) == 1);
}

/* One axis of the slab test: narrows [lo, hi] to the slab mn <= o + t d <= mx (inv = 1 / d:
 * a packet's guards share its three divisions, which in fp64 cost more than the rest of
 * a box test; the window moves by an ulp, far inside the boxes' padding). Minimum and
 * maximum by comparison, not fmin/fmax, whose NaN rule costs a compare and a blend each:
 * a NaN (0 * inf) arises only in a lane parallel to the slab, whose window is kept as it
 * was (the BVH's traversal of a flat union of 1000 spheres at 640x400: 6 % faster). */
PACKET_INLINE maskV slab_v(real mn, real mx, realV o, realV d, realV inv, realV *lo, realV *hi) {
    maskV parallel = d == R(0.0);
    realV ta = (mn - o) * inv, tb = (mx - o) * inv;
    maskV swap = tb < ta;
    realV near = select(ta, tb, swap), far = select(tb, ta, swap);
    *lo = select(select(*lo, near, near > *lo), *lo, parallel);
    *hi = select(select(*hi, far, far < *hi), *hi, parallel);
    return ~(parallel & (o < mn | o > mx)) & ~(*lo > *hi);
}

/* Slab test of the packet against a box within [lo, hi] per lane (csg.cl: hits_bounds). */
PACKET_INLINE maskV hits_bounds_v(__global const real *bb, V3 o, V3 d, V3 inv, realV lo, realV hi) {
    maskV ok = slab_v(bb[0], bb[3], o.x, d.x, inv.x, &lo, &hi);
    ok &= slab_v(bb[1], bb[4], o.y, d.y, inv.y, &lo, &hi);
    return ok & slab_v(bb[2], bb[5], o.z, d.z, inv.z, &lo, &hi);
}

/* The primitives' outward normals at points p of the lanes (sphere.cl, box.cl,
 * cylinder.cl, cone.cl, halfspace.cl: surface ids as there). */
PACKET_INLINE V3 from_local_v(__global const real *s, V3 p) {
    return v3add(v3add(v3scale(p.x, v3b(load3(s + 3))), v3scale(p.y, v3b(load3(s + 6)))), v3scale(p.z, v3b(load3(s + 9))));
}

PACKET_INLINE V3 sphere_normal_v(__global const real *s, V3 p) { return v3norm(v3sub(p, v3b(load3(s)))); }

PACKET_INLINE V3 box_normal_v(__global const real *s, intV surf) {
    intV axis = surf >> 1;
    V3 row = v3sel(v3sel(v3b(load3(s + 3)), v3b(load3(s + 6)), RM(axis == 1)), v3b(load3(s + 9)), RM(axis == 2));
    /* the gradient of a_i points out of the face a_i = 1 whatever the handedness */
    return v3norm(v3sel(v3neg(row), row, RM((surf & 1) == 1)));
}

PACKET_INLINE V3 cap_normal_v(__global const real *s, intV surf, V3 side) {
    V3 w = v3b(load3(s + 9));
    return v3sel(v3sel(side, v3neg(w), RM(surf == 1)), w, RM(surf == 2));
}

PACKET_INLINE V3 cylinder_normal_v(__global const real *s, V3 p, intV surf) {
    V3 lp = to_local_v(s, v3sub(p, v3b(load3(s))));
    return cap_normal_v(s, surf, v3norm(from_local_v(s, v3(lp.x, lp.y, (realV)(R(0.0))))));
}

PACKET_INLINE V3 cone_normal_v(__global const real *s, V3 p, intV surf) {
    real r = s[12], h = s[13];
    V3 lp = to_local_v(s, v3sub(p, v3b(load3(s))));
    real k2 = (r / h) * (r / h);
    return cap_normal_v(s, surf, v3norm(from_local_v(s, v3(lp.x, lp.y, k2 * (h - lp.z)))));
}

/* The hit point moved exactly onto the plane (halfspace.cl: halfspace_snap). */
PACKET_INLINE V3 halfspace_snap_v(__global const real *s, V3 p) {
    real3 n = load3(s);
    if (n.x == R(0.0) && n.y == R(0.0)) { p.z = (realV)(-s[3] / n.z); return p; }
    return v3sub(p, v3scale(v3dotb(n, p) + s[3], v3b(n)));
}
