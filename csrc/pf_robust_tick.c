/*
 * pf_robust_tick.c - the robust mode's slow supervisor, one tick every
 * PF_ROBUST_SLOW samples: the magnetic disturbance state machine and field
 * reference, rest detection and the gyro bias, and the accelerometer's |g|
 * reference. Float, and shared: the integer step (pf_robust_fx.c) calls
 * these with the same float arguments as the float step (pf_robust.c).
 */
#include "pf_robust_tick.h"

/* The accelerometer's reference magnitude |g|^2 and what derives from it:
 * the inclination gain per unit of acceleration and the |a| gate. */
void pf_robust_gref_set(pf_robust_t *f, float g2)
{
    const pf_robust_coef_t *c = &f->coef;
    pf_robust_state_t *s = &f->state;
    s->g2 = g2;
    s->k_acc_g = c->k_acc * pf_rsqrtf(g2);
    /* |a| within (1 -+ acc_reject) of |g|, compared squared. */
    s->acc_hi = (1.0f + c->acc_th) * (1.0f + c->acc_th) * g2;
    s->acc_lo = (c->acc_th < 1.0f) ? (1.0f - c->acc_th) * (1.0f - c->acc_th) * g2 : 0.0f;
    if (c->acc_th <= 0.0f) {
        s->acc_hi = 3.4e38f; /* rejection disabled */
        s->acc_lo = 0.0f;
    }
}

/* The end of a field-supervisor tick: with dist (a disturbance not resolved
 * by a new reference) sets PF_ROBUST_MAG_DIST and suspends the heading
 * correction while the suspension budget lasts, then halves it; without,
 * recovers the budget and restores k_mag. */
static void pf_robust_head_gain(pf_robust_t *f, int dist)
{
    const pf_robust_coef_t *c = &f->coef;
    pf_robust_state_t *s = &f->state;
    if (dist) {
        s->flags |= PF_ROBUST_MAG_DIST;
        if (s->n_mag_rej < c->n_mag_max) {
            s->n_mag_rej++;
            s->k_head = 0.0f;
        } else {
            s->k_head = 0.5f * c->k_mag; /* too long suspended: correct, slowly */
        }
        return;
    }
    /* Recover the suspension budget twice as fast as it was spent. */
    s->n_mag_rej = (uint16_t)((s->n_mag_rej > 2u) ? s->n_mag_rej - 2u : 0u);
    s->k_head = c->k_mag;
}

/* The magnetic disturbance state machine (one tick) on the horizontal field
 * magnitude h and vertical component v; sets the heading gain k_head and
 * the PF_ROBUST_MAG_DIST flag. */
void pf_robust_mag_tick(pf_robust_t *f, float h, float v, float w2)
{
    const pf_robust_coef_t *c = &f->coef;
    pf_robust_state_t *s = &f->state;
    int dist;

    s->flags &= ~(uint32_t)PF_ROBUST_MAG_DIST;
    if (c->mag_th <= 0.0f) {
        s->k_head = c->k_mag; /* rejection disabled */
        return;
    }
    /* Deviation from the reference, both components against the same
     * fraction of the field (|h| + |v| is within sqrt(2) of |m|). */
    if (pf_absf(h - s->h_ref) + pf_absf(v - s->v_ref) <
        c->mag_th * (s->h_ref + pf_absf(s->v_ref))) {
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

/* Rest detection and the gyro bias (one tick). w: bias-corrected rate, w2
 * its square; dev2: earth-frame horizontal acceleration change against its
 * first low-pass; n2a: |a|^2; d: the body-frame inclination
 * correction rate. */
void pf_robust_bias_tick(pf_robust_t *f, pf_vec3_t w, float w2, float dev2, float n2a,
                         pf_vec3_t d)
{
    const pf_robust_coef_t *c = &f->coef;
    pf_robust_state_t *s = &f->state;
    /* |a| steady: |a|^2 changed by less than 2 rest_acc g^2 since the last
     * tick (|a| by less than rest_acc g; against the last tick, not against
     * g^2, so that a wrong g^2 can be re-learned), and its horizontal
     * earth-frame part within rest_acc g of its mean. */
    float ra2 = c->rest_acc * s->g2;
    float dt2 = pf_absf(n2a - s->n2a_tick);
    s->n2a_tick = n2a;
    if (w2 < c->rest_gyr2 && dt2 < 2.0f * ra2 && dev2 < c->rest_acc * ra2) {
        if (s->n_rest < c->n_rest) {
            s->n_rest++;
        }
    } else {
        s->n_rest = 0u;
    }
    if (s->n_rest >= c->n_rest) {
        /* At rest the gyro reads its bias: follow it; and |a| is |g|:
         * follow it too (temperature, a start in motion). */
        s->flags |= PF_ROBUST_REST;
        s->bias = pf_vec3_add(s->bias, pf_vec3_scale(w, c->k_rest));
        pf_robust_gref_set(f, s->g2 + c->k_rest * (n2a - s->g2));
    } else {
        /* In motion: integrate the correction (Mahony's integral term). */
        s->flags &= ~(uint32_t)PF_ROBUST_REST;
        s->bias = pf_vec3_sub(s->bias, pf_vec3_scale(d, c->k_bias));
    }
    s->bias.x = pf_clip_abs(s->bias.x, c->bias_clip);
    s->bias.y = pf_clip_abs(s->bias.y, c->bias_clip);
    s->bias.z = pf_clip_abs(s->bias.z, c->bias_clip);
}

