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
 * its first low-pass (squared), n2a |a|^2, d the body-frame correction rate
 * to integrate in motion (0 when the tilt is too large to be a bias). */
void pf_robust_bias_tick(pf_robust_t *f, pf_vec3_t w, float w2, float dev2, float n2a,
                         pf_vec3_t d);

/* Sets the accelerometer's reference |g|^2 and what derives from it (the
 * inclination gain per unit of acceleration, the |a| gate). */
void pf_robust_gref_set(pf_robust_t *f, float g2);

#ifdef __cplusplus
}
#endif

#endif /* PF_ROBUST_TICK_H */
