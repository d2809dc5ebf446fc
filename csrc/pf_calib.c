/*
 * pf_calib.c - gyro bias, the paper's sphere fit and a full ellipsoid fit,
 * eq. (1)-(6). See pf_calib.h.
 *
 * Numerics: integer sums for the gyro; for the field fits only IEEE add,
 * subtract, multiply, divide and pf_sqrtf/pf_rsqrtf (integer-seeded), so the
 * host build and the Cortex-M3 build give bit-identical results
 * (-ffp-contract=off). No libm call is made.
 *
 * Field fits, in the accumulator's coordinates x = (m - centre) / radius and
 * with the field normalised to 1: the calibrated vector is W (x - e), e the
 * centre, and A = W^2 (symmetric positive definite; diagonal for the paper's
 * model, where A_kk = g_k^2 of eq. (3)). The residual of eq. (4)-(5) is
 *     u(x) = (x - e)^T A (x - e) - 1 = phi(x)^T p,
 * phi = (x^2, y^2, z^2, xy, xz, yz, x, y, z, 1) and
 * p = (A_xx, A_yy, A_zz, 2 A_xy, 2 A_xz, 2 A_yz, -2 A e, e^T A e - 1),
 * so the objective eq. (6) is U / n = p^T M p with M = mean(phi phi^T), whose
 * entries are the means of the degree <= 4 monomials: the exact objective,
 * its gradient and its Gauss-Newton matrix need nothing but the 35 sums.
 */
#include "pf_calib.h"
#include "pf_linalg.h"
#include "pf_sensors.h"

/* Largest linear system: the ellipsoid's 10 quadric coefficients. */
#define PF_CAL_N 10
/* Samples farther than this many prior radii from the prior centre are
 * garbage (or the prior is wrong by orders of magnitude); x^4 would also
 * lose the other samples' digits in the sums. */
#define PF_CAL_MAX_X 1.0e4f

#define PF_PI_180 0.0174532925f
/* Smallest normal float: gains below it would be subnormal (digits lost). */
#define PF_CAL_FLT_MIN 1.17549435e-38f

typedef float pf_cal_mat_t[PF_CAL_N][PF_CAL_N];

static const pf_calib_gyro_params_t pf_calib_gyro_defaults = PF_CALIB_GYRO_PARAMS_DEFAULT;
static const pf_calib_fit_params_t pf_calib_fit_defaults = PF_CALIB_FIT_PARAMS_DEFAULT;

/* ---- gyro bias, eq. (1)-(2) ------------------------------------------- */

float pf_calib_gyro_gain(uint32_t fs_sel)
{
    return (fs_sel < 4u)
               ? PF_PI_180 / pf_mpu6050_gyro_lsb_per_dps((pf_mpu6050_gyro_fs_t)fs_sel)
               : 0.0f;
}

pf_status_t pf_calib_gyro_init(pf_calib_gyro_t *c, const pf_calib_gyro_params_t *params)
{
    const pf_calib_gyro_params_t *p = params;
    pf_status_t st = PF_OK;
    float lsb_std;
    uint32_t k;
    PF_ASSERT(c != 0 && params != 0);

    if (p->fs_sel > 3u || !pf_isfinite(p->max_std_dps) || !(p->max_std_dps > 0.0f) ||
        p->min_samples < 2u || p->min_samples > PF_CALIB_GYRO_MAX_SAMPLES) {
        st = PF_E_CALIB_PARAM;
        p = &pf_calib_gyro_defaults;
    }
    for (k = 0; k < 3u; ++k) {
        c->sum[k] = 0;
        c->sum_sq[k] = 0u;
    }
    c->n = 0u;
    c->n_saturated = 0u;
    c->gain_rad_s_lsb = pf_calib_gyro_gain(p->fs_sel);
    lsb_std = p->max_std_dps * PF_PI_180 / c->gain_rad_s_lsb; /* deg/s -> counts */
    c->max_var_lsb2 = lsb_std * lsb_std;
    c->min_samples = p->min_samples;
    return st;
}

pf_status_t pf_calib_gyro_add(pf_calib_gyro_t *c, int16_t gx, int16_t gy, int16_t gz)
{
    int32_t v[3];
    uint32_t k;
    PF_ASSERT(c != 0);
    v[0] = gx;
    v[1] = gy;
    v[2] = gz;
    for (k = 0; k < 3u; ++k) {
        if (v[k] == -32768 || v[k] == 32767) {
            c->n_saturated++;
            return PF_E_CALIB_OVERFLOW;
        }
    }
    if (c->n >= PF_CALIB_GYRO_MAX_SAMPLES) {
        return PF_E_CALIB_FULL;
    }
    for (k = 0; k < 3u; ++k) {
        c->sum[k] += v[k];
        c->sum_sq[k] += (uint64_t)(v[k] * v[k]); /* < 2^30: exact in 32 bits */
    }
    c->n++;
    return PF_OK;
}

pf_status_t pf_calib_gyro_solve(const pf_calib_gyro_t *c, pf_calib_gyro_result_t *out)
{
    float bias[3], sd[3];
    float nf, zro_lsb;
    uint32_t k;
    int moving = c->n_saturated != 0u, constant = 0, off_zero = 0;
    PF_ASSERT(c != 0 && out != 0);

    if (c->n < c->min_samples) {
        /* Every sample at a rail: the output is pinned there. */
        return (c->n == 0u && c->n_saturated >= c->min_samples) ? PF_E_CALIB_STUCK
                                                                 : PF_E_CALIB_FEW;
    }
    nf = (float)c->n;
    /* The zero-rate bound in counts: gain_rad_s_lsb is (pi / 180) / (LSB per deg/s). */
    zro_lsb = PF_CALIB_GYRO_MAX_ZRO_DPS * PF_PI_180 / c->gain_rad_s_lsb;
    for (k = 0; k < 3u; ++k) {
        /* n sum(x^2) - (sum x)^2 = n^2 var, exact: n <= 2^16 keeps both
         * products below 2^62, and the difference is >= 0 (Cauchy-Schwarz). */
        uint64_t s_abs = (uint64_t)(c->sum[k] < 0 ? -c->sum[k] : c->sum[k]);
        uint64_t num = (uint64_t)c->n * c->sum_sq[k] - s_abs * s_abs;
        float var = (float)num / (nf * nf);
        bias[k] = (float)c->sum[k] / nf; /* eq. (1), mean of the N samples */
        sd[k] = pf_sqrtf(var);
        if (num == 0u) {
            /* One count throughout: the data sheet's rate noise (0.005 deg/s
             * per sqrt(Hz), above 0.2 counts rms at every range and filter
             * setting) makes that a stuck output, not a quiet one. */
            constant = 1;
        }
        if (var > c->max_var_lsb2) {
            moving = 1;
        }
        if (pf_absf(bias[k]) > zro_lsb) {
            off_zero = 1;
        }
    }
    if (constant) {
        return PF_E_CALIB_STUCK;
    }
    if (moving) {
        return PF_E_CALIB_MOTION;
    }
    if (off_zero) {
        /* The spread of rest around a mean no resting sensor reads. */
        return PF_E_CALIB_STUCK;
    }
    out->bias_lsb = pf_vec3(bias[0], bias[1], bias[2]);
    out->std_lsb = pf_vec3(sd[0], sd[1], sd[2]);
    out->gain_rad_s_lsb = c->gain_rad_s_lsb;
    out->n = c->n;
    return PF_OK;
}

pf_vec3_t pf_calib_gyro_apply(const pf_calib_gyro_result_t *r, int16_t gx, int16_t gy,
                              int16_t gz)
{
    /* eq. (2) */
    return pf_vec3(((float)gx - r->bias_lsb.x) * r->gain_rad_s_lsb,
                   ((float)gy - r->bias_lsb.y) * r->gain_rad_s_lsb,
                   ((float)gz - r->bias_lsb.z) * r->gain_rad_s_lsb);
}

/* ---- field fits: accumulator -------------------------------------------- */

/* Monomial t (t >= 4) is monomial parent[t] times coordinate var[t]; the
 * order is the one documented at pf_calib_fit_moments. */
static const uint8_t pf_mom_parent[PF_CALIB_NMOM] = {
    0, 0, 0, 0, 1, 2, 3, 2, 3, 3, 4, 5, 6, 7, 8, 9, 7, 8,
    9, 9, 10, 11, 12, 13, 14, 15, 16, 17, 18, 19, 16, 17, 18, 19, 19,
};
static const uint8_t pf_mom_var[PF_CALIB_NMOM] = {
    0, 0, 0, 0, 0, 0, 0, 1, 1, 2, 0, 0, 0, 0, 0, 0, 1, 1,
    1, 2, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 1, 1, 1, 1, 2,
};

/* Index of x^i y^j z^k in that order: the monomials of lower degree d come
 * first (d(d+1)(d+2)/6 of them), then those with a larger x exponent, then
 * those with a larger y exponent. */
static uint32_t pf_mom_idx(uint32_t i, uint32_t j, uint32_t k)
{
    uint32_t d = i + j + k;
    return d * (d + 1u) * (d + 2u) / 6u + (d - i) * (d - i + 1u) / 2u + (d - i - j);
}

pf_status_t pf_calib_fit_init(pf_calib_fit_t *a, const pf_calib_fit_params_t *params)
{
    const pf_calib_fit_params_t *p = params;
    pf_status_t st = PF_OK;
    uint32_t t;
    PF_ASSERT(a != 0 && params != 0);

    /* radius: NaN or 0 = from the first sample; else finite and > 0. */
    if (!pf_vec3_isfinite(p->centre) || p->radius < 0.0f ||
        (!pf_isfinite(p->radius) && p->radius == p->radius)) {
        st = PF_E_CALIB_PARAM;
        p = &pf_calib_fit_defaults;
    }
    a->centre = p->centre;
    if (pf_isfinite(p->radius) && p->radius > 0.0f) {
        a->radius = p->radius;
        a->inv_radius = 1.0f / p->radius;
    } else {
        a->radius = 0.0f;
        a->inv_radius = 0.0f;
    }
    a->reject = p->reject;
    for (t = 0; t < PF_CALIB_NMOM; ++t) {
        a->mom[t] = 0.0f;
        a->blk[t] = 0.0f;
    }
    a->n = 0u;
    a->n_blk = 0u;
    a->n_nonfinite = 0u;
    a->n_overflow = 0u;
    return st;
}

pf_status_t pf_calib_fit_add(pf_calib_fit_t *a, float mx, float my, float mz)
{
    float p[PF_CALIB_NMOM];
    pf_vec3_t d;
    uint32_t t;
    PF_ASSERT(a != 0);

    if (!pf_isfinite(mx) || !pf_isfinite(my) || !pf_isfinite(mz)) {
        a->n_nonfinite++;
        return PF_E_CALIB_SAMPLE;
    }
    /* A NaN reject compares unequal to everything: no test needed. */
    if (mx == a->reject || my == a->reject || mz == a->reject) {
        a->n_overflow++;
        return PF_E_CALIB_OVERFLOW;
    }
    if (a->n >= PF_CALIB_FIT_MAX_SAMPLES) {
        return PF_E_CALIB_FULL;
    }
    d = pf_vec3_sub(pf_vec3(mx, my, mz), a->centre);
    if (a->radius == 0.0f) {
        float r2 = pf_vec3_dot(d, d);
        if (!(r2 > 1.0e-30f) || !pf_isfinite(r2)) {
            a->n_nonfinite++;
            return PF_E_CALIB_SAMPLE;
        }
        a->inv_radius = pf_rsqrtf(r2);
        a->radius = r2 * a->inv_radius;
    }
    p[0] = 1.0f;
    p[1] = d.x * a->inv_radius;
    p[2] = d.y * a->inv_radius;
    p[3] = d.z * a->inv_radius;
    if (!(pf_absf(p[1]) <= PF_CAL_MAX_X && pf_absf(p[2]) <= PF_CAL_MAX_X &&
          pf_absf(p[3]) <= PF_CAL_MAX_X)) {
        a->n_nonfinite++;
        return PF_E_CALIB_SAMPLE;
    }
    for (t = 4; t < PF_CALIB_NMOM; ++t) {
        p[t] = p[pf_mom_parent[t]] * p[1u + pf_mom_var[t]];
    }
    for (t = 0; t < PF_CALIB_NMOM; ++t) {
        a->blk[t] += p[t];
    }
    a->n++;
    if (++a->n_blk == PF_CALIB_BLOCK) {
        for (t = 0; t < PF_CALIB_NMOM; ++t) {
            a->mom[t] += a->blk[t];
            a->blk[t] = 0.0f;
        }
        a->n_blk = 0u;
    }
    return PF_OK;
}

void pf_calib_fit_moments(const pf_calib_fit_t *a, float mom_out[PF_CALIB_NMOM])
{
    uint32_t t;
    PF_ASSERT(a != 0 && mom_out != 0);
    for (t = 0; t < PF_CALIB_NMOM; ++t) {
        mom_out[t] = a->mom[t] + a->blk[t];
    }
}

/* ---- field fits: solve --------------------------------------------------- */

/* Exponents of the quadric features phi. */
static const uint8_t pf_feat_exp[PF_CAL_N][3] = {
    { 2, 0, 0 }, { 0, 2, 0 }, { 0, 0, 2 }, { 1, 1, 0 }, { 1, 0, 1 },
    { 0, 1, 1 }, { 1, 0, 0 }, { 0, 1, 0 }, { 0, 0, 1 }, { 0, 0, 0 },
};

/* Parameters theta: A_xx, A_yy, A_zz, A_xy, A_xz, A_yz, e_x, e_y, e_z. The
 * paper's model uses the subset {0, 1, 2, 6, 7, 8}. */
#define PF_CAL_NTHETA 9
static const uint8_t pf_sphere_theta[6] = { 0, 1, 2, 6, 7, 8 };
static const uint8_t pf_ellipsoid_theta[9] = { 0, 1, 2, 3, 4, 5, 6, 7, 8 };

/* Free directions of the linear fit with trace(A) = 1 (A_zz eliminated):
 * feature index pairs (f, -z^2) for x^2 and y^2, plain features else. */
static const uint8_t pf_sphere_free[6] = { 0, 1, 6, 7, 8, 9 };
static const uint8_t pf_ellipsoid_free[9] = { 0, 1, 3, 4, 5, 6, 7, 8, 9 };

/* Symmetric A from theta (off-diagonals zero when absent). */
static void pf_cal_amat(const float th[PF_CAL_NTHETA], float am[3][3])
{
    am[0][0] = th[0];
    am[1][1] = th[1];
    am[2][2] = th[2];
    am[0][1] = am[1][0] = th[3];
    am[0][2] = am[2][0] = th[4];
    am[1][2] = am[2][1] = th[5];
}

/* Quadric coefficients p(theta) and, when jac is not NULL, dp/dtheta for the
 * parameters listed in sel (column j of jac = d p / d theta[sel[j]]). */
static void pf_cal_coeffs(const float th[PF_CAL_NTHETA], float pc[PF_CAL_N], pf_cal_mat_t jac,
                          const uint8_t *sel, uint32_t nsel)
{
    float am[3][3], ae[3];
    const float *e = &th[6];
    uint32_t i, j;
    pf_cal_amat(th, am);
    for (i = 0; i < 3u; ++i) {
        ae[i] = am[i][0] * e[0] + am[i][1] * e[1] + am[i][2] * e[2];
    }
    pc[0] = am[0][0];
    pc[1] = am[1][1];
    pc[2] = am[2][2];
    pc[3] = 2.0f * am[0][1];
    pc[4] = 2.0f * am[0][2];
    pc[5] = 2.0f * am[1][2];
    for (i = 0; i < 3u; ++i) {
        pc[6u + i] = -2.0f * ae[i];
    }
    pc[9] = e[0] * ae[0] + e[1] * ae[1] + e[2] * ae[2] - 1.0f;
    if (jac == 0) {
        return;
    }
    for (j = 0; j < nsel; ++j) {
        uint32_t t = sel[j];
        for (i = 0; i < PF_CAL_N; ++i) {
            jac[i][j] = 0.0f;
        }
        if (t < 3u) { /* A_tt */
            jac[t][j] = 1.0f;
            jac[6u + t][j] = -2.0f * e[t];
            jac[9][j] = e[t] * e[t];
        } else if (t < 6u) { /* A_uv, u < v: (0,1), (0,2), (1,2) */
            uint32_t u = (t == 5u) ? 1u : 0u;
            uint32_t v = (t == 3u) ? 1u : 2u;
            jac[t][j] = 2.0f;
            jac[6u + u][j] = -2.0f * e[v];
            jac[6u + v][j] = -2.0f * e[u];
            jac[9][j] = 2.0f * e[u] * e[v];
        } else { /* e_k */
            uint32_t k = t - 6u;
            for (i = 0; i < 3u; ++i) {
                jac[6u + i][j] = -2.0f * am[i][k];
            }
            jac[9][j] = 2.0f * ae[k];
        }
    }
}

/* p^T M p: the objective U / n of eq. (6) (normalised field). At a good fit
 * it is a small difference of O(1) terms, so *bound receives the scale of
 * its rounding error, 64 ulp of |p|^T |M| |p| (a sum of 100 products). */
static float pf_cal_objective(pf_cal_mat_t mm, const float pc[PF_CAL_N], float *bound)
{
    float u = 0.0f, mag = 0.0f;
    uint32_t i, j;
    for (i = 0; i < PF_CAL_N; ++i) {
        float r = 0.0f, ra = 0.0f;
        for (j = 0; j < PF_CAL_N; ++j) {
            r += mm[i][j] * pc[j];
            ra += pf_absf(mm[i][j] * pc[j]);
        }
        u += pc[i] * r;
        mag += pf_absf(pc[i]) * ra;
    }
    *bound = 64.0f * 1.1920929e-7f * mag;
    return u;
}

/* What distinguishes the two models in the solve. */
typedef struct {
    const uint8_t *fre; /* free features of the linear fit (pf_*_free) */
    const uint8_t *sel; /* parameters theta refined (pf_*_theta) */
    uint32_t nf;        /* their number */
    uint32_t min_n;     /* default fewest samples */
    int diagonal;       /* the paper's model: A (and W) diagonal */
} pf_cal_model_t;

static const pf_cal_model_t pf_cal_sphere_model = { pf_sphere_free, pf_sphere_theta, 6u, 100u, 1 };
static const pf_cal_model_t pf_cal_ellipsoid_model = { pf_ellipsoid_free, pf_ellipsoid_theta, 9u,
                                                       150u, 0 };

/* The normal matrix M = mean(phi phi^T): U / n = p^T M p, each entry the
 * mean of one degree <= 4 monomial. */
static void pf_cal_normal(const float mom[PF_CALIB_NMOM], float inv_n, pf_cal_mat_t mm)
{
    uint32_t i, j;
    for (i = 0; i < PF_CAL_N; ++i) {
        for (j = 0; j < PF_CAL_N; ++j) {
            mm[i][j] = mom[pf_mom_idx((uint32_t)pf_feat_exp[i][0] + pf_feat_exp[j][0],
                                      (uint32_t)pf_feat_exp[i][1] + pf_feat_exp[j][1],
                                      (uint32_t)pf_feat_exp[i][2] + pf_feat_exp[j][2])] *
                       inv_n;
        }
    }
}

/* The linear fit: p = e_{z^2} + sum_f t_f b_f with b_f = e_f - e_{z^2} for
 * f = x^2, y^2 (so trace A = 1) and b_f = e_f otherwise; minimising
 * p^T M p gives (B^T M B) t = -B^T M e_{z^2}. Writes the quadric
 * coefficients qv and the condition of B^T M B (from its eigenvalues);
 * PF_E_CALIB_SINGULAR when it is singular or above max_condition. */
static pf_status_t pf_cal_linear_fit(pf_cal_mat_t mm, const pf_cal_model_t *md,
                                     float max_condition, float qv[PF_CAL_N], float *condition)
{
    pf_cal_mat_t tmp, h, vec;
    float g[PF_CAL_N], t[PF_CAL_N], lmax, lmin;
    const uint8_t *fre = md->fre;
    uint32_t nf = md->nf, i, j;
    for (i = 0; i < PF_CAL_N; ++i) { /* tmp = M B */
        for (j = 0; j < nf; ++j) {
            uint32_t f = fre[j];
            tmp[i][j] = mm[i][f] - ((f < 2u) ? mm[i][2] : 0.0f);
        }
    }
    for (i = 0; i < nf; ++i) {
        uint32_t f = fre[i];
        for (j = 0; j < nf; ++j) {
            h[i][j] = tmp[f][j] - ((f < 2u) ? tmp[2][j] : 0.0f);
        }
        g[i] = -(mm[f][2] - ((f < 2u) ? mm[2][2] : 0.0f));
    }
    for (i = 0; i < nf; ++i) { /* a copy: Jacobi overwrites */
        for (j = 0; j < nf; ++j) {
            vec[i][j] = h[i][j];
        }
    }
    pf_linalg_jacobi(&vec[0][0], 0, nf, PF_CAL_N);
    lmax = lmin = vec[0][0];
    for (i = 1; i < nf; ++i) {
        lmax = (vec[i][i] > lmax) ? vec[i][i] : lmax;
        lmin = (vec[i][i] < lmin) ? vec[i][i] : lmin;
    }
    if (!(lmin > 0.0f) || !(lmax <= max_condition * lmin)) {
        return PF_E_CALIB_SINGULAR;
    }
    *condition = lmax / lmin;
    if (!pf_linalg_cholesky_solve(&h[0][0], g, t, nf, PF_CAL_N)) {
        return PF_E_CALIB_SINGULAR;
    }
    for (i = 0; i < PF_CAL_N; ++i) {
        qv[i] = 0.0f;
    }
    qv[2] = 1.0f;
    for (j = 0; j < nf; ++j) {
        qv[fre[j]] += t[j];
        if (fre[j] < 2u) {
            qv[2] -= t[j];
        }
    }
    return PF_OK;
}

/* The linear quadric as theta: A' from the quadratic part, the centre
 * e = -A'^-1 d / 2, then the scale that makes the constant term e^T A e - 1.
 * PF_E_CALIB_SHAPE when the quadric is not an ellipsoid. */
static pf_status_t pf_cal_quadric_theta(const float qv[PF_CAL_N], float th[PF_CAL_NTHETA])
{
    float am[3][3], h[3][3], g[3], kk;
    uint32_t i, j;
    th[0] = qv[0];
    th[1] = qv[1];
    th[2] = qv[2];
    th[3] = 0.5f * qv[3];
    th[4] = 0.5f * qv[4];
    th[5] = 0.5f * qv[5];
    pf_cal_amat(th, am);
    for (i = 0; i < 3u; ++i) {
        for (j = 0; j < 3u; ++j) {
            h[i][j] = am[i][j];
        }
        g[i] = -0.5f * qv[6u + i];
    }
    if (!pf_linalg_cholesky_solve(&h[0][0], g, &th[6], 3u, 3u)) {
        return PF_E_CALIB_SHAPE; /* quadratic part not positive definite */
    }
    kk = -qv[9];
    for (i = 0; i < 3u; ++i) {
        kk += th[6u + i] * (am[i][0] * th[6] + am[i][1] * th[7] + am[i][2] * th[8]);
    }
    if (!(kk > 0.0f) || !pf_isfinite(kk)) {
        return PF_E_CALIB_SHAPE;
    }
    kk = 1.0f / kk;
    for (i = 0; i < 6u; ++i) {
        th[i] *= kk;
    }
    return PF_OK;
}

/* Gauss-Newton on the exact objective: U / n = p^T M p, gradient
 * 2 J^T M p, Gauss-Newton matrix 2 J^T M J, all exact from the moments.
 * From the linear solution Gauss-Newton is in its region of quadratic
 * convergence, so full steps are taken; a step that raises U by more than
 * U's own rounding bound (near the optimum U is a difference of O(1) terms
 * and cannot tell better from worse there) is halved, up to 4 times.
 * Refines th in place; writes rms_linear_pct, rms_pct and iterations. */
static void pf_cal_refine(pf_cal_mat_t mm, const pf_cal_model_t *md, uint32_t iterations,
                          float th[PF_CAL_NTHETA], pf_calib_quality_t *qo)
{
    pf_cal_mat_t h, tmp, jac;
    float g[PF_CAL_N], t[PF_CAL_N], pc[PF_CAL_N], u_cur, u_tol;
    const uint8_t *sel = md->sel;
    uint32_t nf = md->nf, i, j, k, it;
    pf_cal_coeffs(th, pc, 0, sel, nf);
    u_cur = pf_cal_objective(mm, pc, &u_tol);
    qo->rms_linear_pct = 50.0f * pf_sqrtf(u_cur);
    qo->iterations = 0u;
    for (it = 0; it < iterations; ++it) {
        float step = 0.0f, trial[PF_CAL_NTHETA], ptrial[PF_CAL_N], mp[PF_CAL_N];
        uint32_t half;
        int accepted = 0;
        pf_cal_coeffs(th, pc, jac, sel, nf);
        for (i = 0; i < PF_CAL_N; ++i) { /* tmp = M J, mp = M p */
            float r = 0.0f;
            for (j = 0; j < nf; ++j) {
                float s = 0.0f;
                for (k = 0; k < PF_CAL_N; ++k) {
                    s += mm[i][k] * jac[k][j];
                }
                tmp[i][j] = s;
            }
            for (k = 0; k < PF_CAL_N; ++k) {
                r += mm[i][k] * pc[k];
            }
            mp[i] = r;
        }
        for (i = 0; i < nf; ++i) {
            float r = 0.0f;
            for (j = 0; j < nf; ++j) {
                float s = 0.0f;
                for (k = 0; k < PF_CAL_N; ++k) {
                    s += jac[k][i] * tmp[k][j];
                }
                h[i][j] = s;
            }
            for (k = 0; k < PF_CAL_N; ++k) {
                r += jac[k][i] * mp[k];
            }
            g[i] = -r;
        }
        if (!pf_linalg_cholesky_solve(&h[0][0], g, t, nf, PF_CAL_N)) {
            break;
        }
        for (half = 0; half < 5u && !accepted; ++half) {
            float u_new;
            for (i = 0; i < PF_CAL_NTHETA; ++i) {
                trial[i] = th[i];
            }
            for (j = 0; j < nf; ++j) {
                trial[sel[j]] += t[j];
            }
            pf_cal_coeffs(trial, ptrial, 0, sel, nf);
            u_new = pf_cal_objective(mm, ptrial, &u_tol);
            if (u_new <= u_cur + u_tol) {
                u_cur = u_new;
                accepted = 1;
                for (i = 0; i < PF_CAL_NTHETA; ++i) {
                    th[i] = trial[i];
                }
            } else {
                for (j = 0; j < nf; ++j) {
                    t[j] *= 0.5f;
                }
            }
        }
        if (!accepted) {
            break;
        }
        qo->iterations++;
        for (j = 0; j < nf; ++j) {
            float s = pf_absf(t[j]);
            step = (s > step) ? s : step;
        }
        if (step < 1.0e-6f) { /* about 10 ulp of the O(1) parameters */
            break;
        }
    }
    qo->rms_pct = 50.0f * pf_sqrtf(u_cur > 0.0f ? u_cur : 0.0f);
}

/* W = sqrt(A) = V sqrt(L) V^T (exactly diagonal for the paper's model);
 * PF_E_CALIB_SHAPE unless A is positive definite. */
static pf_status_t pf_cal_sqrt(const float th[PF_CAL_NTHETA], int diagonal, float wm[3][3])
{
    float am[3][3], h[3][3], vec[3][3], g[3];
    uint32_t i, j, k;
    pf_cal_amat(th, am);
    for (i = 0; i < 3u; ++i) {
        for (j = 0; j < 3u; ++j) {
            h[i][j] = am[i][j];
        }
    }
    pf_linalg_jacobi(&h[0][0], &vec[0][0], 3u, 3u);
    for (k = 0; k < 3u; ++k) {
        if (!(h[k][k] > 0.0f) || !pf_isfinite(h[k][k])) {
            return PF_E_CALIB_SHAPE;
        }
        g[k] = pf_sqrtf(h[k][k]);
    }
    for (i = 0; i < 3u; ++i) {
        for (j = 0; j < 3u; ++j) {
            wm[i][j] = vec[i][0] * g[0] * vec[j][0] + vec[i][1] * g[1] * vec[j][1] +
                       vec[i][2] * g[2] * vec[j][2];
        }
    }
    if (diagonal) { /* exactly diagonal: no rounding from the rotation */
        for (i = 0; i < 3u; ++i) {
            for (j = 0; j < 3u; ++j) {
                wm[i][j] = (i == j) ? pf_sqrtf(am[i][i]) : 0.0f;
            }
        }
    }
    return PF_OK;
}

/* Coverage and mean direction: the covariance of the calibrated directions
 * W (x - e), from the first and second moments (c / G has length 1 to
 * within the residual). Chosen over a bitmask of occupied direction cells
 * because it needs no state beyond the sums, it is taken about the fitted
 * centre (cells would have to be binned about the prior centre, before any
 * fit), and its smallest eigenvalue is what makes the offset and gain along
 * that direction observable. Measured about the fitted centre, a wrong fit
 * (a tiny sphere through a one-pose cloud) can look covered: the residual
 * check catches that case. */
static void pf_cal_coverage(const float mom[PF_CALIB_NMOM], float inv_n,
                            const float th[PF_CAL_NTHETA], const float wm[3][3],
                            pf_calib_quality_t *qo)
{
    float mean[3], cov[3][3], h[3][3], dm[3], um[3], lmin;
    uint32_t i, j, k;
    mean[0] = mom[1] * inv_n;
    mean[1] = mom[2] * inv_n;
    mean[2] = mom[3] * inv_n;
    for (i = 0; i < 3u; ++i) { /* covariance of x: mean(x x^T) - mean mean^T */
        for (j = 0; j < 3u; ++j) {
            uint32_t ex[3] = { 0u, 0u, 0u };
            ex[i] += 1u;
            ex[j] += 1u;
            cov[i][j] = mom[pf_mom_idx(ex[0], ex[1], ex[2])] * inv_n - mean[i] * mean[j];
        }
    }
    for (i = 0; i < 3u; ++i) { /* W cov W */
        for (j = 0; j < 3u; ++j) {
            float s = 0.0f;
            for (k = 0; k < 3u; ++k) {
                s += wm[i][0] * cov[0][k] * wm[k][j] + wm[i][1] * cov[1][k] * wm[k][j] +
                     wm[i][2] * cov[2][k] * wm[k][j];
            }
            h[i][j] = s;
        }
    }
    pf_linalg_jacobi(&h[0][0], 0, 3u, 3u);
    lmin = h[0][0];
    lmin = (h[1][1] < lmin) ? h[1][1] : lmin;
    lmin = (h[2][2] < lmin) ? h[2][2] : lmin;
    lmin *= 3.0f;
    qo->coverage = (lmin > 1.0f) ? 1.0f : ((lmin > 0.0f) ? lmin : 0.0f);
    for (i = 0; i < 3u; ++i) {
        dm[i] = mean[i] - th[6u + i];
    }
    for (i = 0; i < 3u; ++i) {
        um[i] = wm[i][0] * dm[0] + wm[i][1] * dm[1] + wm[i][2] * dm[2];
    }
    qo->mean_dir = pf_sqrtf(um[0] * um[0] + um[1] * um[1] + um[2] * um[2]);
}

/* Both models' solve, step by step: checks, normal matrix, linear fit,
 * quadric to theta, Gauss-Newton refinement, sqrt(A), coverage, then the
 * acceptance checks. On success writes theta (A and e in accumulator
 * coordinates), W = sqrt(A) and the quality metrics. */
static pf_status_t pf_cal_solve(const pf_calib_fit_t *a, const pf_calib_solve_params_t *sp,
                                const pf_cal_model_t *md, float th[PF_CAL_NTHETA],
                                float wm[3][3], pf_calib_quality_t *qo)
{
    float mom[PF_CALIB_NMOM], qv[PF_CAL_N], inv_n;
    pf_cal_mat_t mm;
    uint32_t min_n = sp->min_samples ? sp->min_samples : md->min_n;
    pf_status_t st;

    if (!pf_isfinite(sp->field) || !(sp->field > 0.0f) || !(sp->min_coverage >= 0.0f) ||
        !(sp->min_coverage <= 1.0f) || !pf_isfinite(sp->max_condition) ||
        !(sp->max_condition > 1.0f) || sp->iterations > 100u || !pf_isfinite(sp->max_rms_pct) ||
        !(sp->max_rms_pct > 0.0f)) {
        return PF_E_CALIB_PARAM;
    }
    if (a->n < min_n || a->n < 10u) {
        return PF_E_CALIB_FEW;
    }
    pf_calib_fit_moments(a, mom);
    inv_n = 1.0f / (float)a->n;
    pf_cal_normal(mom, inv_n, mm);
    st = pf_cal_linear_fit(mm, md, sp->max_condition, qv, &qo->condition);
    if (st != PF_OK) {
        return st;
    }
    st = pf_cal_quadric_theta(qv, th);
    if (st != PF_OK) {
        return st;
    }
    pf_cal_refine(mm, md, sp->iterations, th, qo);
    st = pf_cal_sqrt(th, md->diagonal, wm);
    if (st != PF_OK) {
        return st;
    }
    pf_cal_coverage(mom, inv_n, th, (const float(*)[3])wm, qo);
    qo->n = a->n;
    qo->n_rejected = a->n_nonfinite + a->n_overflow;
    if (!(qo->rms_pct <= sp->max_rms_pct)) {
        return PF_E_CALIB_RESIDUAL;
    }
    if (!(qo->coverage >= sp->min_coverage)) {
        return PF_E_CALIB_COVERAGE;
    }
    return PF_OK;
}

/* Accumulator coordinates -> sample units: x = (m - centre) / r, so
 * W (x - e) G = (G W / r) (m + o) with o = -(centre + r e). */
static pf_vec3_t pf_cal_offset(const pf_calib_fit_t *a, const float th[PF_CAL_NTHETA])
{
    return pf_vec3(-(a->centre.x + a->radius * th[6]), -(a->centre.y + a->radius * th[7]),
                   -(a->centre.z + a->radius * th[8]));
}

pf_status_t pf_calib_sphere_solve(const pf_calib_fit_t *a, const pf_calib_solve_params_t *sp,
                                  pf_calib_sphere_t *out)
{
    float th[PF_CAL_NTHETA], wm[3][3], s;
    pf_vec3_t off, gain;
    pf_calib_quality_t q;
    pf_status_t st;
    PF_ASSERT(a != 0 && sp != 0 && out != 0);
    st = pf_cal_solve(a, sp, &pf_cal_sphere_model, th, wm, &q);
    if (st != PF_OK) {
        return st;
    }
    s = sp->field * a->inv_radius;
    off = pf_cal_offset(a, th);
    gain = pf_vec3(wm[0][0] * s, wm[1][1] * s, wm[2][2] * s);
    /* A field near FLT_MAX (or FLT_MIN) over the samples' radius has gains
     * that float cannot hold: refuse rather than return Inf or 0. */
    if (!pf_vec3_isfinite(off) || !pf_vec3_isfinite(gain) || !(gain.x >= PF_CAL_FLT_MIN) ||
        !(gain.y >= PF_CAL_FLT_MIN) || !(gain.z >= PF_CAL_FLT_MIN)) {
        return PF_E_CALIB_PARAM;
    }
    out->offset = off;
    out->gain = gain;
    out->quality = q;
    return PF_OK;
}

pf_status_t pf_calib_ellipsoid_solve(const pf_calib_fit_t *a, const pf_calib_solve_params_t *sp,
                                     pf_calib_ellipsoid_t *out)
{
    float th[PF_CAL_NTHETA], wm[3][3], w[3][3], s;
    pf_vec3_t off;
    pf_calib_quality_t q;
    pf_status_t st;
    uint32_t i, j;
    int ok;
    PF_ASSERT(a != 0 && sp != 0 && out != 0);
    st = pf_cal_solve(a, sp, &pf_cal_ellipsoid_model, th, wm, &q);
    if (st != PF_OK) {
        return st;
    }
    s = sp->field * a->inv_radius;
    off = pf_cal_offset(a, th);
    ok = pf_vec3_isfinite(off);
    for (i = 0; i < 3u; ++i) {
        for (j = 0; j < 3u; ++j) {
            /* symmetrise: V sqrt(L) V^T is symmetric up to rounding */
            w[i][j] = 0.5f * (wm[i][j] + wm[j][i]) * s;
            ok = ok && pf_isfinite(w[i][j]);
        }
        ok = ok && w[i][i] >= PF_CAL_FLT_MIN;
    }
    if (!ok) { /* field out of float range for these samples, as for the sphere */
        return PF_E_CALIB_PARAM;
    }
    out->offset = off;
    for (i = 0; i < 3u; ++i) {
        for (j = 0; j < 3u; ++j) {
            out->w[i][j] = w[i][j];
        }
    }
    out->quality = q;
    return PF_OK;
}

static void pf_cal_affine(pf_vec3_t b, const float m[3][3], pf_calib_affine_t *out)
{
    uint32_t i, j;
    out->b = b;
    for (i = 0; i < 3u; ++i) {
        for (j = 0; j < 3u; ++j) {
            out->m[i][j] = m[i][j];
        }
    }
}

void pf_calib_affine_from_gyro(const pf_calib_gyro_result_t *r, pf_calib_affine_t *out)
{
    const float k = r->gain_rad_s_lsb;
    const float m[3][3] = { { k, 0.0f, 0.0f }, { 0.0f, k, 0.0f }, { 0.0f, 0.0f, k } };
    PF_ASSERT(r != 0 && out != 0);
    pf_cal_affine(r->bias_lsb, m, out);
}

void pf_calib_affine_from_sphere(const pf_calib_sphere_t *cal, pf_calib_affine_t *out)
{
    const float m[3][3] = { { cal->gain.x, 0.0f, 0.0f },
                            { 0.0f, cal->gain.y, 0.0f },
                            { 0.0f, 0.0f, cal->gain.z } };
    PF_ASSERT(cal != 0 && out != 0);
    pf_cal_affine(pf_vec3_scale(cal->offset, -1.0f), m, out);
}

void pf_calib_affine_from_ellipsoid(const pf_calib_ellipsoid_t *cal, pf_calib_affine_t *out)
{
    PF_ASSERT(cal != 0 && out != 0);
    pf_cal_affine(pf_vec3_scale(cal->offset, -1.0f), cal->w, out);
}
