/* packet.h: the packet tracer's types (issue 13). One work item traces a packet of
 * LANES rays, one per SIMD lane: 16 fp32 rays (float16) or 8 fp64 rays (double8), one
 * AVX-512 register each. Every value of a ray is a vector of its packet's values;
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

#ifdef REAL_DOUBLE
#define LANES 8
typedef double8 realV;
typedef long8 maskV;
typedef int8 intV;
typedef uint8 uintV;
#define vloadR vload8
#define vstoreR vstore8
#define vloadI vload8
#define vstoreI vstore8
#define IM(m) convert_int8(m)
#define RM(m) convert_long8(m)
#define convert_realV convert_double8
#define convert_floatV convert_float8
#define convert_intV convert_int8
#else
#define LANES 16
typedef float16 realV;
typedef int16 maskV;
typedef int16 intV;
typedef uint16 uintV;
#define vloadR vload16
#define vstoreR vstore16
#define vloadI vload16
#define vstoreI vstore16
#define IM(m) (m)
#define RM(m) (m)
#define convert_realV convert_float16
#define convert_floatV convert_float16
#define convert_intV convert_int16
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
