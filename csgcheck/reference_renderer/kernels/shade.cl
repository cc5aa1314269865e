/* shade.cl: the local colour GETLOCLCOL (thesis ch. 3, 4 and the appendix), read as
 * intended (thesis.md 3): outward normals, L from the point to the lamp, shadow feelers
 * towards the lamp, Blinn's half vector H = normalize(L - dir).
 *
 *   ambient   AMBIENT * AMBRFL * tile
 *   per lamp  lit when the feeler reaches the lamp's sphere unobstructed and N.L > 0:
 *             diffuse  (N.L) * DIFRFL * tile * INTENS
 *             specular (N.H)^GLOSS * SPCRFL * INTENS when N.H > SPECULAR_CUT
 *             (0.6 for --specular thesis, 0 for --specular blinn)
 * tile is TILE1 or TILE2 for a CHECKER material (project reading: a 3-D checker of
 * cubes of side 1/TILE, TILE1 where the index sum is even), white otherwise.
 *
 * `events` collects the discrete decisions of one hit, for the light-path AOV (render.cl
 * traceray): bit k % 31 when lamp k faces the point but its feeler is blocked, bit 31 the
 * tile.
 */

/* the material record (M_*, MAT_STRIDE) and the lamp record (L_*, LAMP_STRIDE): defines
 * generated from csgcheck/reference_renderer/layout.py */

typedef struct {
    __constant real *params;
    __global const real *mats;
    __global const real *lamps;
    int n_lamps;
} Lighting;

/* Rounding-error bound of a hit point p = o + t d per component (pbrt-v4's error bounds,
 * RT Gems ch. 6): ulps * eps * (|o| + |t d| + |p|), plus offset_abs (a tiny fraction of
 * the scene's size) for coordinates near zero. Secondary rays are offset by a generous
 * OFFSET_ULPS; the checker's boundary rule needs only the few ulps of the point itself
 * (CHECKER_ULPS: a wider margin moves every tile edge of fp32 by as much). */
#define OFFSET_ULPS R(64.0)
#define CHECKER_ULPS R(4.0)
inline real3 hit_error(real3 p, real3 o, real t, real3 d, real offset_abs, real ulps) {
    return (ulps * REAL_EPS) * (fabs(o) + fabs(t * d) + fabs(p)) + offset_abs;
}

/* The checker's tile at p (project reading: a 3-D checker of cubes of side 1/TILE,
 * TILE1 where the index sum is even). A hit within its rounding error `err` of a cube
 * boundary takes the cube on the + side of each axis: the rule of POV-Ray's checker,
 * floor(x + 1e-10) per axis (povray.md; POV-Ray source/core/material/pattern.cpp),
 * with the tolerance widened to this precision's error. Without it, a face lying on a
 * boundary (a box face at a multiple of 1/TILE) speckles with both tiles, each pixel
 * deciding by the rounding of its hit point. */
inline real3 tile_colour(__global const real *m, real3 p, real3 err, uint *events) {
#ifdef HAS_CHECKER
    if (m[M_CHECKER] != R(0.0)) {
#ifdef FAULT_CHECKER_SIZE
        real3 q = floor((p + err) * (R(0.5) * m[M_TILE]));
#else
        real3 q = floor((p + err) * m[M_TILE]);
#endif
        int parity = ((int)(q.x + q.y + q.z)) & 1;
#ifdef FAULT_CHECKER_PARITY
        parity ^= 1;
#endif
        *events |= (uint)parity << 31;
        return parity ? load3(m + M_TILE2) : load3(m + M_TILE1);
    }
#endif
    return (real3)(R(1.0), R(1.0), R(1.0));
}

/* A secondary ray's origin moved off the surface by the error bound of the hit point
 * (pbrt-v4 OffsetRayOrigin), then one more ulp away from it (RT Gems ch. 6,
 * Waechter and Binder), instead of a fixed epsilon. err_scale * (|o| + |t d| + |p|)
 * bounds the rounding error of p = o + t d per component; offset_abs (a tiny fraction
 * of the scene's size) covers coordinates near zero. */
inline real3 offset_origin(real3 p, real3 n, real3 o, real t, real3 d, real offset_abs) {
#ifdef FAULT_NO_OFFSET
    return p;
#else
    real3 err = hit_error(p, o, t, d, offset_abs, OFFSET_ULPS);
    real3 q = p + dot(fabs(n), err) * n;
    q.x = nextafter(q.x, n.x > R(0.0) ? BIG : -BIG);
    q.y = nextafter(q.y, n.y > R(0.0) ? BIG : -BIG);
    q.z = nextafter(q.z, n.z > R(0.0) ? BIG : -BIG);
    return q;
#endif
}

/* A lamp's intensity and the specular cut, as both tracers use them (the planted faults
 * of the lamp term live here, once). */
inline real3 lamp_intensity(__global const real *lamp) {
    real3 intens = load3(lamp + L_INTENS);
#ifdef FAULT_LAMP_GREY
    intens = (real3)((intens.x + intens.y + intens.z) / R(3.0));
#endif
    return intens;
}

inline real specular_cut(__constant real *P) {
    real cut = P[P_SPECULAR_CUT]; /* the thesis's 0.6, or 0 for plain Blinn (a run-time choice) */
#ifdef FAULT_CUT_LOW
    if (cut > R(0.0)) cut = R(0.45);
#endif
#ifdef FAULT_CUT_HIGH
    if (cut > R(0.0)) cut = R(0.75);
#endif
    return cut;
}

#ifdef FAULT_SHADOW_SHIFT
/* Planted fault (reference_renderer/faults.py): p moved FAULT_SHADOW_SHIFT pixels' footprint
 * at its distance from the eye along the surface towards the camera's right, so that the
 * shadow feelers' edges move that far on screen and nothing else does. */
inline real3 fault_screen_shift(__constant real *P, real3 p, real3 n) {
    real3 right = cload3(P + P_RIGHT);
    real3 along = right - dot(right, n) * n;
    real len = length(along);
    real foot = length(p - cload3(P + P_EYE)) * P[P_PLANE_W] / (P[P_IMG_W] * P[P_FLENGTH]);
    return len > R(1e-3) ? p + ((real)(FAULT_SHADOW_SHIFT) * foot / len) * along : p;
}
#endif

#ifndef PACKET /* the packet tracer's is packet_render.cl's local_colour_v */
inline real3 local_colour(const Geometry *g, SpanStack *st, const Lighting *li, int prim, real3 p,
                          real3 n, real3 dir, real3 ray_o, real t, uint *events) {
    __global const real *m = li->mats + MAT_STRIDE * prim;
    real3 tile = tile_colour(m, p, hit_error(p, ray_o, t, dir, li->params[P_OFFSET_ABS], CHECKER_ULPS), events);
    real3 colour = (real3)(R(0.0), R(0.0), R(0.0));
#ifndef NO_AMBIENT
    if (li->params[P_AMBIENT_OFF] == R(0.0)) colour = cload3(li->params + P_AMBIENT) * load3(m + M_AMB) * tile;
#endif
#ifdef HAS_LAMPS
    real3 origin = offset_origin(p, n, ray_o, t, dir, li->params[P_OFFSET_ABS]);
#ifdef FAULT_SHADOW_SHIFT
    origin = fault_screen_shift(li->params, origin, n);
#endif
    for (int k = 0; k < li->n_lamps; ++k) {
        __global const real *lamp = li->lamps + LAMP_STRIDE * k;
        real3 to_lamp = load3(lamp + L_LOC) - p;
        real dist = length(to_lamp);
        real3 l = to_lamp / dist;
        real cosang = dot(n, l);
        if (!(cosang > R(0.0))) continue;
#if defined(HAS_SHADOWS) && !defined(NO_SHADOWS)
        if (li->params[P_SHADOWS_OFF] == R(0.0)) { /* the feelers, unless left out at run time */
            /* shadow feeler: lit if it reaches the lamp's sphere unobstructed */
            real3 towards = normalize(load3(lamp + L_LOC) - origin);
            real reach = length(load3(lamp + L_LOC) - origin) - lamp[L_RADIUS];
#ifdef FAULT_SHADOW_PAST_LAMP
            reach = BIG;
#endif
            /* POV-Ray's tolerances when emulated (P_SHADOW_TOL > 0, harness only): blockers
             * nearer than them to the point or the lamp are ignored, except the point's own
             * primitive within a few times the hit point's rounding error (a
             * self-intersection is the reference's own error, which the emulation must not
             * hide) */
            real near = fmax(li->params[P_SHADOW_TOL], li->params[P_MIN_HIT]);
            reach -= li->params[P_SHADOW_TOL];
            int code, blocked = 0;
            if (near > R(0.0)) {
                real t_self = fmin(near, R(4.0) * length(hit_error(p, ray_o, t, dir, li->params[P_OFFSET_ABS], OFFSET_ULPS)));
                int self = NO_SURFACE;
                trace_scene(g, st, origin, towards, R(0.0), &t_self, &self, MODE_NEAREST);
                blocked = self != NO_SURFACE && CODE_PRIM(self) == prim;
            }
            /* POV-Ray's rule when emulated: only surfaces crossed block (csg.cl, MODE_CROSSING) */
            int mode = li->params[P_POV_INSIDE] != R(0.0) ? MODE_CROSSING : MODE_ANY;
            if (!blocked && reach > near) blocked = trace_scene(g, st, origin, towards, near, &reach, &code, mode);
            if (blocked) {
                *events |= 1u << (k % 31); /* lamp k faced but shadowed (bit 31: the checker's tile) */
                continue;
            }
        }
#endif
        real3 intens = lamp_intensity(lamp);
        colour += cosang * load3(m + M_DIF) * tile * intens;
        real3 h = normalize(l - dir);
        real index = dot(n, h);
        real cut = specular_cut(li->params);
        if (index > cut) {
            real gloss = m[M_GLOSS];
#ifdef FAULT_GLOSS_PLUS_ONE
            gloss += R(1.0);
#endif
            colour += pow(index, gloss) * load3(m + M_SPC) * intens;
        }
    }
#endif
    return colour;
}
#endif
