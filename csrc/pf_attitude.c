/*
 * pf_attitude.c - the attitude kernels of pf_attitude.h that run once per
 * start or set (the per-sample ones are inline in the header).
 */
#include "pf_attitude.h"

pf_quat_t pf_att_to_up(pf_vec3_t v)
{
    float w = 1.0f + v.z;
    /* w < 1e-6 as integers (w is finite: v is a unit vector). */
    if (pf_float_key(w) < pf_float_key(1.0e-6f)) {
        return pf_quat(0.0f, 1.0f, 0.0f, 0.0f); /* v points down: about x */
    }
    return pf_quat_normalize(pf_quat(w, v.y, -v.x, 0.0f));
}

pf_status_t pf_att_tilt(pf_vec3_t acc, pf_quat_t *q_out)
{
    pf_vec3_t a;
    PF_ASSERT(q_out != 0);
    if (!pf_att_unit(acc, &a)) {
        return PF_E_ACC;
    }
    *q_out = pf_att_to_up(a);
    return PF_OK;
}

pf_quat_t pf_att_heading(float hx, float hy)
{
    /* normalise([1 + cos, 0, 0, sin]) of the angle from +y: the half-angle
     * form of eq. (14) (docs/design.md) */
    float r = pf_rsqrtf(hx * hx + hy * hy);
    float w = 1.0f + hy * r;
    if (w < 1.0e-6f) {
        return pf_quat(0.0f, 0.0f, 0.0f, 1.0f); /* pointing south: half a turn */
    }
    return pf_quat_normalize(pf_quat(w, 0.0f, 0.0f, hx * r));
}

pf_status_t pf_att_set_quat(pf_quat_t q, pf_quat_t *q_out, uint32_t *flags)
{
    float n2 = pf_quat_dot(q, q);
    PF_ASSERT(q_out != 0 && flags != 0);
    if (!pf_quat_isfinite(q) || !(n2 >= 1.0e-30f) || !pf_isfinite(n2)) {
        return PF_E_PARAM;
    }
    *q_out = pf_quat_normalize(q);
    *flags |= PF_ATT_TILT | PF_ATT_HEADING;
    return PF_OK;
}
