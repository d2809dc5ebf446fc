/*
 * pf_paper_fx.c - the paper mode, eq. (7)-(19), with Q30 integer internals
 * behind the float API (PF_FIXED, pf_config.h). pf_fusion.c sends every
 * paper-mode 6-axis step here, and every 9-axis step once the reference
 * field is known; the 9-axis samples before (which take the dip from the
 * data), init, set_quat and samples outside the envelope below run the
 * float code of pf_paper.c. Same state, same statuses for the same inputs, same
 * equations; only the arithmetic differs: one conversion of the float inputs
 * and state in, Q30 integers with 32x32->64 multiplies (one SMULL / SMLAL
 * each on the Cortex-M3) through the step, and one rounding to float out.
 *
 * Formats and bounds (every valid input; pf_fx.h for the helpers):
 *   q, r, q_gyr, target    Q30, components <= 1 + 2^-29 (unit up to rounding)
 *   h = w dt / 2           Q30 per axis, |h_i| < 0.5 (the envelope below)
 *   a^, h^, n, d, e        Q30 unit vectors; a^ x h^ and a^ . h^ are sums of
 *                          two or three Q60 products, |.| <= 1
 *   d = a^ + h^, e = h^ - a^ before normalising: |.| < 2 - 1e-5 (a^ and h^ are
 *                          at least 0.57 deg from (anti)parallel), so within
 *                          int32_t; their squared norms < 4 in Q60 < 2^62
 *   Shepperd's terms       |t|, |q_B| <= 4, in Q28 (< 2^30); q_am = q_ref (x)
 *                          q_B stays unnormalised in Q28 (|.| = 2 sqrt(t) <= 4),
 *                          its scale 1 / (2 sqrt(t)) folded into alpha
 *   eq. (19) sum           |(1 - alpha) q_gyr +- alpha q_am| <= 1, Q60 < 2^61
 * Every Q60 sum is at most four products of Q30 numbers below 2 (< 2^63).
 *
 * Envelope: a sample runs in integers when every rate is finite and below
 * 64 rad/s, |w_i| dt / 2 < 0.5, dt / 2 is in [2^-15, 2^17) s (the gyro
 * increment of pf_fx_half, shared with the robust step) and the largest
 * component of acc (and of mag, 9-axis) is in [2^-40, 2^60) of its unit.
 * Anything else (bad data, a huge or tiny dt, the |w| dt > 2 clamp of
 * docs/design.md) runs pf_paper_update / pf_paper_update_imu for that
 * sample from the same state: the float build's attitude and status, bit
 * for bit.
 *
 * Accuracy: Q30 roundings are ~1e-9 each; the attitude is stored back as
 * float after each step (the public state), so the per-step error is that
 * of the float rounding, 6e-8. Values feeding the integrated state (the
 * gyro product, every normalisation, eq. (19)) are rounded to nearest, so
 * no truncation bias accumulates; the acc/mag and tilt targets truncate
 * their cross products (half a unit of Q30, which eq. (19) never integrates).
 */
#include "pf_fx.h"
#include "pf_paper.h"

/* |a^ x h^|^2 below sin^2(0.57 deg) = 1e-4f (PF_PARALLEL_SIN2 of
 * pf_paper.c) in Q60: float(1e-4f) 2^60. */
#define PF_FX_PARALLEL_Q60 115292147548160u

/* 1 + v.z below 1e-6 (pf_att_to_up) in Q30. */
#define PF_FX_DOWN_Q30 1074

/* The acc / mag envelope: the largest component's biased exponent in
 * [127 - 40, 127 + 60), |v| in [2^-40, 2^61). pf_att_unit (pf_attitude.h)
 * accepts every such vector (1e-30 <= |v|^2 < Inf needs |v| in [1e-15,
 * 1.8e19)), so the float step decides whatever lies outside. */
#define PF_FX_UNIT_EMIN (127u - 40u)
#define PF_FX_UNIT_EMAX (127u + 60u)

/* One float component as its significand times 2^(e_max - e) in the scale
 * where the largest component lies in [2^29, 2^30): sig 2^6 >> (e_max - e),
 * truncated; 0 for a zero or subnormal component (then below 2^-126, while
 * the largest is at least 2^-40). */
static int32_t pf_fx_comp(uint32_t u, uint32_t emax)
{
    uint32_t e = (u >> 23) & 0xffu, d = emax - e, v;
    if (e == 0u || d > 31u) {
        return 0;
    }
    v = (((u & 0x007fffffu) | 0x00800000u) << 6) >> d;
    return (u >> 31) ? -(int32_t)v : (int32_t)v;
}

/*
 * pf_att_unit in Q30: the unit vector of v and 1 when v lies in the
 * envelope above (finite, largest component in [2^-40, 2^60)); else 0, and
 * the caller runs the float step, which decides the status. The components
 * are scaled by the largest exponent (block floating point), so the largest
 * lies in [2^29, 2^30) and |v|^2 < 3 2^60.
 */
static int pf_fx_unit(pf_vec3_t v, pf_fxv_t *u)
{
    uint32_t bx = pf_float_bits(v.x), by = pf_float_bits(v.y), bz = pf_float_bits(v.z);
    uint32_t ex = (bx >> 23) & 0xffu, ey = (by >> 23) & 0xffu, ez = (bz >> 23) & 0xffu;
    uint32_t emax = ex;
    pf_fxv_t w;
    if (ey > emax) emax = ey;
    if (ez > emax) emax = ez;
    if (emax < PF_FX_UNIT_EMIN || emax >= PF_FX_UNIT_EMAX) {
        return 0; /* zero, tiny, huge, NaN or Inf */
    }
    w = pf_fxv(pf_fx_comp(bx, emax), pf_fx_comp(by, emax), pf_fx_comp(bz, emax));
    *u = pf_fxv_normalize(w, pf_fxv_norm2(w));
    return 1;
}

/* eq. (7)-(8): q (x) [sqrt(1 - |h|^2), h] in Q30 from the float state, in
 * *q_gyr, and 1 when the sample lies in the envelope (rates below 64 rad/s,
 * |w_i| dt / 2 < 0.5, dt / 2 in [2^-15, 2^17) s); else 0 (a non-finite rate
 * among them), and the caller runs the float step. */
static int pf_fx_gyro(const pf_paper_t *f, pf_vec3_t gyr, pf_fxq_t *q_gyr)
{
    uint32_t sh, h2, rw;
    int32_t md, hx = 0, hy = 0, hz = 0;
    pf_fxv_t g;
    if (!(pf_fx_half_dt(f->coef.half_dt_s, &md, &sh) && pf_fx_rate_in(gyr, &g) &&
          pf_fx_half(g.x, md, sh, &hx) && pf_fx_half(g.y, md, sh, &hy) &&
          pf_fx_half(g.z, md, sh, &hz))) {
        return 0;
    }
    /* |h|^2 < 0.75 */
    h2 = (uint32_t)pf_fx_q30(pf_fx_mul(hx, hx) + pf_fx_mul(hy, hy) + pf_fx_mul(hz, hz));
    if (h2 < 0x00800000u) {
        /* x = |h|^2 < 2^-7: sqrt(1 - x) = 1 - x/2 - x^2/8 - x^3/16 - 5 x^4/128
         * ..., the dropped terms below 1.6e-10 (a sixth of Q30's unit). */
        uint32_t x2 = (uint32_t)(((uint64_t)h2 * h2) >> 30);
        uint32_t x3 = (uint32_t)(((uint64_t)x2 * h2) >> 30);
        rw = (uint32_t)PF_FX_ONE - (h2 >> 1) - (x2 >> 3) - (x3 >> 4);
    } else {
        rw = pf_fx_isqrt64((uint64_t)((uint32_t)PF_FX_ONE - h2) << 30); /* [0.5, 1) */
    }
    *q_gyr = pf_fxq_mul(pf_fxq_from_float(f->state.q), pf_fxq((int32_t)rw, hx, hy, hz));
    return 1;
}

/* Shepperd's method on the rows r0, r1, r2 (Q30) of the rotation matrix,
 * as pf_quat_from_rows of pf_paper.c (same branch choice, ties resolved the
 * same way up to rounding): the unnormalised quaternion in Q28 (t and the
 * sums and differences of two entries are at most 4; |q| = 2 sqrt(t)), and
 * t in Q30 in *t_out, clamped to [1, 4) (rounding may step past either end
 * by a few units), for the scale 0.5 / sqrt(t) the caller folds into its
 * next multiplication, as pf_paper.c does. */
static pf_fxq_t pf_fx_quat_from_rows(pf_fxv_t r0, pf_fxv_t r1, pf_fxv_t r2, uint32_t *t_out)
{
    int64_t tr = (int64_t)r0.x + r1.y + r2.z;
    int64_t t, a, b, c;
    pf_fxq_t q;
    if (tr >= r0.x && tr >= r1.y && tr >= r2.z) {
        t = PF_FX_ONE + tr;
        a = (int64_t)r2.y - r1.z;
        b = (int64_t)r0.z - r2.x;
        c = (int64_t)r1.x - r0.y;
        q = pf_fxq(pf_fx_shr(t + 2, 2u), pf_fx_shr(a + 2, 2u), pf_fx_shr(b + 2, 2u),
                   pf_fx_shr(c + 2, 2u));
    } else if (r0.x >= r1.y && r0.x >= r2.z) {
        t = PF_FX_ONE + (int64_t)r0.x - r1.y - r2.z;
        a = (int64_t)r2.y - r1.z;
        b = (int64_t)r0.y + r1.x;
        c = (int64_t)r0.z + r2.x;
        q = pf_fxq(pf_fx_shr(a + 2, 2u), pf_fx_shr(t + 2, 2u), pf_fx_shr(b + 2, 2u),
                   pf_fx_shr(c + 2, 2u));
    } else if (r1.y >= r2.z) {
        t = PF_FX_ONE - (int64_t)r0.x + r1.y - r2.z;
        a = (int64_t)r0.z - r2.x;
        b = (int64_t)r0.y + r1.x;
        c = (int64_t)r1.z + r2.y;
        q = pf_fxq(pf_fx_shr(a + 2, 2u), pf_fx_shr(b + 2, 2u), pf_fx_shr(t + 2, 2u),
                   pf_fx_shr(c + 2, 2u));
    } else {
        t = PF_FX_ONE - (int64_t)r0.x - r1.y + r2.z;
        a = (int64_t)r1.x - r0.y;
        b = (int64_t)r0.z + r2.x;
        c = (int64_t)r1.z + r2.y;
        q = pf_fxq(pf_fx_shr(a + 2, 2u), pf_fx_shr(b + 2, 2u), pf_fx_shr(c + 2, 2u),
                   pf_fx_shr(t + 2, 2u));
    }
    *t_out = (t < PF_FX_ONE) ? (uint32_t)PF_FX_ONE
             : (t > (int64_t)0xffffffffu) ? 0xffffffffu : (uint32_t)t;
    return q;
}

/* eq. (9)-(18) as pf_accmag_scaled of pf_paper.c on the unit a and h (Q30):
 * PF_OK or PF_E_MAG_PARALLEL; q_am unnormalised in Q28 in *q_out and y = 1 / sqrt(t) (Q31) in *y_out, so that q_out_i y is
 * the unit q_am in Q60 (q_out = 2 sqrt(t) q_am, the q_ref factor being unit).
 * The cross and q_ref products truncate instead of rounding (a bias of half
 * a unit of Q30, 5e-10 rad, on a target that eq. (19) only approaches). */
static pf_status_t pf_fx_accmag(pf_fxv_t a, pf_fxv_t h, const pf_paper_ref_t *ref,
                                pf_fxq_t *q_out, int32_t *y_out)
{
    pf_fxv_t n, d, e;
    pf_fxq_t qb;
    uint64_t n2;
    int64_t k;
    int32_t qw, qx;
    uint32_t t;
    n = pf_fxv_cross(a, h); /* eq. (9) */
    n2 = pf_fxv_norm2(n);
    if (n2 < PF_FX_PARALLEL_Q60) {
        return PF_E_MAG_PARALLEL;
    }
    n = pf_fxv_normalize(n, n2);
    /* eq. (10): the longer of a + h and h - a normalised, the other from a
     * cross product (the triad (n, d, e) is right-handed). With k = a^.h^
     * (Q60, |k| < 1 off parallel), |h^ -+ a^|^2 = 2 (1 -+ k) < 4: below 2^62. */
    k = pf_fx_mul(a.x, h.x) + pf_fx_mul(a.y, h.y) + pf_fx_mul(a.z, h.z);
    if (k < 0) {
        e = pf_fxv(h.x - a.x, h.y - a.y, h.z - a.z);
        e = pf_fxv_normalize(e, (uint64_t)(((int64_t)1 << 61) - 2 * k));
        d = pf_fxv_cross(e, n);
    } else {
        d = pf_fxv(a.x + h.x, a.y + h.y, a.z + h.z);
        d = pf_fxv_normalize(d, (uint64_t)(((int64_t)1 << 61) + 2 * k));
        e = pf_fxv_cross(n, d);
    }
    /* Rows -n, d, -e: the body triad onto the canonical (-x, y, -z); then
     * q_am = q_ref (x) q_B with q_ref = [qw, qx, 0, 0] (eq. (15)-(18)). */
    qb = pf_fx_quat_from_rows(pf_fxv(-n.x, -n.y, -n.z), d, pf_fxv(-e.x, -e.y, -e.z), &t);
    qw = pf_fx_from_float(ref->qw, 30);
    qx = pf_fx_from_float(ref->qx, 30);
    *q_out = pf_fxq(pf_fx_shr(pf_fx_mul(qw, qb.w) - pf_fx_mul(qx, qb.x), 30u),
                    pf_fx_shr(pf_fx_mul(qw, qb.x) + pf_fx_mul(qx, qb.w), 30u),
                    pf_fx_shr(pf_fx_mul(qw, qb.y) - pf_fx_mul(qx, qb.z), 30u),
                    pf_fx_shr(pf_fx_mul(qw, qb.z) + pf_fx_mul(qx, qb.y), 30u));
    *y_out = pf_fx_rsqrt_m(t); /* t in [1, 4): already normalised */
    return PF_OK;
}

/* eq. (19): normalise(be q_gyr + al m), m negated first when in the other
 * hemisphere; be = 1 - alpha in Q30, and al m = alpha q_am in Q60 (al =
 * alpha in Q30 for a unit Q30 m; al = alpha / sqrt(t) for pf_fx_accmag's
 * Q28 m). Both terms are at most 1 in Q60; the sum is >= 0.7 (aligned
 * hemispheres), so the normalisation is well defined. */
static pf_fxq_t pf_fx_blend(pf_fxq_t g, pf_fxq_t m, int32_t be, int32_t al)
{
    int64_t dot = pf_fx_mul(g.w, m.w) + pf_fx_mul(g.x, m.x) + pf_fx_mul(g.y, m.y) +
                  pf_fx_mul(g.z, m.z);
    if (dot < 0) {
        al = -al;
    }
    return pf_fxq_normalize(pf_fxq(pf_fx_q30(pf_fx_mul(be, g.w) + pf_fx_mul(al, m.w)),
                                   pf_fx_q30(pf_fx_mul(be, g.x) + pf_fx_mul(al, m.x)),
                                   pf_fx_q30(pf_fx_mul(be, g.y) + pf_fx_mul(al, m.y)),
                                   pf_fx_q30(pf_fx_mul(be, g.z) + pf_fx_mul(al, m.z))));
}

/* Smallest rotation taking unit v onto z (pf_att_to_up):
 * normalise([1 + v.z, v.y, -v.x, 0]); 1 + v.z <= 2 + 2^-29 is held in 64 bits. */
static pf_fxq_t pf_fx_to_up(pf_fxv_t v)
{
    int64_t w = (int64_t)PF_FX_ONE + v.z;
    uint64_t s;
    uint32_t k;
    int32_t y, w1;
    if (w < PF_FX_DOWN_Q30) {
        return pf_fxq(0, PF_FX_ONE, 0, 0);
    }
    /* Halved so that w fits an int32_t; the normalisation removes the 2. */
    w1 = (int32_t)((uint32_t)w >> 1);
    {
        int32_t vy = pf_fx_shr((int64_t)v.y, 1u), vx = pf_fx_shr((int64_t)v.x, 1u);
        s = (uint64_t)(pf_fx_mul(w1, w1) + pf_fx_mul(vy, vy) + pf_fx_mul(vx, vx)); /* < 2^61 */
        y = pf_fx_rsqrt_norm(s, &k);
        return pf_fxq(pf_fx_norm_comp(w1, y, k), pf_fx_norm_comp(vy, y, k),
                      -pf_fx_norm_comp(vx, y, k), 0);
    }
}

/* The 6-axis correction target (pf_tilt_target): u (x) q with u = to_up(R(q) a). */
static pf_fxq_t pf_fx_tilt_target(pf_fxq_t q, pf_fxv_t a)
{
    pf_fxq_t u = pf_fx_to_up(pf_fxq_rotate(q, a));
    return pf_fxq(pf_fx_q30(pf_fx_mul(u.w, q.w) - pf_fx_mul(u.x, q.x) - pf_fx_mul(u.y, q.y)),
                  pf_fx_q30(pf_fx_mul(u.w, q.x) + pf_fx_mul(u.x, q.w) + pf_fx_mul(u.y, q.z)),
                  pf_fx_q30(pf_fx_mul(u.w, q.y) - pf_fx_mul(u.x, q.z) + pf_fx_mul(u.y, q.w)),
                  pf_fx_q30(pf_fx_mul(u.w, q.z) + pf_fx_mul(u.x, q.y) - pf_fx_mul(u.y, q.x)));
}

/* pf_paper_step_imu of pf_paper.c on the unit a (Q30), the tilt known. */
static void pf_fx_step_imu(pf_paper_t *f, pf_fxq_t q_gyr, pf_fxv_t a)
{
    int32_t al = pf_fx_from_float(f->coef.alpha, 30);
    f->state.q = pf_fxq_to_float(pf_fx_blend(q_gyr, pf_fx_tilt_target(q_gyr, a), PF_FX_ONE - al, al));
}

/* The samples that set the attitude (no tilt yet; 9-axis: no heading yet)
 * and those outside the envelope (pf_fx_gyro, pf_fx_unit) run the float
 * step from the same state: nothing is written before that is known, so
 * such a sample gives exactly the float build's attitude and status. */
pf_status_t pf_paper_fx_update_imu(pf_paper_t *f, pf_vec3_t gyr_rad_s, pf_vec3_t acc)
{
    pf_fxq_t q_gyr;
    pf_fxv_t a;
    PF_ASSERT(f != 0);
    if (!(f->state.flags & PF_ATT_TILT) || !pf_fx_gyro(f, gyr_rad_s, &q_gyr) ||
        !pf_fx_unit(acc, &a)) {
        return pf_paper_update_imu(f, gyr_rad_s, acc);
    }
    pf_fx_step_imu(f, q_gyr, a);
    return PF_OK;
}

pf_status_t pf_paper_fx_update(pf_paper_t *f, pf_vec3_t gyr_rad_s, pf_vec3_t acc,
                                pf_vec3_t mag)
{
    pf_fxq_t q_gyr, q_am;
    pf_fxv_t a, h;
    int32_t y, al;
    PF_ASSERT(f != 0 && (f->state.flags & PF_ATT_REF));
    if (!(f->state.flags & PF_ATT_HEADING) || !pf_fx_gyro(f, gyr_rad_s, &q_gyr) ||
        !pf_fx_unit(acc, &a) || !pf_fx_unit(mag, &h)) {
        return pf_paper_update(f, gyr_rad_s, acc, mag);
    }
    if (pf_fx_accmag(a, h, &f->state.ref, &q_am, &y) != PF_OK) { /* eq. (9)-(18) */
        pf_fx_step_imu(f, q_gyr, a);
        return PF_E_MAG_PARALLEL;
    }
    /* eq. (19): alpha / sqrt(t) <= 1 in Q31 (alpha in Q30 times y in Q31),
     * times q_am in Q28: alpha q_am in Q60. */
    al = pf_fx_from_float(f->coef.alpha, 30);
    f->state.q = pf_fxq_to_float(pf_fx_blend(q_gyr, q_am, PF_FX_ONE - al,
                                       pf_fx_shr(pf_fx_mul(al, y), 30u)));
    return PF_OK;
}

pf_status_t pf_paper_fx_update_dt(pf_paper_t *f, pf_vec3_t gyr_rad_s, pf_vec3_t acc,
                                  pf_vec3_t mag, int use_mag, float dt_s)
{
    /* As pf_paper_update_dt: this sample's dt / 2 in the coefficients for
     * the call; pf_fx_gyro checks it against the envelope. */
    pf_paper_coef_t c;
    pf_status_t st;
    PF_ASSERT(f != 0);
    if (!pf_isfinite(dt_s) || !(dt_s > 0.0f)) {
        return PF_E_PARAM;
    }
    c = f->coef;
    f->coef.half_dt_s = 0.5f * dt_s;
    st = use_mag ? pf_paper_fx_update(f, gyr_rad_s, acc, mag)
                 : pf_paper_fx_update_imu(f, gyr_rad_s, acc);
    f->coef = c;
    return st;
}
