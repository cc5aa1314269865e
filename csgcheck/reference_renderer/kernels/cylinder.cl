/* cylinder.cl: span and normal of a closed cylinder in any orientation
 * (project reading of thesis 2: caps included).
 * data: base centre xyz, frame u, v, w (w the unit axis), radius, height (14 reals).
 * Surface ids: 0 side, 1 base cap (w = 0), 2 top cap (w = h). */

inline int cylinder_span(__global const real *s, real3 o, real3 d, real *t0, real *t1, int *f0, int *f1) {
    real3 lo = to_local(s, o - load3(s)), ld = to_local(s, d);
    real r = s[12], h = s[13];
    real zs0, zs1; int zf0, zf1;
    if (!cap_slab(lo.z, ld.z, h, &zs0, &zs1, &zf0, &zf1)) return 0;
    real a = ld.x * ld.x + ld.y * ld.y;
    real s0 = -BIG, s1 = BIG;
    if (a == R(0.0)) {
        if (lo.x * lo.x + lo.y * lo.y > r * r) return 0;
    } else {
        real b = lo.x * ld.x + lo.y * ld.y;
        /* b^2 - a c = a r^2 - (o x d)_z^2: no cancellation for distant rays */
        real cr = lo.x * ld.y - lo.y * ld.x;
        real disc = a * r * r - cr * cr;
        if (!(disc > R(0.0))) return 0;
        stable_roots(a, b, lo.x * lo.x + lo.y * lo.y - r * r, disc, &s0, &s1);
    }
    /* intersect the side's span with the slab's */
    if (s0 >= zs0) { *t0 = s0; *f0 = 0; } else { *t0 = zs0; *f0 = zf0; }
    if (s1 <= zs1) { *t1 = s1; *f1 = 0; } else { *t1 = zs1; *f1 = zf1; }
    return *t0 < *t1;
}

inline real3 cylinder_normal(__global const real *s, real3 p, int surf) {
    if (surf == 1) return -load3(s + 9);
    if (surf == 2) return load3(s + 9);
    real3 lp = to_local(s, p - load3(s));
    return normalize(from_local(s, (real3)(lp.x, lp.y, R(0.0))));
}
