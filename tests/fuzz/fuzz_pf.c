/*
 * fuzz_pf.c - libFuzzer harness over the whole public C API of csrc/.
 *
 * Build and run: tests/fuzz/build.sh, then
 *     build/fuzz/fuzz_pf -max_total_time=60 <scratch corpus dir> tests/fuzz/corpus
 * (tests/test_fuzz.py does that in CI with a bounded time).
 *
 * The input's first byte picks a target; the rest is a little program read
 * by a byte cursor: configurations, SI samples (float bit patterns, a table
 * of edge values, or small perturbations of a plausible pose), MPU6050 /
 * HMC5883L register bursts and calibration sample streams. A byte stream
 * that runs out reads as zeros, so every input is a valid program.
 *
 * Invariants, checked after every call (a violation prints what and aborts,
 * which libFuzzer reports as a crash and saves as a reproducer):
 *   - AddressSanitizer / UndefinedBehaviorSanitizer stay silent (built with
 *     -fno-sanitize-recover=all, so any report aborts);
 *   - every status returned is one the prototype documents;
 *   - the filter's attitude is a finite unit quaternion (|q| within 1e-5 of
 *     1) after init and after every update, whatever the inputs; an E_GYR
 *     step leaves it bit-identical ("attitude held");
 *   - pf_fusion_update_batch gives, bit for bit, the per-sample result;
 *   - the mode's own API (pf_paper_* / pf_robust_*, the integer steps in a
 *     PF_FIXED=1 build, as pf_fusion.c dispatches) on a filter of its own
 *     gives the dispatch's statuses and mode struct, bit for bit, after init,
 *     every update, set_quat, and over a batch (pf_paper_update_batch);
 *   - the attitude kernels (pf_attitude.h): pf_att_unit accepts exactly the
 *     finite vectors with 1e-30 <= |v|^2 < Inf and returns a unit vector,
 *     pf_att_matrix of a unit q is orthonormal, pf_att_to_up turns a unit v
 *     onto +z, pf_att_heading turns the horizontal field onto +y,
 *     pf_att_set_quat accepts exactly the finite q with 1e-30 <= |q|^2 < Inf
 *     (a unit q and the TILT / HEADING flags) and else writes nothing;
 *   - with a period per sample (target 8), a period not finite or <= 0 is
 *     refused (PF_E_PARAM, state untouched), pf_fusion_update_batch_dt
 *     gives the bits of pf_fusion_update_dt, the mode's own _dt step gives
 *     the dispatch's, and pf_robust_update_dt is pf_robust_coef_dt's
 *     coefficients around pf_robust_update;
 *   - a calibration solve that returns PF_OK gives finite parameters and
 *     quality figures (and a positive definite / positive gain result);
 *   - parsed sensor samples are finite, and the HMC5883L field is NaN
 *     exactly when the status says the sample is unusable;
 *   - Euler angles and heading of a finite unit quaternion are finite and
 *     in their documented ranges;
 *   - the attitude read out (check_readout, with every state check below):
 *     pf_fusion_quat_state is the mode's q and pf_fusion_quat the build's
 *     read-out (the paper mode's q; the robust mode's pf_robust_quat_out,
 *     pf_robust_fx_quat_out under PF_FIXED); both robust read-outs, in
 *     every build, are finite with |q|^2 within 8 FLT_EPSILON of 1 for a
 *     unit state q, the state's q bit for bit when the prediction time
 *     2 (delay_half_s - half_dt_s / 2) is not positive, and within 2^-19
 *     of each other per component for prediction times up to 1 s (the
 *     sensor delay is fuzzed too, mask bit 15 of the robust fields);
 *   - the DLPF delay tables: finite and >= 0 for any uint32, 0 from 7 on;
 *   - the robust mode's state after every step (check_robust): every float
 *     finite, the bias within its clip, the heading gain in [0, k_mag], the
 *     |a| gate ordered, the counters within their limits (coefficients) and
 *     each changed only as the code may change it in one step (no wrap),
 *     the tick modulo PF_ROBUST_SLOW, only known flags and consistent ones
 *     (a heading needs a tilt; a field reference a heading);
 *   - target 6, float against fixed: pf_robust_update / pf_paper_update
 *     against their integer entry points (pf_robust_fx_update,
 *     pf_paper_fx_update / _imu, dispatched as pf_fusion.c does with
 *     PF_FIXED=1) from the same state on plausible inputs: the same status
 *     and flags, attitudes within 2e-4 deg (each is within 1e-4 deg of the
 *     float64 reference, tests/test_fixed.py, tests/test_robust_fixed.py);
 *   - target 7, past the counters' range: a started robust filter whose
 *     counters (and their limits) are set to the edges of their ranges,
 *     then thousands of steps at rest, in motion, with a disturbed field
 *     and set-aside accelerations, checked as above every step.
 *
 * Build options (pf_config.h): the harness builds with each (the option
 * matrix, tests/test_options.py): the modes compiled out are not asked
 * for, and the rsqrt bound is the one of the rsqrt path built.
 *
 * The harness is test code: it may use double and stdio; csrc/ may not.
 */
#include <float.h>
#include <math.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "pf.h"
#include "pf_attitude.h"
#include "pf_calib.h"
#include "pf_paper.h"
#include "pf_robust.h"
#include "pf_robust_tick.h"

/* pf_rsqrtf's documented bound, relative, in units of FLT_EPSILON (pf_math.h). */
#if PF_RSQRT_INTEGER
#define PF_FUZZ_RSQRT_TOL 0.52
#else
#define PF_FUZZ_RSQRT_TOL 0.75
#endif
#include "pf_calib_imu.h"
#include "pf_paper.h"
#include "pf_robust.h"

/* PF_FUZZ_CANARY: every invariant check fails. Built only by the test that
 * proves the checks run on the corpus (tests/test_fuzz.py). */
#ifdef PF_FUZZ_CANARY
#define PF_FUZZ_NORM_TOL (-1.0)
#else
#define PF_FUZZ_NORM_TOL 1.0e-5
#endif

/* A read-out's |q|^2 within this of 1: its normalisation is one
 * reciprocal square root (within 0.75 FLT_EPSILON) of |q|^2 summed in float
 * (2 FLT_EPSILON) and four products rounded to float (each 0.5), about 4.5
 * FLT_EPSILON in all; the integer read-out rounds its Q30 result once. */
#ifdef PF_FUZZ_CANARY
#define PF_FUZZ_READOUT_N2_TOL (-1.0)
#else
#define PF_FUZZ_READOUT_N2_TOL (8.0 * FLT_EPSILON)
#endif

/* The float and the integer read-out, per component: each within 2^-20 of
 * the exact one (the bound of tests/c_vectors.py's READOUT_TOL), so within
 * 2^-19 of each other, where the integer one's Q24 rates (2^-25 rad/s
 * rounding, times the prediction time) stay below that: prediction times
 * up to PF_FUZZ_READOUT_LEAD_S. */
#define PF_FUZZ_READOUT_DIFF 1.9073486328125e-06
#define PF_FUZZ_READOUT_LEAD_S 1.0f

#define CHECK(cond, ...)                                                                    \
    do {                                                                                    \
        if (!(cond)) {                                                                      \
            fprintf(stderr, "fuzz_pf invariant failed (%s:%d): %s\n  ", __FILE__, __LINE__, \
                    #cond);                                                                 \
            fprintf(stderr, __VA_ARGS__);                                                   \
            fprintf(stderr, "\n");                                                          \
            abort();                                                                        \
        }                                                                                   \
    } while (0)

/* ---- byte cursor -------------------------------------------------------- */

typedef struct {
    const uint8_t *p;
    size_t n, i;
} cursor_t;

static int more(const cursor_t *c)
{
    return c->i < c->n;
}

static uint8_t u8(cursor_t *c)
{
    return (c->i < c->n) ? c->p[c->i++] : 0u;
}

static uint16_t u16(cursor_t *c)
{
    uint16_t hi = u8(c);
    return (uint16_t)((hi << 8) | u8(c));
}

static uint32_t u32(cursor_t *c)
{
    uint32_t v = u16(c);
    return (v << 16) | u16(c);
}

static float bits_float(uint32_t u)
{
    float f;
    memcpy(&f, &u, sizeof f);
    return f;
}

static uint32_t float_bits(float f)
{
    uint32_t u;
    memcpy(&u, &f, sizeof u);
    return u;
}

static const float edge[] = {
    0.0f, -0.0f, 1.0f, -1.0f, 2.0f, 0.5f, 9.80665f, -9.80665f, 0.005f, 0.001f, 1.0e-3f,
    3.14159265f, 1.57079633f, -1.57079633f, 1.5697963f, 1.0e-5f, 1.0e-7f, 1.0e-20f, 1.0e-30f,
    1.0e-38f, 1.0e-45f, FLT_MIN, FLT_EPSILON, 1.0e3f, 1.0e6f, 1.0e10f, 1.0e19f, 3.0e19f,
    1.0e30f, FLT_MAX, -FLT_MAX, INFINITY, -INFINITY, NAN, -NAN, 4096.0f, -4096.0f, 2047.0f,
    -2048.0f, 32767.0f, -32768.0f, 54.2f, 0.99999994f, 1.00000012f, 1.0e-4f, 0.0349066f,
    100.0f, 3600.0f, 4.0e9f, 16777216.0f,
};
#define N_EDGE (sizeof edge / sizeof edge[0])

/* One float: tag < 96 an edge value, < 192 a small value (int8 / 16), else
 * the raw bit pattern of the next four bytes. */
static float f32(cursor_t *c)
{
    uint8_t t = u8(c);
    if (t < 96u) {
        return edge[t % N_EDGE];
    }
    if (t < 192u) {
        return (float)(int8_t)u8(c) * 0.0625f;
    }
    return bits_float(u32(c));
}

static pf_vec3_t vec3(cursor_t *c)
{
    float x = f32(c), y = f32(c);
    return pf_vec3(x, y, f32(c));
}

/* ---- checks --------------------------------------------------------------- */

static int finite_q(pf_quat_t q)
{
    return isfinite(q.w) && isfinite(q.x) && isfinite(q.y) && isfinite(q.z);
}

static int finite_v(pf_vec3_t v)
{
    return isfinite(v.x) && isfinite(v.y) && isfinite(v.z);
}

static double norm_q(pf_quat_t q)
{
    return sqrt((double)q.w * q.w + (double)q.x * q.x + (double)q.y * q.y + (double)q.z * q.z);
}

static void check_unit(pf_quat_t q, const char *what)
{
    double n = norm_q(q);
    CHECK(finite_q(q) && fabs(n - 1.0) <= PF_FUZZ_NORM_TOL, "%s: q = [%a %a %a %a], |q| - 1 = %g",
          what, (double)q.w, (double)q.x, (double)q.y, (double)q.z, n - 1.0);
}

static int same_q(pf_quat_t a, pf_quat_t b)
{
    return float_bits(a.w) == float_bits(b.w) && float_bits(a.x) == float_bits(b.x) &&
           float_bits(a.y) == float_bits(b.y) && float_bits(a.z) == float_bits(b.z);
}

static int st_update(pf_status_t s)
{
    return s == PF_OK || s == PF_E_GYR || s == PF_E_ACC || s == PF_E_MAG ||
           s == PF_E_MAG_PARALLEL;
}

static int st_imu(pf_status_t s)
{
    return s == PF_OK || s == PF_E_GYR || s == PF_E_ACC;
}

/* ---- the state invariants ---------------------------------------------------- */

static float half_dt(const pf_fusion_t *f)
{
#if PF_FUSION_ROBUST
    if (f->mode == PF_FUSION_MODE_ROBUST) return f->m.robust.coef.half_dt_s;
#endif
#if PF_FUSION_PAPER
    return f->m.paper.coef.half_dt_s;
#else
    return f->m.robust.coef.half_dt_s;
#endif
}

#if PF_FUSION_ROBUST
/* How one step may change a counter: `ok` lists the allowed values. */
static int one_of(uint32_t v, uint32_t a, uint32_t b, uint32_t c, uint32_t d)
{
    return v == a || v == b || v == c || v == d;
}

/* The robust state: finite, consistent, counters within their limits; with
 * prev (the state before one update), each counter moved as one step may
 * move it: saturating counts by one up, a reset, a set to the limit. */
static void check_robust(const pf_robust_t *r, const pf_robust_t *prev, const char *what)
{
    const pf_robust_coef_t *c = &r->coef;
    const pf_robust_state_t *s = &r->state;
    /* what the steps integrate and the supervisor's estimates: always
     * finite (head_n saturates at a large finite value) */
    const float fl[] = { s->bias.x, s->bias.y, s->bias.z, s->corr.x, s->corr.y, s->corr.z,
                         s->acc_tick.x, s->acc_tick.y, s->acc_tick.z, s->q_lp.w, s->q_lp.x,
                         s->q_lp.y, s->q_lp.z, s->lpx, s->lpy, s->g2, s->h_ref, s->v_ref,
                         s->h_new, s->v_new, s->head_rate, s->scale, s->sr_x, s->sr_y,
                         s->sr_pow, s->mag_delay, s->delay_pow, s->rest_n, s->head_n,
                         s->beta, s->b_w, s->acc_dev, s->acc_noise, s->mag_dev2 };
    /* gains and the |a| gate: >= 0, and +Inf only as the overflow of an
     * extreme parameter (a time constant below 1e-38 s, acc_reject beyond
     * 1e19), which the steps take as an unlimited gain (the increment's
     * clamp) or no gate; never NaN */
    const float gain[] = { s->k_acc_g, s->k_acc_w, s->k_head, c->acc_hi, c->acc_lo,
                           c->tick_s };
    const uint32_t known = PF_ATT_TILT | PF_ATT_HEADING | PF_ATT_REF | PF_ROBUST_REST |
                           PF_ROBUST_ACC_DIST | PF_ROBUST_MAG_DIST | PF_ROBUST_GREF |
                           PF_ROBUST_MAG_DUE | PF_ROBUST_GYR_SAT | PF_ROBUST_SAT_SEEN |
                           PF_ROBUST_NO_BIAS | PF_ROBUST_HEAD_OFF | PF_ROBUST_HEAD_HALF |
                           PF_ROBUST_STILL;
    float clip, tick_s = 2.0f * c->half_dt_s * (float)PF_ROBUST_SLOW;
    size_t k;
    memcpy(&clip, &c->bias_clip, sizeof clip);
    for (k = 0; k < sizeof fl / sizeof fl[0]; ++k) {
        CHECK(isfinite(fl[k]), "%s: robust state field %u not finite (%a)", what, (unsigned)k,
              (double)fl[k]);
    }
    for (k = 0; k < sizeof gain / sizeof gain[0]; ++k) {
        CHECK(gain[k] >= 0.0f, "%s: robust gain / gate %u is %a", what, (unsigned)k,
              (double)gain[k]);
    }
    CHECK(fabsf(s->bias.x) <= clip && fabsf(s->bias.y) <= clip && fabsf(s->bias.z) <= clip,
          "%s: bias beyond its clip %g", what, (double)clip);
    CHECK(s->g2 >= 0.0f && c->acc_lo <= c->acc_hi, "%s: |a| gate g2 %g lo %g hi %g", what,
          (double)s->g2, (double)c->acc_lo, (double)c->acc_hi);
    /* the gyro model and the loops' speed-up within their bounds */
    CHECK(fabsf(s->scale) <= PF_SCALE_MAX && s->mag_delay >= 0.0f &&
              s->mag_delay <= PF_DELAY_MAX_S && s->sr_pow >= 0.0f && s->delay_pow >= 0.0f &&
              s->rest_n >= 0.0f && s->acc_dev >= 0.0f && s->acc_noise >= 0.0f,
          "%s: gyro model scale %g delay %g pow %g %g rest_n %g acc dev %g noise %g", what,
          (double)s->scale, (double)s->mag_delay, (double)s->sr_pow, (double)s->delay_pow,
          (double)s->rest_n, (double)s->acc_dev, (double)s->acc_noise);
    CHECK(s->beta >= 1.0f && s->beta <= PF_BOOST_MAX && s->b_w >= 0.0f && s->b_w <= 1.0f,
          "%s: speed-up %g, b %g", what, (double)s->beta, (double)s->b_w);
    /* the heading gain: k_mag at least (times the speed-up; at half gain
     * divided by the disturbance's size, at most PF_MAG_DEV_MAX, also when
     * the stuck test then turned the correction off), at most one over a
     * tick (of the init's period, also after steps with their own) after a
     * fast start */
    CHECK(s->mag_dev2 >= 0.0f && s->mag_dev2 <= PF_MAG_DEV_MAX, "%s: mag_dev2 %g", what,
          (double)s->mag_dev2);
    {
        float lo = (s->flags & (PF_ROBUST_HEAD_HALF | PF_ROBUST_HEAD_OFF))
                       ? c->k_mag / PF_MAG_DEV_MAX * 0.9999f
                       : c->k_mag;
        CHECK(!(s->k_head < lo) && (s->k_head <= c->k_mag * PF_BOOST_MAX * 1.0001f ||
                                    s->k_head * tick_s <= 1.0001f),
              "%s: k_head %g (k_mag %g)", what, (double)s->k_head, (double)c->k_mag);
    }
    CHECK((s->flags & ~known) == 0u, "%s: unknown flags %#x", what, (unsigned)s->flags);
    CHECK(!(s->flags & PF_ATT_HEADING) || (s->flags & PF_ATT_TILT), "%s: heading without tilt",
          what);
    CHECK(!(s->flags & PF_ATT_REF) || (s->flags & PF_ATT_HEADING),
          "%s: field reference without heading", what);
    CHECK(!((s->flags & PF_ROBUST_HEAD_OFF) && (s->flags & PF_ROBUST_HEAD_HALF)),
          "%s: heading gain both off and half", what);
    CHECK(s->tick < PF_ROBUST_SLOW, "%s: tick %u", what, (unsigned)s->tick);
    CHECK(s->n_mag_ok <= c->n_mag_ok && s->n_mag_new <= c->n_mag_new &&
              s->n_mag_rej <= c->n_mag_max && s->n_rest <= c->n_rest &&
              s->n_head_hold <= c->n_head_hold,
          "%s: a counter beyond its limit: mag_ok %u/%u mag_new %u/%u mag_rej "
          "%u/%u rest %u/%u head_hold %u/%u",
          what, s->n_mag_ok, c->n_mag_ok, s->n_mag_new, c->n_mag_new, s->n_mag_rej,
          c->n_mag_max, s->n_rest, c->n_rest, s->n_head_hold, c->n_head_hold);
    if (prev != 0) {
        const pf_robust_state_t *p = &prev->state;
        uint32_t rej2 = (p->n_mag_rej > 2u) ? p->n_mag_rej - 2u : 0u;
        CHECK(s->tick == p->tick || s->tick == ((p->tick + 1u) & (PF_ROBUST_SLOW - 1u)),
              "%s: tick %u -> %u", what, p->tick, s->tick);
        CHECK(one_of(s->n_mag_ok, p->n_mag_ok, p->n_mag_ok + 1u, 0u, c->n_mag_ok),
              "%s: n_mag_ok %u -> %u", what, p->n_mag_ok, s->n_mag_ok);
        CHECK(one_of(s->n_mag_new, p->n_mag_new, p->n_mag_new + 1u, 0u, 0u),
              "%s: n_mag_new %u -> %u", what, p->n_mag_new, s->n_mag_new);
        CHECK(one_of(s->n_mag_rej, p->n_mag_rej, p->n_mag_rej + 1u, rej2, 0u),
              "%s: n_mag_rej %u -> %u", what, p->n_mag_rej, s->n_mag_rej);
        CHECK(one_of(s->n_rest, p->n_rest, p->n_rest + 1u, 0u, 0u), "%s: n_rest %u -> %u", what,
              p->n_rest, s->n_rest);
        CHECK(one_of(s->n_mag_stuck, p->n_mag_stuck, p->n_mag_stuck + 1u, 0u, 0u),
              "%s: n_mag_stuck %u -> %u", what, p->n_mag_stuck, s->n_mag_stuck);
        CHECK(one_of(s->n_head_hold, p->n_head_hold, p->n_head_hold ? p->n_head_hold - 1u : 0u,
                     c->n_head_hold, 0u),
              "%s: n_head_hold %u -> %u", what, p->n_head_hold, s->n_head_hold);
        /* a rest needs the rest test's whole window */
        CHECK(!(s->flags & PF_ROBUST_REST) || (p->flags & PF_ROBUST_REST) ||
                  s->n_rest >= c->n_rest,
              "%s: rest after %u of %u rest-like ticks", what, s->n_rest, c->n_rest);
    }
}
#endif

#if PF_FUSION_ROBUST
/* A read-out q of a unit state attitude: finite, |q|^2 within
 * PF_FUZZ_READOUT_N2_TOL of 1. */
static void check_readout_unit(pf_quat_t q, const char *what, const char *which)
{
    double n2 = (double)q.w * q.w + (double)q.x * q.x + (double)q.y * q.y + (double)q.z * q.z;
    CHECK(finite_q(q) && fabs(n2 - 1.0) <= PF_FUZZ_READOUT_N2_TOL,
          "%s: %s = [%a %a %a %a], |q|^2 - 1 = %g", what, which, (double)q.w, (double)q.x,
          (double)q.y, (double)q.z, n2 - 1.0);
}

/* Both read-outs of the robust state r (pf_robust_quat_out and its integer
 * twin, in every build): unit for a unit state q; the state's q, bit for
 * bit, when the prediction time is not positive; within
 * PF_FUZZ_READOUT_DIFF of each other for prediction times up to
 * PF_FUZZ_READOUT_LEAD_S. Returns the build's (pf_fusion_quat's). */
static pf_quat_t check_robust_readout(const pf_robust_t *r, const char *what)
{
    pf_quat_t qs = r->state.q, qf = pf_robust_quat_out(r), qx = pf_robust_fx_quat_out(r);
    /* half the prediction time, as the read-outs compute it */
    float lead_half = r->coef.delay_half_s - 0.5f * r->coef.half_dt_s;
    if (finite_q(qs) && fabs(norm_q(qs) - 1.0) <= 1.0e-5) {
        check_readout_unit(qf, what, "pf_robust_quat_out");
        check_readout_unit(qx, what, "pf_robust_fx_quat_out");
    }
    if (!(lead_half > 0.0f)) {
        CHECK(same_q(qf, qs) && same_q(qx, qs),
              "%s: prediction time %a s, but a read-out is not the state's q", what,
              2.0 * (double)lead_half);
    } else if (lead_half <= 0.5f * PF_FUZZ_READOUT_LEAD_S) {
        CHECK(fabs((double)qf.w - qx.w) <= PF_FUZZ_READOUT_DIFF &&
                  fabs((double)qf.x - qx.x) <= PF_FUZZ_READOUT_DIFF &&
                  fabs((double)qf.y - qx.y) <= PF_FUZZ_READOUT_DIFF &&
                  fabs((double)qf.z - qx.z) <= PF_FUZZ_READOUT_DIFF,
              "%s: read-outs apart: float [%a %a %a %a], integer [%a %a %a %a]; q [%a %a %a %a] "
              "gyr %a %a %a bias %a %a %a scale %a lead %a s",
              what, (double)qf.w, (double)qf.x, (double)qf.y, (double)qf.z, (double)qx.w,
              (double)qx.x, (double)qx.y, (double)qx.z, (double)qs.w, (double)qs.x, (double)qs.y,
              (double)qs.z, (double)r->state.gyr.x, (double)r->state.gyr.y,
              (double)r->state.gyr.z, (double)r->state.bias.x, (double)r->state.bias.y,
              (double)r->state.bias.z, (double)r->state.scale, 2.0 * (double)lead_half);
    }
#if PF_FIXED
    return qx;
#else
    return qf;
#endif
}
#endif

/* The filter's accessors: pf_fusion_quat_state is the mode's q,
 * pf_fusion_quat the build's read-out of it (check_robust_readout). */
static void check_readout(const pf_fusion_t *f, const char *what)
{
    pf_quat_t qs = pf_fusion_quat_state(f), q = pf_fusion_quat(f), want;
#if PF_FUSION_ROBUST
    if (f->mode == PF_FUSION_MODE_ROBUST) {
        CHECK(same_q(qs, f->m.robust.state.q), "%s: pf_fusion_quat_state is not the robust q",
              what);
        want = check_robust_readout(&f->m.robust, what);
    } else
#endif
    {
#if PF_FUSION_PAPER
        CHECK(same_q(qs, f->m.paper.state.q), "%s: pf_fusion_quat_state is not the paper q", what);
#endif
        want = qs;
    }
    CHECK(same_q(q, want), "%s: pf_fusion_quat is not the build's read-out", what);
}

/* The mode's state after init, an update or set_quat (prev: the filter
 * before one update, or NULL). */
static void check_state(const pf_fusion_t *f, const pf_fusion_t *prev, const char *what)
{
    uint32_t fl = pf_fusion_flags(f);
    check_readout(f, what);
#if PF_FUSION_ROBUST
    if (f->mode == PF_FUSION_MODE_ROBUST) {
        check_robust(&f->m.robust, prev ? &prev->m.robust : 0, what);
        return;
    }
#endif
    (void)prev;
    CHECK((fl & ~(uint32_t)(PF_ATT_TILT | PF_ATT_HEADING | PF_ATT_REF)) == 0u &&
              (!(fl & PF_ATT_HEADING) || (fl & PF_ATT_TILT)),
          "%s: paper flags %#x", what, (unsigned)fl);
}

/* ---- target 0: the filter --------------------------------------------------- */

#define BATCH_MAX 64u

typedef struct {
    pf_fusion_t start;            /* state before the recorded rows */
    pf_paper_t start_paper;       /* the direct paper filter then */
    uint32_t n;
    float gyr[3u * BATCH_MAX], acc[3u * BATCH_MAX], mag[3u * BATCH_MAX];
    uint8_t mag_new[BATCH_MAX];
    float q[4u * BATCH_MAX];      /* per-sample results */
    int8_t st[BATCH_MAX];
    int all_mag;                  /* every row 9-axis so far */
    int no_mag;                   /* every row 6-axis so far */
} batch_t;

static void put3(float *dst, pf_vec3_t v)
{
    dst[0] = v.x;
    dst[1] = v.y;
    dst[2] = v.z;
}

/* Replays the recorded rows through pf_fusion_update_batch from the saved
 * state and compares with the per-sample run, row by row, bit for bit. Three
 * mask forms are exercised: explicit mask, NULL mask (all 9-axis), NULL mag. */
static void batch_flush(batch_t *b, const pf_fusion_t *now)
{
    float q[4u * BATCH_MAX];
    int8_t st[BATCH_MAX];
    pf_fusion_t f;
    uint32_t i;
    if (b->n == 0u) {
        return;
    }
    memcpy(&f, &b->start, sizeof f);
    if (b->no_mag) {
        pf_fusion_update_batch(&f, b->n, b->gyr, b->acc, 0, 0, q, st);
    } else if (b->all_mag) {
        pf_fusion_update_batch(&f, b->n, b->gyr, b->acc, b->mag, 0, q, st);
    } else {
        pf_fusion_update_batch(&f, b->n, b->gyr, b->acc, b->mag, b->mag_new, q, st);
    }
    for (i = 0u; i < b->n; ++i) {
        CHECK(st[i] == b->st[i], "batch row %u: status %d, per-sample %d", i, st[i], b->st[i]);
        CHECK(memcmp(&q[4u * i], &b->q[4u * i], 4u * sizeof(float)) == 0,
              "batch row %u: quaternion differs from the per-sample path", i);
    }
    CHECK(same_q(pf_fusion_quat(&f), pf_fusion_quat(now)) && pf_fusion_flags(&f) == pf_fusion_flags(now), "batch end state differs");
    /* again with every per-sample output: the same rows, and the last
     * row's flags, bias and linear acceleration are the state's */
    {
        static uint32_t fo[BATCH_MAX];
        static float bo[3u * BATCH_MAX], lo[3u * BATCH_MAX];
        uint32_t k = b->n - 1u;
        pf_vec3_t bias, lin;
        memcpy(&f, &b->start, sizeof f);
        pf_fusion_update_batch_ex(&f, b->n, b->gyr, b->acc, b->no_mag ? 0 : b->mag,
                                  b->all_mag ? 0 : b->mag_new, 0, q, st, fo, bo, lo);
        for (i = 0u; i < b->n; ++i) {
            CHECK(st[i] == b->st[i] && memcmp(&q[4u * i], &b->q[4u * i], 4u * sizeof(float)) == 0,
                  "batch_ex row %u differs from the per-sample path", i);
        }
        bias = pf_fusion_bias(&f);
        lin = pf_fusion_lin_acc(&f, pf_vec3(b->acc[3u * k], b->acc[3u * k + 1u], b->acc[3u * k + 2u]));
#if PF_FUSION_ROBUST
        if (f.mode == PF_FUSION_MODE_ROBUST) {
            /* the robust mode's own accessor is the dispatch's */
            pf_vec3_t r = pf_robust_lin_acc(&f.m.robust, pf_vec3(b->acc[3u * k], b->acc[3u * k + 1u],
                                                                  b->acc[3u * k + 2u]));
            CHECK(memcmp(&r, &lin, sizeof r) == 0, "pf_robust_lin_acc differs from pf_fusion_lin_acc");
        }
#endif
        CHECK(fo[k] == pf_fusion_flags(now) && memcmp(&bo[3u * k], &bias, sizeof bias) == 0 &&
              (memcmp(&lo[3u * k], &lin, sizeof lin) == 0 || (lin.x != lin.x && lo[3u * k] != lo[3u * k])),
              "batch_ex outputs are not the state after the last row");
    }
#if !PF_FIXED && PF_FUSION_PAPER
    if (b->start.mode == PF_FUSION_MODE_PAPER) {
        /* the paper mode's own batch from the direct filter's saved state */
        pf_paper_t pp = b->start_paper;
        pf_paper_update_batch(&pp, b->n, b->gyr, b->acc, b->no_mag ? 0 : b->mag,
                              (b->no_mag || b->all_mag) ? 0 : b->mag_new, q, st);
        CHECK(memcmp(q, b->q, 16u * b->n) == 0 && memcmp(st, b->st, b->n) == 0 &&
              memcmp(&pp, &now->m.paper, sizeof pp) == 0, "pf_paper_update_batch differs");
    }
#endif
    b->n = 0u;
}

static void batch_start(batch_t *b, const pf_fusion_t *f)
{
    memcpy(&b->start, f, sizeof *f);
#if PF_FUSION_PAPER
    if (f->mode == PF_FUSION_MODE_PAPER) {
        memcpy(&b->start_paper, &f->m.paper, sizeof b->start_paper);
    }
#endif
    b->n = 0u;
    b->all_mag = 1;
    b->no_mag = 1;
}

static void batch_record(batch_t *b, pf_fusion_t *f, pf_vec3_t g, pf_vec3_t a, pf_vec3_t m,
                         int use_mag, pf_status_t st)
{
    uint32_t i = b->n;
    put3(&b->gyr[3u * i], g);
    put3(&b->acc[3u * i], a);
    put3(&b->mag[3u * i], m);
    b->mag_new[i] = (uint8_t)(use_mag ? 1u + (i & 7u) : 0u); /* any non-zero means new */
    b->q[4u * i] = pf_fusion_quat(f).w;
    b->q[4u * i + 1u] = pf_fusion_quat(f).x;
    b->q[4u * i + 2u] = pf_fusion_quat(f).y;
    b->q[4u * i + 3u] = pf_fusion_quat(f).z;
    b->st[i] = (int8_t)st;
    b->all_mag &= use_mag;
    b->no_mag &= !use_mag;
    if (++b->n == BATCH_MAX) {
        batch_flush(b, f);
        batch_start(b, f);
    }
}

/* The filter through its mode's own API, beside pf_fusion.c's dispatch. */
typedef struct {
    uint32_t mode; /* the mode, or 99: pf_fusion_init refused the mode (defaults) */
    pf_paper_t paper;
    pf_robust_t robust;
} direct_t;

static pf_status_t direct_init(direct_t *d, const pf_fusion_params_t *p)
{
    d->mode = 99u;
#if PF_FUSION_PAPER
    if (p->mode == PF_FUSION_MODE_PAPER) {
        d->mode = p->mode;
        return pf_paper_init(&d->paper, p->dt_s, &p->paper);
    }
#endif
#if PF_FUSION_ROBUST
    if (p->mode == PF_FUSION_MODE_ROBUST) {
        d->mode = p->mode;
        return pf_robust_init(&d->robust, p->dt_s, &p->robust);
    }
#endif
    return PF_E_PARAM;
}

static pf_status_t direct_update(direct_t *d, pf_vec3_t g, pf_vec3_t a, pf_vec3_t m, int use_mag)
{
    if (d->mode == 99u) {
        return PF_OK; /* not compared */
    }
    if (d->mode == PF_FUSION_MODE_ROBUST) {
#if PF_FIXED
        return pf_robust_fx_update(&d->robust, g, a, m, use_mag);
#else
        return pf_robust_update(&d->robust, g, a, m, use_mag);
#endif
    }
#if PF_FIXED
    if (!use_mag) return pf_paper_fx_update_imu(&d->paper, g, a);
    if (d->paper.state.flags & PF_ATT_REF) return pf_paper_fx_update(&d->paper, g, a, m);
    return pf_paper_update(&d->paper, g, a, m);
#else
    return use_mag ? pf_paper_update(&d->paper, g, a, m) : pf_paper_update_imu(&d->paper, g, a);
#endif
}

/* direct_update with a period per sample: the mode's own _dt step (the
 * integer one where pf_fusion.c takes it). In the float build the robust
 * step is also run as its contract states it, pf_robust_update with
 * pf_robust_coef_dt's coefficients for the call and the init's after, on a
 * copy: the same status and bytes. */
static pf_status_t direct_update_dt(direct_t *d, pf_vec3_t g, pf_vec3_t a, pf_vec3_t m,
                                    int use_mag, float dt)
{
    if (d->mode == 99u) {
        return PF_OK; /* not compared */
    }
    if (d->mode == PF_FUSION_MODE_ROBUST) {
#if PF_FIXED
        return pf_robust_fx_update_dt(&d->robust, g, a, m, use_mag, dt);
#else
        static pf_robust_t twin;
        pf_status_t st, st_twin;
        memcpy(&twin, &d->robust, sizeof twin);
        st_twin = pf_robust_coef_dt(&twin.coef, dt);
        if (st_twin == PF_OK) {
            twin.state.b_w = pf_robust_b(&twin.coef, &twin.state);
            st_twin = pf_robust_update(&twin, g, a, m, use_mag);
        }
        memcpy(&twin.coef, &d->robust.coef, sizeof twin.coef);
        twin.state.b_w = pf_robust_b(&twin.coef, &twin.state);
        st = pf_robust_update_dt(&d->robust, g, a, m, use_mag, dt);
        CHECK(st == st_twin && memcmp(&twin, &d->robust, sizeof twin) == 0,
              "pf_robust_update_dt (status %d) is not pf_robust_coef_dt + pf_robust_update "
              "(status %d), period %a", st, st_twin, (double)dt);
        return st;
#endif
    }
#if PF_FIXED
    if (!use_mag || (d->paper.state.flags & PF_ATT_REF)) {
        return pf_paper_fx_update_dt(&d->paper, g, a, m, use_mag, dt);
    }
#endif
    return pf_paper_update_dt(&d->paper, g, a, m, use_mag, dt);
}

static void direct_check(const direct_t *d, const pf_fusion_t *f, pf_status_t want,
                         pf_status_t got, const char *what)
{
    int same;
    if (d->mode == 99u) return;
    CHECK(want == got, "%s: the mode's API gave status %d, the dispatch %d", what, got, want);
    same = f->mode == d->mode;
#if PF_FUSION_PAPER
    if (same && d->mode == PF_FUSION_MODE_PAPER) {
        same = memcmp(&f->m.paper, &d->paper, sizeof d->paper) == 0;
    }
#endif
#if PF_FUSION_ROBUST
    if (same && d->mode == PF_FUSION_MODE_ROBUST) {
        same = memcmp(&f->m.robust, &d->robust, sizeof d->robust) == 0;
    }
#endif
    CHECK(same, "%s: the mode's API and the dispatch hold different states", what);
}

static void fuzz_params(cursor_t *c, pf_fusion_params_t *p)
{
    pf_fusion_params_t d = PF_FUSION_PARAMS_DEFAULT;
    uint8_t sel = u8(c);
    *p = d;
    p->mode = (sel & 1u) ? PF_FUSION_MODE_ROBUST : PF_FUSION_MODE_PAPER; /* either may be left out */
    if (sel & 2u) p->dt_s = f32(c);
#if PF_FUSION_PAPER
    if (sel & 4u) p->paper.alpha = f32(c);
    if (sel & 8u) p->paper.inclination_rad = f32(c);
#else
    if (sel & 4u) (void)f32(c);
    if (sel & 8u) (void)f32(c);
#endif
    if (sel & 16u) p->mode = u8(c); /* unknown modes too */
#if PF_FUSION_ROBUST
    if (sel & 32u) {
        /* robust fields: a mask of which of the 14 to replace */
        uint16_t m = u16(c);
        float *fields[13];
        int k;
        fields[0] = &p->robust.tau_acc_s;
        fields[1] = &p->robust.tau_mag_s;
        fields[2] = &p->robust.acc_reject;
        fields[3] = &p->robust.gyr_range_rad_s;
        fields[4] = &p->robust.mag_reject;
        fields[5] = &p->robust.mag_reject_max_s;
        fields[6] = &p->robust.mag_new_s;
        fields[7] = &p->robust.rest_gyr_rad_s;
        fields[8] = &p->robust.rest_acc;
        fields[9] = &p->robust.rest_min_s;
        fields[10] = &p->robust.tau_bias_rest_s;
        fields[11] = &p->robust.tau_bias_motion_s;
        fields[12] = &p->robust.bias_clip_rad_s;
        for (k = 0; k < 13; ++k) {
            if (m & (1u << k)) *fields[k] = f32(c);
        }
        /* bit 15 (13 and 14 stay unread: committed reproducers set them) */
        if (m & 0x8000u) p->robust.sensor_delay_s = f32(c);
    }
#endif
}

/* A plausible sample: a pose given by a quaternion from the cursor (or the
 * last one), gravity and a dipping field rotated into the body frame, plus
 * small perturbations. Reaches the filter's normal paths (rest detection,
 * disturbance rejection) that raw floats rarely hit. */
static void plausible(cursor_t *c, pf_quat_t *pose, pf_vec3_t *g, pf_vec3_t *a, pf_vec3_t *m)
{
    uint8_t t = u8(c);
    pf_quat_t inv;
    if (t & 1u) {
        pf_quat_t r = pf_quat((float)(int8_t)u8(c), (float)(int8_t)u8(c),
                              (float)(int8_t)u8(c), (float)(int8_t)u8(c));
        if (pf_quat_dot(r, r) > 0.0f) *pose = pf_quat_normalize(r);
    }
    inv = pf_quat_conj(*pose);
    *g = pf_vec3((float)(int8_t)u8(c) * 1.0e-3f, (float)(int8_t)u8(c) * 1.0e-3f,
                 (float)(int8_t)u8(c) * 1.0e-3f);
    *a = pf_quat_rotate(inv, pf_vec3(0.0f, 0.0f, 9.80665f));
    *m = pf_quat_rotate(inv, pf_vec3(0.0f, 29.2f, -45.6f));
    if (t & 2u) *a = pf_vec3_add(*a, pf_vec3_scale(vec3(c), 0.01f)); /* shake, or a glitch */
    if (t & 4u) *m = pf_vec3_add(*m, pf_vec3_scale(vec3(c), 0.1f));  /* iron, or a glitch */
    if (t & 8u) *a = pf_vec3_scale(*a, 1.0f + (float)(int8_t)u8(c) * 0.02f); /* 0..3.5 g */
}

static void fuzz_fusion(cursor_t *c)
{
    static pf_fusion_t f;   /* static: the harness's state, not the library's */
    static batch_t b;
    static direct_t d;
    pf_fusion_params_t p;
    pf_status_t st;
    pf_quat_t pose = pf_quat_identity();
    pf_vec3_t g = pf_vec3(0.0f, 0.0f, 0.0f), a = pf_vec3(0.0f, 0.0f, 9.80665f),
              m = pf_vec3(0.0f, 29.2f, -45.6f);
    int use_mag = 1;
    uint32_t steps = 0u;

    fuzz_params(c, &p);
    memset(&f, 0, sizeof f);
    memset(&d, 0, sizeof d);
    st = pf_fusion_init(&f, &p);
    CHECK(st == PF_OK || st == PF_E_PARAM ||
          (st == PF_E_SLOW && p.mode == PF_FUSION_MODE_ROBUST &&
           (pf_fusion_flags(&f) & PF_FUSION_FLAG_NO_BIAS)),
          "init status %d", st);
    check_unit(pf_fusion_quat(&f), "after init");
    direct_check(&d, &f, st, direct_init(&d, &p), "init");
    {
        float hdt = half_dt(&f);
        CHECK((PF_FUSION_ROBUST && f.mode == PF_FUSION_MODE_ROBUST) ||
                  (PF_FUSION_PAPER && f.mode == PF_FUSION_MODE_PAPER),
              "init: mode %u", (unsigned)f.mode);
        CHECK(isfinite(hdt) && hdt >= 0.0f, "init: half_dt_s %g", (double)hdt);
    }
    check_state(&f, 0, "after init");
    batch_start(&b, &f);

    while (more(c) && steps < 20000u) {
        uint8_t op = u8(c);
        uint32_t reps = 1u, r;
        switch (op & 7u) {
        case 0: g = vec3(c); break;                       /* new gyro only */
        case 1: a = vec3(c); break;                       /* new accelerometer only */
        case 2: m = vec3(c); break;                       /* new magnetometer only */
        case 3: g = vec3(c); a = vec3(c); m = vec3(c); break;
        case 4: plausible(c, &pose, &g, &a, &m); break;
        case 5: reps = 1u + (uint32_t)u16(c) % 2000u; break; /* hold the sample (stuck sensor) */
        case 6: {                                         /* set_quat */
            pf_quat_t q0 = pf_fusion_quat(&f), qs;
            float w = f32(c), x = f32(c), y = f32(c);
            qs = pf_quat(w, x, y, f32(c));
            batch_flush(&b, &f);
            st = pf_fusion_set_quat(&f, qs);
            CHECK(st == PF_OK || st == PF_E_PARAM, "set_quat status %d", st);
            if (d.mode != 99u) {
                direct_check(&d, &f, st, d.mode == PF_FUSION_MODE_ROBUST
                                             ? pf_robust_set_quat(&d.robust, qs)
                                             : pf_paper_set_quat(&d.paper, qs), "set_quat");
            }
            if (st != PF_OK) CHECK(same_q(q0, pf_fusion_quat(&f)), "set_quat refused but changed q");
            check_unit(pf_fusion_quat(&f), "after set_quat");
            check_state(&f, 0, "after set_quat");
            batch_start(&b, &f);
            continue;
        }
        default: use_mag = !use_mag; break;               /* toggle 9 / 6 axis */
        }
        for (r = 0u; r < reps && steps < 20000u; ++r, ++steps) {
            pf_quat_t q0 = pf_fusion_quat(&f);
            pf_fusion_t prev = f;
            if (use_mag) {
                st = pf_fusion_update(&f, g, a, m);
                CHECK(st_update(st), "update status %d", st);
            } else {
                st = pf_fusion_update_imu(&f, g, a);
                CHECK(st_imu(st), "update_imu status %d", st);
            }
            check_unit(pf_fusion_quat(&f), use_mag ? "after update" : "after update_imu");
            check_state(&f, &prev, use_mag ? "after update" : "after update_imu");
            if (st == PF_E_GYR) CHECK(same_q(q0, pf_fusion_quat(&f)), "E_GYR but the attitude moved");
            if (!finite_v(g)) CHECK(st == PF_E_GYR, "non-finite gyro gave status %d", st);
            CHECK(finite_v(pf_fusion_bias(&f)), "bias not finite");
            direct_check(&d, &f, st, direct_update(&d, g, a, use_mag ? m : a, use_mag), "update");
            batch_record(&b, &f, g, a, m, use_mag, st);
        }
    }
    batch_flush(&b, &f);
}

/* ---- target 5: the attitude kernels of pf_attitude.h -------------------- */

/* |v|^2 computed as the kernels do (float), and whether it is usable. */
static int usable_n2(float n2)
{
    return n2 >= 1.0e-30f && isfinite(n2);
}

static void fuzz_attitude(cursor_t *c)
{
    pf_vec3_t v = vec3(c), u = pf_vec3(7.0f, 7.0f, 7.0f);
    float w = f32(c), x = f32(c), y = f32(c);
    pf_quat_t q = pf_quat(w, x, y, f32(c)), out = pf_quat(7.0f, 7.0f, 7.0f, 7.0f), r;
    float hx = f32(c), hy = f32(c);
    uint32_t flags = (uint32_t)u8(c), f0 = flags;
    int ok = pf_att_unit(v, &u);
    pf_status_t st;
    /* pf_att_unit: accepted exactly when finite with 1e-30 <= |v|^2 < Inf */
    CHECK(ok == (finite_v(v) && usable_n2(pf_vec3_dot(v, v))), "att_unit(%a %a %a) = %d",
          (double)v.x, (double)v.y, (double)v.z, ok);
    if (ok) {
        double n = sqrt((double)u.x * u.x + (double)u.y * u.y + (double)u.z * u.z);
        CHECK(finite_v(u) && fabs(n - 1.0) < 1.0e-5, "att_unit not unit");
        /* pf_att_to_up turns it onto +z (or, pointing down, half a turn about x) */
        r = pf_att_to_up(u);
        check_unit(r, "att_to_up");
        {
            pf_vec3_t z = pf_quat_rotate(r, u);
            CHECK(fabs((double)z.z - 1.0) < 1.0e-5 || u.z < -0.999f, "att_to_up misses +z");
        }
    } else {
        CHECK(u.x == 7.0f && u.y == 7.0f && u.z == 7.0f, "att_unit refused but wrote u");
    }
    /* pf_att_matrix: orthonormal for a unit q */
    if (finite_q(q) && fabs(norm_q(q) - 1.0) < 1.0e-6) {
        pf_mat3_t m = pf_att_matrix(q);
        const pf_vec3_t *row[3];
        int i, j;
        row[0] = &m.r0;
        row[1] = &m.r1;
        row[2] = &m.r2;
        for (i = 0; i < 3; ++i) {
            for (j = 0; j < 3; ++j) {
                double dot = (double)row[i]->x * row[j]->x + (double)row[i]->y * row[j]->y +
                             (double)row[i]->z * row[j]->z;
                CHECK(fabs(dot - (i == j ? 1.0 : 0.0)) < 1.0e-5, "att_matrix not orthonormal");
            }
        }
    }
    /* pf_att_heading: the horizontal field turned onto +y */
    if (isfinite(hx) && isfinite(hy) && usable_n2(hx * hx + hy * hy) &&
        fabs(hx) < 1.0e18f && fabs(hy) < 1.0e18f) {
        pf_quat_t h = pf_att_heading(hx, hy);
        double n = sqrt((double)hx * hx + (double)hy * hy);
        check_unit(h, "att_heading");
        if (hy / n > -0.999) {
            pf_vec3_t t = pf_quat_rotate(h, pf_vec3(hx, hy, 0.0f));
            CHECK(fabs((double)t.x) < 1.0e-5 * n && fabs((double)t.y - n) < 1.0e-5 * n,
                  "att_heading(%a, %a) misses +y", (double)hx, (double)hy);
        }
    }
    /* pf_att_set_quat */
    st = pf_att_set_quat(q, &out, &flags);
    if (finite_q(q) && usable_n2(pf_quat_dot(q, q))) {
        CHECK(st == PF_OK, "att_set_quat refused a usable q");
        check_unit(out, "att_set_quat");
        CHECK(flags == (f0 | PF_ATT_TILT | PF_ATT_HEADING), "att_set_quat flags");
    } else {
        CHECK(st == PF_E_PARAM && flags == f0 && out.w == 7.0f && out.x == 7.0f,
              "att_set_quat took an unusable q");
    }
}

/* ---- target 8: the filter with a period per sample ---------------------------- */

/* pf_fusion_update_dt / _imu_dt with fuzzed periods (0, negative, NaN, Inf,
 * denormal, huge and plausible ones): a period not finite or <= 0 gives
 * PF_E_PARAM and leaves the state bit-identical; any other gives a status
 * of pf_fusion_update / _imu and a unit attitude; each row, replayed from the
 * state before it through pf_fusion_update_batch_dt, gives the same bits, and
 * the mode's own API on a filter of its own the same status and state. */
static void fuzz_fusion_dt(cursor_t *c)
{
    static pf_fusion_t f, before;
    static direct_t d;
    pf_fusion_params_t p;
    pf_status_t st;
    pf_quat_t pose = pf_quat_identity();
    pf_vec3_t g = pf_vec3(0.0f, 0.0f, 0.0f), a = pf_vec3(0.0f, 0.0f, 9.80665f),
              m = pf_vec3(0.0f, 29.2f, -45.6f);
    uint32_t steps = 0u;
    float dt = 0.005f;

    fuzz_params(c, &p);
    st = pf_fusion_init(&f, &p);
    CHECK(st == PF_OK || st == PF_E_PARAM ||
          (st == PF_E_SLOW && p.mode == PF_FUSION_MODE_ROBUST &&
           (pf_fusion_flags(&f) & PF_FUSION_FLAG_NO_BIAS)),
          "init status %d", st);
    direct_check(&d, &f, st, direct_init(&d, &p), "init");
    while (more(c) && steps < 20000u) {
        uint8_t op = u8(c);
        int use_mag = (op & 8u) != 0u, ok_dt;
        float q[4], fa[3], fg[3], fm[3];
        int8_t st_b;
        uint8_t nw = 1u;
        switch (op & 7u) {
        case 0: g = vec3(c); break;
        case 1: a = vec3(c); break;
        case 2: m = vec3(c); break;
        case 3: dt = f32(c); break;                          /* any bits */
        case 4: dt = 0.005f * (1.0f + (float)(int8_t)u8(c) / 128.0f); break; /* jitter */
        default: plausible(c, &pose, &g, &a, &m); break;
        }
        ok_dt = isfinite(dt) && dt > 0.0f;
        memcpy(&before, &f, sizeof f);
        st = use_mag ? pf_fusion_update_dt(&f, g, a, m, dt) : pf_fusion_update_imu_dt(&f, g, a, dt);
        if (!ok_dt) {
            CHECK(st == PF_E_PARAM, "period %a: status %d", (double)dt, st);
            CHECK(memcmp(&before, &f, sizeof f) == 0, "period %a refused but the state changed",
                  (double)dt);
        } else {
            CHECK(use_mag ? st_update(st) : st_imu(st), "update_dt status %d", st);
            check_unit(pf_fusion_quat(&f), "after update_dt");
            check_state(&f, &before, "update_dt");
        }
        direct_check(&d, &f, st, direct_update_dt(&d, g, a, use_mag ? m : a, use_mag, dt),
                     "update_dt");
        put3(fg, g);
        put3(fa, a);
        put3(fm, m);
        pf_fusion_update_batch_dt(&before, 1u, fg, fa, use_mag ? fm : 0, use_mag ? &nw : 0, &dt,
                                  q, &st_b);
        CHECK(st_b == (int8_t)st && memcmp(&before, &f, sizeof f) == 0 &&
              same_q(pf_quat(q[0], q[1], q[2], q[3]), pf_fusion_quat(&f)),
              "update_batch_dt differs from update_dt (period %a)", (double)dt);
        ++steps;
    }
}

/* ---- target 1: the equations one by one --------------------------------- */

static void fuzz_equations(cursor_t *c)
{
    while (more(c)) {
        uint8_t op = u8(c);
        switch (op % 7u) {
        case 0: {
            float w = f32(c), x = f32(c), y = f32(c);
            pf_quat_t q = pf_quat(w, x, y, f32(c));
            pf_vec3_t g = vec3(c);
            float h = f32(c);
            pf_quat_t r = pf_paper_gyro_step(q, g, h);
            /* unit in, finite rate and step: unit out up to rounding */
            if (finite_q(q) && fabs(norm_q(q) - 1.0) < 1.0e-6 && finite_v(g) && isfinite(h)) {
                CHECK(finite_q(r) && fabs(norm_q(r) - 1.0) < 1.0e-5, "gyro_step not unit");
            }
            break;
        }
        case 1: {
            float s = f32(c), co = f32(c);
            pf_paper_ref_t r = pf_paper_ref_from_dip(s, co);
            if (isfinite(s) && isfinite(co) && co > 1.0e-3f && fabs((double)s * s + (double)co * co - 1.0) < 1e-6) {
                CHECK(isfinite(r.dy) && isfinite(r.dz) && isfinite(r.ey) && isfinite(r.ez),
                      "ref_from_dip(%g, %g) not finite", (double)s, (double)co);
            }
            break;
        }
        case 2: {
            pf_vec3_t a = vec3(c), m = vec3(c);
            float incl = f32(c);
            pf_paper_ref_t ref = pf_paper_ref_from_dip(0.8433914f, 0.5372996f);
            pf_quat_t q = pf_quat(7.0f, 7.0f, 7.0f, 7.0f), q0 = q;
            pf_status_t st;
            if (isfinite(incl) && fabsf(incl) < 1.5f) {
                ref = pf_paper_ref_from_dip(sinf(incl), cosf(incl));
            }
            st = pf_paper_accmag(a, m, &ref, &q);
            CHECK(st == PF_OK || st == PF_E_ACC || st == PF_E_MAG || st == PF_E_MAG_PARALLEL,
                  "accmag status %d", st);
            if (st == PF_OK) check_unit(q, "accmag");
            else CHECK(same_q(q, q0), "accmag failed but wrote q_out");
            break;
        }
        case 3: {
            pf_vec3_t a = vec3(c);
            pf_quat_t q = pf_quat(7.0f, 7.0f, 7.0f, 7.0f), q0 = q;
            pf_status_t st = pf_att_tilt(a, &q);
            CHECK(st == PF_OK || st == PF_E_ACC, "acc_tilt status %d", st);
            if (st == PF_OK) check_unit(q, "acc_tilt");
            else CHECK(same_q(q, q0), "acc_tilt failed but wrote q_out");
            break;
        }
        case 4: {
            float w = f32(c), x = f32(c), y = f32(c);
            pf_quat_t q1 = pf_quat(w, x, y, f32(c));
            pf_quat_t q2, r;
            float al;
            w = f32(c); x = f32(c); y = f32(c);
            q2 = pf_quat(w, x, y, f32(c));
            al = f32(c);
            r = pf_paper_interp(q1, q2, al);
            if (finite_q(q1) && finite_q(q2) && fabs(norm_q(q1) - 1.0) < 1e-6 &&
                fabs(norm_q(q2) - 1.0) < 1e-6 && al >= 0.0f && al <= 1.0f) {
                check_unit(r, "interp");
            }
            break;
        }
        case 5: {
            float w = f32(c), x = f32(c), y = f32(c);
            pf_quat_t q = pf_quat(w, x, y, f32(c));
            pf_euler_t e = pf_euler_from_quat(q), ex = pf_euler_fx_from_quat(q);
            float hd = pf_euler_heading(q), hx = pf_euler_fx_heading(q);
            if (finite_q(q) && fabs(norm_q(q) - 1.0) < 1e-5) {
                const float pi = 3.14159274f; /* float(pi), rounded up */
                CHECK(isfinite(e.roll_rad) && isfinite(e.pitch_rad) && isfinite(e.yaw_rad),
                      "euler not finite");
                CHECK(fabsf(e.roll_rad) <= pi && fabsf(e.yaw_rad) <= pi &&
                      fabsf(e.pitch_rad) <= 0.5f * pi, "euler out of range");
                CHECK(isfinite(hd) && hd >= 0.0f && hd <= 2.0f * pi, "heading %g", (double)hd);
                /* the integer conversion: finite and in range for a unit q too */
                CHECK(isfinite(ex.roll_rad) && isfinite(ex.pitch_rad) && isfinite(ex.yaw_rad) &&
                      fabsf(ex.roll_rad) <= pi && fabsf(ex.yaw_rad) <= pi &&
                      fabsf(ex.pitch_rad) <= 0.5f * pi, "fixed-point euler");
                CHECK(isfinite(hx) && hx >= 0.0f && hx < 2.0f * pi, "fixed-point heading %g",
                      (double)hx);
            }
            break;
        }
        default: {
            float y = f32(c), x = f32(c);
            float r = pf_atan2f(y, x);
            float s = pf_rsqrtf(x);
            {
                /* the integer atan2 on the bits as integers: within [-pi, pi] in Q29 */
                int32_t iy = (int32_t)(pf_float_bits(y) ^ 0x5a5a5a5au);
                int32_t ix = (int32_t)pf_float_bits(x);
                int32_t ia = pf_euler_fx_atan2(iy, ix);
                CHECK(ia >= -1686629714 && ia <= 1686629714, "fx_atan2(%ld, %ld) = %ld", (long)iy,
                      (long)ix, (long)ia);
            }
            if (isfinite(y) && isfinite(x)) {
                CHECK(isfinite(r) && fabsf(r) <= 3.14159274f, "atan2f(%a, %a) = %a", (double)y,
                      (double)x, (double)r);
                /* documented: atan2(+-0, +-0) = 0 (not C's +-pi for x = -0) */
                CHECK((x == 0.0f && y == 0.0f) ? r == 0.0f
                                               : fabs((double)r - atan2((double)y, (double)x)) <=
                                                     2.0e-6 + 1e-7,
                      "atan2f(%a, %a) error", (double)y, (double)x);
            }
            if (isfinite(x) && x >= FLT_MIN) {
                double ex = 1.0 / sqrt((double)x);
                CHECK(fabs((double)s - ex) <= PF_FUZZ_RSQRT_TOL * ex * FLT_EPSILON, "rsqrtf(%a) = %a",
                      (double)x, (double)s);
            }
            break;
        }
        }
    }
}

/* ---- target 2: sensor register bursts into the filter -------------------- */

static void fuzz_sensors(cursor_t *c)
{
    static pf_fusion_t f;
    pf_fusion_params_t p = PF_FUSION_PARAMS_DEFAULT;
    pf_mpu6050_scale_t is;
    pf_hmc5883l_scale_t ms;
    pf_mag_scale_t qs;
    pf_status_t st;
    uint8_t cfg = u8(c), id[3];
    uint32_t steps = 0u;

    st = pf_mpu6050_scale_init(&is, (pf_mpu6050_gyro_fs_t)(cfg & 7u),
                               (pf_mpu6050_accel_fs_t)((cfg >> 3) & 7u));
    CHECK(st == PF_OK || st == PF_E_SENSOR_PARAM, "mpu scale_init %d", st);
    CHECK(st == PF_OK || ((cfg & 7u) > 3u || ((cfg >> 3) & 7u) > 3u), "valid setting refused");
    st = pf_hmc5883l_scale_init(&ms, (pf_hmc5883l_gain_t)(u8(c) & 15u));
    CHECK(st == PF_OK || st == PF_E_SENSOR_PARAM, "hmc scale_init %d", st);
    CHECK(isfinite(is.gyr_rad_s_per_lsb) && isfinite(is.acc_m_s2_per_lsb) &&
          isfinite(ms.mag_ut_per_lsb), "scale not finite");
    st = pf_mpu6050_check_id(u8(c));
    CHECK(st == PF_OK || st == PF_E_SENSOR_ID, "mpu check_id %d", st);
    id[0] = u8(c);
    id[1] = u8(c);
    id[2] = u8(c);
    st = pf_hmc5883l_check_id(id);
    CHECK(st == PF_OK || st == PF_E_SENSOR_ID, "hmc check_id %d", st);
    CHECK((st == PF_OK) == (id[0] == 'H' && id[1] == '4' && id[2] == '3'), "hmc id mismatch");
    {
        uint8_t k = u8(c), ctl = 0u;
        st = pf_qmc5883l_scale_init(&qs, (pf_qmc5883l_range_t)(k & 3u));
        CHECK((st == PF_OK) == ((k & 3u) < 2u) && isfinite(qs.mag_ut_per_lsb), "qmc scale_init");
        st = pf_qmc5883l_control_1((pf_qmc5883l_rate_t)(k & 7u), (pf_qmc5883l_range_t)((k >> 3) & 3u),
                                   (pf_qmc5883l_osr_t)((k >> 5) & 7u), &ctl);
        CHECK(st == PF_OK || st == PF_E_SENSOR_PARAM, "qmc control_1 %d", st);
        CHECK((ctl & 3u) == 1u, "qmc control_1 not continuous");
        st = pf_qmc5883l_check_id(k);
        CHECK((st == PF_OK) == (k == 0xFFu), "qmc id");
        CHECK(pf_mpu6050_gyro_lsb_per_dps((pf_mpu6050_gyro_fs_t)(k & 7u)) >= 0.0f &&
              pf_mpu6050_accel_lsb_per_g((pf_mpu6050_accel_fs_t)(k & 7u)) >= 0.0f &&
              pf_hmc5883l_lsb_per_gauss((pf_hmc5883l_gain_t)(k & 15u)) >= 0.0f &&
              pf_hmc5883l_rate_hz((pf_hmc5883l_rate_t)(k & 15u)) >= 0.0f &&
              pf_qmc5883l_lsb_per_gauss((pf_qmc5883l_range_t)(k & 3u)) >= 0.0f &&
              pf_qmc5883l_rate_hz((pf_qmc5883l_rate_t)(k & 7u)) >= 0.0f, "tables");
        {
            /* the DLPF delays over k's settings 0..7 and values across the
             * uint32 range: finite, >= 0, 0 outside the data sheet's 0..6 */
            const uint32_t cfgs[4] = { k & 7u, k, ((uint32_t)k << 24) | k, ~(uint32_t)k };
            int i;
            for (i = 0; i < 4; ++i) {
                float dg = pf_mpu6050_gyro_delay_s(cfgs[i]), da = pf_mpu6050_accel_delay_s(cfgs[i]);
                CHECK(isfinite(dg) && dg >= 0.0f && isfinite(da) && da >= 0.0f &&
                          (cfgs[i] < 7u || (dg == 0.0f && da == 0.0f)),
                      "DLPF_CFG %lu: delays %a %a", (unsigned long)cfgs[i], (double)dg, (double)da);
            }
        }
    }

#if PF_FUSION_PAPER && PF_FUSION_ROBUST
    p.mode = (cfg & 0x40u) ? PF_FUSION_MODE_ROBUST : PF_FUSION_MODE_PAPER;
#endif
    st = pf_fusion_init(&f, &p);
    CHECK(st == PF_OK, "default init %d", st);

    while (more(c) && steps++ < 4000u) {
        uint8_t buf[14], mbuf[6];
        pf_mpu6050_sample_t s;
        pf_hmc5883l_sample_t hs;
        pf_mpu6050_raw_t raw;
        pf_status_t sm;
        uint8_t op = u8(c);
        size_t k;
        for (k = 0; k < sizeof buf; ++k) buf[k] = u8(c);
        if (op & 1u) {
            /* a glitched read: the same burst with a few bits flipped */
            buf[u8(c) % 14u] ^= u8(c);
        }
        pf_mpu6050_parse_raw(buf, &raw);
        st = pf_mpu6050_parse(buf, &is, &s);
        CHECK(st == PF_OK || st == PF_E_SENSOR_SATURATED, "mpu parse %d", st);
        CHECK(finite_v(s.acc_m_s2) && finite_v(s.gyr_rad_s) && isfinite(s.temp_degc),
              "mpu sample not finite");
        CHECK((st == PF_E_SENSOR_SATURATED) == (s.saturated != 0u), "saturation flags");
        CHECK(memcmp(&raw, &s.raw, sizeof raw) == 0, "parse_raw differs from parse");
        if (op & 2u) {
            for (k = 0; k < sizeof mbuf; ++k) mbuf[k] = u8(c);
            sm = pf_hmc5883l_parse(mbuf, &ms, &hs);
            CHECK(sm == PF_OK || sm == PF_E_MAG_OVERFLOW || sm == PF_E_SENSOR_RANGE,
                  "hmc parse %d", sm);
            CHECK((sm == PF_OK) == finite_v(hs.mag_ut), "hmc NaN iff unusable");
            CHECK(sm == PF_OK || (isnan(hs.mag_ut.x) && isnan(hs.mag_ut.y) && isnan(hs.mag_ut.z)),
                  "unusable sample not NaN on every axis");
            st = pf_fusion_update(&f, s.gyr_rad_s, s.acc_m_s2, hs.mag_ut);
            CHECK(st_update(st), "update status %d", st);
            if (sm != PF_OK) CHECK(st == PF_E_MAG || st == PF_E_ACC, "NaN field gave %d", st);
        } else if (op & 8u) {
            uint8_t qst = u8(c);
            for (k = 0; k < sizeof mbuf; ++k) mbuf[k] = u8(c);
            sm = pf_qmc5883l_parse(mbuf, qst, &qs, &hs);
            CHECK(sm == PF_OK || sm == PF_E_MAG_OVERFLOW, "qmc parse %d", sm);
            CHECK((sm == PF_OK) == finite_v(hs.mag_ut), "qmc NaN iff unusable");
            CHECK(sm == PF_OK || (qst & PF_QMC5883L_STATUS_OVL) != 0u ||
                  hs.raw[0] == -32768 || hs.raw[0] == 32767 || hs.raw[1] == -32768 ||
                  hs.raw[1] == 32767 || hs.raw[2] == -32768 || hs.raw[2] == 32767,
                  "qmc overflow without cause");
            st = pf_fusion_update(&f, s.gyr_rad_s, s.acc_m_s2, hs.mag_ut);
            CHECK(st_update(st), "update status %d", st);
        } else {
            st = pf_fusion_update_imu(&f, s.gyr_rad_s, s.acc_m_s2);
            CHECK(st_imu(st) && st != PF_E_GYR, "update_imu status %d", st);
        }
        check_unit(pf_fusion_quat(&f), "sensor path");
        check_state(&f, 0, "sensor path");
        if (op & 4u) {
            pf_euler_t e = pf_euler_from_quat(pf_fusion_quat(&f));
            CHECK(isfinite(e.roll_rad) && isfinite(e.pitch_rad) && isfinite(e.yaw_rad) &&
                  isfinite(pf_euler_heading(pf_fusion_quat(&f))), "euler of the filter's attitude");
        }
    }
}

/* ---- target 3: gyro bias calibration ------------------------------------- */

static void fuzz_calib_gyro(cursor_t *c)
{
    static pf_calib_gyro_t cg;
    pf_calib_gyro_params_t p = PF_CALIB_GYRO_PARAMS_DEFAULT;
    pf_calib_gyro_result_t r;
    pf_status_t st;
    uint8_t sel = u8(c);
    int16_t s[3] = { 0, 0, 0 };
    uint32_t total = 0u;
    if (sel & 1u) p.fs_sel = u8(c);
    if (sel & 2u) p.max_std_dps = f32(c);
    if (sel & 4u) p.min_samples = u32(c) % 100000u;
    st = pf_calib_gyro_init(&cg, &p);
    CHECK(st == PF_OK || st == PF_E_CALIB_PARAM, "gyro init %d", st);
    CHECK(isfinite(pf_calib_gyro_gain(p.fs_sel)), "gyro_gain");

    while (more(c)) {
        uint8_t op = u8(c);
        uint32_t reps = 1u, k;
        if (op & 1u) {
            s[0] = (int16_t)u16(c);
            s[1] = (int16_t)u16(c);
            s[2] = (int16_t)u16(c);
        } else if (op & 2u) {
            s[u8(c) % 3u] = (int16_t)(s[0] + (int8_t)u8(c));
        }
        if (op & 4u) reps = 1u + (uint32_t)u16(c) * 2u; /* up to 131071: reaches FULL */
        for (k = 0u; k < reps && total < 200000u; ++k, ++total) {
            st = pf_calib_gyro_add(&cg, s[0], s[1], s[2]);
            CHECK(st == PF_OK || st == PF_E_CALIB_OVERFLOW || st == PF_E_CALIB_FULL,
                  "gyro add %d", st);
            CHECK(cg.n <= PF_CALIB_GYRO_MAX_SAMPLES, "gyro n %u", cg.n);
        }
        if (op & 8u) {
            memset(&r, 0x5a, sizeof r);
            st = pf_calib_gyro_solve(&cg, &r);
            CHECK(st == PF_OK || st == PF_E_CALIB_FEW || st == PF_E_CALIB_MOTION ||
                      st == PF_E_CALIB_STUCK,
                  "gyro solve %d", st);
            if (st == PF_OK) {
                pf_vec3_t v;
                CHECK(finite_v(r.bias_lsb) && finite_v(r.std_lsb) && isfinite(r.gain_rad_s_lsb) &&
                      r.gain_rad_s_lsb > 0.0f && r.n >= 2u, "gyro result not finite");
                v = pf_calib_gyro_apply(&r, s[0], s[1], s[2]);
                CHECK(finite_v(v), "gyro apply not finite");
                {
                    /* the stored (affine) form gives the same values (+0 and -0 alike:
                 * M's zero entries add a zero of either sign) */
                    pf_calib_affine_t af;
                    pf_vec3_t w;
                    pf_calib_affine_from_gyro(&r, &af);
                    w = pf_calib_affine_apply(&af, pf_vec3((float)s[0], (float)s[1], (float)s[2]));
                    CHECK(v.x == w.x && v.y == w.y && v.z == w.z, "affine gyro apply differs");
                }
            }
        }
    }
}

/* ---- target 4: field fits ------------------------------------------------- */

static void check_quality(const pf_calib_quality_t *q, const char *what)
{
    CHECK(isfinite(q->rms_pct) && isfinite(q->coverage) && isfinite(q->mean_dir) &&
          isfinite(q->condition) && isfinite(q->rms_linear_pct),
          "%s: quality not finite (rms %g cov %g mean %g cond %g lin %g)", what,
          (double)q->rms_pct, (double)q->coverage, (double)q->mean_dir, (double)q->condition,
          (double)q->rms_linear_pct);
}

/* 1 when c = W (m + o) cannot overflow: every |W_ij (m_j + o_j)| summed in
 * double stays below a quarter of FLT_MAX (a huge sample may overflow
 * legitimately; the invariant is that parameters are finite). */
static int apply_bounded(pf_vec3_t m, pf_vec3_t o, const float w[3][3])
{
    float d[3];
    int i, j;
    d[0] = m.x + o.x;
    d[1] = m.y + o.y;
    d[2] = m.z + o.z;
    for (i = 0; i < 3; ++i) {
        double sum = 0.0;
        if (!isfinite(d[i])) return 0;
        for (j = 0; j < 3; ++j) sum += fabs((double)w[i][j] * (double)d[j]);
        if (!(sum < 0.25 * FLT_MAX)) return 0;
    }
    return 1;
}

/* The sphere fit's gains as a diagonal matrix, for apply_bounded. */
static const float (*g3(const pf_calib_sphere_t *sc))[3]
{
    static float w[3][3];
    memset(w, 0, sizeof w);
    w[0][0] = sc->gain.x;
    w[1][1] = sc->gain.y;
    w[2][2] = sc->gain.z;
    return (const float (*)[3])w;
}

static void fuzz_calib_fit(cursor_t *c)
{
    static pf_calib_fit_t fa;
    pf_calib_fit_params_t p = PF_CALIB_FIT_PARAMS_DEFAULT;
    pf_calib_solve_params_t sp = PF_CALIB_SOLVE_PARAMS_DEFAULT;
    pf_status_t st;
    uint8_t sel = u8(c);
    /* a generating ellipsoid, so that solves also succeed */
    pf_vec3_t o = pf_vec3(0.0f, 0.0f, 0.0f), gain = pf_vec3(1.0f, 1.0f, 1.0f);
    uint32_t total = 0u, rng = 12345u;

    if (sel & 1u) p.centre = vec3(c);
    if (sel & 2u) p.radius = f32(c);
    if (sel & 4u) p.reject = f32(c);
    if (sel & 8u) {
        o = pf_vec3_scale(vec3(c), 1.0f);
        gain = pf_vec3(1.0f + (float)(int8_t)u8(c) / 256.0f, 1.0f + (float)(int8_t)u8(c) / 256.0f,
                       1.0f + (float)(int8_t)u8(c) / 256.0f);
    }
    st = pf_calib_fit_init(&fa, &p);
    CHECK(st == PF_OK || st == PF_E_CALIB_PARAM, "fit init %d", st);

    while (more(c)) {
        uint8_t op = u8(c);
        uint32_t k, reps = 1u;
        pf_vec3_t m = pf_vec3(0.0f, 0.0f, 0.0f);
        switch (op & 3u) {
        case 0: m = vec3(c); break;               /* a raw sample */
        case 1:                                   /* points on the generating ellipsoid */
        case 2:
            reps = 1u + u8(c);
            break;
        default: {                                /* solve parameters */
            uint8_t ss = u8(c);
            if (ss & 1u) sp.field = f32(c);
            if (ss & 2u) sp.min_samples = u16(c);
            if (ss & 4u) sp.min_coverage = f32(c);
            if (ss & 8u) sp.max_condition = f32(c);
            if (ss & 16u) sp.iterations = u8(c);
            if (ss & 32u) sp.max_rms_pct = f32(c);
            reps = 0u;
            break;
        }
        }
        for (k = 0u; k < reps && total < 20000u; ++k, ++total) {
            if ((op & 3u) != 0u) {
                /* deterministic point on the unit sphere from an LCG, optionally
                 * restricted to a cap (op bit 2) to reach the coverage check */
                float u, v, z, r, x, y;
                rng = rng * 1664525u + 1013904223u;
                u = (float)(rng >> 8) * (1.0f / 16777216.0f);
                rng = rng * 1664525u + 1013904223u;
                v = (float)(rng >> 8) * (1.0f / 16777216.0f);
                z = (op & 4u) ? 1.0f - 0.2f * u : 2.0f * u - 1.0f;
                r = sqrtf(fmaxf(0.0f, 1.0f - z * z));
                x = r * cosf(6.2831853f * v);
                y = r * sinf(6.2831853f * v);
                m = pf_vec3(x / gain.x - o.x, y / gain.y - o.y, z / gain.z - o.z);
                if ((op & 3u) == 2u) m = pf_vec3_scale(m, 1000.0f); /* raw-count scale */
            }
            st = pf_calib_fit_add(&fa, m.x, m.y, m.z);
            CHECK(st == PF_OK || st == PF_E_CALIB_SAMPLE || st == PF_E_CALIB_OVERFLOW ||
                  st == PF_E_CALIB_FULL, "fit add %d", st);
        }
        if (op & 0x80u) {
            pf_calib_sphere_t sc;
            pf_calib_ellipsoid_t ec;
            float mom[PF_CALIB_NMOM];
            pf_calib_fit_moments(&fa, mom);
            st = pf_calib_sphere_solve(&fa, &sp, &sc);
            CHECK(st == PF_OK || st == PF_E_CALIB_PARAM || st == PF_E_CALIB_FEW ||
                  st == PF_E_CALIB_SINGULAR || st == PF_E_CALIB_SHAPE || st == PF_E_CALIB_COVERAGE ||
                  st == PF_E_CALIB_RESIDUAL,
                  "sphere solve %d", st);
            if (st == PF_OK) {
                CHECK(finite_v(sc.offset) && finite_v(sc.gain), "sphere: parameters not finite");
                CHECK(sc.gain.x > 0.0f && sc.gain.y > 0.0f && sc.gain.z > 0.0f,
                      "sphere: gain not positive");
                check_quality(&sc.quality, "sphere");
                CHECK(finite_v(pf_calib_sphere_apply(&sc, m)) || !apply_bounded(m, sc.offset, g3(&sc)),
                      "sphere apply of a sample within range not finite");
                {
                    pf_calib_affine_t af;
                    pf_vec3_t u = pf_calib_sphere_apply(&sc, m), w;
                    pf_calib_affine_from_sphere(&sc, &af);
                    w = pf_calib_affine_apply(&af, m);
                    CHECK(!finite_v(u) || (u.x == w.x && u.y == w.y && u.z == w.z),
                          "affine sphere apply differs");
                }
            }
            st = pf_calib_ellipsoid_solve(&fa, &sp, &ec);
            CHECK(st == PF_OK || st == PF_E_CALIB_PARAM || st == PF_E_CALIB_FEW ||
                  st == PF_E_CALIB_SINGULAR || st == PF_E_CALIB_SHAPE || st == PF_E_CALIB_COVERAGE ||
                  st == PF_E_CALIB_RESIDUAL,
                  "ellipsoid solve %d", st);
            if (st == PF_OK) {
                int i, j;
                CHECK(finite_v(ec.offset), "ellipsoid: offset not finite");
                for (i = 0; i < 3; ++i) {
                    for (j = 0; j < 3; ++j) CHECK(isfinite(ec.w[i][j]), "ellipsoid: W not finite");
                }
                CHECK(ec.w[0][0] > 0.0f && ec.w[1][1] > 0.0f && ec.w[2][2] > 0.0f,
                      "ellipsoid: W diagonal not positive");
                check_quality(&ec.quality, "ellipsoid");
                CHECK(finite_v(pf_calib_ellipsoid_apply(&ec, m)) || !apply_bounded(m, ec.offset, ec.w),
                      "ellipsoid apply of a sample within range not finite");
                {
                    pf_calib_affine_t af;
                    pf_vec3_t u = pf_calib_ellipsoid_apply(&ec, m), w;
                    pf_calib_affine_from_ellipsoid(&ec, &af);
                    w = pf_calib_affine_apply(&af, m);
                    CHECK(!finite_v(u) || (u.x == w.x && u.y == w.y && u.z == w.z),
                          "affine ellipsoid apply differs");
                }
            }
        }
    }
}

/* ---- target 6: the float build against the fixed build -------------------- */

/* A plausible sample period: 50 Hz to 2 kHz, and the odd ones in between. */
static float plausible_dt(cursor_t *c)
{
    static const float dts[] = { 0.005f, 0.01f, 0.02f, 0.001f, 0.0005f, 0.0025f, 0.0035f,
                                 1.0f / 285.714286f };
    return dts[u8(c) % (sizeof dts / sizeof dts[0])];
}

/* q_a and q_b within tol_deg of each other as rotations (q and -q alike):
 * the angle 4 atan2(|a - b|, |a + b|) of unit quaternions (b's sign
 * matched to a's), well conditioned at small angles, unlike acos(a . b). */
static int close_q(pf_quat_t a, pf_quat_t b, double tol_deg)
{
    double s = ((double)a.w * b.w + (double)a.x * b.x + (double)a.y * b.y + (double)a.z * b.z) < 0.0
                   ? -1.0 : 1.0;
    double dw = a.w - s * b.w, dx = a.x - s * b.x, dy = a.y - s * b.y, dz = a.z - s * b.z;
    double pw = a.w + s * b.w, px = a.x + s * b.x, py = a.y + s * b.y, pz = a.z + s * b.z;
    double ang = 4.0 * atan2(sqrt(dw * dw + dx * dx + dy * dy + dz * dz),
                             sqrt(pw * pw + px * px + py * py + pz * pz));
    return ang * (180.0 / 3.14159265358979323846) <= tol_deg;
}

/* Each build is within 1e-4 deg of the float64 reference per update where
 * the step is well conditioned (tests/test_fixed.py, test_robust_fixed.py).
 * The paper mode's corrections are ill-conditioned at two geometries, in
 * both builds alike: the 6-axis step when the measured gravity points
 * nearly down in the predicted attitude (the tilt correction's axis is
 * then the direction of a tiny horizontal part), and the 9-axis one when
 * acc and mag are nearly parallel (the plane normal of eq. (9)); rounding
 * is amplified by 1 / sin of the angle from the singular direction, so the
 * bound is scaled by sin(10 deg) / sin(angle) below 10 deg. And eq. (19)'s
 * hemisphere choice between q_gyr and q_am 180 deg apart (dot product
 * within 1e-3 of 0) may go either way in either build. */
#define PF_FUZZ_DIFF_DEG 2.0e-4

#if PF_FUSION_PAPER
#define PF_FUZZ_SIN10 0.17364817766693033

static double sin_angle(double ax, double ay, double az, double bx, double by, double bz)
{
    double cx = ay * bz - az * by, cy = az * bx - ax * bz, cz = ax * by - ay * bx;
    double n = sqrt((ax * ax + ay * ay + az * az) * (bx * bx + by * by + bz * bz));
    return (n > 0.0) ? sqrt(cx * cx + cy * cy + cz * cz) / n : 0.0;
}

static double cond(double s)
{
    return (s < PF_FUZZ_SIN10) ? PF_FUZZ_SIN10 / (s > 1e-12 ? s : 1e-12) : 1.0;
}
#endif

#if PF_FUSION_ROBUST
static void diff_robust(cursor_t *c)
{
    static pf_robust_t fl, fx;
    pf_robust_params_t p = PF_ROBUST_PARAMS_DEFAULT;
    pf_quat_t pose = pf_quat_identity();
    pf_vec3_t g, a, m;
    uint32_t steps = 0u;
    uint8_t sel = u8(c);
    float dt = plausible_dt(c);
    if (sel & 1u) p.acc_reject = 0.1f + (float)(u8(c) % 50u) * 0.02f;
    if (sel & 2u) p.mag_reject = (float)(u8(c) % 30u) * 0.01f;
    if (sel & 4u) p.tau_acc_s = 0.5f + (float)(u8(c) % 20u) * 0.5f;
    if (sel & 8u) p.rest_min_s = (float)(u8(c) % 8u) * 0.25f;
    if (sel & 16u) p.tau_bias_motion_s = 1.0f + (float)(u8(c) % 60u);
    {
        /* PF_E_SLOW: the tick too long for a short rest_min_s (0 included):
         * bias learning off, the filter otherwise as configured */
        pf_status_t st = pf_robust_init(&fl, dt, &p);
        CHECK(st == PF_OK || (st == PF_E_SLOW && (fl.state.flags & PF_ROBUST_NO_BIAS)),
              "diff: robust init %d", st);
    }
    while (more(c) && steps++ < 4000u) {
        uint8_t op = u8(c);
        int use_mag = (op & 1u) == 0u;
        uint32_t reps = 1u + (op >> 4), r;
        pf_status_t sa, sb;
        plausible(c, &pose, &g, &a, &m);
        if (op & 2u) g = pf_vec3_add(g, pf_vec3_scale(pf_vec3((float)(int8_t)u8(c),
                                                             (float)(int8_t)u8(c),
                                                             (float)(int8_t)u8(c)), 0.02f));
        for (r = 0u; r < reps; ++r) {
            uint32_t same = ~0u;
            /* |a|^2 against the gate: the integer step has it exactly, the
             * float one rounded, so within float rounding of either edge the
             * two may set the sample aside differently */
            double n2 = (double)a.x * a.x + (double)a.y * a.y + (double)a.z * a.z;
            double hi = (double)fl.coef.acc_hi * fl.state.g2, lo = (double)fl.coef.acc_lo * fl.state.g2;
            if (fabs(n2 - hi) <= 1e-6 * hi || fabs(n2 - lo) <= 1e-6 * lo) {
                same &= ~(uint32_t)PF_ROBUST_ACC_DIST;
            }
            fx = fl; /* the same state before each step */
            sa = pf_robust_update(&fl, g, a, m, use_mag);
            sb = pf_robust_fx_update(&fx, g, a, m, use_mag);
            CHECK(sa == sb, "diff robust: status float %d, fixed %d", sa, sb);
            CHECK(((fl.state.flags ^ fx.state.flags) & same) == 0u,
                  "diff robust: flags float %#x, fixed %#x", (unsigned)fl.state.flags,
                  (unsigned)fx.state.flags);
            CHECK(close_q(fl.state.q, fx.state.q, PF_FUZZ_DIFF_DEG),
                  "diff robust: attitudes apart: [%a %a %a %a] [%a %a %a %a]",
                  (double)fl.state.q.w, (double)fl.state.q.x, (double)fl.state.q.y,
                  (double)fl.state.q.z, (double)fx.state.q.w, (double)fx.state.q.x,
                  (double)fx.state.q.y, (double)fx.state.q.z);
            check_robust(&fx, 0, "diff robust, fixed");
            (void)check_robust_readout(&fl, "diff robust, float");
            (void)check_robust_readout(&fx, "diff robust, fixed");
        }
    }
}
#endif

#if PF_FUSION_PAPER
static void diff_paper(cursor_t *c)
{
    static pf_paper_t fl, fx;
    pf_paper_params_t p = PF_PAPER_PARAMS_DEFAULT;
    pf_quat_t pose = pf_quat_identity(), q0;
    double tol;
    pf_vec3_t g, a, m;
    uint32_t steps = 0u;
    uint8_t sel = u8(c);
    float dt = plausible_dt(c);
    p.alpha = (float)(1u + u8(c) % 100u) * 0.005f;
    if (sel & 1u) p.inclination_rad = 1.0017f;
    CHECK(pf_paper_init(&fl, dt, &p) == PF_OK, "diff: paper init");
    while (more(c) && steps++ < 4000u) {
        uint8_t op = u8(c);
        int use_mag = (op & 1u) == 0u;
        pf_status_t sa, sb;
        plausible(c, &pose, &g, &a, &m);
        if (op & 2u) g = pf_vec3_add(g, pf_vec3_scale(pf_vec3((float)(int8_t)u8(c),
                                                             (float)(int8_t)u8(c),
                                                             (float)(int8_t)u8(c)), 0.02f));
        fx = fl;
        q0 = fl.state.q;
        tol = PF_FUZZ_DIFF_DEG;
        if (finite_v(g) && finite_v(a) && pf_vec3_dot(a, a) > 1e-20f &&
            pf_vec3_dot(a, a) < 1e30f) {
            /* the conditioning of this step (see PF_FUZZ_DIFF_DEG) */
            pf_quat_t qg = pf_paper_gyro_step(q0, g, fl.coef.half_dt_s), qam;
            pf_vec3_t v = pf_quat_rotate(qg, pf_vec3_scale(a, pf_rsqrtf(pf_vec3_dot(a, a))));
            double sd = (v.z < 0.0f) ? sin_angle(v.x, v.y, v.z, 0.0, 0.0, -1.0) : 1.0;
            tol *= cond(sd);
            if (use_mag && finite_v(m) && (fl.state.flags & PF_ATT_HEADING)) {
                tol *= cond(sin_angle(a.x, a.y, a.z, m.x, m.y, m.z));
                if (pf_paper_accmag(a, m, &fl.state.ref, &qam) == PF_OK &&
                    fabs((double)pf_quat_dot(qg, qam)) < 1e-3) {
                    tol = 360.0; /* either hemisphere */
                }
            }
            if (fabs((double)pf_quat_dot(qg, pf_quat_mul(pf_att_to_up(v), qg))) < 1e-3) {
                tol = 360.0;
            }
        }
        /* A finite glitch beyond 16 g is no plausible input: the builds
         * must agree on status and flags and stay unit, not on the attitude
         * (the integer step keeps components within 2^-30 of the largest,
         * the float step keeps all of them, which the ill-conditioned
         * geometries above amplify). */
        if (finite_v(a) && !(pf_vec3_dot(a, a) < 256.0f * 9.80665f * 9.80665f)) {
            tol = 360.0;
        }
        if (use_mag) {
            sa = pf_paper_update(&fl, g, a, m);
            /* pf_fusion.c with PF_FIXED=1: the integer step once the field is known */
            sb = (fx.state.flags & PF_ATT_REF) ? pf_paper_fx_update(&fx, g, a, m)
                                               : pf_paper_update(&fx, g, a, m);
        } else {
            sa = pf_paper_update_imu(&fl, g, a);
            sb = pf_paper_fx_update_imu(&fx, g, a);
        }
        CHECK(sa == sb, "diff paper: status float %d, fixed %d", sa, sb);
        CHECK(fl.state.flags == fx.state.flags, "diff paper: flags");
        CHECK(close_q(fl.state.q, fx.state.q, tol),
              "diff paper (%s, step %u, status %d, alpha %g, dt %g): [%a %a %a %a] [%a %a %a %a]; "
              "gyr %a %a %a acc %a %a %a mag %a %a %a; before [%a %a %a %a]",
              use_mag ? "9-axis" : "6-axis", (unsigned)steps, sa, (double)p.alpha, (double)dt,
              (double)fl.state.q.w, (double)fl.state.q.x, (double)fl.state.q.y,
              (double)fl.state.q.z, (double)fx.state.q.w, (double)fx.state.q.x,
              (double)fx.state.q.y, (double)fx.state.q.z, (double)g.x, (double)g.y, (double)g.z,
              (double)a.x, (double)a.y, (double)a.z, (double)m.x, (double)m.y, (double)m.z,
              (double)q0.w, (double)q0.x, (double)q0.y, (double)q0.z);
        check_unit(fx.state.q, "diff paper, fixed");
    }
}
#endif

static void fuzz_differential(cursor_t *c)
{
    uint8_t which = u8(c);
#if PF_FUSION_ROBUST
    if ((which & 1u) || !PF_FUSION_PAPER) {
        diff_robust(c);
        return;
    }
#endif
#if PF_FUSION_PAPER
    diff_paper(c);
#endif
    (void)which;
}

/* ---- target 7: the robust counters at the edges of their ranges ---------- */

#if PF_FUSION_ROBUST
/* A counter value near an edge: 0, 1, the limit - 1, the limit (or a raw
 * value below it). */
static uint16_t edge16(cursor_t *c, uint16_t limit)
{
    uint8_t t = u8(c);
    switch (t & 3u) {
    case 0: return 0u;
    case 1: return (uint16_t)(limit ? 1u : 0u);
    case 2: return (uint16_t)(limit ? limit - 1u : 0u);
    default: return limit;
    }
}

/* A limit (coefficient) near the edges of uint16_t, or the one init gave. */
static uint16_t edge_limit(cursor_t *c, uint16_t given)
{
    static const uint16_t lim[] = { 0u, 1u, 2u, 65533u, 65534u, 65535u };
    uint8_t t = u8(c);
    return (t < 128u) ? given : lim[t % (sizeof lim / sizeof lim[0])];
}

/* The same for an 8-bit limit. */
static uint8_t edge_limit8(cursor_t *c, uint8_t given)
{
    static const uint8_t lim[] = { 0u, 1u, 2u, 253u, 254u, 255u };
    uint8_t t = u8(c);
    return (t < 128u) ? given : lim[t % (sizeof lim / sizeof lim[0])];
}

static void fuzz_counters(cursor_t *c)
{
    static pf_fusion_t f;
    pf_fusion_params_t p = PF_FUSION_PARAMS_DEFAULT;
    pf_robust_coef_t *k;
    pf_robust_state_t *s;
    pf_quat_t pose = pf_quat_identity();
    pf_vec3_t g, a, m;
    uint32_t steps = 0u;
    p.mode = PF_FUSION_MODE_ROBUST;
    p.dt_s = plausible_dt(c);
    CHECK(pf_fusion_init(&f, &p) == PF_OK, "counters: init");
    /* started: the first sample sets attitude, |g| and the field; two ticks
     * of it settle the supervisor's own references (|a| at the last tick) */
    plausible(c, &pose, &g, &a, &m);
    for (steps = 0u; steps < 2u * PF_ROBUST_SLOW + 1u; ++steps) {
        (void)pf_fusion_update(&f, g, a, m);
    }
    steps = 0u;
    k = &f.m.robust.coef;
    s = &f.m.robust.state;
    k->n_mag_max = edge_limit(c, k->n_mag_max);
    k->n_mag_new = edge_limit(c, k->n_mag_new);
    k->n_mag_ok = edge_limit8(c, k->n_mag_ok);
    k->n_rest = edge_limit(c, k->n_rest);
    if (u8(c) & 1u) k->n_head_hold = 255u;
    s->n_mag_ok = edge16(c, k->n_mag_ok);
    s->n_mag_new = edge16(c, k->n_mag_new);
    s->n_mag_rej = edge16(c, k->n_mag_max);
    s->n_rest = edge16(c, k->n_rest);
    s->n_head_hold = (uint8_t)(u8(c) % (k->n_head_hold + 1u));
    s->n_mag_stuck = u8(c);
    s->tick = (uint8_t)(u8(c) & (PF_ROBUST_SLOW - 1u));
    check_state(&f, 0, "counters at the edges");
    while (more(c) && steps < 20000u) {
        uint8_t op = u8(c);
        uint32_t reps = 1u + (uint32_t)u8(c) * 8u, r; /* up to 2041 samples, 255 ticks */
        int use_mag = (op & 1u) == 0u;
        plausible(c, &pose, &g, &a, &m);
        if (op & 2u) {
            /* turning (the candidate field counts only while turning) */
            g = pf_vec3(0.5f, -0.3f, 0.4f);
        }
        if (op & 4u) a = pf_vec3_scale(a, 2.5f); /* set aside by the |a| gate */
        if (op & 8u) m = pf_vec3_add(m, pf_vec3(25.0f, -10.0f, 5.0f)); /* a magnet */
        for (r = 0u; r < reps && steps < 20000u; ++r, ++steps) {
            pf_fusion_t prev = f;
            pf_status_t st = use_mag ? pf_fusion_update(&f, g, a, m) : pf_fusion_update_imu(&f, g, a);
            CHECK(st_update(st), "counters: status %d", st);
            check_unit(pf_fusion_quat(&f), "counters");
            check_state(&f, &prev, "counters");
        }
    }
}
#endif

/* ---- IMU calibration (first byte >= 250) ----------------------------------- */

static void fuzz_calib_imu(cursor_t *c)
{
    static pf_calib_imu_t ci;
    pf_calib_imu_params_t p = PF_CALIB_IMU_PARAMS_DEFAULT;
    pf_calib_imu_solve_params_t sp = PF_CALIB_IMU_SOLVE_PARAMS_DEFAULT;
    pf_calib_affine_t mag = { { 0.0f, 0.0f, 0.0f },
                              { { 1.0f, 0.0f, 0.0f }, { 0.0f, 1.0f, 0.0f }, { 0.0f, 0.0f, 1.0f } } };
    int16_t g[3] = { 40, -12, 7 }, a[3] = { 0, 0, 16384 }, m[3] = { 200, 0, -300 };
    uint8_t sel = u8(c);
    uint32_t total = 0u, rng = 777u, i;
    pf_status_t st;
    if (sel & 1u) p.dt_s = f32(c);
    if (sel & 2u) p.gyro_fs_sel = u8(c) % 5u;
    if (sel & 4u) p.accel_fs_sel = u8(c) % 5u;
    if (sel & 8u) p.still_dps = f32(c);
    if (sel & 16u) p.still_g = f32(c);
    if (sel & 32u) p.settle_s = f32(c);
    if (sel & 64u) p.min_pose_s = f32(c);
    if (sel & 128u) p.mag_reject = (int32_t)(int16_t)u16(c);
    st = pf_calib_imu_init(&ci, &p);
    CHECK(st == PF_OK || st == PF_E_CALIB_PARAM, "imu init %d", st);

    while (more(c)) {
        uint8_t op = u8(c);
        uint32_t k, reps = 1u;
        int16_t rate[3] = { 0, 0, 0 };
        switch (op & 7u) {
        case 0: for (i = 0; i < 3u; ++i) g[i] = (int16_t)u16(c); break;  /* raw gyro */
        case 1: for (i = 0; i < 3u; ++i) a[i] = (int16_t)u16(c); break;  /* raw accelerometer */
        case 2: for (i = 0; i < 3u; ++i) m[i] = (int16_t)u16(c); break;  /* raw magnetometer */
        case 3: reps = 1u + 4u * u8(c); break;                            /* rest, with noise */
        case 4:                                                           /* a turn */
            for (i = 0; i < 3u; ++i) rate[i] = (int16_t)(int8_t)u8(c);
            reps = 1u + u8(c);
            break;
        case 5: {                                                         /* solve parameters */
            uint8_t ss = u8(c);
            if (ss & 1u) sp.acc_field = f32(c);
            if (ss & 2u) sp.min_poses = u8(c);
            if (ss & 4u) sp.max_std_dps = f32(c);
            if (ss & 8u) sp.min_axis_coverage = f32(c);
            if (ss & 16u) sp.max_condition = f32(c);
            if (ss & 32u) sp.iterations = u8(c);
            if (ss & 64u) sp.mag_weight = f32(c);
            if (ss & 128u) sp.max_rms_deg = f32(c);
            reps = 0u;
            break;
        }
        case 6: mag.b = vec3(c); mag.m[0][0] = f32(c); reps = 0u; break;  /* mag calibration */
        default: g[u8(c) % 3u] = (u8(c) & 1u) ? 32767 : -32768; break;    /* a rail */
        }
        for (k = 0u; k < reps && total < 60000u; ++k, ++total) {
            int16_t gs[3], as[3];
            for (i = 0; i < 3u; ++i) { /* an LCG's noise of a few counts */
                int32_t v;
                rng = rng * 1664525u + 1013904223u;
                v = (int32_t)g[i] + (int32_t)rate[i] * 64 + (int32_t)((rng >> 28) & 7u) - 3;
                gs[i] = (int16_t)(v > 32767 ? 32767 : (v < -32768 ? -32768 : v));
                v = (int32_t)a[i] + (int32_t)((rng >> 20) & 15u) - 7;
                as[i] = (int16_t)(v > 32767 ? 32767 : (v < -32768 ? -32768 : v));
            }
            if (rate[0] | rate[1] | rate[2]) { /* the turn moves gravity a little */
                a[0] = (int16_t)(a[0] + rate[1] / 4);
                a[1] = (int16_t)(a[1] - rate[0] / 4);
            }
            st = pf_calib_imu_add(&ci, gs, as, (op & 8u) ? m : NULL);
            CHECK(st == PF_OK || st == PF_E_CALIB_OVERFLOW || st == PF_E_CALIB_FULL,
                  "imu add %d", st);
            CHECK(ci.n_pose <= PF_CALIB_IMU_MAX_POSES && ci.ring_n <= PF_CALIB_IMU_LAG,
                  "imu state: %u poses, ring %u", ci.n_pose, (unsigned)ci.ring_n);
        }
        if (op & 0x40u) { /* the poses and motions as the solve sees them */
            pf_calib_imu_pose_t ps;
            pf_calib_imu_motion_t mo;
            uint32_t np = 0u, nm = 0u;
            while (pf_calib_imu_pose(&ci, np, &ps)) {
                CHECK(isfinite(ps.acc[0]) && isfinite(ps.acc[1]) && isfinite(ps.acc[2]) &&
                      isfinite(ps.gyro_std) && ps.n >= 1u, "imu pose %u", np);
                ++np;
            }
            while (pf_calib_imu_motion(&ci, nm, &mo)) {
                CHECK(isfinite(mo.q[0]) && isfinite(mo.j_scale), "imu motion %u", nm);
                ++nm;
            }
            CHECK(np <= PF_CALIB_IMU_MAX_POSES && nm + 1u <= (np ? np : 1u), "imu counts %u %u",
                  np, nm);
        }
        if (op & 0x80u) {
            pf_calib_imu_result_t r;
            memset(&r, 0x5a, sizeof r);
            st = pf_calib_imu_solve(&ci, (op & 0x40u) ? &mag : NULL, &sp, &r);
            CHECK(st == PF_OK || st == PF_E_CALIB_PARAM || st == PF_E_CALIB_FEW ||
                  st == PF_E_CALIB_MOTION || st == PF_E_CALIB_SATURATED ||
                  st == PF_E_CALIB_AXES || st == PF_E_CALIB_SINGULAR ||
                  st == PF_E_CALIB_RESIDUAL, "imu solve %d", st);
            if (st == PF_OK) {
                int u, v;
                CHECK(finite_v(r.gyro.b) && finite_v(r.acc.b), "imu: offsets not finite");
                for (u = 0; u < 3; ++u) {
                    for (v = 0; v < 3; ++v) {
                        CHECK(isfinite(r.gyro.m[u][v]) && isfinite(r.acc.m[u][v]),
                              "imu: matrices not finite");
                    }
                }
                CHECK(isfinite(r.quality.rms_deg) && isfinite(r.quality.condition) &&
                      r.quality.n_poses >= 3u, "imu: quality");
            }
        }
    }
}

/* ---- entry ---------------------------------------------------------------- */

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size);

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    cursor_t c;
    uint8_t t;
    c.p = data;
    c.n = size;
    c.i = 0u;
    t = u8(&c);
    if (t >= 250u) { /* above the corpus's selectors, which stay as they were */
        fuzz_calib_imu(&c);
        return 0;
    }
    /* targets 0..4 as the corpus has always had them, then 5 (attitude
     * kernels), 6 (float against fixed), 7 (counters) and 8 (a period per
     * sample), modulo 9 */
    switch (t % 9u) {
    case 0: fuzz_fusion(&c); break;
    case 1: fuzz_equations(&c); break;
    case 2: fuzz_sensors(&c); break;
    case 3: fuzz_calib_gyro(&c); break;
    case 4: fuzz_calib_fit(&c); break;
    case 5:
        while (more(&c)) fuzz_attitude(&c);
        break;
    case 6: fuzz_differential(&c); break;
    case 7:
#if PF_FUSION_ROBUST
        fuzz_counters(&c);
#else
        fuzz_fusion(&c);
#endif
        break;
    default: fuzz_fusion_dt(&c); break;
    }
    return 0;
}
