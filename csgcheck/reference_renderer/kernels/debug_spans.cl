/* debug_spans.cl: a test kernel, built only by the test suite after a scene's tracer. */

/* The span list of the scene's first top-level solid along each of n_rays given rays, as
 * the render computes it: through the scene's trace_packet (LANES rays a work item) or the
 * interpreter's trace_scene (one), MODE_SPANS. */
__kernel void root_spans(__constant real *params, __global const int4 *prog, int prog_len,
                         __global const int *kinds, __global const int *offsets, __global const real *data,
                         __global const real *bounds, __global const int *polys, __global const int *top,
                         __global const real *rays, real tmin, int n_rays,
                         __global int *n_out, __global real *o_t, __global int *o_c) {
    Geometry g = {prog, prog_len, kinds, offsets, data, bounds, polys, 0, params[P_CSG_TOL], top};
#ifdef PACKET
    int first = get_global_id(0) * LANES;
    if (first >= n_rays) return;
    real r[6][LANES];
    for (int l = 0; l < LANES; ++l)
        for (int c = 0; c < 6; ++c) r[c][l] = rays[6 * min(first + l, n_rays - 1) + c];
    V3 o = v3(vloadR(0, r[0]), vloadR(0, r[1]), vloadR(0, r[2]));
    V3 d = v3(vloadR(0, r[3]), vloadR(0, r[4]), vloadR(0, r[5]));
    realV best = BIG;
    intV code = NO_SURFACE;
    ListV spans;
    spans.n = 0;
    maskV got = trace_packet(&g, o, d, (realV)(tmin), &best, &code, MODE_SPANS, RM(first + LANE_IDS < n_rays), &spans);
    int n[LANES];
    vstoreI(select((intV)(0), spans.n, IM(got)), 0, n);
    for (int i = 0; i < PACKET_SPANS; ++i) {
        real t0[LANES], t1[LANES];
        int c0[LANES], c1[LANES];
        vstoreR(spans.t0[i], 0, t0); vstoreR(spans.t1[i], 0, t1);
        vstoreI(spans.c0[i], 0, c0); vstoreI(spans.c1[i], 0, c1);
        for (int l = 0; l < LANES && first + l < n_rays; ++l) {
            int k = first + l;
            if (i >= n[l] || i >= SPAN_CAP) continue;
            o_t[(k * SPAN_CAP + i) * 2] = t0[l]; o_t[(k * SPAN_CAP + i) * 2 + 1] = t1[l];
            o_c[(k * SPAN_CAP + i) * 2] = c0[l]; o_c[(k * SPAN_CAP + i) * 2 + 1] = c1[l];
        }
    }
    for (int l = 0; l < LANES && first + l < n_rays; ++l) n_out[first + l] = n[l];
#else
    int k = get_global_id(0);
    if (k >= n_rays) return;
    SpanStack st;
    real3 o = (real3)(rays[6 * k], rays[6 * k + 1], rays[6 * k + 2]);
    real3 d = (real3)(rays[6 * k + 3], rays[6 * k + 4], rays[6 * k + 5]);
    real best = BIG;
    int code;
    int n = 0, first = 0;
    if (trace_scene(&g, &st, o, d, tmin, &best, &code, MODE_SPANS)) {
        first = st.start[st.depth - 1];
        n = st.start[st.depth] - first;
    }
    n_out[k] = n;
    for (int i = 0; i < n && i < SPAN_CAP; ++i) {
        o_t[(k * SPAN_CAP + i) * 2] = st.t0[first + i]; o_t[(k * SPAN_CAP + i) * 2 + 1] = st.t1[first + i];
        o_c[(k * SPAN_CAP + i) * 2] = st.c0[first + i]; o_c[(k * SPAN_CAP + i) * 2 + 1] = st.c1[first + i];
    }
#endif
}
