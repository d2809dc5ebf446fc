/*
 * pf_robust.h - the robust fusion mode (PF_FUSION_MODE_ROBUST, the default
 * of pf_fusion.h): its parameters, coefficients and state, its float and
 * integer updates.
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

#include <stdint.h>

#include "pf_attitude.h"
#include "pf_config.h"
#include "pf_math.h"
#include "pf_status.h"

#ifdef __cplusplus
extern "C" {
#endif

/* Flags of the robust mode's state, above the PF_ATT_* ones. */
#define PF_ROBUST_REST 8u      /* the body is at rest (bias being learned) */
#define PF_ROBUST_ACC_DIST 16u /* the last accelerometer sample was set aside */
#define PF_ROBUST_MAG_DIST 32u /* magnetic disturbance detected */
#define PF_ROBUST_GREF 64u     /* reference |a| known */
#define PF_ROBUST_MAG_DUE 128u /* the field supervisor's tick is due (it runs on the
                                  next sample with a usable field) */

/* What the user tunes; every time in s, > 0 unless stated. Thresholds on
 * the accelerometer and magnetometer are relative, so the sensors may be in
 * any unit. */
typedef struct {
    float tau_acc_s;         /* inclination correction time constant: the double pole
                                of the accelerometer loop, which low-passes the
                                earth-frame acceleration twice before correcting */
    float tau_mag_s;         /* heading correction time constant, about earth z only;
                                6-axis steps keep the last 9-axis step's correction for
                                up to 0.2 s, so it holds for a magnetometer slower than
                                the IMU (5 Hz and up) */
    float acc_reject;        /* |a| deviating from its reference by more than this
                                fraction (1.0: beyond 2 g) suspends the inclination
                                correction; 0 = never */
    float acc_reject_max_s;  /* longest suspension before the correction resumes anyway */
    float mag_reject;        /* horizontal and vertical field components deviating from
                                their reference by more than this fraction of the field
                                suspend the heading correction; 0 = never */
    float mag_reject_max_s;  /* longest full suspension; then the gain is halved */
    float mag_new_s;         /* a new field that stays consistent while the body turns
                                for this long replaces the reference */
    float rest_gyr_rad_s;    /* rest: bias-corrected rate below this ... */
    float rest_acc;          /* ... and accelerometer steady within this fraction ... */
    float rest_min_s;        /* ... for this long */
    float tau_bias_rest_s;   /* gyro bias learning time constant at rest; 0 = off */
    float tau_bias_motion_s; /* time constant of the bias integrator in motion; 0 = off */
    float bias_clip_rad_s;   /* |bias| limit per axis, >= 0 */
} pf_robust_params_t;

#define PF_ROBUST_PARAMS_DEFAULT                                                          \
    { .tau_acc_s = 3.0f, .tau_mag_s = 7.0f, .acc_reject = 1.0f, .acc_reject_max_s = 2.0f,  \
      .mag_reject = 0.12f, .mag_reject_max_s = 60.0f, .mag_new_s = 20.0f,                 \
      .rest_gyr_rad_s = 0.0349066f, .rest_acc = 0.05f, .rest_min_s = 1.5f,                \
      .tau_bias_rest_s = 2.0f, .tau_bias_motion_s = 30.0f, .bias_clip_rad_s = 0.0872665f }

/* Derived once by pf_robust_init from dt and the params. "Per tick"
 * coefficients belong to the slow supervisor (field reference, rest
 * detection, bias), which runs every PF_ROBUST_SLOW-th sample. */
typedef struct {
    float half_dt_s;      /* dt / 2 */
    float b_lp;           /* earth-frame acceleration low-pass, per sample */
    float k_acc;          /* inclination feedback gain, 1/s */
    float k_mag;          /* heading feedback gain, 1/s */
    float k_ref;          /* field reference tracking, per tick */
    float k_rest;         /* bias learning at rest, per tick */
    float k_bias;         /* bias integrator in motion, per tick (s) */
    float acc_th;         /* acc_reject */
    float mag_th;         /* mag_reject */
    float rest_gyr2;      /* rest_gyr_rad_s^2 */
    float rest_acc;       /* rest_acc */
    uint32_t bias_clip;   /* bit pattern of bias_clip_rad_s (compared as an integer) */
    uint16_t n_acc_max;   /* acc_reject_max_s in samples */
    uint16_t n_mag_max;   /* mag_reject_max_s in ticks */
    uint16_t n_mag_new;   /* mag_new_s in ticks */
    uint16_t n_mag_ok;    /* ticks of undisturbed field before it is trusted again */
    uint16_t n_rest;      /* rest_min_s in ticks */
    uint8_t n_head_hold;  /* 6-axis samples that keep the last heading correction (0.2 s) */
} pf_robust_coef_t;

/* Changed by the updates. */
typedef struct {
    pf_quat_t q;        /* attitude, body to earth, unit */
    pf_vec3_t bias;     /* gyro bias estimate, rad/s, body frame */
    pf_vec3_t corr;     /* correction rate for the next step, rad/s, body frame */
    float lp1x, lp1y;   /* earth-frame horizontal acceleration, first low-pass */
    float lp2x, lp2y;   /* second low-pass: what the inclination loop corrects */
    float g2;           /* reference |a|^2 */
    float k_acc_g;      /* k_acc / |g| */
    float acc_hi;       /* (1 + acc_reject)^2 g2: larger |a|^2 is set aside */
    float acc_lo;       /* (1 - acc_reject)^2 g2: smaller |a|^2 is set aside */
    float k_head;       /* heading gain in use (k_mag, 0 or k_mag / 2), 1/s */
    float h_ref, v_ref; /* field reference: horizontal magnitude, vertical component */
    float h_new, v_new; /* candidate for a new reference */
    float n2a_tick;     /* |a|^2 at the last supervisor tick */
    float head_rate;    /* last heading correction rate about earth z, rad/s */
    uint32_t flags;     /* PF_ATT_* and PF_ROBUST_* */
    uint16_t n_acc_rej; /* accelerometer samples set aside, less those accepted since */
    uint16_t n_mag_ok;  /* consecutive undisturbed ticks (saturating) */
    uint16_t n_mag_new; /* ticks the candidate field has held while turning (saturating) */
    uint16_t n_mag_rej; /* ticks of suspended heading correction (budget) */
    uint16_t n_rest;    /* consecutive rest-like ticks (saturating) */
    uint8_t tick;       /* sample counter, modulo PF_ROBUST_SLOW */
    uint8_t n_head_hold; /* 6-axis samples left that apply head_rate */
} pf_robust_state_t;

/* The whole filter: caller-owned, may be placed statically; every field is
 * written by pf_robust_init. */
typedef struct {
    pf_robust_coef_t coef;
    pf_robust_state_t state;
} pf_robust_t;

/* Checks dt_s (finite, > 0) and p, initialises f: identity attitude, nothing
 * seen yet. Returns PF_OK or PF_E_PARAM (dt_s not finite or <= 0,
 * tau_acc_s or tau_mag_s not finite or below 1e-30 s, another time constant
 * or a threshold negative or not finite); on error f is initialised with PF_ROBUST_PARAMS_DEFAULT (and dt
 * 5 ms when dt_s is the bad one), never garbage. */
pf_status_t pf_robust_init(pf_robust_t *f, float dt_s, const pf_robust_params_t *p);

/* One step in float; use_mag = 0 is a 6-axis step (mag ignored). Statuses as
 * pf_fusion_update / pf_fusion_update_imu:
 *   PF_OK, PF_E_GYR (attitude held), PF_E_ACC (gyro-only step),
 *   PF_E_MAG (mag not finite or zero: no heading correction),
 *   PF_E_MAG_PARALLEL (the field has no horizontal part: no heading correction). */
pf_status_t pf_robust_update(pf_robust_t *f, pf_vec3_t gyr_rad_s, pf_vec3_t acc, pf_vec3_t mag,
                             int use_mag);

/* pf_robust_update for a sample whose period is dt_s instead of the init's
 * (logs with jitter or gaps): the gyro increment uses dt_s / 2 and the
 * earth-frame low-pass its coefficient for dt_s (pf_robust_coef_dt); the
 * correction gains are rates (1/s), so the corrections follow dt_s too.
 * The slow supervisor's coefficients and the counters stay those of the
 * init's dt: they count samples, so bias learning, rest detection, the
 * rejection budgets and the field reference run on the mean period (give
 * init the log's nominal one). Statuses as pf_robust_update, or PF_E_PARAM
 * for dt_s not finite or <= 0 (nothing changed). The init's dt gives the
 * bits of pf_robust_update. */
pf_status_t pf_robust_update_dt(pf_robust_t *f, pf_vec3_t gyr_rad_s, pf_vec3_t acc,
                                pf_vec3_t mag, int use_mag, float dt_s);

/* Sets the per-sample coefficients of *c for a step of dt_s: half_dt_s =
 * dt_s / 2 and b_lp, the low-pass coefficient 1 - exp(-dt / tau), scaled by
 * the ratio of the periods (its first-order term: a relative error of about
 * (ratio - 1) dt / (2 tau) with tau = tau_acc_s / 3, 0.25 % for a doubled
 * 5 ms step at the default tau_acc_s), at most 1. The init's dt leaves both bit for bit. Returns
 * PF_OK, or PF_E_PARAM for dt_s not finite or <= 0 (*c unchanged). */
pf_status_t pf_robust_coef_dt(pf_robust_coef_t *c, float dt_s);

/* pf_robust_update with Q30 / Q24 integer internals (pf_robust_fx.c): same
 * contract, statuses and state. Samples outside its integer envelope (first
 * samples, bad data, extreme parameters) run pf_robust_update itself. */
pf_status_t pf_robust_fx_update(pf_robust_t *f, pf_vec3_t gyr_rad_s, pf_vec3_t acc,
                                pf_vec3_t mag, int use_mag);

/* pf_robust_update_dt with the integer step: a dt_s outside its envelope
 * (dt / 2 in [2^-15, 2^17] s) runs the float step for that sample. */
pf_status_t pf_robust_fx_update_dt(pf_robust_t *f, pf_vec3_t gyr_rad_s, pf_vec3_t acc,
                                   pf_vec3_t mag, int use_mag, float dt_s);

/* Sets the attitude (normalised) and marks it initialised; PF_E_PARAM for a
 * zero or non-finite q (ignored). */
pf_status_t pf_robust_set_quat(pf_robust_t *f, pf_quat_t q);

#ifdef __cplusplus
}
#endif

#endif /* PF_ROBUST_H */
