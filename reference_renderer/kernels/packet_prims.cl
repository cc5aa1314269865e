/* packet_prims.cl: the primitives' spans for a packet of rays (issue 13): the formulas of
 * sphere.cl, box.cl, axial.cl, cylinder.cl, cone.cl, halfspace.cl and polygon.cl, each
 * branch of theirs a lane mask here. Each returns the mask of the lanes whose ray meets
 * the primitive and sets their span and its surface ids as those files do; the other
 * lanes' values are meaningless. tests/test_csg_combine.py compares the packet tracer's
 * span lists with the interpreter's, which calls the scalar files. */

inline void stable_roots_v(realV a, realV b, realV c, realV disc, realV *t0, realV *t1) {
    realV q = -(b + copysign(sqrt(disc), b));
    realV r0 = c / q, r1 = q / a;
    maskV flat = q == R(0.0);
    r0 = select(r0, -b / a, flat);
    r1 = select(r1, r0, flat);
    *t0 = fmin(r0, r1);
    *t1 = fmax(r0, r1);
}

inline maskV sphere_span_v(__global const real *s, V3 o, V3 d, realV *t0, realV *t1) {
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
    stable_roots_v((realV)(R(1.0)), b, c, disc, t0, t1);
    return disc > R(0.0);
}

inline maskV box_span_v(__global const real *s, V3 o, V3 d, realV *t0, realV *t1, intV *f0, intV *f1) {
    V3 q = v3sub(o, v3b(load3(s)));
    realV enter = -BIG, leave = BIG;
    intV fin = 0, fout = 1;
    maskV ok = (maskV)(-1);
    for (int i = 0; i < 3; ++i) {
        real3 row = load3(s + 3 + 3 * i);
        realV a = v3dotb(row, q), b = v3dotb(row, d);
        maskV parallel = b == R(0.0);
        ok &= ~(parallel & (a < R(0.0) | a > R(1.0)));
        realV ta = -a / b, tb = (R(1.0) - a) / b;
        maskV swap = ta > tb;
        realV lo = select(ta, tb, swap), hi = select(tb, ta, swap);
        intV fa = select((intV)(2 * i), (intV)(2 * i + 1), IM(swap));
        intV fb = select((intV)(2 * i + 1), (intV)(2 * i), IM(swap));
        maskV in = ~parallel & (lo > enter), out = ~parallel & (hi < leave);
        enter = select(enter, lo, in);
        fin = select(fin, fa, IM(in));
        leave = select(leave, hi, out);
        fout = select(fout, fb, IM(out));
    }
    *t0 = enter; *t1 = leave; *f0 = fin; *f1 = fout;
    return ok & (enter < leave);
}

inline V3 to_local_v(__global const real *s, V3 p) {
    return v3(v3dotb(load3(s + 3), p), v3dotb(load3(s + 6), p), v3dotb(load3(s + 9), p));
}

inline maskV cap_slab_v(realV oz, realV dz, real h, realV *t0, realV *t1, intV *f0, intV *f1) {
    maskV flat = dz == R(0.0);
    realV ta = -oz / dz, tb = (h - oz) / dz;
    maskV up = ta < tb;
    *t0 = select(select(tb, ta, up), (realV)(-BIG), flat);
    *t1 = select(select(ta, tb, up), (realV)(BIG), flat);
    *f0 = select((intV)(2), (intV)(1), IM(up | flat));
    *f1 = select((intV)(1), (intV)(2), IM(up | flat));
    return ~(flat & (oz < R(0.0) | oz > h));
}

inline maskV cylinder_span_v(__global const real *s, V3 o, V3 d, realV *t0, realV *t1, intV *f0, intV *f1) {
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

inline maskV cone_span_v(__global const real *s, V3 o, V3 d, realV *t0, realV *t1, intV *f0, intV *f1) {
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
    realV disc = b * b - a * c;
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

inline maskV halfspace_span_v(__global const real *s, V3 o, V3 d, realV *t0, realV *t1) {
    real3 n = load3(s);
    realV so = v3dotb(n, o) + s[3], sd = v3dotb(n, d);
    maskV parallel = sd == R(0.0);
    realV t = -so / sd;
    maskV entering = sd < R(0.0);
    *t0 = select(select((realV)(-BIG), t, entering), (realV)(-BIG), parallel);
    *t1 = select(select(t, (realV)(BIG), entering), (realV)(BIG), parallel);
    return ~(parallel & (so > R(0.0)));
}

inline maskV polygon_hit_v(__global const real *s, V3 o, V3 d, realV tmin, realV tmax, realV *t) {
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

/* Slab test of the packet against a box within [lo, hi] per lane (csg.cl: hits_bounds). */
inline maskV hits_bounds_v(__global const real *bb, V3 o, V3 d, realV lo, realV hi) {
    realV oo[3] = {o.x, o.y, o.z}, dd[3] = {d.x, d.y, d.z};
    maskV ok = (maskV)(-1);
    for (int k = 0; k < 3; ++k) {
        real mn = bb[k], mx = bb[3 + k];
        maskV parallel = dd[k] == R(0.0);
        ok &= ~(parallel & (oo[k] < mn | oo[k] > mx));
        realV ta = (mn - oo[k]) / dd[k], tb = (mx - oo[k]) / dd[k];
        lo = select(fmax(lo, fmin(ta, tb)), lo, parallel);
        hi = select(fmin(hi, fmax(ta, tb)), hi, parallel);
        ok &= ~(lo > hi);
    }
    return ok;
}
