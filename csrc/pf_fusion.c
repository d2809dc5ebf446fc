/*
 * pf_fusion.c - the public filter API: checks the mode and sends each call
 * to the mode's float (pf_paper.c, pf_robust.c) or integer (pf_paper_fx.c,
 * pf_robust_fx.c, with PF_FIXED) implementation. No algorithm lives here.
 */
#include "pf_fusion.h"

/* The public flags are the modes' own bits (a negative array size stops the
 * build if they ever differ). */
typedef char pf_fusion_flags_match[(PF_FUSION_FLAG_TILT == PF_ATT_TILT &&
                                    PF_FUSION_FLAG_HEADING == PF_ATT_HEADING &&
                                    PF_FUSION_FLAG_REF == PF_ATT_REF
#if PF_FUSION_ROBUST
                                    && PF_FUSION_FLAG_REST == PF_ROBUST_REST &&
                                    PF_FUSION_FLAG_ACC_DIST == PF_ROBUST_ACC_DIST &&
                                    PF_FUSION_FLAG_MAG_DIST == PF_ROBUST_MAG_DIST &&
                                    PF_FUSION_FLAG_GYR_SAT == PF_ROBUST_GYR_SAT &&
                                    PF_FUSION_FLAG_NO_BIAS == PF_ROBUST_NO_BIAS
#endif
                                    ) ? 1 : -1];

static const pf_fusion_params_t pf_fusion_defaults = PF_FUSION_PARAMS_DEFAULT;

pf_status_t pf_fusion_init(pf_fusion_t *f, const pf_fusion_params_t *params)
{
    const pf_fusion_params_t *p = params;
    pf_status_t st = PF_OK;
    PF_ASSERT(f != 0 && params != 0);
    if (!((PF_FUSION_PAPER && p->mode == PF_FUSION_MODE_PAPER) ||
          (PF_FUSION_ROBUST && p->mode == PF_FUSION_MODE_ROBUST))) {
        st = PF_E_PARAM;
        p = &pf_fusion_defaults;
    }
    f->mode = p->mode;
#if PF_FUSION_ROBUST
    if (p->mode == PF_FUSION_MODE_ROBUST) {
        pf_status_t sr = pf_robust_init(&f->m.robust, p->dt_s, &p->robust);
        /* PF_E_SLOW is the robust mode's own: initialised, bias learning off */
        return (sr == PF_OK || sr == PF_E_SLOW) && st == PF_OK ? sr : PF_E_PARAM;
    }
#endif
#if PF_FUSION_PAPER
    if (pf_paper_init(&f->m.paper, p->dt_s, &p->paper) != PF_OK) {
        st = PF_E_PARAM;
    }
#endif
    return st;
}

pf_status_t pf_fusion_update(pf_fusion_t *f, pf_vec3_t gyr_rad_s, pf_vec3_t acc, pf_vec3_t mag)
{
    PF_ASSERT(f != 0);
#if PF_FUSION_ROBUST
    if (f->mode == PF_FUSION_MODE_ROBUST) {
#if PF_FIXED
        return pf_robust_fx_update(&f->m.robust, gyr_rad_s, acc, mag, 1);
#else
        return pf_robust_update(&f->m.robust, gyr_rad_s, acc, mag, 1);
#endif
    }
#endif
#if PF_FUSION_PAPER
#if PF_FIXED
    if (f->m.paper.state.flags & PF_ATT_REF) {
        return pf_paper_fx_update(&f->m.paper, gyr_rad_s, acc, mag);
    }
#endif
    return pf_paper_update(&f->m.paper, gyr_rad_s, acc, mag);
#else
    return PF_E_PARAM; /* not reached: init admits only the modes compiled in */
#endif
}

pf_status_t pf_fusion_update_imu(pf_fusion_t *f, pf_vec3_t gyr_rad_s, pf_vec3_t acc)
{
    PF_ASSERT(f != 0);
#if PF_FUSION_ROBUST
    if (f->mode == PF_FUSION_MODE_ROBUST) {
#if PF_FIXED
        return pf_robust_fx_update(&f->m.robust, gyr_rad_s, acc, acc, 0);
#else
        return pf_robust_update(&f->m.robust, gyr_rad_s, acc, acc, 0);
#endif
    }
#endif
#if PF_FUSION_PAPER
#if PF_FIXED
    return pf_paper_fx_update_imu(&f->m.paper, gyr_rad_s, acc);
#else
    return pf_paper_update_imu(&f->m.paper, gyr_rad_s, acc);
#endif
#else
    return PF_E_PARAM; /* not reached */
#endif
}

/* The per-sample-period steps: use_mag = 0 is the 6-axis step. */
static pf_status_t pf_fusion_step_dt(pf_fusion_t *f, pf_vec3_t gyr_rad_s, pf_vec3_t acc,
                                     pf_vec3_t mag, int use_mag, float dt_s)
{
    PF_ASSERT(f != 0);
#if PF_FUSION_ROBUST
    if (f->mode == PF_FUSION_MODE_ROBUST) {
#if PF_FIXED
        return pf_robust_fx_update_dt(&f->m.robust, gyr_rad_s, acc, mag, use_mag, dt_s);
#else
        return pf_robust_update_dt(&f->m.robust, gyr_rad_s, acc, mag, use_mag, dt_s);
#endif
    }
#endif
#if PF_FUSION_PAPER
#if PF_FIXED
    if (!use_mag || (f->m.paper.state.flags & PF_ATT_REF)) {
        return pf_paper_fx_update_dt(&f->m.paper, gyr_rad_s, acc, mag, use_mag, dt_s);
    }
#endif
    return pf_paper_update_dt(&f->m.paper, gyr_rad_s, acc, mag, use_mag, dt_s);
#else
    return PF_E_PARAM; /* not reached */
#endif
}

pf_status_t pf_fusion_update_dt(pf_fusion_t *f, pf_vec3_t gyr_rad_s, pf_vec3_t acc, pf_vec3_t mag,
                                float dt_s)
{
    return pf_fusion_step_dt(f, gyr_rad_s, acc, mag, 1, dt_s);
}

pf_status_t pf_fusion_update_imu_dt(pf_fusion_t *f, pf_vec3_t gyr_rad_s, pf_vec3_t acc,
                                    float dt_s)
{
    return pf_fusion_step_dt(f, gyr_rad_s, acc, acc, 0, dt_s);
}

static pf_vec3_t pf_row3(const float *p, size_t i)
{
    return pf_vec3(p[3u * i], p[3u * i + 1u], p[3u * i + 2u]);
}

/* Row k's attitude and status into the batch outputs. */
static void pf_put_row(const pf_fusion_t *f, size_t k, pf_status_t st, float *q_out,
                       int8_t *status_out)
{
    pf_quat_t q = pf_fusion_quat(f);
    status_out[k] = (int8_t)st;
    q_out[4u * k] = q.w;
    q_out[4u * k + 1u] = q.x;
    q_out[4u * k + 2u] = q.y;
    q_out[4u * k + 3u] = q.z;
}

void pf_fusion_update_batch(pf_fusion_t *f, size_t n, const float *gyr_rad_s, const float *acc,
                            const float *mag, const uint8_t *mag_new, float *q_out,
                            int8_t *status_out)
{
    size_t k;
    PF_ASSERT(f != 0);
#if PF_FUSION_PAPER && !PF_FIXED
    if (f->mode == PF_FUSION_MODE_PAPER) {
        pf_paper_update_batch(&f->m.paper, n, gyr_rad_s, acc, mag, mag_new, q_out, status_out);
        return;
    }
#endif
    for (k = 0u; k < n; ++k) {
        pf_status_t st;
        pf_vec3_t g = pf_row3(gyr_rad_s, k), a = pf_row3(acc, k);
        if (mag == 0 || (mag_new != 0 && !mag_new[k])) {
            st = pf_fusion_update_imu(f, g, a);
        } else {
            st = pf_fusion_update(f, g, a, pf_row3(mag, k));
        }
        pf_put_row(f, k, st, q_out, status_out);
    }
}

void pf_fusion_update_batch_dt(pf_fusion_t *f, size_t n, const float *gyr_rad_s,
                               const float *acc, const float *mag, const uint8_t *mag_new,
                               const float *dt_s, float *q_out, int8_t *status_out)
{
    size_t k;
    PF_ASSERT(f != 0 && dt_s != 0);
    for (k = 0u; k < n; ++k) {
        pf_vec3_t g = pf_row3(gyr_rad_s, k), a = pf_row3(acc, k);
        int use_mag = mag != 0 && (mag_new == 0 || mag_new[k]);
        pf_status_t st = pf_fusion_step_dt(f, g, a, use_mag ? pf_row3(mag, k) : a, use_mag,
                                           dt_s[k]);
        pf_put_row(f, k, st, q_out, status_out);
    }
}

pf_status_t pf_fusion_set_quat(pf_fusion_t *f, pf_quat_t q)
{
    PF_ASSERT(f != 0);
#if PF_FUSION_ROBUST
    if (f->mode == PF_FUSION_MODE_ROBUST) {
        return pf_robust_set_quat(&f->m.robust, q);
    }
#endif
#if PF_FUSION_PAPER
    return pf_paper_set_quat(&f->m.paper, q);
#else
    return PF_E_PARAM; /* not reached */
#endif
}

pf_vec3_t pf_fusion_lin_acc(const pf_fusion_t *f, pf_vec3_t acc)
{
    PF_ASSERT(f != 0);
#if PF_FUSION_ROBUST
    if (f->mode == PF_FUSION_MODE_ROBUST) {
        return pf_robust_lin_acc(&f->m.robust, acc);
    }
#endif
    (void)f;
    (void)acc;
    return pf_vec3(NAN, NAN, NAN);
}

void pf_fusion_update_batch_ex(pf_fusion_t *f, size_t n, const float *gyr_rad_s,
                               const float *acc, const float *mag, const uint8_t *mag_new,
                               const float *dt_s, float *q_out, int8_t *status_out,
                               uint32_t *flags_out, float *bias_out, float *lin_acc_out)
{
    size_t k;
    PF_ASSERT(f != 0);
    if (flags_out == 0 && bias_out == 0 && lin_acc_out == 0) {
        if (dt_s != 0) {
            pf_fusion_update_batch_dt(f, n, gyr_rad_s, acc, mag, mag_new, dt_s, q_out,
                                      status_out);
        } else {
            pf_fusion_update_batch(f, n, gyr_rad_s, acc, mag, mag_new, q_out, status_out);
        }
        return;
    }
    for (k = 0u; k < n; ++k) {
        pf_vec3_t g = pf_row3(gyr_rad_s, k), a = pf_row3(acc, k);
        int use_mag = mag != 0 && (mag_new == 0 || mag_new[k]);
        pf_status_t st;
        if (dt_s != 0) {
            st = pf_fusion_step_dt(f, g, a, use_mag ? pf_row3(mag, k) : a, use_mag, dt_s[k]);
        } else if (use_mag) {
            st = pf_fusion_update(f, g, a, pf_row3(mag, k));
        } else {
            st = pf_fusion_update_imu(f, g, a);
        }
        pf_put_row(f, k, st, q_out, status_out);
        if (flags_out != 0) {
            flags_out[k] = pf_fusion_flags(f);
        }
        if (bias_out != 0) {
            pf_vec3_t b = pf_fusion_bias(f);
            bias_out[3u * k] = b.x;
            bias_out[3u * k + 1u] = b.y;
            bias_out[3u * k + 2u] = b.z;
        }
        if (lin_acc_out != 0) {
            pf_vec3_t l = pf_fusion_lin_acc(f, a);
            lin_acc_out[3u * k] = l.x;
            lin_acc_out[3u * k + 1u] = l.y;
            lin_acc_out[3u * k + 2u] = l.z;
        }
    }
}
