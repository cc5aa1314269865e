/* debug.cl: test kernels, built only by the test suite (never in a render program). */

/* Table 5.1 COMBINE on explicit span lists: pair k has ops[k] and lists A, B of up to
 * PAIR_SPANS spans each (t0, t1 interleaved; codes likewise); writes the result list. */
__kernel void combine_pairs(__global const int *ops, __global const int *na, __global const int *nb,
                            __global const real *a_t, __global const int *a_c,
                            __global const real *b_t, __global const int *b_c, real tol,
                            __global int *n_out, __global real *o_t, __global int *o_c) {
    int k = get_global_id(0);
    SpanStack st;
    int a = 0, b = na[k], o = na[k] + nb[k];
    for (int i = 0; i < na[k]; ++i) {
        st.t0[a + i] = a_t[(k * PAIR_SPANS + i) * 2]; st.t1[a + i] = a_t[(k * PAIR_SPANS + i) * 2 + 1];
        st.c0[a + i] = a_c[(k * PAIR_SPANS + i) * 2]; st.c1[a + i] = a_c[(k * PAIR_SPANS + i) * 2 + 1];
    }
    for (int i = 0; i < nb[k]; ++i) {
        st.t0[b + i] = b_t[(k * PAIR_SPANS + i) * 2]; st.t1[b + i] = b_t[(k * PAIR_SPANS + i) * 2 + 1];
        st.c0[b + i] = b_c[(k * PAIR_SPANS + i) * 2]; st.c1[b + i] = b_c[(k * PAIR_SPANS + i) * 2 + 1];
    }
    int n = combine(&st, ops[k], a, na[k], b, nb[k], o, tol);
    n_out[k] = n;
    for (int i = 0; i < n; ++i) {
        o_t[(k * 2 * PAIR_SPANS + i) * 2] = st.t0[o + i]; o_t[(k * 2 * PAIR_SPANS + i) * 2 + 1] = st.t1[o + i];
        o_c[(k * 2 * PAIR_SPANS + i) * 2] = st.c0[o + i]; o_c[(k * 2 * PAIR_SPANS + i) * 2 + 1] = st.c1[o + i];
    }
}
