/*
 * pf_robust.h - the robust fusion mode (PF_FUSION_MODE_ROBUST, the default
 * of pf_fusion.h): its parameters, coefficients and state, its float and
 * integer updates.
 *
 * The structure stays the paper's (gyro integration, an attitude from the
 * accelerometer and the magnetometer, a blend of the two), with the blend
 * split in two and made rate independent:
 *   - inclination: the accelerometer rotated into the earth frame is
 *     low-passed once (rate sqrt(2) / tau_acc) and its horizontal part fed
 *     back as an earth-frame rotation rate about a horizontal axis (gain
 *     sqrt(2) / tau_acc): a second-order loop with natural frequency
 *     sqrt(2) / tau_acc and damping 1/2. Every sample enters the low-pass:
 *     the earth-frame mean of a bounded-velocity motion's acceleration is
 *     zero, and leaving out its strong phases would bias that mean. While
 *     the gyro reports no rotation (below rest_gyr_rad_s) the loop runs four
 *     times slower: the attitude cannot have changed, so the
 *     accelerometer's disagreement is acceleration or noise; at rest (no
 *     acceleration) only its gain is four times lower, which leaves it
 *     critically damped: quiet, without the slow ringing of a lightly
 *     damped loop. While the body turns and |a| stays as close to |g| as at
 *     rest (no linear acceleration), both loops run faster with the rate,
 *     up to eight times: the gyro's scale and cross-axis errors grow with
 *     it (pf_robust_tick.h);
 *   - heading: the horizontal part of the earth-frame field is fed back as a
 *     rate about earth z only (gain 1 / tau_mag), so a magnetic error can
 *     never tilt roll or pitch; the 6-axis steps between magnetometer
 *     samples keep the last such rate for up to 0.2 s, so tau_mag holds
 *     whatever the magnetometer's rate. Just after the fast start the gain
 *     is 1 / t (t the time since), down to 1 / tau_mag: the start's heading
 *     is a single field sample. The field sample is rotated forward
 *     by the gyro over its age (mag_delay, learned while the body turns: a
 *     magnetometer sample is older than the IMU sample it comes with);
 *   - the field's horizontal and vertical components are tracked against a
 *     reference (every PF_ROBUST_SLOW-th sample, or the first sample with a
 *     field after it), the heading correction is suspended when they
 *     deviate (up to mag_reject_max_s; a longer disturbance is used again
 *     at half gain divided by its mean square deviation over the
 *     threshold), and a new field that persists while the body turns
 *     becomes the reference;
 *   - the gyro model is learned: the bias at rest (from the gyro itself,
 *     averaged over the rest) and in motion
 *     (from the inclination correction, against the attitude low-passed at
 *     the loop's own rate; not while the gyro reports no rotation, when the
 *     correction answers acceleration),
 *     and the gyro's scale error (one gain for its three axes) from the
 *     inclination correction while the body turns about a horizontal
 *     axis. The magnetometer never moves them; nothing is learned from a
 *     gyro-only step or while a gyro axis is at its rail;
 *   - when a rest begins, the accelerometer's mean over the rest test's
 *     window (a single sample is a third of a degree noisy), if more than 1
 *     deg off the estimate, sets the tilt outright (a disturbance longer than the loop could
 *     ride out, such as a sustained acceleration, is then gone at once).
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
#define PF_ROBUST_ACC_DIST 16u /* the last accelerometer sample's |a| was off |g| by more
                                  than acc_reject (the body accelerates; the sample is
                                  still used: the low-pass averages the acceleration out) */
#define PF_ROBUST_MAG_DIST 32u /* magnetic disturbance detected */
#define PF_ROBUST_GREF 64u     /* reference |a| known */
#define PF_ROBUST_MAG_DUE 128u /* the field supervisor's tick is due (it runs on the
                                  next sample with a usable field) */
#define PF_ROBUST_GYR_SAT 256u /* a gyro axis of the last sample was at its rail
                                  (gyr_range_rad_s). A flag, not a status: the step still
                                  runs (the rail value is the best rate there is) and the
                                  status keeps telling about acc and mag; no bias is
                                  learned until a supervisor tick has seen no saturated
                                  sample */
#define PF_ROBUST_SAT_SEEN 512u /* a saturated gyro sample since the last bias tick */
#define PF_ROBUST_NO_BIAS 1024u /* bias learning turned off at init: dt too long for its
                                   time scales (PF_E_SLOW) */
#define PF_ROBUST_HEAD_OFF 2048u  /* heading correction suspended (k_head 0) */
#define PF_ROBUST_HEAD_HALF 4096u /* heading correction at half gain or less (suspended
                                     too long: pf_robust_tick.h, PF_MAG_DEV_TAU_S) */
#define PF_ROBUST_STILL 8192u     /* the gyro reported no rotation (below rest_gyr_rad_s) at
                                     the last bias tick: the inclination loop runs slower */

/* What the user tunes; every time in s, > 0 unless stated. Thresholds on
 * the accelerometer and magnetometer are relative, so the sensors may be in
 * any unit. */
typedef struct {
    float tau_acc_s;         /* inclination loop time scale: low-pass rate and feedback
                                gain both sqrt(2) / tau_acc_s (natural frequency
                                sqrt(2) / tau_acc_s, damping 1/2) */
    float tau_mag_s;         /* heading correction time constant, about earth z only;
                                6-axis steps keep the last 9-axis step's correction for
                                up to 0.2 s, so it holds for a magnetometer slower than
                                the IMU (5 Hz and up) */
    float acc_reject;        /* |a| deviating from its reference by more than this
                                fraction sets PF_ROBUST_ACC_DIST; 0 = never */
    float mag_reject;        /* horizontal and vertical field components deviating from
                                their reference by more than this fraction of the field
                                suspend the heading correction; 0 = never */
    float mag_reject_max_s;  /* longest full suspension (what the gyro alone bridges, and
                                long enough to measure the disturbance's size); then the
                                gain is halved and divided by that size (pf_robust_tick.h,
                                PF_MAG_DEV_TAU_S) */
    float mag_new_s;         /* a new field that stays consistent while the body turns
                                for this long replaces the reference */
    float rest_gyr_rad_s;    /* rest: bias-corrected rate below this ... */
    float rest_acc;          /* ... and accelerometer steady within this fraction ... */
    float rest_min_s;        /* ... for this long */
    float tau_bias_rest_s;   /* the rest bias estimate averages the rest samples, up to
                                this long a window (it then follows slow drift); 0 = off */
    float tau_bias_motion_s; /* time constant of the bias learning in motion; 0 = off */
    float bias_clip_rad_s;   /* |bias| limit per axis, >= 0 */
    float sensor_delay_s;    /* how the gyro samples, >= 0. Above 0: its samples are point
                                samples of the rate, lagging the motion by this long (the
                                group delay of its low-pass filter), the accelerometer's
                                taken at the same time. The filter then turns the
                                accelerometer to the state's time (dt / 2 ahead of the
                                sample; in the tilt low-pass, at the supervisor's bias
                                tick, pf_robust_tick.c) and the attitude read out (pf_robust_quat_out) is
                                predicted ahead by this less dt / 2 (0 when that is not
                                positive). 0: its samples are mean rates over each period
                                and the accelerometer's at the period's end (an
                                integrating gyro, an ideal simulator): neither. Default:
                                the MPU6050 at DLPF_CFG 3 (pf_mpu6050_gyro_delay_s,
                                pf_sensors.h), the example firmware's setting */
    float gyr_range_rad_s;   /* the gyro's full scale, finite and > 0: an axis within 3 %
                                of it (the MPU6050's sensitivity tolerance, so also after
                                a gain calibration) is taken as at its rail
                                (PF_ROBUST_GYR_SAT); set it to the range the gyro is
                                configured for */
} pf_robust_params_t;

#define PF_ROBUST_PARAMS_DEFAULT                                                          \
    { .tau_acc_s = 3.0f, .tau_mag_s = 7.0f, .acc_reject = 1.0f, .mag_reject = 0.12f,      \
      .mag_reject_max_s = 5.0f,  .mag_new_s = 20.0f, .rest_gyr_rad_s = 0.0349066f,        \
      .rest_acc = 0.05f, .rest_min_s = 1.5f, .tau_bias_rest_s = 10.0f,                    \
      .tau_bias_motion_s = 30.0f, .bias_clip_rad_s = 0.0872665f,                          \
      .sensor_delay_s = 0.0048f, .gyr_range_rad_s = 34.906586f }

/* Derived once by pf_robust_init from dt and the params. "Per tick"
 * coefficients belong to the slow supervisor (field reference, rest
 * detection, gyro model), which runs every PF_ROBUST_SLOW-th sample. */
typedef struct {
    float half_dt_s;      /* dt / 2 */
    float delay_half_s;   /* sensor_delay_s / 2, +0 for 0: not +0, point samples (the
                             accelerometer turned to the state's time), and the read-out
                             predicts by twice (this - dt / 4) when that is positive */
    float b_lp;           /* earth-frame acceleration low-pass, per sample */
    float k_acc;          /* inclination feedback gain, 1/s */
    float k_mag;          /* heading feedback gain, 1/s */
    float k_ref;          /* field reference tracking, per tick */
    float k_rest;         /* smallest rest bias averaging gain, per tick */
    float k_bias;         /* bias learning in motion, per tick (s) */
    float tick_s;         /* the supervisor's period: PF_ROBUST_SLOW samples of the init's
                             dt (a step with its own period leaves it) */
    float acc_hi;         /* (1 + acc_reject)^2: |a|^2 above acc_hi g^2 is ACC_DIST */
    float acc_lo;         /* (1 - acc_reject)^2: |a|^2 below acc_lo g^2 is ACC_DIST */
    float mag_th;         /* mag_reject */
    float rest_gyr2;      /* rest_gyr_rad_s^2 */
    float rest_acc;       /* rest_acc */
    uint32_t bias_clip;   /* bit pattern of bias_clip_rad_s (compared as an integer) */
    uint32_t gyr_sat;     /* bit pattern of 0.97 gyr_range_rad_s: |rate| bits at or above
                             it are at the rail (an integer compare) */
    uint32_t rest_a2_bits; /* |a|^2 and g^2 whose bit patterns are closer than this are
                              at rest's |a| (pf_robust_near_g) */
    uint16_t n_mag_max;   /* mag_reject_max_s in ticks */
    uint16_t n_mag_new;   /* mag_new_s in ticks */
    uint16_t n_rest;      /* rest_min_s in ticks */
    uint8_t n_mag_ok;     /* ticks of undisturbed field before it is trusted again (0.5 s,
                             at most 255 ticks: reached above 4 kHz) */
    uint8_t n_head_hold;  /* 6-axis samples that keep the last heading correction (0.2 s) */
} pf_robust_coef_t;

/* Changed by the updates. */
typedef struct {
    pf_quat_t q;        /* attitude, body to earth, unit */
    pf_vec3_t bias;     /* gyro bias estimate, rad/s, body frame */
    pf_vec3_t corr;     /* correction rate for the next step, rad/s, body frame */
    pf_vec3_t gyr;      /* the last finite gyro sample, rad/s (the bias after
                           pf_robust_set_quat): the read-out's prediction */
    pf_vec3_t acc_tick; /* accelerometer: the last bias tick's sample, at rest-like ticks
                           their mean (the rest test and the rest start's tilt) */
    pf_quat_t q_lp;     /* attitude low-passed per tick at half the loop gain, not
                           normalised: R(q_lp) is the bias regressor in motion */
    float lpx, lpy;     /* earth-frame horizontal acceleration, low-passed */
    float g2;           /* reference |a|^2 */
    float k_acc_g;      /* k_acc_w / |g| */
    float k_acc_w;      /* inclination feedback gain in use: k_acc times beta, 1/s */
    float b_w;          /* low-pass rate in use: b_lp times beta, at most 1, per sample */
    float beta;         /* the loops' speed-up for the gyro's rate (1 at rest) */
    float acc_dev;      /* | |a|^2 / g^2 - 1 | low-passed over ticks: linear acceleration */
    float acc_noise;    /* the same at rest: the accelerometer's own noise */
    float h_ref, v_ref; /* field reference: horizontal magnitude, vertical component */
    float h_new, v_new; /* candidate for a new reference */
    float mag_dev2;     /* the field's deviation from the reference over the rejection
                           threshold, squared, low-passed over ticks: the size of a
                           disturbance (pf_robust_tick.h, PF_MAG_DEV_TAU_S) */
    float head_rate;    /* last heading correction rate about earth z, rad/s */
    float scale;        /* gyro scale error (rates read 1 + scale times the true
                           rate), at most 5 % either way */
    float sr_x, sr_y;   /* earth-frame horizontal rate, low-passed as q_lp: the scale
                           error's regressor */
    float sr_pow;       /* mean of sr_x^2 + sr_y^2: the scale learning's normaliser */
    float mag_delay;    /* age of a magnetometer sample against the gyro's, s */
    float delay_pow;    /* mean square of the delay's regressor: its normaliser */
    float rest_n;       /* rest bias averaging: ticks averaged, forgotten in motion */
    float head_n;       /* field ticks since the fast start set the heading (saturating
                           once 1 / t is below k_mag) */
    float start_t;      /* time since the fast start set the tilt, s, while the tilt
                           loop's start-up speed-up runs (pf_robust_tick.c); 1e30 after */
    float k_head;       /* heading gain before the supervisor's cut: max(k_mag, 1 / t),
                           t the time since the fast start, 1/s; while the correction
                           runs at half gain (PF_ROBUST_HEAD_HALF), divided by mag_dev2
                           when that is above 1 */
    uint32_t flags;     /* PF_ATT_* and PF_ROBUST_* */
    uint16_t n_mag_ok;  /* consecutive undisturbed ticks (saturating) */
    uint16_t n_mag_new; /* ticks the candidate field has held while turning (saturating) */
    uint16_t n_mag_rej; /* ticks of suspended heading correction (budget) */
    uint16_t n_rest;    /* consecutive rest-like ticks (saturating) */
    uint8_t mag_sig;    /* 8-bit signature of the field at the last field tick */
    uint8_t n_mag_stuck; /* consecutive ticks with an unchanged field while turning */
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
 * seen yet. Returns PF_OK, PF_E_PARAM (dt_s not finite or <= 0, tau_acc_s,
 * tau_mag_s or gyr_range_rad_s not finite or below 1e-30, another time
 * constant or a threshold negative or not finite); on error f is
 * initialised with PF_ROBUST_PARAMS_DEFAULT (and dt 5 ms when dt_s is the
 * bad one), never garbage) or PF_E_SLOW: dt is too long for the bias
 * learning's time scales (the supervisor's tick longer than half of
 * rest_min_s or of tau_bias_rest_s), so f is initialised with bias
 * learning turned off (PF_ROBUST_NO_BIAS) and runs otherwise as
 * configured. */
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
 * earth-frame low-pass its coefficient for dt_s (pf_robust_coef_dt, and
 * the state's rate in use b_w from it for the step, from the init's after); the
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

/* The attitude to report: the state's attitude predicted ahead by the
 * sensor's delay less dt / 2 (the init's dt, also after a step with its
 * own), q (x) [1, w lead / 2] normalised, w the last finite gyro sample
 * through the gyro model (bias removed, times 1 - scale). A gyro step takes
 * each sample as the rate over the whole period before it, so the state
 * runs dt / 2 ahead of a sample that lags the motion by sensor_delay_s
 * (pf_robust_params_t); the prediction removes the rest. The state's
 * attitude itself when the prediction time is not positive. */
pf_quat_t pf_robust_quat_out(const pf_robust_t *f);

/* pf_robust_quat_out with integer internals (pf_robust_fx.c): a rate or
 * prediction time outside the integer step's envelope runs
 * pf_robust_quat_out itself. */
pf_quat_t pf_robust_fx_quat_out(const pf_robust_t *f);

/* Earth-frame linear acceleration of the accelerometer sample acc at the
 * current attitude: R(q) acc less [0, 0, |g|], in acc's unit, with |g| the
 * reference magnitude (the first sample's |a|, then followed at rest); NaN
 * in every component before the reference is known. */
pf_vec3_t pf_robust_lin_acc(const pf_robust_t *f, pf_vec3_t acc);

#ifdef __cplusplus
}
#endif

#endif /* PF_ROBUST_H */
