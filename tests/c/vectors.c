/*
 * vectors.c - runs test vectors through every public function of csrc/,
 * built with AddressSanitizer and UndefinedBehaviorSanitizer
 * (tests/test_sanitizers.py builds it, writes the vectors, runs it and
 * compares its output bit for bit with the Python extension's).
 *
 * Input on stdin (built with -DPF_VECTORS_INPUT="path": from that file, as
 * tests/test_cores.py runs it on emulated Cortex-M cores), one command per
 * line; floats are the hexadecimal bit patterns of float32 values, integers
 * decimal. Output: one line per
 * command, statuses and integers decimal, floats as 8 hex digits.
 *
 *   rsqrt X                      -> r
 *   atan2 Y X                    -> r
 *   euler W X Y Z                -> roll pitch yaw heading
 *   gstep W X Y Z GX GY GZ HDT   -> w x y z
 *   ref SIN COS                  -> dy dz ey ez
 *   accmag AX AY AZ MX MY MZ SIN COS -> status w x y z   (q 0 when not ok)
 *   tilt AX AY AZ                -> status w x y z
 *   interp W X Y Z W X Y Z ALPHA -> w x y z
 *   finit DT ALPHA INCL MODE     -> status w x y z       (one filter per run)
 *   finitd DT DELAY MODE         -> status w x y z       (finit with the robust mode's
 *                                                         sensor_delay_s, the other params
 *                                                         their defaults)
 *   fupd GX GY GZ AX AY AZ MX MY MZ -> status w x y z
 *   fimu GX GY GZ AX AY AZ       -> status w x y z
 *   fset W X Y Z                 -> status w x y z
 *   fref                         -> dy dz ey ez          (the paper mode's reference triad;
 *                                                         "-" in the robust mode)
 *   fbatch N USE_MAG  then N lines of 9 floats and a flag -> per row: status w x y z
 *   mpu GFS AFS B0..B13          -> status ax ay az gx gy gz temp raw0..raw6 sat
 *   hmc GAIN B0..B5              -> status mx my mz raw0 raw1 raw2
 *   mpuid V / hmcid B0 B1 B2     -> status
 *   ggain FS                     -> gain
 *   ginit FS MAXSTD MINN         -> status
 *   gadd GX GY GZ                -> status
 *   gsolve                       -> status [bx by bz gain sx sy sz n]
 *   gapply BX BY BZ GAIN GX GY GZ -> x y z
 *   cinit CX CY CZ RADIUS REJECT -> status
 *   cadd X Y Z                   -> status
 *   cmom                         -> 35 moments
 *   csphere FIELD MINN MINCOV MAXCOND ITERS MAXRMS -> status [ox oy oz gx gy gz quality]
 *   cellip  FIELD MINN MINCOV MAXCOND ITERS MAXRMS -> status [ox oy oz w00..w22 quality]
 *   sapply OX OY OZ GX GY GZ X Y Z -> x y z
 *   eapply OX OY OZ W00 .. W22 X Y Z -> x y z
 *   fbias                        -> bx by bz
 *   fflags                       -> flags (decimal)
 *   fout                         -> the state's q (pf_fusion_quat_state), the reported q
 *                                   (pf_fusion_quat); in the robust mode then
 *                                   pf_robust_quat_out, pf_robust_fx_quat_out, and what
 *                                   they read: gyr bias scale delay_half_s half_dt_s
 *   delay CFG                    -> gyro accel           (pf_mpu6050_*_delay_s, s; CFG
 *                                                         decimal uint32)
 *   fbatchx N USE + N rows       -> per row: status q flags bias lin_acc
                                    (pf_fusion_update_batch_ex, every output)
 *   fxeuler W X Y Z              -> roll pitch yaw heading   (integer conversion)
 *   fxatan2 Y X                  -> angle (Q29, decimal; Y and X decimal int32)
 *   afrom gyro BX BY BZ GAIN | sphere OX OY OZ GX GY GZ | ellip OX OY OZ W00 .. W22
 *                                -> bx by bz m00 .. m22
 *   aapply BX BY BZ M00 .. M22 X Y Z -> x y z
 *   mpuraw B0..B13               -> ax ay az temp gx gy gz (counts)
 *   aunit X Y Z                  -> ok ux uy uz          (pf_att_unit; u 0 when not ok)
 *   amat W X Y Z                 -> r00 r01 .. r22       (pf_att_matrix)
 *   aup X Y Z                    -> w x y z              (pf_att_to_up)
 *   ahead HX HY                  -> w x y z              (pf_att_heading)
 *   aset W X Y Z FLAGS           -> status w x y z flags (pf_att_set_quat; q 0 when refused)
 *   quality = rms coverage mean_dir condition rms_linear n n_rejected iterations
 *
 * The filter commands (finit, finitd, fupd, fimu, fset, fbatch) also run the mode
 * the filter is in through that mode's own API (pf_paper_* / pf_robust_*,
 * the integer steps in a PF_FIXED=1 build, as pf_fusion.c dispatches) on
 * a filter of its own: every status and the whole mode struct must be the
 * same bits as the dispatch's, else the line ends in " DIRECT" and no
 * longer matches the expected one.
 *
 * Test code: stdio and double are fine here.
 */
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "pf.h"
#include "pf_attitude.h"
#include "pf_calib.h"
/* both modes' own APIs, in every build (pf.h has those of the modes
 * compiled into pf_fusion) */
#include "pf_paper.h"
#include "pf_robust.h"
#include "pf_robust_tick.h"

static char *tok(void)
{
    return strtok(NULL, " \t\r\n");
}

static float rf(void)
{
    char *t = tok();
    uint32_t u = t ? (uint32_t)strtoul(t, NULL, 16) : 0u;
    float f;
    memcpy(&f, &u, sizeof f);
    return f;
}

static long ri(void)
{
    char *t = tok();
    return t ? strtol(t, NULL, 10) : 0;
}

static uint32_t ru(void)
{
    char *t = tok();
    return t ? (uint32_t)strtoul(t, NULL, 10) : 0u;
}

static pf_vec3_t rv(void)
{
    float x = rf(), y = rf();
    return pf_vec3(x, y, rf());
}

static pf_quat_t rq(void)
{
    float w = rf(), x = rf(), y = rf();
    return pf_quat(w, x, y, rf());
}

static void pf(float f)
{
    uint32_t u;
    memcpy(&u, &f, sizeof u);
    printf(" %08x", (unsigned)u);
}

static void pv(pf_vec3_t v)
{
    pf(v.x);
    pf(v.y);
    pf(v.z);
}

static void pq(pf_quat_t q)
{
    pf(q.w);
    pf(q.x);
    pf(q.y);
    pf(q.z);
}

static void pquality(const pf_calib_quality_t *q)
{
    pf(q->rms_pct);
    pf(q->coverage);
    pf(q->mean_dir);
    pf(q->condition);
    pf(q->rms_linear_pct);
    printf(" %u %u %u", (unsigned)q->n, (unsigned)q->n_rejected, (unsigned)q->iterations);
}

/* ---- the mode's own API beside the dispatch ---------------------------- */

static uint32_t direct_mode = 99u; /* the mode of `paper` / `robust`; 99: none */
static pf_paper_t paper;
static pf_robust_t robust;

static void direct_init(const pf_fusion_params_t *p, pf_status_t want)
{
    pf_status_t st = want;
    direct_mode = 99u;
#if PF_FUSION_PAPER
    if (p->mode == PF_FUSION_MODE_PAPER) {
        st = pf_paper_init(&paper, p->dt_s, &p->paper);
        direct_mode = p->mode;
    }
#endif
#if PF_FUSION_ROBUST
    if (p->mode == PF_FUSION_MODE_ROBUST) {
        st = pf_robust_init(&robust, p->dt_s, &p->robust);
        direct_mode = p->mode;
    }
#endif
    if (st != want) printf(" DIRECT");
}

static pf_status_t direct_step(pf_vec3_t g, pf_vec3_t a, pf_vec3_t m, int use_mag)
{
    if (direct_mode == PF_FUSION_MODE_ROBUST) {
#if PF_FIXED
        return pf_robust_fx_update(&robust, g, a, m, use_mag);
#else
        return pf_robust_update(&robust, g, a, m, use_mag);
#endif
    }
#if PF_FIXED
    if (!use_mag) return pf_paper_fx_update_imu(&paper, g, a);
    if (paper.state.flags & PF_ATT_REF) return pf_paper_fx_update(&paper, g, a, m);
    return pf_paper_update(&paper, g, a, m);
#else
    return use_mag ? pf_paper_update(&paper, g, a, m) : pf_paper_update_imu(&paper, g, a);
#endif
}

/* direct_step with a period per sample: the mode's own _dt step (the
 * integer twin under PF_FIXED where the dispatch takes it). */
static pf_status_t direct_step_dt(pf_vec3_t g, pf_vec3_t a, pf_vec3_t m, int use_mag, float dt_s)
{
    if (direct_mode == PF_FUSION_MODE_ROBUST) {
#if PF_FIXED
        return pf_robust_fx_update_dt(&robust, g, a, m, use_mag, dt_s);
#else
        /* and as its contract states it, on a copy: pf_robust_update with
         * pf_robust_coef_dt's coefficients and the low-pass rate in use for
         * them for the call, the init's after */
        static pf_robust_t twin;
        pf_status_t st, st_twin;
        memcpy(&twin, &robust, sizeof twin);
        st_twin = pf_robust_coef_dt(&twin.coef, dt_s);
        if (st_twin == PF_OK) {
            twin.state.b_w = pf_robust_b(&twin.coef, &twin.state);
            st_twin = pf_robust_update(&twin, g, a, m, use_mag);
        }
        memcpy(&twin.coef, &robust.coef, sizeof twin.coef);
        twin.state.b_w = pf_robust_b(&twin.coef, &twin.state);
        st = pf_robust_update_dt(&robust, g, a, m, use_mag, dt_s);
        if (st != st_twin || memcmp(&twin, &robust, sizeof twin)) printf(" DIRECT");
        return st;
#endif
    }
#if PF_FIXED
    if (!use_mag || (paper.state.flags & PF_ATT_REF)) {
        return pf_paper_fx_update_dt(&paper, g, a, m, use_mag, dt_s);
    }
#endif
    return pf_paper_update_dt(&paper, g, a, m, use_mag, dt_s);
}

/* The mode struct of the dispatch's filter equals the direct one, byte for
 * byte (both are static, so their padding starts equal). */
static void direct_check(const pf_fusion_t *f, pf_status_t want, pf_status_t got)
{
    int same = want == got && f->mode == direct_mode;
#if PF_FUSION_PAPER
    if (same && direct_mode == PF_FUSION_MODE_PAPER) {
        same = !memcmp(&f->m.paper, &paper, sizeof paper);
    }
#endif
#if PF_FUSION_ROBUST
    if (same && direct_mode == PF_FUSION_MODE_ROBUST) {
        same = !memcmp(&f->m.robust, &robust, sizeof robust);
    }
#endif
    if (!same && direct_mode != 99u) printf(" DIRECT");
}

static pf_calib_solve_params_t rsp(void)
{
    pf_calib_solve_params_t sp = PF_CALIB_SOLVE_PARAMS_DEFAULT;
    sp.field = rf();
    sp.min_samples = (uint32_t)ri();
    sp.min_coverage = rf();
    sp.max_condition = rf();
    sp.iterations = (uint32_t)ri();
    sp.max_rms_pct = rf();
    return sp;
}

/* The longest command line read (fbatch rows and the calibration commands
 * are a few hundred characters); a small RAM part builds it smaller. */
#ifndef PF_VECTORS_LINE
#define PF_VECTORS_LINE 4096
#endif

/* The n "row" lines of a batch command: 9 floats and the new-field flag
 * each, and the row's period when dt is not NULL; 0, or 3 on a short
 * input. */
static int read_rows(char *line, int size, uint32_t n, float *g, float *a, float *m,
                     uint8_t *nw, float *dt)
{
    uint32_t i, k;
    for (i = 0u; i < n; ++i) {
        if (!fgets(line, size, stdin)) return 3;
        (void)strtok(line, " \t\r\n"); /* "row" */
        for (k = 0u; k < 3u; ++k) g[3u * i + k] = rf();
        for (k = 0u; k < 3u; ++k) a[3u * i + k] = rf();
        for (k = 0u; k < 3u; ++k) m[3u * i + k] = rf();
        nw[i] = (uint8_t)ri();
        if (dt) dt[i] = rf();
    }
    return 0;
}

int main(void)
{
    static char line[PF_VECTORS_LINE];
    static pf_fusion_t filt;
    static pf_calib_gyro_t cg;
    static pf_calib_fit_t cf;
    static pf_calib_imu_t ci;
    pf_fusion_params_t fp0 = PF_FUSION_PARAMS_DEFAULT;
    pf_calib_gyro_params_t gp0 = PF_CALIB_GYRO_PARAMS_DEFAULT;
    pf_calib_fit_params_t cp0 = PF_CALIB_FIT_PARAMS_DEFAULT;
    (void)pf_fusion_init(&filt, &fp0);
    (void)pf_calib_gyro_init(&cg, &gp0);
    (void)pf_calib_fit_init(&cf, &cp0);
    {
        pf_calib_imu_params_t ip0 = PF_CALIB_IMU_PARAMS_DEFAULT;
        (void)pf_calib_imu_init(&ci, &ip0);
    }

#ifdef PF_VECTORS_INPUT
    /* an emulated core reads the commands from a host file (semihosting) */
    if (freopen(PF_VECTORS_INPUT, "r", stdin) == NULL) return 4;
#endif
    while (fgets(line, sizeof line, stdin)) {
        char *op = strtok(line, " \t\r\n");
        if (op == NULL) continue;
        if (!strcmp(op, "rsqrt")) {
            pf(pf_rsqrtf(rf()));
        } else if (!strcmp(op, "atan2")) {
            float y = rf();
            pf(pf_atan2f(y, rf()));
        } else if (!strcmp(op, "euler")) {
            pf_quat_t q = rq();
            pf_euler_t e = pf_euler_from_quat(q);
            pf(e.roll_rad);
            pf(e.pitch_rad);
            pf(e.yaw_rad);
            pf(pf_euler_heading(q));
        } else if (!strcmp(op, "gstep")) {
            pf_quat_t q = rq();
            pf_vec3_t g = rv();
            pq(pf_paper_gyro_step(q, g, rf()));
        } else if (!strcmp(op, "ref")) {
            float s = rf();
            pf_paper_ref_t r = pf_paper_ref_from_dip(s, rf());
            pf(r.dy);
            pf(r.dz);
            pf(r.ey);
            pf(r.ez);
        } else if (!strcmp(op, "accmag")) {
            pf_vec3_t a = rv(), m = rv();
            float s = rf();
            pf_paper_ref_t r = pf_paper_ref_from_dip(s, rf());
            pf_quat_t q = pf_quat(0.0f, 0.0f, 0.0f, 0.0f);
            printf("%d", (int)pf_paper_accmag(a, m, &r, &q));
            pq(q);
        } else if (!strcmp(op, "tilt")) {
            pf_quat_t q = pf_quat(0.0f, 0.0f, 0.0f, 0.0f);
            printf("%d", (int)pf_att_tilt(rv(), &q));
            pq(q);
        } else if (!strcmp(op, "interp")) {
            pf_quat_t a = rq(), b = rq();
            pq(pf_paper_interp(a, b, rf()));
        } else if (!strcmp(op, "finit") || !strcmp(op, "finitd")) {
            pf_fusion_params_t p = PF_FUSION_PARAMS_DEFAULT;
            p.dt_s = rf();
            if (!strcmp(op, "finitd")) {
#if PF_FUSION_ROBUST
                p.robust.sensor_delay_s = rf();
#else
                (void)rf();
#endif
            } else {
#if PF_FUSION_PAPER
                p.paper.alpha = rf();
                p.paper.inclination_rad = rf();
#else
                (void)rf();
                (void)rf();
#endif
            }
            p.mode = (uint32_t)ri();
            {
                pf_status_t st = pf_fusion_init(&filt, &p);
                printf("%d", (int)st);
                pq(pf_fusion_quat(&filt));
                direct_init(&p, st);
                direct_check(&filt, st, st);
            }
        } else if (!strcmp(op, "fupd")) {
            pf_vec3_t g = rv(), a = rv(), m = rv();
            pf_status_t st = pf_fusion_update(&filt, g, a, m);
            printf("%d", (int)st);
            pq(pf_fusion_quat(&filt));
            direct_check(&filt, st, direct_step(g, a, m, 1));
        } else if (!strcmp(op, "fimu")) {
            pf_vec3_t g = rv(), a = rv();
            pf_status_t st = pf_fusion_update_imu(&filt, g, a);
            printf("%d", (int)st);
            pq(pf_fusion_quat(&filt));
            direct_check(&filt, st, direct_step(g, a, a, 0));
        } else if (!strcmp(op, "fupddt")) {
            pf_vec3_t g = rv(), a = rv(), m = rv();
            float d = rf();
            pf_status_t st = pf_fusion_update_dt(&filt, g, a, m, d);
            printf("%d", (int)st);
            pq(pf_fusion_quat(&filt));
            direct_check(&filt, st, direct_step_dt(g, a, m, 1, d));
        } else if (!strcmp(op, "fimudt")) {
            pf_vec3_t g = rv(), a = rv();
            float d = rf();
            pf_status_t st = pf_fusion_update_imu_dt(&filt, g, a, d);
            printf("%d", (int)st);
            pq(pf_fusion_quat(&filt));
            direct_check(&filt, st, direct_step_dt(g, a, a, 0, d));
        } else if (!strcmp(op, "fset")) {
            pf_quat_t q = rq();
            pf_status_t st = pf_fusion_set_quat(&filt, q);
            printf("%d", (int)st);
            pq(pf_fusion_quat(&filt));
            direct_check(&filt, st, direct_mode == PF_FUSION_MODE_ROBUST
                                        ? pf_robust_set_quat(&robust, q)
                                        : pf_paper_set_quat(&paper, q));
        } else if (!strcmp(op, "fbatch") || !strcmp(op, "fbatchdt")) {
            /* heap buffers of exactly n rows, so ASan sees any overrun;
             * fbatchdt rows end with their period */
            int with_dt = !strcmp(op, "fbatchdt");
            uint32_t n = (uint32_t)ri(), i, k;
            int use_mag = (int)ri();
            float *g = malloc(3u * n * sizeof *g + 1u), *a = malloc(3u * n * sizeof *a + 1u);
            float *m = malloc(3u * n * sizeof *m + 1u), *q = malloc(4u * n * sizeof *q + 1u);
            uint8_t *nw = malloc(n + 1u);
            int8_t *st = malloc(n + 1u);
            float *dts = malloc(n * sizeof *dts + 1u);
            if (!g || !a || !m || !q || !nw || !st || !dts) return 2;
            if (read_rows(line, (int)sizeof line, n, g, a, m, nw, with_dt ? dts : NULL)) return 3;
            if (with_dt) {
                pf_fusion_update_batch_dt(&filt, n, g, a, use_mag ? m : NULL,
                                          use_mag == 2 ? nw : NULL, dts, q, st);
            } else {
                pf_fusion_update_batch(&filt, n, g, a, use_mag ? m : NULL,
                                       use_mag == 2 ? nw : NULL, q, st);
            }
#if !PF_FIXED
            if (direct_mode == PF_FUSION_MODE_PAPER && !with_dt) {
                /* the paper mode's own batch, into the same buffers' copy */
                float *q2 = malloc(4u * n * sizeof *q2 + 1u);
                int8_t *st2 = malloc(n + 1u);
                if (!q2 || !st2) return 2;
                pf_paper_update_batch(&paper, n, g, a, use_mag ? m : NULL,
                                      use_mag == 2 ? nw : NULL, q2, st2);
                if (memcmp(q, q2, 16u * n) || memcmp(st, st2, n)) direct_mode = 98u;
                free(q2); free(st2);
            } else
#endif
            if (direct_mode != 99u) {
                for (i = 0u; i < n; ++i) {
                    int um = use_mag && (use_mag != 2 || nw[i]);
                    pf_vec3_t gi = pf_vec3(g[3u * i], g[3u * i + 1u], g[3u * i + 2u]);
                    pf_vec3_t ai = pf_vec3(a[3u * i], a[3u * i + 1u], a[3u * i + 2u]);
                    pf_vec3_t mi = um ? pf_vec3(m[3u * i], m[3u * i + 1u], m[3u * i + 2u]) : ai;
                    pf_status_t sd = with_dt ? direct_step_dt(gi, ai, mi, um, dts[i])
                                             : direct_step(gi, ai, mi, um);
                    if ((int8_t)sd != st[i]) direct_mode = 98u;
                }
            }
            for (i = 0u; i < n; ++i) {
                printf("%d", (int)st[i]);
                for (k = 0u; k < 4u; ++k) pf(q[4u * i + k]);
                if (i + 1u == n) direct_check(&filt, 0, direct_mode == 98u ? 1 : 0);
                if (i + 1u < n) printf("\n");
            }
            if (direct_mode == 98u) direct_mode = 99u;
            free(g); free(a); free(m); free(q); free(nw); free(st); free(dts);
        } else if (!strcmp(op, "fbatchx")) {
            /* heap buffers of exactly n rows, so ASan sees any overrun */
            uint32_t n = (uint32_t)ri(), i, k;
            int use_mag = (int)ri();
            float *g = malloc(3u * n * sizeof *g + 1u), *a = malloc(3u * n * sizeof *a + 1u);
            float *m = malloc(3u * n * sizeof *m + 1u), *q = malloc(4u * n * sizeof *q + 1u);
            float *bo = malloc(3u * n * sizeof *bo + 1u), *lo = malloc(3u * n * sizeof *lo + 1u);
            uint32_t *fo = malloc(n * sizeof *fo + 1u);
            uint8_t *nw = malloc(n + 1u);
            int8_t *st = malloc(n + 1u);
            if (!g || !a || !m || !q || !bo || !lo || !fo || !nw || !st) return 2;
            if (read_rows(line, (int)sizeof line, n, g, a, m, nw, NULL)) return 3;
            pf_fusion_update_batch_ex(&filt, n, g, a, use_mag ? m : NULL,
                                      use_mag == 2 ? nw : NULL, NULL, q, st, fo, bo, lo);
            for (i = 0u; i < n; ++i) {
                printf("%d", (int)st[i]);
                for (k = 0u; k < 4u; ++k) pf(q[4u * i + k]);
                printf(" %u", (unsigned)fo[i]);
                for (k = 0u; k < 3u; ++k) pf(bo[3u * i + k]);
                for (k = 0u; k < 3u; ++k) pf(lo[3u * i + k]);
                if (i + 1u < n) printf("\n");
            }
            /* the single-row accessor agrees with the batch's last row */
            if (n > 0u) {
                pf_vec3_t l = pf_fusion_lin_acc(&filt, pf_vec3(a[3u * n - 3u], a[3u * n - 2u],
                                                                a[3u * n - 1u]));
                if (memcmp(&l.x, &lo[3u * n - 3u], sizeof l.x) != 0 &&
                    !(l.x != l.x && lo[3u * n - 3u] != lo[3u * n - 3u])) return 4;
#if PF_FUSION_ROBUST
                /* and the robust mode's own accessor is the dispatch's */
                if (filt.mode == PF_FUSION_MODE_ROBUST) {
                    pf_vec3_t r = pf_robust_lin_acc(&filt.m.robust,
                                                    pf_vec3(a[3u * n - 3u], a[3u * n - 2u],
                                                            a[3u * n - 1u]));
                    if (memcmp(&r, &l, sizeof r) != 0) return 4;
                }
#endif
            }
            free(g); free(a); free(m); free(q); free(bo); free(lo); free(fo); free(nw); free(st);
        } else if (!strcmp(op, "mpu")) {
            uint8_t b[14];
            pf_mpu6050_scale_t s;
            pf_mpu6050_sample_t out;
            long gfs = ri(), afs = ri();
            int i, st;
            for (i = 0; i < 14; ++i) b[i] = (uint8_t)ri();
            st = (int)pf_mpu6050_scale_init(&s, (pf_mpu6050_gyro_fs_t)gfs, (pf_mpu6050_accel_fs_t)afs);
            if (st != 0) {
                printf("%d", st);
            } else {
                printf("%d", (int)pf_mpu6050_parse(b, &s, &out));
                pv(out.acc_m_s2);
                pv(out.gyr_rad_s);
                pf(out.temp_degc);
                for (i = 0; i < 3; ++i) printf(" %d", out.raw.acc[i]);
                printf(" %d", out.raw.temp);
                for (i = 0; i < 3; ++i) printf(" %d", out.raw.gyr[i]);
                printf(" %u", (unsigned)out.saturated);
            }
        } else if (!strcmp(op, "hmc")) {
            uint8_t b[6];
            pf_hmc5883l_scale_t s;
            pf_hmc5883l_sample_t out;
            long gain = ri();
            int i, st;
            for (i = 0; i < 6; ++i) b[i] = (uint8_t)ri();
            st = (int)pf_hmc5883l_scale_init(&s, (pf_hmc5883l_gain_t)gain);
            if (st != 0) {
                printf("%d", st);
            } else {
                printf("%d", (int)pf_hmc5883l_parse(b, &s, &out));
                pv(out.mag_ut);
                for (i = 0; i < 3; ++i) printf(" %d", out.raw[i]);
            }
        } else if (!strcmp(op, "qmc")) {
            uint8_t b[6];
            pf_mag_scale_t s;
            pf_mag_sample_t out;
            long rng = ri(), status = ri();
            int i, st;
            for (i = 0; i < 6; ++i) b[i] = (uint8_t)ri();
            st = (int)pf_qmc5883l_scale_init(&s, (pf_qmc5883l_range_t)rng);
            if (st != 0) {
                printf("%d", st);
            } else {
                printf("%d", (int)pf_qmc5883l_parse(b, (uint8_t)status, &s, &out));
                pv(out.mag_ut);
                for (i = 0; i < 3; ++i) printf(" %d", out.raw[i]);
            }
        } else if (!strcmp(op, "qmcctl")) {
            uint8_t c = 0u;
            long rate = ri(), rng = ri();
            int st = (int)pf_qmc5883l_control_1((pf_qmc5883l_rate_t)rate, (pf_qmc5883l_range_t)rng,
                                                (pf_qmc5883l_osr_t)ri(), &c);
            printf("%d %u", st, (unsigned)c);
        } else if (!strcmp(op, "qmcid")) {
            printf("%d", (int)pf_qmc5883l_check_id((uint8_t)ri()));
        } else if (!strcmp(op, "tables")) {
            long k = ri();
            pf(pf_mpu6050_gyro_lsb_per_dps((pf_mpu6050_gyro_fs_t)k));
            pf(pf_mpu6050_accel_lsb_per_g((pf_mpu6050_accel_fs_t)k));
            pf(pf_hmc5883l_lsb_per_gauss((pf_hmc5883l_gain_t)k));
            pf(pf_hmc5883l_rate_hz((pf_hmc5883l_rate_t)k));
            pf(pf_qmc5883l_lsb_per_gauss((pf_qmc5883l_range_t)k));
            pf(pf_qmc5883l_rate_hz((pf_qmc5883l_rate_t)k));
        } else if (!strcmp(op, "mpuid")) {
            printf("%d", (int)pf_mpu6050_check_id((uint8_t)ri()));
        } else if (!strcmp(op, "hmcid")) {
            uint8_t id[3];
            id[0] = (uint8_t)ri();
            id[1] = (uint8_t)ri();
            id[2] = (uint8_t)ri();
            printf("%d", (int)pf_hmc5883l_check_id(id));
        } else if (!strcmp(op, "ggain")) {
            pf(pf_calib_gyro_gain((uint32_t)ri()));
        } else if (!strcmp(op, "ginit")) {
            pf_calib_gyro_params_t p;
            p.fs_sel = (uint32_t)ri();
            p.max_std_dps = rf();
            p.min_samples = (uint32_t)ri();
            printf("%d", (int)pf_calib_gyro_init(&cg, &p));
        } else if (!strcmp(op, "gadd")) {
            int16_t x = (int16_t)ri(), y = (int16_t)ri();
            printf("%d", (int)pf_calib_gyro_add(&cg, x, y, (int16_t)ri()));
        } else if (!strcmp(op, "gsolve")) {
            pf_calib_gyro_result_t r;
            pf_status_t st = pf_calib_gyro_solve(&cg, &r);
            printf("%d", (int)st);
            if (st == PF_OK) {
                pv(r.bias_lsb);
                pf(r.gain_rad_s_lsb);
                pv(r.std_lsb);
                printf(" %u", (unsigned)r.n);
            }
        } else if (!strcmp(op, "gapply")) {
            pf_calib_gyro_result_t r;
            int16_t x, y;
            memset(&r, 0, sizeof r);
            r.bias_lsb = rv();
            r.gain_rad_s_lsb = rf();
            x = (int16_t)ri();
            y = (int16_t)ri();
            pv(pf_calib_gyro_apply(&r, x, y, (int16_t)ri()));
        } else if (!strcmp(op, "cinit")) {
            pf_calib_fit_params_t p;
            p.centre = rv();
            p.radius = rf();
            p.reject = rf();
            printf("%d", (int)pf_calib_fit_init(&cf, &p));
        } else if (!strcmp(op, "cadd")) {
            float x = rf(), y = rf();
            printf("%d", (int)pf_calib_fit_add(&cf, x, y, rf()));
        } else if (!strcmp(op, "cmom")) {
            float mom[PF_CALIB_NMOM];
            int i;
            pf_calib_fit_moments(&cf, mom);
            printf("m");
            for (i = 0; i < PF_CALIB_NMOM; ++i) pf(mom[i]);
        } else if (!strcmp(op, "csphere")) {
            pf_calib_solve_params_t sp = rsp();
            pf_calib_sphere_t c;
            pf_status_t st = pf_calib_sphere_solve(&cf, &sp, &c);
            printf("%d", (int)st);
            if (st == PF_OK) {
                pv(c.offset);
                pv(c.gain);
                pquality(&c.quality);
            }
        } else if (!strcmp(op, "cellip")) {
            pf_calib_solve_params_t sp = rsp();
            pf_calib_ellipsoid_t c;
            pf_status_t st = pf_calib_ellipsoid_solve(&cf, &sp, &c);
            int i, j;
            printf("%d", (int)st);
            if (st == PF_OK) {
                pv(c.offset);
                for (i = 0; i < 3; ++i) {
                    for (j = 0; j < 3; ++j) pf(c.w[i][j]);
                }
                pquality(&c.quality);
            }
        } else if (!strcmp(op, "sapply")) {
            pf_calib_sphere_t c;
            memset(&c, 0, sizeof c);
            c.offset = rv();
            c.gain = rv();
            pv(pf_calib_sphere_apply(&c, rv()));
        } else if (!strcmp(op, "eapply")) {
            pf_calib_ellipsoid_t c;
            int i, j;
            memset(&c, 0, sizeof c);
            c.offset = rv();
            for (i = 0; i < 3; ++i) {
                for (j = 0; j < 3; ++j) c.w[i][j] = rf();
            }
            pv(pf_calib_ellipsoid_apply(&c, rv()));
        } else if (!strcmp(op, "iinit")) {
            pf_calib_imu_params_t p = PF_CALIB_IMU_PARAMS_DEFAULT;
            p.dt_s = rf();
            p.gyro_fs_sel = (uint32_t)ri();
            p.accel_fs_sel = (uint32_t)ri();
            p.still_dps = rf();
            p.still_g = rf();
            p.settle_s = rf();
            p.min_pose_s = rf();
            p.mag_reject = (int32_t)ri();
            printf("%d", (int)pf_calib_imu_init(&ci, &p));
        } else if (!strcmp(op, "iadd")) {
            int16_t v[9];
            int i, has;
            for (i = 0; i < 9; ++i) v[i] = (int16_t)ri();
            has = (int)ri();
            printf("%d", (int)pf_calib_imu_add(&ci, &v[0], &v[3], has ? &v[6] : NULL));
        } else if (!strcmp(op, "ipose")) {
            pf_calib_imu_pose_t ps;
            int i;
            if (pf_calib_imu_pose(&ci, (uint32_t)ri(), &ps)) {
                printf("1");
                for (i = 0; i < 3; ++i) pf(ps.acc[i]);
                for (i = 0; i < 3; ++i) pf(ps.mag[i]);
                pf(ps.gyro_std);
                printf(" %u %u", (unsigned)ps.n, (unsigned)ps.n_mag);
            } else {
                printf("0");
            }
        } else if (!strcmp(op, "imotion")) {
            pf_calib_imu_motion_t mo;
            int i;
            if (pf_calib_imu_motion(&ci, (uint32_t)ri(), &mo)) {
                printf("1");
                for (i = 0; i < 4; ++i) pf(mo.q[i]);
                pf(mo.j_scale);
                for (i = 0; i < 27; ++i) printf(" %d", (int)mo.j[i]);
                printf(" %u", (unsigned)mo.saturated);
            } else {
                printf("0");
            }
        } else if (!strcmp(op, "isolve")) {
            pf_calib_imu_solve_params_t sp = PF_CALIB_IMU_SOLVE_PARAMS_DEFAULT;
            pf_calib_affine_t mag;
            pf_calib_imu_result_t r;
            pf_status_t st;
            int i, j, use = (int)ri();
            mag.b = rv();
            for (i = 0; i < 3; ++i) {
                for (j = 0; j < 3; ++j) mag.m[i][j] = rf();
            }
            sp.acc_field = rf();
            sp.min_poses = (uint32_t)ri();
            sp.max_std_dps = rf();
            sp.min_axis_coverage = rf();
            sp.max_condition = rf();
            sp.iterations = (uint32_t)ri();
            sp.mag_weight = rf();
            sp.max_rms_deg = rf();
            st = pf_calib_imu_solve(&ci, use ? &mag : NULL, &sp, &r);
            printf("%d", (int)st);
            if (st == PF_OK) {
                const pf_calib_affine_t *aa[3];
                int k, na = use ? 3 : 2;
                aa[0] = &r.gyro;
                aa[1] = &r.acc;
                aa[2] = &r.mag;
                for (k = 0; k < na; ++k) {
                    pv(aa[k]->b);
                    for (i = 0; i < 3; ++i) {
                        for (j = 0; j < 3; ++j) pf(aa[k]->m[i][j]);
                    }
                }
            }
            pf(r.quality.rms_deg);
            pf(r.quality.axis_coverage);
            pf(r.quality.condition);
            printf(" %u %u %u %u", (unsigned)r.quality.n_poses, (unsigned)r.quality.n_unsteady,
                   (unsigned)r.quality.n_split, (unsigned)r.quality.iterations);
        } else if (!strcmp(op, "fref")) {
#if PF_FUSION_PAPER
            if (filt.mode == PF_FUSION_MODE_PAPER) {
                pf_paper_ref_t r = filt.m.paper.state.ref;
                pf(r.dy);
                pf(r.dz);
                pf(r.ey);
                pf(r.ez);
            } else
#endif
            {
                printf("-");
            }
        } else if (!strcmp(op, "fbias")) {
            pv(pf_fusion_bias(&filt));
        } else if (!strcmp(op, "fflags")) {
            printf("%u", (unsigned)pf_fusion_flags(&filt));
        } else if (!strcmp(op, "fout")) {
            /* the accessors against the mode's struct: the state's attitude
             * is its q, the reported one the build's read-out (the integer
             * one under PF_FIXED, as pf_fusion.h has it), else " DIRECT" */
            pf_quat_t qs = pf_fusion_quat_state(&filt), qr = pf_fusion_quat(&filt);
            int same;
            pq(qs);
            pq(qr);
#if PF_FUSION_ROBUST
            if (filt.mode == PF_FUSION_MODE_ROBUST) {
                const pf_robust_t *r = &filt.m.robust;
                pf_quat_t qf = pf_robust_quat_out(r), qx = pf_robust_fx_quat_out(r);
                pq(qf);
                pq(qx);
                pv(r->state.gyr);
                pv(r->state.bias);
                pf(r->state.scale);
                pf(r->coef.delay_half_s);
                pf(r->coef.half_dt_s);
                same = !memcmp(&qs, &r->state.q, sizeof qs) &&
                       !memcmp(&qr, PF_FIXED ? &qx : &qf, sizeof qr);
            } else
#endif
            {
#if PF_FUSION_PAPER
                same = !memcmp(&qs, &filt.m.paper.state.q, sizeof qs) &&
                       !memcmp(&qr, &qs, sizeof qr);
#else
                same = 0;
#endif
            }
            if (!same) printf(" DIRECT");
        } else if (!strcmp(op, "delay")) {
            uint32_t cfg = ru();
            pf(pf_mpu6050_gyro_delay_s(cfg));
            pf(pf_mpu6050_accel_delay_s(cfg));
        } else if (!strcmp(op, "fxeuler")) {
            pf_quat_t q = rq();
            pf_euler_t e = pf_euler_fx_from_quat(q);
            pf(e.roll_rad);
            pf(e.pitch_rad);
            pf(e.yaw_rad);
            pf(pf_euler_fx_heading(q));
        } else if (!strcmp(op, "fxatan2")) {
            int32_t y = (int32_t)ri();
            printf("%ld", (long)pf_euler_fx_atan2(y, (int32_t)ri()));
        } else if (!strcmp(op, "afrom")) {
            char *kind = tok();
            pf_calib_affine_t a;
            int i, j;
            memset(&a, 0, sizeof a);
            if (kind != NULL && !strcmp(kind, "gyro")) {
                pf_calib_gyro_result_t r;
                memset(&r, 0, sizeof r);
                r.bias_lsb = rv();
                r.gain_rad_s_lsb = rf();
                pf_calib_affine_from_gyro(&r, &a);
            } else if (kind != NULL && !strcmp(kind, "sphere")) {
                pf_calib_sphere_t c;
                memset(&c, 0, sizeof c);
                c.offset = rv();
                c.gain = rv();
                pf_calib_affine_from_sphere(&c, &a);
            } else {
                pf_calib_ellipsoid_t c;
                memset(&c, 0, sizeof c);
                c.offset = rv();
                for (i = 0; i < 3; ++i) {
                    for (j = 0; j < 3; ++j) c.w[i][j] = rf();
                }
                pf_calib_affine_from_ellipsoid(&c, &a);
            }
            pv(a.b);
            for (i = 0; i < 3; ++i) {
                for (j = 0; j < 3; ++j) pf(a.m[i][j]);
            }
        } else if (!strcmp(op, "aapply")) {
            pf_calib_affine_t a;
            int i, j;
            a.b = rv();
            for (i = 0; i < 3; ++i) {
                for (j = 0; j < 3; ++j) a.m[i][j] = rf();
            }
            pv(pf_calib_affine_apply(&a, rv()));
        } else if (!strcmp(op, "aunit")) {
            pf_vec3_t u = pf_vec3(0.0f, 0.0f, 0.0f);
            printf("%d", pf_att_unit(rv(), &u));
            pv(u);
        } else if (!strcmp(op, "amat")) {
            pf_mat3_t mm = pf_att_matrix(rq());
            printf("m");
            pv(mm.r0);
            pv(mm.r1);
            pv(mm.r2);
        } else if (!strcmp(op, "aup")) {
            printf("q");
            pq(pf_att_to_up(rv()));
        } else if (!strcmp(op, "ahead")) {
            float hx = rf();
            printf("q");
            pq(pf_att_heading(hx, rf()));
        } else if (!strcmp(op, "aset")) {
            pf_quat_t q = rq(), out = pf_quat(0.0f, 0.0f, 0.0f, 0.0f);
            uint32_t flags = (uint32_t)ri();
            printf("%d", (int)pf_att_set_quat(q, &out, &flags));
            pq(out);
            printf(" %u", (unsigned)flags);
        } else if (!strcmp(op, "mpuraw")) {
            uint8_t b[14];
            pf_mpu6050_raw_t raw;
            int i;
            for (i = 0; i < 14; ++i) b[i] = (uint8_t)ri();
            pf_mpu6050_parse_raw(b, &raw);
            printf("r");
            for (i = 0; i < 3; ++i) printf(" %d", raw.acc[i]);
            printf(" %d", raw.temp);
            for (i = 0; i < 3; ++i) printf(" %d", raw.gyr[i]);
        } else {
            fprintf(stderr, "vectors: unknown command %s\n", op);
            return 1;
        }
        printf("\n");
    }
    return 0;
}
