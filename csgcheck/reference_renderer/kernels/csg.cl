/* csg.cl: per-ray CSG classification (thesis ch. 5).
 *
 * Every node returns its span list: the sorted, disjoint intervals of the ray line
 * inside the solid, each end with the surface it lies on (T_LIST, IO_LIST and THR_SRF
 * of the thesis in one). COMBINE merges two children's lists by Table 5.1, then
 * regularises the result: ends closer than CSG_TOL are fused and spans thinner than
 * CSG_TOL vanish (the closure of the interior; thesis.md 4, project reading).
 *
 * The host flattens the tree into a postfix program of int4 instructions:
 *   LEAF  (prim)                    push the primitive's span list (0 or 1 span)
 *   UNION / INTER / DIFF            pop B, pop A, push A op B
 *   BEGIN (bound, after, skip)      if the ray misses the node's bounding box within the
 *                                   window, or skip is set and the list on top is empty
 *                                   (right operand of * or -), push an empty list and
 *                                   jump to after
 *   ROOT                            the list on top is a top-level solid: use it, pop it
 *   SET   (set)                     push the union of the operand set's members whose
 *                                   boxes the ray meets, found through the set's BVH
 *                                   (interpreted tracer only: program.py OperandSet; a
 *                                   member is a block of LEAF, BEGIN and operators)
 * Requires MAX_STACK (lists on the stack) and SPAN_CAP (spans on it) from the host.
 */

/* OP_* opcodes and K_* primitive kinds: defines generated from csgcheck/reference_renderer/layout.py */

typedef struct {
    __global const int4 *prog;
    int prog_len;
    __global const int *kinds;
    __global const int *offsets;
    __global const real *data;
    __global const real *bounds;
    __global const int *polys;
    int n_polys;
    real tol;
    __global const int *top; /* GENERIC_TRACE: the top-level solids (TOP_LAYOUT) */
} Geometry;

/* The span stack of one ray: SPAN_CAP spans in at most MAX_STACK lists, both sized by
 * the host from the tree (program.py: _stack_needs). Small trees keep it in private
 * memory; from SPANS_GLOBAL on (large trees) it lives in a global scratch buffer, one
 * slice per work item of the launch, because PoCL's CPU device keeps private arrays on
 * a thread stack of a few MB, shared by the work items of a group (a 256-leaf chain
 * overflowed it). The fields read the same either way. */
#ifdef SPANS_GLOBAL
typedef struct {
    __global real *t0, *t1;
    __global int *c0, *c1, *start;
    int depth;
} SpanStack;
#define SCRATCH_REALS (2 * SPAN_CAP)
#define SCRATCH_INTS (2 * SPAN_CAP + MAX_STACK + 1)

/* This work item's slice of the scratch buffers (item: its index in the launch). */
inline void span_stack_in(SpanStack *st, __global real *scratch_r, __global int *scratch_i, size_t item) {
    st->t0 = scratch_r + item * SCRATCH_REALS;
    st->t1 = st->t0 + SPAN_CAP;
    st->c0 = scratch_i + item * SCRATCH_INTS;
    st->c1 = st->c0 + SPAN_CAP;
    st->start = st->c1 + SPAN_CAP;
    st->depth = 0;
}
#else
typedef struct {
    real t0[SPAN_CAP], t1[SPAN_CAP];
    int c0[SPAN_CAP], c1[SPAN_CAP];
    int start[MAX_STACK + 1];
    int depth;
} SpanStack;
#endif

/* The span of one primitive; returns 0 on a miss. */
inline int leaf_span(const Geometry *g, int prim, real3 o, real3 d,
                     real *t0, real *t1, int *c0, int *c1) {
    __global const real *s = g->data + g->offsets[prim];
    int f0 = 0, f1 = 0, hit = 0;
    *t0 = R(0.0);
    *t1 = R(0.0);
    switch (g->kinds[prim]) {
#ifdef HAS_SPHERE
    case K_SPHERE: hit = sphere_span(s, o, d, t0, t1); break;
#endif
#ifdef HAS_BOX
    case K_BOX: hit = box_span(s, o, d, t0, t1, &f0, &f1); break;
#endif
#ifdef HAS_CYLINDER
    case K_CYLINDER: hit = cylinder_span(s, o, d, t0, t1, &f0, &f1); break;
#endif
#ifdef HAS_CONE
    case K_CONE: hit = cone_span(s, o, d, t0, t1, &f0, &f1); break;
#endif
#ifdef HAS_HALFSPACE
    case K_HALFSPACE: hit = halfspace_span(s, o, d, t0, t1); break;
#endif
    default: break;
    }
    *c0 = isinf(*t0) ? NO_SURFACE : CODE(prim, f0);
    *c1 = isinf(*t1) ? NO_SURFACE : CODE(prim, f1);
    return hit;
}

/* Outward normal of the surface named by code at point p (flipped for the right
 * operand of a difference). */
inline real3 surface_normal(const Geometry *g, int code, real3 p) {
    int prim = CODE_PRIM(code), surf = CODE_SURF(code);
    __global const real *s = g->data + g->offsets[prim];
    real3 n = (real3)(R(0.0), R(0.0), R(1.0));
    switch (g->kinds[prim]) {
#ifdef HAS_SPHERE
    case K_SPHERE: n = sphere_normal(s, p, surf); break;
#endif
#ifdef HAS_BOX
    case K_BOX: n = box_normal(s, p, surf); break;
#endif
#ifdef HAS_CYLINDER
    case K_CYLINDER: n = cylinder_normal(s, p, surf); break;
#endif
#ifdef HAS_CONE
    case K_CONE: n = cone_normal(s, p, surf); break;
#endif
#if defined(HAS_HALFSPACE) || defined(HAS_POLYGON)
    case K_HALFSPACE:
    case K_POLYGON: n = halfspace_normal(s, p, surf); break;
#endif
    default: break;
    }
#ifdef FAULT_NO_DIFF_FLIP
    return n;
#else
    return CODE_FLIP(code) ? -n : n;
#endif
}

/* Table 5.1: is a point in the combined solid, given whether it is in A and in B. */
inline int table_5_1(int op, int in_a, int in_b) {
#ifdef FAULT_SWAP_UNION_INTER
    if (op == OP_UNION) op = OP_INTER; else if (op == OP_INTER) op = OP_UNION;
#endif
    if (op == OP_UNION) return in_a || in_b;
    if (op == OP_INTER) return in_a && in_b;
    return in_a && !in_b;
}

/* COMBINE (thesis 5): merge lists A = [a, a + na) and B = [b, b + nb) by op into
 * [o, ...); returns the count. Ends are visited in order (A first on ties); the state
 * of the result is Table 5.1 of the states of A and B; a span that would start within
 * tol of the previous one's end continues it (no seam), and spans no longer than tol
 * are dropped (no sliver). */
inline int combine(SpanStack *st, int op, int a, int na, int b, int nb, int o, real tol) {
    int i = 0, j = 0, n = 0;
    int in_a = 0, in_b = 0, in_r = 0;
    int ea = 2 * na, eb = 2 * nb;
    while (i < ea || j < eb) {
        real ta = BIG, tb = BIG;
        if (i < ea) ta = (i & 1) ? st->t1[a + (i >> 1)] : st->t0[a + (i >> 1)];
        if (j < eb) tb = (j & 1) ? st->t1[b + (j >> 1)] : st->t0[b + (j >> 1)];
        real t;
        int code;
        if (j >= eb || (i < ea && ta <= tb)) {
            t = ta;
            code = (i & 1) ? st->c1[a + (i >> 1)] : st->c0[a + (i >> 1)];
            in_a = !(i & 1);
            ++i;
        } else {
            t = tb;
            code = (j & 1) ? st->c1[b + (j >> 1)] : st->c0[b + (j >> 1)];
            if (op == OP_DIFF && code != NO_SURFACE) code ^= 1; /* thesis 5: normals flip */
            in_b = !(j & 1);
            ++j;
        }
        int r = table_5_1(op, in_a, in_b);
        if (r == in_r) continue;
        in_r = r;
        if (r) {
            if (n > 0 && t - st->t1[o + n - 1] < tol) {
                --n; /* fuse: the previous span goes on */
            } else {
                st->t0[o + n] = t;
                st->c0[o + n] = code;
            }
        } else {
            st->t1[o + n] = t;
            st->c1[o + n] = code;
            ++n;
        }
    }
    /* drop slivers */
    int m = 0;
    for (int k = 0; k < n; ++k) {
        if (st->t1[o + k] - st->t0[o + k] > tol) {
            st->t0[o + m] = st->t0[o + k]; st->t1[o + m] = st->t1[o + k];
            st->c0[o + m] = st->c0[o + k]; st->c1[o + m] = st->c1[o + k];
            ++m;
        }
    }
    return m;
}

/* Slab test of the ray against a node's bounding box within the window [lo, hi]. */
inline int hits_bounds(__global const real *bb, real3 o, real3 d, real lo, real hi) {
    real oo[3] = {o.x, o.y, o.z}, dd[3] = {d.x, d.y, d.z};
    for (int k = 0; k < 3; ++k) {
        real mn = bb[k], mx = bb[3 + k];
        if (dd[k] == R(0.0)) {
            if (oo[k] < mn || oo[k] > mx) return 0;
            continue;
        }
        real ta = (mn - oo[k]) / dd[k], tb = (mx - oo[k]) / dd[k];
        lo = fmax(lo, fmin(ta, tb));
        hi = fmin(hi, fmax(ta, tb));
        if (lo > hi) return 0;
    }
    return 1;
}

#define MODE_NEAREST 0
#define MODE_ANY 1
#define MODE_SPANS 2 /* kernel tests: stop at the first top-level solid, its list left on the stack */
/* MODE_ANY counting only surfaces crossed in (tmin, *best), not a solid the ray starts or
 * ends in: POV-Ray's shadow test (trace.cpp:1969-1975: a feeler from inside a solid to a
 * lamp inside it is not blocked), for the harness's emulation of it (shade.cl,
 * P_POV_INSIDE) */
#define MODE_CROSSING 3

/* Stack operations of the interpreter below. */
inline void push_span(SpanStack *st, int hit, real t0, real t1, int c0, int c1) {
    int top = st->start[st->depth];
    if (hit) { st->t0[top] = t0; st->t1[top] = t1; st->c0[top] = c0; st->c1[top] = c1; }
    st->start[++st->depth] = top + (hit ? 1 : 0);
}

inline void push_empty(SpanStack *st) { st->start[st->depth + 1] = st->start[st->depth]; ++st->depth; }

inline int top_empty(const SpanStack *st) {
    return st->depth > 0 && st->start[st->depth - 1] == st->start[st->depth];
}

/* Pop B and A, push A op B (Table 5.1). */
inline void combine_top(SpanStack *st, int op, real tol) {
    int top = st->start[st->depth];
    int a = st->start[st->depth - 2], b = st->start[st->depth - 1];
    int n = combine(st, op, a, b - a, b, top - b, top, tol);
    for (int k = 0; k < n; ++k) {
        st->t0[a + k] = st->t0[top + k]; st->t1[a + k] = st->t1[top + k];
        st->c0[a + k] = st->c0[top + k]; st->c1[a + k] = st->c1[top + k];
    }
    --st->depth;
    st->start[st->depth] = a + n;
}

/* One span of a top-level solid: MODE_ANY: does it overlap (tmin, *best)? MODE_CROSSING:
 * does one of its surfaces lie in (tmin, *best)? MODE_NEAREST: is its first end beyond tmin
 * nearer than *best (then it is recorded)? Returns 1 for a MODE_ANY or MODE_CROSSING hit, 2
 * when the search of this solid's spans can stop, 0 to go on. */
inline int root_span(real t0, real t1, int c0, int c1, real tmin, real *best, int *best_code, int mode) {
    if (mode == MODE_ANY) return (t1 > tmin && t0 < *best) ? 1 : 0;
    if (mode == MODE_CROSSING)
        return ((c0 != NO_SURFACE && t0 > tmin && t0 < *best) || (c1 != NO_SURFACE && t1 > tmin && t1 < *best)) ? 1 : 0;
    real t = t0;
    int c = c0;
    if (!(t > tmin)) { t = t1; c = c1; } /* the ray starts inside */
    if (t > tmin && t < *best && c != NO_SURFACE) { *best = t; *best_code = c; return 2; }
    return (t > tmin) ? 2 : 0;
}

/* The list on top is a top-level solid: check its spans and pop it; 1 for a MODE_ANY hit.
 * MODE_SPANS (the kernel tests): 1, the list left on top of the stack. */
inline int root_done(SpanStack *st, real tmin, real *best, int *best_code, int mode) {
    if (mode == MODE_SPANS) return 1;
    int first = st->start[st->depth - 1], top = st->start[st->depth];
    for (int k = first; k < top; ++k) {
        int r = root_span(st->t0[k], st->t1[k], st->c0[k], st->c1[k], tmin, best, best_code, mode);
        if (r == 1) return 1;
        if (r == 2) break;
    }
    st->depth = 0;
    return 0;
}

inline int polygons_hit(const Geometry *g, real3 o, real3 d, real tmin, real *best, int *best_code, int mode) {
#ifdef HAS_POLYGON
    for (int k = 0; k < g->n_polys; ++k) {
        int prim = g->polys[k];
        real t;
        if (polygon_hit(g->data + g->offsets[prim], o, d, tmin, *best, &t)) {
            if (mode == MODE_ANY || mode == MODE_CROSSING) return 1;
            *best = t;
            *best_code = CODE(prim, 0);
        }
    }
#endif
    return 0;
}

/* The CSG evaluator of a render (and of the kernel tests, debug_spans.cl) is either the
 * scene's generated packet code (trace_packet: program.py scene_code, packet_csg.cl) or,
 * for scenes too large to compile that way, the interpreter below, trace_scene. Either
 * stops early (trace_packet per lane):
 * MODE_NEAREST: the first span end beyond tmin and before *best over every top-level solid
 * goes into *best, *best_code (returns 0). MODE_ANY: 1 as soon as a top-level solid has a
 * span overlapping (tmin, *best). MODE_SPANS: 1 at the first top-level solid, its list on
 * top of the stack. */
#ifdef GENERIC_TRACE
/* Run an operand set member's block [pc, end): it pushes the member's list. */
inline void run_block(const Geometry *g, SpanStack *st, real3 o, real3 d, real tmin, real best, int pc, int end) {
    while (pc < end) {
        int4 ins = g->prog[pc];
        if (ins.x == OP_LEAF) {
            real t0, t1; int c0, c1;
            int hit = leaf_span(g, ins.y, o, d, &t0, &t1, &c0, &c1);
            push_span(st, hit, t0, t1, c0, c1);
            ++pc;
        } else if (ins.x == OP_BEGIN) {
            if ((ins.w && top_empty(st)) || !hits_bounds(g->bounds + 6 * ins.y, o, d, tmin, best)) {
                push_empty(st);
                pc = ins.z;
            } else {
                ++pc;
            }
        } else {
            combine_top(st, ins.x, g->tol);
            ++pc;
        }
    }
}

/* SET: push the union of the members of operand set `set` whose boxes the ray meets
 * within (tmin, best): its BVH (one member per leaf) is traversed, each member met is
 * run and united with what is on top. A ray pays for the members it meets, not for all
 * (issue 13: the subtrahends of a 1000-deep difference chain). */
inline void run_set(const Geometry *g, SpanStack *st, real3 o, real3 d, real tmin, real best, int set) {
    __global const int *rec = g->top + g->top[g->top[TOP_SETS_BASE] + set];
    int n_nodes = rec[0], base = rec[1];
    __global const int *nodes = rec + 2;
    __global const int *blocks = nodes + 2 * n_nodes;
    push_empty(st);
    int todo[64];
    int sp = 0;
    todo[sp++] = 0;
    while (sp > 0) {
        int n = todo[--sp];
        if (!hits_bounds(g->bounds + 6 * (base + n), o, d, tmin, best)) continue;
        int first = nodes[2 * n], count = nodes[2 * n + 1];
        if (count == 0) { todo[sp++] = first + 1; todo[sp++] = first; continue; }
        for (int k = first; k < first + count; ++k) {
            run_block(g, st, o, d, tmin, best, blocks[2 * k], blocks[2 * k + 1]);
            combine_top(st, OP_UNION, g->tol);
        }
    }
}

/* Run instructions [pc, end) of the CSG program along the ray. BEGIN jumps are absolute,
 * so a range must hold whole top-level solids. */
inline int run_range(const Geometry *g, SpanStack *st, real3 o, real3 d, real tmin,
                     real *best, int *best_code, int mode, int pc, int end) {
    st->depth = 0;
    st->start[0] = 0;
    while (pc < end) {
        int4 ins = g->prog[pc];
        switch (ins.x) {
        case OP_SET:
            run_set(g, st, o, d, tmin, *best, ins.y);
            ++pc;
            break;
        case OP_LEAF: {
            real t0, t1; int c0, c1;
            int hit = leaf_span(g, ins.y, o, d, &t0, &t1, &c0, &c1);
            push_span(st, hit, t0, t1, c0, c1);
            ++pc;
            break;
        }
        case OP_BEGIN:
            if ((ins.w && top_empty(st)) || !hits_bounds(g->bounds + 6 * ins.y, o, d, tmin, *best)) {
                push_empty(st);
                pc = ins.z;
            } else {
                ++pc;
            }
            break;
        case OP_ROOT:
            if (root_done(st, tmin, best, best_code, mode)) return 1;
            ++pc;
            break;
        default: /* UNION, INTER, DIFF */
            combine_top(st, ins.x, g->tol);
            ++pc;
            break;
        }
    }
    return 0;
}

/* trace_scene without generated code (scenes too large to compile as generated code in
 * reasonable time, program.py: GENERATED_MAX_INSTRUCTIONS). The host's TOP
 * table (program.py: TOP_LAYOUT) lists the instruction ranges of the unbounded
 * top-level solids, traced in turn, and a BVH over the bounded ones whose node boxes
 * follow the guards' boxes in g->bounds. Same semantics as the generated code. */
inline int trace_scene(const Geometry *g, SpanStack *st, real3 o, real3 d, real tmin,
                       real *best, int *best_code, int mode) {
    __global const int *top = g->top;
    int n_inline = top[TOP_N_INLINE], n_nodes = top[TOP_N_NODES], bvh_base = top[TOP_BVH_BASE];
    __global const int *ranges = top + TOP_HEADER;
    for (int k = 0; k < n_inline; ++k)
        if (run_range(g, st, o, d, tmin, best, best_code, mode, ranges[2 * k], ranges[2 * k + 1])) return 1;
    if (n_nodes > 0) {
        __global const int *nodes = ranges + 2 * n_inline;
        __global const int *solids = nodes + 2 * n_nodes;
        int todo[64];
        int sp = 0;
        todo[sp++] = 0;
        while (sp > 0) {
            int n = todo[--sp];
            if (!hits_bounds(g->bounds + 6 * (bvh_base + n), o, d, tmin, *best)) continue;
            int first = nodes[2 * n], count = nodes[2 * n + 1];
            if (count == 0) { todo[sp++] = first + 1; todo[sp++] = first; continue; }
            for (int k = first; k < first + count; ++k)
                if (run_range(g, st, o, d, tmin, best, best_code, mode, solids[2 * k], solids[2 * k + 1])) return 1;
        }
    }
    return polygons_hit(g, o, d, tmin, best, best_code, mode);
}
#endif
