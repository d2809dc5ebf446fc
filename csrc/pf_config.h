/*
 * pf_config.h - compile-time options of the pyfusion C module.
 *
 * Every option can be overridden with -D on the compiler command line (or by
 * defining it before including any pf_*.h header). The Python extension and
 * the firmware build use the same defaults, so what the tests prove is what
 * runs on the chip.
 */
#ifndef PF_CONFIG_H
#define PF_CONFIG_H

/*
 * PF_ASSERT(cond): checks programmer errors (NULL pointers). Runtime input
 * errors are never asserted; they are returned as negative pf_status codes.
 * Default: no-op, so firmware carries no assert strings. Define it as
 * assert(cond) or as a call into your fault handler while developing.
 */
#ifndef PF_ASSERT
#define PF_ASSERT(cond) ((void)0)
#endif

/*
 * PF_INLINE: how pure math helpers are declared. They are small and called
 * in the per-sample path; `static inline` lets each translation unit inline
 * them without needing a separate object.
 */
#ifndef PF_INLINE
#define PF_INLINE static inline
#endif

/*
 * PF_RSQRT_INTEGER: 1 computes 1/sqrt(x) with a table-seeded Newton
 * iteration in Q31 fixed point (two steps of 32x32->64 multiplies, within
 * 0.52 ulp of the exact value, about 50 instructions on a Cortex-M3); 0 uses
 * 1.0f / sqrtf(x) (correctly rounded, about 470 instructions on a Cortex-M3
 * without FPU). Both give identical results on every target, since both are
 * built from exactly rounded or integer operations only.
 */
#ifndef PF_RSQRT_INTEGER
#define PF_RSQRT_INTEGER 1
#endif

/*
 * PF_FIXED: 1 runs every filter update (pf_fusion_update / _update_imu in
 * the paper mode, eq. (7)-(19), and in the robust mode) and the Euler /
 * heading conversion (eq. (20)) with integer internals (pf_fusion_fx.c,
 * pf_robust_fx.c, pf_euler_fx.c): the same float API, state struct and
 * statuses, the floats converted at the boundary. On a Cortex-M3 without FPU
 * that is 1/5 (paper) and 1/3.3 (robust) of the float path's instructions,
 * within 1e-4 deg of it per update (bench/results/cortex_m3.md,
 * tests/test_fixed*.py, tests/test_robust_fixed.py). 0 keeps the float code
 * everywhere. Init, set_quat, the paper mode's 9-axis samples before the
 * reference field is known (the dip is taken from the data), the robust
 * mode's first samples and its |g| reference update at rest, and any
 * sample outside the integer envelope (bad data, extreme parameters) run
 * the float code in both settings, so the API and its statuses are the
 * same either way.
 *
 * Default: fixed point on an ARM target without a floating-point unit
 * (Cortex-M0/M0+/M3, and M4/M33 built with -mfloat-abi=soft), float
 * elsewhere (host, Cortex-M4F/M7 with hard or softfp float). Define PF_FIXED
 * to 0 or 1 to override. Both settings give the same integers on every
 * target (pf_fx.h), so a host build with -DPF_FIXED=1 reproduces the
 * firmware bit for bit.
 */
#ifndef PF_FIXED
#if defined(__arm__) && !defined(__ARM_FP)
#define PF_FIXED 1
#else
#define PF_FIXED 0
#endif
#endif

#endif /* PF_CONFIG_H */
