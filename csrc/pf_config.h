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
 * assert(cond) (with <assert.h> included first, e.g. -include assert.h) or
 * as a call into your fault handler while developing.
 */
#ifndef PF_ASSERT
#define PF_ASSERT(cond) ((void)0)
#endif

/*
 * PF_INLINE: how pure math helpers are declared. They are small and called
 * in the per-sample path; `static inline` lets each translation unit inline
 * them without needing a separate object. Another compiler's spelling of a
 * static inline function (`static __inline`, `static __inline__`, or with a
 * force-inline attribute) works the same; plain `static` would warn about
 * every helper a file does not use.
 */
#ifndef PF_INLINE
#define PF_INLINE static inline
#endif

/*
 * PF_RSQRT_INTEGER: 1 computes 1/sqrt(x) with a table-seeded Newton
 * iteration in Q31 fixed point (two steps of 32x32->64 multiplies, within
 * 0.52 FLT_EPSILON of the exact value, relative: a tenth of the cost of the
 * libm path on a core without FPU); 0 uses 1.0f / sqrtf(x), two correctly
 * rounded operations and so not correctly rounded itself (within 0.75
 * FLT_EPSILON, relative: 1.5 ulp; two instructions on an FPU). Each setting
 * gives the same results on every target, since each is built from exactly
 * rounded or integer operations only; the two settings differ from each
 * other in the last bits. Both bounds are checked over every significand
 * (tests/test_fixed.py, tests/test_options.py).
 */
#ifndef PF_RSQRT_INTEGER
#define PF_RSQRT_INTEGER 1
#endif

/*
 * PF_FIXED: 1 runs the filter updates of both modes and the Euler / heading
 * conversion with integer internals (pf_paper_fx.c, pf_robust_fx.c,
 * pf_euler_fx.c) behind the same float API, state and statuses; 0 keeps the
 * float code everywhere. On a core without FPU the integer step is several
 * times cheaper (bench/results/cortex_m3.md) and agrees with the float step
 * to float rounding. Init, set_quat, the first samples (which set the
 * attitude), the paper mode's samples before the reference field is known,
 * the robust mode's slow supervisor and any sample outside the integer
 * envelope (bad data, extreme parameters; docs/design.md) run the float code
 * in both settings.
 *
 * Default: fixed point on an ARM target without a floating-point unit
 * (Cortex-M0/M0+/M3, and M4/M33 built with -mfloat-abi=soft), float
 * elsewhere. Both settings give the same integers on every target (pf_fx.h),
 * so a host build with -DPF_FIXED=1 reproduces the firmware bit for bit.
 */
#ifndef PF_FIXED
#if defined(__arm__) && !defined(__ARM_FP)
#define PF_FIXED 1
#else
#define PF_FIXED 0
#endif
#endif

/*
 * PF_FUSION_PAPER, PF_FUSION_ROBUST: which fusion modes pf_fusion.c offers
 * (1 = compiled in, the default for both). pf_fusion_t holds the state of
 * the modes compiled in (a union), so a firmware that uses only the paper
 * mode builds with -DPF_FUSION_ROBUST=0 and gets the paper mode's small
 * state; -DPF_FUSION_PAPER=0 leaves the paper code out of the image.
 * pf_fusion_init refuses a mode left out (PF_E_PARAM). At least one must be 1.
 */
#ifndef PF_FUSION_PAPER
#define PF_FUSION_PAPER 1
#endif
#ifndef PF_FUSION_ROBUST
#define PF_FUSION_ROBUST 1
#endif
#if !PF_FUSION_PAPER && !PF_FUSION_ROBUST
#error "pf_config.h: PF_FUSION_PAPER and PF_FUSION_ROBUST cannot both be 0"
#endif

/*
 * PF_ROBUST_SLOW: the robust mode's slow supervisor (magnetic disturbance,
 * field reference, rest detection, gyro bias) runs on every PF_ROBUST_SLOW-th
 * sample. Its time scales are 0.5 s and more, so 8 samples (40 ms at 200 Hz)
 * lose nothing and save most of its cost on the others. A power of two from
 * 1 to 64.
 */
#ifndef PF_ROBUST_SLOW
#define PF_ROBUST_SLOW 8u
#endif
#if PF_ROBUST_SLOW < 1 || PF_ROBUST_SLOW > 64 || (PF_ROBUST_SLOW & (PF_ROBUST_SLOW - 1)) != 0
#error "pf_config.h: PF_ROBUST_SLOW must be a power of two from 1 to 64"
#endif

#endif /* PF_CONFIG_H */
