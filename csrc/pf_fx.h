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

/* ---- vectors and quaternions in Q30 (shared by pf_paper_fx.c and
 * pf_robust_fx.c) ---- */

/* The few helpers called several times per update are inlined at every call:
 * on the Cortex-M3 a call returning a struct by memory costs a sizeable
 * share of a normalisation. */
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

/* ---- rates, the gyro increment, Q30 quaternions and vectors ---- */

/* round(f 2^q) in *out when |f| 2^q < 2^lim (lim <= 31), from the
 * exponent alone (f = m 2^(e - 150), m < 2^24); 0 for NaN, Inf or a value
 * out of range. Zero and subnormal f give 0. */
PF_FX_HOT int pf_fx_in(float f, int32_t q, int32_t lim, int32_t *out)
{
    int32_t e = (int32_t)((pf_float_bits(f) >> 23) & 0xffu);
    if (e == 255 || e + q > 126 + lim) {
        return 0;
    }
    *out = pf_fx_from_float(f, q);
    return 1;
}

/* Rates: three Q24 values of a float vector, |x| < 64 rad/s. */
PF_FX_HOT int pf_fx_rate_in(pf_vec3_t v, pf_fxv_t *out)
{
    return pf_fx_in(v.x, 24, 30, &out->x) && pf_fx_in(v.y, 24, 30, &out->y) &&
           pf_fx_in(v.z, 24, 30, &out->z);
}

/* dt / 2 as its significand md and the shift sh of pf_fx_half: for dt / 2 =
 * md 2^(ed - 150) with the biased exponent ed in [112, 143] (dt / 2 in
 * [2^-15, 2^17) s), sh = 144 - ed is in [1, 32], pf_fx_shr's range, and
 * 29 + sh < 63; 0 outside (the float step then runs). */
PF_FX_HOT int pf_fx_half_dt(float half_dt_s, int32_t *md, uint32_t *sh)
{
    uint32_t ub = pf_float_bits(half_dt_s), ed = (ub >> 23) & 0xffu;
    if (ed < 112u || ed > 143u) {
        return 0;
    }
    *sh = 144u - ed;
    *md = (int32_t)((ub & 0x007fffffu) | 0x00800000u);
    return 1;
}

/* The gyro increment's half angle h_i = u_i dt / 2 in Q30 (eq. (7)) for a
 * Q24 rate u_i (|u_i| < 3 2^30: a rate, plus bias and correction in the
 * robust step) and md, sh of pf_fx_half_dt: u md 2^-sh, rounded; 0 when
 * |h_i| >= 0.5 (outside the envelope). The product is below 3 2^54. */
PF_FX_HOT int pf_fx_half(int64_t u, int32_t md, uint32_t sh, int32_t *h)
{
    int64_t p = u * (int64_t)md;
    int64_t lim = (int64_t)1 << (29u + sh);
    if (p >= lim || p <= -lim) {
        return 0;
    }
    *h = pf_fx_shr(p + ((int64_t)1 << (sh - 1u)), sh);
    return 1;
}

/* Hamilton product a (x) b in Q30 (pf_quat_mul). */
PF_FX_HOT pf_fxq_t pf_fxq_mul(pf_fxq_t a, pf_fxq_t b)
{
    return pf_fxq(pf_fx_q30(pf_fx_mul(a.w, b.w) - pf_fx_mul(a.x, b.x) - pf_fx_mul(a.y, b.y) -
                            pf_fx_mul(a.z, b.z)),
                  pf_fx_q30(pf_fx_mul(a.w, b.x) + pf_fx_mul(a.x, b.w) + pf_fx_mul(a.y, b.z) -
                            pf_fx_mul(a.z, b.y)),
                  pf_fx_q30(pf_fx_mul(a.w, b.y) - pf_fx_mul(a.x, b.z) + pf_fx_mul(a.y, b.w) +
                            pf_fx_mul(a.z, b.x)),
                  pf_fx_q30(pf_fx_mul(a.w, b.z) + pf_fx_mul(a.x, b.y) - pf_fx_mul(a.y, b.x) +
                            pf_fx_mul(a.z, b.w)));
}

/* a x b in Q30, truncated (used where half a unit of bias does not
 * accumulate: the acc/mag and tilt targets). */
PF_INLINE pf_fxv_t pf_fxv_cross(pf_fxv_t a, pf_fxv_t b)
{
    return pf_fxv(pf_fx_shr(pf_fx_mul(a.y, b.z) - pf_fx_mul(a.z, b.y), 30u),
                  pf_fx_shr(pf_fx_mul(a.z, b.x) - pf_fx_mul(a.x, b.z), 30u),
                  pf_fx_shr(pf_fx_mul(a.x, b.y) - pf_fx_mul(a.y, b.x), 30u));
}

/* R(q) v = v + 2 (w (u x v) + u x (u x v)) for unit q (pf_quat_rotate). The
 * bracket is (R(q) v - v) / 2, at most 1; it is kept in Q60 and doubled on
 * the way to Q30. */
PF_INLINE pf_fxv_t pf_fxq_rotate(pf_fxq_t q, pf_fxv_t v)
{
    pf_fxv_t u = pf_fxv(q.x, q.y, q.z), t = pf_fxv_cross(u, v);
    int64_t cx = pf_fx_mul(q.w, t.x) + pf_fx_mul(u.y, t.z) - pf_fx_mul(u.z, t.y);
    int64_t cy = pf_fx_mul(q.w, t.y) + pf_fx_mul(u.z, t.x) - pf_fx_mul(u.x, t.z);
    int64_t cz = pf_fx_mul(q.w, t.z) + pf_fx_mul(u.x, t.y) - pf_fx_mul(u.y, t.x);
    const int64_t half = (int64_t)1 << 28;
    return pf_fxv(pf_fx_shr(pf_fx_mul(v.x, (int32_t)1 << 29) + cx + half, 29u),
                  pf_fx_shr(pf_fx_mul(v.y, (int32_t)1 << 29) + cy + half, 29u),
                  pf_fx_shr(pf_fx_mul(v.z, (int32_t)1 << 29) + cz + half, 29u));
}

/* The rows of R(q) (body to earth) for unit q in Q30: diagonal
 * 1 - 2 (. + .), off-diagonal 2 (. -+ .), from Q60, the diagonal as
 * (2^59 - (. + .)) / 2^29 so that no intermediate leaves int32_t (2 (. + .)
 * reaches 2 in a half turn: 2^31 in Q30). Every entry is in [-1, 1] up to
 * rounding. */
PF_FX_HOT void pf_fxq_matrix(pf_fxq_t q, pf_fxv_t *r0, pf_fxv_t *r1, pf_fxv_t *r2)
{
    int64_t xx = pf_fx_mul(q.x, q.x), yy = pf_fx_mul(q.y, q.y), zz = pf_fx_mul(q.z, q.z);
    int64_t xy = pf_fx_mul(q.x, q.y), xz = pf_fx_mul(q.x, q.z), yz = pf_fx_mul(q.y, q.z);
    int64_t wx = pf_fx_mul(q.w, q.x), wy = pf_fx_mul(q.w, q.y), wz = pf_fx_mul(q.w, q.z);
    const int64_t half = (int64_t)1 << 28, one = ((int64_t)1 << 59) + half;
    *r0 = pf_fxv(pf_fx_shr(one - (yy + zz), 29u), pf_fx_shr(xy - wz + half, 29u),
                 pf_fx_shr(xz + wy + half, 29u));
    *r1 = pf_fxv(pf_fx_shr(xy + wz + half, 29u), pf_fx_shr(one - (xx + zz), 29u),
                 pf_fx_shr(yz - wx + half, 29u));
    *r2 = pf_fxv(pf_fx_shr(xz - wy + half, 29u), pf_fx_shr(yz + wx + half, 29u),
                 pf_fx_shr(one - (xx + yy), 29u));
}

/* Row i of R(q) (body to earth) times v, for Q30 R and any Qn v: Qn. */
PF_FX_HOT int32_t pf_fx_row_dot(pf_fxv_t r, pf_fxv_t v)
{
    return pf_fx_q30(pf_fx_mul(r.x, v.x) + pf_fx_mul(r.y, v.y) + pf_fx_mul(r.z, v.z));
}

#ifdef __cplusplus
}
#endif

#endif /* PF_FX_H */
