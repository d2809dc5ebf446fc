/*
 * pf_math.h - small vector and quaternion math, passed by value.
 *
 * Conventions (docs/design.md): quaternions are [w, x, y, z];
 * q rotates body-frame vectors into the earth frame: v_E = q * v_A * conj(q).
 * Everything is single precision; every literal carries an `f` so nothing is
 * promoted to double (the Cortex-M3 has no FPU, and a double costs several
 * times a float there).
 */
#ifndef PF_MATH_H
#define PF_MATH_H

#include <stdint.h>
#include <string.h>
#include <math.h>

#include "pf_config.h"

typedef struct {
    float x, y, z;
} pf_vec3_t;

typedef struct {
    float w, x, y, z;
} pf_quat_t;

/* ---- scalars ----------------------------------------------------------- */

/* Bits of a float, without type punning through a union (C99 aliasing). */
PF_INLINE uint32_t pf_float_bits(float f)
{
    uint32_t u;
    memcpy(&u, &f, sizeof u);
    return u;
}

PF_INLINE float pf_bits_float(uint32_t u)
{
    float f;
    memcpy(&f, &u, sizeof f);
    return f;
}

/* 1 when f is neither NaN nor +-Inf: exponent field not all ones. An integer
 * test, so it costs the same on every target and needs no libm. */
PF_INLINE int pf_isfinite(float f)
{
    return (pf_float_bits(f) & 0x7f800000u) != 0x7f800000u;
}

PF_INLINE float pf_absf(float f)
{
    return pf_bits_float(pf_float_bits(f) & 0x7fffffffu);
}

/*
 * Float comparisons as integer comparisons. On a core without FPU every
 * float compare is a call into the soft-float library; these are a few
 * integer instructions and give the same answer for the arguments stated.
 */

/* 1 when f < 0 (f not NaN); -0 is not below 0, as with the float compare. */
PF_INLINE int pf_lt0(float f)
{
    return pf_float_bits(f) > 0x80000000u;
}

/* A key that orders floats as they compare: for a, b not NaN, a < b exactly
 * when pf_float_key(a) < pf_float_key(b), except that -0 orders below +0.
 * (Negative floats map to ~bits, non-negative ones to bits + 2^31.) */
PF_INLINE uint32_t pf_float_key(float f)
{
    uint32_t u = pf_float_bits(f);
    return u ^ ((0u - (u >> 31)) | 0x80000000u);
}

/* x clamped to [-lim, lim], lim given as the bits of a non-negative float.
 * Non-negative floats order like their bit patterns, so the test is an
 * integer compare (cheap without an FPU); NaN clamps to +-lim. */
PF_INLINE float pf_clip_abs(float x, uint32_t lim_bits)
{
    uint32_t u = pf_float_bits(x);
    if ((u & 0x7fffffffu) > lim_bits) {
        return pf_bits_float((u & 0x80000000u) | lim_bits);
    }
    return x;
}

/* 1/sqrt(m) for m in Q30 with m in [1, 4) (an integer in [2^30, 2^32)),
 * in Q31: y in [2^30, 2^31]. A 192-entry seed (relative error below 0.4 %)
 * and two Newton steps y <- y (3 - m y^2) / 2 with 32x32->64 multiplies (a
 * single UMULL each on the Cortex-M3); each step squares the error, so two
 * leave 1.5^3 (0.0039)^4 = 8e-10 relative, plus the Q31 truncations. Shared
 * by the float pf_rsqrtf and the fixed-point path (pf_fx.h). */
PF_INLINE uint32_t pf_rsqrt_q31(uint32_t m)
{
    /* seed[i] = round(2^15 / sqrt(1 + (i + 0.5) / 64)), i = 0..191, m in [1, 4) */
    static const uint16_t seed[192] = {
        32641, 32391, 32146, 31907, 31673, 31445, 31221, 31002, 30787, 30577, 30371, 30169,
        29972, 29778, 29587, 29401, 29217, 29038, 28861, 28688, 28518, 28350, 28186, 28024,
        27866, 27709, 27556, 27405, 27256, 27110, 26966, 26825, 26686, 26548, 26413, 26280,
        26149, 26020, 25893, 25767, 25644, 25522, 25402, 25283, 25167, 25051, 24938, 24826,
        24715, 24606, 24498, 24392, 24287, 24184, 24081, 23980, 23881, 23782, 23685, 23589,
        23494, 23400, 23307, 23216, 23125, 23036, 22947, 22860, 22774, 22688, 22604, 22520,
        22437, 22356, 22275, 22195, 22116, 22037, 21960, 21883, 21808, 21732, 21658, 21585,
        21512, 21440, 21368, 21298, 21228, 21159, 21090, 21022, 20955, 20888, 20822, 20757,
        20692, 20628, 20564, 20501, 20439, 20377, 20316, 20255, 20195, 20135, 20076, 20017,
        19959, 19902, 19845, 19788, 19732, 19676, 19621, 19566, 19512, 19458, 19405, 19352,
        19299, 19247, 19196, 19144, 19093, 19043, 18993, 18943, 18894, 18845, 18797, 18749,
        18701, 18653, 18606, 18560, 18513, 18467, 18422, 18376, 18331, 18287, 18242, 18198,
        18155, 18111, 18068, 18025, 17983, 17941, 17899, 17857, 17816, 17775, 17734, 17694,
        17654, 17614, 17574, 17535, 17496, 17457, 17418, 17380, 17342, 17304, 17267, 17229,
        17192, 17155, 17119, 17082, 17046, 17010, 16974, 16939, 16904, 16869, 16834, 16799,
        16765, 16731, 16697, 16663, 16629, 16596, 16563, 16530, 16497, 16465, 16432, 16400,
    };
    uint32_t y = (uint32_t)seed[(m >> 24) - 64u] << 16; /* Q31, y in (0.5, 1] */
    uint32_t y2, my2, t;
    int32_t i;
    for (i = 0; i < 2; ++i) {
        y2 = (uint32_t)(((uint64_t)y * y) >> 31);   /* Q31, y^2 in (0.25, 1] */
        my2 = (uint32_t)(((uint64_t)m * y2) >> 30); /* Q31, m y^2 near 1 */
        t = 0xC0000000u - (my2 >> 1);               /* Q31, (3 - m y^2) / 2 */
        y = (uint32_t)(((uint64_t)y * t) >> 31);
    }
    return y;
}

/*
 * 1/sqrt(x) for x > 0.
 *
 * Integer path (PF_RSQRT_INTEGER): write x = m * 2^e with m in [1, 4) and e
 * even, seed 1/sqrt(m) from a 192-entry table (relative error below 0.4 %),
 * then two Newton steps y <- y (3 - m y^2) / 2 in unsigned Q31 with
 * 32x32->64 multiplies (a single UMULL on the Cortex-M3). Two steps take the
 * error to 1.5^3 (0.0039)^4 = 8e-10 relative (each step squares it), so the
 * final rounding to 24 bits is within 0.52 ulp (checked exhaustively over
 * every mantissa and exponent parity in the tests). Zero, subnormal,
 * negative, infinite and NaN inputs take the float path, which returns +Inf
 * for 0 and NaN for NaN as 1/sqrtf does.
 */
PF_INLINE float pf_rsqrtf(float x)
{
#if PF_RSQRT_INTEGER
    uint32_t u = pf_float_bits(x);
    uint32_t ebits = (u >> 23) & 0xffu;
    if (ebits != 0u && ebits != 0xffu && (u & 0x80000000u) == 0u) {
        int32_t e = (int32_t)ebits - 127;
        uint32_t mant = (u & 0x007fffffu) | 0x00800000u; /* m * 2^23, m in [1, 2) */
        uint32_t m;                                      /* Q30, m in [1, 4) */
        uint32_t y;
        if (e & 1) {
            m = mant << 8; /* x = (2 m) 2^(e - 1) */
            e -= 1;
        } else {
            m = mant << 7;
        }
        y = pf_rsqrt_q31(m);
        /* y in [2^30, 2^31] is 1/sqrt(m) in Q31. Round to a 24-bit mantissa;
         * a carry out of the mantissa lands in the exponent field, which is
         * exactly right (0.99999... rounds up to 1.0). */
        return pf_bits_float(((uint32_t)(126 - e / 2) << 23) + ((y + 64u) >> 7) - 0x00800000u);
    }
#endif
    return 1.0f / sqrtf(x);
}

/* sqrt(x) for x >= 0 from the reciprocal square root: x * (1/sqrt(x)).
 * Within 2 ulp of sqrtf, and about a fifth of its cost on a Cortex-M3. */
PF_INLINE float pf_sqrtf(float x)
{
    /* x > 0 as an integer test: bits in [1, +Inf] (NaN and negatives give 0). */
    return (pf_float_bits(x) - 1u < 0x7f800000u) ? x * pf_rsqrtf(x) : 0.0f;
}

/* ---- vectors ----------------------------------------------------------- */

PF_INLINE pf_vec3_t pf_vec3(float x, float y, float z)
{
    pf_vec3_t v;
    v.x = x;
    v.y = y;
    v.z = z;
    return v;
}

PF_INLINE pf_vec3_t pf_vec3_add(pf_vec3_t a, pf_vec3_t b)
{
    return pf_vec3(a.x + b.x, a.y + b.y, a.z + b.z);
}

PF_INLINE pf_vec3_t pf_vec3_sub(pf_vec3_t a, pf_vec3_t b)
{
    return pf_vec3(a.x - b.x, a.y - b.y, a.z - b.z);
}

PF_INLINE pf_vec3_t pf_vec3_scale(pf_vec3_t a, float s)
{
    return pf_vec3(a.x * s, a.y * s, a.z * s);
}

PF_INLINE float pf_vec3_dot(pf_vec3_t a, pf_vec3_t b)
{
    return a.x * b.x + a.y * b.y + a.z * b.z;
}

PF_INLINE pf_vec3_t pf_vec3_cross(pf_vec3_t a, pf_vec3_t b)
{
    return pf_vec3(a.y * b.z - a.z * b.y, a.z * b.x - a.x * b.z, a.x * b.y - a.y * b.x);
}

PF_INLINE float pf_vec3_norm(pf_vec3_t a)
{
    return pf_sqrtf(pf_vec3_dot(a, a));
}

PF_INLINE int pf_vec3_isfinite(pf_vec3_t a)
{
    return pf_isfinite(a.x) && pf_isfinite(a.y) && pf_isfinite(a.z);
}

/* ---- quaternions ------------------------------------------------------- */

PF_INLINE pf_quat_t pf_quat(float w, float x, float y, float z)
{
    pf_quat_t q;
    q.w = w;
    q.x = x;
    q.y = y;
    q.z = z;
    return q;
}

PF_INLINE pf_quat_t pf_quat_identity(void)
{
    return pf_quat(1.0f, 0.0f, 0.0f, 0.0f);
}

/* Hamilton product a (x) b: apply b first, then a. */
PF_INLINE pf_quat_t pf_quat_mul(pf_quat_t a, pf_quat_t b)
{
    return pf_quat(a.w * b.w - a.x * b.x - a.y * b.y - a.z * b.z,
                   a.w * b.x + a.x * b.w + a.y * b.z - a.z * b.y,
                   a.w * b.y - a.x * b.z + a.y * b.w + a.z * b.x,
                   a.w * b.z + a.x * b.y - a.y * b.x + a.z * b.w);
}

PF_INLINE pf_quat_t pf_quat_conj(pf_quat_t q)
{
    return pf_quat(q.w, -q.x, -q.y, -q.z);
}

PF_INLINE float pf_quat_dot(pf_quat_t a, pf_quat_t b)
{
    return a.w * b.w + a.x * b.x + a.y * b.y + a.z * b.z;
}

PF_INLINE int pf_quat_isfinite(pf_quat_t q)
{
    return pf_isfinite(q.w) && pf_isfinite(q.x) && pf_isfinite(q.y) && pf_isfinite(q.z);
}

/* q / |q|; the caller guarantees |q| > 0 and finite. */
PF_INLINE pf_quat_t pf_quat_normalize(pf_quat_t q)
{
    float s = pf_rsqrtf(pf_quat_dot(q, q));
    return pf_quat(q.w * s, q.x * s, q.y * s, q.z * s);
}

/* R(q) v = q * v * conj(q) for unit q, as v + 2 w (u x v) + 2 u x (u x v). */
PF_INLINE pf_vec3_t pf_quat_rotate(pf_quat_t q, pf_vec3_t v)
{
    pf_vec3_t u = pf_vec3(q.x, q.y, q.z);
    pf_vec3_t t = pf_vec3_scale(pf_vec3_cross(u, v), 2.0f);
    return pf_vec3_add(pf_vec3_add(v, pf_vec3_scale(t, q.w)), pf_vec3_cross(u, t));
}

/* The inverse rotation conj(q) * v * q: earth-frame vectors into the body. */
PF_INLINE pf_vec3_t pf_quat_rotate_inv(pf_quat_t q, pf_vec3_t v)
{
    return pf_quat_rotate(pf_quat_conj(q), v);
}

#endif /* PF_MATH_H */
