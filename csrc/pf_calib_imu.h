/*
 * pf_calib_imu.h - beyond the paper: the MPU6050 gyro's full 3x3 (scale and
 * misalignment) plus bias, and the accelerometer's 9-parameter model (bias,
 * scale, misalignment), from one hand-held session of static poses joined by
 * rotations, estimated on the device in fixed memory.
 *
 * The method is Tedaldi, Pretto and Menegatti's (ICRA 2014): the accelerometer
 * is fitted to the static poses (|a| = G at every pose), and the gyro by
 * integrating it between consecutive poses and matching the change of the
 * gravity direction. Here the magnetometer's field direction is a second
 * reference, so a rotation about gravity is observed too, and nothing is
 * integrated twice: the whole session streams through a fixed-size state.
 *
 * Streaming (pf_calib_imu_add, one call per IMU sample):
 * - Detector: a sample is still when every gyro axis is within still_dps of
 *   the rest reference (the latest pose's mean; before the first pose a short
 *   exponential mean) and every accelerometer axis within still_g of its
 *   short exponential mean. Samples are processed PF_CALIB_IMU_LAG samples
 *   late: a sample counts as static only when the detector was still from
 *   settle_s before it to the newest sample, so the onset of a motion (a
 *   hand's first few samples, below any threshold) never enters a pose.
 * - A pose (a run of static samples, at least min_pose_s) keeps its mean
 *   accelerometer, mean magnetometer and gyro mean (the bias while still) and
 *   spread, from exact integer sums.
 * - A motion (the samples between two poses) is integrated through the
 *   data-sheet gain with the bias of the pose it started from: the rotation
 *   q from its end to its start, and its first-order sensitivity J (3 x 9) to
 *   a gyro matrix error E, w = (I + E) w0:
 *       d theta_start = sum_k A_k E w0_k dt = J vec(E),
 *   A_k the rotation of sample k into the start frame. When the next pose
 *   gives its bias, the rotation is corrected for a bias that moves linearly
 *   from one pose's to the next's over the motion (sum_k A_k t_k dt).
 *   This is the "sufficient statistics re-integrated through a
 *   linearisation" choice: the motion's samples are not kept; the
 *   calibration's rotation is q exp(J_end vec(E)), J_end = R(q)^T J, whose
 *   error is second order in E times the rotation angle.
 *
 * Memory: the state is pf_calib_imu_t, fixed size: PF_CALIB_IMU_MAX_POSES
 * poses of 32 bytes and one motion fewer of 76 bytes (J as int16 with one
 * float scale: 2^-15 of its largest entry), plus the lag ring and the open
 * pose and motion. What bounds it is the pose count, not the session's
 * duration: a pose holds at most 65,535 samples (exact int32 sums), a motion
 * any number; poses beyond the table are ignored (add returns
 * PF_E_CALIB_FULL).
 *
 * Solve (pf_calib_imu_solve, any time, the state untouched):
 * 1. refusals: too few poses (PF_E_CALIB_FEW), a pose whose gyro spread
 *    shows motion (PF_E_CALIB_MOTION), a motion with a saturated gyro axis
 *    (PF_E_CALIB_SATURATED), rotations about too few axes
 *    (PF_E_CALIB_AXES: coverage below min_axis_coverage);
 * 2. accelerometer: Gauss-Newton on |W (a_k - b)| = G over the pose means,
 *    W symmetric (the body frame is the one closest to the accelerometer's
 *    own axes);
 * 3. gyro: Levenberg-Marquardt on vec(E) (9) and, with a magnetometer, the
 *    small rotation of the magnetometer calibration's frame into the
 *    accelerometer's (3), over the residuals u_{k+1} - R_k^T u_k of the
 *    gravity (and field) directions of consecutive poses.
 * The gyro's bias is the mean of the poses' rest biases.
 *
 * Usage (firmware):
 *     static pf_calib_imu_t cal;
 *     pf_calib_imu_params_t p = PF_CALIB_IMU_PARAMS_DEFAULT;
 *     p.dt_s = 0.005f; p.gyro_fs_sel = 1u; p.accel_fs_sel = 2u;
 *     pf_calib_imu_init(&cal, &p);
 *     every IMU sample: pf_calib_imu_add(&cal, gyr, acc, new_mag ? mag : NULL);
 *     (meanwhile the magnetometer's pf_calib_fit_t takes every mag sample)
 *     pf_calib_imu_solve_params_t sp = PF_CALIB_IMU_SOLVE_PARAMS_DEFAULT;
 *     pf_calib_imu_result_t r;
 *     if (pf_calib_imu_solve(&cal, &mag_affine, &sp, &r) == PF_OK) {
 *         gyro rad/s = pf_calib_affine_apply(&r.gyro, raw); ... }
 */
#ifndef PF_CALIB_IMU_H
#define PF_CALIB_IMU_H

#include <stdint.h>

#include "pf_calib.h"
#include "pf_config.h"
#include "pf_math.h"
#include "pf_status.h"

#ifdef __cplusplus
extern "C" {
#endif

/* Most poses the state keeps (>= 3). Each costs 108 bytes of state: 15 keep
 * pf_calib_imu_t within 2 KB on a 32-bit target. */
#ifndef PF_CALIB_IMU_MAX_POSES
#define PF_CALIB_IMU_MAX_POSES 15u
#endif
/* Samples by which processing lags the detector: at least the samples a
 * hand's motion takes to rise above still_dps (one or two at 200 Hz). */
#define PF_CALIB_IMU_LAG 8u
/* Most samples one pose accumulates (int32 sums of int16 stay exact). */
#define PF_CALIB_IMU_POSE_SAMPLES 65535u

/* What the user tunes for accumulation. */
typedef struct {
    float dt_s;             /* IMU sample period, s, in (0, 0.1]; default 0.005 */
    uint32_t gyro_fs_sel;   /* MPU6050 FS_SEL 0..3 (data-sheet gain, the linearisation
                               point); default 0 */
    uint32_t accel_fs_sel;  /* MPU6050 AFS_SEL 0..3 (scales still_g); default 0 */
    float still_dps;        /* detector: largest |rate - rest reference| per axis,
                               deg/s, > 0; default 0.5: seven times the data sheet's
                               rms rate noise per sample, above the pose-to-pose bias
                               change of the g-sensitivity (0.1 deg/s per g) */
    float still_g;          /* detector: largest |acc - its short mean| per axis, g,
                               > 0; default 0.05 (nine times the per-sample noise at
                               200 Hz) */
    float settle_s;         /* still time before samples count as a pose, s, >= 0;
                               default 0.1 */
    float min_pose_s;       /* shortest pose kept, s, >= 0; shorter still periods are
                               left out (no rotation is lost: the body did not turn);
                               default 0.5 */
    int32_t mag_reject;     /* a magnetometer sample with an axis equal to this is
                               skipped: -4096 (HMC5883L overflow, default); a value
                               outside the int16 range rejects none */
} pf_calib_imu_params_t;

#define PF_CALIB_IMU_PARAMS_DEFAULT                                                       \
    { .dt_s = 0.005f, .gyro_fs_sel = 0u, .accel_fs_sel = 0u, .still_dps = 0.5f,           \
      .still_g = 0.05f, .settle_s = 0.1f, .min_pose_s = 0.5f, .mag_reject = -4096 }

/* One static pose. */
typedef struct {
    float acc[3];      /* mean accelerometer, raw counts */
    float mag[3];      /* mean magnetometer, raw counts (0 when n_mag is 0) */
    float gyro_std;    /* largest per-axis standard deviation of the gyro, counts */
    uint16_t n;        /* samples */
    uint16_t n_mag;    /* magnetometer samples */
} pf_calib_imu_pose_t;

/* One motion between consecutive poses. */
typedef struct {
    float q[4];          /* w, x, y, z: rotation from the body at the end to the
                            body at the start, bias-ramp corrected */
    float j_scale;       /* J = j * j_scale, rad */
    int16_t j[27];       /* J, row r (start frame) column 3 i + k (E_ik) */
    uint8_t saturated;   /* a gyro axis read -32768 or +32767 during the motion */
} pf_calib_imu_motion_t;

/* State; every field is written by pf_calib_imu_init. */
typedef struct {
    /* coefficients */
    float dt_s;
    float gain_rad_s_lsb;  /* data-sheet gyro gain, (rad/s) per count */
    float still_lsb;       /* still_dps in gyro counts */
    float still_acc_lsb;   /* still_g in accelerometer counts */
    uint32_t settle_n;     /* settle_s in samples */
    uint32_t min_pose_n;   /* min_pose_s in samples (at least 1) */
    int32_t mag_reject;
    /* detector */
    float ref[3];          /* gyro rest reference, counts */
    float acc_ew[3];       /* short exponential mean of the accelerometer, counts */
    uint16_t still_run;    /* consecutive still samples (saturating) */
    uint16_t hold_run;     /* consecutive samples of a hold (saturating): every gyro
                              axis within 10 x still_dps of the rest reference */
    /* lag ring: raw gyro, accelerometer, magnetometer */
    int16_t ring[PF_CALIB_IMU_LAG][9];
    uint8_t ring_mag;      /* bit i: slot i holds a magnetometer sample */
    uint8_t ring_n;        /* slots filled */
    uint8_t ring_head;     /* oldest slot */
    uint8_t flags;         /* bit 0: a pose is open; bit 1: a motion is open;
                              bit 2: the open motion saw a saturated gyro axis;
                              bit 3: a pose was kept during the current hold;
                              bit 4: the current hold kept a second pose */
    /* the open pose: exact sums */
    uint64_t ps_g2[3];
    int32_t ps_g[3];
    int32_t ps_a[3];
    int32_t ps_m[3];
    uint32_t ps_n;
    uint32_t ps_nm;
    /* the open motion */
    float mq[4];           /* rotation, end -> start */
    float mj[27];          /* J */
    float ms1[9];          /* sum A_k t_k dt (t from the motion's start), for the ramp */
    float mb[3];           /* bias it is integrated with, counts */
    uint32_t mn;           /* samples */
    /* over the session */
    float axes[6];         /* sum of w w^T dt^2 over the motions: xx yy zz xy xz yz */
    float bias_sum[3];     /* sum of the kept poses' gyro sums, counts */
    uint32_t bias_n;       /* their samples */
    uint32_t n_pose;       /* poses kept */
    uint16_t n_short;      /* still periods shorter than min_pose_s, left out */
    uint16_t n_over;       /* poses after the table was full, ignored */
    uint16_t n_unsteady;   /* holds of at least min_pose_s in which no pose was kept:
                              the body moved while held (a hand's tremor) */
    uint16_t n_split;      /* holds whose still run broke after a pose was kept, so
                              that they kept two or more: the body moved while held */
    pf_calib_imu_pose_t pose[PF_CALIB_IMU_MAX_POSES];
    pf_calib_imu_motion_t motion[PF_CALIB_IMU_MAX_POSES - 1u];
} pf_calib_imu_t;

/* What the user tunes for the solve. */
typedef struct {
    float acc_field;          /* |a| after calibration: 1 = g (default), 9.80665 m/s^2 */
    uint32_t min_poses;       /* fewest poses, >= 3; default 12 (9 accelerometer
                                 parameters and 9 + 3 gyro ones, with redundancy) */
    float max_std_dps;        /* a pose whose gyro standard deviation exceeds this on an
                                 axis moved (a hand holding it, about 1 deg/s of
                                 tremor); default 0.25 as pf_calib_gyro */
    float min_axis_coverage;  /* in [0, 1]; default 0.1 (see quality.axis_coverage; a
                                 session turned about every axis gives 0.3 to 0.7) */
    float max_condition;      /* largest accepted condition of the gyro fit's scaled
                                 normal matrix; default 1e4 */
    uint32_t iterations;      /* most Levenberg-Marquardt steps, 1..100; default 20 */
    float mag_weight;         /* weight of the field-direction residuals against the
                                 gravity ones, >= 0; 0 = gravity only; default 1 */
    float max_rms_deg;        /* largest accepted quality.rms_deg; default 0.5 */
} pf_calib_imu_solve_params_t;

#define PF_CALIB_IMU_SOLVE_PARAMS_DEFAULT                                                 \
    { .acc_field = 1.0f, .min_poses = 12u, .max_std_dps = 0.25f,                          \
      .min_axis_coverage = 0.1f, .max_condition = 1.0e4f, .iterations = 20u,              \
      .mag_weight = 1.0f, .max_rms_deg = 0.5f }

/* How good the fit is. */
typedef struct {
    float rms_deg;          /* rms of the gravity-direction residuals after the fit, deg */
    float rms_before_deg;   /* the same through the data-sheet gain (E = 0) */
    float mag_rms_deg;      /* rms of the field-direction residuals after the fit (0
                               without a magnetometer) */
    float acc_rms_pct;      /* rms of |a_c| / G - 1 over the poses, percent */
    float axis_coverage;    /* 3 x smallest eigenvalue / trace of sum w w^T over the
                               motions: 1 rotations about every axis alike, 0 about
                               one axis or in a plane */
    float pose_coverage;    /* 3 x smallest eigenvalue of the covariance of the poses'
                               gravity directions: 1 the whole sphere, 0 a plane */
    float condition;        /* eigenvalue ratio of the gyro fit's scaled normal matrix */
    float max_pose_std_dps; /* largest per-axis gyro standard deviation over the poses */
    float mag_rotation_deg; /* angle of the magnetometer frame's fitted rotation */
    uint32_t n_poses;       /* poses used */
    uint32_t n_motions;     /* motions used */
    uint32_t n_moving;      /* poses whose spread exceeds max_std_dps */
    uint32_t n_unsteady;    /* holds (still to within 10 x still_dps for min_pose_s)
                               in which no pose was kept: the body moved while held */
    uint32_t n_split;       /* holds that kept more than one pose: the body moved
                               while held after it had kept still */
    uint32_t n_saturated;   /* motions with a saturated gyro axis */
    uint32_t iterations;    /* Levenberg-Marquardt steps taken */
} pf_calib_imu_quality_t;

typedef struct {
    pf_calib_affine_t gyro;  /* raw counts -> rad/s in the accelerometer's frame */
    pf_calib_affine_t acc;   /* raw counts -> acc_field units */
    pf_calib_affine_t mag;   /* the magnetometer calibration given, turned into the
                                accelerometer's frame (written only with one) */
    pf_calib_imu_quality_t quality;
} pf_calib_imu_result_t;

/* Checks params and initialises c (empty). Returns PF_OK or PF_E_CALIB_PARAM
 * (a field out of the range documented above); on error c is initialised
 * with the defaults. */
pf_status_t pf_calib_imu_init(pf_calib_imu_t *c, const pf_calib_imu_params_t *params);

/* One IMU sample: raw gyro and accelerometer counts as read from the
 * MPU6050, and mag = the magnetometer's raw counts when a new sample arrived
 * this step, else NULL. Returns PF_OK, PF_E_CALIB_OVERFLOW (a gyro or
 * accelerometer axis at a rail: never still; in a motion it marks the motion
 * saturated) or PF_E_CALIB_FULL (the pose table is full: nothing more is
 * accumulated). */
pf_status_t pf_calib_imu_add(pf_calib_imu_t *c, const int16_t gyr[3], const int16_t acc[3],
                             const int16_t *mag);

/* Fits the calibration from the poses so far (an open pose that is long
 * enough counts). mag: the magnetometer's calibration in the affine form
 * (from pf_calib_ellipsoid_solve over the same session), or NULL for gravity
 * only. Writes *out only on success. Returns PF_OK, or
 *   PF_E_CALIB_PARAM      sp out of range;
 *   PF_E_CALIB_FEW        fewer than min_poses poses;
 *   PF_E_CALIB_MOTION     motion during the static poses: a pose's gyro spread
 *                         above max_std_dps, a hold that kept more than one pose
 *                         (its still run broke), or too few poses while holds
 *                         never kept still (held in a hand: tremor);
 *   PF_E_CALIB_SATURATED  a gyro axis saturated during a motion (turn slower,
 *                         or a larger FS_SEL);
 *   PF_E_CALIB_AXES       rotations about too few axes (axis_coverage below
 *                         min_axis_coverage);
 *   PF_E_CALIB_SINGULAR   a normal matrix singular or above max_condition;
 *   PF_E_CALIB_RESIDUAL   rms_deg above max_rms_deg, or acc_rms_pct above 5 %. */
pf_status_t pf_calib_imu_solve(const pf_calib_imu_t *c, const pf_calib_affine_t *mag,
                               const pf_calib_imu_solve_params_t *sp,
                               pf_calib_imu_result_t *out);

/* Pose i (0 .. n_pose + 1) as the solve sees it: a kept pose, or for
 * i == n_pose the open one (returns 0 when it does not count). For tests and
 * for moving the session between devices. */
int pf_calib_imu_pose(const pf_calib_imu_t *c, uint32_t i, pf_calib_imu_pose_t *out);

/* Motion k (0 .. n_pose - 1) as the solve sees it; k == n_pose - 1 is the open
 * motion closed by the open pose (returns 0 when there is none). */
int pf_calib_imu_motion(const pf_calib_imu_t *c, uint32_t k, pf_calib_imu_motion_t *out);

#ifdef __cplusplus
}
#endif

#endif /* PF_CALIB_IMU_H */
