/* packet_csg.cl: CSG classification (thesis ch. 5) for a packet of rays (issue 13).
 *
 * A node's span list is a ListV: PACKET_SPANS slots of spans, each slot one register per
 * field, and each lane's count n. The generated code (program.py: packet_code) knows every
 * node's capacity from its leaves (a list of a subtree with L leaves holds at most L
 * spans), so each loop below has a constant trip count and the lists live in registers.
 * COMBINE is csg.cl's, lane by lane: the merge visits both lists' ends in order (A first
 * on ties), Table 5.1 gives the result's state, a span that would start within tol of the
 * previous one's end continues it and spans no longer than tol are dropped. Where csg.cl
 * reads "the end at index i" of a list, a lane's i differs from its neighbours', so the
 * end is picked out of the list's slots by select(); and where csg.cl's sliver pass
 * rewrites the list, a closed span is held back until the next one begins (it may fuse
 * with it) or the merge ends, then written to slot n if it is longer than tol.
 * Requires PACKET_SPANS from the host.
 */

typedef struct {
    realV t0[PACKET_SPANS], t1[PACKET_SPANS];
    intV c0[PACKET_SPANS], c1[PACKET_SPANS];
    intV n;
} ListV;

/* A primitive's list: its span where the lane's ray meets it (csg.cl: leaf_span's codes). */
PACKET_INLINE void list_leaf(ListV *l, maskV hit, realV t0, realV t1, intV f0, intV f1, int prim) {
    l->t0[0] = t0;
    l->t1[0] = t1;
    l->c0[0] = select(CODE(prim, f0), (intV)(NO_SURFACE), IM(isinf(t0)));
    l->c1[0] = select(CODE(prim, f1), (intV)(NO_SURFACE), IM(isinf(t1)));
    l->n = select((intV)(0), (intV)(1), IM(hit));
}

/* The operator Table 5.1 applies (the planted fault swaps union and intersection). */
PACKET_INLINE int table_op(int op) {
#ifdef FAULT_SWAP_UNION_INTER
    if (op == OP_UNION) return OP_INTER;
    if (op == OP_INTER) return OP_UNION;
#endif
    return op;
}

PACKET_INLINE maskV table_5_1_v(int op, maskV in_a, maskV in_b) {
    op = table_op(op);
    if (op == OP_UNION) return in_a | in_b;
    if (op == OP_INTER) return in_a & in_b;
    return in_a & ~in_b;
}

/* Write span (t0, c0, t1, c1) to slot n of the lanes of `m` (slots [0, cap)). */
PACKET_INLINE void list_put(ListV *l, int cap, intV n, maskV m, realV t0, intV c0, realV t1, intV c1) {
    for (int k = 0; k < cap; ++k) {
        maskV at = m & RM(n == k);
        l->t0[k] = select(l->t0[k], t0, at);
        l->t1[k] = select(l->t1[k], t1, at);
        l->c0[k] = select(l->c0[k], c0, IM(at));
        l->c1[k] = select(l->c1[k], c1, IM(at));
    }
}

/* End e of a list of capacity cap in each lane (e per lane; BIG and NO_SURFACE past it). */
PACKET_INLINE realV list_end(const ListV *l, int cap, intV e, intV *code) {
    realV t = BIG;
    intV c = NO_SURFACE;
    for (int k = 0; k < 2 * cap; ++k) {
        intV at = e == k;
        t = select(t, (k & 1) ? l->t1[k >> 1] : l->t0[k >> 1], RM(at));
        c = select(c, (k & 1) ? l->c1[k >> 1] : l->c0[k >> 1], at);
    }
    *code = c;
    return t;
}

/* O = L regularised, for a list that is its own merge with the empty list: a list of
 * capacity above 1 is a COMBINE's result, already regular (its gaps and spans longer
 * than tol), and a leaf's one span is dropped if it is a sliver. */
PACKET_INLINE void list_alone(ListV *o, const ListV *l, int cap, real tol) {
    for (int k = 0; k < cap; ++k) {
        o->t0[k] = l->t0[k]; o->t1[k] = l->t1[k]; o->c0[k] = l->c0[k]; o->c1[k] = l->c1[k];
    }
    o->n = cap > 1 ? l->n : select(l->n, (intV)(0), IM(~(l->t1[0] - l->t0[0] > tol)));
}

/* COMBINE of lists A (capacity ka) and B (kb) by op into O (capacity ka + kb). When one
 * list is empty in every lane the merge is the other list alone, or empty: the right
 * operand of a difference chain misses most packets that meet its minuend. */
PACKET_INLINE void combine_v(int op, const ListV *a, int ka, const ListV *b, int kb, ListV *o, real tol) {
    if (!any(b->n > 0)) {
        if (table_op(op) == OP_INTER) o->n = 0;
        else list_alone(o, a, ka, tol);
        return;
    }
    if (!any(a->n > 0)) {
        if (table_op(op) == OP_UNION) list_alone(o, b, kb, tol);
        else o->n = 0;
        return;
    }
    int ko = ka + kb;
    intV i = 0, j = 0, ea = 2 * a->n, eb = 2 * b->n, n = 0;
    maskV in_a = 0, in_b = 0, in_r = 0, held = 0;
    realV s0 = R(0.0), p0 = R(0.0), p1 = R(0.0);
    intV sc0 = 0, pc0 = 0, pc1 = 0;
    for (int k = 0; k < ko; ++k) {
        o->t0[k] = R(0.0); o->t1[k] = R(0.0); o->c0[k] = NO_SURFACE; o->c1[k] = NO_SURFACE;
    }
    for (int step = 0; step < 2 * ko; ++step) {
        intV ca, cb;
        realV ta = list_end(a, ka, i, &ca), tb = list_end(b, kb, j, &cb);
        maskV more_a = RM(i < ea), more_b = RM(j < eb);
        maskV take_a = more_a & (~more_b | (ta <= tb));
        maskV take_b = more_b & ~take_a;
        if (op == OP_DIFF) cb = select(cb, cb ^ 1, cb != NO_SURFACE); /* thesis 5: normals flip */
        realV t = select(tb, ta, take_a);
        intV code = select(cb, ca, IM(take_a));
        in_a = select(in_a, RM((i & 1) == 0), take_a);
        in_b = select(in_b, RM((j & 1) == 0), take_b);
        i += select((intV)(0), (intV)(1), IM(take_a));
        j += select((intV)(0), (intV)(1), IM(take_b));
        maskV r = table_5_1_v(op, in_a, in_b);
        maskV change = (take_a | take_b) & (r ^ in_r);
        in_r = select(in_r, r, change);
        maskV enter = change & r, leave = change & ~r;
        /* entering: continue the held span (fuse), or write it out (unless a sliver) */
        maskV fuse = enter & held & (t - p1 < tol);
        maskV put = enter & held & ~fuse & (p1 - p0 > tol);
        list_put(o, ko, n, put, p0, pc0, p1, pc1);
        n += select((intV)(0), (intV)(1), IM(put));
        s0 = select(s0, select(t, p0, fuse), enter);
        sc0 = select(sc0, select(code, pc0, IM(fuse)), IM(enter));
        held &= ~enter;
        /* leaving: hold the span */
        p0 = select(p0, s0, leave);
        pc0 = select(pc0, sc0, IM(leave));
        p1 = select(p1, t, leave);
        pc1 = select(pc1, code, IM(leave));
        held |= leave;
    }
    maskV put = held & (p1 - p0 > tol);
    list_put(o, ko, n, put, p0, pc0, p1, pc1);
    o->n = n + select((intV)(0), (intV)(1), IM(put));
}

/* csg.cl's root_span for the lanes of `valid`: MODE_ANY and MODE_CROSSING return the
 * lanes hit; MODE_NEAREST records the lanes' nearer ends and returns the lanes whose
 * search of this solid stops (an end beyond tmin). An end equal to the best so far is
 * taken in the lanes of `ties` (csg.cl takes the first of equal ends in the order it
 * visits the solids; the BVH's traversal, whose order differs from packet to packet, says
 * in `ties` which solids come first in that order: packet_code). */
PACKET_INLINE maskV root_span_v(realV t0, realV t1, intV c0, intV c1, realV tmin, realV *best, intV *best_code, int mode,
                                maskV valid, maskV ties) {
    if (mode == MODE_ANY) return valid & (t1 > tmin) & (t0 < *best);
    if (mode == MODE_CROSSING)
        return valid & ((RM(c0 != NO_SURFACE) & (t0 > tmin) & (t0 < *best)) |
                        (RM(c1 != NO_SURFACE) & (t1 > tmin) & (t1 < *best)));
    maskV inside = ~(t0 > tmin); /* the ray starts inside */
    realV t = select(t0, t1, inside);
    intV c = select(c0, c1, IM(inside));
    maskV nearer = valid & (t > tmin) & ((t < *best) | (ties & (t == *best))) & RM(c != NO_SURFACE);
    *best = select(*best, t, nearer);
    *best_code = select(*best_code, c, IM(nearer));
    return valid & (t > tmin);
}

/* csg.cl's root_done: the spans of a top-level solid's list (capacity cap) in order
 * (`ties`: root_span_v's). */
PACKET_INLINE maskV root_list_v(const ListV *l, int cap, realV tmin, realV *best, intV *best_code, int mode, maskV live,
                                maskV ties) {
    maskV hit = 0, stop = ~live;
    for (int k = 0; k < cap; ++k) {
        maskV valid = ~stop & RM(k < l->n);
        maskV r = root_span_v(l->t0[k], l->t1[k], l->c0[k], l->c1[k], tmin, best, best_code, mode, valid, ties);
        if (mode == MODE_NEAREST) stop |= r;
        else hit |= r;
    }
    return hit;
}

/* MODE_SPANS (the kernel tests): the list of the lanes of `live` copied out. */
PACKET_INLINE void list_copy(ListV *to, const ListV *from, int cap, maskV live) {
    for (int k = 0; k < cap; ++k) {
        to->t0[k] = from->t0[k]; to->t1[k] = from->t1[k]; to->c0[k] = from->c0[k]; to->c1[k] = from->c1[k];
    }
    to->n = select((intV)(0), from->n, IM(live));
}

/* csg.cl's polygons_hit for the lanes of `live`: returns the lanes hit (MODE_ANY,
 * MODE_CROSSING) or records nearer hits (MODE_NEAREST). */
PACKET_INLINE maskV polygons_hit_v(const Geometry *g, V3 o, V3 d, realV tmin, realV *best, intV *best_code, int mode,
                                   maskV live) {
    maskV hit = 0;
#ifdef HAS_POLYGON
    for (int k = 0; k < g->n_polys && any(live); ++k) {
        int prim = g->polys[k];
        realV t;
        maskV h = live & polygon_hit_v(g->data + g->offsets[prim], o, d, tmin, *best, &t);
        if (mode == MODE_ANY || mode == MODE_CROSSING) {
            hit |= h;
            live &= ~h;
        } else {
            *best = select(*best, t, h);
            *best_code = select(*best_code, (intV)(CODE(prim, 0)), IM(h));
        }
    }
#endif
    return hit;
}
