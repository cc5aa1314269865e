/* packet.h: the packet tracer's types (issue 13). One work item traces a packet of
 * LANES rays, one per SIMD lane (16 fp32 rays, float16, or 8 fp64 rays, double8, on
 * AVX-512; 8 and 8 on AVX2). Every value of a ray is a vector of its packet's values;
 * control flow that differs between rays becomes a lane mask and select(), and the
 * packet skips work only when no lane needs it (any()).
 *
 * Why packets (benchmarks/simd_candidates.py, PoCL 3.1 pthread device, 2 Skylake-AVX512
 * cores): PoCL does not vectorise the one-ray-per-work-item kernel across work items
 * ("loop not vectorized: control flow cannot be substituted for a select",
 * POCL_VECTORIZER_REMARKS=1), so the scalar tracer used one lane of sixteen; packets of
 * 16 fp32 rays ran the sphere test 4.5x the one-ray loop, 8 fp64 rays 1.7-2.2x, and a
 * branch-free one-ray kernel 0.33-0.45x.
 *
 * Masks: a comparison of realV gives maskV (-1 true, 0 false, the element width of
 * realV: long8 for double8); intV (codes, counts) is always int-wide, so a mask used to
 * select ints goes through IM() and an int comparison used as a real mask through RM().
 */
#ifndef PACKET_H
#define PACKET_H

/* Every packet function but the scene's trace_packet is inlined into its caller: a
 * list's capacity is a constant there, so the merge loops unroll and the lists stay in
 * registers (called, combine_v ran its loops over lists in memory: 12 % of an fp64 frame,
 * perf). trace_packet, called for the primary ray, the feelers and their self test, is
 * left to the compiler: forced inline it took the build of scene 1 from 2.6 to 8 s and
 * rendered no faster. */
#define PACKET_INLINE inline __attribute__((always_inline))
/* The few large steps of a packet's ray tree (its surfaces, its shading, the tree itself)
 * are called, not inlined: PoCL's build time grows faster than a function's size, and
 * called they took the build of scene 1 from 3.5 to 2.2 s (fp32; 2.6 to 2.1 s in fp64)
 * for 3-4 % of its render time (A/B in one process). */
#define PACKET_CALL __attribute__((noinline))

/* LANES: PACKET_LANES, set by the host to as many as one of the device's registers holds
 * 32-bit values, at most 16 fp32 / 8 fp64 (program.packet_lanes: 16 / 8 on AVX-512, 8 / 8
 * on AVX2), else one AVX-512 register. A packet wider than the registers is split by the
 * compiler into several, and with twice the live values spills: on an AVX2 EPYC 8 fp32
 * lanes ran thesis scenes 1 and 3 1.26x and 1.31x as fast as 16 (2026-12-22). */
#ifndef PACKET_LANES
#ifdef REAL_DOUBLE
#define PACKET_LANES 8
#else
#define PACKET_LANES 16
#endif
#endif
#define LANES PACKET_LANES
#define PACKET_CAT_(a, b) a##b
#define PACKET_CAT(a, b) PACKET_CAT_(a, b)
#define VEC(name) PACKET_CAT(name, PACKET_LANES) /* VEC(float): float16 for 16 lanes */

#ifdef REAL_DOUBLE
typedef VEC(double) realV;
typedef VEC(long) maskV;
#define IM(m) VEC(convert_int)(m)
#define RM(m) VEC(convert_long)(m)
#define convert_realV VEC(convert_double)
#else
typedef VEC(float) realV;
typedef VEC(int) maskV;
#define IM(m) (m)
#define RM(m) (m)
#define convert_realV VEC(convert_float)
#endif
typedef VEC(int) intV;
typedef VEC(uint) uintV;
#define vloadR VEC(vload)
#define vstoreR VEC(vstore)
#define vloadI VEC(vload)
#define vstoreI VEC(vstore)
#define convert_floatV VEC(convert_float)
#define convert_intV VEC(convert_int)
#define as_uintV VEC(as_uint)
/* 0, 1, ..., LANES - 1 */
#if PACKET_LANES == 4
#define LANE_IDS ((intV)(0, 1, 2, 3))
#elif PACKET_LANES == 8
#define LANE_IDS ((intV)(0, 1, 2, 3, 4, 5, 6, 7))
#elif PACKET_LANES == 16
#define LANE_IDS ((intV)(0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 13, 14, 15))
#else
#error "PACKET_LANES must be 4, 8 or 16"
#endif

/* A 3-vector of packets (structure of arrays: x, y, z each one register). */
typedef struct {
    realV x, y, z;
} V3;

PACKET_INLINE V3 v3(realV x, realV y, realV z) { V3 r = {x, y, z}; return r; }
PACKET_INLINE V3 v3b(real3 a) { return v3((realV)(a.x), (realV)(a.y), (realV)(a.z)); }
PACKET_INLINE V3 v3add(V3 a, V3 b) { return v3(a.x + b.x, a.y + b.y, a.z + b.z); }
PACKET_INLINE V3 v3sub(V3 a, V3 b) { return v3(a.x - b.x, a.y - b.y, a.z - b.z); }
PACKET_INLINE V3 v3mul(V3 a, V3 b) { return v3(a.x * b.x, a.y * b.y, a.z * b.z); }
PACKET_INLINE V3 v3scale(realV s, V3 a) { return v3(s * a.x, s * a.y, s * a.z); }
PACKET_INLINE V3 v3neg(V3 a) { return v3(-a.x, -a.y, -a.z); }
PACKET_INLINE V3 v3abs(V3 a) { return v3(fabs(a.x), fabs(a.y), fabs(a.z)); }
/* the scalar tracer's formulas lane by lane: a lane agrees with it to rounding (the
 * order of dot()'s terms and fused multiply-adds are the compiler's), which the tests
 * bound (ID maps outside the edge band, colour to 1e-4 in fp64) */
PACKET_INLINE realV v3dot(V3 a, V3 b) { return a.x * b.x + a.y * b.y + a.z * b.z; }
PACKET_INLINE realV v3dotb(real3 a, V3 b) { return a.x * b.x + a.y * b.y + a.z * b.z; }
PACKET_INLINE realV v3len(V3 a) { return sqrt(v3dot(a, a)); }
/* one division, not three (in fp64 a division costs more than the rest of a normalisation;
 * the result moves by an ulp) */
PACKET_INLINE V3 v3norm(V3 a) { return v3scale((realV)(R(1.0)) / v3len(a), a); }
PACKET_INLINE V3 v3sel(V3 a, V3 b, maskV m) { return v3(select(a.x, b.x, m), select(a.y, b.y, m), select(a.z, b.z, m)); }

/* Lane k of a packet. */
PACKET_INLINE int lane_i(intV v, int k) { int a[LANES]; vstoreI(v, 0, a); return a[k]; }

#endif
