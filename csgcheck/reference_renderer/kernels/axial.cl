/* axial.cl: helpers shared by the cylinder and the cone: the local frame of a solid of
 * revolution (base centre, unit vectors u, v, w with w the axis) and the slab between
 * its end planes. data: base centre xyz, u, v, w, then the kind's own values. */

inline real3 to_local(__global const real *s, real3 p) {
    return (real3)(dot(load3(s + 3), p), dot(load3(s + 6), p), dot(load3(s + 9), p));
}

inline real3 from_local(__global const real *s, real3 p) {
    return p.x * load3(s + 3) + p.y * load3(s + 6) + p.z * load3(s + 9);
}

/* Span of the slab 0 <= z <= h along the local ray; ids 1 (z = 0) and 2 (z = h). */
inline int cap_slab(real oz, real dz, real h, real *t0, real *t1, int *f0, int *f1) {
    if (dz == R(0.0)) {
        if (oz < R(0.0) || oz > h) return 0;
        *t0 = -BIG; *t1 = BIG; *f0 = 1; *f1 = 2;
        return 1;
    }
    real ta = -oz / dz, tb = (h - oz) / dz;
    if (ta < tb) { *t0 = ta; *t1 = tb; *f0 = 1; *f1 = 2; }
    else { *t0 = tb; *t1 = ta; *f0 = 2; *f1 = 1; }
    return 1;
}

