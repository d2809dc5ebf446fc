/* The fixed-point build (-DPF_FIXED=1) under clang's UBSan and ASan
 * (tests/test_fixed.py): 400k updates of both modes from random bits (NaN,
 * Inf, subnormals, every exponent), dt up to 1 s, robust time constants and
 * limits of any value, and Euler / heading / atan2 of arbitrary inputs.
 * Prints "bad <n>": the attitudes that are not finite unit quaternions, or
 * whose angles are not finite. */
#include <stdint.h>
#include <stdio.h>
#include <string.h>
#include "pf.h"
#include "pf_fx.h"

static uint32_t rng_s = 12345u;
static uint32_t rnd(void)
{
    rng_s ^= rng_s << 13; rng_s ^= rng_s >> 17; rng_s ^= rng_s << 5;
    return rng_s;
}
/* Any float: random bits (NaN, Inf, subnormals, every exponent), or a
 * sensor-like value of random scale, or an edge value. */
static float any_float(void)
{
    static const float edge[] = {0.0f, -0.0f, 1.0f, -1.0f, 1e-45f, 1e-38f, 1e-15f, 1.8e19f,
                                 1.9e19f, 3.4e38f, 0.5f, 2.0f, 34.9f, -34.9f};
    uint32_t k = rnd() % 8u, u;
    float f;
    if (k == 0u) { u = rnd(); memcpy(&f, &u, 4); return f; }
    if (k == 1u) return edge[rnd() % (sizeof edge / sizeof edge[0])];
    f = (float)(int32_t)(rnd() >> 8) / 8388608.0f;     /* [-256, 256) */
    if (k == 2u) { u = (rnd() % 200u) + 27u; f *= pf_bits_float(u << 23); } /* any scale */
    return f;
}
static pf_vec3_t any_vec(void) { return pf_vec3(any_float(), any_float(), any_float()); }

int main(void)
{
    static const float dts[] = {1e-4f, 1e-3f, 5e-3f, 0.028f, 0.0286f, 0.1f, 1.0f, 1e-30f};
    uint32_t i, bad = 0u;
    for (i = 0u; i < 400000u; ++i) {
        pf_fusion_t f;
        pf_fusion_params_t p = PF_FUSION_PARAMS_DEFAULT;
        pf_quat_t q;
        pf_euler_t e;
        float n2;
        p.dt_s = dts[rnd() % 8u];
        p.paper.alpha = (rnd() & 1u) ? 0.01f : (float)(rnd() % 1001u) / 1000.0f;
        p.paper.inclination_rad = (rnd() & 1u) ? 1.0f : NAN;
        if (rnd() & 1u) {
            /* the robust mode (pf_robust_fx.c), sometimes with extreme
             * time constants, thresholds and bias limits */
            p.mode = PF_FUSION_MODE_ROBUST;
            if (rnd() % 4u == 0u) {
                p.robust.tau_acc_s = any_float();
                p.robust.tau_mag_s = any_float();
                p.robust.acc_reject = any_float();
                p.robust.bias_clip_rad_s = any_float();
                p.robust.tau_bias_motion_s = any_float();
                p.robust.tau_bias_rest_s = any_float();
            }
        }
        (void)pf_fusion_init(&f, &p);
        if (rnd() & 1u) {
            (void)pf_fusion_update(&f, pf_vec3(0.01f, 0.0f, 0.0f), pf_vec3(0.1f, 0.2f, 9.8f),
                                   pf_vec3(0.0f, 29.0f, -45.0f));
        }
        if (p.mode == PF_FUSION_MODE_ROBUST) {
            /* a few regular steps first, so that the integer step runs
             * (the first sample sets the attitude in the float code) */
            uint32_t k, nk = rnd() % 24u;
            for (k = 0u; k < nk; ++k) {
                (void)pf_fusion_update(&f, pf_vec3(0.3f, -0.2f, 0.1f), pf_vec3(0.1f, 0.2f, 9.8f),
                                       pf_vec3(0.0f, 29.0f, -45.0f));
            }
        }
        if (rnd() % 3u == 0u) {
            (void)pf_fusion_update_imu(&f, any_vec(), any_vec());
        } else {
            (void)pf_fusion_update(&f, any_vec(), any_vec(), any_vec());
        }
        q = pf_fusion_quat(&f);
        n2 = pf_quat_dot(q, q);
        if (!pf_quat_isfinite(q) || n2 < 0.99999f || n2 > 1.00001f) ++bad;
        e = pf_euler_from_quat(q);
        (void)pf_euler_heading(q);
        if (!(pf_isfinite(e.roll_rad) && pf_isfinite(e.pitch_rad) && pf_isfinite(e.yaw_rad))) ++bad;
        /* Euler of arbitrary (non-unit, non-finite) quaternions: no UB */
        q = pf_quat(any_float(), any_float(), any_float(), any_float());
        (void)pf_euler_from_quat(q);
        (void)pf_euler_heading(q);
        (void)pf_euler_fx_atan2((int32_t)rnd(), (int32_t)rnd());
    }
    printf("bad %u\n", (unsigned)bad);
    return bad != 0u;
}
