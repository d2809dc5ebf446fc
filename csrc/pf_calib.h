/*
 * pf_calib.h - sensor calibration estimated on the device, in fixed memory:
 * gyro bias (the paper's eq. (1)-(2)), the paper's per-axis offset and
 * scale fit for an accelerometer or magnetometer (eq. (3)-(6)), and, beyond
 * the paper, a full ellipsoid fit (offset + symmetric 3x3 soft-iron matrix).
 *
 * Nothing here keeps the samples. Each estimator streams: an accumulator of
 * sufficient statistics is updated per sample (`add`), and `solve` computes
 * the parameters and quality metrics from it at any time (the accumulator is
 * not changed by solve, so accumulation may go on).
 *
 * Gyro bias: exact int64 sums of raw int16 counts and of their squares; the
 * mean is the bias (eq. (1) as a mean of N samples, docs/design.md), the spread
 * tells a device at rest from one that moves.
 *
 * Field fits: the residual of the paper's objective, u = |c|^2 - G^2, is a
 * quadratic polynomial in the sample for both models, so U = sum u^2 is a
 * quartic and every normal matrix, U itself and its exact Gauss-Newton
 * system follow from the 35 sums of the monomials x^i y^j z^k, i+j+k <= 4.
 * The sums are taken about a fixed prior centre and radius (params) so they
 * are O(1) and float32 keeps its digits (raw counts would give a normal
 * matrix whose condition is beyond float32's; docs/sensors.md).
 * Solve: a linear least-squares fit of the quadric with the normalisation
 * trace = 1, then Gauss-Newton steps on the exact objective U of eq. (6).
 *
 * Usage (firmware, magnetometer):
 *     static pf_calib_fit_t acc;
 *     pf_calib_fit_params_t p = PF_CALIB_FIT_PARAMS_DEFAULT;
 *     p.reject = -4096.0f;                   (HMC5883L overflow marker)
 *     pf_calib_fit_init(&acc, &p);
 *     every sample:  pf_calib_fit_add(&acc, mx, my, mz);
 *     pf_calib_solve_params_t sp = PF_CALIB_SOLVE_PARAMS_DEFAULT;
 *     pf_calib_sphere_t cal;
 *     if (pf_calib_sphere_solve(&acc, &sp, &cal) == PF_OK) { ... }
 *     then per sample: c = pf_calib_sphere_apply(&cal, m);
 *
 * Memory: the accumulators are the structs below; a solve uses only stack
 * (its size and the Cortex-M3 cost of every call are in
 * bench/results/cortex_m3.md).
 */
#ifndef PF_CALIB_H
#define PF_CALIB_H

#include <stdint.h>

#include "pf_config.h"
#include "pf_math.h"
#include "pf_status.h"

#ifdef __cplusplus
extern "C" {
#endif

/* ---- gyro bias, eq. (1)-(2) ------------------------------------------- */

/* What the user tunes. */
typedef struct {
    uint32_t fs_sel;       /* MPU6050 GYRO_CONFIG FS_SEL 0..3: +-250 / 500 / 1000 /
                              2000 deg/s = 131 / 65.5 / 32.8 / 16.4 LSB per deg/s */
    float max_std_dps;     /* motion threshold on each axis's sample standard
                              deviation, deg/s, > 0. Default 0.25: five times the
                              data sheet's 0.05 deg/s rms rate noise (100 Hz filter),
                              so a resting sensor passes with margin and a hand
                              holding it (about 1 deg/s of tremor) does not */
    uint32_t min_samples;  /* fewest samples solve accepts, >= 2; default 200 (1 s at
                              200 Hz: bias standard error 0.05 / sqrt(200) = 0.004 deg/s) */
} pf_calib_gyro_params_t;

#define PF_CALIB_GYRO_PARAMS_DEFAULT { 0u, 0.25f, 200u }

/* Most samples one accumulator takes: keeps n * sum(x^2) below 2^62, so the
 * variance numerator n sum(x^2) - (sum x)^2 is exact in 64-bit integers. */
#define PF_CALIB_GYRO_MAX_SAMPLES 65536u

/* Accumulator state; every field is written by pf_calib_gyro_init. */
typedef struct {
    int64_t sum[3];        /* sum of raw counts per axis, exact */
    uint64_t sum_sq[3];    /* sum of squared raw counts per axis, exact */
    uint32_t n;            /* samples accumulated */
    uint32_t n_saturated;  /* samples rejected for a -32768 / +32767 reading */
    float gain_rad_s_lsb;  /* coefficient: eq. (2) gain for fs_sel */
    float max_var_lsb2;    /* coefficient: (max_std_dps * LSB per deg/s)^2 */
    uint32_t min_samples;  /* coefficient: copy of the parameter */
} pf_calib_gyro_t;

/* The bias and what it was estimated from. */
typedef struct {
    pf_vec3_t bias_lsb;    /* eq. (1): A, raw counts */
    float gain_rad_s_lsb;  /* eq. (2): gain, (rad/s) per count */
    pf_vec3_t std_lsb;     /* per-axis sample standard deviation, counts */
    uint32_t n;            /* samples used */
} pf_calib_gyro_result_t;

/* Checks params and initialises c (empty). Returns PF_OK or
 * PF_E_CALIB_PARAM (fs_sel > 3, max_std_dps not finite or <= 0,
 * min_samples < 2); on error c is initialised with the defaults. */
pf_status_t pf_calib_gyro_init(pf_calib_gyro_t *c, const pf_calib_gyro_params_t *params);

/* Adds one raw sample (counts, as read from GYRO_XOUT..ZOUT). Returns PF_OK,
 * PF_E_CALIB_OVERFLOW (an axis at -32768 or +32767: saturated, so the sensor
 * turned faster than its range; counted, not accumulated) or
 * PF_E_CALIB_FULL (PF_CALIB_GYRO_MAX_SAMPLES reached; not accumulated). */
pf_status_t pf_calib_gyro_add(pf_calib_gyro_t *c, int16_t gx, int16_t gy, int16_t gz);

/* Largest zero-rate output of a resting MPU6050, deg/s: the data sheet's
 * +-20 deg/s at 25 C plus +-20 deg/s over -40..85 C. */
#define PF_CALIB_GYRO_MAX_ZRO_DPS 40.0f

/* eq. (1): the mean as bias. Writes *out only on success. Returns PF_OK,
 * PF_E_CALIB_FEW (fewer than min_samples),
 * PF_E_CALIB_STUCK (a stuck or railed sensor: an axis read the same count in
 * every sample, which the rate noise of a working MPU6050 rules out, or
 * every sample was at the rail, or the spread is that of rest but a mean
 * lies beyond PF_CALIB_GYRO_MAX_ZRO_DPS, which no resting sensor reads), or
 * PF_E_CALIB_MOTION (an axis's standard deviation above max_std_dps, or any
 * saturated sample seen). */
pf_status_t pf_calib_gyro_solve(const pf_calib_gyro_t *c, pf_calib_gyro_result_t *out);

/* eq. (2): (raw - A) * gain, rad/s. */
pf_vec3_t pf_calib_gyro_apply(const pf_calib_gyro_result_t *r, int16_t gx, int16_t gy,
                              int16_t gz);

/* Data-sheet gain for FS_SEL 0..3 in (rad/s) per count; 0 for other values. */
float pf_calib_gyro_gain(uint32_t fs_sel);

/* ---- field fits: accumulator -------------------------------------------- */

/* Number of monomials x^i y^j z^k with i + j + k <= 4. */
#define PF_CALIB_NMOM 35
/* Samples summed into a block before the block is added to the totals:
 * two-level summation bounds the rounding of n float additions by about
 * (B + n / B) ulp instead of n ulp, for one extra add per block. */
#define PF_CALIB_BLOCK 64u
/* Most samples one accumulator takes: the block count stays exact in float. */
#define PF_CALIB_FIT_MAX_SAMPLES 16777216u

/* What the user tunes: the prior that centres and scales the sums. It needs
 * to be right only roughly (within about one field radius); it changes the
 * rounding, not the fit: the further off the centre, the worse the
 * condition of the solve, and a centre several field radii off is refused by
 * the default max_condition (tests/test_calib.py). */
typedef struct {
    pf_vec3_t centre;  /* prior centre, sample units; default 0 (accelerometers and
                          magnetometers without strong hard iron are centred near 0;
                          give the previous calibration's -offset otherwise) */
    float radius;      /* prior radius, sample units; 0 or NaN (default) = the
                          distance of the first accepted sample from centre */
    float reject;      /* a sample with any axis equal to this is rejected as sensor
                          overflow: -4096 for raw HMC5883L counts; NaN (default) =
                          none */
} pf_calib_fit_params_t;

#define PF_CALIB_FIT_PARAMS_DEFAULT { { 0.0f, 0.0f, 0.0f }, NAN, NAN }

/* Accumulator state; every field is written by pf_calib_fit_init. */
typedef struct {
    pf_vec3_t centre;             /* coefficient: prior centre */
    float radius;                 /* coefficient: prior radius, 0 until known */
    float inv_radius;             /* coefficient: 1 / radius */
    float reject;                 /* coefficient: overflow marker (NaN = none) */
    float mom[PF_CALIB_NMOM];     /* sums of monomials of x = (m - centre) / radius
                                     over completed blocks */
    float blk[PF_CALIB_NMOM];     /* sums over the current block */
    uint32_t n;                   /* samples accumulated */
    uint32_t n_blk;               /* samples in the current block */
    uint32_t n_nonfinite;         /* samples rejected: NaN or Inf, or zero first sample */
    uint32_t n_overflow;          /* samples rejected: overflow marker */
} pf_calib_fit_t;

/* Checks params and initialises a (empty). Returns PF_OK or
 * PF_E_CALIB_PARAM (centre not finite, radius negative or infinite); on error
 * a is initialised with the defaults. */
pf_status_t pf_calib_fit_init(pf_calib_fit_t *a, const pf_calib_fit_params_t *params);

/* Adds one sample (any unit, raw counts or scaled). Returns PF_OK, or rejects
 * the sample (counted, sums untouched): PF_E_CALIB_SAMPLE (an axis not
 * finite, or |m - centre| too large or zero when it would set the radius),
 * PF_E_CALIB_OVERFLOW (an axis equals params.reject), PF_E_CALIB_FULL. */
pf_status_t pf_calib_fit_add(pf_calib_fit_t *a, float mx, float my, float mz);

/* ---- field fits: solve --------------------------------------------------- */

typedef struct {
    float field;            /* G: length of a calibrated vector, output units, > 0
                               (1 = g or normalised; 9.80665 for m/s^2; 54.2 for uT) */
    uint32_t min_samples;   /* fewest accepted samples; 0 = the model's default
                               (sphere 100, ellipsoid 150: NXP's 7- and 10-parameter
                               acceptance counts, docs/sensors.md) */
    float min_coverage;     /* in [0, 1]; default 0.1 (see pf_calib_quality_t): a
                               hemisphere gives 0.25, a 60 deg cap 0.06 */
    float max_condition;    /* largest accepted condition number of the linear solve's
                               normal matrix; default 1e4 (float32 keeps then about
                               3 of its 7 digits) */
    uint32_t iterations;    /* most Gauss-Newton steps on the exact objective U;
                               0 = the linear solution only; default 8 */
    float max_rms_pct;      /* largest accepted rms_pct, > 0; default 5 (NXP's 4-5 %
                               acceptance, docs/sensors.md). Coverage is taken about the
                               fitted centre, so a cloud of samples from one pose
                               can fit a tiny sphere whose directions look spread;
                               its residual (tens of percent) gives it away */
} pf_calib_solve_params_t;

#define PF_CALIB_SOLVE_PARAMS_DEFAULT { 1.0f, 0u, 0.1f, 1.0e4f, 8u, 5.0f }

/* How good a fit is. */
typedef struct {
    float rms_pct;      /* rms of |c| / G - 1 over the samples, percent, to first order:
                           sqrt(U / n) / (2 G^2) from the moment sums */
    float coverage;     /* 3 x the smallest eigenvalue of the covariance of the
                           calibrated directions c / G: 1 for the whole sphere evenly
                           covered, 0.25 a hemisphere, 0 a plane or a single pose */
    float mean_dir;     /* |mean of c / G|: 0 balanced, 1 a single pose */
    float condition;    /* eigenvalue ratio of the linear solve's normal matrix
                           (centred and scaled) */
    float rms_linear_pct; /* rms_pct of the linear solution, before refinement */
    uint32_t n;         /* samples used */
    uint32_t n_rejected;/* samples rejected (non-finite + overflow) */
    uint32_t iterations;/* Gauss-Newton steps taken */
} pf_calib_quality_t;

/* eq. (3): c = (m + o) * g, per axis. */
typedef struct {
    pf_vec3_t offset;       /* o, sample units */
    pf_vec3_t gain;         /* g, output units per sample unit */
    pf_calib_quality_t quality;
} pf_calib_sphere_t;

/* Beyond the paper: c = W (m + o), W symmetric positive definite. */
typedef struct {
    pf_vec3_t offset;       /* o, sample units */
    float w[3][3];          /* W, output units per sample unit, symmetric */
    pf_calib_quality_t quality;
} pf_calib_ellipsoid_t;

/* The paper's fit, eq. (3)-(6): minimises U = sum (|c|^2 - G^2)^2 over o, g.
 * Writes *out only on success. Returns PF_OK, or
 *   PF_E_CALIB_PARAM     sp out of range, or field so large or small against
 *                        the samples' radius that the gains leave float range;
 *   PF_E_CALIB_FEW       fewer than min_samples;
 *   PF_E_CALIB_SINGULAR  normal matrix singular or above max_condition
 *                        (identical samples, samples on a plane);
 *   PF_E_CALIB_SHAPE     the best quadric is not an axis-aligned ellipsoid;
 *   PF_E_CALIB_COVERAGE  coverage below min_coverage;
 *   PF_E_CALIB_RESIDUAL  rms_pct above max_rms_pct. */
pf_status_t pf_calib_sphere_solve(const pf_calib_fit_t *a, const pf_calib_solve_params_t *sp,
                                  pf_calib_sphere_t *out);

/* The full ellipsoid fit: minimises the same U over o and the six entries of
 * W. Same statuses (SHAPE: not an ellipsoid). */
pf_status_t pf_calib_ellipsoid_solve(const pf_calib_fit_t *a, const pf_calib_solve_params_t *sp,
                                     pf_calib_ellipsoid_t *out);

/* eq. (3): c = (m + o) * g. */
PF_INLINE pf_vec3_t pf_calib_sphere_apply(const pf_calib_sphere_t *cal, pf_vec3_t m)
{
    return pf_vec3((m.x + cal->offset.x) * cal->gain.x, (m.y + cal->offset.y) * cal->gain.y,
                   (m.z + cal->offset.z) * cal->gain.z);
}

/* c = W (m + o). */
PF_INLINE pf_vec3_t pf_calib_ellipsoid_apply(const pf_calib_ellipsoid_t *cal, pf_vec3_t m)
{
    pf_vec3_t d = pf_vec3_add(m, cal->offset);
    return pf_vec3(cal->w[0][0] * d.x + cal->w[0][1] * d.y + cal->w[0][2] * d.z,
                   cal->w[1][0] * d.x + cal->w[1][1] * d.y + cal->w[1][2] * d.z,
                   cal->w[2][0] * d.x + cal->w[2][1] * d.y + cal->w[2][2] * d.z);
}

/* ---- one form for every sensor ------------------------------------------ */

/* A sensor's calibration as one affine map, c = M (raw - b): the form the
 * calibration file and the device's stored calibration use for the gyro,
 * the accelerometer and the magnetometer alike (the gyro's M also converts
 * counts to rad/s; an accelerometer's or magnetometer's converts to the
 * fit's output unit). */
typedef struct {
    pf_vec3_t b;   /* offset, raw units */
    float m[3][3]; /* M, output units per raw unit, row-major */
} pf_calib_affine_t;

/* c = M (raw - b). */
PF_INLINE pf_vec3_t pf_calib_affine_apply(const pf_calib_affine_t *cal, pf_vec3_t raw)
{
    pf_vec3_t d = pf_vec3_sub(raw, cal->b);
    return pf_vec3(cal->m[0][0] * d.x + cal->m[0][1] * d.y + cal->m[0][2] * d.z,
                   cal->m[1][0] * d.x + cal->m[1][1] * d.y + cal->m[1][2] * d.z,
                   cal->m[2][0] * d.x + cal->m[2][1] * d.y + cal->m[2][2] * d.z);
}

/* The fits above in the affine form: b = bias, M = gain I (gyro); b = -o,
 * M = diag(g) (sphere) or W (ellipsoid). */
void pf_calib_affine_from_gyro(const pf_calib_gyro_result_t *r, pf_calib_affine_t *out);
void pf_calib_affine_from_sphere(const pf_calib_sphere_t *cal, pf_calib_affine_t *out);
void pf_calib_affine_from_ellipsoid(const pf_calib_ellipsoid_t *cal, pf_calib_affine_t *out);

/* The 35 monomial sums with the current block folded in, in the order
 * degree 0..4, within a degree x exponent descending, then y descending
 * (1, x, y, z, x^2, xy, xz, y^2, yz, z^2, x^3, ...). For tests and for
 * moving an accumulator between devices. */
void pf_calib_fit_moments(const pf_calib_fit_t *a, float mom_out[PF_CALIB_NMOM]);

#ifdef __cplusplus
}
#endif

#endif /* PF_CALIB_H */
