/* The robust integer step (pf_robust_fx_update) from states built at the
 * edges of its formats, under clang's UBSan and ASan (tests/test_fixed.py).
 * Prints "bad <n> integer <k>": attitudes that are not finite unit
 * quaternions, and the steps where the integer step ran (its attitude
 * differs from the float step's from the same state). */
#include <math.h>
#include <stdint.h>
#include <stdio.h>
#include <string.h>
#include "pf.h"
#include "pf_robust.h"

static uint32_t rng_s = 4242u;
static uint32_t rnd(void)
{
    rng_s ^= rng_s << 13; rng_s ^= rng_s >> 17; rng_s ^= rng_s << 5;
    return rng_s;
}
/* +-m 2^e, e in [lo, hi], m in [1, 2): often exactly 1 or the float just
 * below 2, the edges of each format's range. */
static float scaled(int lo, int hi, int sign)
{
    int e = lo + (int)(rnd() % (uint32_t)(hi - lo + 1));
    float m = 1.0f + (float)(rnd() >> 9) / 8388608.0f;
    uint32_t k = rnd() % 4u;
    if (k == 0u) m = 1.0f;
    if (k == 1u) m = 1.99999988f;
    return ((sign && (rnd() & 1u)) ? -1.0f : 1.0f) * ldexpf(m, e);
}
/* mostly inside [2^lo, 2^(top + 1)), its mantissa up to the float below 2
 * (the largest value inside a limit of 2^(top + 1)); one time in 16 the
 * next binade, past the limit (the float fallback must take it). */
static float edge(int lo, int top, int sign)
{
    return (rnd() % 16u == 0u) ? scaled(top + 1, top + 1, sign) : scaled(lo, top, sign);
}
static pf_vec3_t vec(int lo, int hi)
{
    pf_vec3_t v = pf_vec3(edge(lo, hi, 1), edge(lo, hi, 1), edge(lo, hi, 1));
    uint32_t k = rnd() % 8u;
    if (k == 0u) v.y = 0.0f;                      /* sparse vectors, a single axis */
    if (k == 1u) { v.x = 0.0f; v.z = 0.0f; }
    return v;
}
static pf_quat_t quat(void)
{
    static const pf_quat_t special[] = {{0, 1, 0, 0}, {0, 0, 1, 0}, {0, 0, 0, 1}, {1, 0, 0, 0},
                                        {0, 0.70710678f, 0.70710678f, 0}, {-1, 0, 0, 0},
                                        {0, 0.6f, -0.8f, 0}, {0.5f, 0.5f, 0.5f, 0.5f}};
    pf_quat_t q;
    if (rnd() & 1u) return special[rnd() % 8u];
    q = pf_quat((float)(int32_t)rnd(), (float)(int32_t)rnd(), (float)(int32_t)rnd(),
                (float)(int32_t)rnd());
    return pf_quat_normalize(q);
}

int main(void)
{
    uint32_t i, bad = 0u, integer = 0u;
    for (i = 0u; i < 300000u; ++i) {
        pf_fusion_t f;
        pf_fusion_params_t p = PF_FUSION_PARAMS_DEFAULT;
        pf_quat_t q;
        int k, e2 = -60 + (int)(rnd() % 121u);     /* g2 over the whole envelope and past it */
        float n2;
        p.mode = PF_FUSION_MODE_ROBUST;
        pf_robust_t *r;
        (void)pf_fusion_init(&f, &p);
        r = &f.m.robust;
        r->state.flags |= PF_FUSION_FLAG_TILT | PF_ROBUST_GREF | PF_FUSION_FLAG_HEADING |
                   PF_FUSION_FLAG_REF;
        r->state.q = quat();
        /* envelope [2^-15, 2^17); small mostly, so that |h_i| < 0.5 at
         * rates near 64 rad/s; sometimes anywhere, past both ends */
        r->coef.half_dt_s = (rnd() % 4u == 0u) ? scaled(-17, 18, 0) : edge(-15, -9, 0);
        k = (e2 >= 0) ? e2 / 2 : -((1 - e2) / 2);  /* floor(e2 / 2) */
        r->state.g2 = scaled(e2, e2, 0);
        /* every value up to and past the edge of its format */
        r->state.bias = vec(2, 5);                      /* rates: below 2^6 rad/s */
        r->state.corr = vec(2, 5);
        r->state.lpx = edge(k - 6, k + 4, 1);           /* low-pass: below 2^(k + 5) */
        r->state.lpy = edge(k - 6, k + 4, 1);
        r->state.k_acc_g = edge(1 - k, 5 - k, 0);       /* Q(48 - qa): below 2^(6 - k) */
        r->coef.k_acc = edge(2, 5, 0);                 /* gains: below 64 1/s */
        r->coef.k_mag = edge(-4, 1, 0);                /* below 6 1/s, and the edge beyond */
        r->state.flags |= (rnd() & 1u) ? PF_ROBUST_HEAD_OFF : ((rnd() & 1u) ? PF_ROBUST_HEAD_HALF : 0u);
        if (rnd() & 1u) r->state.flags |= (rnd() & 1u) ? PF_ROBUST_STILL : PF_ROBUST_REST;
        r->coef.b_lp = (rnd() & 1u) ? 1.0f : scaled(-20, -1, 0);
        r->coef.acc_hi = (rnd() & 1u) ? 3.4e38f : scaled(-2, 4, 0);
        r->coef.acc_lo = (rnd() & 1u) ? 0.0f : scaled(-4, 0, 0);
        /* the gyro model: scale below 2^-4, the field's age below 2^-4 s */
        r->state.scale = edge(-12, -5, 1);
        r->state.mag_delay = (rnd() & 1u) ? 0.0f : edge(-10, -5, 0);
        r->state.tick = (uint8_t)(rnd() % PF_ROBUST_SLOW);
        /* the supervisor's state and coefficients */
        if (rnd() & 1u) r->state.flags |= PF_ROBUST_MAG_DUE;
        r->state.h_ref = edge(-44, 44, 0);
        r->state.v_ref = edge(-44, 44, 1);
        r->state.h_new = (rnd() & 1u) ? r->state.h_ref : edge(-44, 44, 0);
        r->state.v_new = (rnd() & 1u) ? r->state.v_ref : edge(-44, 44, 1);
        r->state.acc_tick = vec(k - 10, k + 4);
        r->state.q_lp = quat();
        r->state.sr_x = edge(-4, 5, 1);
        r->state.sr_y = edge(-4, 5, 1);
        r->state.sr_pow = scaled(-10, 10, 0);
        r->state.delay_pow = scaled(-10, 10, 0);
        r->state.rest_n = scaled(0, 12, 0);
        r->state.n_rest = (uint16_t)(rnd() % 4u);
        r->state.n_mag_ok = (uint16_t)(rnd() % 16u);
        r->state.n_mag_new = (uint16_t)(rnd() % 16u);
        r->state.n_mag_rej = (uint16_t)(rnd() % 4u);
        r->coef.mag_th = (rnd() % 8u == 0u) ? 0.0f : edge(-10, 0, 0);
        r->coef.k_ref = (rnd() & 1u) ? 1.0f : scaled(-20, -1, 0);
        r->coef.rest_acc = edge(-8, 0, 0);
        r->coef.rest_gyr2 = scaled(-20, 10, 0);
        r->coef.k_bias = (rnd() % 8u == 0u) ? 0.0f : edge(-20, 0, 0);
        r->coef.bias_clip = pf_float_bits(edge(-10, 5, 0));
        r->coef.n_rest = (uint16_t)(rnd() % 4u);
        {
            /* acc: from 2^(k - 10) (the lower limit, |a| >= 2^-10 |g|) to
             * below 2^(k + 5) (16 |g| or more) per component */
            pf_vec3_t g = vec(2, 5), a = vec(k - 10, k + 4), m = vec(-44, 44);
            int use_mag = (int)(rnd() & 1u);
            pf_fusion_t f2 = f;
            (void)pf_robust_fx_update(r, g, a, m, use_mag);
            /* the float step from the same state: a different result (in
             * the last bits) means the integer step ran */
            (void)pf_robust_update(&f2.m.robust, g, a, m, use_mag);
            if (memcmp(&r->state.q, &f2.m.robust.state.q, sizeof r->state.q) != 0) ++integer;
        }
        q = pf_fusion_quat(&f);
        n2 = pf_quat_dot(q, q);
        if (!pf_quat_isfinite(q) || n2 < 0.99999f || n2 > 1.00001f) ++bad;
    }
    printf("bad %u integer %u\n", (unsigned)bad, (unsigned)integer);
    return bad != 0u;
}
