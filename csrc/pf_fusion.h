/*
 * pf_fusion.h - the attitude filter's public API: one filter type, two modes.
 *
 *   PF_FUSION_MODE_ROBUST (the default, pf_robust.h): the paper's structure
 *     with inclination and heading corrected separately with time constants
 *     in seconds, disturbance rejection and gyro bias estimation;
 *   PF_FUSION_MODE_PAPER (pf_paper.h): the paper's method as printed,
 *     eq. (7)-(19), with its fixed interpolation coefficient alpha.
 *
 * With PF_FIXED (pf_config.h) the updates run with integer internals behind
 * the same API. Frames (docs/design.md): quaternions are [w, x, y, z] and
 * rotate body vectors into the earth frame, x = east, y = magnetic north,
 * z = up; an accelerometer at rest reads +1 g along up. Units: gyro in rad/s;
 * accelerometer and magnetometer in any unit (only their directions are
 * used); the sample period in seconds.
 *
 * Usage (firmware):
 *     static pf_fusion_t filt;
 *     pf_fusion_params_t p = PF_FUSION_PARAMS_DEFAULT;   (robust mode, 200 Hz)
 *     p.dt_s = 0.005f;
 *     if (pf_fusion_init(&filt, &p) != PF_OK) { ... }
 *     every sample:  pf_fusion_update(&filt, gyr, acc, mag);   (9 axes)
 *     or, with no new magnetometer sample: pf_fusion_update_imu(&filt, gyr, acc);
 *     q = pf_fusion_quat(&filt);
 * For the paper's method: p.mode = PF_FUSION_MODE_PAPER; p.paper.alpha = 0.01f.
 */
#ifndef PF_FUSION_H
#define PF_FUSION_H

#include <stddef.h>
#include <stdint.h>

#include "pf_config.h"
#include "pf_math.h"
#include "pf_status.h"
#if PF_FUSION_PAPER
#include "pf_paper.h"
#endif
#if PF_FUSION_ROBUST
#include "pf_robust.h"
#endif

#ifdef __cplusplus
extern "C" {
#endif

/* Filter modes (pf_fusion_params_t.mode). */
#define PF_FUSION_MODE_PAPER 0u  /* the paper's method as printed, eq. (7)-(19) */
#define PF_FUSION_MODE_ROBUST 1u /* separate inclination and heading corrections with
                                    time constants, disturbance rejection and gyro
                                    bias estimation (pf_robust.h) */

/* The state flags (pf_fusion_flags): the attitude's and the robust mode's. */
#define PF_FUSION_FLAG_TILT 1u      /* attitude has been set from the accelerometer */
#define PF_FUSION_FLAG_HEADING 2u   /* attitude has been set from acc + mag */
#define PF_FUSION_FLAG_REF 4u       /* reference field known */
#define PF_FUSION_FLAG_REST 8u      /* robust: the body is at rest (bias being learned) */
#define PF_FUSION_FLAG_ACC_DIST 16u /* robust: last accelerometer sample set aside */
#define PF_FUSION_FLAG_MAG_DIST 32u /* robust: magnetic disturbance detected (also a
                                       magnetometer stuck at one value while the body
                                       turns) */
#define PF_FUSION_FLAG_GYR_SAT 256u /* robust: a gyro axis of the last sample was at its
                                       rail (gyr_range_rad_s); the step still ran, no bias
                                       is learned meanwhile */
#define PF_FUSION_FLAG_NO_BIAS 1024u /* robust: bias learning turned off at init (dt too
                                        long for it, PF_E_SLOW) */

/* What the user tunes: the sample period, the mode, and each mode's own
 * parameters (pf_paper_params_t, pf_robust_params_t). */
typedef struct {
    float dt_s;    /* sample period in s; finite and > 0 */
    uint32_t mode; /* PF_FUSION_MODE_ROBUST or PF_FUSION_MODE_PAPER */
#if PF_FUSION_PAPER
    pf_paper_params_t paper;
#endif
#if PF_FUSION_ROBUST
    pf_robust_params_t robust;
#endif
} pf_fusion_params_t;

/* 200 Hz, the robust mode (or the paper mode when the robust one is not
 * compiled in), each mode's own defaults. */
#if PF_FUSION_PAPER && PF_FUSION_ROBUST
#define PF_FUSION_PARAMS_DEFAULT                                                 \
    { .dt_s = 0.005f, .mode = PF_FUSION_MODE_ROBUST, .paper = PF_PAPER_PARAMS_DEFAULT, \
      .robust = PF_ROBUST_PARAMS_DEFAULT }
#elif PF_FUSION_ROBUST
#define PF_FUSION_PARAMS_DEFAULT                                                 \
    { .dt_s = 0.005f, .mode = PF_FUSION_MODE_ROBUST, .robust = PF_ROBUST_PARAMS_DEFAULT }
#else
#define PF_FUSION_PARAMS_DEFAULT                                                 \
    { .dt_s = 0.005f, .mode = PF_FUSION_MODE_PAPER, .paper = PF_PAPER_PARAMS_DEFAULT }
#endif

/* The state of the modes compiled in; only the selected one is in use. */
typedef union {
#if PF_FUSION_PAPER
    pf_paper_t paper;
#endif
#if PF_FUSION_ROBUST
    pf_robust_t robust;
#endif
} pf_fusion_modes_t;

/* The filter: caller-owned, may be placed statically; written by
 * pf_fusion_init. */
typedef struct {
    uint32_t mode;       /* PF_FUSION_MODE_* */
    pf_fusion_modes_t m; /* the selected mode's coefficients and state */
} pf_fusion_t;

/* Checks params and initialises f: attitude identity, nothing seen yet.
 * Returns PF_OK, or PF_E_PARAM (dt_s not finite or <= 0, mode unknown or not
 * compiled in, or a parameter of the mode out of range: see pf_paper_init,
 * pf_robust_init); on error f is still initialised, with defaults, so it
 * never holds garbage. The robust mode returns PF_E_SLOW when dt is too long
 * for its bias learning: f is then initialised as asked, with bias learning
 * off (PF_FUSION_FLAG_NO_BIAS), and may be used. */
pf_status_t pf_fusion_init(pf_fusion_t *f, const pf_fusion_params_t *params);

/* One 9-axis step. The first usable acc + mag sample sets the attitude
 * directly. Returns
 *   PF_OK             full step;
 *   PF_E_GYR          gyro not finite: attitude held (acc/mag not used);
 *   PF_E_ACC          acc not finite or zero: gyro-only step;
 *   PF_E_MAG          mag not finite or zero: as pf_fusion_update_imu;
 *   PF_E_MAG_PARALLEL acc and mag (anti)parallel, the field has no
 *                     horizontal part: as pf_fusion_update_imu.
 * The attitude stays a finite unit quaternion whatever the inputs. */
pf_status_t pf_fusion_update(pf_fusion_t *f, pf_vec3_t gyr_rad_s, pf_vec3_t acc, pf_vec3_t mag);

/* One 6-axis step, for a sample with no (new) magnetometer reading: yaw
 * comes from the gyro only (in the robust mode the last heading correction
 * is kept for up to 0.2 s). The first usable accelerometer sample sets roll
 * and pitch directly (yaw 0). Returns PF_OK, PF_E_GYR (attitude held) or
 * PF_E_ACC (gyro-only step). */
pf_status_t pf_fusion_update_imu(pf_fusion_t *f, pf_vec3_t gyr_rad_s, pf_vec3_t acc);

/* pf_fusion_update and pf_fusion_update_imu for a sample whose period is
 * dt_s instead of the init's, for logs with jitter or gaps (as imufusion
 * takes a period per sample). The gyro integration uses dt_s in both modes;
 * the paper mode's alpha stays a per-sample weight, the robust mode's
 * corrections are rates and its supervisor counts samples at the init's dt
 * (pf_robust_update_dt): give init the nominal period. Statuses as
 * pf_fusion_update / pf_fusion_update_imu, or PF_E_PARAM for dt_s not
 * finite or <= 0 (nothing changed). The init's dt gives the same bits as
 * pf_fusion_update / pf_fusion_update_imu. */
pf_status_t pf_fusion_update_dt(pf_fusion_t *f, pf_vec3_t gyr_rad_s, pf_vec3_t acc, pf_vec3_t mag,
                                float dt_s);
pf_status_t pf_fusion_update_imu_dt(pf_fusion_t *f, pf_vec3_t gyr_rad_s, pf_vec3_t acc,
                                    float dt_s);

/* n steps over row-major arrays: gyr_rad_s, acc and mag are n x 3 floats,
 * q_out n x 4 ([w, x, y, z] after each step), status_out n statuses. mag may
 * be NULL (6-axis steps throughout); mag_new, when not NULL, holds n flags:
 * 0 runs a 6-axis step for that row (no new magnetometer sample). The
 * result is bit-identical to calling pf_fusion_update / _update_imu per
 * sample. n and the row offsets are size_t: every row of arrays of any size
 * the host can address is processed (q_out's 16 n bytes fit the address
 * space, so no offset 4 k wraps, on a 32-bit target as on a 64-bit one). */
void pf_fusion_update_batch(pf_fusion_t *f, size_t n, const float *gyr_rad_s, const float *acc,
                            const float *mag, const uint8_t *mag_new, float *q_out,
                            int8_t *status_out);

/* pf_fusion_update_batch with a period per row: dt_s holds n periods in s
 * (pf_fusion_update_dt; a row with dt_s not finite or <= 0 gets PF_E_PARAM
 * and changes nothing). Bit-identical to the per-sample calls, and to
 * pf_fusion_update_batch when every dt_s is the init's. */
void pf_fusion_update_batch_dt(pf_fusion_t *f, size_t n, const float *gyr_rad_s,
                               const float *acc, const float *mag, const uint8_t *mag_new,
                               const float *dt_s, float *q_out, int8_t *status_out);

/* pf_fusion_update_batch with the per-sample outputs a user acts on, each
 * optional (NULL: not written): flags_out n words (PF_FUSION_FLAG_*: REST,
 * ACC_DIST, MAG_DIST, GYR_SAT), bias_out n x 3 (pf_fusion_bias after the
 * step), lin_acc_out n x 3 (pf_fusion_lin_acc of the row's accelerometer
 * sample after the step); dt_s, when not NULL, n periods as
 * pf_fusion_update_batch_dt's. Bit-identical to the per-sample calls; n and
 * the offsets size_t, as pf_fusion_update_batch's. */
void pf_fusion_update_batch_ex(pf_fusion_t *f, size_t n, const float *gyr_rad_s,
                               const float *acc, const float *mag, const uint8_t *mag_new,
                               const float *dt_s, float *q_out, int8_t *status_out,
                               uint32_t *flags_out, float *bias_out, float *lin_acc_out);

/* Earth-frame linear acceleration of the accelerometer sample acc at the
 * current attitude: R(q) acc less gravity, [0, 0, |g|], in acc's unit. |g|
 * is the robust mode's reference magnitude (the first sample's |a|, then
 * followed at rest); in the paper mode, and before the reference is known,
 * every component is NaN. */
pf_vec3_t pf_fusion_lin_acc(const pf_fusion_t *f, pf_vec3_t acc);

/* The filter state's attitude, body to earth, [w, x, y, z]. */
PF_INLINE pf_quat_t pf_fusion_quat_state(const pf_fusion_t *f)
{
#if PF_FUSION_PAPER && PF_FUSION_ROBUST
    return (f->mode == PF_FUSION_MODE_ROBUST) ? f->m.robust.state.q : f->m.paper.state.q;
#elif PF_FUSION_ROBUST
    return f->m.robust.state.q;
#else
    return f->m.paper.state.q;
#endif
}

/* The current attitude, body to earth, [w, x, y, z]: the state's, in the
 * robust mode predicted ahead by the gyro's delay (sensor_delay_s,
 * pf_robust_quat_out); what every output of the filter reports. */
PF_INLINE pf_quat_t pf_fusion_quat(const pf_fusion_t *f)
{
#if PF_FUSION_ROBUST
#if PF_FUSION_PAPER
    if (f->mode != PF_FUSION_MODE_ROBUST) {
        return f->m.paper.state.q;
    }
#endif
#if PF_FIXED
    return pf_robust_fx_quat_out(&f->m.robust);
#else
    return pf_robust_quat_out(&f->m.robust);
#endif
#else
    return f->m.paper.state.q;
#endif
}

/* PF_FUSION_FLAG_* of the current state. */
PF_INLINE uint32_t pf_fusion_flags(const pf_fusion_t *f)
{
#if PF_FUSION_PAPER && PF_FUSION_ROBUST
    return (f->mode == PF_FUSION_MODE_ROBUST) ? f->m.robust.state.flags : f->m.paper.state.flags;
#elif PF_FUSION_ROBUST
    return f->m.robust.state.flags;
#else
    return f->m.paper.state.flags;
#endif
}

/* Robust mode: the gyro bias estimate in rad/s (body frame), subtracted
 * from every gyro sample; zero in the paper mode. */
PF_INLINE pf_vec3_t pf_fusion_bias(const pf_fusion_t *f)
{
#if PF_FUSION_ROBUST
    if (f->mode == PF_FUSION_MODE_ROBUST) {
        return f->m.robust.state.bias;
    }
#endif
    (void)f;
    return pf_vec3(0.0f, 0.0f, 0.0f);
}

/* Sets the attitude (normalised; a zero or non-finite q is ignored and
 * PF_E_PARAM returned) and marks it as initialised. */
pf_status_t pf_fusion_set_quat(pf_fusion_t *f, pf_quat_t q);

#ifdef __cplusplus
}
#endif

#endif /* PF_FUSION_H */
