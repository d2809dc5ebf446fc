/*
 * pf_attitude.h - attitude kernels both fusion modes use: a unit vector with
 * its validity, the tilt and heading quaternions, the rotation matrix of a
 * quaternion, the checked set-attitude, and the attitude flags.
 *
 * Frames (docs/design.md): q is [w, x, y, z] and rotates body vectors into
 * the earth frame, x = east, y = magnetic north, z = up.
 */
#ifndef PF_ATTITUDE_H
#define PF_ATTITUDE_H

#include <stdint.h>

#include "pf_config.h"
#include "pf_math.h"
#include "pf_status.h"

#ifdef __cplusplus
extern "C" {
#endif

/* Attitude flags both modes keep in their state's `flags` (the robust mode
 * adds its own above these, pf_robust.h). */
#define PF_ATT_TILT 1u    /* roll and pitch have been set from the accelerometer */
#define PF_ATT_HEADING 2u /* the heading has been set from the magnetometer */
#define PF_ATT_REF 4u     /* the reference field is known */

/* Rows of a rotation matrix. */
typedef struct {
    pf_vec3_t r0, r1, r2;
} pf_mat3_t;

/* Unit vector of v in *u and 1 when v is finite and 1e-30 <= |v|^2 < Inf;
 * else 0 and *u untouched (the caller maps that to a status). */
PF_INLINE int pf_att_unit(pf_vec3_t v, pf_vec3_t *u)
{
    float n2;
    if (!pf_vec3_isfinite(v)) {
        return 0;
    }
    n2 = pf_vec3_dot(v, v);
    /* n2 overflows to Inf for components beyond ~1.8e19 and underflows below
     * ~1e-19; neither gives a usable direction. A sum of squares is +0,
     * positive or +Inf, and such floats order as their bits: one integer test
     * is 1e-30 <= n2 < Inf (no soft-float compare). */
    if (pf_float_bits(n2) - pf_float_bits(1.0e-30f) >= 0x7f800000u - pf_float_bits(1.0e-30f)) {
        return 0;
    }
    *u = pf_vec3_scale(v, pf_rsqrtf(n2));
    return 1;
}

/* The rotation matrix of unit q (body to earth), by rows. */
PF_INLINE pf_mat3_t pf_att_matrix(pf_quat_t q)
{
    pf_mat3_t m;
    float x2 = 2.0f * q.x, y2 = 2.0f * q.y, z2 = 2.0f * q.z;
    float xx = q.x * x2, yy = q.y * y2, zz = q.z * z2;
    float xy = q.x * y2, xz = q.x * z2, yz = q.y * z2;
    float wx = q.w * x2, wy = q.w * y2, wz = q.w * z2;
    m.r0 = pf_vec3(1.0f - (yy + zz), xy - wz, xz + wy);
    m.r1 = pf_vec3(xy + wz, 1.0f - (xx + zz), yz - wx);
    m.r2 = pf_vec3(xz - wy, yz + wx, 1.0f - (xx + yy));
    return m;
}

/* The smallest rotation taking the unit vector v onto earth z:
 * normalise([1 + v.z, v x z]); about x when v points down. */
pf_quat_t pf_att_to_up(pf_vec3_t v);

/* Tilt-only attitude: the smallest rotation taking the body up direction
 * measured by acc onto earth z (yaw 0). Writes *q_out and returns PF_OK, or
 * returns PF_E_ACC (acc not finite or zero) and leaves *q_out unchanged. */
pf_status_t pf_att_tilt(pf_vec3_t acc, pf_quat_t *q_out);

/* The rotation about earth z taking the horizontal direction (hx, hy) onto
 * +y (magnetic north), without trigonometry; half a turn when it points
 * south. (hx, hy) not both zero. */
pf_quat_t pf_att_heading(float hx, float hy);

/* Every mode's set_quat: q normalised into *q_out, PF_ATT_TILT and
 * PF_ATT_HEADING set in *flags, and PF_OK; or PF_E_PARAM (q zero or not
 * finite) with nothing written. */
pf_status_t pf_att_set_quat(pf_quat_t q, pf_quat_t *q_out, uint32_t *flags);

#ifdef __cplusplus
}
#endif

#endif /* PF_ATTITUDE_H */
