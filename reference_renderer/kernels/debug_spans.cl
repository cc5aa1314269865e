/* debug_spans.cl: a test kernel, built only by the test suite after a scene's tracer. */

/* The span list of the scene's first top-level solid along each given ray, as the render
 * computes it: through trace_scene (generated code or the interpreter), MODE_SPANS. */
__kernel void root_spans(__constant real *params, __global const int4 *prog, int prog_len,
                         __global const int *kinds, __global const int *offsets, __global const real *data,
                         __global const real *bounds, __global const int *polys, __global const int *top,
                         __global const real *rays, real tmin,
                         __global int *n_out, __global real *o_t, __global int *o_c) {
    int k = get_global_id(0);
    Geometry g = {prog, prog_len, kinds, offsets, data, bounds, polys, 0, params[P_CSG_TOL], top};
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
}
