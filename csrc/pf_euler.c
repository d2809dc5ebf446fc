/*
 * pf_euler.c - eq. (20) with a polynomial atan2. See pf_euler.h.
 */
#include "pf_euler.h"

#define PF_PI 3.14159265f
#define PF_HALF_PI_F 1.57079633f
#define PF_TWO_PI 6.28318531f

float pf_atan2f(float y, float x)
{
    /* atan(z) = z P(z^2) on [0, 1]; coefficients fitted to the minimax
     * error (weighted least squares, Lawson iteration) in float64 and rounded
     * to float; the float32 evaluation error is below 1.8e-6 rad. */
    const float c0 = 0.99997723f, c1 = -0.33262315f, c2 = 0.19354251f,
                c3 = -0.11643203f, c4 = 0.05265356f, c5 = -0.01172163f;
    float ax = pf_absf(x), ay = pf_absf(y);
    float z, z2, p, r;
    /* The magnitudes compared as integers: for non-negative floats (and
     * +Inf) the bit patterns order as the values do, NaN lies above +Inf.
     * Same branches as the float compares, at a tenth of their cost without
     * an FPU. */
    uint32_t bx = pf_float_bits(ax), by = pf_float_bits(ay);
    if (bx > 0x7f800000u || by > 0x7f800000u) {
        return x + y; /* NaN */
    }
    if (bx >= by) {
        if (bx == 0u) {
            return 0.0f;
        }
        z = ay / ax;
    } else {
        z = ax / ay;
    }
    if (!pf_isfinite(z)) {
        z = 1.0f; /* both infinite */
    }
    z2 = z * z;
    p = ((((c5 * z2 + c4) * z2 + c3) * z2 + c2) * z2 + c1) * z2 + c0;
    r = p * z;
    if (by > bx) {
        r = PF_HALF_PI_F - r;
    }
    if (pf_lt0(x)) {
        r = PF_PI - r;
    }
    /* The sign of y, including -0 (atan2(-0, -1) = -pi). */
    return (pf_float_bits(y) & 0x80000000u) ? -r : r;
}

pf_euler_t pf_euler_from_quat(pf_quat_t q)
{
#if PF_FIXED
    return pf_euler_fx_from_quat(q); /* pf_euler_fx.c */
#else
    /* Every argument pair is the matrix terms halved: R00 / 2 =
     * 0.5 - (y^2 + z^2), R10 / 2 = w z + x y, and so on. atan2 depends only
     * on the ratio and the signs, and halving is exact in binary floating
     * point (fl(1 - 2 u) = 2 fl(0.5 - u)), so the angles are bit for bit
     * those of the full terms, without five multiplications by 2. */
    pf_euler_t e;
    float r00 = 0.5f - (q.y * q.y + q.z * q.z);
    float r10 = q.w * q.z + q.x * q.y;
    float s = q.w * q.y - q.z * q.x; /* -R20 / 2 = sin(pitch) / 2 */
    /* cos(pitch) = |(R00, R10)| = |(R21, R22)|; the former is reused from
     * the yaw terms. */
    e.yaw_rad = pf_atan2f(r10, r00);
    e.pitch_rad = pf_atan2f(s, pf_sqrtf(r00 * r00 + r10 * r10));
    e.roll_rad = pf_atan2f(q.w * q.x + q.y * q.z, 0.5f - (q.x * q.x + q.y * q.y));
    return e;
#endif
}

float pf_euler_heading(pf_quat_t q)
{
#if PF_FIXED
    return pf_euler_fx_heading(q); /* pf_euler_fx.c */
#else
    /* Halved terms, as in pf_euler_from_quat. */
    float yaw = pf_atan2f(q.w * q.z + q.x * q.y, 0.5f - (q.y * q.y + q.z * q.z));
    float h = PF_HALF_PI_F - yaw; /* in [-pi/2, 3 pi/2] */
    if (pf_lt0(h)) {
        h += PF_TWO_PI;
    }
    if (pf_float_bits(h) >= pf_float_bits(PF_TWO_PI) && pf_float_bits(h) <= 0x7f800000u) {
        /* h >= 2 pi as integers: positive floats order as their bits; a
         * negative h or NaN lies outside the range tested. */
        h = 0.0f;
    }
    return h;
#endif
}
