/* packet_render.cl: TRACERAY and GETLOCLCOL (render.cl, shade.cl, reflect.cl) for a
 * packet of LANES pixels per work item (issue 13), with the scene's trace_packet.
 *
 * Lanes follow render.cl's ray tree each on its own: a lane leaves the loop on a miss, a
 * lamp or the end of its tree, and the packet stops when no lane goes on. What a hit
 * shows (point, normal, material, checker tile) is worked out one primitive at a time
 * over the lanes that hit it, so that the kind, data and material are uniform there (a
 * coherent packet meets few primitives); the rest (camera rays, lamps, feelers, Blinn's
 * terms, reflection) runs on whole packets. Shadow feelers are any-hit packet queries: a
 * lane drops out at its first blocker and the feeler stops when every lane is decided,
 * and a solid is skipped when no lane's feeler meets its box between the point and the
 * lamp (packet.py).
 */

#define TILE_H (LANES / PACKET_TILE_W)

PACKET_INLINE V3 camera_ray_v(__constant real *P, realV px, realV py) {
    realV x = ((px + P[P_PIXEL_DX]) / P[P_IMG_W] - R(0.5)) * P[P_PLANE_W];
    realV y = (R(0.5) - (py + P[P_PIXEL_DY]) / P[P_IMG_H]) * P[P_PLANE_H];
    real flength = P[P_FLENGTH];
#ifdef FAULT_FLENGTH_DEFAULT
    flength = R(3.5);
#endif
    V3 f = v3b(flength * cload3(P + P_FORWARD));
    return v3norm(v3add(v3add(f, v3scale(x, v3b(cload3(P + P_RIGHT)))), v3scale(y, v3b(cload3(P + P_UP)))));
}

PACKET_INLINE uintV path_mix_v(uintV path, uintV word) { return (path ^ word) * 0x01000193u; }

PACKET_INLINE uintV hash3_v(uintV a, uintV b, uint c) {
    uintV h = a * 0x8da6b343u ^ b * 0xd8163841u ^ c * 0xcb1ab31fu;
    h ^= h >> 16; h *= 0x7feb352du; h ^= h >> 15; h *= 0x846ca68bu; h ^= h >> 16;
    return h;
}

/* render.cl's nearest_hit for the lanes of `live`: the hit's ray parameter, and its
 * surface code in *code (a lamp -2 - k, NO_SURFACE for a miss or a lane not live). */
PACKET_INLINE realV nearest_hit_v(const Geometry *g, const Lighting *li, V3 o, V3 d, maskV live, intV *code) {
    realV t = BIG;
    intV c = NO_SURFACE;
    real tmin = li->params[P_MIN_HIT];
    trace_packet(g, o, d, (realV)(tmin), &t, &c, MODE_NEAREST, live, 0);
    real far = li->params[P_MAX_DIST];
    if (far > R(0.0)) { /* POV-Ray's MAX_DISTANCE when emulated: lane by lane */
        real ts[LANES], dx[LANES], dy[LANES], dz[LANES];
        int cs[LANES];
        vstoreR(t, 0, ts); vstoreI(c, 0, cs);
        vstoreR(d.x, 0, dx); vstoreR(d.y, 0, dy); vstoreR(d.z, 0, dz);
        for (int k = 0; k < LANES; ++k)
            if (cs[k] >= 0 && beyond_far(g, far, cs[k], ts[k], (real3)(dx[k], dy[k], dz[k]))) {
                ts[k] = BIG; cs[k] = NO_SURFACE;
            }
        t = vloadR(0, ts); c = vloadI(0, cs);
    }
#ifdef HAS_LAMPS /* render.cl's nearest_hit */
    int lamp_spheres = li->params[P_LAMP_SPHERES_OFF] == R(0.0) ? li->n_lamps : 0;
    for (int k = 0; k < lamp_spheres; ++k) {
        realV t0, t1;
        maskV h = live & sphere_span_v(li->lamps + LAMP_STRIDE * k, o, d, &t0, &t1);
        realV tl = select(t1, t0, t0 > R(0.0));
        maskV nearer = h & (tl > tmin) & (tl < t);
        if (far > R(0.0)) nearer &= ~(tl > far);
        t = select(t, tl, nearer);
        c = select(c, (intV)(-2 - k), IM(nearer));
    }
#endif
    *code = c;
    return t;
}

/* shade.cl's hit_error and offset_origin on packets. */
PACKET_INLINE V3 hit_error_v(V3 p, V3 o, realV t, V3 d, real offset_abs, real ulps) {
    V3 e = v3add(v3add(v3abs(o), v3abs(v3scale(t, d))), v3abs(p));
    return v3add(v3scale((realV)(ulps * REAL_EPS), e), v3b((real3)(offset_abs)));
}

PACKET_INLINE V3 offset_origin_v(V3 p, V3 n, V3 o, realV t, V3 d, real offset_abs) {
#ifdef FAULT_NO_OFFSET
    return p;
#else
    V3 err = hit_error_v(p, o, t, d, offset_abs, OFFSET_ULPS);
    V3 q = v3add(p, v3scale(v3dot(v3abs(n), err), n));
    q.x = nextafter(q.x, select((realV)(-BIG), (realV)(BIG), n.x > R(0.0)));
    q.y = nextafter(q.y, select((realV)(-BIG), (realV)(BIG), n.y > R(0.0)));
    q.z = nextafter(q.z, select((realV)(-BIG), (realV)(BIG), n.z > R(0.0)));
    return q;
#endif
}

/* What a hit shows: point, normal, checker tile (and its event bit) and reflectances
 * (render.cl's surface_at, shade.cl's tile_colour and material record). The lanes are
 * taken one primitive at a time, so that the primitive's kind, data and material are the
 * same in every lane it covers: a coherent packet meets few primitives. */
typedef struct {
    V3 p, n, tile, amb, dif, spc;
    realV gloss;
    uintV events;
} SurfaceV;

/* The lowest lane of `m` (one of them is set). */
PACKET_INLINE int first_lane(maskV m) {
    int on[LANES];
    vstoreI(IM(m), 0, on);
    int k = 0;
    while (k < LANES - 1 && !on[k]) ++k;
    return k;
}

/* render.cl's surface_at on primitive prim, for the lanes that hit it (the other lanes'
 * values are meaningless). */
PACKET_CALL void surface_of(const Geometry *g, __constant real *P, int prim, intV code, V3 o, V3 d, realV t, V3 *p,
                            V3 *n) {
    __global const real *s = g->data + g->offsets[prim];
    int kind = g->kinds[prim];
    intV surf = (code >> 1) & 7;
    *p = v3add(o, v3scale(t, d));
    *n = v3b((real3)(R(0.0), R(0.0), R(1.0)));
    switch (kind) {
#ifdef HAS_SPHERE
    case K_SPHERE: *n = sphere_normal_v(s, *p); break;
#endif
#ifdef HAS_BOX
    case K_BOX: *n = box_normal_v(s, surf); break;
#endif
#ifdef HAS_CYLINDER
    case K_CYLINDER: *n = cylinder_normal_v(s, *p, surf); break;
#endif
#ifdef HAS_CONE
    case K_CONE: *n = cone_normal_v(s, *p, surf); break;
#endif
#ifdef HAS_HALFSPACE
    case K_HALFSPACE: *p = halfspace_snap_v(s, *p); *n = v3b(load3(s)); break;
#endif
#ifdef HAS_POLYGON
    case K_POLYGON: *n = v3b(load3(s)); break;
#endif
    default: break;
    }
#ifndef FAULT_NO_DIFF_FLIP
    *n = v3sel(*n, v3neg(*n), RM((code & 1) == 1));
#endif
    maskV towards = v3dot(*n, d) > R(0.0);
#ifdef HAS_POLYGON
    if (kind == K_POLYGON) *n = v3sel(*n, v3neg(*n), towards);
    towards = v3dot(*n, d) > R(0.0);
#endif
    if (P[P_POV_INSIDE] != R(0.0)) *n = v3sel(*n, v3neg(*n), towards);
#ifdef FAULT_INWARD_NORMALS
    *n = v3neg(*n);
#endif
}

/* tile_colour of material m at points p (error err) of the lanes. */
PACKET_INLINE V3 tile_colour_v(__global const real *m, V3 p, V3 err, uintV *events) {
#ifdef HAS_CHECKER
    if (m[M_CHECKER] != R(0.0)) {
#ifdef FAULT_CHECKER_SIZE
        real f = R(0.5) * m[M_TILE];
#else
        real f = m[M_TILE];
#endif
        V3 q = v3(floor((p.x + err.x) * f), floor((p.y + err.y) * f), floor((p.z + err.z) * f));
        intV parity = convert_intV(q.x + q.y + q.z) & 1;
#ifdef FAULT_CHECKER_PARITY
        parity ^= 1;
#endif
        *events |= as_uintV(parity) << 31;
        return v3sel(v3b(load3(m + M_TILE1)), v3b(load3(m + M_TILE2)), RM(parity == 1));
    }
#endif
    return v3b((real3)(R(1.0)));
}

PACKET_CALL SurfaceV surfaces_v(const Geometry *g, const Lighting *li, V3 o, V3 d, realV t, intV code, maskV live) {
    SurfaceV s;
    V3 zero = v3b((real3)(R(0.0)));
    s.p = s.n = s.tile = s.amb = s.dif = s.spc = zero;
    s.gloss = R(0.0);
    s.events = 0u;
    intV prim = CODE_PRIM(code);
    maskV todo = live;
    while (any(todo)) {
        int pk = lane_i(prim, first_lane(todo));
        maskV m = todo & RM(prim == pk);
        todo &= ~m;
        V3 p, n;
        surface_of(g, li->params, pk, code, o, d, t, &p, &n);
        __global const real *mat = li->mats + MAT_STRIDE * pk;
        uintV events = 0u;
        V3 tile = tile_colour_v(mat, p, hit_error_v(p, o, t, d, li->params[P_OFFSET_ABS], CHECKER_ULPS), &events);
        s.p = v3sel(s.p, p, m);
        s.n = v3sel(s.n, n, m);
        s.tile = v3sel(s.tile, tile, m);
        s.amb = v3sel(s.amb, v3b(load3(mat + M_AMB)), m);
        s.dif = v3sel(s.dif, v3b(load3(mat + M_DIF)), m);
        s.spc = v3sel(s.spc, v3b(load3(mat + M_SPC)), m);
        s.gloss = select(s.gloss, (realV)(mat[M_GLOSS]), m);
        s.events = select(s.events, events, IM(m));
    }
    return s;
}

/* pow(x, y) in the lanes of `on` (1 elsewhere), with 1 for both in the other lanes:
 * PoCL 3.1's pow on double8 is wrong in ordinary lanes when the others hold 0, an
 * infinity or NaN (0.49090412259101868 to the 8th came out 0.8634 beside seven zeros, not
 * 0.003373; found by tests/test_render_sphere.py's hand-computed Blinn colours, which saw
 * infinities), as the lanes of unlit points may. Lane by lane instead, PoCL's scalar pow
 * took 28 % of an fp32 frame. */
PACKET_INLINE realV pow_lanes(realV x, realV y, maskV on) {
    realV one = R(1.0);
    return pow(select(one, x, on), select(one, y, on));
}

/* shade.cl's local_colour for the lanes of `live` hit on primitives `prim`. */
PACKET_CALL V3 local_colour_v(const Geometry *g, const Lighting *li, intV prim, SurfaceV *s, V3 dir, V3 ray_o, realV t,
                              maskV live) {
    __constant real *P = li->params;
    V3 colour = v3b((real3)(R(0.0)));
#ifndef NO_AMBIENT
    if (P[P_AMBIENT_OFF] == R(0.0)) colour = v3mul(v3mul(v3b(cload3(P + P_AMBIENT)), s->amb), s->tile);
#endif
#ifdef HAS_LAMPS
    V3 origin = offset_origin_v(s->p, s->n, ray_o, t, dir, P[P_OFFSET_ABS]);
#ifdef FAULT_SHADOW_SHIFT /* shade.cl's planted fault */
    {
        V3 right = v3b(cload3(P + P_RIGHT));
        V3 along = v3sub(right, v3scale(v3dot(right, s->n), s->n));
        realV len = v3len(along);
        realV foot = v3len(v3sub(origin, v3b(cload3(P + P_EYE)))) * (P[P_PLANE_W] / (P[P_IMG_W] * P[P_FLENGTH]));
        realV k = select((realV)(R(0.0)), (real)(FAULT_SHADOW_SHIFT) * foot / len, len > R(1e-3));
        origin = v3add(origin, v3scale(k, along));
    }
#endif
    for (int k = 0; k < li->n_lamps; ++k) {
        __global const real *lamp = li->lamps + LAMP_STRIDE * k;
        real3 at = load3(lamp + L_LOC);
        V3 to_lamp = v3sub(v3b(at), s->p);
        V3 l = v3norm(to_lamp);
        realV cosang = v3dot(s->n, l);
        maskV lit = live & (cosang > R(0.0));
        if (!any(lit)) continue;
#if defined(HAS_SHADOWS) && !defined(NO_SHADOWS)
        if (P[P_SHADOWS_OFF] == R(0.0)) { /* shade.cl's feelers */
            V3 from = v3sub(v3b(at), origin);
            V3 towards = v3norm(from);
            realV reach = v3len(from) - lamp[L_RADIUS];
#ifdef FAULT_SHADOW_PAST_LAMP
            reach = BIG;
#endif
            real near = fmax(P[P_SHADOW_TOL], P[P_MIN_HIT]);
            reach -= P[P_SHADOW_TOL];
            maskV blocked = 0;
            if (near > R(0.0)) { /* POV-Ray's tolerances emulated: the point's own primitive near it blocks */
                realV t_self = fmin((realV)(near), R(4.0) * v3len(hit_error_v(s->p, ray_o, t, dir, P[P_OFFSET_ABS], OFFSET_ULPS)));
                intV self = NO_SURFACE;
                trace_packet(g, origin, towards, (realV)(R(0.0)), &t_self, &self, MODE_NEAREST, lit, 0);
                blocked = lit & RM(self != NO_SURFACE) & RM(CODE_PRIM(self) == prim);
            }
            int mode = P[P_POV_INSIDE] != R(0.0) ? MODE_CROSSING : MODE_ANY;
            maskV ask = lit & ~blocked & (reach > near);
            if (any(ask)) {
                intV unused = NO_SURFACE;
                blocked |= trace_packet(g, origin, towards, (realV)(near), &reach, &unused, mode, ask, 0);
            }
            s->events |= select((uintV)(0u), (uintV)(1u << (k % 31)), IM(blocked));
            lit &= ~blocked;
            if (!any(lit)) continue;
        }
#endif
        real3 intens = lamp_intensity(lamp);
        V3 diffuse = v3mul(v3mul(v3scale(cosang, s->dif), s->tile), v3b(intens));
        colour = v3sel(colour, v3add(colour, diffuse), lit);
        V3 h = v3norm(v3sub(l, dir));
        realV index = v3dot(s->n, h);
        real cut = specular_cut(P);
        maskV shiny = lit & (index > cut);
        if (any(shiny)) {
            realV gloss = s->gloss;
#ifdef FAULT_GLOSS_PLUS_ONE
            gloss += R(1.0);
#endif
            V3 specular = v3mul(v3scale(pow_lanes(index, gloss, shiny), s->spc), v3b(intens));
            colour = v3sel(colour, v3add(colour, specular), shiny);
        }
    }
#endif
    return colour;
}

/* reflect.cl's reflect_step for the lanes of `live`: returns the lanes that go on. */
PACKET_INLINE maskV reflect_v(__constant real *P, int depth, V3 p, V3 n, realV t, V3 *o, V3 *d, V3 *through, V3 *weight,
                              maskV live) {
    real3 minw = cload3(P + P_MINWGT);
    if (depth == RDEPTH) return (maskV)(0);
    live &= ~((weight->x < minw.x) & (weight->y < minw.y) & (weight->z < minw.z));
    V3 r = v3sub(*d, v3scale(R(2.0) * v3dot(*d, n), n));
#ifdef FAULT_REFLECT_SHIFT /* reflect.cl's planted fault */
    r = v3add(r, v3b(((real)(FAULT_REFLECT_SHIFT) * P[P_PLANE_W] / (P[P_IMG_W] * P[P_FLENGTH])) * cload3(P + P_RIGHT)));
#endif
    V3 side = v3sel(v3neg(n), n, v3dot(r, n) >= R(0.0));
    *o = v3sel(*o, offset_origin_v(p, side, *o, t, *d, P[P_OFFSET_ABS]), live);
    *d = v3sel(*d, v3norm(r), live);
    V3 w = v3b(cload3(P + P_REFLWGT));
    *through = v3sel(*through, v3mul(*through, w), live);
    *weight = v3sel(*weight, v3mul(*weight, w), live);
    return live;
}

/* render.cl's traceray for a packet: colour, and the first hit's code, ray parameter,
 * normal and the light-path signature. */
PACKET_CALL V3 traceray_v(const Geometry *g, const Lighting *li, V3 o, V3 d, maskV live, intV *first_code, realV *first_t,
                           V3 *first_n, uintV *path) {
    __constant real *P = li->params;
    V3 colour = v3b((real3)(R(0.0))), through = v3b((real3)(R(1.0))), weight = v3b(cload3(P + P_MAXWGT));
    V3 loclwgt = v3b(cload3(P + P_LOCLWGT));
    uintV hash = 0x811c9dc5u, tiles = 0u;
    *first_code = NO_SURFACE;
    *first_t = R(0.0);
    *first_n = v3b((real3)(R(0.0)));
#ifdef FAULT_RDEPTH_THREE
    for (int depth = 1; depth <= min(RDEPTH, 3); ++depth) {
#else
    for (int depth = 1; depth <= RDEPTH; ++depth) {
#endif
        intV code;
        realV t = nearest_hit_v(g, li, o, d, live, &code);
        if (depth == 1) { *first_code = code; *first_t = t; }
        hash = select(hash, path_mix_v(hash, as_uintV(code + 3)), IM(live));
        live &= RM(code != NO_SURFACE);
#ifdef HAS_LAMPS
        for (int k = 0; k < li->n_lamps; ++k) { /* a lamp: its intensity, no reflection */
            maskV at = live & RM(code == -2 - k);
            V3 light = v3mul(v3mul(through, loclwgt), v3b(load3(li->lamps + LAMP_STRIDE * k + L_INTENS)));
            colour = v3sel(colour, v3add(colour, light), at);
            live &= ~at;
        }
#endif
        if (!any(live)) break;
        SurfaceV s = surfaces_v(g, li, o, d, t, code, live);
        if (depth == 1) *first_n = s.n;
        V3 here = local_colour_v(g, li, CODE_PRIM(code), &s, d, o, t, live);
        colour = v3sel(colour, v3add(colour, v3mul(v3mul(through, loclwgt), here)), live);
        hash = select(hash, path_mix_v(hash, s.events & 0x7fffffffu), IM(live));
        if (depth <= 8) tiles = select(tiles, tiles | ((s.events >> 31) << (depth - 1)), IM(live));
#ifdef HAS_REFLECTION
        live = reflect_v(P, depth, s.p, s.n, t, &o, &d, &through, &weight, live);
        if (!any(live)) break;
#else
        break;
#endif
    }
    *path = (hash & 0xffffffu) | (tiles << 24);
    return colour;
}

/* What traceray_v gives the lanes of `live` where nearest_hit_v meets nothing: no colour,
 * no surface at the ray parameter BIG, no normal, and the path of a miss. */
PACKET_INLINE V3 miss_v(maskV live, intV *first_code, realV *first_t, V3 *first_n, uintV *path) {
    uintV hash = 0x811c9dc5u;
    hash = select(hash, path_mix_v(hash, as_uintV((intV)(NO_SURFACE + 3))), IM(live));
    *first_code = NO_SURFACE;
    *first_t = BIG;
    *first_n = v3b((real3)(R(0.0)));
    *path = hash & 0xffffffu;
    return v3b((real3)(R(0.0)));
}

/* Whether a lane of `live` looks into the sky rectangle (P_SKY_RECT, program.sky_rect),
 * outside which its camera ray meets nothing. */
PACKET_INLINE int sees_scene(__constant real *P, realV px, realV py, maskV live) {
    return any(live & (px >= P[P_SKY_RECT]) & (py >= P[P_SKY_RECT + 1]) & (px <= P[P_SKY_RECT + 2]) &
               (py <= P[P_SKY_RECT + 3]));
}

/* One work item per tile of LANES pixels of a run of `count` pixels of the window, whole
 * rows (render.cl's kernel, whose arguments, RENDER_ARGS, it shares; the host launches a
 * work item per tile, raycast._work_items). */
__kernel void render(RENDER_ARGS) {
    /* the packet: a tile of PACKET_TILE_W x TILE_H pixels of the run, which is whole rows */
    int rows = count / win_w, across = (win_w + PACKET_TILE_W - 1) / PACKET_TILE_W;
    int tx = get_global_id(0) % across, ty = get_global_id(0) / across;
    if (ty * TILE_H >= rows) return;
    intV x = tx * PACKET_TILE_W + LANE_IDS % PACKET_TILE_W, y = ty * TILE_H + LANE_IDS / PACKET_TILE_W;
    intV on = (x < win_w) & (y < rows);
    maskV valid = RM(on);
    intV i = i0 + x, j = j0 + run_first / win_w + y;
    Geometry g = {prog, prog_len, kinds, offsets, data, bounds, polys, n_polys, params[P_CSG_TOL], top};
    Lighting li = {params, mats, lamps, n_lamps};
    V3 eye = v3b(cload3(params + P_EYE));
    intV pi = i;
#ifdef FAULT_CAMERA_SHIFT
    pi += 1;
#endif
    intV code;
    realV t;
    V3 n;
    uintV path;
#if SAMPLES == 1
    realV px = convert_realV(pi) + R(0.5), py = convert_realV(j) + R(0.5);
    V3 sum = sees_scene(params, px, py, valid)
                 ? traceray_v(&g, &li, eye, camera_ray_v(params, px, py), valid, &code, &t, &n, &path)
                 : miss_v(valid, &code, &t, &n, &path); /* every ray of the packet looks past the scene */
#else
    V3 sum = v3b((real3)(R(0.0)));
    for (int sy = 0; sy < SAMPLES; ++sy)
        for (int sx = 0; sx < SAMPLES; ++sx) {
            uintV h = hash3_v(as_uintV(i), as_uintV(j), (uint)(sy * SAMPLES + sx));
            realV jx = convert_realV(h & 0xffffu) / R(65536.0), jy = convert_realV(h >> 16) / R(65536.0);
            realV px = convert_realV(pi) + ((real)sx + jx) / (real)SAMPLES;
            realV py = convert_realV(j) + ((real)sy + jy) / (real)SAMPLES;
            sum = v3add(sum, traceray_v(&g, &li, eye, camera_ray_v(params, px, py), valid, &code, &t, &n, &path));
        }
    sum = v3scale((realV)(R(1.0) / (real)(SAMPLES * SAMPLES)), sum);
    /* the AOVs, when asked for (P_AOVS), come from the ray through the pixel centre */
    if (params[P_AOVS] != R(0.0))
        traceray_v(&g, &li, eye, camera_ray_v(params, convert_realV(pi) + R(0.5), convert_realV(j) + R(0.5)), valid,
                   &code, &t, &n, &path);
#endif
    /* the colour row by row of the tile, interleaved RGB; the AOVs lane by lane */
    float rgb[3 * LANES];
    float xs[LANES], ys[LANES], zs[LANES];
    vstoreR(convert_floatV(sum.x), 0, xs); vstoreR(convert_floatV(sum.y), 0, ys); vstoreR(convert_floatV(sum.z), 0, zs);
    for (int l = 0; l < LANES; ++l) { rgb[3 * l] = xs[l]; rgb[3 * l + 1] = ys[l]; rgb[3 * l + 2] = zs[l]; }
    int ons[LANES];
    vstoreI(on, 0, ons);
    int width = min(PACKET_TILE_W, win_w - tx * PACKET_TILE_W); /* the tile's pixels in the window */
    for (int r = 0; r < TILE_H; ++r) {
        if (!ons[r * PACKET_TILE_W]) break;
        int row = lane_i(j, r * PACKET_TILE_W) * stride + lane_i(i, r * PACKET_TILE_W);
        __global float *c = colour_out + 3 * row;
        for (int q = 0; q < 3 * width; ++q) c[q] = rgb[3 * r * PACKET_TILE_W + q];
    }
    if (params[P_AOVS] != R(0.0)) {
        real out[4][LANES];
        int is[LANES], js[LANES], cs[LANES];
        uint ps[LANES];
        vstoreR(t, 0, out[0]); vstoreR(n.x, 0, out[1]); vstoreR(n.y, 0, out[2]); vstoreR(n.z, 0, out[3]);
        vstoreI(i, 0, is); vstoreI(j, 0, js); vstoreI(code, 0, cs); vstoreI(path, 0, ps);
        for (int l = 0; l < LANES; ++l) {
            if (!ons[l]) continue;
            write_aovs(js[l] * stride + is[l], cs[l], out[0][l], (real3)(out[1][l], out[2][l], out[3][l]), ps[l], prim_out,
                       surf_out, depth_out, normal_out, path_out);
        }
    }
}
