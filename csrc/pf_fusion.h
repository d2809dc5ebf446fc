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

/* What the user tunes. */
typedef struct {
    float dt_s;            /* sample period in s; finite and > 0 */
    float alpha;           /* eq. (19) interpolation coefficient in [0, 1]; 0 = gyro only */
    float inclination_rad; /* reference dip I in [-pi/2, pi/2] (positive: field points
                              down, northern hemisphere); NaN = take it from the
                              first valid accelerometer + magnetometer sample */
} pf_fusion_params_t;

/* Defaults: 200 Hz, alpha 0.01, dip taken from the first sample (NAN is a
 * float constant in C99 <math.h>). */
#define PF_FUSION_PARAMS_DEFAULT { 0.005f, 0.01f, NAN }

/* The reference triad of eq. (11)-(12) in the earth frame, normalised. The
 * plane normal a_c x h_c is always [-1, 0, 0] (for cos I > 0), so only the
 * bisector d = a_c + h_c and the difference e = h_c - a_c are stored. */
typedef struct {
    float dy, dz; /* unit bisector [0, dy, dz] */
    float ey, ez; /* unit difference [0, ey, ez] */
} pf_fusion_ref_t;

#define PF_FUSION_FLAG_TILT 1u     /* attitude has been set from the accelerometer */
#define PF_FUSION_FLAG_HEADING 2u  /* attitude has been set from acc + mag */
#define PF_FUSION_FLAG_REF 4u      /* reference field known */

/* Filter state: caller-owned, may be placed statically. Every field is
 * written by pf_fusion_init. */
typedef struct {
    pf_quat_t q;         /* current attitude, body to earth, unit */
    float half_dt_s;     /* coefficient: dt / 2 */
    float alpha;         /* coefficient: eq. (19) */
    pf_fusion_ref_t ref; /* reference triad (valid when PF_FUSION_FLAG_REF) */
    uint32_t flags;      /* PF_FUSION_FLAG_* */
} pf_fusion_t;

/* ---- the filter -------------------------------------------------------- */

/* Checks params and initialises f: attitude identity, nothing seen yet.
 * Returns PF_OK, or PF_E_PARAM (dt_s not finite or <= 0, alpha not in
 * [0, 1], inclination infinite or outside [-pi/2, pi/2]); on error f is
 * still initialised, with the defaults, so it never holds garbage. */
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

/* The current attitude, body to earth, [w, x, y, z]. */
PF_INLINE pf_quat_t pf_fusion_quat(const pf_fusion_t *f)
{
    return f->q;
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
