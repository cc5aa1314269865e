/* render.cl: TRACERAY (thesis 1 and the appendix) and the per-pixel kernel.
 *
 * One work item per pixel of the XRANGE x YRANGE window; SAMPLES x SAMPLES
 * stratified samples per pixel, box filtered (one sample: the pixel centre).
 * The ray tree of the thesis is followed iteratively: colour = sum over the levels of
 * REFLWGT^k * LOCLWGT * local_k, stopped at RDEPTH, when every channel of the weight
 * (MAXWGT * REFLWGT^k) is below MINWGT, at a lamp or on a miss (black background).
 */

/* POV-Ray's MAX_DISTANCE when emulated (else far is 0): is the hit of code at t along the
 * unit direction d dropped? Far sphere, plane and polygon hits are; cones' and cylinders'
 * limit is in the object space of the unit shape (radius and height 1: the ray parameter
 * there is t |M^-1 d|, POV-Ray cones.cpp:157-283). */
inline int beyond_far(const Geometry *g, real far, int code, real t, real3 d) {
    int prim = CODE_PRIM(code), kind = g->kinds[prim];
    real scale = R(0.0);
    if (kind == K_SPHERE || kind == K_HALFSPACE || kind == K_POLYGON) scale = R(1.0);
    if (kind == K_CYLINDER || kind == K_CONE) {
        __global const real *s = g->data + g->offsets[prim];
        real along = dot(d, load3(s + 9));
        real across = sqrt(fmax(R(1.0) - along * along, R(0.0)));
        scale = hypot(along / s[13], across / s[12]);
    }
    return t * scale > far;
}

/* The render kernel's arguments, one list for the one-ray kernel below and the packet
 * kernel (packet_render.cl): the host sets them alike (raycast._inputs, _run). */
#define RENDER_ARGS                                                                                  \
    __constant real *params, __global const int4 *prog, int prog_len, __global const int *kinds,     \
        __global const int *offsets, __global const real *data, __global const real *bounds,         \
        __global const int *polys, int n_polys, __global const real *mats, __global const real *lamps, \
        int n_lamps, __global const int *top, __global real *scratch_r, __global int *scratch_i,     \
        int i0, int j0, int win_w, int run_first, int count, int stride, __global float *colour_out, \
        __global int *prim_out, __global int *surf_out, __global float *depth_out,                   \
        __global float *normal_out, __global uint *path_out

typedef struct {
    real t;
    int code; /* surface code, or -2 - lamp for a lamp, NO_SURFACE for a miss */
} Hit;

#ifndef PACKET

inline Hit nearest_hit(const Geometry *g, SpanStack *st, const Lighting *li, real3 o, real3 d) {
    Hit h;
    h.t = BIG;
    h.code = NO_SURFACE;
    real tmin = li->params[P_MIN_HIT]; /* 0, or POV-Ray's MIN_ISECT_DEPTH when emulated */
    trace_scene(g, st, o, d, tmin, &h.t, &h.code, MODE_NEAREST);
    real far = li->params[P_MAX_DIST];
    if (far > R(0.0) && h.code >= 0 && beyond_far(g, far, h.code, h.t, d)) { h.t = BIG; h.code = NO_SURFACE; }
#ifdef HAS_LAMPS
    /* lamps are spheres in the scene, visible to every traced ray (thesis 3); P_LAMP_SPHERES_OFF:
     * a renderer's model that draws no lamps (harness/renderers/model.py) */
    int lamp_spheres = li->params[P_LAMP_SPHERES_OFF] == R(0.0) ? li->n_lamps : 0;
    for (int k = 0; k < lamp_spheres; ++k) {
        real t0, t1;
        if (sphere_span(li->lamps + LAMP_STRIDE * k, o, d, &t0, &t1)) {
            real t = t0 > R(0.0) ? t0 : t1;
            /* a lamp is a sphere to POV-Ray too (looks_like): dropped beyond MAX_DISTANCE */
            if (t > tmin && t < h.t && !(far > R(0.0) && t > far)) {
                h.t = t;
                h.code = -2 - k;
            }
        }
    }
#endif
    return h;
}
#endif

/* The hit point, on the plane exactly for half-spaces. */
inline real3 hit_point(const Geometry *g, real3 o, real3 d, Hit h) {
    real3 p = o + h.t * d;
#ifdef HAS_HALFSPACE
    int prim = CODE_PRIM(h.code);
    if (g->kinds[prim] == K_HALFSPACE) p = halfspace_snap(g->data + g->offsets[prim], p);
#endif
    return p;
}

/* The point and normal of a hit on a surface (code >= 0) of the ray o + t d: the point
 * on the plane exactly for half-spaces; a polygon is a two-sided surface facing the ray
 * that hits it (as in POV-Ray); POV-Ray turns every normal towards the ray
 * (trace.cpp:464-467) where the thesis's reading keeps it outward: emulated on request
 * (harness only, with its shadow rule, shade.cl; P_POV_INSIDE 0 otherwise), it differs
 * where a ray meets a surface from inside its solid. */
inline void surface_at(const Geometry *g, __constant real *P, int code, real3 o, real3 d, real t, real3 *p,
                       real3 *n) {
    Hit h = {t, code};
    *p = hit_point(g, o, d, h);
    *n = surface_normal(g, code, *p);
#ifdef HAS_POLYGON
    if (g->kinds[CODE_PRIM(code)] == K_POLYGON && dot(*n, d) > R(0.0)) *n = -*n;
#endif
    if (P[P_POV_INSIDE] != R(0.0) && dot(*n, d) > R(0.0)) *n = -*n;
#ifdef FAULT_INWARD_NORMALS
    *n = -*n;
#endif
}

/* The AOVs of pixel k from its first hit (code, t, normal) and light path. */
inline void write_aovs(int k, int code, real t, real3 n, uint path, __global int *prim_out, __global int *surf_out,
                       __global float *depth_out, __global float *normal_out, __global uint *path_out) {
    if (code == NO_SURFACE) {
        prim_out[k] = -1; surf_out[k] = 0; depth_out[k] = 0.0f;
    } else if (code <= -2) {
        prim_out[k] = -2; surf_out[k] = -2 - code; depth_out[k] = (float)t;
    } else {
        prim_out[k] = CODE_PRIM(code); surf_out[k] = CODE_SURF(code); depth_out[k] = (float)t;
    }
    normal_out[3 * k + 0] = (float)n.x;
    normal_out[3 * k + 1] = (float)n.y;
    normal_out[3 * k + 2] = (float)n.z;
    path_out[k] = path;
}

#ifndef PACKET
inline real3 camera_ray(__constant real *P, real px, real py) {
    real x = ((px + P[P_PIXEL_DX]) / P[P_IMG_W] - R(0.5)) * P[P_PLANE_W];
    real y = (R(0.5) - (py + P[P_PIXEL_DY]) / P[P_IMG_H]) * P[P_PLANE_H];
    real flength = P[P_FLENGTH];
#ifdef FAULT_FLENGTH_DEFAULT
    flength = R(3.5);
#endif
    return normalize(flength * cload3(P + P_FORWARD) + x * cload3(P + P_RIGHT) + y * cload3(P + P_UP));
}

/* One step of the light-path signature: an FNV-1a style mix of a 32-bit word. */
inline uint path_mix(uint path, uint word) { return (path ^ word) * 0x01000193u; }

/* TRACERAY. `path` receives the ray tree's light-path signature: in its low 24 bits a hash
 * of what each level meets (surface code, lamp or miss) and which lamps' feelers are
 * blocked there (local_colour's events), in its high 8 bits the checker tile of each of the
 * first 8 levels. Where it changes between neighbouring pixels the picture has an edge no
 * ID map shows: a reflected silhouette, a shadow's edge, a tile's edge (the harness's
 * light-path band, harness/flags.py, which tells the two parts' edges from noise apart). */
inline real3 traceray(const Geometry *g, SpanStack *st, const Lighting *li, real3 o, real3 d, Hit *first,
                      real3 *first_normal, uint *path) {
    __constant real *P = li->params;
    real3 colour = (real3)(R(0.0), R(0.0), R(0.0));
    real3 through = (real3)(R(1.0), R(1.0), R(1.0));
    real3 weight = cload3(P + P_MAXWGT);
    uint hash = 0x811c9dc5u, tiles = 0u;
#ifdef FAULT_RDEPTH_THREE
    for (int depth = 1; depth <= min(RDEPTH_OF(P), 3); ++depth) {
#else
    for (int depth = 1; depth <= RDEPTH_OF(P); ++depth) {
#endif
        Hit h = nearest_hit(g, st, li, o, d);
        if (depth == 1) { *first = h; *first_normal = (real3)(R(0.0), R(0.0), R(0.0)); }
        hash = path_mix(hash, (uint)(h.code + 3));
        if (h.code == NO_SURFACE) break;
        if (h.code <= -2) { /* a lamp: its intensity, no reflection (DistEffect 0) */
            colour += through * cload3(P + P_LOCLWGT) * load3(li->lamps + LAMP_STRIDE * (-2 - h.code) + L_INTENS);
            break;
        }
        real3 p, n;
        surface_at(g, P, h.code, o, d, h.t, &p, &n);
        if (depth == 1) *first_normal = n;
        uint events = 0u;
        colour += through * cload3(P + P_LOCLWGT) * local_colour(g, st, li, CODE_PRIM(h.code), p, n, d, o, h.t, &events);
        hash = path_mix(hash, events & 0x7fffffffu);
        if (depth <= 8) tiles |= (events >> 31) << (depth - 1);
#ifdef HAS_REFLECTION
        if (!reflect_step(P, depth, p, n, h.t, &o, &d, &through, &weight)) break;
#else
        break;
#endif
    }
    *path = (hash & 0xffffffu) | (tiles << 24);
    return colour;
}

inline uint hash3(uint a, uint b, uint c) {
    uint h = a * 0x8da6b343u ^ b * 0xd8163841u ^ c * 0xcb1ab31fu;
    h ^= h >> 16; h *= 0x7feb352du; h ^= h >> 15; h *= 0x846ca68bu; h ^= h >> 16;
    return h;
}

/* One work item per pixel of a run of `count` pixels of the window, from its pixel
 * `run_first` in row-major order (the host launches the window in runs sized so that
 * the span scratch of a large tree fits its memory budget). */
__kernel void render(RENDER_ARGS) {
    int item = get_global_id(0);
    if (item >= count) return;
    int i = i0 + (run_first + item) % win_w, j = j0 + (run_first + item) / win_w;
    Geometry g = {prog, prog_len, kinds, offsets, data, bounds, polys, n_polys, params[P_CSG_TOL], top};
    Lighting li = {params, mats, lamps, n_lamps};
    SpanStack st;
#ifdef SPANS_GLOBAL
    span_stack_in(&st, scratch_r, scratch_i, (size_t)item);
#endif
    real3 eye = cload3(params + P_EYE);
    int pi = i;
#ifdef FAULT_CAMERA_SHIFT
    pi += 1;
#endif
    real3 sum = (real3)(R(0.0), R(0.0), R(0.0));
    Hit first;
    real3 first_n;
    uint path;
#if SAMPLES == 1
    sum = traceray(&g, &st, &li, eye, camera_ray(params, (real)pi + R(0.5), (real)j + R(0.5)), &first, &first_n,
                   &path);
#else
    for (int sy = 0; sy < SAMPLES; ++sy)
        for (int sx = 0; sx < SAMPLES; ++sx) {
            uint h = hash3((uint)i, (uint)j, (uint)(sy * SAMPLES + sx));
            real jx = (real)(h & 0xffffu) / R(65536.0), jy = (real)(h >> 16) / R(65536.0);
            real px = (real)pi + ((real)sx + jx) / (real)SAMPLES;
            real py = (real)j + ((real)sy + jy) / (real)SAMPLES;
            Hit hs;
            real3 ns;
            uint ps;
            sum += traceray(&g, &st, &li, eye, camera_ray(params, px, py), &hs, &ns, &ps);
        }
    sum /= (real)(SAMPLES * SAMPLES);
    /* the AOVs, when asked for (P_AOVS), come from the ray through the pixel centre */
    if (params[P_AOVS] != R(0.0))
        traceray(&g, &st, &li, eye, camera_ray(params, (real)pi + R(0.5), (real)j + R(0.5)), &first, &first_n, &path);
#endif
    int k = j * stride + i;
    colour_out[3 * k + 0] = (float)sum.x;
    colour_out[3 * k + 1] = (float)sum.y;
    colour_out[3 * k + 2] = (float)sum.z;
    if (params[P_AOVS] != R(0.0))
        write_aovs(k, first.code, first.t, first_n, path, prim_out, surf_out, depth_out, normal_out, path_out);
}
#endif
