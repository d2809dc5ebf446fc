/*
 * pf_paper.h - the paper's attitude solver as printed, eq. (7)-(19): gyro
 * integration, an accelerometer + magnetometer attitude from two rotations,
 * and interpolation fusion with a fixed coefficient alpha.
 *
 * Most users call it through pf_fusion.h (mode PF_FUSION_MODE_PAPER); this
 * header is the mode itself: its parameters, coefficients and state, its
 * float and integer updates, and the equations one by one.
 *
 * Frames (docs/design.md): quaternions are [w, x, y, z] and rotate body
 * vectors into the earth frame, x = east, y = magnetic north, z = up; an
 * accelerometer at rest reads +1 g along up; the reference field is
 * h_c = [0, cos I, -sin I] for the magnetic inclination (dip) I. Gyro in
 * rad/s; accelerometer and magnetometer in any unit (only their directions
 * are used).
 */
#ifndef PF_PAPER_H
#define PF_PAPER_H

#include <stddef.h>
#include <stdint.h>

#include "pf_attitude.h"
#include "pf_config.h"
#include "pf_math.h"
#include "pf_status.h"

#ifdef __cplusplus
extern "C" {
#endif

/* What the user tunes. */
typedef struct {
    float alpha;           /* eq. (19) interpolation coefficient in [0, 1]; 0 = gyro only */
    float inclination_rad; /* reference dip I in [-pi/2, pi/2) (positive: the field points
                              down, northern hemisphere); NaN = take it from the first
                              valid accelerometer + magnetometer sample */
} pf_paper_params_t;

/* alpha 0.01 ("generally close to zero"), dip from the first sample. */
#define PF_PAPER_PARAMS_DEFAULT { .alpha = 0.01f, .inclination_rad = NAN }

/* The reference triad of eq. (11)-(12) in the earth frame, normalised. The
 * plane normal a_c x h_c is always [-1, 0, 0] (for cos I > 0), so only the
 * bisector d = a_c + h_c and the difference e = h_c - a_c are stored. */
typedef struct {
    float dy, dz; /* unit bisector [0, dy, dz] */
    float ey, ez; /* unit difference [0, ey, ez] */
    float qw, qx; /* the same triad as a rotation [qw, qx, 0, 0] about earth x
                     of the canonical triad (-x, y, -z): eq. (18) then costs one
                     sparse quaternion product instead of two matrix rows */
} pf_paper_ref_t;

/* Derived once by pf_paper_init. */
typedef struct {
    float half_dt_s;   /* dt / 2 */
    float alpha;       /* eq. (19) */
    float alpha_ratio; /* alpha / (1 - alpha) for alpha 0 or in [1e-18, 0.5], else NaN */
} pf_paper_coef_t;

/* Changed by the updates. */
typedef struct {
    pf_quat_t q;        /* attitude, body to earth, unit */
    pf_paper_ref_t ref; /* reference triad (valid with PF_ATT_REF) */
    uint32_t flags;     /* PF_ATT_* */
} pf_paper_state_t;

/* The whole filter: caller-owned, may be placed statically; every field is
 * written by pf_paper_init. */
typedef struct {
    pf_paper_coef_t coef;
    pf_paper_state_t state;
} pf_paper_t;

/* Checks dt_s (finite, > 0) and p, initialises f: identity attitude, nothing
 * seen yet. Returns PF_OK, or PF_E_PARAM (dt_s, alpha or the inclination out
 * of range, or a dip of +-90 deg, where no heading exists); on error f is
 * initialised with dt 5 ms and PF_PAPER_PARAMS_DEFAULT, never garbage. */
pf_status_t pf_paper_init(pf_paper_t *f, float dt_s, const pf_paper_params_t *p);

/* One 9-axis step, eq. (7)-(19), in float. The first usable acc + mag sample
 * sets the attitude directly. Statuses as pf_fusion_update (pf_fusion.h). */
pf_status_t pf_paper_update(pf_paper_t *f, pf_vec3_t gyr_rad_s, pf_vec3_t acc, pf_vec3_t mag);

/* One 6-axis step in float: gyro integration, then eq. (19) towards the
 * accelerometer's tilt correction of the predicted attitude (yaw from the
 * gyro only). Statuses as pf_fusion_update_imu. */
pf_status_t pf_paper_update_imu(pf_paper_t *f, pf_vec3_t gyr_rad_s, pf_vec3_t acc);

/* n float steps over row-major arrays, as pf_fusion_update_batch: the
 * acc/mag attitudes of 16 samples are computed ahead (they do not depend on
 * the state), which a pipelined host core overlaps; bit-identical to the
 * per-sample calls. */
void pf_paper_update_batch(pf_paper_t *f, size_t n, const float *gyr_rad_s, const float *acc,
                           const float *mag, const uint8_t *mag_new, float *q_out,
                           int8_t *status_out);

/* One step (use_mag = 0: as pf_paper_update_imu, mag ignored) whose sample
 * period is dt_s instead of the init's, for logs with jitter or gaps: the
 * gyro increment of eq. (7) uses dt_s; alpha stays the per-sample weight of
 * eq. (19), as the paper defines it. Statuses as pf_paper_update /
 * pf_paper_update_imu, or PF_E_PARAM for dt_s not finite or <= 0 (nothing
 * changed). The init's dt gives the bits of pf_paper_update. */
pf_status_t pf_paper_update_dt(pf_paper_t *f, pf_vec3_t gyr_rad_s, pf_vec3_t acc, pf_vec3_t mag,
                               int use_mag, float dt_s);

/* pf_paper_update and pf_paper_update_imu with Q30 integer internals
 * (pf_paper_fx.c): same contract, statuses and state. The 9-axis step
 * needs the reference field (PF_ATT_REF): before it is known, call the
 * float step (pf_fusion.c does). A sample outside the integer envelope
 * (pf_paper_fx.c) runs the float step from the same state. */
pf_status_t pf_paper_fx_update(pf_paper_t *f, pf_vec3_t gyr_rad_s, pf_vec3_t acc, pf_vec3_t mag);
pf_status_t pf_paper_fx_update_imu(pf_paper_t *f, pf_vec3_t gyr_rad_s, pf_vec3_t acc);

/* pf_paper_update_dt with the integer steps (use_mag = 1 needs PF_ATT_REF,
 * as pf_paper_fx_update); a dt_s whose dt / 2 is outside the integer
 * envelope runs the float gyro step for that sample. */
pf_status_t pf_paper_fx_update_dt(pf_paper_t *f, pf_vec3_t gyr_rad_s, pf_vec3_t acc,
                                  pf_vec3_t mag, int use_mag, float dt_s);

/* Sets the attitude (normalised) and marks it initialised; PF_E_PARAM for a
 * zero or non-finite q (ignored). */
pf_status_t pf_paper_set_quat(pf_paper_t *f, pf_quat_t q);

/* ---- the equations one by one (pure, for tests and benchmarks) --------- */

/* eq. (7)-(8): q (x) r with r = [sqrt(1 - |h|^2), h], h = gyr * dt / 2. The
 * radicand is clamped at 0; when it would be negative (|w| dt > 2, bad data)
 * r is [0, h / |h|], still a unit quaternion. Returns the product, unit up to
 * float rounding (not renormalised: the callers do that). */
pf_quat_t pf_paper_gyro_step(pf_quat_t q, pf_vec3_t gyr_rad_s, float half_dt_s);

/* The reference triad for dip I given as sin I and cos I (cos I > 0). */
pf_paper_ref_t pf_paper_ref_from_dip(float sin_i, float cos_i);

/* eq. (9)-(18): the attitude taking the measured plane normal and bisector
 * onto the reference ones, computed as the rotation between the orthonormal
 * triads (normal, bisector, difference) and converted to a quaternion with
 * Shepperd's method; equal to q2 (x) q1 of eq. (18) without trigonometry.
 * Writes a unit quaternion to *q_out and returns PF_OK, or returns PF_E_ACC /
 * PF_E_MAG (not finite or zero) or PF_E_MAG_PARALLEL (acc and mag within
 * 0.57 deg of (anti)parallel) and leaves *q_out unchanged. */
pf_status_t pf_paper_accmag(pf_vec3_t acc, pf_vec3_t mag, const pf_paper_ref_t *ref,
                            pf_quat_t *q_out);

/* eq. (19): normalise(alpha q_am + (1 - alpha) q_gyr), q_am negated first
 * when it lies in the other hemisphere (q and -q are the same rotation). */
pf_quat_t pf_paper_interp(pf_quat_t q_gyr, pf_quat_t q_am, float alpha);

#ifdef __cplusplus
}
#endif

#endif /* PF_PAPER_H */
