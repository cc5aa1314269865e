/* cone.cl: span and normal of a closed cone in any orientation (project reading of
 * thesis 2 and 5: apex at LOC, base disc at LOC - HEIGHT * axis).
 * data: base centre xyz, frame u, v, w (w the unit axis towards the apex), base radius, height.
 * Local z runs from the base (0) to the apex (h). Surface ids: 0 side, 1 base disc. */

inline int cone_span(__global const real *s, real3 o, real3 d, real *t0, real *t1, int *f0, int *f1) {
    real3 lo = to_local(s, o - load3(s)), ld = to_local(s, d);
    real r = s[12], h = s[13];
    real zs0, zs1; int zf0, zf1;
    if (!cap_slab(lo.z, ld.z, h, &zs0, &zs1, &zf0, &zf1)) return 0;
    /* inside the double cone: x^2 + y^2 - k^2 w^2 <= 0 with w = h - z, k = r / h */
    real k2 = (r / h) * (r / h);
    real w0 = h - lo.z;
    real a = ld.x * ld.x + ld.y * ld.y - k2 * ld.z * ld.z;
    real b = lo.x * ld.x + lo.y * ld.y + k2 * w0 * ld.z;
    real c = lo.x * lo.x + lo.y * lo.y - k2 * w0 * w0;
    real lo0 = -BIG, hi0 = BIG, lo1 = BIG, hi1 = -BIG; /* up to two pieces */
    if (a == R(0.0)) {
        if (b == R(0.0)) { if (c > R(0.0)) return 0; }
        else if (b > R(0.0)) hi0 = -c / (R(2.0) * b);
        else lo0 = -c / (R(2.0) * b);
    } else {
        /* b^2 - a c without its cancellation: with P = (x, y, k w) and D = (dx, dy, -k dz)
         * under the metric diag(1, 1, -1), (P.D)^2 - (P.P)(D.D) = L_xw^2 + L_yw^2 - L_xy^2
         * for the bivector L = P ^ D (Lagrange's identity, signed). Its terms are of the size
         * of |o| |d|, not |o|^2 |d|^2: the naive form lost ~1e-11 of a hit 600 units away
         * and a cone's lit side shadowed itself (OpenSCAD's example019, docs/corpus.md). */
        real lx = lo.x * ld.z + w0 * ld.x, ly = lo.y * ld.z + w0 * ld.y, lxy = lo.x * ld.y - lo.y * ld.x;
        real disc = k2 * (lx * lx + ly * ly) - lxy * lxy;
        if (a > R(0.0)) {
            if (!(disc > R(0.0))) return 0;
            stable_roots(a, b, c, disc, &lo0, &hi0);
        } else if (disc > R(0.0)) {
            real r0, r1;
            stable_roots(a, b, c, disc, &r0, &r1);
            hi0 = r0; lo1 = r1; hi1 = BIG; /* (-inf, r0] and [r1, inf): one per nappe */
        } /* else inside the double cone everywhere along the line */
    }
    /* the slab 0 <= z <= h keeps one nappe: take the piece that overlaps it */
    real a0 = fmax(lo0, zs0), a1 = fmin(hi0, zs1);
    real b0 = fmax(lo1, zs0), b1 = fmin(hi1, zs1);
    real e0, e1;
    if (a1 - a0 >= b1 - b0) { e0 = a0; e1 = a1; }
    else { e0 = b0; e1 = b1; }
    if (!(e0 < e1)) return 0;
    *t0 = e0; *t1 = e1;
    /* the apex end of the slab (id 2) only touches the tip: count it as the side */
    *f0 = (e0 == zs0 && zf0 == 1) ? 1 : 0;
    *f1 = (e1 == zs1 && zf1 == 1) ? 1 : 0;
#ifdef FAULT_CONE_EXIT
    *f1 = 1 - *f1;
#endif
    return 1;
}

inline real3 cone_normal(__global const real *s, real3 p, int surf) {
    if (surf == 1) return -load3(s + 9);
    real r = s[12], h = s[13];
    real3 lp = to_local(s, p - load3(s));
    real k2 = (r / h) * (r / h);
    return normalize(from_local(s, (real3)(lp.x, lp.y, k2 * (h - lp.z))));
}
