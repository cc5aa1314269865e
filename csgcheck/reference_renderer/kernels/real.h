/* real.h: the floating-point type of the whole kernel, chosen by a define.
 *
 * -DREAL_DOUBLE builds everything in fp64 (cl_khr_fp64), otherwise fp32.
 * The host prepends the scene-specific defines (HAS_SPHERE, MAX_SPANS, ...);
 * see reference_renderer/program.py:defines().
 */
#ifndef REAL_H
#define REAL_H

#ifdef REAL_DOUBLE
#pragma OPENCL EXTENSION cl_khr_fp64 : enable
typedef double real;
typedef double3 real3;
typedef long int_real; /* the integer type of the same width, for ulp offsets */
#define R(x) (x)
#define REAL_EPS DBL_EPSILON
#define as_int_real as_long
#define as_real as_double
#else
typedef float real;
typedef float3 real3;
typedef int int_real;
#define R(x) (x##f)
#define REAL_EPS FLT_EPSILON
#define as_int_real as_int
#define as_real as_float
#endif

#define BIG ((real)INFINITY)

/* The reflection depth (thesis 4.5's RDEPTH) for params block P: the scene's own program
 * has it as a define, the generic one reads it at run time, serving scenes of every depth. */
#ifdef RDEPTH
#define RDEPTH_OF(P) RDEPTH
#else
#define RDEPTH_OF(P) ((int)(P)[P_RDEPTH])
#endif

/* A surface code names where a span ends: (primitive << 4) | (surface << 1) | flip.
 * flip is set for surfaces taken from the right operand of a difference
 * (thesis 5: their normals face the other way). NO_SURFACE marks an end at infinity. */
#define NO_SURFACE (-1)
#define CODE(prim, surf) (((prim) << 4) | ((surf) << 1))
#define CODE_PRIM(c) ((c) >> 4)
#define CODE_SURF(c) (((c) >> 1) & 7)
#define CODE_FLIP(c) ((c) & 1)

inline real3 load3(__global const real *p) { return (real3)(p[0], p[1], p[2]); }
inline real3 cload3(__constant real *p) { return (real3)(p[0], p[1], p[2]); }

/* Solve a t^2 + 2 b t + c = 0 given disc = b^2 - a c > 0 by the stable form
 * q = -(b + sign(b) sqrt(disc)), t0 = c / q, t1 = q / a (RT Gems ch. 7 eq. 10);
 * returns the roots sorted. */
inline void stable_roots(real a, real b, real c, real disc, real *t0, real *t1) {
    real q = -(b + copysign(sqrt(disc), b));
    real r0 = c / q, r1 = q / a;
    if (q == R(0.0)) { r0 = -b / a; r1 = r0; }
    *t0 = fmin(r0, r1);
    *t1 = fmax(r0, r1);
}

#endif
