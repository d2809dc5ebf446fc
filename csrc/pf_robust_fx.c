/*
 * pf_robust_fx.c - the robust mode's per-sample step (pf_robust.c) with
 * integer internals behind the float API (PF_FIXED, pf_config.h).
 * pf_fusion.c dispatches every robust-mode update here when PF_FIXED is 1.
 * Same state (pf_robust_t, float), same statuses, same equations in the
 * same order; the floats are converted in at the start and rounded back
 * out at the end. The slow supervisor (every PF_ROBUST_SLOW-th sample) is
 * the float one of pf_robust_tick.c, called with the same float arguments
 * as pf_robust.c gives it.
 *
 * Formats (pf_fx.h for the helpers):
 *   q, R                 Q30: unit quaternion, rotation matrix entries <= 1
 *   h = (w + corr) dt/2  Q30 per axis, |h_i| < 0.5 (the envelope below)
 *   rates                Q24 rad/s: gyro, bias, correction, the held heading
 *                        rate, gains k_acc and k_head; |x| < 64 rad/s
 *                        (3,667 deg/s) on entry; the model's rate
 *                        w = (g - b)(1 - scale) below 128 rad/s
 *   scale                Q30, |scale| < 2^-3 on entry
 *   mag_delay            Q30 s, below 2^-4 s on entry; mag_delay w in Q28
 *                        rad, below 1/4 rad per axis (else the float step)
 *   acceleration         Qqa with qa = 24 - floor(log2(g2) / 2), so the
 *                        reference |g| is in [2^24, 2^25): acc, the
 *                        earth-frame ax, ay and the low-pass (this with 16
 *                        more fraction bits in an int64_t through the step,
 *                        PF_FX_LP_FRAC, |lp| < 2^45 there on entry); |a_i| <
 *                        2^29 (16 to 32 |g|) on entry, so |a| < 2^29.8 and
 *                        every rotated component and the low-pass (convex
 *                        combinations of them) fit; dx = ax - lpx < 2^31
 *   |a|^2                Q(2 qa) in uint64 (< 3 2^58), exact
 *   field                block floating point: the largest component in
 *                        [2^28, 2^29); after the age correction |m| <
 *                        2^29.8 x 1.36, so mx, my, v < 2^30.3 and mx^2 + my^2
 *                        < 2^61; only its direction is used here (the
 *                        supervisor gets h and v as floats)
 *   k_acc / |g|          Q(48 - qa) (< 2^30): times lp (Qqa) is Q48, the
 *                        correction rate before its clip at k_acc; while
 *                        still or at rest it and b_lp are converted with two
 *                        fraction bits fewer (PF_STILL_RATE = 1/4)
 *   b_lp                 Q30 (<= 1)
 * Every product is of two int32 (SMULL) but the gyro increment's (a rate
 * sum below 3 2^30 times dt / 2's 24-bit significand, below 2^56), every
 * sum of at most three products below 2^61.
 *
 * Envelope: a sample runs in integers when every input and state value
 * fits its format as stated (gyro and rates below 64 rad/s, the model's
 * rate below 128 rad/s, |h_i| < 0.5, the field's age times the rate below
 * 1/4 rad,
 * |a_i| below 16 to 32 |g|, |a| above 2^-10 |g|, the reference |g| and the field
 * between 2^-30 and 2^30 and 2^-40 and 2^40 of their units, a horizontal
 * field above 2^-10 of the field, dt / 2 between 2^-15 and 2^17 s), the
 * filter has started (first samples set the attitude in pf_robust.c) and
 * the inputs are finite and non-zero. Anything else runs pf_robust_update
 * for that sample, from the same state, so bad data gets exactly the float
 * path's statuses and handling. Inside the envelope the float path's tests
 * decide the same way (|a|^2 and the horizontal field are then finite and
 * above its 1e-30), so the statuses are the same for every input.
 *
 * Accuracy: the integer roundings are ~1e-9 relative; the state is stored
 * back as float after each step (the public state), so the per-step error
 * is that of the float rounding, 6e-8. Every value that feeds the state is
 * rounded to nearest (no truncation bias accumulates).
 */
#include "pf_fx.h"
#include "pf_robust.h"
#include "pf_robust_tick.h"

/* v 2^-q as a float for v < 2^63 (the supervisor's |a|^2, |w|^2, dev2):
 * the top 31 bits, truncated below (a relative 2^-30 before the float's
 * own rounding). */
static float pf_fx_u64_out(uint64_t v, int32_t q)
{
    uint32_t sh;
    if (v < 0x80000000u) {
        return pf_fx_to_float((int32_t)v, q);
    }
    sh = 33u - pf_fx_clz64(v); /* v >> sh in [2^30, 2^31) */
    return pf_fx_to_float((int32_t)(v >> sh), q - (int32_t)sh);
}

/* The low-passes carry PF_FX_LP_FRAC more fraction bits than Qqa in an
 * int64_t through the step (|lp| < 2^45 on entry): a step adds b_lp dx, which at
 * 1 kHz is a thousandth of dx, and rounding it to Qqa would stop each
 * low-pass within 0.5 / b_lp units of its input (at 1 kHz about a
 * thousandth of a degree of tilt); with the extra bits the dead band is
 * half a unit of Qqa.
 * The float state keeps what float32 can (as in the float path). */
#define PF_FX_LP_FRAC 16u

/* floor(v / 2^s) for 0 < s < 63 without a right shift of a negative number
 * (implementation-defined in C99) and without a branch: v + 2^63 (the bits
 * of v with the sign bit flipped) is non-negative, shifted as unsigned,
 * and 2^(63 - s) taken off again. */
PF_FX_HOT int64_t pf_fx_shr64(int64_t v, uint32_t s)
{
    uint64_t u = ((uint64_t)v ^ ((uint64_t)1 << 63)) >> s; /* < 2^(64 - s) */
    return (int64_t)u - ((int64_t)1 << (63u - s));
}

/* round(f 2^q) as an int64_t in *out when |f| 2^q < 2^lim (lim <= 62); 0
 * for NaN, Inf or out of range. */
PF_FX_HOT int pf_fx_in64(float f, int32_t q, int32_t lim, int64_t *out)
{
    uint32_t u = pf_float_bits(f);
    int32_t e = (int32_t)((u >> 23) & 0xffu), sh = e - 150 + q;
    uint64_t m = (uint64_t)((u & 0x007fffffu) | 0x00800000u), v;
    if (e == 255 || e + q > 126 + lim) {
        return 0;
    }
    if (e == 0 || sh < -24) {
        v = 0u;
    } else if (sh >= 0) {
        v = m << (uint32_t)sh;
    } else {
        v = ((m >> (uint32_t)(-sh - 1)) + 1u) >> 1; /* to nearest, ties up */
    }
    *out = (u >> 31) ? -(int64_t)v : (int64_t)v;
    return 1;
}

/* v 2^-q as a float for |v| < 2^62 (truncated below 31 significant bits). */
static float pf_fx_s64_out(int64_t v, int32_t q)
{
    float r = pf_fx_u64_out((uint64_t)((v < 0) ? -v : v), q);
    return (v < 0) ? -r : r;
}

/* A low-pass state in Q(qa + PF_FX_LP_FRAC) rounded to Qqa (|.| < 2^30). */
PF_FX_HOT int32_t pf_fx_lp_q(int64_t v)
{
    return (int32_t)pf_fx_shr64(v + ((int64_t)1 << (PF_FX_LP_FRAC - 1u)), PF_FX_LP_FRAC);
}

/* lp += b x, for b in Q30 and x in Qqa: b x in Q(30 + qa) rounded to
 * Q(qa + PF_FX_LP_FRAC). */
PF_FX_HOT int64_t pf_fx_lp_step(int64_t lp, int32_t b, int32_t x)
{
    const uint32_t sh = 30u - PF_FX_LP_FRAC;
    return lp + pf_fx_shr64(pf_fx_mul(b, x) + ((int64_t)1 << (sh - 1u)), sh);
}

/* Block floating point of a float vector: the components times 2^(155 -
 * emax), the largest in [2^28, 2^29) (truncated), with emax the largest
 * biased exponent; 0 unless emax is in [lo, hi] (finite, not zero, in
 * range). *q_out = 155 - emax. */
static int pf_fx_block(pf_vec3_t v, uint32_t lo, uint32_t hi, pf_fxv_t *out, int32_t *q_out)
{
    uint32_t b[3], e[3], emax, i;
    int32_t c[3];
    b[0] = pf_float_bits(v.x);
    b[1] = pf_float_bits(v.y);
    b[2] = pf_float_bits(v.z);
    for (i = 0u; i < 3u; ++i) {
        e[i] = (b[i] >> 23) & 0xffu;
    }
    emax = (e[0] > e[1]) ? e[0] : e[1];
    emax = (e[2] > emax) ? e[2] : emax;
    if (emax < lo || emax > hi) {
        return 0;
    }
    for (i = 0u; i < 3u; ++i) {
        uint32_t d = emax - e[i], m;
        if (e[i] == 0u || d > 31u) {
            c[i] = 0;
            continue;
        }
        m = (((b[i] & 0x007fffffu) | 0x00800000u) << 5) >> d;
        c[i] = (b[i] >> 31) ? -(int32_t)m : (int32_t)m;
    }
    *out = pf_fxv(c[0], c[1], c[2]);
    *q_out = 155 - (int32_t)emax;
    return 1;
}

/* |x| clipped at lim >= 0, for a product p in Q48 -> Q24 (rounded). */
static int32_t pf_fx_clip48(int64_t p, int32_t lim)
{
    int64_t l = pf_fx_mul(lim, (int32_t)1 << 24);
    if (p > l) {
        return lim;
    }
    if (p < -l) {
        return -lim;
    }
    return pf_fx_shr(p + ((int64_t)1 << 23), 24u);
}

/* The bias-corrected rate w = g - b (Q24, |w_i| < 2^31) in *w when w is not
 * NULL, and |w|^2 in Q48 (each square below 2^62, the sum below 2^64). */
static uint64_t pf_fx_rate2(pf_fxv_t g, pf_fxv_t b, pf_fxv_t *w)
{
    int32_t x = (int32_t)((int64_t)g.x - b.x), y = (int32_t)((int64_t)g.y - b.y);
    int32_t z = (int32_t)((int64_t)g.z - b.z);
    if (w != 0) {
        *w = pf_fxv(x, y, z);
    }
    return (uint64_t)pf_fx_mul(x, x) + (uint64_t)pf_fx_mul(y, y) + (uint64_t)pf_fx_mul(z, z);
}

/* A Q30 vector as floats (the supervisor's arguments). */
static pf_vec3_t pf_fxv_out(pf_fxv_t v, int32_t q)
{
    return pf_vec3(pf_fx_to_float(v.x, q), pf_fx_to_float(v.y, q), pf_fx_to_float(v.z, q));
}

pf_quat_t pf_robust_fx_quat_out(const pf_robust_t *f)
{
    const pf_robust_state_t *s = &f->state;
    pf_fxv_t g, b;
    int32_t sc, md, hx, hy, hz;
    uint32_t sh;
    PF_ASSERT(f != 0);
    float lead_half = f->coef.delay_half_s - 0.5f * f->coef.half_dt_s;
    if (!(lead_half > 0.0f)) {
        return s->q; /* as pf_robust_quat_out */
    }
    /* pf_robust_quat_out in integers: the step's gyro model in Q24 and its
     * increment over the prediction time (pf_fx_half with lead / 2 for dt /
     * 2); outside that envelope the float read-out. */
    if (!(pf_fx_rate_in(s->gyr, &g) && pf_fx_rate_in(s->bias, &b) &&
          pf_fx_in(s->scale, 30, 27, &sc) && pf_fx_half_dt(lead_half, &md, &sh))) {
        return pf_robust_quat_out(f);
    }
    {
        int64_t wx = (int64_t)g.x - b.x, wy = (int64_t)g.y - b.y, wz = (int64_t)g.z - b.z;
        wx -= pf_fx_q30(pf_fx_mul(sc, (int32_t)wx));
        wy -= pf_fx_q30(pf_fx_mul(sc, (int32_t)wy));
        wz -= pf_fx_q30(pf_fx_mul(sc, (int32_t)wz));
        /* |g - b| < 2^31 and |scale| < 2^-3: w (1 - scale) < 2^31.2, and
         * pf_fx_half takes rates below 3 2^30 */
        if (!(pf_fx_half(wx, md, sh, &hx) && pf_fx_half(wy, md, sh, &hy) &&
              pf_fx_half(wz, md, sh, &hz))) {
            return pf_robust_quat_out(f);
        }
    }
    return pf_fxq_to_float(
        pf_fxq_normalize(pf_fxq_mul(pf_fxq_from_float(s->q), pf_fxq(PF_FX_ONE, hx, hy, hz))));
}

pf_status_t pf_robust_fx_update(pf_robust_t *f, pf_vec3_t gyr_rad_s, pf_vec3_t acc,
                                pf_vec3_t mag, int use_mag)
{
    const pf_robust_coef_t *c = &f->coef;
    pf_robust_state_t *s = &f->state;
    const uint32_t started = PF_ATT_TILT | PF_ROBUST_GREF;
    const uint32_t headed = PF_ATT_HEADING | PF_ATT_REF;
    pf_fxv_t g, b, cr, a, m, r0, r1, r2, cE, d, w;
    pf_fxq_t q0, q;
    uint32_t sh, g2b, kq;
    int32_t qa, ql, qm = 0, md, hx, hy, hz, kg, kacc, khead = 0, bl, hrate = 0, sc, dl = 0, ks;
    int64_t lpx, lpy;
    int32_t ax, ay, dx, dy, mx = 0, my = 0, e = 0;
    uint64_t n2, h2 = 0u;
    int slow_bias;
    PF_ASSERT(f != 0);

    if (!pf_vec3_isfinite(gyr_rad_s)) {
        return PF_E_GYR;
    }
    s->gyr = gyr_rad_s;
    pf_robust_gyr_sat(f, gyr_rad_s); /* as pf_robust.c (idempotent if it falls back) */
    /* ---- into integers; anything outside the envelope: the float step ---- */
    if ((~s->flags & started) != 0u || (use_mag && (~s->flags & headed) != 0u)) {
        return pf_robust_update(f, gyr_rad_s, acc, mag, use_mag);
    }
    g2b = (pf_float_bits(s->g2) >> 23) & 0xffu;
    if (!pf_fx_half_dt(c->half_dt_s, &md, &sh) || g2b < 127u - 60u || g2b > 127u + 60u) {
        return pf_robust_update(f, gyr_rad_s, acc, mag, use_mag);
    }
    kq = (g2b + 1u) >> 1; /* floor(log2(g2) / 2) + 64 */
    qa = 24 - ((int32_t)kq - 64);
    ql = qa + (int32_t)PF_FX_LP_FRAC;
    /* still, or at rest (pf_robust.c): the loop at PF_STILL_RATE = 1/4 of
     * its rate; b and k / |g| are converted with two fraction bits fewer,
     * exactly the float products' values */
    ks = (s->flags & (PF_ROBUST_STILL | PF_ROBUST_REST)) ? 2 : 0;
    if (!(pf_fx_rate_in(gyr_rad_s, &g) && pf_fx_rate_in(s->bias, &b) &&
          pf_fx_rate_in(s->corr, &cr) && pf_fx_in(acc.x, qa, 29, &a.x) &&
          pf_fx_in(acc.y, qa, 29, &a.y) && pf_fx_in(acc.z, qa, 29, &a.z) &&
          pf_fx_in64(s->lpx, ql, 45, &lpx) && pf_fx_in64(s->lpy, ql, 45, &lpy) &&
          pf_fx_in(s->k_acc_g, 48 - qa - ks, 30, &kg) && pf_fx_in(s->k_acc_w, 24, 30, &kacc) &&
          pf_fx_in(s->b_w, 30 - ks, 31, &bl) && pf_fx_in(s->scale, 30, 27, &sc) &&
          /* with a field: k_mag below 6 / s (tau_mag_s above 1/6 s), so
           * that every heading gain a tick can set, at most
           * PF_HEAD_GAIN_MAX, fits the Q24 gain */
          (!use_mag || (pf_float_bits(c->k_mag) < 0x40c00000u &&
                        pf_fx_in(pf_robust_k_head(f), 24, 30, &khead) &&
                        pf_fx_in(s->mag_delay, 30, 26, &dl))) &&
          (use_mag || s->n_head_hold == 0u || pf_fx_in(s->head_rate, 24, 30, &hrate)))) {
        return pf_robust_update(f, gyr_rad_s, acc, mag, use_mag);
    }
    n2 = pf_fxv_norm2(a); /* |a|^2 in Q(2 qa), < 3 2^58 */
    if (n2 < ((uint64_t)1 << 28)) {
        return pf_robust_update(f, gyr_rad_s, acc, mag, use_mag); /* |a| < 2^-10 |g| */
    }
    m = pf_fxv(0, 0, 0);
    if (use_mag && !pf_fx_block(mag, 127u - 40u, 127u + 40u, &m, &qm)) {
        return pf_robust_update(f, gyr_rad_s, acc, mag, use_mag); /* NaN, Inf, 0, extreme */
    }
    /* The gyro model (pf_robust.c): w = g - b, less scale times w. |g - b|
     * < 2^31 (Q24, below 128 rad/s), scale (Q30) below 2^-3: w (1 - scale)
     * below 2^31.2 in an int64_t; from 2^31 on (past 128 rad/s) the float
     * step. */
    q0 = pf_fxq_from_float(s->q);
    {
        int64_t wx = (int64_t)g.x - b.x, wy = (int64_t)g.y - b.y, wz = (int64_t)g.z - b.z;
        const int64_t lim = (int64_t)1 << 31;
        wx -= pf_fx_q30(pf_fx_mul(sc, (int32_t)wx));
        wy -= pf_fx_q30(pf_fx_mul(sc, (int32_t)wy));
        wz -= pf_fx_q30(pf_fx_mul(sc, (int32_t)wz));
        if (wx >= lim || wx <= -lim || wy >= lim || wy <= -lim || wz >= lim || wz <= -lim) {
            return pf_robust_update(f, gyr_rad_s, acc, mag, use_mag);
        }
        w = pf_fxv((int32_t)wx, (int32_t)wy, (int32_t)wz);
    }
    /* The gyro increment with last step's correction added (pf_robust.c):
     * q (x) [1, h], normalised. */
    if (!(pf_fx_half((int64_t)w.x + cr.x, md, sh, &hx) &&
          pf_fx_half((int64_t)w.y + cr.y, md, sh, &hy) &&
          pf_fx_half((int64_t)w.z + cr.z, md, sh, &hz))) {
        return pf_robust_update(f, gyr_rad_s, acc, mag, use_mag);
    }
    q = pf_fxq_normalize(pf_fxq_mul(q0, pf_fxq(PF_FX_ONE, hx, hy, hz)));
    pf_fxq_matrix(q, &r0, &r1, &r2);
    if (use_mag) {
        /* The field rotated forward over its age (pf_robust.c): m + (m x dw)
         * with dw = mag_delay w in Q28 rad; from 1/4 rad on an axis (a sample
         * far older than the rotation allows) the float step, which then
         * takes the sample as it is. Below, |m x dw| < 2^29.8 x 0.36, and
         * the sum fits. */
        int32_t dwx = pf_fx_shr(pf_fx_mul(dl, w.x) + ((int64_t)1 << 25), 26u);
        int32_t dwy = pf_fx_shr(pf_fx_mul(dl, w.y) + ((int64_t)1 << 25), 26u);
        int32_t dwz = pf_fx_shr(pf_fx_mul(dl, w.z) + ((int64_t)1 << 25), 26u);
        const int32_t dlim = (int32_t)1 << 26;
        if (dwx >= dlim || dwx <= -dlim || dwy >= dlim || dwy <= -dlim || dwz >= dlim ||
            dwz <= -dlim) {
            return pf_robust_update(f, gyr_rad_s, acc, mag, use_mag);
        }
        m = pf_fxv(m.x + pf_fx_shr(pf_fx_mul(m.y, dwz) - pf_fx_mul(m.z, dwy) + ((int64_t)1 << 27), 28u),
                   m.y + pf_fx_shr(pf_fx_mul(m.z, dwx) - pf_fx_mul(m.x, dwz) + ((int64_t)1 << 27), 28u),
                   m.z + pf_fx_shr(pf_fx_mul(m.x, dwy) - pf_fx_mul(m.y, dwx) + ((int64_t)1 << 27), 28u));
        mx = pf_fx_row_dot(r0, m);
        my = pf_fx_row_dot(r1, m);
        h2 = (uint64_t)(pf_fx_mul(mx, mx) + pf_fx_mul(my, my)); /* < 2^62 */
        if (h2 < ((uint64_t)1 << 38)) {
            /* horizontal field below 2^-10 of the field: the float step
             * decides (PF_E_MAG_PARALLEL or a step). Nothing written yet. */
            return pf_robust_update(f, gyr_rad_s, acc, mag, use_mag);
        }
    }

    /* ---- the step (pf_robust_update from here on) ---- */
    s->q = pf_fxq_to_float(q);
    if (s->tick == 0u) {
        s->flags |= PF_ROBUST_MAG_DUE; /* as pf_robust.c */
    }
    slow_bias = s->tick == PF_ROBUST_SLOW / 2u;
    s->tick = (uint8_t)((s->tick + 1u) & (PF_ROBUST_SLOW - 1u));

    /* inclination: the earth-frame horizontal acceleration, low-passed */
    ax = pf_fx_row_dot(r0, a);
    ay = pf_fx_row_dot(r1, a);
    s->flags &= ~(uint32_t)PF_ROBUST_ACC_DIST;
    {
        float n2a = pf_fx_u64_out(n2, 2 * qa);
        if (pf_robust_acc_dist(c, n2a, s->g2)) {
            s->flags |= PF_ROBUST_ACC_DIST;
        }
        /* at rest with |a| in the rest's band (pf_robust.c): b at its full
         * rate, from its conversion at two fraction bits fewer (b to
         * 2^-28) */
        if ((s->flags & PF_ROBUST_REST) && pf_robust_near_g(c, n2a, s->g2)) {
            bl = (int32_t)((uint32_t)bl << 2);
        }
    }
    dx = ax - pf_fx_lp_q(lpx);
    dy = ay - pf_fx_lp_q(lpy);
    lpx = pf_fx_lp_step(lpx, bl, dx);
    lpy = pf_fx_lp_step(lpy, bl, dy);
    s->lpx = pf_fx_s64_out(lpx, ql);
    s->lpy = pf_fx_s64_out(lpy, ql);
    /* [lpy, -lpx] k_acc / |g|, each clipped at k_acc */
    cE = pf_fxv(pf_fx_clip48(pf_fx_mul(kg, pf_fx_lp_q(lpy)), kacc),
                pf_fx_clip48(-pf_fx_mul(kg, pf_fx_lp_q(lpx)), kacc), 0);

    /* heading: the sine of the angle from +y to the horizontal field */
    if (use_mag) {
        uint32_t k;
        int32_t y = pf_fx_rsqrt_norm(h2, &k);
        e = (my >= 0) ? pf_fx_norm_comp(mx, y, k) : (mx >= 0 ? PF_FX_ONE : -PF_FX_ONE);
        if (s->flags & PF_ROBUST_MAG_DUE) {
            /* the supervisor in float, with pf_robust.c's arguments */
            int32_t hq = (int32_t)pf_fx_isqrt64(h2), vq = pf_fx_row_dot(r2, m); /* < 2^30 */
            float w2f = pf_fx_u64_out(pf_fx_rate2(w, pf_fxv(0, 0, 0), 0), 48);
            pf_vec3_t u = pf_vec3_cross(mag, pf_fxv_out(w, 24));
            s->flags &= ~(uint32_t)PF_ROBUST_MAG_DUE;
            pf_robust_mag_tick(f, pf_fx_to_float(hq, qm), pf_fx_to_float(vq, qm), w2f);
            pf_robust_mag_stuck(f, mag, w2f);
            pf_robust_delay_tick(f, pf_fx_to_float(mx, qm), pf_fx_to_float(my, qm),
                                 pf_vec3_dot(pf_fxv_out(r0, 30), u),
                                 pf_vec3_dot(pf_fxv_out(r1, 30), u));
            if (!pf_fx_in(pf_robust_k_head(f), 24, 30, &khead)) {
                khead = 0; /* not reached: a tick sets at most PF_HEAD_GAIN_MAX */
            }
        }
        cE.z = pf_fx_q30(pf_fx_mul(khead, e));
        s->head_rate = pf_fx_to_float(cE.z, 24); /* kept for the 6-axis samples */
        s->n_head_hold = c->n_head_hold;
    } else if (s->n_head_hold > 0u) {
        s->n_head_hold--; /* 6-axis step between field samples (pf_robust.c) */
        cE.z = hrate;
    }

    /* the scale's part about earth z given back (pf_robust.c): r2 . w in
     * Q54 (three products below 2^61), to Q24 (below 2^32.6), times scale
     * (below 2^27), below 2^60 */
    {
        int64_t wv = pf_fx_mul(r2.x, w.x) + pf_fx_mul(r2.y, w.y) + pf_fx_mul(r2.z, w.z);
        int64_t wv24 = (int64_t)pf_fx_shr64(wv + ((int64_t)1 << 29), 30u);
        cE.z += pf_fx_q30(wv24 * (int64_t)sc);
    }
    /* correction rate into the body frame for the next step: R^T cE */
    d = pf_fxv(pf_fx_q30(pf_fx_mul(r0.x, cE.x) + pf_fx_mul(r1.x, cE.y) + pf_fx_mul(r2.x, cE.z)),
               pf_fx_q30(pf_fx_mul(r0.y, cE.x) + pf_fx_mul(r1.y, cE.y) + pf_fx_mul(r2.y, cE.z)),
               pf_fx_q30(pf_fx_mul(r0.z, cE.x) + pf_fx_mul(r1.z, cE.y) + pf_fx_mul(r2.z, cE.z)));
    s->corr = pf_fxv_out(d, 24);

    if (slow_bias) {
        /* as pf_robust.c: a filtered tilt beyond k_acc / 4 teaches the gyro
         * model nothing; the supervisor in float */
        int32_t lim = kacc >> 2;
        int small = cE.x < lim && cE.x > -lim && cE.y < lim && cE.y > -lim;
        pf_mat3_t R;
        R.r0 = pf_fxv_out(r0, 30);
        R.r1 = pf_fxv_out(r1, 30);
        R.r2 = pf_fxv_out(r2, 30);
        pf_robust_bias_tick(f, pf_fxv_out(w, 24), acc, &R,
                            small ? pf_fx_to_float(cE.x, 24) : 0.0f,
                            small ? pf_fx_to_float(cE.y, 24) : 0.0f);
    }
    return PF_OK;
}

pf_status_t pf_robust_fx_update_dt(pf_robust_t *f, pf_vec3_t gyr_rad_s, pf_vec3_t acc,
                                   pf_vec3_t mag, int use_mag, float dt_s)
{
    /* As pf_robust_update_dt; the step's envelope test sees this sample's
     * dt / 2 and b_lp, and its float fallback uses them too. */
    pf_robust_coef_t c = f->coef;
    pf_status_t st = pf_robust_coef_dt(&f->coef, dt_s);
    if (st == PF_OK) {
        f->state.b_w = pf_robust_b(&f->coef, &f->state);
        st = pf_robust_fx_update(f, gyr_rad_s, acc, mag, use_mag);
    }
    f->coef = c;
    f->state.b_w = pf_robust_b(&f->coef, &f->state);
    return st;
}
