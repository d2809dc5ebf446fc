/*
 * bench_shims.c - the harness's call shims and batch loops (see bench.h).
 * Each shim is kept by the linker script (KEEP .text.bench_*), so the host
 * runner can call it although nothing in the image references it.
 */
#include <stddef.h>
#include <string.h>

#include "bench.h"

static pf_vec3_t vec_at(const float *p)
{
    return pf_vec3(p[0], p[1], p[2]);
}

static pf_quat_t quat_at(const float *p)
{
    return pf_quat(p[0], p[1], p[2], p[3]);
}

static void put_quat(float *out, pf_quat_t q)
{
    out[0] = q.w;
    out[1] = q.x;
    out[2] = q.y;
    out[3] = q.z;
}

/* The measurement overhead: a shim that does nothing. */
int32_t bench_nop(void *ctx, const float *in, float *out)
{
    (void)ctx;
    (void)in;
    (void)out;
    return 0;
}

/* ctx = pf_fusion_t; in = dt_s, alpha, inclination_rad: the paper mode. */
int32_t bench_fusion_init(void *ctx, const float *in, float *out)
{
    pf_fusion_params_t p = PF_FUSION_PARAMS_DEFAULT;
    (void)out;
    p.dt_s = in[0];
    p.mode = PF_FUSION_MODE_PAPER;
    p.paper.alpha = in[1];
    p.paper.inclination_rad = in[2];
    return (int32_t)pf_fusion_init((pf_fusion_t *)ctx, &p);
}

/* ctx = pf_paper_ref_t; in = sin I, cos I. */
int32_t bench_ref_from_dip(void *ctx, const float *in, float *out)
{
    (void)out;
    *(pf_paper_ref_t *)ctx = pf_paper_ref_from_dip(in[0], in[1]);
    return 0;
}

/* in = q[4], gyr[3], half_dt_s; out = q[4]. */
int32_t bench_gyro_step(void *ctx, const float *in, float *out)
{
    (void)ctx;
    put_quat(out, pf_paper_gyro_step(quat_at(in), vec_at(in + 4), in[7]));
    return 0;
}

/* ctx = pf_paper_ref_t; in = acc[3], mag[3]; out = q[4]. */
int32_t bench_accmag(void *ctx, const float *in, float *out)
{
    pf_quat_t q = pf_quat_identity();
    pf_status_t st = pf_paper_accmag(vec_at(in), vec_at(in + 3), (const pf_paper_ref_t *)ctx, &q);
    put_quat(out, q);
    return (int32_t)st;
}

/* in = acc[3]; out = q[4]. */
int32_t bench_acc_tilt(void *ctx, const float *in, float *out)
{
    pf_quat_t q = pf_quat_identity();
    pf_status_t st = pf_att_tilt(vec_at(in), &q);
    (void)ctx;
    put_quat(out, q);
    return (int32_t)st;
}

/* in = q_gyr[4], q_am[4], alpha; out = q[4]. */
int32_t bench_interp(void *ctx, const float *in, float *out)
{
    (void)ctx;
    put_quat(out, pf_paper_interp(quat_at(in), quat_at(in + 4), in[8]));
    return 0;
}

/* ctx = pf_fusion_t; in = gyr[3], acc[3], mag[3]; out = q[4]. */
int32_t bench_update(void *ctx, const float *in, float *out)
{
    pf_fusion_t *f = (pf_fusion_t *)ctx;
    pf_status_t st = pf_fusion_update(f, vec_at(in), vec_at(in + 3), vec_at(in + 6));
    put_quat(out, pf_fusion_quat(f));
    return (int32_t)st;
}

/* ctx = pf_fusion_t; in = gyr[3], acc[3]; out = q[4]. */
int32_t bench_update_imu(void *ctx, const float *in, float *out)
{
    pf_fusion_t *f = (pf_fusion_t *)ctx;
    pf_status_t st = pf_fusion_update_imu(f, vec_at(in), vec_at(in + 3));
    put_quat(out, pf_fusion_quat(f));
    return (int32_t)st;
}

/* in = q[4]; out = roll, pitch, yaw. */
int32_t bench_euler(void *ctx, const float *in, float *out)
{
    pf_euler_t e = pf_euler_from_quat(quat_at(in));
    (void)ctx;
    out[0] = e.roll_rad;
    out[1] = e.pitch_rad;
    out[2] = e.yaw_rad;
    return 0;
}

/* in = q[4]; out = heading. */
int32_t bench_heading(void *ctx, const float *in, float *out)
{
    (void)ctx;
    out[0] = pf_euler_heading(quat_at(in));
    return 0;
}

/* in = y, x; out = atan2(y, x). */
int32_t bench_atan2f(void *ctx, const float *in, float *out)
{
    (void)ctx;
    out[0] = pf_atan2f(in[0], in[1]);
    return 0;
}

/* in = x; out = 1/sqrt(x). pf_rsqrtf is inline: this shim is its body. */
int32_t bench_rsqrtf(void *ctx, const float *in, float *out)
{
    (void)ctx;
    out[0] = pf_rsqrtf(in[0]);
    return 0;
}

/* sizeof of every state struct, for the RAM table (kept by the linker
 * script: KEEP .rodata.bench_*). */
const uint32_t bench_sizeof_pf_fusion_t = (uint32_t)sizeof(pf_fusion_t);
const uint32_t bench_sizeof_pf_paper_ref_t = (uint32_t)sizeof(pf_paper_ref_t);
/* pf_fusion_t with the paper mode alone compiled in (PF_FUSION_ROBUST=0):
 * the mode word and pf_paper_t. */
const uint32_t bench_sizeof_pf_fusion_t_paper_only =
    (uint32_t)(offsetof(pf_fusion_t, m) + sizeof(pf_paper_t));
const uint32_t bench_sizeof_pf_paper_t = (uint32_t)sizeof(pf_paper_t);
const uint32_t bench_sizeof_pf_robust_t = (uint32_t)sizeof(pf_robust_t);
/* The robust mode's two parts: the coefficients pf_robust_init derives and
 * the state the updates change. The structs are the same in the PF_FIXED=0
 * and =1 builds. */
const uint32_t bench_sizeof_pf_robust_coef_t = (uint32_t)sizeof(pf_robust_coef_t);
const uint32_t bench_sizeof_pf_robust_state_t = (uint32_t)sizeof(pf_robust_state_t);

/* The PF_FIXED this image was compiled with (m3bench.py states it with the
 * table: with 1 the public update rows measure the fixed-point dispatch). */
const uint32_t bench_config_pf_fixed = (uint32_t)PF_FIXED;

void bench_run_batch(pf_fusion_t *f, const pf_bench_batch_t *b)
{
    uint32_t i;
    pf_status_t st;
    for (i = 0u; i < b->n; ++i) {
        if (b->use_mag[i]) {
            st = pf_fusion_update(f, vec_at(b->gyr + 3u * i), vec_at(b->acc + 3u * i),
                                  vec_at(b->mag + 3u * i));
        } else {
            st = pf_fusion_update_imu(f, vec_at(b->gyr + 3u * i), vec_at(b->acc + 3u * i));
        }
        b->status_out[i] = (int8_t)st;
        put_quat(b->q_out + 4u * i, pf_fusion_quat(f));
    }
}

void bench_euler_batch(const float *q, float *rpy_out, uint32_t n)
{
    uint32_t i;
    for (i = 0u; i < n; ++i) {
        (void)bench_euler(0, q + 4u * i, rpy_out + 3u * i);
    }
}

void bench_halt(void)
{
    for (;;) {
        __asm volatile("nop");
    }
}
