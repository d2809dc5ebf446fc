/*
 * pf_robust.c - the robust fusion mode's init and per-sample step in float.
 * See pf_robust.h for the method and the parameters; the slow supervisor
 * (field reference, rest, the gyro model) is pf_robust_tick.c.
 *
 * Numerics: as pf_paper.c, only exactly rounded float operations and
 * integer operations, also in init (no libm), so the host and the
 * Cortex-M3 give bit-identical attitudes. Per 9-axis sample: one quaternion
 * product and normalisation, one rotation matrix, two reciprocal square
 * roots, no division, no trigonometry; the slow supervisor adds a little on
 * every PF_ROBUST_SLOW-th sample.
 */
#include "pf_robust.h"
#include "pf_robust_tick.h"

/* Time constant of the field reference's slow tracking (as VQF's). */
#define PF_MAG_REF_TAU_S 20.0f
/* The field must look undisturbed this long before the reference is trusted
 * again after a disturbance (pf_robust_tick.c counts a stuck magnetometer
 * in multiples of it). */
#define PF_MAG_OK_S 0.5f
/* A heading correction is kept on the 6-axis samples between magnetometer
 * samples for at most this long, so the heading time constant is tau_mag_s
 * whatever the magnetometer's rate (HMC5883L: 75 Hz, against a 200 Hz or
 * faster IMU), and a magnetometer that stops stops the correction. */
#define PF_HEAD_HOLD_S 0.2f

static const pf_robust_params_t pf_robust_defaults = PF_ROBUST_PARAMS_DEFAULT;

/* 1 - exp(-dt / tau): the per-step coefficient of a first-order low-pass
 * with time constant tau (exact for a signal held over each step). Built
 * from IEEE + * / only, not libm's expf, whose last bit differs between C
 * libraries: the coefficients, and so every output, are then the same on
 * the host and the firmware. For x = dt / tau <= 1/8 the series of
 * 1 - exp(-x) to x^6 (error below x^7 / 5040 < 5e-11); above, exp(-x) as
 * exp(-x / 2^k) squared k times. */
static float pf_one_minus_exp_small(float x)
{
    return x * (1.0f - x * (0.5f - x * (0.16666667f - x * (0.041666668f -
                x * (0.0083333338f - x * 0.0013888889f)))));
}

static float pf_lp_coef(float dt_s, float tau_s)
{
    float x = dt_s / tau_s;
    float e;
    int k = 0;
    if (x <= 0.125f) {
        return pf_one_minus_exp_small(x);
    }
    if (!(x <= 24.0f)) {
        /* exp(-24) < 2^-25: 1 - exp(-x) rounds to 1. Also x = Inf (a
         * denormal tau), which the halving below would never bring into
         * range (the coefficient would come out non-finite). */
        return 1.0f;
    }
    while (x > 0.125f && k < 64) {
        x *= 0.5f; /* exact */
        ++k;
    }
    e = 1.0f - pf_one_minus_exp_small(x);
    while (k-- > 0) {
        e *= e;
    }
    return 1.0f - e;
}

/* t_s in steps of dt_s, rounded, saturated at 65535 (the state's
 * counters are 16 bits; they saturate at the limit they are compared with,
 * so they never wrap). */
static uint16_t pf_steps(float t_s, float dt_s)
{
    float n = t_s / dt_s + 0.5f;
    /* Converting NaN or a negative float to unsigned is undefined: NaN
     * saturates, a negative count is 0. */
    if (!(n < 65535.0f)) {
        return 65535u;
    }
    return (n >= 0.0f) ? (uint16_t)n : 0u;
}

/* 1 when the float is +-0 (an integer test). */
static int pf_is_zero(float x)
{
    return (pf_float_bits(x) & 0x7fffffffu) == 0u;
}

/* The correction time constants: finite, and at least 1e-30 s, so that
 * their gains (k_acc = sqrt(2) / tau_acc, k_mag = 1 / tau_mag) are finite: an
 * infinite gain times a zero error is NaN in the correction. */
static int pf_ok_tau(float t)
{
    return pf_isfinite(t) && t >= 1.0e-30f;
}

static int pf_ok_nonneg(float t)
{
    return pf_isfinite(t) && t >= 0.0f;
}

static int pf_params_ok(const pf_robust_params_t *p)
{
    return pf_ok_tau(p->tau_acc_s) && pf_ok_tau(p->tau_mag_s) && pf_ok_nonneg(p->acc_reject) &&
           pf_ok_nonneg(p->mag_reject) &&
           pf_ok_nonneg(p->mag_reject_max_s) && pf_ok_nonneg(p->mag_new_s) &&
           pf_ok_nonneg(p->rest_gyr_rad_s) && pf_ok_nonneg(p->rest_acc) &&
           pf_ok_nonneg(p->rest_min_s) && pf_ok_nonneg(p->tau_bias_rest_s) &&
           pf_ok_nonneg(p->tau_bias_motion_s) && pf_ok_nonneg(p->bias_clip_rad_s) &&
           pf_ok_nonneg(p->sensor_delay_s) && pf_ok_tau(p->gyr_range_rad_s);
}

pf_status_t pf_robust_init(pf_robust_t *f, float dt_s, const pf_robust_params_t *params)
{
    const pf_robust_params_t *p = params;
    pf_robust_coef_t *c = &f->coef;
    pf_robust_state_t *s = &f->state;
    pf_status_t st = PF_OK;
    float dt, tick;
    PF_ASSERT(f != 0 && params != 0);

    if (!pf_isfinite(dt_s) || !(dt_s > 0.0f)) {
        st = PF_E_PARAM;
        dt_s = 0.005f;
        p = &pf_robust_defaults;
    }
    if (!pf_params_ok(p)) {
        st = PF_E_PARAM;
        p = &pf_robust_defaults;
    }
    c->half_dt_s = 0.5f * dt_s;
    dt = 2.0f * c->half_dt_s;
    /* +0 for a -0 delay too: the steps test its bits (point samples) */
    c->delay_half_s = (p->sensor_delay_s > 0.0f) ? 0.5f * p->sensor_delay_s : 0.0f;
    tick = dt * (float)PF_ROBUST_SLOW;
    /* Inclination loop: one first-order low-pass of the earth-frame
     * horizontal acceleration at the rate b, fed back with the gain k.
     * Linearised, s^2 + b s + k b = 0: with b = k = sqrt(2) / tau_acc the
     * natural frequency is sqrt(2) / tau_acc (a second-order Butterworth
     * low-pass at tau_acc has the same, so linear acceleration above it is
     * attenuated as much) and the damping 1/2: a smaller b for the same
     * natural frequency, so a gyro error settles at a smaller tilt
     * (bias / k), at the price of a resonance near 1 / tau_acc, below the
     * frequencies at which a body is moved by hand. */
    c->b_lp = pf_lp_coef(dt, p->tau_acc_s / 1.41421356f);
    c->k_acc = 1.41421356f / p->tau_acc_s;
    c->k_mag = 1.0f / p->tau_mag_s;
    c->tick_s = tick;
    c->k_ref = pf_lp_coef(tick, PF_MAG_REF_TAU_S);
    /* The rest estimate averages its samples with the gain 1 / n (n
     * samples so far), which falls to k_rest: then it follows a drift with
     * the time constant tau_bias_rest_s. */
    c->k_rest = (p->tau_bias_rest_s > 0.0f) ? pf_lp_coef(tick, p->tau_bias_rest_s) : 0.0f;
    /* The learning's time constant in motion: a bias error beta makes the
     * loop settle at a correction rate of -beta, which it removes at the
     * rate 1 / tau_bias_motion. Per tick, hence the tick length. */
    c->k_bias = (p->tau_bias_motion_s > 0.0f) ? tick / p->tau_bias_motion_s : 0.0f;
    c->acc_hi = (1.0f + p->acc_reject) * (1.0f + p->acc_reject);
    c->acc_lo = (p->acc_reject < 1.0f) ? (1.0f - p->acc_reject) * (1.0f - p->acc_reject) : 0.0f;
    if (!(p->acc_reject > 0.0f)) {
        c->acc_hi = 3.4e38f; /* never */
        c->acc_lo = 0.0f;
    }
    c->mag_th = p->mag_reject;
    c->rest_gyr2 = p->rest_gyr_rad_s * p->rest_gyr_rad_s;
    c->rest_acc = p->rest_acc;
    /* |a|^2 within (1 + rest_acc)^2 of g^2, compared as float bits (their
     * distance for that ratio at a mantissa of 1; within a factor 2 of it
     * at any other) */
    c->rest_a2_bits = pf_float_bits((1.0f + p->rest_acc) * (1.0f + p->rest_acc)) -
                      pf_float_bits(1.0f);
    /* the magnitude's bits: -0 (accepted as >= 0) would otherwise give
     * 0x80000000 and clip nothing, letting a NaN bias through */
    c->bias_clip = pf_float_bits(p->bias_clip_rad_s) & 0x7fffffffu;
    /* Within 3 % of full scale: the MPU6050's sensitivity tolerance, so a
     * rail reading still counts after a gain calibration within it. */
    c->gyr_sat = pf_float_bits(0.97f * p->gyr_range_rad_s);
    c->n_mag_max = pf_steps(p->mag_reject_max_s, tick);
    c->n_mag_new = pf_steps(p->mag_new_s, tick);
    {
        uint16_t ok = pf_steps(PF_MAG_OK_S, tick);
        c->n_mag_ok = (uint8_t)((ok > 255u) ? 255u : ok); /* 8 bits (reached above 4 kHz) */
    }
    c->n_rest = pf_steps(p->rest_min_s, tick);
    {
        uint16_t hold = pf_steps(PF_HEAD_HOLD_S, dt);
        /* the state's counter is 8 bits (reached above 1.3 kHz) */
        c->n_head_hold = (uint8_t)((hold > 255u) ? 255u : hold);
    }

    s->q = pf_quat_identity();
    s->flags = 0u;
    /* Bias learning needs the supervisor's tick well inside its time
     * scales: rest is only told from a pause when rest_min_s spans two
     * ticks or more, and the rest low-pass (one step per tick) follows the
     * gyro only when a tick is at most half its time constant. A slower
     * configuration (dt = 1 s: 8 s ticks) would learn from motion as if it
     * were rest and pin the bias at its clip: learning is turned off and
     * init says so; the attitude filter itself runs as configured. */
    if (st == PF_OK && (p->tau_bias_rest_s > 0.0f || p->tau_bias_motion_s > 0.0f) &&
        (tick > 0.5f * p->rest_min_s ||
         (p->tau_bias_rest_s > 0.0f && tick > 0.5f * p->tau_bias_rest_s))) {
        c->k_rest = 0.0f;
        c->k_bias = 0.0f; /* also the scale and the field's age are not learned */
        s->flags = PF_ROBUST_NO_BIAS;
        st = PF_E_SLOW;
    }

    s->bias = pf_vec3(0.0f, 0.0f, 0.0f);
    s->corr = pf_vec3(0.0f, 0.0f, 0.0f);
    s->gyr = pf_vec3(0.0f, 0.0f, 0.0f);
    s->acc_tick = pf_vec3(0.0f, 0.0f, 0.0f);
    s->q_lp = pf_quat(0.0f, 0.0f, 0.0f, 0.0f);
    s->lpx = 0.0f;
    s->lpy = 0.0f;
    s->g2 = 0.0f;
    s->k_acc_g = 0.0f;
    s->k_acc_w = c->k_acc;
    s->b_w = c->b_lp;
    s->beta = 1.0f;
    s->acc_dev = 1.0f;
    s->acc_noise = 0.0f;
    s->h_ref = 0.0f;
    s->v_ref = 0.0f;
    s->h_new = 0.0f;
    s->v_new = 0.0f;
    s->mag_dev2 = 0.0f;
    s->head_rate = 0.0f;
    s->scale = 0.0f;
    s->sr_x = 0.0f;
    s->sr_y = 0.0f;
    s->sr_pow = 0.0f;
    s->mag_delay = 0.0f;
    s->delay_pow = 0.0f;
    s->start_t = 1.0e30f;
    s->rest_n = 0.0f;
    s->head_n = 3.4e38f; /* no fast start yet: the full time constant */
    s->k_head = c->k_mag;
    s->n_mag_ok = 0u;
    s->n_mag_new = 0u;
    s->n_mag_rej = 0u;
    s->n_rest = 0u;
    s->mag_sig = 0u;
    s->n_mag_stuck = 0u;
    s->tick = 0u;
    s->n_head_hold = 0u;
    return st;
}

/* Fast start: the first usable sample sets the attitude outright, the
 * inclination from the accelerometer alone and the heading from the
 * horizontal part of the field alone (so neither error leaks into the
 * other), and with it the references |a| and the field components. Parts
 * already known (pf_robust_set_quat, an earlier sample) are kept. */
static pf_status_t pf_robust_first(pf_robust_t *f, pf_vec3_t acc, float n2a, pf_vec3_t mag,
                                   int mag_ok)
{
    const pf_robust_coef_t *c = &f->coef;
    pf_robust_state_t *s = &f->state;
    pf_vec3_t mE;
    float h2;
    if (!(s->flags & PF_ATT_TILT)) {
        (void)pf_att_tilt(acc, &s->q);
        s->flags |= PF_ATT_TILT;
        s->start_t = 0.0f;
    }
    if (!(s->flags & PF_ROBUST_GREF)) {
        pf_robust_gref_set(f, n2a);
        s->flags |= PF_ROBUST_GREF;
    }
    if (!mag_ok) {
        return PF_E_MAG;
    }
    mE = pf_quat_rotate(s->q, mag);
    h2 = mE.x * mE.x + mE.y * mE.y;
    if (!(h2 > 1.0e-4f * (h2 + mE.z * mE.z))) {
        return PF_E_MAG_PARALLEL; /* field (anti)parallel to gravity: no heading */
    }
    if (!(s->flags & PF_ATT_HEADING)) {
        s->q = pf_quat_mul(pf_att_heading(mE.x, mE.y), s->q);
        s->flags |= PF_ATT_HEADING;
        s->head_n = 0.0f;
    }
    if (!(s->flags & PF_ATT_REF)) {
        /* h and v do not change with a rotation about z. */
        s->h_ref = pf_sqrtf(h2);
        s->v_ref = mE.z;
        s->h_new = s->h_ref;
        s->v_new = s->v_ref;
        s->n_mag_ok = c->n_mag_ok;
        s->flags |= PF_ATT_REF;
    }
    return PF_OK;
}

/* The gyro increment's h cut to unit length (a quarter turn per step) when
 * |w| dt > 2: bad data, a wild sample period, or gains from extreme time
 * constants: otherwise a 1e30 rad/s sample would make q overflow and
 * normalise to zero, an infinite gain would make it NaN. Infinite components keep
 * their sign, NaN ones are dropped, so the result is finite. */
static pf_vec3_t pf_clamp_unit(pf_vec3_t h)
{
    float v[3], m = 0.0f, n2;
    int i, inf = 0;
    v[0] = h.x;
    v[1] = h.y;
    v[2] = h.z;
    for (i = 0; i < 3; ++i) {
        if (v[i] != v[i]) {
            v[i] = 0.0f;
        }
        if (!pf_isfinite(v[i])) {
            inf = 1;
        }
    }
    for (i = 0; i < 3; ++i) {
        if (inf) {
            v[i] = pf_isfinite(v[i]) ? 0.0f : (v[i] > 0.0f ? 1.0f : -1.0f);
        }
        if (pf_absf(v[i]) > m) {
            m = pf_absf(v[i]);
        }
    }
    if (m == 0.0f) {
        return pf_vec3(0.0f, 0.0f, 0.0f);
    }
    h = pf_vec3_scale(pf_vec3(v[0], v[1], v[2]), 1.0f / m);
    n2 = pf_vec3_dot(h, h);
    return pf_vec3_scale(h, pf_rsqrtf(n2));
}

void pf_robust_gyr_sat(pf_robust_t *f, pf_vec3_t g)
{
    pf_robust_state_t *s = &f->state;
    uint32_t lim = f->coef.gyr_sat;
    if ((pf_float_bits(g.x) & 0x7fffffffu) >= lim || (pf_float_bits(g.y) & 0x7fffffffu) >= lim ||
        (pf_float_bits(g.z) & 0x7fffffffu) >= lim) {
        s->flags |= PF_ROBUST_GYR_SAT | PF_ROBUST_SAT_SEEN;
        s->flags &= ~(uint32_t)PF_ROBUST_REST; /* a gyro at its rail is no rest */
    } else {
        s->flags &= ~(uint32_t)PF_ROBUST_GYR_SAT;
    }
}

/* The heading correction rate about earth z from a usable field sample at
 * the attitude R (and, when due, the field supervisor's tick: disturbance
 * state machine, stuck-sensor test, the field's age); w is the
 * bias-corrected rate; *st becomes PF_E_MAG_PARALLEL when the field has no
 * horizontal part. The field is first rotated forward over its age:
 * mag + mag x (mag_delay w) is the field the body would read now (a vector
 * fixed in the earth frame turns by -w in the body frame). */
static float pf_robust_heading(pf_robust_t *f, const pf_mat3_t *R, pf_vec3_t mag, pf_vec3_t w,
                               pf_status_t *st)
{
    const pf_robust_coef_t *c = &f->coef;
    pf_robust_state_t *s = &f->state;
    pf_vec3_t dw = pf_vec3_scale(w, s->mag_delay), mc = mag;
    float mx, my, h2;
    /* |dw| below 1/4 rad per axis (bit tests; NaN fails them): beyond, a
     * sample far older than its rotation allows, taken as it is */
    if ((pf_float_bits(dw.x) & 0x7fffffffu) < 0x3e800000u &&
        (pf_float_bits(dw.y) & 0x7fffffffu) < 0x3e800000u &&
        (pf_float_bits(dw.z) & 0x7fffffffu) < 0x3e800000u) {
        mc = pf_vec3_add(mag, pf_vec3_cross(mag, dw));
    }
    mx = pf_vec3_dot(R->r0, mc);
    my = pf_vec3_dot(R->r1, mc);
    h2 = mx * mx + my * my;
    if (pf_isfinite(h2) && h2 >= 1.0e-30f) {
        float rh = pf_rsqrtf(h2);
        /* sin of the angle from +y to the field, turning towards +y;
         * beyond 90 deg the full rate (sin saturated at 1). */
        float e = (my >= 0.0f) ? mx * rh : (mx >= 0.0f ? 1.0f : -1.0f);
        if (s->flags & PF_ROBUST_MAG_DUE) {
            float w2 = pf_vec3_dot(w, w);
            s->flags &= ~(uint32_t)PF_ROBUST_MAG_DUE;
            pf_robust_mag_tick(f, h2 * rh, pf_vec3_dot(R->r2, mc), w2);
            pf_robust_mag_stuck(f, mag, w2);
            pf_vec3_t u = pf_vec3_cross(mag, w);
            pf_robust_delay_tick(f, mx, my, pf_vec3_dot(R->r0, u), pf_vec3_dot(R->r1, u));
        }
        /* kept for the 6-axis samples up to the next field sample */
        s->head_rate = pf_robust_k_head(f) * e;
        s->n_head_hold = c->n_head_hold;
        return s->head_rate;
    }
    *st = PF_E_MAG_PARALLEL;
    s->n_head_hold = 0u;
    return 0.0f;
}

/* The gyro scale error's part about earth z, scale (R.r2 . w), given back
 * to the next step (see below); 0 when it is not a float (a rate beyond
 * the float range is no rate the scale applies to), so the correction
 * stays finite. */
static float pf_robust_scale_z(const pf_robust_state_t *s, const pf_mat3_t *R, pf_vec3_t w)
{
    float z = s->scale * pf_vec3_dot(R->r2, w);
    return pf_isfinite(z) ? z : 0.0f;
}

/* A half-angle increment h clamped to unit length beyond it. */
static pf_vec3_t pf_robust_h_unit(pf_vec3_t h)
{
    /* |h| > 1 needs a component of at least 1/sqrt(3): below 1/2 in every
     * one (bit tests, NaN fails them) it cannot be. */
    if (!((pf_float_bits(h.x) & 0x7fffffffu) < 0x3f000000u &&
          (pf_float_bits(h.y) & 0x7fffffffu) < 0x3f000000u &&
          (pf_float_bits(h.z) & 0x7fffffffu) < 0x3f000000u) &&
        !(pf_vec3_dot(h, h) <= 1.0f)) {
        h = pf_clamp_unit(h);
    }
    return h;
}

/* q (x) [1, h] normalised: a turn by the half-angle vector h, |h| <= 1. */
static pf_quat_t pf_robust_turn(pf_quat_t q, pf_vec3_t h)
{
    q = pf_quat(q.w - (q.x * h.x + q.y * h.y + q.z * h.z),
                q.x + (q.w * h.x + q.y * h.z - q.z * h.y),
                q.y + (q.w * h.y - q.x * h.z + q.z * h.x),
                q.z + (q.w * h.z + q.x * h.y - q.y * h.x));
    return pf_quat_normalize(q);
}

pf_quat_t pf_robust_quat_out(const pf_robust_t *f)
{
    const pf_robust_state_t *s = &f->state;
    pf_vec3_t w;
    float lead_half;
    PF_ASSERT(f != 0);
    /* half the prediction time: the delay less the half period the gyro
     * step runs ahead of a delayed sample */
    lead_half = f->coef.delay_half_s - 0.5f * f->coef.half_dt_s;
    if (!(lead_half > 0.0f)) {
        return s->q;
    }
    /* the step's gyro model, then the half angle over the prediction time */
    w = pf_vec3_sub(s->gyr, s->bias);
    w = pf_vec3_sub(w, pf_vec3_scale(w, s->scale));
    return pf_robust_turn(s->q, pf_robust_h_unit(pf_vec3_scale(w, lead_half)));
}

pf_status_t pf_robust_update(pf_robust_t *f, pf_vec3_t gyr_rad_s, pf_vec3_t acc, pf_vec3_t mag,
                             int use_mag)
{
    const pf_robust_coef_t *c = &f->coef;
    pf_robust_state_t *s = &f->state;
    pf_status_t st = PF_OK;
    pf_vec3_t w, h, cE, d;
    pf_quat_t q;
    pf_mat3_t R;
    float n2a, ax, ay, dx, dy, bl, kg;
    int acc_ok, mag_ok, slow_bias;
    PF_ASSERT(f != 0);

    if (!pf_vec3_isfinite(gyr_rad_s)) {
        return PF_E_GYR; /* held, the reported attitude too (s->gyr kept) */
    }
    s->gyr = gyr_rad_s;
    pf_robust_gyr_sat(f, gyr_rad_s);
    n2a = pf_vec3_dot(acc, acc);
    acc_ok = pf_vec3_isfinite(acc) && n2a >= 1.0e-30f && pf_isfinite(n2a);
    mag_ok = 0;
    if (use_mag) {
        /* Zero and non-finite by integer tests; a field too weak for a
         * direction ends as PF_E_MAG_PARALLEL below (no horizontal part). */
        mag_ok = pf_vec3_isfinite(mag) &&
                 !(pf_is_zero(mag.x) && pf_is_zero(mag.y) && pf_is_zero(mag.z));
        if (!mag_ok) {
            st = PF_E_MAG;
        }
    }
    if (!acc_ok) {
        st = PF_E_ACC;
    }

    /* Fast start (also after pf_robust_set_quat, and for a late first
     * magnetometer sample). */
    if (acc_ok && ((~s->flags & (PF_ATT_TILT | PF_ROBUST_GREF)) != 0u ||
                   (mag_ok && (~s->flags & (PF_ATT_HEADING | PF_ATT_REF)) != 0u))) {
        pf_status_t st0 = pf_robust_first(f, acc, n2a, mag, mag_ok);
        return use_mag ? st0 : PF_OK;
    }

    /* eq. (7)-(8) with the gyro model applied (bias removed, the rate
     * divided by 1 + scale, to first order: times 1 - scale) and last
     * step's correction added: q (x) [1, h], then normalised. The
     * first-order increment turns by 2 atan(|h|) instead of 2 |h|, a
     * relative error |h|^2 / 3 (3e-5 at 5 rad/s and 285 Hz), far below the
     * gyro's scale tolerance (3 %). */
    w = pf_vec3_sub(gyr_rad_s, s->bias);
    w = pf_vec3_sub(w, pf_vec3_scale(w, s->scale));
    h = pf_robust_h_unit(pf_vec3_scale(pf_vec3_add(w, s->corr), c->half_dt_s));
    q = pf_robust_turn(s->q, h);
    s->q = q;
    if (!acc_ok) {
        /* Gyro-only step: nothing about the gyro is learned (the bias tick
         * runs only with an accelerometer sample, and this one is not
         * taken as rest), but a valid field still corrects the heading,
         * about earth z through the tilt the gyro carries, so a long
         * accelerometer dropout does not leave the heading to the gyro
         * alone. */
        float cz;
        s->flags &= ~(uint32_t)PF_ROBUST_REST;
        R = pf_att_matrix(q);
        cz = pf_robust_scale_z(s, &R, w); /* the scale's part about earth z, as below */
        if (mag_ok && (s->flags & PF_ATT_HEADING)) {
            pf_status_t sm = st; /* the status stays PF_E_ACC */
            if (s->tick == 0u) {
                s->flags |= PF_ROBUST_MAG_DUE;
            }
            s->tick = (uint8_t)((s->tick + 1u) & (PF_ROBUST_SLOW - 1u));
            cz += pf_robust_heading(f, &R, mag, w, &sm);
        }
        s->corr = pf_vec3_scale(R.r2, cz);
        return st;
    }
    R = pf_att_matrix(q);
    /* The supervisor's two halves on different samples (half a tick apart),
     * so that no single update carries both: a lower worst case. */
    /* The field half is due on tick 0 and runs on the next sample with a
     * usable field (with the magnetometer on every second or eighth
     * sample, or at 75 Hz against 200 Hz, tick 0 could otherwise never
     * see one). */
    if (s->tick == 0u) {
        s->flags |= PF_ROBUST_MAG_DUE;
    }
    slow_bias = s->tick == PF_ROBUST_SLOW / 2u;
    s->tick = (uint8_t)((s->tick + 1u) & (PF_ROBUST_SLOW - 1u));

    /* ---- inclination ---- */
    ax = pf_vec3_dot(R.r0, acc);
    ay = pf_vec3_dot(R.r1, acc);
    s->flags &= ~(uint32_t)PF_ROBUST_ACC_DIST;
    if (pf_robust_acc_dist(c, n2a, s->g2)) {
        s->flags |= PF_ROBUST_ACC_DIST;
    }
    /* While the gyro reports no rotation (at the last bias tick) the loop
     * runs PF_STILL_RATE times slower (b and k both): the attitude has not
     * changed, so what the accelerometer disagrees with is acceleration or
     * noise. At rest, on a sample whose |a| is still the rest's, only k:
     * the loop critically damped (pf_robust.h); a sample that leaves the
     * rest's band (a push, a tap) is taken at the still rate at once, not
     * from the next bias tick on. */
    bl = s->b_w;
    kg = s->k_acc_g;
    if (s->flags & (PF_ROBUST_STILL | PF_ROBUST_REST)) {
        kg *= PF_STILL_RATE;
        if (!((s->flags & PF_ROBUST_REST) && pf_robust_near_g(c, n2a, s->g2))) {
            bl *= PF_STILL_RATE;
        }
    }
    dx = ax - s->lpx;
    dy = ay - s->lpy;
    s->lpx += bl * dx;
    s->lpy += bl * dy;
    /* Rotate the filtered up direction onto z: the rate about
     * (lp x z) / g = [lpy, -lpx, 0] / g, as pf_att_to_up's axis, each
     * component bounded by k_acc (a tilt of 90 deg), so that no
     * acceleration, however large, turns the estimate faster. */
    cE = pf_vec3(pf_clip_abs(kg * s->lpy, pf_float_bits(s->k_acc_w)),
                 pf_clip_abs(-kg * s->lpx, pf_float_bits(s->k_acc_w)), 0.0f);

    /* ---- heading ---- */
    if (mag_ok) {
        cE.z = pf_robust_heading(f, &R, mag, w, &st);
    } else if (use_mag) {
        s->n_head_hold = 0u; /* a bad field: no heading correction */
    } else if (s->n_head_hold > 0u) {
        /* 6-axis step between field samples: the last heading correction,
         * so the heading gain does not fall with the magnetometer's rate */
        s->n_head_hold--;
        cE.z = s->head_rate;
    }

    /* The scale error is learned about horizontal axes only: its part
     * about earth z is given back to the next step (one sample late, a
     * rate error of scale times the rate's change over a sample), so that
     * the accelerometer does not move the heading. */
    cE.z += pf_robust_scale_z(s, &R, w);
    /* Correction rate into the body frame for the next step: R^T cE. */
    d = pf_vec3_add(pf_vec3_add(pf_vec3_scale(R.r0, cE.x), pf_vec3_scale(R.r1, cE.y)),
                    pf_vec3_scale(R.r2, cE.z));
    s->corr = d;

    if (slow_bias) {
        /* A filtered tilt beyond 1/4 rad (a correction rate past k_acc / 4)
         * is no gyro error, which could tilt by at most bias_clip / k_acc
         * (5 deg/s x 2.1 s): a sustained acceleration; the gyro model
         * learns nothing from it. Only the inclination correction teaches
         * the gyro model: indoors the field is not homogeneous and iron or
         * a magnet disturbs it, often by less than the disturbance test can
         * see, and a gyro model learned from the heading correction would
         * carry each such error into roll and pitch once the body turns.
         * The component about earth z is learned at rest, and in motion
         * whenever the body turns that axis horizontal. */
        uint32_t lim = pf_float_bits(0.25f * s->k_acc_w);
        int small = (pf_float_bits(cE.x) & 0x7fffffffu) < lim &&
                    (pf_float_bits(cE.y) & 0x7fffffffu) < lim;
        pf_robust_bias_tick(f, w, acc, &R, small ? cE.x : 0.0f, small ? cE.y : 0.0f);
    }
    return st;
}

pf_status_t pf_robust_coef_dt(pf_robust_coef_t *c, float dt_s)
{
    float half, b;
    PF_ASSERT(c != 0);
    if (!pf_isfinite(dt_s) || !(dt_s > 0.0f)) {
        return PF_E_PARAM;
    }
    /* 0.5 dt_s as init computes it, so the init's dt gives the same
     * half_dt_s, the ratio exactly 1 and b_lp unchanged. The ratio of two
     * positive floats is positive, or Inf (clamped to 1 below) or 0. */
    half = 0.5f * dt_s;
    b = c->b_lp * (half / c->half_dt_s);
    c->b_lp = (b < 1.0f) ? b : 1.0f;
    c->half_dt_s = half;
    return PF_OK;
}

pf_status_t pf_robust_update_dt(pf_robust_t *f, pf_vec3_t gyr_rad_s, pf_vec3_t acc,
                                pf_vec3_t mag, int use_mag, float dt_s)
{
    /* The step reads the coefficients: they hold this sample's for the
     * call and the init's after. */
    pf_robust_coef_t c = f->coef;
    pf_status_t st = pf_robust_coef_dt(&f->coef, dt_s);
    if (st == PF_OK) {
        f->state.b_w = pf_robust_b(&f->coef, &f->state);
        st = pf_robust_update(f, gyr_rad_s, acc, mag, use_mag);
    }
    f->coef = c;
    f->state.b_w = pf_robust_b(&f->coef, &f->state);
    return st;
}

pf_status_t pf_robust_set_quat(pf_robust_t *f, pf_quat_t q)
{
    pf_status_t st;
    PF_ASSERT(f != 0);
    st = pf_att_set_quat(q, &f->state.q, &f->state.flags);
    if (st == PF_OK) {
        /* read back as set: the bias as the last sample, a modelled rate
         * of 0 */
        f->state.gyr = f->state.bias;
    }
    return st;
}

pf_vec3_t pf_robust_lin_acc(const pf_robust_t *f, pf_vec3_t acc)
{
    pf_vec3_t e;
    PF_ASSERT(f != 0);
    if (!(f->state.flags & PF_ROBUST_GREF)) {
        return pf_vec3(NAN, NAN, NAN);
    }
    e = pf_quat_rotate(f->state.q, acc);
    e.z -= pf_sqrtf(f->state.g2);
    return e;
}
