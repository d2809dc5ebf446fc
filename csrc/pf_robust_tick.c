/*
 * pf_robust_tick.c - the robust mode's slow supervisor, one tick every
 * PF_ROBUST_SLOW samples: the magnetic disturbance state machine and field
 * reference, the magnetometer's sample age, rest detection and the gyro
 * model (bias, scale), and the accelerometer's |g| reference. Float, and
 * shared: the integer step (pf_robust_fx.c) calls these with the same float
 * arguments as the float step (pf_robust.c).
 */
#include "pf_robust_tick.h"

/* The tick length in s: the init's, also in a step with its own period, so
 * that the supervisor runs on the log's nominal period (pf_robust.h). */
static float pf_tick_s(const pf_robust_coef_t *c)
{
    return c->tick_s;
}

/* The per-tick gain of the |a| deviation's low-passes (PF_ACC_DEV_TAU_S),
 * at most 1 (a tick longer than the time constant: the last value). */
static float pf_dev_gain(const pf_robust_coef_t *c)
{
    float k = pf_tick_s(c) / PF_ACC_DEV_TAU_S;
    return (k < 1.0f) ? k : 1.0f;
}

/* The accelerometer's reference magnitude |g|^2 and what derives from it:
 * the inclination gain per unit of acceleration. */
void pf_robust_gref_set(pf_robust_t *f, float g2)
{
    f->state.g2 = g2;
    f->state.k_acc_g = f->state.k_acc_w * pf_rsqrtf(g2);
}

/* The end of a field-supervisor tick: with dist (a disturbance not resolved
 * by a new reference) sets PF_ROBUST_MAG_DIST and suspends the heading
 * correction while the suspension budget lasts, then halves it; without,
 * recovers the budget and restores the full gain. */
static void pf_robust_head_gain(pf_robust_t *f, int dist)
{
    const pf_robust_coef_t *c = &f->coef;
    pf_robust_state_t *s = &f->state;
    s->flags &= ~(uint32_t)(PF_ROBUST_HEAD_OFF | PF_ROBUST_HEAD_HALF);
    if (dist) {
        s->flags |= PF_ROBUST_MAG_DIST;
        if (s->n_mag_rej < c->n_mag_max) {
            s->n_mag_rej++;
            s->flags |= PF_ROBUST_HEAD_OFF;
        } else {
            /* too long suspended: correct, at half gain and less the larger
             * the disturbance (pf_robust_tick.h, PF_MAG_DEV_TAU_S) */
            s->flags |= PF_ROBUST_HEAD_HALF;
            if (s->mag_dev2 > 1.0f) {
                s->k_head /= s->mag_dev2;
            }
        }
        return;
    }
    /* Recover the suspension budget twice as fast as it was spent. */
    s->n_mag_rej = (uint16_t)((s->n_mag_rej > 2u) ? s->n_mag_rej - 2u : 0u);
}

/* The disturbance's size mag_dev2 (pf_robust_tick.h): (dev / lim)^2, dev
 * the tick's deviation from the reference and lim the rejection threshold,
 * low-passed over PF_MAG_DEV_TAU_S; a ratio beyond PF_MAG_DEV_MAX (also a
 * zero lim, an overflow or NaN) counts as PF_MAG_DEV_MAX. */
static void pf_robust_mag_dev(pf_robust_t *f, float dev, float lim)
{
    const pf_robust_coef_t *c = &f->coef;
    pf_robust_state_t *s = &f->state;
    float k = pf_tick_s(c) / PF_MAG_DEV_TAU_S, d2 = dev * dev, l2 = lim * lim;
    float r = (d2 < PF_MAG_DEV_MAX * l2) ? d2 / l2 : PF_MAG_DEV_MAX;
    k = (k < 1.0f) ? k : 1.0f;
    s->mag_dev2 += k * (r - s->mag_dev2);
}

/* The magnetic disturbance state machine (one tick) on the horizontal field
 * magnitude h and vertical component v; sets the heading gain and the
 * PF_ROBUST_MAG_DIST flag. */
void pf_robust_mag_tick(pf_robust_t *f, float h, float v, float w2)
{
    const pf_robust_coef_t *c = &f->coef;
    pf_robust_state_t *s = &f->state;
    float dev, lim;
    int dist;

    /* The fast start's heading is one field sample (as old as the
     * magnetometer's period, which while turning is a heading error):
     * until tau_mag has passed, the correction averages the samples since
     * (gain 1 / t, t the time since the start), then runs at k_mag; and
     * at least at k_mag times the loops' speed-up for the rate. */
    {
        float T = pf_tick_s(c), kh = c->k_mag;
        if (s->head_n * T * c->k_mag < 1.0f) {
            s->head_n += 1.0f;
            kh = 1.0f / (s->head_n * T);
            if (!(kh > c->k_mag) || !pf_isfinite(kh)) {
                kh = c->k_mag; /* also a tick too short to be a float (dt denormal) */
            } else if (kh > PF_HEAD_GAIN_MAX) {
                kh = (c->k_mag > PF_HEAD_GAIN_MAX) ? c->k_mag : PF_HEAD_GAIN_MAX;
            }
        }
        if (kh < c->k_mag * s->beta) {
            kh = c->k_mag * s->beta;
        }
        s->k_head = kh;
    }
    s->flags &= ~(uint32_t)PF_ROBUST_MAG_DIST;
    if (c->mag_th <= 0.0f) {
        /* rejection disabled */
        s->flags &= ~(uint32_t)(PF_ROBUST_HEAD_OFF | PF_ROBUST_HEAD_HALF);
        return;
    }
    /* Deviation from the reference, both components against the same
     * fraction of the field (|h| + |v| is within sqrt(2) of |m|). */
    dev = pf_absf(h - s->h_ref) + pf_absf(v - s->v_ref);
    lim = c->mag_th * (s->h_ref + pf_absf(s->v_ref));
    pf_robust_mag_dev(f, dev, lim);
    if (dev < lim) {
        if (s->n_mag_ok < c->n_mag_ok) {
            s->n_mag_ok++;
        } else {
            /* Undisturbed: follow slow changes of the field over the room. */
            s->h_ref += c->k_ref * (h - s->h_ref);
            s->v_ref += c->k_ref * (v - s->v_ref);
        }
    } else {
        s->n_mag_ok = 0u;
    }
    dist = s->n_mag_ok < c->n_mag_ok;

    /* A candidate new field, accepted once it has held while turning. */
    if (pf_absf(h - s->h_new) + pf_absf(v - s->v_new) <
        c->mag_th * (s->h_new + pf_absf(s->v_new))) {
        if (w2 >= PF_MAG_NEW_GYR2 && s->n_mag_new < c->n_mag_new) {
            s->n_mag_new++;
        }
        s->h_new += c->k_ref * (h - s->h_new);
        s->v_new += c->k_ref * (v - s->v_new);
        if (dist && s->n_mag_new >= c->n_mag_new) {
            s->h_ref = s->h_new;
            s->v_ref = s->v_new;
            s->n_mag_ok = c->n_mag_ok;
            dist = 0;
        }
    } else {
        s->n_mag_new = 0u;
        s->h_new = h;
        s->v_new = v;
    }

    pf_robust_head_gain(f, dist);
}

/* A field unchanged from tick to tick for 4 x 0.5 s (four times the
 * undisturbed time n_mag_ok stands for: 2 s) while the body turns faster
 * than PF_MAG_NEW_GYR2 (20 deg/s, so 40 deg or more) is a stuck
 * magnetometer: a working one changes by far more than its noise over such
 * a turn, and even the HMC5883L's slowest continuous rate (0.75 Hz)
 * delivers a new sample within it. At least two ticks, at most 255 (the
 * counter is 8 bits: reached above 1 kHz). */
static uint32_t pf_mag_stuck_ticks(const pf_robust_coef_t *c)
{
    uint32_t n = 4u * (uint32_t)c->n_mag_ok;
    return (n < 2u) ? 2u : (n > 255u ? 255u : n);
}

/* "Unchanged" is an equal 8-bit signature of the three components' bits
 * (each rotated differently, so equal changes cannot cancel): a working
 * sensor whose noise changes the sample gives an equal signature on one
 * tick in 256, and the test asks for dozens in a row. */
static uint8_t pf_mag_sig(pf_vec3_t m)
{
    uint32_t x = pf_float_bits(m.x), y = pf_float_bits(m.y), z = pf_float_bits(m.z);
    uint32_t h = x ^ ((y << 11) | (y >> 21)) ^ ((z << 22) | (z >> 10));
    h ^= h >> 16;
    return (uint8_t)((h ^ (h >> 8)) & 0xffu);
}

void pf_robust_mag_stuck(pf_robust_t *f, pf_vec3_t mag, float w2)
{
    pf_robust_state_t *s = &f->state;
    uint32_t n = pf_mag_stuck_ticks(&f->coef);
    uint8_t sig = pf_mag_sig(mag);
    if (sig != s->mag_sig) {
        s->n_mag_stuck = 0u;
    } else if (w2 >= PF_MAG_NEW_GYR2 && s->n_mag_stuck < n) {
        s->n_mag_stuck++;
    }
    s->mag_sig = sig;
    if (s->n_mag_stuck >= n) {
        s->flags |= PF_ROBUST_MAG_DIST | PF_ROBUST_HEAD_OFF;
        s->flags &= ~(uint32_t)PF_ROBUST_HEAD_HALF;
    }
}

void pf_robust_delay_tick(pf_robust_t *f, float mx, float my, float ux, float uy)
{
    const pf_robust_coef_t *c = &f->coef;
    pf_robust_state_t *s = &f->state;
    float h2 = mx * mx + my * my, phi, k;
    if ((s->flags & (PF_ROBUST_HEAD_OFF | PF_ROBUST_NO_BIAS)) || !(my > 0.0f) ||
        !(h2 >= 1.0e-30f) || !pf_isfinite(h2)) {
        return;
    }
    /* The innovation is the angle t = atan2(mx, my) (its sine mx / |h|
     * here, within 90 deg of north); a further age d turns the field by d
     * (ux, uy), so t by d phi, phi = (my ux - mx uy) / h^2 (rad/s). The
     * normalised gradient step on t^2, with phi's mean square (plus 1
     * rad^2/s^2, so a field that hardly turns teaches little). */
    phi = (my * ux - mx * uy) / h2;
    if (!pf_isfinite(phi * phi)) {
        return; /* a rate beyond any the age could be learned from */
    }
    k = pf_tick_s(c) / PF_DELAY_TAU_S;
    k = (k < 1.0f) ? k : 1.0f;
    s->delay_pow += k * (phi * phi - s->delay_pow);
    s->mag_delay -= k * (mx * pf_rsqrtf(h2)) * phi / (s->delay_pow + 1.0f);
    if (!(s->mag_delay >= 0.0f)) {
        s->mag_delay = 0.0f; /* also NaN, from a non-finite product */
    } else if (s->mag_delay > PF_DELAY_MAX_S) {
        s->mag_delay = PF_DELAY_MAX_S;
    }
}

/* At the first tick of a rest: when the accelerometer (rest: no linear
 * acceleration) is more than 1 deg off the estimate, the tilt is set from
 * it (the smallest rotation of the earth-frame acceleration onto z) and
 * the low-pass and the correction start afresh. */
static void pf_robust_snap(pf_robust_t *f, pf_vec3_t acc, const pf_mat3_t *R)
{
    pf_robust_state_t *s = &f->state;
    pf_vec3_t aE = pf_vec3(pf_vec3_dot(R->r0, acc), pf_vec3_dot(R->r1, acc),
                           pf_vec3_dot(R->r2, acc));
    float n2 = pf_vec3_dot(aE, aE);
    if (!(aE.x * aE.x + aE.y * aE.y > PF_SNAP_SIN2 * n2) || !pf_isfinite(n2)) {
        return;
    }
    s->q = pf_quat_normalize(pf_quat_mul(pf_att_to_up(pf_vec3_scale(aE, pf_rsqrtf(n2))), s->q));
    s->lpx = 0.0f;
    s->lpy = 0.0f;
    s->corr = pf_vec3(0.0f, 0.0f, 0.0f);
}

/* In motion: the bias against R of the low-passed attitude, and the
 * gyro's scale error against the low-passed earth-frame horizontal rate
 * (the inclination loop sees the scale error only about horizontal axes;
 * it is one gain for the three axes, applied to the whole rate). The loop's correction answers a gyro error e (earth
 * frame) as -H e, H the loop's low-pass: a bias b gives e = R b, so the
 * correction is -H[R] b, not -R b, while the body turns (with R, a turning
 * body would point the bias the wrong way). H[R] is taken as R(q_lp), q_lp
 * the attitude low-passed per tick at half the loop gain (not normalised,
 * so it shrinks as H[R] does when the body turns to and fro). */
static void pf_robust_motion_tick(pf_robust_t *f, pf_vec3_t w, const pf_mat3_t *R, float cex,
                                  float cey)
{
    const pf_robust_coef_t *c = &f->coef;
    pf_robust_state_t *s = &f->state;
    pf_quat_t q = s->q, l;
    float T = pf_tick_s(c), kl = 0.5f * c->k_acc * T, ks = T / PF_SCALE_TAU_S;
    float ux = pf_vec3_dot(R->r0, w), uy = pf_vec3_dot(R->r1, w);
    float ww, xx, yy, zz;
    pf_vec3_t d;
    /* per-tick gains of at most 1 (a tick as long as the time constant:
     * the last value), and nothing learned from a rate whose square is
     * beyond the float range */
    kl = (kl < 1.0f) ? kl : 1.0f;
    ks = (ks < 1.0f) ? ks : 1.0f;
    if (!pf_isfinite(ux * ux + uy * uy)) {
        return;
    }
    if (pf_quat_dot(q, s->q_lp) < 0.0f) {
        q = pf_quat(-q.w, -q.x, -q.y, -q.z); /* q and -q: the same attitude */
    }
    l = s->q_lp;
    l = pf_quat(l.w + kl * (q.w - l.w), l.x + kl * (q.x - l.x), l.y + kl * (q.y - l.y),
                l.z + kl * (q.z - l.z));
    s->q_lp = l;
    s->sr_x += kl * (ux - s->sr_x);
    s->sr_y += kl * (uy - s->sr_y);
    s->sr_pow += ks * (s->sr_x * s->sr_x + s->sr_y * s->sr_y - s->sr_pow);
    if (c->k_bias <= 0.0f || (s->flags & PF_ROBUST_STILL)) {
        /* learning in motion off; and while the gyro reports no rotation
         * the attitude has not changed, so the correction answers
         * acceleration (vibration, shocks, a push), not a gyro error (a
         * pause of the body is learned from at rest) */
        return;
    }
    /* The first two rows of R(l), scaled by |l|^2: d = R(l)_h^T cE_h. */
    ww = l.w * l.w;
    xx = l.x * l.x;
    yy = l.y * l.y;
    zz = l.z * l.z;
    d = pf_vec3((ww + xx - yy - zz) * cex + 2.0f * (l.x * l.y + l.w * l.z) * cey,
                2.0f * (l.x * l.y - l.w * l.z) * cex + (ww - xx + yy - zz) * cey,
                2.0f * (l.x * l.z + l.w * l.y) * cex + 2.0f * (l.y * l.z - l.w * l.x) * cey);
    s->bias = pf_vec3_sub(s->bias, pf_vec3_scale(d, c->k_bias));
    /* The scale: the correction answers a scale error s as -H[u] s with u
     * the earth-frame horizontal rate; the normalised gradient step. */
    s->scale -= ks * (s->sr_x * cex + s->sr_y * cey) / (s->sr_pow + PF_SCALE_W0 * PF_SCALE_W0);
    s->scale = pf_clip_abs(s->scale, pf_float_bits(PF_SCALE_MAX));
}

/* The loops' speed-up for the rate (pf_robust_tick.h, PF_GYR_SCALE_TOL),
 * from the tick's mean rate squared w2: beta, and the gain and low-pass
 * rate the steps use. Returns the tick sample's | |a|^2 / g^2 - 1 | (twice
 * the relative deviation of |a| from |g|). */
static float pf_robust_boost(pf_robust_t *f, pf_vec3_t acc, float w2)
{
    const pf_robust_coef_t *c = &f->coef;
    pf_robust_state_t *s = &f->state;
    /* (PF_GYR_SCALE_TOL / (PF_BOOST_TILT_RAD k_acc))^2: the rate's square
     * times it is the speed-up squared less 1 (s^2/rad^2) */
    float r = PF_GYR_SCALE_TOL / (PF_BOOST_TILT_RAD * c->k_acc);
    float x = w2 * (r * r), beta = 1.0f;
    float dv = pf_absf(pf_vec3_dot(acc, acc) / s->g2 - 1.0f);
    if (!(dv <= 1.0e30f)) {
        dv = 1.0e30f; /* |a|^2 or 1 / g^2 beyond the float range, and NaN: no gravity alone */
    }
    s->acc_dev += pf_dev_gain(c) * (dv - s->acc_dev);
    if (s->acc_dev < PF_ACC_DEV_NOISE * s->acc_noise && x >= 0.0f) {
        beta = (x < PF_BOOST_MAX * PF_BOOST_MAX - 1.0f) ? pf_sqrtf(1.0f + x) : PF_BOOST_MAX;
    }
    if (s->start_t < 1.0e29f) {
        /* After the fast start took the tilt from one sample, the loop
         * runs at least at the rate 1 / t, t the time since: the running
         * mean of the samples so far, until that is slower than k_acc;
         * only on ticks whose |a| is within rest_acc of |g| (a linear
         * acceleration is not averaged in faster). */
        float bs;
        s->start_t += pf_tick_s(c);
        bs = 1.0f / (s->start_t * c->k_acc);
        if (bs < 1.0f) {
            s->start_t = 1.0e30f;
        } else if (bs > beta && dv < 2.0f * c->rest_acc) {
            beta = (bs < PF_BOOST_MAX) ? bs : PF_BOOST_MAX;
        }
    }
    s->beta = beta;
    s->k_acc_w = c->k_acc * beta;
    s->b_w = pf_robust_b(c, s);
    pf_robust_gref_set(f, s->g2);
    return dv;
}

void pf_robust_bias_tick(pf_robust_t *f, pf_vec3_t w, pf_vec3_t acc, const pf_mat3_t *R,
                         float cex, float cey)
{
    const pf_robust_coef_t *c = &f->coef;
    pf_robust_state_t *s = &f->state;
    /* The accelerometer steady: within rest_acc |g| of its mean over the
     * rest-like ticks so far (against the ticks, not against the
     * inclination loop's low-pass, which may still hold a disturbance),
     * and reading about |g| (|a|^2 within a factor 2 of g^2, on the
     * floats' bits: a sustained acceleration is no rest; loose, so that a
     * wrong |g| can be re-learned). */
    pf_vec3_t da = pf_vec3_sub(acc, s->acc_tick);
    float dev2 = pf_vec3_dot(da, da);
    uint32_t a2 = pf_float_bits(pf_vec3_dot(acc, acc)), g2 = pf_float_bits(s->g2);
    int about_g = a2 >= g2 - 0x00800000u && a2 <= g2 + 0x00800000u;
    int was_rest = (s->flags & PF_ROBUST_REST) != 0u;
    float w2 = pf_vec3_dot(w, w);
    float dv;
    if (pf_float_bits(c->delay_half_s) != 0u) {
        /* Point samples (pf_robust.h, sensor_delay_s): the accelerometer
         * turned to the state's time, a + a x h with h = w dt / 2. The
         * low-pass is linear and far slower than the tick, so the earth-
         * frame part of a x h enters it here once for the tick's
         * PF_ROBUST_SLOW samples, not in every step. Only for |h| <= 1
         * (not NaN, not infinite): beyond, the step clamps its increment
         * and the rate is no motion to turn by; so |a x h| <= |a|. */
        pf_vec3_t h = pf_vec3_scale(w, c->half_dt_s);
        if (pf_vec3_dot(h, h) <= 1.0f) {
            pf_vec3_t t = pf_vec3_cross(acc, h);
            float nb = (float)PF_ROBUST_SLOW * s->b_w;
            nb = (nb < 1.0f) ? nb : 1.0f;
            s->lpx += nb * pf_vec3_dot(R->r0, t);
            s->lpy += nb * pf_vec3_dot(R->r1, t);
        }
    }
    dv = pf_robust_boost(f, acc, w2);
    s->flags &= ~(uint32_t)PF_ROBUST_STILL;
    if (w2 < c->rest_gyr2) {
        s->flags |= PF_ROBUST_STILL;
    }
    if (s->flags & PF_ROBUST_SAT_SEEN) {
        /* a gyro axis at its rail since the last tick: its rate is not the
         * body's, so neither the rest test nor the corrections say anything
         * about the gyro */
        s->flags &= ~(uint32_t)(PF_ROBUST_SAT_SEEN | PF_ROBUST_REST);
        s->n_rest = 0u;
        s->acc_tick = acc;
        return;
    }
    if (w2 < c->rest_gyr2 && dev2 < c->rest_acc * c->rest_acc * s->g2 && about_g) {
        if (s->n_rest < c->n_rest) {
            s->n_rest++;
        }
        /* the mean of the rest-like ticks' samples (the first the last
         * motion tick's), then a low-pass over rest_min_s: what the rest
         * start's tilt is set from, a single sample being as noisy as
         * the accelerometer (a third of a degree per axis for an MPU6050
         * at 200 Hz) */
        s->acc_tick = pf_vec3_add(s->acc_tick,
                                  pf_vec3_scale(da, 1.0f / (float)(s->n_rest + 1u)));
    } else {
        s->n_rest = 0u;
        s->acc_tick = acc;
    }
    if (s->n_rest >= c->n_rest) {
        /* At rest the gyro reads its bias and |a| is |g| (temperature, a
         * start in motion): both averaged over the rest, with the gain
         * 1 / n, n the ticks averaged so far (forgotten in motion), down to
         * k_rest, which then follows a drift. */
        s->flags |= PF_ROBUST_REST;
        /* the accelerometer's own |a| deviation, which the speed-up's
         * test compares with */
        s->acc_noise += pf_dev_gain(c) * (dv - s->acc_noise);
        if (!was_rest) {
            pf_robust_snap(f, s->acc_tick, R);
            if (s->rest_n > (float)c->n_rest) {
                s->rest_n = (float)c->n_rest;
            }
        }
        if (c->k_rest > 0.0f) {
            float k;
            if (s->rest_n * c->k_rest < 1.0f) {
                s->rest_n += 1.0f; /* beyond 1 / k_rest the gain is k_rest anyway */
            }
            k = 1.0f / s->rest_n;
            k = (k > c->k_rest) ? k : c->k_rest;
            s->bias = pf_vec3_add(s->bias, pf_vec3_scale(w, k));
            pf_robust_gref_set(f, s->g2 + k * (acc.x * acc.x + acc.y * acc.y + acc.z * acc.z - s->g2));
        }
    } else {
        s->flags &= ~(uint32_t)PF_ROBUST_REST;
        s->rest_n -= s->rest_n * (pf_tick_s(c) / PF_REST_FORGET_S);
        if (!(s->flags & PF_ROBUST_NO_BIAS)) {
            pf_robust_motion_tick(f, w, R, cex, cey);
        }
    }
    s->bias.x = pf_clip_abs(s->bias.x, c->bias_clip);
    s->bias.y = pf_clip_abs(s->bias.y, c->bias_clip);
    s->bias.z = pf_clip_abs(s->bias.z, c->bias_clip);
}
