/*
 * bench.h - the firmware benchmark harness: call shims with one uniform
 * signature, so the host runner (m3run.py) and the firmware's own main can
 * call any module function the same way, plus batch loops that run a whole
 * trace in one call.
 *
 * A shim unpacks floats from `in`, calls one module function, packs its
 * result into `out` and returns its status (0 when it has none). `ctx` is
 * the caller-owned state the function needs (pf_fusion_t, a reference
 * triad, ...) or NULL. Adding a function to the benchmark = one shim here and
 * one line in m3bench.py's table.
 */
#ifndef PF_BENCH_H
#define PF_BENCH_H

#include <stdint.h>

#include "pf.h"

#define PF_BENCH_STACK_PAINT 0xA5A5A5A5u

typedef int32_t (*pf_bench_shim_t)(void *ctx, const float *in, float *out);

int32_t bench_nop(void *ctx, const float *in, float *out);
int32_t bench_fusion_init(void *ctx, const float *in, float *out);
int32_t bench_ref_from_dip(void *ctx, const float *in, float *out);
int32_t bench_gyro_step(void *ctx, const float *in, float *out);
int32_t bench_accmag(void *ctx, const float *in, float *out);
int32_t bench_acc_tilt(void *ctx, const float *in, float *out);
int32_t bench_interp(void *ctx, const float *in, float *out);
int32_t bench_update(void *ctx, const float *in, float *out);
int32_t bench_update_imu(void *ctx, const float *in, float *out);
int32_t bench_euler(void *ctx, const float *in, float *out);
int32_t bench_heading(void *ctx, const float *in, float *out);
int32_t bench_atan2f(void *ctx, const float *in, float *out);
int32_t bench_rsqrtf(void *ctx, const float *in, float *out);

/* A trace for bench_run_batch: N samples, row-major, as FusionCore.update_batch. */
typedef struct {
    const float *gyr;       /* N x 3, rad/s */
    const float *acc;       /* N x 3 */
    const float *mag;       /* N x 3 */
    const uint8_t *use_mag; /* N: 1 = pf_fusion_update, 0 = pf_fusion_update_imu */
    float *q_out;           /* N x 4, [w, x, y, z] after each sample */
    int8_t *status_out;     /* N */
    uint32_t n;
} pf_bench_batch_t;

/* The loop of pyfusion._fusion.FusionCore.update_batch, in firmware. */
void bench_run_batch(pf_fusion_t *f, const pf_bench_batch_t *b);

/* pf_euler_from_quat over N quaternions (N x 4 in, N x 3 [roll, pitch, yaw] out). */
void bench_euler_batch(const float *q, float *rpy_out, uint32_t n);

/* Where every host-driven call returns to, and where main ends. */
void bench_halt(void);

#endif /* PF_BENCH_H */
