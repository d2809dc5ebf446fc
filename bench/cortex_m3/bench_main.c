/*
 * bench_main.c - the firmware's main: runs the filter over the test vector
 * in flash (vectors.c), times every call with SysTick, and reports through
 * ARM semihosting (QEMU's -semihosting; a debugger on a board).
 *
 * Under QEMU with -icount shift=10, SysTick advances with the executed
 * instruction count, so the timings are instruction counts (m3qemu.py
 * converts ticks back to instructions). Under Unicorn, m3run.py emulates
 * SysTick as one tick per instruction. The same measurement code runs in
 * both, which is what the cross-check compares. The results also stay in
 * pf_bench_result (RAM) for a debugger to read.
 */
#include <stdint.h>

#include "bench.h"
#include "vectors.h"

#define SYST_CSR (*(volatile uint32_t *)0xE000E010u)
#define SYST_RVR (*(volatile uint32_t *)0xE000E014u)
#define SYST_CVR (*(volatile uint32_t *)0xE000E018u)
#define SYST_MASK 0x00FFFFFFu

/* The slots main measures, in report order. */
enum { SLOT_NOP, SLOT_UPDATE, SLOT_UPDATE_IMU, SLOT_GYRO, SLOT_ACCMAG, SLOT_INTERP, SLOT_EULER,
       N_SLOTS };

typedef struct {
    uint32_t ticks[N_SLOTS][PF_BENCH_VEC_N]; /* SysTick ticks per measured call */
    float q[PF_BENCH_VEC_N][4];              /* attitude after each 9-axis update */
    int32_t status[PF_BENCH_VEC_N];
} pf_bench_result_t;

pf_bench_result_t pf_bench_result;

/* One measured call. noinline, so every slot is measured by the same code
 * and the fixed overhead (the nop slot) is the same for all. */
__attribute__((noinline)) static uint32_t measure(pf_bench_shim_t fn, void *ctx, const float *in,
                                                  float *out, int32_t *status)
{
    uint32_t t0, t1;
    t0 = SYST_CVR;
    *status = fn(ctx, in, out);
    t1 = SYST_CVR;
    return (t0 - t1) & SYST_MASK;
}

/* ---- semihosting output ------------------------------------------------- */

static void sh_call(uint32_t op, uint32_t arg)
{
    register uint32_t r0 __asm("r0") = op;
    register uint32_t r1 __asm("r1") = arg;
    __asm volatile("bkpt 0xab" : "+r"(r0) : "r"(r1) : "memory");
}

static char line[96];
static uint32_t line_len;

static void put_char(char c)
{
    if (line_len + 2u >= sizeof line) {
        return;
    }
    line[line_len++] = c;
    line[line_len] = '\0';
}

static void put_hex(uint32_t v)
{
    static const char digits[] = "0123456789abcdef";
    int i;
    put_char(' ');
    for (i = 28; i >= 0; i -= 4) {
        put_char(digits[(v >> (uint32_t)i) & 0xFu]);
    }
}

static void flush_line(void)
{
    put_char('\n');
    sh_call(0x04u, (uint32_t)(uintptr_t)line); /* SYS_WRITE0 */
    line_len = 0u;
    line[0] = '\0';
}

static uint32_t bits(float f)
{
    return pf_float_bits(f);
}

/* ---- main --------------------------------------------------------------- */

int main(void)
{
    static pf_fusion_t filt;
    float in[12], out[4];
    int32_t st;
    uint32_t i, k, j;
    pf_quat_t q_prev;

    SYST_RVR = SYST_MASK;
    SYST_CVR = 0u;
    SYST_CSR = 5u; /* enable, processor clock, no interrupt */

    in[0] = pf_bench_vec_dt_s;
    in[1] = 0.01f;
    in[2] = NAN; /* dip from the first sample */
    (void)bench_fusion_init(&filt, in, out);

    q_prev = pf_quat_identity();
    for (i = 0u; i < PF_BENCH_VEC_N; ++i) {
        const float *s = pf_bench_vec[i];
        pf_quat_t q_am = pf_quat_identity();
        pf_fusion_t imu = filt;
        float qg[4];
        pf_bench_result.ticks[SLOT_NOP][i] = measure(bench_nop, 0, s, out, &st);
        /* 6-axis update on a copy of the state, so the 9-axis trace is not
         * disturbed. */
        pf_bench_result.ticks[SLOT_UPDATE_IMU][i] = measure(bench_update_imu, &imu, s, out, &st);
        pf_bench_result.ticks[SLOT_UPDATE][i] = measure(bench_update, &filt, s, out, &st);
        pf_bench_result.status[i] = st;
        for (j = 0u; j < 4u; ++j) {
            pf_bench_result.q[i][j] = out[j];
        }
        /* The equations one by one, on the same sample. */
        in[0] = q_prev.w;
        in[1] = q_prev.x;
        in[2] = q_prev.y;
        in[3] = q_prev.z;
        for (j = 0u; j < 3u; ++j) {
            in[4u + j] = s[j];
        }
        in[7] = filt.m.paper.coef.half_dt_s;
        pf_bench_result.ticks[SLOT_GYRO][i] = measure(bench_gyro_step, 0, in, qg, &st);
        pf_bench_result.ticks[SLOT_ACCMAG][i] = measure(bench_accmag, &filt.m.paper.state.ref, s + 3, out, &st);
        if (st == 0) {
            q_am = pf_quat(out[0], out[1], out[2], out[3]);
        }
        for (j = 0u; j < 4u; ++j) {
            in[j] = qg[j];
        }
        in[4] = q_am.w;
        in[5] = q_am.x;
        in[6] = q_am.y;
        in[7] = q_am.z;
        in[8] = filt.m.paper.coef.alpha;
        pf_bench_result.ticks[SLOT_INTERP][i] = measure(bench_interp, 0, in, out, &st);
        pf_bench_result.ticks[SLOT_EULER][i] =
            measure(bench_euler, 0, pf_bench_result.q[i], out, &st);
        q_prev = pf_quat(pf_bench_result.q[i][0], pf_bench_result.q[i][1], pf_bench_result.q[i][2],
                         pf_bench_result.q[i][3]);
    }

    /* Report: "T slot ticks..." per slot, then "Q i status w x y z" (bits). */
    for (k = 0u; k < (uint32_t)N_SLOTS; ++k) {
        for (i = 0u; i < PF_BENCH_VEC_N; i += 8u) {
            put_char('T');
            put_hex(k);
            for (j = i; j < i + 8u; ++j) {
                put_hex(pf_bench_result.ticks[k][j]);
            }
            flush_line();
        }
    }
    for (i = 0u; i < PF_BENCH_VEC_N; ++i) {
        put_char('Q');
        put_hex(i);
        put_hex((uint32_t)pf_bench_result.status[i]);
        for (j = 0u; j < 4u; ++j) {
            put_hex(bits(pf_bench_result.q[i][j]));
        }
        flush_line();
    }
    put_char('E');
    flush_line();
    sh_call(0x18u, 0x20026u); /* SYS_EXIT, ADP_Stopped_ApplicationExit */
    return 0;
}
