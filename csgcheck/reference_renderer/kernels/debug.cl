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

#ifdef PACKET_SPANS
/* The packet tracer's COMBINE (packet_csg.cl: combine_v) on n_pairs pairs, LANES a work
 * item, in the layout of combine_pairs; every list must be regular (the tracer's are). */
inline void lists_in(ListV *l, int first, int n_pairs, __global const int *n, __global const real *t,
                     __global const int *c) {
    int counts[LANES];
    for (int q = 0; q < LANES; ++q) counts[q] = first + q < n_pairs ? n[first + q] : 0;
    l->n = vloadI(0, counts);
    for (int i = 0; i < PAIR_SPANS; ++i) {
        real t0[LANES], t1[LANES];
        int c0[LANES], c1[LANES];
        for (int q = 0; q < LANES; ++q) {
            int at = (min(first + q, n_pairs - 1) * PAIR_SPANS + i) * 2;
            t0[q] = t[at]; t1[q] = t[at + 1]; c0[q] = c[at]; c1[q] = c[at + 1];
        }
        l->t0[i] = vloadR(0, t0); l->t1[i] = vloadR(0, t1); l->c0[i] = vloadI(0, c0); l->c1[i] = vloadI(0, c1);
    }
}

__kernel void combine_pairs_packet(__global const int *ops, __global const int *na, __global const int *nb,
                                   __global const real *a_t, __global const int *a_c,
                                   __global const real *b_t, __global const int *b_c, real tol, int n_pairs,
                                   __global int *n_out, __global real *o_t, __global int *o_c) {
    int first = get_global_id(0) * LANES;
    if (first >= n_pairs) return;
    ListV a, b, o[3];
    lists_in(&a, first, n_pairs, na, a_t, a_c);
    lists_in(&b, first, n_pairs, nb, b_t, b_c);
    combine_v(OP_UNION, &a, PAIR_SPANS, &b, PAIR_SPANS, &o[0], tol);
    combine_v(OP_INTER, &a, PAIR_SPANS, &b, PAIR_SPANS, &o[1], tol);
    combine_v(OP_DIFF, &a, PAIR_SPANS, &b, PAIR_SPANS, &o[2], tol);
    for (int u = 0; u < 3; ++u) {
        int n[LANES];
        vstoreI(o[u].n, 0, n);
        for (int i = 0; i < 2 * PAIR_SPANS; ++i) {
            real t0[LANES], t1[LANES];
            int c0[LANES], c1[LANES];
            vstoreR(o[u].t0[i], 0, t0); vstoreR(o[u].t1[i], 0, t1);
            vstoreI(o[u].c0[i], 0, c0); vstoreI(o[u].c1[i], 0, c1);
            for (int q = 0; q < LANES && first + q < n_pairs; ++q) {
                int k = first + q;
                if (ops[k] != (u == 0 ? OP_UNION : u == 1 ? OP_INTER : OP_DIFF)) continue;
                if (i == 0) n_out[k] = n[q];
                if (i >= n[q]) continue;
                o_t[(k * 2 * PAIR_SPANS + i) * 2] = t0[q]; o_t[(k * 2 * PAIR_SPANS + i) * 2 + 1] = t1[q];
                o_c[(k * 2 * PAIR_SPANS + i) * 2] = c0[q]; o_c[(k * 2 * PAIR_SPANS + i) * 2 + 1] = c1[q];
            }
        }
    }
}
#endif
