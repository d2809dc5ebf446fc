/*
 * pf_robust_tick.h - internal: the robust mode's slow supervisor
 * (pf_robust_tick.c), shared by the float step (pf_robust.c) and the
 * integer step (pf_robust_fx.c), which call it with the same float
 * arguments. Not part of the public API (pf.h does not include it).
 */
#ifndef PF_ROBUST_TICK_H
#define PF_ROBUST_TICK_H

#include "pf_robust.h"

#ifdef __cplusplus
extern "C" {
#endif

/* A candidate field counts as tested only while the body turns faster than
 * this (20 deg/s): a field that stays consistent under rotation is the
 * earth's, one riding with the body would not be. Squared, rad^2/s^2. */
#define PF_MAG_NEW_GYR2 0.121847f

/* Time scale of the inclination loop while the gyro reports no rotation,
 * and at rest: PF_STILL_RATE times its rate (a power of two: the integer
 * step converts with two fraction bits fewer). */
#define PF_STILL_RATE 0.25f
/* The gyro scale error: learned with this time constant from the
 * inclination correction while the body turns (its
 * regressor is normalised by its mean square plus PF_SCALE_W0^2, so a
 * rotation slower than PF_SCALE_W0 teaches proportionally less), at most
 * PF_SCALE_MAX either way (the MPU6050's tolerance is 3 %). */
#define PF_SCALE_TAU_S 300.0f
#define PF_SCALE_W0 0.2f
#define PF_SCALE_MAX 0.05f
/* The magnetometer sample's age: learned with this time constant from the
 * heading innovation while the body turns, within [0, PF_DELAY_MAX_S]. */
#define PF_DELAY_TAU_S 200.0f
#define PF_DELAY_MAX_S 0.05f
/* What the rest bias average has seen is forgotten in motion with this
 * time constant (a bias drifts with temperature). */
#define PF_REST_FORGET_S 100.0f
/* When a rest begins, an accelerometer (its mean over the rest-like ticks)
 * more than 1 deg off the estimate (sin^2 of 1 deg) sets the tilt. */
#define PF_SNAP_SIN2 3.0459e-4f
/* The loops' speed-up while the body turns and the accelerometer reads
 * gravity alone. The gyro's sensitivity and cross-axis errors (MPU6050
 * data sheet: up to 3 % and 2 %) make a rate error of PF_GYR_SCALE_TOL
 * times the rate, which the inclination loop holds at that error over its
 * gain: the gain is raised to sqrt(k_acc^2 + (PF_GYR_SCALE_TOL |w| /
 * PF_BOOST_TILT_RAD)^2), so that it keeps that tilt within
 * PF_BOOST_TILT_RAD, at most PF_BOOST_MAX times (tau_acc / 8: at the
 * default 0.4 s, about the paper's own time constant at 200 Hz); the
 * heading loop is sped up by the same factor. Only while |a| has stayed as
 * close to |g| as at rest (its deviation, low-passed over PF_ACC_DEV_TAU_S,
 * within PF_ACC_DEV_NOISE times the one measured at rest): with linear
 * acceleration, as when a body is moved by hand, the accelerometer is no
 * better a reference for being sampled faster. PF_BOOST_TILT_RAD is half
 * a degree: on the simulated MPU6050 with the data sheet's spreads and no
 * gyro scale calibration, the loop then holds the tilt in a turn about as
 * the paper's correction does (the demo's dynamic rows). */
#define PF_GYR_SCALE_TOL 0.03f
#define PF_BOOST_TILT_RAD 0.00872665f
#define PF_BOOST_MAX 8.0f
/* The size of a magnetic disturbance (state mag_dev2): the field's
 * deviation from its reference over the rejection threshold, squared, and
 * low-passed over PF_MAG_DEV_TAU_S (at most PF_MAG_DEV_MAX). A disturbance
 * longer than the suspension budget (mag_reject_max_s) outlasts what the
 * gyro alone bridges; the field is then used again at half gain divided by
 * that size when above 1: the heading error of a disturbed field grows with
 * its deviation, so its weight falls with the deviation's square (inverse
 * variance, continuous with half gain at the threshold). A source riding
 * with the body (a magnet, a battery) turns with it, so much of its heading
 * error averages out over the heading loop's time constant; a field far off
 * is used that much less. Low-passed, not the tick's own deviation: while a
 * riding source turns, the field passes through the reference's magnitude
 * and dip without pointing north. */
#define PF_MAG_DEV_TAU_S 2.0f
#define PF_MAG_DEV_MAX 1.0e4f
/* The fast start's heading gain at most, 1/s: a 21 ms time constant, below
 * any magnetometer's period (it binds from about 350 Hz on); the fixed
 * build's Q24 gain holds it (below 64), and its integer step takes k_mag
 * below PF_HEAD_GAIN_MAX / PF_BOOST_MAX only (pf_robust_fx.c). */
#define PF_HEAD_GAIN_MAX 48.0f
#define PF_ACC_DEV_TAU_S 0.5f
#define PF_ACC_DEV_NOISE 2.0f

/* The heading gain in use: k_head (k_mag, higher just after a fast start
 * and while turning fast), half of it (PF_ROBUST_HEAD_HALF) or 0
 * (PF_ROBUST_HEAD_OFF), as the field supervisor decided. */
PF_INLINE float pf_robust_k_head(const pf_robust_t *f)
{
    uint32_t fl = f->state.flags;
    if (fl & PF_ROBUST_HEAD_OFF) {
        return 0.0f;
    }
    return (fl & PF_ROBUST_HEAD_HALF) ? 0.5f * f->state.k_head : f->state.k_head;
}

/* 1 when |a|^2 = n2a is outside [acc_lo, acc_hi] g^2 (PF_ROBUST_ACC_DIST).
 * Within [g^2 / 2, 2 g^2] (decided on the bit patterns of the positive
 * floats: one exponent apart) it is inside whenever acc_lo <= 1/2 and
 * acc_hi >= 2 (acc_reject 0.42 and more, the default 1), without a
 * product; otherwise the products decide. */
PF_INLINE int pf_robust_acc_dist(const pf_robust_coef_t *c, float n2a, float g2)
{
    uint32_t a = pf_float_bits(n2a), g = pf_float_bits(g2);
    if (a >= g - 0x00800000u && a <= g + 0x00800000u && pf_float_bits(c->acc_lo) <= 0x3f000000u &&
        pf_float_bits(c->acc_hi) >= 0x40000000u) {
        return 0;
    }
    return n2a > c->acc_hi * g2 || n2a < c->acc_lo * g2;
}

/* The earth-frame low-pass's coefficient in use (state b_w): b_lp times the
 * loops' speed-up, at most 1. Set at each tick, and around a step with its
 * own period (pf_robust_update_dt) from that period's b_lp and back. */
PF_INLINE float pf_robust_b(const pf_robust_coef_t *c, const pf_robust_state_t *s)
{
    float b = c->b_lp * s->beta;
    return (b < 1.0f) ? b : 1.0f;
}

/* 1 when |a|^2 = n2a (positive, finite) is within (1 + rest_acc)^2 of the
 * reference g2, compared on the floats' bit patterns (pf_robust.c). */
PF_INLINE int pf_robust_near_g(const pf_robust_coef_t *c, float n2a, float g2)
{
    uint32_t a = pf_float_bits(n2a), g = pf_float_bits(g2);
    return ((a > g) ? a - g : g - a) < c->rest_a2_bits;
}

/* The magnetic disturbance state machine (one tick) on the horizontal field
 * magnitude h, the vertical component v (the sample's unit) and the squared
 * bias-corrected rate w2: field reference tracking, a candidate new field,
 * PF_ROBUST_MAG_DIST and the heading gain (PF_ROBUST_HEAD_OFF / _HALF). */
void pf_robust_mag_tick(pf_robust_t *f, float h, float v, float w2);

/* Rest detection and the gyro model (one tick, on a sample with an
 * accelerometer reading): w the rate with the gyro model applied, acc the
 * accelerometer sample, R the attitude after the step, cex, cey the
 * earth-frame inclination correction rate (0 when the tilt is too large to
 * be a gyro error). At rest: the bias and |g| averaged over the rest, and
 * at the rest's first tick the tilt set from the accelerometer when they
 * disagree by more than 1 deg; in motion: the bias (against R of the
 * low-passed attitude) and the scale error; PF_ROBUST_STILL from the rate.
 * Learns nothing, and restarts the rest test, when a gyro sample since the
 * last tick was at its rail (PF_ROBUST_SAT_SEEN). */
void pf_robust_bias_tick(pf_robust_t *f, pf_vec3_t w, pf_vec3_t acc, const pf_mat3_t *R,
                         float cex, float cey);

/* The stuck-magnetometer test, on the field of each field-supervisor tick
 * (after pf_robust_mag_tick, whose gain it overrides): a field
 * bit-identical to the last tick's while the body turns (w2 at or above
 * PF_MAG_NEW_GYR2) for 2 s (or 255 ticks, above 1 kHz) is a magnetic
 * fault: sets PF_ROBUST_MAG_DIST and suspends the heading correction until
 * the field changes. At rest an unchanged field says nothing (the count
 * holds). */
void pf_robust_mag_stuck(pf_robust_t *f, pf_vec3_t mag, float w2);

/* The magnetometer sample's age (one field tick), from the heading
 * innovation: mx, my the earth-frame horizontal field after the age
 * correction, ux, uy the same components of mag x w (the field's change
 * per second of age). The innovation's part that follows the rotation is
 * the age not yet accounted for. Learned only while the field is trusted
 * (heading correction at full or half gain) and points within 90 deg of
 * north. */
void pf_robust_delay_tick(pf_robust_t *f, float mx, float my, float ux, float uy);

/* The gyro rail test of each sample (both steps, before anything else
 * uses the rate): sets PF_ROBUST_GYR_SAT and PF_ROBUST_SAT_SEEN (and
 * clears PF_ROBUST_REST) when an axis' |rate| is at or above 0.97
 * gyr_range_rad_s, compared as float bits; clears PF_ROBUST_GYR_SAT
 * otherwise. In pf_robust.c. */
void pf_robust_gyr_sat(pf_robust_t *f, pf_vec3_t g);

/* Sets the accelerometer's reference |g|^2 and what derives from it (the
 * inclination gain per unit of acceleration). */
void pf_robust_gref_set(pf_robust_t *f, float g2);

#ifdef __cplusplus
}
#endif

#endif /* PF_ROBUST_TICK_H */
