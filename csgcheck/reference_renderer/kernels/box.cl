/* box.cl: span and normal of the parallelepiped {LOC + a V1 + b V2 + c V3 : a, b, c in [0, 1]}
 * by slabs in the V1, V2, V3 frame (project reading of thesis 5).
 * data: LOC xyz, then the rows of box_from_world = inverse of the matrix with
 * columns V1, V2, V3 (9). Surface ids: 2i for the face a_i = 0, 2i + 1 for a_i = 1. */

inline int box_span(__global const real *s, real3 o, real3 d, real *t0, real *t1, int *f0, int *f1) {
    real3 q = o - load3(s);
    real enter = -BIG, leave = BIG;
    int fin = 0, fout = 1;
    for (int i = 0; i < 3; ++i) {
        real3 row = load3(s + 3 + 3 * i);
        real a = dot(row, q), b = dot(row, d);
        if (b == R(0.0)) {
            /* parallel to the slab: in it or not; no 0 * inf NaN */
            if (a < R(0.0) || a > R(1.0)) return 0;
            continue;
        }
        real ta = -a / b, tb = (R(1.0) - a) / b;
        int fa = 2 * i, fb = 2 * i + 1;
        if (ta > tb) { real t = ta; ta = tb; tb = t; int f = fa; fa = fb; fb = f; }
        if (ta > enter) { enter = ta; fin = fa; }
        if (tb < leave) { leave = tb; fout = fb; }
    }
    if (!(enter < leave)) return 0;
    *t0 = enter; *t1 = leave; *f0 = fin; *f1 = fout;
    return 1;
}

inline real3 box_normal(__global const real *s, real3 p, int surf) {
    real3 row = load3(s + 3 + 3 * (surf >> 1));
    /* the gradient of a_i points out of the face a_i = 1 whatever the handedness */
    return normalize((surf & 1) ? row : -row);
}
