/* polygon.cl: a planar polygon surface (thesis 2): hit its plane, project to 2-D by
 * dropping the largest normal component, move the hit to the origin and count the
 * crossings of the +U axis with the edges (even-odd rule).
 * data: unit normal xyz, d, dropped axis, vertex count n, then n (u, v) pairs. */

inline int polygon_hit(__global const real *s, real3 o, real3 d, real tmin, real tmax, real *t) {
    real3 n = load3(s);
    real sd = dot(n, d);
    if (sd == R(0.0)) return 0;
    real th = -(dot(n, o) + s[3]) / sd;
    if (!(th > tmin && th < tmax)) return 0;
    real3 p = o + th * d;
    int drop = (int)s[4], count = (int)s[5];
    real pu = drop == 0 ? p.y : p.x, pv = drop == 2 ? p.y : p.z;
    int crossings = 0;
    __global const real *v = s + 6;
    for (int i = 0; i < count; ++i) {
        int j = (i + 1 == count) ? 0 : i + 1;
        real u0 = v[2 * i] - pu, v0 = v[2 * i + 1] - pv;
        real u1 = v[2 * j] - pu, v1 = v[2 * j + 1] - pv;
        /* the edge crosses the +U axis when its ends lie on opposite sides of v = 0 */
        if ((v0 < R(0.0)) != (v1 < R(0.0))) {
            real u = u0 - v0 * (u1 - u0) / (v1 - v0);
            if (u > R(0.0)) ++crossings;
        }
    }
    if (crossings & 1) { *t = th; return 1; }
    return 0;
}
