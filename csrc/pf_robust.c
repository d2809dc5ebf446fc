/*
 * pf_robust.c - the robust fusion mode's init and per-sample step in float.
 * See pf_robust.h for the method and the parameters; the slow supervisor is
 * pf_robust_tick.c.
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
 * again after a disturbance. */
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
 * their gains (k_acc = 10 / (9 tau_acc), k_mag = 1 / tau_mag) are finite: an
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
           pf_ok_nonneg(p->acc_reject_max_s) && pf_ok_nonneg(p->mag_reject) &&
           pf_ok_nonneg(p->mag_reject_max_s) && pf_ok_nonneg(p->mag_new_s) &&
           pf_ok_nonneg(p->rest_gyr_rad_s) && pf_ok_nonneg(p->rest_acc) &&
           pf_ok_nonneg(p->rest_min_s) && pf_ok_nonneg(p->tau_bias_rest_s) &&
           pf_ok_nonneg(p->tau_bias_motion_s) && pf_ok_nonneg(p->bias_clip_rad_s);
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
    tick = dt * (float)PF_ROBUST_SLOW;
    /* Inclination loop: two first-order low-passes with b = 3 / tau_acc,
     * then a feedback gain k. Linearised, s^3 + 2 b s^2 + b^2 s + k b^2 = 0.
     * k = 4 b / 27 would give a double root at -b/3 = -1/tau_acc (no
     * overshoot); k = 10 b / 27 = 10 / (9 tau_acc) puts a pair at
     * (-0.251 +- 0.429 i) b (damping 0.51) and one at -1.50 b: a faster
     * loop for the same low-pass; the recordings' inclination error is
     * flat around it and worse at the critically damped 4 b / 27
     * (bench/results/accuracy.md). */
    c->b_lp = pf_lp_coef(dt, p->tau_acc_s / 3.0f);
    c->k_acc = 10.0f / (9.0f * p->tau_acc_s);
    c->k_mag = 1.0f / p->tau_mag_s;
    c->k_ref = pf_lp_coef(tick, PF_MAG_REF_TAU_S);
    c->k_rest = (p->tau_bias_rest_s > 0.0f) ? pf_lp_coef(tick, p->tau_bias_rest_s) : 0.0f;
    /* The integrator's time constant: a bias error beta makes the loops
     * settle at a correction rate of -beta, which the integrator removes at
     * the rate 1 / tau_bias_motion. Per tick, hence the tick length. */
    c->k_bias = (p->tau_bias_motion_s > 0.0f) ? tick / p->tau_bias_motion_s : 0.0f;
    c->acc_th = p->acc_reject;
    c->mag_th = p->mag_reject;
    c->rest_gyr2 = p->rest_gyr_rad_s * p->rest_gyr_rad_s;
    c->rest_acc = p->rest_acc;
    /* the magnitude's bits: -0 (accepted as >= 0) would otherwise give
     * 0x80000000 and clip nothing, letting a NaN bias through */
    c->bias_clip = pf_float_bits(p->bias_clip_rad_s) & 0x7fffffffu;
    c->n_acc_max = pf_steps(p->acc_reject_max_s, dt);
    c->n_mag_max = pf_steps(p->mag_reject_max_s, tick);
    c->n_mag_new = pf_steps(p->mag_new_s, tick);
    c->n_mag_ok = pf_steps(PF_MAG_OK_S, tick);
    c->n_rest = pf_steps(p->rest_min_s, tick);
    {
        uint16_t hold = pf_steps(PF_HEAD_HOLD_S, dt);
        /* the state's counter is 8 bits (reached above 1.3 kHz) */
        c->n_head_hold = (uint8_t)((hold > 255u) ? 255u : hold);
    }

    s->q = pf_quat_identity();
    s->flags = 0u;

    s->bias = pf_vec3(0.0f, 0.0f, 0.0f);
    s->corr = pf_vec3(0.0f, 0.0f, 0.0f);
    s->lp1x = 0.0f;
    s->lp1y = 0.0f;
    s->lp2x = 0.0f;
    s->lp2y = 0.0f;
    s->g2 = 0.0f;
    s->k_acc_g = 0.0f;
    s->acc_hi = 0.0f;
    s->acc_lo = 0.0f;
    s->k_head = c->k_mag;
    s->h_ref = 0.0f;
    s->v_ref = 0.0f;
    s->h_new = 0.0f;
    s->v_new = 0.0f;
    s->n2a_tick = 0.0f;
    s->head_rate = 0.0f;
    s->n_head_hold = 0u;
    s->n_acc_rej = 0u;
    s->n_mag_ok = 0u;
    s->n_mag_new = 0u;
    s->n_mag_rej = 0u;
    s->n_rest = 0u;
    s->tick = 0u;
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
 * constants. Found by fuzzing: a 1e30 rad/s sample made q overflow and
 * normalise to zero; an infinite gain made it NaN. Infinite components keep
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

pf_status_t pf_robust_update(pf_robust_t *f, pf_vec3_t gyr_rad_s, pf_vec3_t acc, pf_vec3_t mag,
                             int use_mag)
{
    const pf_robust_coef_t *c = &f->coef;
    pf_robust_state_t *s = &f->state;
    pf_status_t st = PF_OK;
    pf_vec3_t w, h, cE, d;
    pf_quat_t q;
    pf_mat3_t R;
    float n2a, ax, ay, dx, dy;
    int acc_ok, mag_ok, slow_bias;
    PF_ASSERT(f != 0);

    if (!pf_vec3_isfinite(gyr_rad_s)) {
        return PF_E_GYR;
    }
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

    /* eq. (7)-(8) with the bias removed and last step's correction added:
     * q (x) [1, h], then normalised. The first-order increment turns by
     * 2 atan(|h|) instead of 2 |h|, a relative error |h|^2 / 3 (3e-5 at
     * 5 rad/s and 285 Hz), far below the gyro's scale tolerance (3 %). */
    w = pf_vec3_sub(gyr_rad_s, s->bias);
    h = pf_vec3_scale(pf_vec3_add(w, s->corr), c->half_dt_s);
    if (!(pf_vec3_dot(h, h) <= 1.0f)) {
        h = pf_clamp_unit(h);
    }
    q = s->q;
    q = pf_quat(q.w - (q.x * h.x + q.y * h.y + q.z * h.z),
                q.x + (q.w * h.x + q.y * h.z - q.z * h.y),
                q.y + (q.w * h.y - q.x * h.z + q.z * h.x),
                q.z + (q.w * h.z + q.x * h.y - q.y * h.x));
    q = pf_quat_normalize(q);
    s->q = q;
    if (!acc_ok) {
        s->corr = pf_vec3(0.0f, 0.0f, 0.0f);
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
    dx = ax - s->lp1x;
    dy = ay - s->lp1y;
    cE = pf_vec3(0.0f, 0.0f, 0.0f);
    s->flags &= ~(uint32_t)PF_ROBUST_ACC_DIST;
    if ((n2a > s->acc_hi || n2a < s->acc_lo) && s->n_acc_rej < c->n_acc_max) {
        /* |a| says the body accelerates: suspend the correction. The
         * low-pass still takes the sample: the earth-frame mean of a
         * bounded-velocity motion's acceleration is zero, and leaving out
         * only its strong phases would bias that mean (holding the
         * low-pass instead, or normalising each sample to |g|, costs
         * several degrees on fast translations). The counter
         * falls by one per accepted sample, so at most n_acc_max more
         * samples than were accepted are ever set aside: a permanent
         * disturbance cannot stop the correction. */
        s->n_acc_rej++;
        s->flags |= PF_ROBUST_ACC_DIST;
        s->lp1x += c->b_lp * dx;
        s->lp1y += c->b_lp * dy;
        s->lp2x += c->b_lp * (s->lp1x - s->lp2x);
        s->lp2y += c->b_lp * (s->lp1y - s->lp2y);
    } else {
        if (s->n_acc_rej > 0u) {
            s->n_acc_rej--;
        }
        s->lp1x += c->b_lp * dx;
        s->lp1y += c->b_lp * dy;
        s->lp2x += c->b_lp * (s->lp1x - s->lp2x);
        s->lp2y += c->b_lp * (s->lp1y - s->lp2y);
        /* Rotate the filtered up direction onto z: the rate about
         * (lp x z) / g = [lp2y, -lp2x, 0] / g, as pf_quat_to_up's axis,
         * each component bounded by k_acc (a tilt of 90 deg), so that no
         * acceleration, however large, turns the estimate faster. */
        cE.x = pf_clip_abs(s->k_acc_g * s->lp2y, pf_float_bits(c->k_acc));
        cE.y = pf_clip_abs(-s->k_acc_g * s->lp2x, pf_float_bits(c->k_acc));
    }

    /* ---- heading ---- */
    if (mag_ok) {
        float mx = pf_vec3_dot(R.r0, mag);
        float my = pf_vec3_dot(R.r1, mag);
        float h2 = mx * mx + my * my;
        if (pf_isfinite(h2) && h2 >= 1.0e-30f) {
            float rh = pf_rsqrtf(h2);
            /* sin of the angle from +y to the field, turning towards +y;
             * beyond 90 deg the full rate (sin saturated at 1). */
            float e = (my >= 0.0f) ? mx * rh : (mx >= 0.0f ? 1.0f : -1.0f);
            if (s->flags & PF_ROBUST_MAG_DUE) {
                s->flags &= ~(uint32_t)PF_ROBUST_MAG_DUE;
                pf_robust_mag_tick(f, h2 * rh, pf_vec3_dot(R.r2, mag), pf_vec3_dot(w, w));
            }
            cE.z = s->k_head * e;
            /* kept for the 6-axis samples up to the next field sample */
            s->head_rate = cE.z;
            s->n_head_hold = (uint8_t)c->n_head_hold;
        } else {
            st = PF_E_MAG_PARALLEL;
            s->n_head_hold = 0u;
        }
    } else if (use_mag) {
        s->n_head_hold = 0u; /* a bad field: no heading correction */
    } else if (s->n_head_hold > 0u) {
        /* 6-axis step between field samples: the last heading correction,
         * so the heading gain does not fall with the magnetometer's rate */
        s->n_head_hold--;
        cE.z = s->head_rate;
    }

    /* Correction rate into the body frame for the next step: R^T cE. */
    d = pf_vec3_add(pf_vec3_add(pf_vec3_scale(R.r0, cE.x), pf_vec3_scale(R.r1, cE.y)),
                    pf_vec3_scale(R.r2, cE.z));
    s->corr = d;

    if (slow_bias) {
        /* A filtered tilt beyond 1/4 rad (a correction rate past k_acc / 4)
         * is no bias, which could tilt by at most bias_clip x tau_acc (5
         * deg/s x 3 s): a sustained acceleration; it is not integrated.
         * The whole correction is integrated, heading included: the
         * inclination part alone is low-passed (seconds old) while the
         * body turns, so under steady rotation it points the bias estimate
         * the wrong way. */
        uint32_t lim = pf_float_bits(0.25f * c->k_acc);
        int small = (pf_float_bits(cE.x) & 0x7fffffffu) < lim &&
                    (pf_float_bits(cE.y) & 0x7fffffffu) < lim;
        pf_robust_bias_tick(f, w, pf_vec3_dot(w, w), dx * dx + dy * dy, n2a,
                            small ? d : pf_vec3(0.0f, 0.0f, 0.0f));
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
        st = pf_robust_update(f, gyr_rad_s, acc, mag, use_mag);
    }
    f->coef = c;
    return st;
}

pf_status_t pf_robust_set_quat(pf_robust_t *f, pf_quat_t q)
{
    PF_ASSERT(f != 0);
    return pf_att_set_quat(q, &f->state.q, &f->state.flags);
}
