/*
 * pf_fx.h - internal: the Q-format integer helpers of the fixed-point files
 * (pf_paper_fx.c, pf_robust_fx.c, pf_euler_fx.c). Not a public header: the
 * public API stays the float one.
 *
 * Formats: Qn is a signed (int32_t) or unsigned (uint32_t) integer v for the
 * real number v / 2^n. Q30 holds unit quaternion and unit vector components
 * (|x| < 2, resolution 9.3e-10); products of two Q30 numbers are Q60 in an
 * int64_t (|x| < 8 for any sum of up to four such products: the sums below
 * are components of products of unit quaternions or of dot / cross products
 * of unit vectors, bounded by Cauchy-Schwarz); Q29 holds angles (|x| <= pi).
 *
 * Portability: only fixed-width types. Right shifts of negative numbers are
 * implementation-defined in C99, so none is written: a signed value is
 * shifted as its unsigned two's-complement image (well defined), which gives
 * the low 32 bits of the arithmetic shift whenever the shift is at most 32,
 * and pf_fx_s32 maps those bits back to int32_t without an
 * implementation-defined conversion. gcc compiles both to the plain
 * LSRS/ORR sequence (no branch). Same integers on every target, so host and
 * Cortex-M3 results are bit-identical.
 */
#ifndef PF_FX_H
#define PF_FX_H

#include <stdint.h>

#include "pf_config.h"
#include "pf_math.h"

#ifdef __cplusplus
extern "C" {
#endif

#define PF_FX_ONE ((int32_t)1 << 30) /* 1.0 in Q30 */

typedef struct {
    int32_t x, y, z;
} pf_fxv_t; /* Q30 vector */

typedef struct {
    int32_t w, x, y, z;
} pf_fxq_t; /* Q30 quaternion */

/* The int32_t whose two's-complement bits are u (no implementation-defined
 * conversion; compiles to nothing). */
PF_INLINE int32_t pf_fx_s32(uint32_t u)
{
    return (u <= 0x7fffffffu) ? (int32_t)u : -(int32_t)(~u) - 1;
}

/* floor(v / 2^s) for 0 <= s <= 32, when the result fits an int32_t: the bits
 * shifted into positions 0..31 come from bits s..s+31 <= 63 of v, the same
 * for a logical and an arithmetic shift. */
PF_INLINE int32_t pf_fx_shr(int64_t v, uint32_t s)
{
    return pf_fx_s32((uint32_t)((uint64_t)v >> s));
}

/* A Q60 accumulator rounded to Q30 (to nearest, ties up). */
PF_INLINE int32_t pf_fx_q30(int64_t acc)
{
    return pf_fx_shr(acc + ((int64_t)1 << 29), 30u);
}

PF_INLINE int64_t pf_fx_mul(int32_t a, int32_t b)
{
    return (int64_t)a * (int64_t)b; /* SMULL / SMLAL on the Cortex-M3 */
}

/* Leading zeros of x != 0 (CLZ on the Cortex-M3). */
PF_INLINE uint32_t pf_fx_clz32(uint32_t x)
{
#if defined(__GNUC__)
    return (uint32_t)__builtin_clz(x);
#else
    uint32_t n = 0u;
    while (!(x & 0x80000000u)) {
        x <<= 1;
        ++n;
    }
    return n;
#endif
}

PF_INLINE uint32_t pf_fx_clz64(uint64_t x)
{
    uint32_t hi = (uint32_t)(x >> 32);
    return hi ? pf_fx_clz32(hi) : 32u + pf_fx_clz32((uint32_t)x);
}

/*
 * 1/sqrt(m) for m in Q30, m in [1, 4) (m as an integer in [2^30, 2^32)):
 * returns it in Q31, in [2^30, 2^31 - 1] (clamped below 2^31 so it fits an
 * int32_t and multiplies with SMULL). The seed and the two Newton steps are
 * those of pf_rsqrtf (pf_math.h): seed error below 0.4 %, then 8e-10 relative
 * after two steps, plus the truncations of the Q31 steps; the tests check
 * every m with a float's 24 significant bits (both exponent parities) and
 * random 32-bit m: at most 3 units of Q31 from the exact value.
 * Overflow: every product is of two uint32_t (fits uint64_t); y <= 2^31 and
 * y^2 >> 31 <= 2^31, m y^2 >> 30 < 2^33 is only near 1.0 in Q31 after the
 * seed (m y^2 in [0.98, 1.02]), so (3 - m y^2) / 2 stays positive.
 */
PF_INLINE int32_t pf_fx_rsqrt_m(uint32_t m)
{
    uint32_t y = pf_rsqrt_q31(m); /* pf_math.h: the seed and steps of pf_rsqrtf */
    return (y > 0x7fffffffu) ? 0x7fffffff : (int32_t)y;
}

/*
 * Normalisation: for s = |v|^2 > 0 of an int32_t vector v (any common Q
 * format), computed exactly in a uint64_t, with s < 2^62 (|v| < 2^31; every
 * caller's bound is stated there): y (Q31) and a shift k such that
 * pf_fx_norm_comp(v_i, y, k) = v_i / |v| in Q30. The even normalising shift
 * c of s (c >= 2) puts m = the top 32 bits of s 2^c in [1, 4) (Q30, relative
 * truncation below 2^-30); v' = v 2^k with k = c/2 - 1 then has |v'| in
 * [2^30, 2^31) (fits int32_t) and |v'| = sqrt(m) 2^30, so v_i / |v| =
 * v'_i rsqrt(m) 2^-30: one SMULL and a constant shift per component.
 */
PF_INLINE int32_t pf_fx_rsqrt_norm(uint64_t s, uint32_t *k)
{
    uint32_t c = pf_fx_clz64(s) & ~1u;
    *k = c / 2u - 1u;
    return pf_fx_rsqrt_m((uint32_t)((s << c) >> 32));
}

/* v_i / |v| in Q30 (rounded) for y, k from pf_fx_rsqrt_norm of |v|^2:
 * (v_i 2^k) y 2^-31, |v_i 2^k| < 2^31 so the shift of the unsigned image is
 * exact, and the result is at most 2^30 plus rounding. */
PF_INLINE int32_t pf_fx_norm_comp(int32_t v, int32_t y, uint32_t k)
{
    return pf_fx_shr(pf_fx_mul(pf_fx_s32((uint32_t)v << k), y) + ((int64_t)1 << 30), 31u);
}

/* sqrt(s) for s < 2^64, within 2e-9 relative plus one unit (truncated):
 * s = m 2^(32 - c), sqrt(m) = m rsqrt(m) in Q30, sqrt(s) = sqrt(m)_Q30
 * 2^(1 - c/2). The result is below 2^32. */
PF_INLINE uint32_t pf_fx_isqrt64(uint64_t s)
{
    uint32_t c, m, r;
    if (s == 0u) {
        return 0u;
    }
    c = pf_fx_clz64(s) & ~1u;
    m = (uint32_t)((s << c) >> 32);
    r = (uint32_t)(((uint64_t)m * (uint32_t)pf_fx_rsqrt_m(m)) >> 31); /* Q30, [1, 2) */
    return (c == 0u) ? r << 1 : r >> (c / 2u - 1u);
}

/*
 * round(f 2^q) for a float f with |f| 2^q < 2^31 (the caller guarantees the
 * range: quaternion components are at most 1 + 1 ulp in Q30). Zero and
 * subnormal f (below 2^-126) give 0, and so does anything below half a unit
 * of Qq. Integer operations only (no soft-float call).
 */
PF_INLINE int32_t pf_fx_from_float(float f, int32_t q)
{
    uint32_t u = pf_float_bits(f);
    int32_t e = (int32_t)((u >> 23) & 0xffu);
    int32_t sh = e - 150 + q; /* f 2^q = mant 2^sh, mant in [2^23, 2^24) */
    uint32_t m = (u & 0x007fffffu) | 0x00800000u, v;
    if (e == 0 || sh < -24) {
        v = 0u;
    } else if (sh >= 0) {
        v = m << (uint32_t)sh;
    } else {
        v = ((m >> (uint32_t)(-sh - 1)) + 1u) >> 1; /* to nearest, ties up */
    }
    return (u >> 31) ? -(int32_t)v : (int32_t)v;
}

/* v 2^-q as a float, rounded to nearest (ties away from zero): normalise by
 * CLZ, round the top 24 bits; a carry out of the mantissa lands in the
 * exponent, which is right. Exact for |v| < 2^24. */
PF_INLINE float pf_fx_to_float(int32_t v, int32_t q)
{
    uint32_t sign = (v < 0) ? 0x80000000u : 0u;
    uint32_t a = (v < 0) ? 0u - (uint32_t)v : (uint32_t)v;
    uint32_t lz, m;
    if (a == 0u) {
        return 0.0f;
    }
    lz = pf_fx_clz32(a);
    a <<= lz;                         /* [2^31, 2^32) */
    m = (a >> 8) + ((a >> 7) & 1u);   /* 24 bits, or 2^24 after a carry */
    /* value = (a / 2^31) 2^(31 - lz - q): biased exponent 158 - lz - q */
    return pf_bits_float(sign | (((uint32_t)(158 - (int32_t)lz - q) << 23) + m - 0x00800000u));
}

/* ---- vectors and quaternions in Q30 (shared by pf_fusion_fx.c and
 * pf_robust_fx.c) ---- */

/* The few helpers called several times per update are inlined at every call:
 * on the Cortex-M3 a call returning a struct by memory costs 15-20
 * instructions, a fifth of a normalisation. */
#if defined(__GNUC__)
#define PF_FX_HOT static inline __attribute__((always_inline))
#else
#define PF_FX_HOT static inline
#endif

PF_INLINE pf_quat_t pf_fxq_to_float(pf_fxq_t q)
{
    return pf_quat(pf_fx_to_float(q.w, 30), pf_fx_to_float(q.x, 30), pf_fx_to_float(q.y, 30),
                   pf_fx_to_float(q.z, 30));
}

PF_INLINE pf_fxq_t pf_fxq_from_float(pf_quat_t q)
{
    pf_fxq_t r;
    r.w = pf_fx_from_float(q.w, 30);
    r.x = pf_fx_from_float(q.x, 30);
    r.y = pf_fx_from_float(q.y, 30);
    r.z = pf_fx_from_float(q.z, 30);
    return r;
}

PF_INLINE pf_fxq_t pf_fxq(int32_t w, int32_t x, int32_t y, int32_t z)
{
    pf_fxq_t q;
    q.w = w;
    q.x = x;
    q.y = y;
    q.z = z;
    return q;
}

/* q / |q| for |q| in (0, 2) (s < 2^62; every caller: unit up to rounding,
 * the eq. (19) sum in [0.7, 1], or Shepperd's quaternion in Q28, |q| <= 4). */
PF_FX_HOT pf_fxq_t pf_fxq_normalize(pf_fxq_t q)
{
    uint64_t s = (uint64_t)(pf_fx_mul(q.w, q.w) + pf_fx_mul(q.x, q.x) + pf_fx_mul(q.y, q.y) +
                            pf_fx_mul(q.z, q.z));
    uint32_t k;
    int32_t y = pf_fx_rsqrt_norm(s, &k);
    return pf_fxq(pf_fx_norm_comp(q.w, y, k), pf_fx_norm_comp(q.x, y, k),
                  pf_fx_norm_comp(q.y, y, k), pf_fx_norm_comp(q.z, y, k));
}

PF_INLINE pf_fxv_t pf_fxv(int32_t x, int32_t y, int32_t z)
{
    pf_fxv_t v;
    v.x = x;
    v.y = y;
    v.z = z;
    return v;
}

PF_INLINE uint64_t pf_fxv_norm2(pf_fxv_t v)
{
    return (uint64_t)(pf_fx_mul(v.x, v.x) + pf_fx_mul(v.y, v.y) + pf_fx_mul(v.z, v.z));
}

/* v / |v| for n2 = |v|^2 in (0, 2^62) (|v| < 2 in Q30). */
PF_FX_HOT pf_fxv_t pf_fxv_normalize(pf_fxv_t v, uint64_t n2)
{
    uint32_t k;
    int32_t y = pf_fx_rsqrt_norm(n2, &k);
    return pf_fxv(pf_fx_norm_comp(v.x, y, k), pf_fx_norm_comp(v.y, y, k),
                  pf_fx_norm_comp(v.z, y, k));
}

#ifdef __cplusplus
}
#endif

#endif /* PF_FX_H */
