/* reflect.cl: mirror reflection of the ray tree (thesis 1, 4.5); compiled in only for
 * scenes with RDEPTH > 1. */

/* Continue the ray tree from hit p with normal n: returns 0 when it stops (depth limit,
 * or every channel of the weight below MINWGT), else sets the reflected ray and weights.
 * R = I - 2 (N . I) N, traced with weight * REFLWGT (thesis 4.5). */
inline int reflect_step(__constant real *P, int depth, real3 p, real3 n, real t, real3 *o, real3 *d,
                        real3 *through, real3 *weight) {
    real3 minw = cload3(P + P_MINWGT);
    if (depth == RDEPTH_OF(P) || ((*weight).x < minw.x && (*weight).y < minw.y && (*weight).z < minw.z)) return 0;
    real3 r = *d - R(2.0) * dot(*d, n) * n;
#ifdef FAULT_REFLECT_SHIFT /* planted fault: turned FAULT_REFLECT_SHIFT pixels' angle to the right */
    r += ((real)(FAULT_REFLECT_SHIFT) * P[P_PLANE_W] / (P[P_IMG_W] * P[P_FLENGTH])) * cload3(P + P_RIGHT);
#endif
    real3 side = dot(r, n) >= R(0.0) ? n : -n;
    *o = offset_origin(p, side, *o, t, *d, P[P_OFFSET_ABS]);
    *d = normalize(r);
    *through *= cload3(P + P_REFLWGT);
    *weight *= cload3(P + P_REFLWGT);
    return 1;
}
