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

/* The magnetic disturbance state machine (one tick) on the horizontal field
 * magnitude h, the vertical component v (the sample's unit) and the squared
 * bias-corrected rate w2: field reference tracking, a candidate new field,
 * PF_ROBUST_MAG_DIST and the heading gain k_head. */
void pf_robust_mag_tick(pf_robust_t *f, float h, float v, float w2);

/* Rest detection and gyro bias (one tick): w the bias-corrected rate, w2
 * its square, dev2 the earth-frame horizontal acceleration change against
 * its first low-pass (squared), n2a |a|^2, d the body-frame inclination
 * correction rate to integrate in motion (0 when the tilt is too large to
 * be a bias). Learns nothing, and restarts the rest test, when a gyro
 * sample since the last tick was at its rail (PF_ROBUST_SAT_SEEN). */
void pf_robust_bias_tick(pf_robust_t *f, pf_vec3_t w, float w2, float dev2, float n2a,
                         pf_vec3_t d);

/* The stuck-magnetometer test, on the field of each field-supervisor tick
 * (after pf_robust_mag_tick, whose gain it overrides): a field
 * bit-identical to the last tick's while the body turns (w2 at or above
 * PF_MAG_NEW_GYR2) for 2 s is a magnetic fault: sets
 * PF_ROBUST_MAG_DIST and suspends the heading correction (k_head 0) until
 * the field changes. At rest an unchanged field says nothing (the count
 * holds). */
void pf_robust_mag_stuck(pf_robust_t *f, pf_vec3_t mag, float w2);

/* The gyro rail test of each sample (both steps, before anything else
 * uses the rate): sets PF_ROBUST_GYR_SAT and PF_ROBUST_SAT_SEEN (and
 * clears PF_ROBUST_REST) when an axis' |rate| is at or above 0.97
 * gyr_range_rad_s, compared as float bits; clears PF_ROBUST_GYR_SAT
 * otherwise. In pf_robust.c. */
void pf_robust_gyr_sat(pf_robust_t *f, pf_vec3_t g);

/* Sets the accelerometer's reference |g|^2 and what derives from it (the
 * inclination gain per unit of acceleration, the |a| gate). */
void pf_robust_gref_set(pf_robust_t *f, float g2);

#ifdef __cplusplus
}
#endif

#endif /* PF_ROBUST_TICK_H */
