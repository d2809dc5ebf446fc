/*
 * bench_modules.c - call shims for the modules beside the fusion: sensor
 * parsing, calibration, robust mode. Each block is compiled when its module
 * exists in csrc/ (the Makefile defines PF_BENCH_HAVE_<MODULE>), so the
 * benchmark grows with the C module without edits here beyond one shim.
 */
#include <string.h>

#include "bench.h"

/* ISO C forbids an empty translation unit. */
typedef int pf_bench_modules_nonempty_t;

#ifdef PF_BENCH_HAVE_SENSORS
#include "pf_sensors.h"

const uint32_t bench_sizeof_pf_mpu6050_scale_t = (uint32_t)sizeof(pf_mpu6050_scale_t);
const uint32_t bench_sizeof_pf_hmc5883l_scale_t = (uint32_t)sizeof(pf_hmc5883l_scale_t);

/* ctx = pf_mpu6050_scale_t, initialised to +-2000 deg/s, +-16 g. */
int32_t bench_mpu6050_init(void *ctx, const float *in, float *out)
{
    (void)in;
    (void)out;
    return (int32_t)pf_mpu6050_scale_init((pf_mpu6050_scale_t *)ctx, PF_MPU6050_GYRO_FS_2000,
                                          PF_MPU6050_ACCEL_FS_16G);
}

/* ctx = pf_mpu6050_scale_t; in = the 14 burst bytes; out = pf_mpu6050_sample_t. */
int32_t bench_mpu6050_parse(void *ctx, const float *in, float *out)
{
    return (int32_t)pf_mpu6050_parse((const uint8_t *)(const void *)in,
                                     (const pf_mpu6050_scale_t *)ctx,
                                     (pf_mpu6050_sample_t *)(void *)out);
}

/* ctx = pf_hmc5883l_scale_t, default gain. */
int32_t bench_hmc5883l_init(void *ctx, const float *in, float *out)
{
    (void)in;
    (void)out;
    return (int32_t)pf_hmc5883l_scale_init((pf_hmc5883l_scale_t *)ctx, PF_HMC5883L_GAIN_1090);
}

/* ctx = pf_hmc5883l_scale_t; in = the 6 data bytes; out = pf_hmc5883l_sample_t. */
int32_t bench_hmc5883l_parse(void *ctx, const float *in, float *out)
{
    return (int32_t)pf_hmc5883l_parse((const uint8_t *)(const void *)in,
                                      (const pf_hmc5883l_scale_t *)ctx,
                                      (pf_hmc5883l_sample_t *)(void *)out);
}
#endif

#ifdef PF_BENCH_HAVE_CALIB
#include "pf_calib.h"

const uint32_t bench_sizeof_pf_calib_gyro_t = (uint32_t)sizeof(pf_calib_gyro_t);
const uint32_t bench_sizeof_pf_calib_fit_t = (uint32_t)sizeof(pf_calib_fit_t);

/* ctx = pf_calib_gyro_t, default parameters. */
int32_t bench_calib_gyro_init(void *ctx, const float *in, float *out)
{
    pf_calib_gyro_params_t p = PF_CALIB_GYRO_PARAMS_DEFAULT;
    (void)in;
    (void)out;
    return (int32_t)pf_calib_gyro_init((pf_calib_gyro_t *)ctx, &p);
}

/* ctx = pf_calib_gyro_t; in = 3 int16 raw counts. */
int32_t bench_calib_gyro_add(void *ctx, const float *in, float *out)
{
    int16_t g[3];
    (void)out;
    memcpy(g, in, sizeof g);
    return (int32_t)pf_calib_gyro_add((pf_calib_gyro_t *)ctx, g[0], g[1], g[2]);
}

/* ctx = pf_calib_gyro_t; out = pf_calib_gyro_result_t. */
int32_t bench_calib_gyro_solve(void *ctx, const float *in, float *out)
{
    (void)in;
    return (int32_t)pf_calib_gyro_solve((const pf_calib_gyro_t *)ctx,
                                        (pf_calib_gyro_result_t *)(void *)out);
}

/* ctx = pf_calib_fit_t, default parameters. */
int32_t bench_calib_fit_init(void *ctx, const float *in, float *out)
{
    pf_calib_fit_params_t p = PF_CALIB_FIT_PARAMS_DEFAULT;
    (void)in;
    (void)out;
    return (int32_t)pf_calib_fit_init((pf_calib_fit_t *)ctx, &p);
}

/* ctx = pf_calib_fit_t; in = m[3]. */
int32_t bench_calib_fit_add(void *ctx, const float *in, float *out)
{
    (void)out;
    return (int32_t)pf_calib_fit_add((pf_calib_fit_t *)ctx, in[0], in[1], in[2]);
}

/* ctx = pf_calib_fit_t; in = field G; out = pf_calib_sphere_t. */
int32_t bench_calib_sphere_solve(void *ctx, const float *in, float *out)
{
    pf_calib_solve_params_t sp = PF_CALIB_SOLVE_PARAMS_DEFAULT;
    sp.field = in[0];
    return (int32_t)pf_calib_sphere_solve((const pf_calib_fit_t *)ctx, &sp,
                                          (pf_calib_sphere_t *)(void *)out);
}

/* ctx = pf_calib_fit_t; in = field G; out = pf_calib_ellipsoid_t. */
int32_t bench_calib_ellipsoid_solve(void *ctx, const float *in, float *out)
{
    pf_calib_solve_params_t sp = PF_CALIB_SOLVE_PARAMS_DEFAULT;
    sp.field = in[0];
    return (int32_t)pf_calib_ellipsoid_solve((const pf_calib_fit_t *)ctx, &sp,
                                             (pf_calib_ellipsoid_t *)(void *)out);
}
#endif

#ifdef PF_BENCH_HAVE_CALIB_IMU
#include "pf_calib_imu.h"

const uint32_t bench_sizeof_pf_calib_imu_t = (uint32_t)sizeof(pf_calib_imu_t);

/* ctx = pf_calib_imu_t; in = dt_s, gyro FS_SEL, accel AFS_SEL (as floats);
 * the other parameters their defaults. */
int32_t bench_calib_imu_init(void *ctx, const float *in, float *out)
{
    pf_calib_imu_params_t p = PF_CALIB_IMU_PARAMS_DEFAULT;
    (void)out;
    p.dt_s = in[0];
    p.gyro_fs_sel = (uint32_t)in[1];
    p.accel_fs_sel = (uint32_t)in[2];
    return (int32_t)pf_calib_imu_init((pf_calib_imu_t *)ctx, &p);
}

/* ctx = pf_calib_imu_t; in = int16 gyr[3], acc[3], mag[3], then int16 1 when
 * the magnetometer sample is new. */
int32_t bench_calib_imu_add(void *ctx, const float *in, float *out)
{
    int16_t s[10];
    (void)out;
    memcpy(s, in, sizeof s);
    return (int32_t)pf_calib_imu_add((pf_calib_imu_t *)ctx, &s[0], &s[3], s[9] ? &s[6] : 0);
}

/* ctx = pf_calib_imu_t; in = the magnetometer's pf_calib_affine_t (12
 * floats), then 1 to use it; out = pf_calib_imu_result_t. Default solve
 * parameters. */
int32_t bench_calib_imu_solve(void *ctx, const float *in, float *out)
{
    pf_calib_imu_solve_params_t sp = PF_CALIB_IMU_SOLVE_PARAMS_DEFAULT;
    pf_calib_affine_t mag;
    memcpy(&mag, in, sizeof mag);
    return (int32_t)pf_calib_imu_solve((const pf_calib_imu_t *)ctx, in[12] != 0.0f ? &mag : 0,
                                       &sp, (pf_calib_imu_result_t *)(void *)out);
}
#endif

#ifdef PF_BENCH_HAVE_ROBUST
#include "pf_robust.h"

/* ctx = pf_fusion_t; in = dt_s. Robust mode with its defaults, through
 * pf_fusion_init. */
int32_t bench_robust_init(void *ctx, const float *in, float *out)
{
    pf_fusion_params_t p = PF_FUSION_PARAMS_DEFAULT;
    (void)out;
    p.dt_s = in[0];
    p.mode = PF_FUSION_MODE_ROBUST;
    return (int32_t)pf_fusion_init((pf_fusion_t *)ctx, &p);
}

/* ctx = pf_fusion_t; in = gyr[3], acc[3], mag[3]; out = q[4]. */
int32_t bench_robust_update(void *ctx, const float *in, float *out)
{
    pf_fusion_t *f = (pf_fusion_t *)ctx;
    pf_status_t st = pf_robust_update(&f->m.robust, pf_vec3(in[0], in[1], in[2]), pf_vec3(in[3], in[4], in[5]),
                                      pf_vec3(in[6], in[7], in[8]), 1);
    pf_quat_t q = pf_robust_quat_out(&f->m.robust);
    out[0] = q.w;
    out[1] = q.x;
    out[2] = q.y;
    out[3] = q.z;
    return (int32_t)st;
}

/* The robust mode's 6-axis step (in = gyr[3], acc[3]). */
int32_t bench_robust_update_imu(void *ctx, const float *in, float *out)
{
    pf_fusion_t *f = (pf_fusion_t *)ctx;
    pf_status_t st = pf_robust_update(&f->m.robust, pf_vec3(in[0], in[1], in[2]), pf_vec3(in[3], in[4], in[5]),
                                      pf_vec3(0.0f, 0.0f, 0.0f), 0);
    pf_quat_t q = pf_robust_quat_out(&f->m.robust);
    out[0] = q.w;
    out[1] = q.x;
    out[2] = q.y;
    out[3] = q.z;
    return (int32_t)st;
}

#if defined(PF_BENCH_HAVE_PAPER_FX)
/* The same two with integer internals (PF_FIXED, csrc/pf_robust_fx.c),
 * called the way pf_fusion.c dispatches to them in a PF_FIXED=1 build. */
int32_t bench_robust_fx_update(void *ctx, const float *in, float *out)
{
    pf_fusion_t *f = (pf_fusion_t *)ctx;
    pf_status_t st = pf_robust_fx_update(&f->m.robust, pf_vec3(in[0], in[1], in[2]),
                                         pf_vec3(in[3], in[4], in[5]), pf_vec3(in[6], in[7], in[8]), 1);
    pf_quat_t q = pf_robust_fx_quat_out(&f->m.robust);
    out[0] = q.w;
    out[1] = q.x;
    out[2] = q.y;
    out[3] = q.z;
    return (int32_t)st;
}

int32_t bench_robust_fx_update_imu(void *ctx, const float *in, float *out)
{
    pf_fusion_t *f = (pf_fusion_t *)ctx;
    pf_status_t st = pf_robust_fx_update(&f->m.robust, pf_vec3(in[0], in[1], in[2]),
                                         pf_vec3(in[3], in[4], in[5]), pf_vec3(0.0f, 0.0f, 0.0f), 0);
    pf_quat_t q = pf_robust_fx_quat_out(&f->m.robust);
    out[0] = q.w;
    out[1] = q.x;
    out[2] = q.y;
    out[3] = q.z;
    return (int32_t)st;
}

/* The 9-axis integer step and its read-out, as bench_robust_fx_update: a
 * shim of its own, for the row that counts pf_robust_fx_quat_out in it. */
int32_t bench_robust_fx_quat_out(void *ctx, const float *in, float *out)
{
    return bench_robust_fx_update(ctx, in, out);
}

/* bench_run_batch (bench_shims.c) with pf_robust_fx_update called exactly
 * as pf_fusion_update / _update_imu call it in a PF_FIXED=1 build (the
 * 6-axis step passes acc as the ignored mag), so this image, whatever its
 * PF_FIXED, runs the robust mode's integer step over a whole trace. */
void bench_robust_fx_run_batch(pf_fusion_t *f, const pf_bench_batch_t *b);
void bench_robust_fx_run_batch(pf_fusion_t *f, const pf_bench_batch_t *b)
{
    uint32_t i;
    pf_status_t st;
    pf_quat_t q;
    for (i = 0u; i < b->n; ++i) {
        const float *g = b->gyr + 3u * i, *a = b->acc + 3u * i, *m = b->mag + 3u * i;
        pf_vec3_t gv = pf_vec3(g[0], g[1], g[2]), av = pf_vec3(a[0], a[1], a[2]);
        if (b->use_mag[i]) {
            st = pf_robust_fx_update(&f->m.robust, gv, av, pf_vec3(m[0], m[1], m[2]), 1);
        } else {
            st = pf_robust_fx_update(&f->m.robust, gv, av, av, 0);
        }
        b->status_out[i] = (int8_t)st;
        q = pf_robust_fx_quat_out(&f->m.robust);
        b->q_out[4u * i] = q.w;
        b->q_out[4u * i + 1u] = q.x;
        b->q_out[4u * i + 2u] = q.y;
        b->q_out[4u * i + 3u] = q.z;
    }
}
#endif
#endif

#ifdef PF_BENCH_HAVE_PAPER_FX

/* The fixed-point paper mode (PF_FIXED, csrc/pf_paper_fx.c), called the way
 * pf_fusion.c dispatches to it with PF_FIXED=1: every 6-axis step, and the
 * 9-axis step once the reference field is known (the float one before).
 * The default image is built with PF_FIXED=0 (the Makefile's FIXED=0,
 * overriding pf_config.h's fixed-point default for this core); these call
 * the fixed entry points directly, so one image holds both paths. */
static pf_status_t bench_fx_step9(pf_fusion_t *f, pf_vec3_t g, pf_vec3_t a, pf_vec3_t m)
{
    return (f->m.paper.state.flags & PF_ATT_REF) ? pf_paper_fx_update(&f->m.paper, g, a, m)
                                                 : pf_fusion_update(f, g, a, m);
}

static pf_status_t bench_fx_step6(pf_fusion_t *f, pf_vec3_t g, pf_vec3_t a)
{
    return pf_paper_fx_update_imu(&f->m.paper, g, a);
}

static void bench_fx_put(float *out, pf_quat_t q)
{
    out[0] = q.w;
    out[1] = q.x;
    out[2] = q.y;
    out[3] = q.z;
}

/* ctx = pf_fusion_t; in = gyr[3], acc[3], mag[3]; out = q[4]. */
int32_t bench_fx_update(void *ctx, const float *in, float *out)
{
    pf_fusion_t *f = (pf_fusion_t *)ctx;
    pf_status_t st = bench_fx_step9(f, pf_vec3(in[0], in[1], in[2]), pf_vec3(in[3], in[4], in[5]),
                                    pf_vec3(in[6], in[7], in[8]));
    bench_fx_put(out, pf_fusion_quat(f));
    return (int32_t)st;
}

/* ctx = pf_fusion_t; in = gyr[3], acc[3]; out = q[4]. */
int32_t bench_fx_update_imu(void *ctx, const float *in, float *out)
{
    pf_fusion_t *f = (pf_fusion_t *)ctx;
    pf_status_t st = bench_fx_step6(f, pf_vec3(in[0], in[1], in[2]), pf_vec3(in[3], in[4], in[5]));
    bench_fx_put(out, pf_fusion_quat(f));
    return (int32_t)st;
}

/* in = q[4]; out = roll, pitch, yaw. */
int32_t bench_fx_euler(void *ctx, const float *in, float *out)
{
    pf_euler_t e = pf_euler_fx_from_quat(pf_quat(in[0], in[1], in[2], in[3]));
    (void)ctx;
    out[0] = e.roll_rad;
    out[1] = e.pitch_rad;
    out[2] = e.yaw_rad;
    return 0;
}

/* in = q[4]; out = heading. */
int32_t bench_fx_heading(void *ctx, const float *in, float *out)
{
    (void)ctx;
    out[0] = pf_euler_fx_heading(pf_quat(in[0], in[1], in[2], in[3]));
    return 0;
}

/* bench_run_batch (bench_shims.c) with the fixed path. */
void bench_fx_run_batch(pf_fusion_t *f, const pf_bench_batch_t *b);
void bench_fx_run_batch(pf_fusion_t *f, const pf_bench_batch_t *b)
{
    uint32_t i;
    pf_status_t st;
    for (i = 0u; i < b->n; ++i) {
        const float *g = b->gyr + 3u * i, *a = b->acc + 3u * i, *m = b->mag + 3u * i;
        if (b->use_mag[i]) {
            st = bench_fx_step9(f, pf_vec3(g[0], g[1], g[2]), pf_vec3(a[0], a[1], a[2]),
                                pf_vec3(m[0], m[1], m[2]));
        } else {
            st = bench_fx_step6(f, pf_vec3(g[0], g[1], g[2]), pf_vec3(a[0], a[1], a[2]));
        }
        b->status_out[i] = (int8_t)st;
        bench_fx_put(b->q_out + 4u * i, pf_fusion_quat(f));
    }
}

/* pf_euler_fx_from_quat over N quaternions (as bench_euler_batch). */
void bench_fx_euler_batch(const float *q, float *rpy_out, uint32_t n);
void bench_fx_euler_batch(const float *q, float *rpy_out, uint32_t n)
{
    uint32_t i;
    for (i = 0u; i < n; ++i) {
        (void)bench_fx_euler(0, q + 4u * i, rpy_out + 3u * i);
    }
}
#endif
