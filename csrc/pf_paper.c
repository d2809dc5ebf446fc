/*
 * pf_paper.c - the paper's attitude solver in float, eq. (7)-(19). See
 * pf_paper.h.
 *
 * Numerics: only IEEE add, subtract, multiply and divide on floats, plus
 * integer operations (pf_rsqrtf). These are exactly rounded on every target,
 * so with -ffp-contract=off the host build and the Cortex-M3 build give
 * bit-identical attitudes.
 */
#include "pf_paper.h"

/* sin^2 of the smallest angle between acc and mag for which the plane normal
 * of eq. (9) is trusted: below sin = 0.01 (0.57 deg) its direction is noise. */
#define PF_PARALLEL_SIN2 1.0e-4f

/* Largest |h|^2 of eq. (7) for which the square root is replaced by its
 * series (see pf_paper_gyro_step). */
#define PF_GYRO_SERIES_MAX 0.0078f

/* pi/2 as the float just above it, so that a float(pi/2) argument passes. */
#define PF_HALF_PI 1.57079637f

static const pf_paper_params_t pf_paper_defaults = PF_PAPER_PARAMS_DEFAULT;

/* sin and cos of x, |x| <= pi/4, from their Taylor series to x^11 and x^12
 * (the first terms dropped are below 7e-12), by Horner's rule. */
static void pf_sincos_small(float x, float *s, float *c)
{
    float x2 = x * x;
    *s = x * (1.0f - x2 * (1.6666667e-1f - x2 * (8.3333333e-3f - x2 * (1.9841270e-4f -
             x2 * (2.7557319e-6f - x2 * 2.5052108e-8f)))));
    *c = 1.0f - x2 * (0.5f - x2 * (4.1666668e-2f - x2 * (1.3888889e-3f - x2 * (2.4801587e-5f -
             x2 * (2.7557319e-7f - x2 * 2.0876757e-9f)))));
}

/* sin and cos of a dip x in [-pi/2, pi/2] from IEEE + - * / only, not
 * libm's sinf / cosf, whose last bit differs between C libraries: the
 * reference field, and so every output of a filter given its inclination,
 * is then the same on the host and on the firmware (tests/test_cores.py).
 * Beyond pi/4 from the complement y = pi/2 - |x|, taken as
 * (float(pi/2) - |x|) + (pi/2 - float(pi/2)): the first difference is
 * exact (Sterbenz), so a dip near 90 deg keeps its small cosine to a few
 * units in its last place. Both within 2 ulp of the correctly rounded
 * values (tests/test_fusion.py). */
static void pf_sincos_dip(float x, float *s, float *c)
{
    float ax = pf_absf(x), sy, cy;
    if (ax <= 0.78539819f) {
        pf_sincos_small(x, s, c);
        return;
    }
    pf_sincos_small((1.5707964f - ax) + -4.3711390e-8f, &sy, &cy);
    *s = pf_lt0(x) ? -cy : cy;
    *c = sy;
}

pf_status_t pf_paper_init(pf_paper_t *f, float dt_s, const pf_paper_params_t *params)
{
    const pf_paper_params_t *p = params;
    pf_paper_coef_t *c = &f->coef;
    pf_paper_state_t *s = &f->state;
    pf_status_t st = PF_OK;
    PF_ASSERT(f != 0 && params != 0);

    if (!pf_isfinite(dt_s) || !(dt_s > 0.0f) || !pf_isfinite(p->alpha) ||
        !(p->alpha >= 0.0f && p->alpha <= 1.0f) ||
        (pf_isfinite(p->inclination_rad) && pf_absf(p->inclination_rad) > PF_HALF_PI) ||
        (!pf_isfinite(p->inclination_rad) && p->inclination_rad == p->inclination_rad)) {
        /* The last test rejects +-Inf (not finite, but equal to itself); NaN
         * asks for the dip to be estimated. */
        st = PF_E_PARAM;
        p = &pf_paper_defaults;
        dt_s = 0.005f;
    }

    c->half_dt_s = 0.5f * dt_s;
    c->alpha = p->alpha;
    /* eq. (19) as normalise(q_gyr + c q_am): the normalisation removes the
     * common factor 1 - alpha. Above 0.5 the general form is kept (c would
     * grow without bound at alpha = 1), and below 1e-18 too: the first
     * sample's c q_am would underflow to zero and normalise to NaN. */
    c->alpha_ratio = (p->alpha <= 0.5f && (p->alpha >= 1.0e-18f || p->alpha == 0.0f))
                         ? p->alpha / (1.0f - p->alpha)
                         : NAN;
    s->q = pf_quat_identity();
    s->flags = 0u;
    s->ref = pf_paper_ref_from_dip(0.0f, 1.0f);
    if (pf_isfinite(p->inclination_rad)) {
        /* Trigonometry once at init, never per sample. */
        float si, ci;
        pf_sincos_dip(p->inclination_rad, &si, &ci);
        if (ci > 1.0e-3f) {
            s->ref = pf_paper_ref_from_dip(si, ci);
            s->flags = PF_ATT_REF;
        } else {
            /* At +-90 deg dip the field is parallel to gravity: no heading
             * can ever be computed. */
            st = PF_E_PARAM;
        }
    }
    return st;
}

pf_status_t pf_paper_set_quat(pf_paper_t *f, pf_quat_t q)
{
    PF_ASSERT(f != 0);
    return pf_att_set_quat(q, &f->state.q, &f->state.flags);
}

pf_paper_ref_t pf_paper_ref_from_dip(float sin_i, float cos_i)
{
    /* eq. (11)-(12) with a_c = [0, 0, 1], h_c = [0, cos I, -sin I]:
     * d_c = [0, cos I, 1 - sin I], e_c = h_c - a_c = [0, cos I, -1 - sin I]. */
    pf_paper_ref_t r;
    float dz = 1.0f - sin_i;
    float ez = -1.0f - sin_i;
    float sd = pf_rsqrtf(cos_i * cos_i + dz * dz);
    float se = pf_rsqrtf(cos_i * cos_i + ez * ez);
    float qw, sq;
    r.dy = cos_i * sd;
    r.dz = dz * sd;
    r.ey = cos_i * se;
    r.ez = ez * se;
    /* The rotation about x by phi, cos phi = dy, sin phi = dz, takes the
     * canonical triad (-x, y, -z) onto (normal, bisector, difference): its
     * quaternion is [cos phi/2, sin phi/2, 0, 0] = normalise([1 + dy, dz]),
     * well conditioned since dy > 0. */
    qw = 1.0f + r.dy;
    sq = pf_rsqrtf(qw * qw + r.dz * r.dz);
    r.qw = qw * sq;
    r.qx = r.dz * sq;
    return r;
}

/* eq. (7)-(8) */
pf_quat_t pf_paper_gyro_step(pf_quat_t q, pf_vec3_t gyr_rad_s, float half_dt_s)
{
    pf_vec3_t h = pf_vec3_scale(gyr_rad_s, half_dt_s);
    float h2 = pf_vec3_dot(h, h);
    float rad = 1.0f - h2; /* eq. (7) radicand, 1 - dt^2 |w|^2 / 4 */
    pf_quat_t r;
    /* h2 < PF_GYRO_SERIES_MAX as integers: h2 is a sum of squares (or NaN,
     * whose bits lie above every finite positive float). */
    if (pf_float_bits(h2) < pf_float_bits(PF_GYRO_SERIES_MAX)) {
        /* sqrt(1 - x) = 1 - x/2 - x^2/8 - x^3/16 - ...: the three terms
         * leave x^3/16 < 3e-8, below half an ulp of 1, so this equals the
         * square root of eq. (7) to float precision at a tenth of its cost
         * on the Cortex-M3. x = |w dt / 2|^2 < 0.0078 is |w| dt < 0.177 rad
         * per sample (35 rad/s at 200 Hz). */
        r = pf_quat(1.0f - h2 * (0.5f + 0.125f * h2), h.x, h.y, h.z);
    } else if (rad >= 0.0f) {
        r = pf_quat(pf_sqrtf(rad), h.x, h.y, h.z);
    } else {
        /* Clamped at 0 (docs/design.md): the increment is [0, h / |h|]. h2 may be
         * Inf for absurd rates; then the axis is taken from the scaled
         * vector so it stays finite. */
        float s;
        if (!pf_isfinite(h2)) {
            float m;
            if (!pf_vec3_isfinite(h)) {
                /* h itself overflowed (a finite rate times a huge dt): the
                 * rate has the same axis and is finite. */
                h = (half_dt_s < 0.0f) ? pf_vec3_scale(gyr_rad_s, -1.0f) : gyr_rad_s;
            }
            m = pf_absf(h.x);
            if (pf_absf(h.y) > m) m = pf_absf(h.y);
            if (pf_absf(h.z) > m) m = pf_absf(h.z);
            h = pf_vec3_scale(h, 1.0f / m);
            h2 = pf_vec3_dot(h, h);
        }
        s = pf_rsqrtf(h2);
        r = pf_quat(0.0f, h.x * s, h.y * s, h.z * s);
    }
    /* A product of unit quaternions is unit up to rounding; eq. (19)
     * normalises it, and the gyro-only paths below do so explicitly. */
    return pf_quat_mul(q, r);
}

/* 0.5 / sqrt(t) for t in [1, 4]: the reciprocal square root is in
 * [0.5, 1], a normal float, so halving it is exact by decrementing its
 * exponent (one integer subtraction instead of a soft-float multiply). */
static float pf_half_rsqrtf(float t)
{
    return pf_bits_float(pf_float_bits(pf_rsqrtf(t)) - 0x00800000u);
}

/* Rotation matrix from the triads to a quaternion (Shepperd's method): pick
 * the largest of the trace and the diagonal so the square root is taken of a
 * number >= 1 and the divisions are well conditioned. One reciprocal square
 * root serves both: 0.5 sqrt(t) = 0.5 t / sqrt(t). The quaternion is
 * returned unscaled, with its scale 0.5 / sqrt(t) in *scale, so the caller
 * can fold the scale into what it multiplies next. The comparisons are on
 * pf_float_key (integers; the entries are finite), which orders as the float
 * compares do except that -0 < +0: a tie then picks another branch of equal
 * t, as good as the first. */
static pf_quat_t pf_quat_from_rows(pf_vec3_t r0, pf_vec3_t r1, pf_vec3_t r2, float *scale)
{
    float tr = r0.x + r1.y + r2.z;
    uint32_t k_tr = pf_float_key(tr), k0 = pf_float_key(r0.x), k1 = pf_float_key(r1.y),
             k2 = pf_float_key(r2.z);
    float t;
    pf_quat_t q;
    if (k_tr >= k0 && k_tr >= k1 && k_tr >= k2) {
        t = 1.0f + tr;
        q = pf_quat(t, r2.y - r1.z, r0.z - r2.x, r1.x - r0.y);
    } else if (k0 >= k1 && k0 >= k2) {
        t = 1.0f + r0.x - r1.y - r2.z;
        q = pf_quat(r2.y - r1.z, t, r0.y + r1.x, r0.z + r2.x);
    } else if (k1 >= k2) {
        t = 1.0f - r0.x + r1.y - r2.z;
        q = pf_quat(r0.z - r2.x, r0.y + r1.x, t, r1.z + r2.y);
    } else {
        t = 1.0f - r0.x - r1.y + r2.z;
        q = pf_quat(r1.x - r0.y, r0.z + r2.x, r1.z + r2.y, t);
    }
    *scale = pf_half_rsqrtf(t);
    return q;
}

/* eq. (9)-(18), the result multiplied by factor > 0 (folded into the two
 * multiplications by Shepperd's scale; 1 for a unit quaternion). */
PF_INLINE pf_status_t pf_accmag_scaled(pf_vec3_t acc, pf_vec3_t mag, const pf_paper_ref_t *ref,
                                       float factor, pf_quat_t *q_out)
{
    pf_vec3_t a, h, n, d, e;
    pf_quat_t qb;
    float n2, k, s, qw, qx;
    PF_ASSERT(ref != 0 && q_out != 0);

    if (!pf_att_unit(acc, &a)) {
        return PF_E_ACC;
    }
    if (!pf_att_unit(mag, &h)) {
        return PF_E_MAG;
    }
    /* eq. (9): the plane normal, |n| = sin(angle(a, h)). */
    n = pf_vec3_cross(a, h);
    n2 = pf_vec3_dot(n, n);
    /* n2 >= PF_PARALLEL_SIN2 as integers (n2 is a finite sum of squares). */
    if (pf_float_bits(n2) < pf_float_bits(PF_PARALLEL_SIN2)) {
        return PF_E_MAG_PARALLEL;
    }
    n = pf_vec3_scale(n, pf_rsqrtf(n2));
    /* eq. (10): the bisector a + h, and the difference h - a, both normal to
     * n and to each other. The shorter of the two loses digits to
     * cancellation, so it is taken as the cross product of the other with n
     * (the triad (n, d, e) is right-handed: n x d = e, e x n = d). With
     * k = a.h, |h - a|^2 = 2 (1 - k) and |a + h|^2 = 2 (1 + k) for unit a
     * and h; the longer one has |.|^2 in [2, 4], where this costs no
     * accuracy. 1 - k (or 1 + k) is then in [1, 2], a normal float, so
     * doubling it is exact as an exponent increment. */
    k = pf_vec3_dot(a, h);
    if (pf_lt0(k)) {
        e = pf_vec3_sub(h, a);
        e = pf_vec3_scale(e, pf_rsqrtf(pf_bits_float(pf_float_bits(1.0f - k) + 0x00800000u)));
        d = pf_vec3_cross(e, n);
    } else {
        d = pf_vec3_add(a, h);
        d = pf_vec3_scale(d, pf_rsqrtf(pf_bits_float(pf_float_bits(1.0f + k) + 0x00800000u)));
        e = pf_vec3_cross(n, d);
    }
    /* R = sum over the triad of ref_i body_i^T, with the reference normal
     * [-1, 0, 0], bisector [0, dy, dz] and difference [0, ey, ez]. Rotating
     * n onto the reference normal (eq. (15)) and then the bisector in the
     * common plane (eq. (16)-(17)) is exactly this rotation (eq. (18)).
     * R = R_ref B: B (rows -n, d, -e) takes the body triad onto the
     * canonical one (-x, y, -z), R_ref = [qw, qx, 0, 0] takes that onto the
     * reference, so q_am = q_ref (x) q_B, a product with two zero terms.
     * Shepperd's scale s goes onto q_ref's two terms instead of q_B's four. */
    qb = pf_quat_from_rows(pf_vec3(-n.x, -n.y, -n.z), d, pf_vec3(-e.x, -e.y, -e.z), &s);
    s *= factor;
    qw = ref->qw * s;
    qx = ref->qx * s;
    *q_out = pf_quat(qw * qb.w - qx * qb.x, qw * qb.x + qx * qb.w, qw * qb.y - qx * qb.z,
                     qw * qb.z + qx * qb.y);
    return PF_OK;
}

/* eq. (9)-(18) */
pf_status_t pf_paper_accmag(pf_vec3_t acc, pf_vec3_t mag, const pf_paper_ref_t *ref,
                             pf_quat_t *q_out)
{
    return pf_accmag_scaled(acc, mag, ref, 1.0f, q_out);
}

/* eq. (19) */
pf_quat_t pf_paper_interp(pf_quat_t q_gyr, pf_quat_t q_am, float alpha)
{
    float b = 1.0f - alpha;
    float a = pf_lt0(pf_quat_dot(q_gyr, q_am)) ? -alpha : alpha;
    pf_quat_t t = pf_quat(a * q_am.w + b * q_gyr.w, a * q_am.x + b * q_gyr.x,
                          a * q_am.y + b * q_gyr.y, a * q_am.z + b * q_gyr.z);
    /* Aligned hemispheres make |t| >= sqrt(1 - 2 alpha (1 - alpha)) >= 0.7,
     * so the normalisation is always well defined. */
    return pf_quat_normalize(t);
}

/* eq. (19) in the filter: normalise(q_gyr + c q_am) with the coefficient
 * c = alpha / (1 - alpha), which equals normalise(alpha q_am + (1 - alpha)
 * q_gyr) up to rounding, with four multiplications fewer. |t| >= 1 for
 * aligned hemispheres. */
static pf_quat_t pf_interp_f(const pf_paper_t *f, pf_quat_t q_gyr, pf_quat_t q_am)
{
    float c = f->coef.alpha_ratio;
    if (pf_float_bits(c) > 0x7f800000u) { /* NaN: alpha > 0.5 */
        return pf_paper_interp(q_gyr, q_am, f->coef.alpha);
    }
    if (pf_lt0(pf_quat_dot(q_gyr, q_am))) {
        c = -c;
    }
    return pf_quat_normalize(pf_quat(q_gyr.w + c * q_am.w, q_gyr.x + c * q_am.x,
                                     q_gyr.y + c * q_am.y, q_gyr.z + c * q_am.z));
}

/* The factor the 9-axis step applies to q_am at its source: c when the
 * ratio form of eq. (19) is used (0 < alpha <= 0.5), else 1. */
static float pf_am_factor(const pf_paper_t *f)
{
    uint32_t b = pf_float_bits(f->coef.alpha_ratio);
    return (b - 1u < 0x7f800000u) ? f->coef.alpha_ratio : 1.0f; /* positive and finite */
}

/* eq. (19) for q_am_f = pf_am_factor(f) q_am: normalise(q_gyr + c q_am)
 * needs no multiplication at all here, c having been applied at the source. */
static pf_quat_t pf_interp_am(const pf_paper_t *f, pf_quat_t q_gyr, pf_quat_t q_am_f)
{
    uint32_t b = pf_float_bits(f->coef.alpha_ratio);
    if (!(b - 1u < 0x7f800000u)) {
        return pf_paper_interp(q_gyr, q_am_f, f->coef.alpha); /* factor was 1 */
    }
    if (pf_lt0(pf_quat_dot(q_gyr, q_am_f))) {
        q_am_f = pf_quat(-q_am_f.w, -q_am_f.x, -q_am_f.y, -q_am_f.z);
    }
    return pf_quat_normalize(pf_quat(q_gyr.w + q_am_f.w, q_gyr.x + q_am_f.x, q_gyr.y + q_am_f.y,
                                     q_gyr.z + q_am_f.z));
}

/* The 6-axis correction target for a predicted attitude q: the tilt error
 * between R(q) a and z removed by an earth-frame rotation on the left. The
 * correction u = [w, x, y, 0] has no z term, so u (x) q needs 12 of the 16
 * products. */
static pf_quat_t pf_tilt_target(pf_quat_t q, pf_vec3_t a_unit)
{
    /* pf_att_to_up(R(q) a) written out for its three non-zero terms (the
     * normalisation's sum then has no + 0 * 0: the same value). */
    pf_vec3_t v = pf_quat_rotate(q, a_unit);
    pf_quat_t u = pf_quat(1.0f + v.z, v.y, -v.x, 0.0f);
    if (pf_float_key(u.w) < pf_float_key(1.0e-6f)) {
        u = pf_quat(0.0f, 1.0f, 0.0f, 0.0f); /* v points down: about x */
    } else {
        float s = pf_rsqrtf(u.w * u.w + u.x * u.x + u.y * u.y);
        u = pf_quat(u.w * s, u.x * s, u.y * s, 0.0f);
    }
    return pf_quat(u.w * q.w - u.x * q.x - u.y * q.y, u.w * q.x + u.x * q.w + u.y * q.z,
                   u.w * q.y - u.x * q.z + u.y * q.w, u.w * q.z + u.x * q.y - u.y * q.x);
}

static pf_status_t pf_paper_step_imu(pf_paper_t *f, pf_quat_t q_gyr, pf_vec3_t acc)
{
    pf_vec3_t a;
    if (!pf_att_unit(acc, &a)) {
        f->state.q = pf_quat_normalize(q_gyr);
        return PF_E_ACC;
    }
    if (!(f->state.flags & PF_ATT_TILT)) {
        f->state.q = pf_att_to_up(a);
        f->state.flags |= PF_ATT_TILT;
        return PF_OK;
    }
    f->state.q = pf_interp_f(f, q_gyr, pf_tilt_target(q_gyr, a));
    return PF_OK;
}

pf_status_t pf_paper_update_imu(pf_paper_t *f, pf_vec3_t gyr_rad_s, pf_vec3_t acc)
{
    PF_ASSERT(f != 0);
    if (!pf_vec3_isfinite(gyr_rad_s)) {
        return PF_E_GYR;
    }
    return pf_paper_step_imu(f, pf_paper_gyro_step(f->state.q, gyr_rad_s, f->coef.half_dt_s),
                             acc);
}

/* The paper-mode 9-axis step. When have_am is set, (st_am, q_am) is the
 * result of pf_accmag_scaled(acc, mag, &f->state.ref, pf_am_factor(f)) computed
 * beforehand (the batch path does that for several samples at once); it is
 * a pure function of its inputs, so the result is bit-identical either way.
 * q_am carries the factor of pf_am_factor (eq. (19)'s weight). */
static pf_status_t pf_paper_step9(pf_paper_t *f, pf_vec3_t gyr_rad_s, pf_vec3_t acc,
                                   pf_vec3_t mag, int have_am, pf_status_t st_am, pf_quat_t q_am)
{
    pf_quat_t q_gyr;
    pf_status_t st = st_am;

    if (!pf_vec3_isfinite(gyr_rad_s)) {
        return PF_E_GYR;
    }
    q_gyr = pf_paper_gyro_step(f->state.q, gyr_rad_s, f->coef.half_dt_s); /* eq. (7)-(8) */

    if (!(f->state.flags & PF_ATT_REF)) {
        /* Dip from the first usable pair: a^ . h^ = a_c . h_c = -sin I. */
        pf_vec3_t a, h;
        float k, c2;
        have_am = 0; /* the reference is about to change */
        if (pf_att_unit(acc, &a) && pf_att_unit(mag, &h)) {
            k = pf_vec3_dot(a, h);
            c2 = 1.0f - k * k;
            if (c2 >= PF_PARALLEL_SIN2) {
                f->state.ref = pf_paper_ref_from_dip(-k, pf_sqrtf(c2));
                f->state.flags |= PF_ATT_REF;
            }
        }
    }

    if (!have_am) {
        st = pf_accmag_scaled(acc, mag, &f->state.ref, pf_am_factor(f), &q_am); /* eq. (9)-(18) */
    }
    if (st == PF_OK && !(f->state.flags & PF_ATT_REF)) {
        st = PF_E_MAG_PARALLEL; /* no dip could be taken from this pair */
    }
    if (st == PF_E_ACC) {
        f->state.q = pf_quat_normalize(q_gyr);
        return st;
    }
    if (st != PF_OK) {
        (void)pf_paper_step_imu(f, q_gyr, acc);
        return st;
    }
    if (!(f->state.flags & PF_ATT_HEADING)) {
        f->state.q = pf_quat_normalize(q_am);
        f->state.flags |= PF_ATT_TILT | PF_ATT_HEADING;
        return PF_OK;
    }
    f->state.q = pf_interp_am(f, q_gyr, q_am); /* eq. (19) */
    return PF_OK;
}

pf_status_t pf_paper_update(pf_paper_t *f, pf_vec3_t gyr_rad_s, pf_vec3_t acc, pf_vec3_t mag)
{
    PF_ASSERT(f != 0);
    return pf_paper_step9(f, gyr_rad_s, acc, mag, 0, PF_OK, pf_quat_identity());
}

pf_status_t pf_paper_update_dt(pf_paper_t *f, pf_vec3_t gyr_rad_s, pf_vec3_t acc, pf_vec3_t mag,
                               int use_mag, float dt_s)
{
    /* The step reads dt / 2 from the coefficients: they hold this sample's
     * for the call (0.5 dt_s, as init computes it) and the init's after. */
    pf_paper_coef_t c;
    pf_status_t st;
    PF_ASSERT(f != 0);
    if (!pf_isfinite(dt_s) || !(dt_s > 0.0f)) {
        return PF_E_PARAM;
    }
    c = f->coef;
    f->coef.half_dt_s = 0.5f * dt_s;
    st = use_mag ? pf_paper_update(f, gyr_rad_s, acc, mag) : pf_paper_update_imu(f, gyr_rad_s, acc);
    f->coef = c;
    return st;
}

/* Samples per block of the batch path: the acc/mag attitudes of a block do
 * not depend on the filter state, so they are computed first, back to back,
 * where a superscalar host core overlaps them; only the short gyro +
 * interpolation recursion then runs sample after sample. 16 quaternions and
 * statuses are 320 bytes of stack. */
#define PF_BATCH_BLOCK 16u

static pf_vec3_t pf_row3(const float *p, size_t i)
{
    return pf_vec3(p[3u * i], p[3u * i + 1u], p[3u * i + 2u]);
}

void pf_paper_update_batch(pf_paper_t *f, size_t n, const float *gyr_rad_s, const float *acc,
                           const float *mag, const uint8_t *mag_new, float *q_out,
                           int8_t *status_out)
{
    pf_quat_t q_am[PF_BATCH_BLOCK];
    pf_status_t st_am[PF_BATCH_BLOCK];
    size_t i0, i, m;
    PF_ASSERT(f != 0);
    for (i0 = 0u; i0 < n; i0 += PF_BATCH_BLOCK) {
        int pre = (mag != 0) && (f->state.flags & PF_ATT_REF) != 0u;
        m = (n - i0 < PF_BATCH_BLOCK) ? n - i0 : PF_BATCH_BLOCK;
        if (pre) {
            for (i = 0u; i < m; ++i) {
                st_am[i] = PF_OK;
                q_am[i] = pf_quat_identity();
                if (mag_new == 0 || mag_new[i0 + i]) {
                    st_am[i] = pf_accmag_scaled(pf_row3(acc, i0 + i), pf_row3(mag, i0 + i),
                                                &f->state.ref, pf_am_factor(f), &q_am[i]);
                }
            }
        }
        for (i = 0u; i < m; ++i) {
            size_t k = i0 + i;
            pf_status_t st;
            pf_vec3_t g = pf_row3(gyr_rad_s, k), a = pf_row3(acc, k);
            if (mag == 0 || (mag_new != 0 && !mag_new[k])) {
                st = pf_paper_update_imu(f, g, a);
            } else if (pre) {
                st = pf_paper_step9(f, g, a, pf_row3(mag, k), 1, st_am[i], q_am[i]);
            } else {
                st = pf_paper_update(f, g, a, pf_row3(mag, k));
            }
            status_out[k] = (int8_t)st;
            q_out[4u * k] = f->state.q.w;
            q_out[4u * k + 1u] = f->state.q.x;
            q_out[4u * k + 2u] = f->state.q.y;
            q_out[4u * k + 3u] = f->state.q.z;
        }
    }
}
