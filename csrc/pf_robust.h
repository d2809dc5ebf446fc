/*
 * pf_robust.h - internal entry points of the robust fusion mode
 * (PF_FUSION_MODE_ROBUST). Users call pf_fusion_init / pf_fusion_update /
 * pf_fusion_update_imu, which dispatch here; this header is for pf_fusion.c,
 * the tests and the benchmark.
 *
 * The structure stays the paper's (gyro integration, an attitude from the
 * accelerometer and the magnetometer, a blend of the two), with the blend
 * split in two and made rate independent:
 *   - inclination: the accelerometer rotated into the earth frame is low-passed
 *     twice (time constant tau_acc / 3 each) and its horizontal part fed back
 *     as an earth-frame rotation rate about a horizontal axis; the loop has a
 *     double pole at -1 / tau_acc, and the low-pass removes most linear
 *     acceleration (its earth-frame mean is zero when the velocity is bounded);
 *   - heading: the horizontal part of the earth-frame field is fed back as a
 *     rate about earth z only (gain 1 / tau_mag), so a magnetic error can
 *     never tilt roll or pitch; the 6-axis steps between magnetometer
 *     samples keep the last such rate for up to 0.2 s, so tau_mag holds
 *     whatever the magnetometer's rate;
 *   - samples whose |a| says the body accelerates are set aside, for a bounded
 *     share of the time; the field's horizontal and vertical components are
 *     tracked against a reference (every PF_ROBUST_SLOW-th sample, or the
 *     first sample with a field after it), the heading correction is
 *     suspended when they deviate, and a new field that persists while the
 *     body turns becomes the reference;
 *   - the gyro bias is learned at rest (from the gyro itself) and in motion
 *     (integral of the correction rate, as in Mahony's filter), clamped.
 * Both corrections are converted to a body-frame rate and added to the next
 * gyro sample, so each update costs one quaternion product, one rotation
 * matrix and no trigonometry.
 */
#ifndef PF_ROBUST_H
#define PF_ROBUST_H

#include "pf_fusion.h"

#ifdef __cplusplus
extern "C" {
#endif

/* A candidate field counts as tested only while the body turns faster than
 * this (20 deg/s): a field that stays consistent under rotation is the
 * earth's, one riding with the body would not be. Squared, rad^2/s^2. */
#define PF_MAG_NEW_GYR2 0.121847f

/* Checks the robust-mode fields of p and writes f->rc and f->rs (the rest of
 * f is pf_fusion_init's). Returns PF_OK or PF_E_PARAM; on PF_E_PARAM the
 * coefficients are those of PF_FUSION_PARAMS_DEFAULT with p->dt_s when that
 * is valid. Returns PF_E_SLOW (bias learning turned off, everything else
 * initialised) when dt is too long for the bias learning's time scales. */
pf_status_t pf_robust_init(pf_fusion_t *f, const pf_fusion_params_t *p);

/* One step; use_mag = 0 is a 6-axis step (mag ignored). Statuses as
 * pf_fusion_update / pf_fusion_update_imu:
 *   PF_OK, PF_E_GYR (attitude held), PF_E_ACC (gyro-only step),
 *   PF_E_MAG (mag not finite or zero: no heading correction),
 *   PF_E_MAG_PARALLEL (the field has no horizontal part: no heading correction). */
pf_status_t pf_robust_update(pf_fusion_t *f, pf_vec3_t gyr_rad_s, pf_vec3_t acc, pf_vec3_t mag,
                             int use_mag);

/* The slow supervisor's two halves (pf_robust.c), also called by the
 * fixed-point step (pf_robust_fx.c) on its tick samples, with the same
 * float arguments:
 * magnetic disturbance state machine on the horizontal field magnitude h,
 * the vertical component v and the squared bias-corrected rate w2; */
void pf_robust_mag_tick(pf_fusion_t *f, float h, float v, float w2);

/* rest detection and gyro bias: w the bias-corrected rate, w2 its square,
 * dev2 the earth-frame horizontal acceleration change against its first
 * low-pass (squared), n2a |a|^2, d the body-frame correction rate to
 * integrate (0 when the tilt is too large to be a bias). */
void pf_robust_bias_tick(pf_fusion_t *f, pf_vec3_t w, float w2, float dev2, float n2a,
                         pf_vec3_t d);

/* The stuck-magnetometer test, on the field of each supervisor tick: a
 * field bit-identical to the last tick's while the body turns (w2 the
 * squared bias-corrected rate at or above PF_MAG_NEW_GYR2) for
 * PF_MAG_STUCK_S is a magnetic fault: sets PF_FUSION_FLAG_MAG_DIST and
 * suspends the heading correction (k_head 0) until the field changes.
 * Returns 1 while the field is taken as stuck. Called after
 * pf_robust_mag_tick (its outcome overrides the tick's gain). */
int pf_robust_mag_stuck(pf_fusion_t *f, pf_vec3_t mag, float w2);

/* The end of a field-supervisor tick: with dist (a disturbance not
 * resolved by a new reference) sets PF_FUSION_FLAG_MAG_DIST and suspends
 * the heading correction (k_head 0) while the suspension budget lasts,
 * then halves it; without, recovers the budget and restores k_mag. */
void pf_robust_head_gain(pf_fusion_t *f, int dist);

/* Sets the accelerometer's reference |g|^2 and what derives from it (the
 * inclination gain per unit of acceleration, the |a| gate). */
void pf_robust_gref_set(pf_fusion_t *f, float g2);

/* pf_robust_update with Q30 / Q24 integer internals (pf_robust_fx.c; the
 * PF_FIXED dispatch of pf_fusion.c): same contract, statuses and float
 * state. Samples outside its integer envelope (first samples, bad data,
 * extreme parameters) run pf_robust_update itself. */
pf_status_t pf_robust_fx_update(pf_fusion_t *f, pf_vec3_t gyr_rad_s, pf_vec3_t acc,
                                pf_vec3_t mag, int use_mag);

#ifdef __cplusplus
}
#endif

#endif /* PF_ROBUST_H */
