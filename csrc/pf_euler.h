/*
 * pf_euler.h - ZYX Euler angles and compass heading from a quaternion,
 * eq. (20) with the roll misprint corrected (docs/design.md).
 *
 * Angles in radians. yaw about earth z (up), counter-clockwise from earth x
 * (east); pitch about y; roll about x; applied in the order z, y, x.
 */
#ifndef PF_EULER_H
#define PF_EULER_H

#include <stdint.h>

#include "pf_config.h"
#include "pf_math.h"

#ifdef __cplusplus
extern "C" {
#endif

typedef struct {
    float roll_rad;  /* in [-pi, pi] */
    float pitch_rad; /* in [-pi/2, pi/2] */
    float yaw_rad;   /* in [-pi, pi] */
} pf_euler_t;

/* Worst-case error of pf_atan2f against the exact atan2 of its float
 * arguments, in radians (the bound the tests check over a dense grid):
 * 2e-6 rad, 1.1e-4 deg. */
#define PF_ATAN2F_MAX_ERR_RAD 2.0e-6f

/* atan2(y, x) in [-pi, pi] from a degree-11 odd minimax polynomial on
 * [0, 1] after octant reduction: one division, no libm. atan2(0, 0) = 0;
 * NaN in gives NaN out. About a fifth of newlib's atan2f on a Cortex-M3. */
float pf_atan2f(float y, float x);

/* eq. (20), corrected: q = [w, x, y, z], unit, body to earth.
 *   yaw   = atan2(2 (w z + x y), 1 - 2 (y^2 + z^2))
 *   pitch = asin(2 (w y - z x)), computed as atan2(2 (w y - z x),
 *           sqrt(R00^2 + R10^2)), which equals the clamped asin and keeps
 *           full accuracy near +-90 deg where asin loses it
 *   roll  = atan2(2 (w x + y z), 1 - 2 (x^2 + y^2))
 * Error at most 2e-6 rad per angle from pf_atan2f, plus the float rounding
 * of the matrix terms (about 1.2e-7 absolute), which roll and yaw amplify
 * by 1 / cos(pitch): at most 1e-3 deg for |pitch| <= 89.5 deg (checked
 * against scipy in the tests). At pitch = +-90 deg (gimbal lock) roll and
 * yaw are not separable; the formulas then give a finite split of their
 * sum, and pitch stays accurate to the pole. */
pf_euler_t pf_euler_from_quat(pf_quat_t q);

/* Compass heading in [0, 2 pi): clockwise from magnetic north, i.e.
 * pi/2 - yaw wrapped into range. */
float pf_euler_heading(pf_quat_t q);

/* The two conversions with Q30 / Q29 integer internals (pf_euler_fx.c),
 * which pf_euler_from_quat and pf_euler_heading run when PF_FIXED is 1
 * (callable in any build). They give NaN for a quaternion that is not
 * finite or has |q|^2 > 1.5 (it must be unit). */
pf_euler_t pf_euler_fx_from_quat(pf_quat_t q);
float pf_euler_fx_heading(pf_quat_t q);

/* atan2 of two integers of the same scale (not both 0: returns 0), as a Q29
 * angle in [-pi, pi], by the integer octant reduction and polynomial of
 * pf_euler_fx.c. */
int32_t pf_euler_fx_atan2(int32_t y, int32_t x);

#ifdef __cplusplus
}
#endif

#endif /* PF_EULER_H */
