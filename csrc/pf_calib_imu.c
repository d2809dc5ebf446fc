/*
 * pf_calib_imu.c - gyro 3x3 and accelerometer 9-parameter calibration from a
 * session of static poses joined by rotations. See pf_calib_imu.h.
 *
 * Numerics: integer sums for the poses; for the rest only IEEE add,
 * subtract, multiply, divide and pf_sqrtf / pf_rsqrtf (integer-seeded), so
 * the host and the Cortex-M3 builds give bit-identical results
 * (-ffp-contract=off). No libm call is made: rotations of small vectors go
 * through the series of the exponential map (terms to theta^4, error below
 * theta^6 / 46080, 1e-9 at 0.1 rad, each result renormalised).
 */
#include <stddef.h>

#include "pf_calib_imu.h"

#include "pf_linalg.h"

#define PF_IMU_PI_180 0.0174532925f
/* Gyro parameters: vec(E) row-major (E_ik at 3 i + k), then the magnetometer
 * frame's rotation. */
#define PF_IMU_NP 12u
/* Exponential-mean weight of the detector's short means: 8 samples. */
#define PF_IMU_EW 0.125f
/* The rest reference follows the open pose's mean every this many samples. */
#define PF_IMU_REF_EVERY 32u
/* Accelerometer fits above this rms (percent of G) are refused: a pose
 * mean that far off the sphere is not at rest. */
#define PF_IMU_ACC_MAX_RMS_PCT 5.0f

#define PF_IMU_FLAG_POSE 1u
#define PF_IMU_FLAG_MOTION 2u
#define PF_IMU_FLAG_SAT 4u
#define PF_IMU_FLAG_HOLD_POSE 8u
#define PF_IMU_FLAG_HOLD_SPLIT 16u
/* A hold admits rates this many times still_dps: a hand's tremor, not a motion. */
#define PF_IMU_HOLD_X 10.0f
#define PF_IMU_U16_MAX 65535u

static const pf_calib_imu_params_t pf_imu_defaults = PF_CALIB_IMU_PARAMS_DEFAULT;

/* ---- small rotations ------------------------------------------------------ */

/* exp of the rotation vector v as a unit quaternion, by the series of
 * cos(t/2) and sin(t/2)/t (see the file comment), renormalised. */
static pf_quat_t pf_imu_qexp(const float v[3])
{
    float t2 = v[0] * v[0] + v[1] * v[1] + v[2] * v[2];
    float c = 1.0f - t2 * (0.125f - t2 * (1.0f / 384.0f));
    float s = 0.5f - t2 * ((1.0f / 48.0f) - t2 * (1.0f / 3840.0f));
    return pf_quat_normalize(pf_quat(c, v[0] * s, v[1] * s, v[2] * s));
}

/* Rotation matrix of the unit quaternion q (v_out = R v_in rotates as q). */
static void pf_imu_qmat(pf_quat_t q, float r[3][3])
{
    float xx = q.x * q.x, yy = q.y * q.y, zz = q.z * q.z;
    float xy = q.x * q.y, xz = q.x * q.z, yz = q.y * q.z;
    float wx = q.w * q.x, wy = q.w * q.y, wz = q.w * q.z;
    r[0][0] = 1.0f - 2.0f * (yy + zz);
    r[0][1] = 2.0f * (xy - wz);
    r[0][2] = 2.0f * (xz + wy);
    r[1][0] = 2.0f * (xy + wz);
    r[1][1] = 1.0f - 2.0f * (xx + zz);
    r[1][2] = 2.0f * (yz - wx);
    r[2][0] = 2.0f * (xz - wy);
    r[2][1] = 2.0f * (yz + wx);
    r[2][2] = 1.0f - 2.0f * (xx + yy);
}

/* ---- init and accumulation ------------------------------------------------ */

pf_status_t pf_calib_imu_init(pf_calib_imu_t *c, const pf_calib_imu_params_t *params)
{
    static const float acc_lsb_per_g[4] = { 16384.0f, 8192.0f, 4096.0f, 2048.0f };
    const pf_calib_imu_params_t *p = params;
    pf_status_t st = PF_OK;
    float n;
    uint32_t i;
    PF_ASSERT(c != 0 && params != 0);

    if (!(p->dt_s > 0.0f) || !(p->dt_s <= 0.1f) || p->gyro_fs_sel > 3u || p->accel_fs_sel > 3u ||
        !pf_isfinite(p->still_dps) || !(p->still_dps > 0.0f) || !pf_isfinite(p->still_g) ||
        !(p->still_g > 0.0f) || !(p->settle_s >= 0.0f) || !(p->settle_s <= 10.0f) ||
        !(p->min_pose_s >= 0.0f) || !(p->min_pose_s <= 300.0f)) {
        st = PF_E_CALIB_PARAM;
        p = &pf_imu_defaults;
    }
    c->dt_s = p->dt_s;
    c->gain_rad_s_lsb = pf_calib_gyro_gain(p->gyro_fs_sel);
    c->still_lsb = p->still_dps * PF_IMU_PI_180 / c->gain_rad_s_lsb;
    c->still_acc_lsb = p->still_g * acc_lsb_per_g[p->accel_fs_sel];
    n = p->settle_s / p->dt_s + 0.5f;
    c->settle_n = (n >= 60000.0f) ? 60000u : (uint32_t)n; /* still_run is 16 bits */
    n = p->min_pose_s / p->dt_s + 0.5f;
    c->min_pose_n = (n >= (float)PF_CALIB_IMU_POSE_SAMPLES) ? PF_CALIB_IMU_POSE_SAMPLES
                                                            : (uint32_t)n;
    c->min_pose_n = (c->min_pose_n < 1u) ? 1u : c->min_pose_n;
    c->mag_reject = p->mag_reject;
    for (i = 0; i < 3u; ++i) {
        c->ref[i] = 0.0f;
        c->acc_ew[i] = 0.0f;
        c->ps_g2[i] = 0u;
        c->ps_g[i] = 0;
        c->ps_a[i] = 0;
        c->ps_m[i] = 0;
        c->mb[i] = 0.0f;
        c->bias_sum[i] = 0.0f;
    }
    c->still_run = 0u;
    c->hold_run = 0u;
    c->n_unsteady = 0u;
    c->n_split = 0u;
    for (i = 0; i < PF_CALIB_IMU_LAG * 9u; ++i) {
        c->ring[i / 9u][i % 9u] = 0;
    }
    c->ring_mag = 0u;
    c->ring_n = 0u;
    c->ring_head = 0u;
    c->flags = 0u;
    c->ps_n = 0u;
    c->ps_nm = 0u;
    c->mq[0] = 1.0f;
    for (i = 1; i < 4u; ++i) {
        c->mq[i] = 0.0f;
    }
    for (i = 0; i < 27u; ++i) {
        c->mj[i] = 0.0f;
    }
    for (i = 0; i < 9u; ++i) {
        c->ms1[i] = 0.0f;
    }
    c->mn = 0u;
    for (i = 0; i < 6u; ++i) {
        c->axes[i] = 0.0f;
    }
    c->bias_n = 0u;
    c->n_pose = 0u;
    c->n_short = 0u;
    c->n_over = 0u;
    for (i = 0; i < PF_CALIB_IMU_MAX_POSES; ++i) {
        pf_calib_imu_pose_t *ps = &c->pose[i];
        uint32_t k;
        for (k = 0; k < 3u; ++k) {
            ps->acc[k] = 0.0f;
            ps->mag[k] = 0.0f;
        }
        ps->gyro_std = 0.0f;
        ps->n = 0u;
        ps->n_mag = 0u;
    }
    for (i = 0; i + 1u < PF_CALIB_IMU_MAX_POSES; ++i) {
        pf_calib_imu_motion_t *m = &c->motion[i];
        uint32_t k;
        for (k = 0; k < 4u; ++k) {
            m->q[k] = (k == 0u) ? 1.0f : 0.0f;
        }
        m->j_scale = 0.0f;
        for (k = 0; k < 27u; ++k) {
            m->j[k] = 0;
        }
        m->saturated = 0u;
    }
    return st;
}

static int pf_imu_rail(int16_t v)
{
    return v == -32768 || v == 32767;
}

/* The open pose's statistics (bias in counts). */
static void pf_imu_pose_stats(const pf_calib_imu_t *c, pf_calib_imu_pose_t *ps, float bias[3])
{
    float nf = (float)c->ps_n;
    float sd = 0.0f;
    uint32_t k;
    for (k = 0; k < 3u; ++k) {
        /* n sum(g^2) - (sum g)^2 = n^2 var exactly: n <= 2^16 and |g| <= 2^15 keep
         * both products below 2^62, and the difference is >= 0. */
        uint64_t s_abs = (uint64_t)(c->ps_g[k] < 0 ? -(int64_t)c->ps_g[k] : (int64_t)c->ps_g[k]);
        uint64_t num = (uint64_t)c->ps_n * c->ps_g2[k] - s_abs * s_abs;
        float var = (float)num / (nf * nf);
        float s = pf_sqrtf(var);
        sd = (s > sd) ? s : sd;
        bias[k] = (float)c->ps_g[k] / nf;
        ps->acc[k] = (float)c->ps_a[k] / nf;
        ps->mag[k] = (c->ps_nm != 0u) ? (float)c->ps_m[k] / (float)c->ps_nm : 0.0f;
    }
    ps->gyro_std = sd;
    ps->n = (uint16_t)c->ps_n;
    ps->n_mag = (uint16_t)c->ps_nm;
}

/* The open motion closed by a pose of bias b_new: the rotation corrected for
 * a bias moving linearly from mb to b_new over the motion,
 *     d theta_start = -(sum_k A_k t_k dt / T) gain (b_new - mb),
 * applied in the start frame, and J quantised to int16. */
static void pf_imu_motion_close(const pf_calib_imu_t *c, const float b_new[3],
                                pf_calib_imu_motion_t *m)
{
    float corr[3], db[3], jmax = 0.0f, k, inv;
    pf_quat_t q;
    size_t r; /* a row: 3 r indexes an array, in size_t so nothing widens */
    uint32_t i;
    k = (c->mn != 0u) ? c->gain_rad_s_lsb / ((float)c->mn * c->dt_s) : 0.0f;
    for (i = 0; i < 3u; ++i) {
        db[i] = (b_new[i] - c->mb[i]) * k;
    }
    for (r = 0; r < 3u; ++r) {
        corr[r] = -(c->ms1[3u * r] * db[0] + c->ms1[3u * r + 1u] * db[1] +
                    c->ms1[3u * r + 2u] * db[2]);
    }
    q = pf_quat_normalize(pf_quat_mul(pf_imu_qexp(corr),
                                      pf_quat(c->mq[0], c->mq[1], c->mq[2], c->mq[3])));
    m->q[0] = q.w;
    m->q[1] = q.x;
    m->q[2] = q.y;
    m->q[3] = q.z;
    for (i = 0; i < 27u; ++i) {
        float a = pf_absf(c->mj[i]);
        jmax = (a > jmax) ? a : jmax;
    }
    m->j_scale = jmax * (1.0f / 32767.0f);
    inv = (jmax > 0.0f) ? 32767.0f / jmax : 0.0f;
    for (i = 0; i < 27u; ++i) {
        float v = c->mj[i] * inv;
        v += (v >= 0.0f) ? 0.5f : -0.5f;
        v = (v > 32767.0f) ? 32767.0f : ((v < -32767.0f) ? -32767.0f : v);
        m->j[i] = (int16_t)v;
    }
    m->saturated = (uint8_t)((c->flags & PF_IMU_FLAG_SAT) ? 1u : 0u);
}

static int pf_imu_open_pose_counts(const pf_calib_imu_t *c)
{
    return (c->flags & PF_IMU_FLAG_POSE) && c->ps_n >= c->min_pose_n &&
           c->n_pose < PF_CALIB_IMU_MAX_POSES;
}

static void pf_imu_close_pose(pf_calib_imu_t *c)
{
    float bias[3];
    uint32_t k;
    c->flags = (uint8_t)(c->flags & ~PF_IMU_FLAG_POSE);
    if (c->ps_n < c->min_pose_n) {
        /* the body did not turn: the open motion goes on */
        c->n_short = (uint16_t)((c->n_short < PF_IMU_U16_MAX) ? c->n_short + 1u : c->n_short);
        return;
    }
    if (c->n_pose >= PF_CALIB_IMU_MAX_POSES) {
        c->n_over = (uint16_t)((c->n_over < PF_IMU_U16_MAX) ? c->n_over + 1u : c->n_over);
        return;
    }
    pf_imu_pose_stats(c, &c->pose[c->n_pose], bias);
    if (c->flags & PF_IMU_FLAG_MOTION) {
        pf_imu_motion_close(c, bias, &c->motion[c->n_pose - 1u]);
    }
    for (k = 0; k < 3u; ++k) {
        c->ref[k] = bias[k];
        c->bias_sum[k] += (float)c->ps_g[k];
    }
    c->bias_n += c->ps_n;
    c->n_pose++;
    if ((c->flags & (PF_IMU_FLAG_HOLD_POSE | PF_IMU_FLAG_HOLD_SPLIT)) == PF_IMU_FLAG_HOLD_POSE) {
        c->flags = (uint8_t)(c->flags | PF_IMU_FLAG_HOLD_SPLIT);
        c->n_split = (uint16_t)((c->n_split < PF_IMU_U16_MAX) ? c->n_split + 1u : c->n_split);
    }
    c->flags = (uint8_t)(c->flags | PF_IMU_FLAG_HOLD_POSE);
    c->flags = (uint8_t)(c->flags & ~(PF_IMU_FLAG_MOTION | PF_IMU_FLAG_SAT));
    if (c->n_pose < PF_CALIB_IMU_MAX_POSES) {
        c->flags = (uint8_t)(c->flags | PF_IMU_FLAG_MOTION);
        c->mq[0] = 1.0f;
        c->mq[1] = c->mq[2] = c->mq[3] = 0.0f;
        for (k = 0; k < 27u; ++k) {
            c->mj[k] = 0.0f;
        }
        for (k = 0; k < 9u; ++k) {
            c->ms1[k] = 0.0f;
        }
        for (k = 0; k < 3u; ++k) {
            c->mb[k] = bias[k];
        }
        c->mn = 0u;
    }
}

/* One motion sample through the data-sheet gain and the start pose's bias:
 * q <- q exp(h), h = w0 dt; J += A (x) h; sum A t dt; the axes' w w^T. */
static void pf_imu_integrate(pf_calib_imu_t *c, const int16_t g[3], int sat)
{
    const float gdt = c->gain_rad_s_lsb * c->dt_s;
    float h[3], a[3][3], tdt;
    pf_quat_t q;
    uint32_t r, i;
    for (i = 0; i < 3u; ++i) {
        h[i] = ((float)g[i] - c->mb[i]) * gdt;
    }
    q = pf_quat_normalize(pf_quat_mul(pf_quat(c->mq[0], c->mq[1], c->mq[2], c->mq[3]),
                                      pf_imu_qexp(h)));
    c->mq[0] = q.w;
    c->mq[1] = q.x;
    c->mq[2] = q.y;
    c->mq[3] = q.z;
    pf_imu_qmat(q, a);
    tdt = ((float)c->mn + 0.5f) * c->dt_s * c->dt_s;
    for (r = 0; r < 3u; ++r) {
        for (i = 0; i < 3u; ++i) {
            float *jr = &c->mj[9u * r + 3u * i];
            jr[0] += a[r][i] * h[0];
            jr[1] += a[r][i] * h[1];
            jr[2] += a[r][i] * h[2];
            c->ms1[3u * r + i] += a[r][i] * tdt;
        }
    }
    c->axes[0] += h[0] * h[0];
    c->axes[1] += h[1] * h[1];
    c->axes[2] += h[2] * h[2];
    c->axes[3] += h[0] * h[1];
    c->axes[4] += h[0] * h[2];
    c->axes[5] += h[1] * h[2];
    c->mn++;
    if (sat) {
        c->flags = (uint8_t)(c->flags | PF_IMU_FLAG_SAT);
    }
}

/* The delayed sample: into the open pose, or into the open motion. */
static void pf_imu_process(pf_calib_imu_t *c, const int16_t *s, int has_mag, int is_static)
{
    uint32_t k;
    if (is_static) {
        if (!(c->flags & PF_IMU_FLAG_POSE)) {
            c->flags = (uint8_t)(c->flags | PF_IMU_FLAG_POSE);
            for (k = 0; k < 3u; ++k) {
                c->ps_g2[k] = 0u;
                c->ps_g[k] = 0;
                c->ps_a[k] = 0;
                c->ps_m[k] = 0;
            }
            c->ps_n = 0u;
            c->ps_nm = 0u;
        }
        if (c->ps_n >= PF_CALIB_IMU_POSE_SAMPLES) {
            return; /* a pose this long has all the information it can give */
        }
        for (k = 0; k < 3u; ++k) {
            int32_t g = s[k];
            c->ps_g[k] += g;
            c->ps_g2[k] += (uint64_t)(g * g); /* < 2^30 */
            c->ps_a[k] += s[3u + k];
        }
        if (has_mag) {
            for (k = 0; k < 3u; ++k) {
                c->ps_m[k] += s[6u + k];
            }
            c->ps_nm++;
        }
        c->ps_n++;
        if (c->ps_n % PF_IMU_REF_EVERY == 0u) {
            for (k = 0; k < 3u; ++k) {
                c->ref[k] = (float)c->ps_g[k] / (float)c->ps_n;
            }
        }
        return;
    }
    if (c->flags & PF_IMU_FLAG_POSE) {
        pf_imu_close_pose(c);
    }
    if (c->flags & PF_IMU_FLAG_MOTION) {
        pf_imu_integrate(c, s, pf_imu_rail(s[0]) || pf_imu_rail(s[1]) || pf_imu_rail(s[2]));
    }
}

pf_status_t pf_calib_imu_add(pf_calib_imu_t *c, const int16_t gyr[3], const int16_t acc[3],
                             const int16_t *mag)
{
    int sat = 0, still = 1, hold = 1, has_mag = 0;
    uint32_t k, slot;
    PF_ASSERT(c != 0 && gyr != 0 && acc != 0);

    if (c->n_pose >= PF_CALIB_IMU_MAX_POSES) {
        return PF_E_CALIB_FULL;
    }
    for (k = 0; k < 3u; ++k) {
        sat = sat || pf_imu_rail(gyr[k]) || pf_imu_rail(acc[k]);
    }
    if (mag != 0) {
        has_mag = mag[0] != c->mag_reject && mag[1] != c->mag_reject && mag[2] != c->mag_reject;
    }
    if (c->ring_n == 0u && c->n_pose == 0u && !(c->flags & PF_IMU_FLAG_POSE)) {
        for (k = 0; k < 3u; ++k) { /* the first sample seeds the short means */
            c->ref[k] = (float)gyr[k];
            c->acc_ew[k] = (float)acc[k];
        }
    }
    for (k = 0; k < 3u; ++k) {
        float dg = pf_absf((float)gyr[k] - c->ref[k]);
        float da = (float)acc[k] - c->acc_ew[k];
        still = still && dg <= c->still_lsb && pf_absf(da) <= c->still_acc_lsb;
        hold = hold && dg <= PF_IMU_HOLD_X * c->still_lsb;
        c->acc_ew[k] += da * PF_IMU_EW;
        if (c->n_pose == 0u && !(c->flags & PF_IMU_FLAG_POSE)) {
            c->ref[k] += ((float)gyr[k] - c->ref[k]) * PF_IMU_EW; /* no rest bias known yet */
        }
    }
    still = still && !sat;
    hold = hold && !sat;
    c->still_run = (uint16_t)(still ? ((c->still_run < PF_IMU_U16_MAX) ? c->still_run + 1u
                                                                        : c->still_run)
                                    : 0u);

    if (c->ring_n == PF_CALIB_IMU_LAG) { /* the oldest sample leaves the ring */
        slot = c->ring_head;
        pf_imu_process(c, c->ring[slot], (int)((c->ring_mag >> slot) & 1u),
                       (uint32_t)c->still_run >= c->settle_n + PF_CALIB_IMU_LAG + 1u);
        c->ring_head = (uint8_t)((slot + 1u) % PF_CALIB_IMU_LAG);
    } else {
        slot = (c->ring_head + c->ring_n) % PF_CALIB_IMU_LAG;
        c->ring_n++;
    }
    for (k = 0; k < 3u; ++k) {
        c->ring[slot][k] = gyr[k];
        c->ring[slot][3u + k] = acc[k];
        c->ring[slot][6u + k] = 0;
        if (has_mag) {
            c->ring[slot][6u + k] = mag[k];
        }
    }
    c->ring_mag = (uint8_t)(has_mag ? (c->ring_mag | (1u << slot)) : (c->ring_mag & ~(1u << slot)));

    /* Holds, after the delayed sample (a pose closes on the sample its
     * motion starts): one long enough without a kept pose moved. */
    if (hold) {
        c->hold_run = (uint16_t)((c->hold_run < PF_IMU_U16_MAX) ? c->hold_run + 1u : c->hold_run);
    } else {
        if ((uint32_t)c->hold_run >= c->min_pose_n + c->settle_n &&
            !(c->flags & PF_IMU_FLAG_HOLD_POSE)) {
            c->n_unsteady = (uint16_t)((c->n_unsteady < PF_IMU_U16_MAX) ? c->n_unsteady + 1u
                                                                         : c->n_unsteady);
        }
        c->hold_run = 0u;
        c->flags = (uint8_t)(c->flags & ~(PF_IMU_FLAG_HOLD_POSE | PF_IMU_FLAG_HOLD_SPLIT));
    }
    return sat ? PF_E_CALIB_OVERFLOW : PF_OK;
}

int pf_calib_imu_pose(const pf_calib_imu_t *c, uint32_t i, pf_calib_imu_pose_t *out)
{
    float bias[3];
    PF_ASSERT(c != 0 && out != 0);
    if (i < c->n_pose) {
        *out = c->pose[i];
        return 1;
    }
    if (i == c->n_pose && pf_imu_open_pose_counts(c)) {
        pf_imu_pose_stats(c, out, bias);
        return 1;
    }
    return 0;
}

int pf_calib_imu_motion(const pf_calib_imu_t *c, uint32_t k, pf_calib_imu_motion_t *out)
{
    pf_calib_imu_pose_t ps;
    float bias[3];
    PF_ASSERT(c != 0 && out != 0);
    if (k + 1u < c->n_pose) {
        *out = c->motion[k];
        return 1;
    }
    if (k + 1u == c->n_pose && pf_imu_open_pose_counts(c) && (c->flags & PF_IMU_FLAG_MOTION)) {
        pf_imu_pose_stats(c, &ps, bias);
        pf_imu_motion_close(c, bias, out);
        return 1;
    }
    return 0;
}

/* ---- solve ------------------------------------------------------------------ */

/* 3 x the smallest eigenvalue of the symmetric 3 x 3 s over its trace t (or
 * 3 x the smallest eigenvalue when t is 1): clipped to [0, 1]. */
static float pf_imu_coverage(float s[3][3], float t)
{
    float lmin, m[3][3];
    uint32_t i, j;
    for (i = 0; i < 3u; ++i) {
        for (j = 0; j < 3u; ++j) {
            m[i][j] = s[i][j];
        }
    }
    pf_linalg_jacobi(&m[0][0], 0, 3u, 3u);
    lmin = m[0][0];
    lmin = (m[1][1] < lmin) ? m[1][1] : lmin;
    lmin = (m[2][2] < lmin) ? m[2][2] : lmin;
    if (!(t > 0.0f)) {
        return 0.0f;
    }
    lmin = 3.0f * lmin / t;
    return (lmin > 1.0f) ? 1.0f : ((lmin > 0.0f) ? lmin : 0.0f);
}

/* Accelerometer: Gauss-Newton on r_k = |W (x_k - b)| - G with x_k the pose
 * means over their mean length s (so W and b are O(1)), W symmetric. p:
 * b (3), W_00 W_01 W_02 W_11 W_12 W_22. Returns 0 when singular. */
static int pf_imu_acc_fit(const float x[][3], uint32_t np, float gf, float p[9], float *rms)
{
    static const uint8_t wi[6] = { 0, 0, 0, 1, 1, 2 }, wj[6] = { 0, 1, 2, 1, 2, 2 };
    float h[9][9], g[9], d[9], cost = 0.0f;
    uint32_t it, k, i, j;
    for (i = 0; i < 9u; ++i) {
        p[i] = 0.0f;
    }
    p[3] = p[6] = p[8] = gf;
    for (it = 0; it < 20u; ++it) {
        float w[3][3], step = 0.0f;
        w[0][0] = p[3];
        w[0][1] = w[1][0] = p[4];
        w[0][2] = w[2][0] = p[5];
        w[1][1] = p[6];
        w[1][2] = w[2][1] = p[7];
        w[2][2] = p[8];
        for (i = 0; i < 9u; ++i) {
            g[i] = 0.0f;
            for (j = 0; j < 9u; ++j) {
                h[i][j] = 0.0f;
            }
        }
        cost = 0.0f;
        for (k = 0; k < np; ++k) {
            float dd[3], cc[3], nn[3], jr[9], len, inv, r;
            for (i = 0; i < 3u; ++i) {
                dd[i] = x[k][i] - p[i];
            }
            for (i = 0; i < 3u; ++i) {
                cc[i] = w[i][0] * dd[0] + w[i][1] * dd[1] + w[i][2] * dd[2];
            }
            inv = pf_rsqrtf(cc[0] * cc[0] + cc[1] * cc[1] + cc[2] * cc[2]);
            len = (cc[0] * cc[0] + cc[1] * cc[1] + cc[2] * cc[2]) * inv;
            for (i = 0; i < 3u; ++i) {
                nn[i] = cc[i] * inv;
            }
            r = len - gf;
            cost += r * r;
            for (i = 0; i < 3u; ++i) { /* d r / d b = -n^T W */
                jr[i] = -(nn[0] * w[0][i] + nn[1] * w[1][i] + nn[2] * w[2][i]);
            }
            for (i = 0; i < 6u; ++i) { /* d r / d W_ab */
                uint32_t a = wi[i], b = wj[i];
                jr[3u + i] = (a == b) ? nn[a] * dd[a] : nn[a] * dd[b] + nn[b] * dd[a];
            }
            for (i = 0; i < 9u; ++i) {
                g[i] -= jr[i] * r;
                for (j = 0; j < 9u; ++j) {
                    h[i][j] += jr[i] * jr[j];
                }
            }
        }
        if (!pf_linalg_cholesky_solve(&h[0][0], g, d, 9u, 9u)) {
            return 0;
        }
        for (i = 0; i < 9u; ++i) {
            float s = pf_absf(d[i]);
            p[i] += d[i];
            step = (s > step) ? s : step;
        }
        if (!(step >= 1.0e-7f)) { /* converged (about 1 ulp of O(1)), or NaN */
            break;
        }
    }
    *rms = pf_sqrtf(cost / (float)np) / gf * 100.0f;
    return pf_isfinite(*rms);
}

/* The gyro fit's data, shared by the cost and the normal equations. */
typedef struct {
    const pf_calib_imu_t *c;
    float u[PF_CALIB_IMU_MAX_POSES][3];  /* gravity directions, accelerometer frame */
    float n[PF_CALIB_IMU_MAX_POSES][3];  /* field directions, magnetometer frame */
    uint8_t has_n[PF_CALIB_IMU_MAX_POSES];
    uint32_t np;                         /* poses */
    uint32_t npar;                       /* 9 (gravity only) or 12 */
    float wm;                            /* field residual weight */
} pf_imu_fit_t;

/* Cost sum |r|^2 (gravity and weighted field separately) at parameters x,
 * and when h is not NULL the Gauss-Newton system h = sum D^T D, g = -sum D^T r.
 * Residuals per motion k (poses k, k + 1), R = R0 exp([J_end e]x):
 *     gravity  u_{k+1} - R^T u_k,        D_e = -[R^T u_k]x Jr J_end,
 *     field    Q n_{k+1} - R^T Q n_k,    Q = exp([phi]x),
 * with Jr = I - [delta]x / 2, the right Jacobian of exp to first order
 * (|delta| is the calibration's small correction, a few 1e-2 rad), and
 * d(Q n)/d phi = -[Q n]x Jl, Jl = I + [phi]x / 2. */
static void pf_imu_gyro_eval(const pf_imu_fit_t *f, const float x[PF_IMU_NP], float *cost_g,
                             float *cost_m, float h[PF_IMU_NP][PF_IMU_NP], float *g)
{
    float qm[3][3], jl[3][3];
    uint32_t k, i, j, t;
    pf_quat_t qq = pf_imu_qexp(&x[9]);
    pf_imu_qmat(qq, qm);
    for (i = 0; i < 3u; ++i) {
        for (j = 0; j < 3u; ++j) {
            jl[i][j] = (i == j) ? 1.0f : 0.0f;
        }
    }
    jl[0][1] = -0.5f * x[11];
    jl[0][2] = 0.5f * x[10];
    jl[1][0] = 0.5f * x[11];
    jl[1][2] = -0.5f * x[9];
    jl[2][0] = -0.5f * x[10];
    jl[2][1] = 0.5f * x[9];
    *cost_g = 0.0f;
    *cost_m = 0.0f;
    if (h != 0) {
        for (i = 0; i < f->npar; ++i) {
            g[i] = 0.0f;
            for (j = 0; j < f->npar; ++j) {
                h[i][j] = 0.0f;
            }
        }
    }
    for (k = 0; k + 1u < f->np; ++k) {
        pf_calib_imu_motion_t mo;
        float r0[3][3], js[3][9], je[3][9], rd[3][3], rr[3][3], del[3], jr[3][3], jrj[3][9];
        float wv[3], res[3], dm[3][PF_IMU_NP];
        uint32_t nref, ref;
        if (!pf_calib_imu_motion(f->c, k, &mo)) { /* k + 1 < np: always there */
            continue;
        }
        pf_imu_qmat(pf_quat(mo.q[0], mo.q[1], mo.q[2], mo.q[3]), r0);
        for (i = 0; i < 27u; ++i) {
            js[i / 9u][i % 9u] = (float)mo.j[i] * mo.j_scale;
        }
        for (i = 0; i < 3u; ++i) { /* J_end = R0^T J_start */
            for (t = 0; t < 9u; ++t) {
                je[i][t] = r0[0][i] * js[0][t] + r0[1][i] * js[1][t] + r0[2][i] * js[2][t];
            }
        }
        for (i = 0; i < 3u; ++i) {
            float s = 0.0f;
            for (t = 0; t < 9u; ++t) {
                s += je[i][t] * x[t];
            }
            del[i] = s;
        }
        pf_imu_qmat(pf_imu_qexp(del), rd);
        for (i = 0; i < 3u; ++i) { /* R = R0 Rd */
            for (j = 0; j < 3u; ++j) {
                rr[i][j] = r0[i][0] * rd[0][j] + r0[i][1] * rd[1][j] + r0[i][2] * rd[2][j];
            }
        }
        jr[0][0] = jr[1][1] = jr[2][2] = 1.0f;
        jr[0][1] = 0.5f * del[2];
        jr[0][2] = -0.5f * del[1];
        jr[1][0] = -0.5f * del[2];
        jr[1][2] = 0.5f * del[0];
        jr[2][0] = 0.5f * del[1];
        jr[2][1] = -0.5f * del[0];
        for (i = 0; i < 3u; ++i) {
            for (t = 0; t < 9u; ++t) {
                jrj[i][t] = jr[i][0] * je[0][t] + jr[i][1] * je[1][t] + jr[i][2] * je[2][t];
            }
        }
        nref = (f->npar == PF_IMU_NP && f->has_n[k] && f->has_n[k + 1u]) ? 2u : 1u;
        for (ref = 0; ref < nref; ++ref) {
            float va[3], vb[3], wgt = (ref == 0u) ? 1.0f : f->wm;
            if (ref == 0u) {
                for (i = 0; i < 3u; ++i) {
                    va[i] = f->u[k][i];
                    vb[i] = f->u[k + 1u][i];
                }
            } else {
                for (i = 0; i < 3u; ++i) {
                    va[i] = qm[i][0] * f->n[k][0] + qm[i][1] * f->n[k][1] + qm[i][2] * f->n[k][2];
                    vb[i] = qm[i][0] * f->n[k + 1u][0] + qm[i][1] * f->n[k + 1u][1] +
                            qm[i][2] * f->n[k + 1u][2];
                }
            }
            for (i = 0; i < 3u; ++i) { /* w = R^T va */
                wv[i] = rr[0][i] * va[0] + rr[1][i] * va[1] + rr[2][i] * va[2];
            }
            for (i = 0; i < 3u; ++i) {
                res[i] = (vb[i] - wv[i]) * wgt;
            }
            if (ref == 0u) {
                *cost_g += res[0] * res[0] + res[1] * res[1] + res[2] * res[2];
            } else {
                *cost_m += res[0] * res[0] + res[1] * res[1] + res[2] * res[2];
            }
            if (h == 0) {
                continue;
            }
            /* d res / d e = -[w]x Jr J_end (times the weight) */
            for (t = 0; t < 9u; ++t) {
                dm[0][t] = -(-wv[2] * jrj[1][t] + wv[1] * jrj[2][t]) * wgt;
                dm[1][t] = -(wv[2] * jrj[0][t] - wv[0] * jrj[2][t]) * wgt;
                dm[2][t] = -(-wv[1] * jrj[0][t] + wv[0] * jrj[1][t]) * wgt;
            }
            for (t = 9u; t < f->npar; ++t) {
                dm[0][t] = dm[1][t] = dm[2][t] = 0.0f;
            }
            if (ref == 1u) {
                /* d res / d phi = (-[vb]x + R^T [va]x) Jl */
                float ma[3][3], mb[3][3], mc[3][3];
                ma[0][0] = ma[1][1] = ma[2][2] = 0.0f;
                ma[0][1] = -va[2];
                ma[0][2] = va[1];
                ma[1][0] = va[2];
                ma[1][2] = -va[0];
                ma[2][0] = -va[1];
                ma[2][1] = va[0];
                for (i = 0; i < 3u; ++i) {
                    for (j = 0; j < 3u; ++j) {
                        mb[i][j] = rr[0][i] * ma[0][j] + rr[1][i] * ma[1][j] + rr[2][i] * ma[2][j];
                    }
                }
                mb[0][1] += vb[2];
                mb[0][2] -= vb[1];
                mb[1][0] -= vb[2];
                mb[1][2] += vb[0];
                mb[2][0] += vb[1];
                mb[2][1] -= vb[0];
                for (i = 0; i < 3u; ++i) {
                    for (j = 0; j < 3u; ++j) {
                        mc[i][j] = mb[i][0] * jl[0][j] + mb[i][1] * jl[1][j] + mb[i][2] * jl[2][j];
                        dm[i][9u + j] = mc[i][j] * wgt;
                    }
                }
            }
            for (i = 0; i < f->npar; ++i) {
                g[i] -= dm[0][i] * res[0] + dm[1][i] * res[1] + dm[2][i] * res[2];
                for (j = i; j < f->npar; ++j) {
                    h[i][j] += dm[0][i] * dm[0][j] + dm[1][i] * dm[1][j] + dm[2][i] * dm[2][j];
                }
            }
        }
    }
    if (h != 0) {
        for (i = 0; i < f->npar; ++i) {
            for (j = 0; j < i; ++j) {
                h[i][j] = h[j][i];
            }
        }
    }
}

static pf_status_t pf_imu_solve(const pf_calib_imu_t *c, const pf_calib_affine_t *mag,
                                const pf_calib_imu_solve_params_t *sp,
                                pf_calib_imu_result_t *out, pf_calib_imu_quality_t *q)
{
    pf_imu_fit_t f;
    float xs[PF_CALIB_IMU_MAX_POSES][3];
    float h[PF_IMU_NP][PF_IMU_NP], hs[PF_IMU_NP][PF_IMU_NP], cov[3][3];
    float pa[9], x[PF_IMU_NP], g[PF_IMU_NP], d[PF_IMU_NP], trial[PF_IMU_NP];
    float s_len = 0.0f, max_std = 0.0f, cost_g, cost_m, cost, lambda = 1.0e-3f, mean[3];
    float wa[3][3], tr;
    uint32_t np, k, i, j, it, nmot;

    if (!pf_isfinite(sp->acc_field) || !(sp->acc_field > 0.0f) || sp->min_poses < 3u ||
        !pf_isfinite(sp->max_std_dps) || !(sp->max_std_dps > 0.0f) ||
        !(sp->min_axis_coverage >= 0.0f) || !(sp->min_axis_coverage <= 1.0f) ||
        !pf_isfinite(sp->max_condition) || !(sp->max_condition > 1.0f) ||
        sp->iterations < 1u || sp->iterations > 100u || !pf_isfinite(sp->mag_weight) ||
        !(sp->mag_weight >= 0.0f) || !pf_isfinite(sp->max_rms_deg) ||
        !(sp->max_rms_deg > 0.0f)) {
        return PF_E_CALIB_PARAM;
    }
    np = c->n_pose + (pf_imu_open_pose_counts(c) ? 1u : 0u);
    q->n_poses = np;
    q->n_motions = (np > 0u) ? np - 1u : 0u;
    q->n_unsteady = c->n_unsteady;
    if ((uint32_t)c->hold_run >= c->min_pose_n + c->settle_n &&
        !(c->flags & PF_IMU_FLAG_HOLD_POSE) && !pf_imu_open_pose_counts(c)) {
        q->n_unsteady++; /* the hold going on */
    }
    if (np < sp->min_poses) {
        /* too few poses because holds moved: say so, not just "few" */
        return (q->n_unsteady != 0u) ? PF_E_CALIB_MOTION : PF_E_CALIB_FEW;
    }

    /* Poses that moved, motions that saturated. */
    q->n_moving = 0u;
    q->n_saturated = 0u;
    f.c = c;
    f.np = np;
    for (k = 0; k < np; ++k) {
        pf_calib_imu_pose_t ps;
        pf_calib_imu_motion_t mo;
        float sd;
        if (!pf_calib_imu_pose(c, k, &ps)) { /* k < np: always there */
            return PF_E_CALIB_FEW;
        }
        sd = ps.gyro_std * c->gain_rad_s_lsb * (1.0f / PF_IMU_PI_180);
        max_std = (sd > max_std) ? sd : max_std;
        q->n_moving += (sd > sp->max_std_dps) ? 1u : 0u;
        for (i = 0; i < 3u; ++i) {
            xs[k][i] = ps.acc[i];
            f.n[k][i] = ps.mag[i];
        }
        f.has_n[k] = (uint8_t)(ps.n_mag != 0u);
        s_len += pf_sqrtf(ps.acc[0] * ps.acc[0] + ps.acc[1] * ps.acc[1] + ps.acc[2] * ps.acc[2]);
        if (k + 1u < np && pf_calib_imu_motion(c, k, &mo)) {
            q->n_saturated += mo.saturated;
        }
    }
    q->max_pose_std_dps = max_std;
    q->n_split = c->n_split;
    if (q->n_moving != 0u || q->n_split != 0u) {
        return PF_E_CALIB_MOTION;
    }
    if (q->n_saturated != 0u) {
        return PF_E_CALIB_SATURATED;
    }

    /* Rotation axes: the motions' sum of w w^T. */
    cov[0][0] = c->axes[0];
    cov[1][1] = c->axes[1];
    cov[2][2] = c->axes[2];
    cov[0][1] = cov[1][0] = c->axes[3];
    cov[0][2] = cov[2][0] = c->axes[4];
    cov[1][2] = cov[2][1] = c->axes[5];
    tr = c->axes[0] + c->axes[1] + c->axes[2];
    q->axis_coverage = pf_imu_coverage(cov, tr);
    if (!(q->axis_coverage >= sp->min_axis_coverage)) {
        return PF_E_CALIB_AXES;
    }

    /* Accelerometer, on the pose means over their mean length. */
    s_len /= (float)np;
    if (!(s_len > 0.0f)) {
        return PF_E_CALIB_SINGULAR;
    }
    for (k = 0; k < np; ++k) {
        for (i = 0; i < 3u; ++i) {
            xs[k][i] /= s_len;
        }
    }
    if (!pf_imu_acc_fit((const float(*)[3])xs, np, sp->acc_field, pa, &q->acc_rms_pct)) {
        return PF_E_CALIB_SINGULAR;
    }
    if (!(q->acc_rms_pct <= PF_IMU_ACC_MAX_RMS_PCT)) {
        return PF_E_CALIB_RESIDUAL;
    }
    wa[0][0] = pa[3];
    wa[0][1] = wa[1][0] = pa[4];
    wa[0][2] = wa[2][0] = pa[5];
    wa[1][1] = pa[6];
    wa[1][2] = wa[2][1] = pa[7];
    wa[2][2] = pa[8];
    mean[0] = mean[1] = mean[2] = 0.0f;
    for (i = 0; i < 3u; ++i) {
        for (j = 0; j < 3u; ++j) {
            cov[i][j] = 0.0f;
        }
    }
    for (k = 0; k < np; ++k) { /* gravity directions, and their spread */
        float dd[3], inv;
        for (i = 0; i < 3u; ++i) {
            dd[i] = xs[k][i] - pa[i];
        }
        for (i = 0; i < 3u; ++i) {
            f.u[k][i] = wa[i][0] * dd[0] + wa[i][1] * dd[1] + wa[i][2] * dd[2];
        }
        inv = pf_rsqrtf(f.u[k][0] * f.u[k][0] + f.u[k][1] * f.u[k][1] + f.u[k][2] * f.u[k][2]);
        for (i = 0; i < 3u; ++i) {
            f.u[k][i] *= inv;
            mean[i] += f.u[k][i];
        }
        for (i = 0; i < 3u; ++i) {
            for (j = 0; j < 3u; ++j) {
                cov[i][j] += f.u[k][i] * f.u[k][j];
            }
        }
    }
    for (i = 0; i < 3u; ++i) {
        for (j = 0; j < 3u; ++j) {
            cov[i][j] = cov[i][j] / (float)np - mean[i] * mean[j] / ((float)np * (float)np);
        }
    }
    q->pose_coverage = pf_imu_coverage(cov, 1.0f);

    /* Field directions through the magnetometer's calibration. */
    f.npar = 9u;
    f.wm = sp->mag_weight;
    if (mag != 0 && sp->mag_weight > 0.0f) {
        uint32_t with = 0u;
        for (k = 0; k < np; ++k) {
            pf_vec3_t v;
            float inv;
            if (!f.has_n[k]) {
                continue;
            }
            v = pf_calib_affine_apply(mag, pf_vec3(f.n[k][0], f.n[k][1], f.n[k][2]));
            inv = pf_rsqrtf(pf_vec3_dot(v, v));
            f.n[k][0] = v.x * inv;
            f.n[k][1] = v.y * inv;
            f.n[k][2] = v.z * inv;
            f.has_n[k] = (uint8_t)pf_vec3_isfinite(pf_vec3_scale(v, inv));
            with += f.has_n[k];
        }
        f.npar = (with >= 2u) ? PF_IMU_NP : 9u;
    }

    /* Gyro: Levenberg-Marquardt from E = 0 (the data-sheet gain). */
    for (i = 0; i < PF_IMU_NP; ++i) {
        x[i] = 0.0f;
    }
    nmot = np - 1u;
    pf_imu_gyro_eval(&f, x, &cost_g, &cost_m, 0, 0);
    q->rms_before_deg = pf_sqrtf(cost_g / (float)nmot) * (1.0f / PF_IMU_PI_180);
    cost = cost_g + cost_m;
    q->iterations = 0u;
    for (it = 0; it < sp->iterations; ++it) {
        float c_new, step = 0.0f;
        uint32_t tries;
        int accepted = 0;
        pf_imu_gyro_eval(&f, x, &cost_g, &cost_m, h, g);
        for (tries = 0; tries < 8u && !accepted; ++tries) {
            for (i = 0; i < f.npar; ++i) {
                for (j = 0; j < f.npar; ++j) {
                    hs[i][j] = h[i][j];
                }
                hs[i][i] += lambda * h[i][i];
            }
            if (!pf_linalg_cholesky_solve(&hs[0][0], g, d, f.npar, PF_IMU_NP)) {
                return PF_E_CALIB_SINGULAR;
            }
            for (i = 0; i < PF_IMU_NP; ++i) {
                trial[i] = x[i] + ((i < f.npar) ? d[i] : 0.0f);
            }
            pf_imu_gyro_eval(&f, trial, &cost_g, &cost_m, 0, 0);
            c_new = cost_g + cost_m;
            if (c_new <= cost) {
                accepted = 1;
                cost = c_new;
                for (i = 0; i < PF_IMU_NP; ++i) {
                    x[i] = trial[i];
                }
                lambda *= 0.1f;
            } else {
                lambda *= 10.0f;
            }
        }
        if (!accepted) {
            break; /* no step lowers the cost: at its minimum to float resolution */
        }
        q->iterations++;
        for (i = 0; i < f.npar; ++i) {
            float s = pf_absf(d[i]);
            step = (s > step) ? s : step;
        }
        if (!(step >= 1.0e-7f)) {
            break;
        }
    }
    pf_imu_gyro_eval(&f, x, &cost_g, &cost_m, h, g);
    q->rms_deg = pf_sqrtf(cost_g / (float)nmot) * (1.0f / PF_IMU_PI_180);
    q->mag_rms_deg = (f.npar == PF_IMU_NP && f.wm > 0.0f)
                        ? pf_sqrtf(cost_m / (float)nmot) / f.wm * (1.0f / PF_IMU_PI_180)
                        : 0.0f;
    q->mag_rotation_deg = pf_sqrtf(x[9] * x[9] + x[10] * x[10] + x[11] * x[11]) *
                         (1.0f / PF_IMU_PI_180);

    /* Condition of the normal matrix scaled to a unit diagonal. */
    {
        float sc[PF_IMU_NP], lmin, lmax;
        for (i = 0; i < f.npar; ++i) {
            if (!(h[i][i] > 0.0f)) {
                return PF_E_CALIB_SINGULAR;
            }
            sc[i] = pf_rsqrtf(h[i][i]);
        }
        for (i = 0; i < f.npar; ++i) {
            for (j = 0; j < f.npar; ++j) {
                hs[i][j] = h[i][j] * sc[i] * sc[j];
            }
        }
        pf_linalg_jacobi(&hs[0][0], 0, f.npar, PF_IMU_NP);
        lmin = lmax = hs[0][0];
        for (i = 1; i < f.npar; ++i) {
            lmin = (hs[i][i] < lmin) ? hs[i][i] : lmin;
            lmax = (hs[i][i] > lmax) ? hs[i][i] : lmax;
        }
        if (!(lmin > 0.0f) || !(lmax <= sp->max_condition * lmin)) {
            return PF_E_CALIB_SINGULAR;
        }
        q->condition = lmax / lmin;
    }
    if (!(q->rms_deg <= sp->max_rms_deg)) {
        return PF_E_CALIB_RESIDUAL;
    }

    /* Results in the affine form. */
    for (i = 0; i < 3u; ++i) {
        for (j = 0; j < 3u; ++j) {
            out->gyro.m[i][j] = (((i == j) ? 1.0f : 0.0f) + x[3u * i + j]) * c->gain_rad_s_lsb;
            out->acc.m[i][j] = wa[i][j] / s_len;
        }
    }
    {
        float sum[3], nt = (float)c->bias_n;
        for (i = 0; i < 3u; ++i) {
            sum[i] = c->bias_sum[i];
        }
        if (np > c->n_pose) { /* the open pose counts too */
            nt += (float)c->ps_n;
            for (i = 0; i < 3u; ++i) {
                sum[i] += (float)c->ps_g[i];
            }
        }
        out->gyro.b = pf_vec3(sum[0] / nt, sum[1] / nt, sum[2] / nt);
    }
    out->acc.b = pf_vec3(pa[0] * s_len, pa[1] * s_len, pa[2] * s_len);
    if (mag != 0 && f.npar == PF_IMU_NP) {
        float qm[3][3];
        pf_imu_qmat(pf_imu_qexp(&x[9]), qm);
        out->mag.b = mag->b;
        for (i = 0; i < 3u; ++i) {
            for (j = 0; j < 3u; ++j) {
                out->mag.m[i][j] = qm[i][0] * mag->m[0][j] + qm[i][1] * mag->m[1][j] +
                                   qm[i][2] * mag->m[2][j];
            }
        }
    } else if (mag != 0) {
        out->mag = *mag;
    }
    return PF_OK;
}

pf_status_t pf_calib_imu_solve(const pf_calib_imu_t *c, const pf_calib_affine_t *mag,
                               const pf_calib_imu_solve_params_t *sp,
                               pf_calib_imu_result_t *out)
{
    static const pf_calib_imu_quality_t zero = { 0.0f, 0.0f, 0.0f, 0.0f, 0.0f, 0.0f, 0.0f,
                                                 0.0f, 0.0f, 0u, 0u, 0u, 0u, 0u, 0u, 0u };
    pf_calib_imu_result_t r;
    pf_calib_imu_quality_t q = zero;
    pf_status_t st;
    PF_ASSERT(c != 0 && sp != 0 && out != 0);
    st = pf_imu_solve(c, mag, sp, &r, &q);
    if (st == PF_OK) {
        *out = r;
    }
    out->quality = q;
    return st;
}
