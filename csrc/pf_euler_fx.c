/*
 * pf_euler_fx.c - eq. (20) (roll misprint corrected, docs/design.md) and the
 * compass heading with Q30 / Q29 integer internals behind the float API of
 * pf_euler.h; pf_euler.c calls these when PF_FIXED is 1.
 *
 * The matrix terms are formed in Q60 from the Q30 quaternion and rounded to
 * Q30 (halved, as in pf_euler.c: atan2 depends only on the ratio); atan2 is
 * an integer octant reduction, a reciprocal by one UDIV seed and one Newton
 * step, and a degree-15 odd minimax polynomial in Q30; angles are Q29
 * (|angle| <= pi < 4). Worst case against the exact atan2 of the Q30 terms:
 * 3.7e-8 rad from the polynomial plus a few units of Q29/Q30 (at most 5e-8
 * rad, 2.9e-6 deg, the bound tests/test_fixed.py checks); the float
 * rounding of the input quaternion then adds what it adds to the float path
 * (amplified by 1 / cos(pitch) for roll and yaw).
 */
#include "pf_euler.h"
#include "pf_fx.h"

#define PF_FX_PI_Q29 1686629713       /* round(pi 2^29) */
#define PF_FX_HALF_PI_Q29 843314857   /* round(pi/2 2^29) */
#define PF_FX_TWO_PI_Q28 1686629713   /* round(2 pi 2^28) */
#define PF_FX_HALF_PI_Q28 421657428   /* round(pi/2 2^28) */

/* pf_euler.c's constant, for the heading's last range check. */
#define PF_FX_TWO_PI_F 6.28318531f

int32_t pf_euler_fx_atan2(int32_t y, int32_t x)
{
    /* atan(z) = z P(z^2) on [0, 1], P of degree 7 in z^2: minimax
     * (Lawson-weighted least squares in float64, error 3.75e-8 rad), Q30. */
    static const int32_t c[8] = {1073741111, -357876655, 214174615, -149342756,
                                 103532261,  -60035339,  23475126,  -4353545};
    uint32_t ax = (x < 0) ? 0u - (uint32_t)x : (uint32_t)x;
    uint32_t ay = (y < 0) ? 0u - (uint32_t)y : (uint32_t)y;
    uint32_t mx = (ay > ax) ? ay : ax, mn = (ay > ax) ? ax : ay;
    uint32_t lz, r0, p, r1, z, u2;
    int32_t z2, s, r;
    int32_t i;
    if (mx == 0u) {
        return 0;
    }
    lz = pf_fx_clz32(mx);
    mx <<= lz; /* [2^31, 2^32): X = mx 2^-32 in [0.5, 1) */
    mn <<= lz; /* mn <= mx */
    /* 1/X in Q30: seed (2^32 - 1) / (mx >> 16) = 2^48 / mx within 2^-14
     * relative (one UDIV), then one Newton step R (2 - X R): error below
     * 2^-28, and from below, so R1 <= 1/X <= 2 (2^31 in Q30). */
    r0 = (0xffffffffu / (mx >> 16)) << 14;
    p = (uint32_t)(((uint64_t)mx * r0) >> 32); /* X R0 in Q30, near 1 */
    r1 = (uint32_t)(((uint64_t)r0 * (0x80000000u - p)) >> 30);
    z = (uint32_t)(((uint64_t)mn * r1) >> 32); /* mn / mx in Q30, <= 2^30 */
    /* Horner with z^2 in Q31 (clamped below 1.0) and the partial sums in
     * Q30, doubled to Q31 for each product (they are below 0.34 in
     * magnitude, all but the last which is not multiplied by z^2): the
     * product's high word is then Q30 directly (one SMULL, no shift). */
    u2 = (uint32_t)(((uint64_t)z * z) >> 29); /* z <= 2^30 + 2: below 2^32 */
    z2 = (u2 > 0x7fffffffu) ? 0x7fffffff : (int32_t)u2;
    s = c[7];
    for (i = 6; i >= 0; --i) {
        s = c[i] + pf_fx_shr(pf_fx_mul(2 * s, z2), 32u);
    }
    r = pf_fx_shr(pf_fx_mul(s, (int32_t)z) + ((int64_t)1 << 30), 31u); /* Q29, [0, pi/4] */
    if (ay > ax) {
        r = PF_FX_HALF_PI_Q29 - r;
    }
    if (x < 0) {
        r = PF_FX_PI_Q29 - r;
    }
    return (y < 0) ? -r : r;
}

/* The quaternion in Q30, or 0 when it is not finite or |q|^2 > 1.5 (then
 * the Q30 terms could overflow; a unit quaternion is far inside). */
static int pf_fx_quat_in(pf_quat_t q, int32_t *w, int32_t *x, int32_t *y, int32_t *z)
{
    uint64_t n2;
    /* |q_i| < 2 (exponent field below 128) keeps pf_fx_from_float in range. */
    if (((pf_float_bits(q.w) >> 23) & 0xffu) >= 128u || ((pf_float_bits(q.x) >> 23) & 0xffu) >= 128u ||
        ((pf_float_bits(q.y) >> 23) & 0xffu) >= 128u || ((pf_float_bits(q.z) >> 23) & 0xffu) >= 128u) {
        return 0;
    }
    *w = pf_fx_from_float(q.w, 30);
    *x = pf_fx_from_float(q.x, 30);
    *y = pf_fx_from_float(q.y, 30);
    *z = pf_fx_from_float(q.z, 30);
    /* Each square below 2^62 (|q_i| < 2): the sum fits a uint64_t. */
    n2 = (uint64_t)pf_fx_mul(*w, *w) + (uint64_t)pf_fx_mul(*x, *x) + (uint64_t)pf_fx_mul(*y, *y) +
         (uint64_t)pf_fx_mul(*z, *z);
    return n2 <= ((uint64_t)3 << 59);
}

pf_euler_t pf_euler_fx_from_quat(pf_quat_t q)
{
    /* Halved matrix terms, as in pf_euler.c. For |q|^2 <= 1.5 every term is
     * within [-1, 0.75] and cos(pitch) / 2 below 1.25: Q30 holds them. */
    const int64_t half = (int64_t)1 << 59; /* 0.5 in Q60 */
    int32_t w, x, y, z, r00, r10, s, c;
    pf_euler_t e;
    if (!pf_fx_quat_in(q, &w, &x, &y, &z)) {
        e.roll_rad = e.pitch_rad = e.yaw_rad = NAN;
        return e;
    }
    r00 = pf_fx_q30(half - (pf_fx_mul(y, y) + pf_fx_mul(z, z)));
    r10 = pf_fx_q30(pf_fx_mul(w, z) + pf_fx_mul(x, y));
    s = pf_fx_q30(pf_fx_mul(w, y) - pf_fx_mul(z, x)); /* sin(pitch) / 2 */
    c = (int32_t)pf_fx_isqrt64((uint64_t)(pf_fx_mul(r00, r00) + pf_fx_mul(r10, r10)));
    e.yaw_rad = pf_fx_to_float(pf_euler_fx_atan2(r10, r00), 29);
    e.pitch_rad = pf_fx_to_float(pf_euler_fx_atan2(s, c), 29);
    e.roll_rad = pf_fx_to_float(
        pf_euler_fx_atan2(pf_fx_q30(pf_fx_mul(w, x) + pf_fx_mul(y, z)),
                          pf_fx_q30(half - (pf_fx_mul(x, x) + pf_fx_mul(y, y)))),
        29);
    return e;
}

float pf_euler_fx_heading(pf_quat_t q)
{
    const int64_t half = (int64_t)1 << 59;
    int32_t w, x, y, z, yaw, h;
    float hf;
    if (!pf_fx_quat_in(q, &w, &x, &y, &z)) {
        return NAN;
    }
    yaw = pf_euler_fx_atan2(pf_fx_q30(pf_fx_mul(w, z) + pf_fx_mul(x, y)),
                            pf_fx_q30(half - (pf_fx_mul(y, y) + pf_fx_mul(z, z))));
    /* pi/2 - yaw in Q28 (3 pi / 2 does not fit Q29), wrapped into [0, 2 pi). */
    h = PF_FX_HALF_PI_Q28 - pf_fx_shr((int64_t)yaw + 1, 1u);
    if (h < 0) {
        h += PF_FX_TWO_PI_Q28;
    }
    if (h >= PF_FX_TWO_PI_Q28) {
        h = 0;
    }
    hf = pf_fx_to_float(h, 28);
    /* Rounding to float may reach 2 pi: keep the range half-open. */
    return (pf_float_bits(hf) >= pf_float_bits(PF_FX_TWO_PI_F)) ? 0.0f : hf;
}
