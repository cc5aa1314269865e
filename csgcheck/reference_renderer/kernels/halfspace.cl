/* halfspace.cl: the ground z <= 0 (thesis 2) and PLANE half-spaces n . p + d <= 0.
 * data: unit normal xyz, d. One surface, id 0. */

inline int halfspace_span(__global const real *s, real3 o, real3 d, real *t0, real *t1) {
    real3 n = load3(s);
    real so = dot(n, o) + s[3], sd = dot(n, d);
    if (sd == R(0.0)) {
        if (so > R(0.0)) return 0;
        *t0 = -BIG; *t1 = BIG;
        return 1;
    }
    real t = -so / sd;
    if (sd < R(0.0)) { *t0 = t; *t1 = BIG; } /* entering */
    else { *t0 = -BIG; *t1 = t; }          /* leaving */
    return 1;
}

inline real3 halfspace_normal(__global const real *s, real3 p, int surf) { return load3(s); }

/* The hit point moved exactly onto the plane (the ground's checker needs z == 0). */
inline real3 halfspace_snap(__global const real *s, real3 p) {
    real3 n = load3(s);
    if (n.x == R(0.0) && n.y == R(0.0)) { p.z = -s[3] / n.z; return p; }
    return p - (dot(n, p) + s[3]) * n;
}
