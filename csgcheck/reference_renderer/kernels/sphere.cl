/* sphere.cl: span and normal of a sphere (thesis 2; RT Gems ch. 7).
 * data: centre xyz, radius. One surface, id 0. */

inline int sphere_span(__global const real *s, real3 o, real3 d, real *t0, real *t1) {
    real3 f = o - load3(s);
    real r = s[3];
    real b = dot(f, d);
#ifdef FAULT_NAIVE_SPHERE
    /* textbook b^2 - c, kept only for the stability study */
    real c = dot(f, f) - r * r;
    real disc = b * b - c;
#else
    /* RT Gems ch. 7 eq. 8: the discriminant from the ray-to-centre distance */
    real3 l = f - b * d;
    real disc = r * r - dot(l, l);
    real c = dot(f, f) - r * r;
#endif
    if (!(disc > R(0.0))) return 0; /* tangent rays miss (thesis 2) */
    stable_roots(R(1.0), b, c, disc, t0, t1);
    return 1;
}

inline real3 sphere_normal(__global const real *s, real3 p, int surf) {
    return normalize(p - load3(s));
}
