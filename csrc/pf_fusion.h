/*
 * pf_fusion.h - the paper's attitude solver: gyro integration, an
 * accelerometer + magnetometer attitude from two rotations, and
 * interpolation fusion (../shared/paper, eq. (7)-(19)).
 *
 * Frames and order (NOTES.md): quaternions are [w, x, y, z] and rotate body
 * vectors into the earth frame. The earth frame is x = east, y = magnetic
 * north, z = up; an accelerometer at rest reads +1 g along up; the reference
 * field is h_c = [0, cos I, -sin I] for the magnetic inclination (dip) I.
 *
 * Units: gyro in rad/s; accelerometer and magnetometer in any unit (only
 * their directions are used); the sample period in seconds.
 *
 * Usage (firmware):
 *     static pf_fusion_t filt;
 *     pf_fusion_params_t p = PF_FUSION_PARAMS_DEFAULT;
 *     p.dt_s = 0.005f;
 *     p.mode = PF_FUSION_MODE_ROBUST;   (optional: the robust mode, pf_robust.c;
 *                                        the default stays the paper's method)
 *     if (pf_fusion_init(&filt, &p) != PF_OK) { ... }
 *     every sample:  pf_fusion_update(&filt, gyr, acc, mag);   (9 axes)
 *     or, with no new magnetometer sample: pf_fusion_update_imu(&filt, gyr, acc);
 *     q = pf_fusion_quat(&filt);
 */
#ifndef PF_FUSION_H
#define PF_FUSION_H

#include <stdint.h>

#include "pf_config.h"
#include "pf_math.h"
#include "pf_status.h"

#ifdef __cplusplus
extern "C" {
#endif

/* Filter modes (pf_fusion_params_t.mode). */
#define PF_FUSION_MODE_PAPER 0u  /* the paper's method as printed, eq. (7)-(19) */
#define PF_FUSION_MODE_ROBUST 1u /* separate inclination and heading corrections with
                                    time constants, disturbance rejection and gyro
                                    bias estimation (pf_robust.c) */

/* What the user tunes. The fields after `mode` are used by the robust mode
 * only (the paper mode ignores them, and uses alpha and inclination_rad).
 * Thresholds on the accelerometer and magnetometer are relative, so the
 * sensors may be in any unit. */
typedef struct {
    float dt_s;            /* sample period in s; finite and > 0 */
    float alpha;           /* eq. (19) interpolation coefficient in [0, 1]; 0 = gyro only */
    float inclination_rad; /* reference dip I in [-pi/2, pi/2] (positive: field points
                              down, northern hemisphere); NaN = take it from the
                              first valid accelerometer + magnetometer sample */
    uint32_t mode;         /* PF_FUSION_MODE_PAPER or PF_FUSION_MODE_ROBUST */

    /* ---- robust mode (every time in s, > 0 unless stated) ---- */
    float tau_acc_s;        /* inclination correction time constant (3 s): the double
                               pole of the accelerometer loop, which low-passes the
                               earth-frame acceleration twice before correcting */
    float tau_mag_s;        /* heading correction time constant (7 s), about earth z only;
                               6-axis steps keep the last 9-axis step's correction for up
                               to 0.2 s, so it holds for a magnetometer slower than the
                               IMU (5 Hz and up) */
    float acc_reject;       /* |a| deviating from its first value by more than this
                               fraction (1.0: beyond 2 g) suspends the inclination
                               correction; 0 = never */
    float acc_reject_max_s; /* longest suspension before the correction resumes anyway (2 s) */
    float mag_reject;       /* horizontal and vertical field components deviating from
                               their reference by more than this fraction of the field
                               (0.12) suspend the heading correction; 0 = never */
    float mag_reject_max_s; /* longest full suspension; then the gain is halved (60 s) */
    float mag_new_s;        /* a new field that stays consistent while the body turns
                               for this long replaces the reference (20 s) */
    float rest_gyr_rad_s;   /* rest: bias-corrected rate below this (2 deg/s) ... */
    float rest_acc;         /* ... and accelerometer steady within this fraction (0.05) ... */
    float rest_min_s;       /* ... for this long (1.5 s) */
    float tau_bias_rest_s;  /* gyro bias learning time constant at rest (2 s); 0 = off */
    float tau_bias_motion_s;/* time constant of the bias integrator in motion (30 s); 0 = off */
    float bias_clip_rad_s;  /* |bias| limit per axis, >= 0 (5 deg/s) */

    /* ---- both modes ---- */
    float gyr_range_rad_s;  /* the gyro's full scale, finite and > 0 (2000 deg/s, the
                               MPU6050's widest range): an axis within 3 % of it (the
                               data sheet's sensitivity tolerance, so also after a
                               gain calibration) is taken as at its rail and sets
                               PF_FUSION_FLAG_GYR_SAT; set it to the range the gyro is
                               configured for */
} pf_fusion_params_t;

/* Defaults: 200 Hz, the paper's mode with alpha 0.01 and the dip taken from
 * the first sample (NAN is a float constant in C99 <math.h>); the robust
 * mode's defaults, chosen on the development recordings and simulated
 * scenarios, for when mode is set to PF_FUSION_MODE_ROBUST. */
#define PF_FUSION_PARAMS_DEFAULT                                                          \
    { 0.005f, 0.01f, NAN, PF_FUSION_MODE_PAPER, 3.0f, 7.0f, 1.0f, 2.0f, 0.12f, 60.0f,      \
      20.0f, 0.0349066f, 0.05f, 1.5f, 2.0f, 30.0f, 0.0872665f, 34.906586f }

/* The reference triad of eq. (11)-(12) in the earth frame, normalised. The
 * plane normal a_c x h_c is always [-1, 0, 0] (for cos I > 0), so only the
 * bisector d = a_c + h_c and the difference e = h_c - a_c are stored. */
typedef struct {
    float dy, dz; /* unit bisector [0, dy, dz] */
    float ey, ez; /* unit difference [0, ey, ez] */
    float qw, qx; /* the same triad as a rotation [qw, qx, 0, 0] about earth x
                     of the canonical triad (-x, y, -z): eq. (18) then costs one
                     sparse quaternion product instead of two matrix rows */
} pf_fusion_ref_t;

#define PF_FUSION_FLAG_TILT 1u     /* attitude has been set from the accelerometer */
#define PF_FUSION_FLAG_HEADING 2u  /* attitude has been set from acc + mag */
#define PF_FUSION_FLAG_REF 4u      /* reference field known */
#define PF_FUSION_FLAG_REST 8u     /* robust: the body is at rest (bias being learned) */
#define PF_FUSION_FLAG_ACC_DIST 16u /* robust: last accelerometer sample set aside */
#define PF_FUSION_FLAG_MAG_DIST 32u /* robust: magnetic disturbance detected */
#define PF_FUSION_FLAG_GREF 64u    /* robust: reference |a| known */
#define PF_FUSION_FLAG_MAG_DUE 128u /* robust: the field supervisor's tick is due (it runs on
                                      the next sample with a usable field) */
#define PF_FUSION_FLAG_GYR_SAT 256u /* both modes: a gyro axis of the last sample was at its
                                      rail (gyr_range_rad_s). A flag, not a status: the step
                                      still runs (the rail value is the best rate there is)
                                      and the status keeps telling about acc and mag; the
                                      robust mode learns no bias until a supervisor tick has
                                      seen no saturated sample */
#define PF_FUSION_FLAG_SAT_SEEN 512u /* robust, internal: a saturated sample since the last
                                       bias tick */
#define PF_FUSION_FLAG_NO_BIAS 1024u /* robust: bias learning turned off at init because dt is
                                       too long for its time scales (PF_E_SLOW) */

/* Robust mode: the slow supervisor (magnetic disturbance state machine,
 * field reference, rest detection, gyro bias) runs on every
 * PF_ROBUST_SLOW-th sample; its time scales are 0.5 s and more, so 8 samples
 * (40 ms at 200 Hz) lose nothing and save most of its cost on the others.
 * A power of two from 1 to 64. */
#ifndef PF_ROBUST_SLOW
#define PF_ROBUST_SLOW 8u
#endif

/* Robust mode: coefficients derived by pf_fusion_init from the params.
 * "Per tick" coefficients belong to the slow supervisor (field reference,
 * rest detection, bias), which runs every PF_ROBUST_SLOW-th sample. */
typedef struct {
    float b_lp;          /* earth-frame acceleration low-pass, per sample */
    float k_acc;         /* inclination feedback gain, 1/s */
    float k_mag;         /* heading feedback gain, 1/s */
    float k_ref;         /* field reference tracking, per tick */
    float k_rest;        /* bias learning at rest, per tick */
    float k_bias;        /* bias integrator in motion, per tick (s) */
    float acc_th;        /* acc_reject */
    float mag_th;        /* mag_reject */
    float rest_gyr2;     /* rest_gyr_rad_s^2 */
    float rest_acc;      /* rest_acc */
    uint32_t bias_clip;  /* bit pattern of bias_clip_rad_s (compared as an integer) */
    uint32_t n_acc_max;  /* acc_reject_max_s in samples (at most 65535) */
    uint32_t n_mag_max;  /* mag_reject_max_s in ticks (at most 65535) */
    uint32_t n_mag_new;  /* mag_new_s in ticks (at most 65535) */
    uint16_t n_mag_ok;   /* ticks of undisturbed field before it is trusted again */
    uint16_t n_head_hold; /* 6-axis samples that keep the last heading correction
                             (0.2 s, at most 255) */
    uint32_t n_rest;     /* rest_min_s in ticks (at most 65535) */
    uint16_t n_mag_stuck; /* ticks of an unchanging field while turning that make it a
                             stuck magnetometer (2 s) */
} pf_robust_coef_t;

/* Robust mode: state changed by the updates. */
typedef struct {
    pf_vec3_t bias;     /* gyro bias estimate, rad/s, body frame */
    pf_vec3_t corr;     /* correction rate for the next step, rad/s, body frame */
    float lp1x, lp1y;   /* earth-frame horizontal acceleration, first low-pass */
    float lp2x, lp2y;   /* second low-pass: what the inclination loop corrects */
    float g2;           /* |a|^2 of the first sample (the reference magnitude) */
    float k_acc_g;      /* k_acc / |g| */
    float acc_hi;       /* (1 + acc_reject)^2 g2: larger |a|^2 is set aside */
    float acc_lo;       /* (1 - acc_reject)^2 g2: smaller |a|^2 is set aside */
    float k_head;       /* heading gain in use (k_mag, 0 or k_mag / 2), 1/s */
    float h_ref, v_ref; /* field reference: horizontal magnitude, vertical component */
    float h_new, v_new; /* candidate for a new reference */
    float n2a_tick;     /* |a|^2 at the last supervisor tick */
    float head_rate;    /* last heading correction rate about earth z, rad/s */
    pf_vec3_t mag_last; /* field at the last supervisor tick (stuck-sensor test) */
    uint16_t n_acc_rej; /* accelerometer samples set aside, less those accepted since */
    uint16_t n_mag_ok;  /* consecutive undisturbed ticks (saturating) */
    uint16_t n_mag_new; /* ticks the candidate field has held while turning (saturating) */
    uint16_t n_mag_rej; /* ticks of suspended heading correction (budget) */
    uint16_t n_rest;    /* consecutive rest-like ticks (saturating) */
    uint16_t n_mag_stuck; /* consecutive ticks with a bit-identical field while turning */
    uint8_t tick;       /* sample counter, modulo PF_ROBUST_SLOW */
    uint8_t n_head_hold; /* 6-axis samples left that apply head_rate */
} pf_robust_state_t;

/* Filter state: caller-owned, may be placed statically. Every field is
 * written by pf_fusion_init. */
typedef struct {
    pf_quat_t q;         /* current attitude, body to earth, unit */
    float half_dt_s;     /* coefficient: dt / 2 */
    float alpha;         /* coefficient: eq. (19) */
    float alpha_ratio;   /* coefficient: alpha / (1 - alpha) for alpha 0 or in
                            [1e-18, 0.5], else NaN */
    pf_fusion_ref_t ref; /* reference triad (valid when PF_FUSION_FLAG_REF) */
    uint32_t flags;      /* PF_FUSION_FLAG_* */
    uint32_t mode;       /* PF_FUSION_MODE_* */
    uint32_t gyr_sat;    /* bits of 0.97 gyr_range_rad_s: |rate| bits at or above it are
                            at the rail (an integer compare) */
    pf_robust_coef_t rc; /* robust mode coefficients */
    pf_robust_state_t rs; /* robust mode state */
} pf_fusion_t;

/* ---- the filter -------------------------------------------------------- */

/* Checks params and initialises f: attitude identity, nothing seen yet.
 * Returns PF_OK, or PF_E_PARAM (dt_s not finite or <= 0, alpha not in
 * [0, 1], inclination infinite or outside [-pi/2, pi/2], mode unknown, or
 * in the robust mode a time constant not finite and > 0 where required, a
 * threshold negative or not finite); on error f is still initialised, with
 * the defaults, so it never holds garbage.
 *
 * In the robust mode (pf_robust.c) the update functions below keep their
 * contracts (statuses, finite unit attitude, first usable sample sets the
 * attitude) but the correction is the robust one; alpha and
 * inclination_rad are not used. */
pf_status_t pf_fusion_init(pf_fusion_t *f, const pf_fusion_params_t *params);

/* One 9-axis step: eq. (7)-(8) with gyr_rad_s, then eq. (9)-(18) from acc
 * and mag, then eq. (19). The first usable acc + mag sample sets the attitude
 * directly. Returns
 *   PF_OK             full step;
 *   PF_E_GYR          gyro not finite: attitude held (acc/mag not used);
 *   PF_E_ACC          acc not finite or zero: gyro-only step;
 *   PF_E_MAG          mag not finite or zero: as pf_fusion_update_imu;
 *   PF_E_MAG_PARALLEL acc and mag within 0.57 deg of (anti)parallel: as
 *                     pf_fusion_update_imu.
 * The attitude stays a finite unit quaternion whatever the inputs. */
pf_status_t pf_fusion_update(pf_fusion_t *f, pf_vec3_t gyr_rad_s, pf_vec3_t acc, pf_vec3_t mag);

/* One 6-axis step, for a sample with no (new) magnetometer reading: gyro
 * integration, then eq. (19) towards the attitude that the accelerometer's
 * tilt correction gives (the smallest earth-frame rotation taking the
 * measured up direction onto z), so yaw comes from the gyro only. The first
 * usable accelerometer sample sets roll and pitch directly (yaw 0).
 * Returns PF_OK, PF_E_GYR (attitude held) or PF_E_ACC (gyro-only step). */
pf_status_t pf_fusion_update_imu(pf_fusion_t *f, pf_vec3_t gyr_rad_s, pf_vec3_t acc);

/* n steps over row-major arrays: gyr_rad_s, acc and mag are n x 3 floats,
 * q_out n x 4 ([w, x, y, z] after each step), status_out n statuses. mag may
 * be NULL (6-axis steps throughout); mag_new, when not NULL, holds n flags:
 * 0 runs a 6-axis step for that row (no new magnetometer sample). The
 * result is bit-identical to calling pf_fusion_update / _update_imu per
 * sample; the paper mode computes the acc/mag attitudes of 16 samples ahead,
 * which lets a pipelined host core overlap them. */
void pf_fusion_update_batch(pf_fusion_t *f, uint32_t n, const float *gyr_rad_s, const float *acc,
                            const float *mag, const uint8_t *mag_new, float *q_out,
                            int8_t *status_out);

/* pf_fusion_update_batch with the per-sample outputs a user acts on, each
 * optional (NULL: not written): flags_out n words (PF_FUSION_FLAG_*: REST,
 * ACC_DIST, MAG_DIST, GYR_SAT), bias_out n x 3 (pf_fusion_bias after the
 * step), lin_acc_out n x 3 (pf_fusion_lin_acc of the row's accelerometer
 * sample after the step). Bit-identical to the per-sample calls. */
void pf_fusion_update_batch_ex(pf_fusion_t *f, uint32_t n, const float *gyr_rad_s,
                               const float *acc, const float *mag, const uint8_t *mag_new,
                               float *q_out, int8_t *status_out, uint32_t *flags_out,
                               float *bias_out, float *lin_acc_out);

/* Earth-frame linear acceleration of the accelerometer sample acc at the
 * current attitude: R(q) acc less gravity, [0, 0, |g|], in acc's unit. |g|
 * is the robust mode's reference magnitude (the first sample's |a|, then
 * followed at rest); in the paper mode, and before the reference is known,
 * every component is NaN. */
pf_vec3_t pf_fusion_lin_acc(const pf_fusion_t *f, pf_vec3_t acc);

/* The current attitude, body to earth, [w, x, y, z]. */
PF_INLINE pf_quat_t pf_fusion_quat(const pf_fusion_t *f)
{
    return f->q;
}

/* Robust mode: the gyro bias estimate in rad/s (body frame), subtracted
 * from every gyro sample; zero in the paper mode. */
PF_INLINE pf_vec3_t pf_fusion_bias(const pf_fusion_t *f)
{
    return f->rs.bias;
}

/* Sets the attitude (normalised; a zero or non-finite q is ignored and
 * PF_E_PARAM returned) and marks it as initialised. */
pf_status_t pf_fusion_set_quat(pf_fusion_t *f, pf_quat_t q);

/* ---- the equations, one by one (pure, for tests and benchmarks) -------- */

/* eq. (7)-(8): q (x) r with r = [sqrt(1 - |h|^2), h], h = gyr * dt / 2.
 * The radicand is clamped at 0; when it would be negative (|w| dt > 2, bad
 * data) r is [0, h / |h|], still a unit quaternion. Returns the product,
 * unit up to float rounding (not renormalised: the callers do that). */
pf_quat_t pf_fusion_gyro_step(pf_quat_t q, pf_vec3_t gyr_rad_s, float half_dt_s);

/* The reference triad for dip I given as sin I and cos I (cos I > 0). */
pf_fusion_ref_t pf_fusion_ref_from_dip(float sin_i, float cos_i);

/* eq. (9)-(18): the attitude taking the measured plane normal and bisector
 * onto the reference ones, computed as the rotation between the orthonormal
 * triads (normal, bisector, difference) and converted to a quaternion with
 * Shepperd's method; equal to q2 (x) q1 of eq. (18) without trigonometry.
 * Writes a unit quaternion to *q_out and returns PF_OK, or returns PF_E_ACC /
 * PF_E_MAG (not finite or zero) or PF_E_MAG_PARALLEL and leaves *q_out
 * unchanged. */
pf_status_t pf_fusion_accmag(pf_vec3_t acc, pf_vec3_t mag, const pf_fusion_ref_t *ref,
                             pf_quat_t *q_out);

/* Tilt-only attitude: the smallest rotation taking the body up direction
 * measured by acc onto earth z. Same statuses as pf_fusion_accmag for acc. */
pf_status_t pf_fusion_acc_tilt(pf_vec3_t acc, pf_quat_t *q_out);

/* eq. (19): normalise(alpha q_am + (1 - alpha) q_gyr), q_am negated first
 * when it lies in the other hemisphere (q and -q are the same rotation). */
pf_quat_t pf_fusion_interp(pf_quat_t q_gyr, pf_quat_t q_am, float alpha);

#ifdef __cplusplus
}
#endif

#endif /* PF_FUSION_H */
