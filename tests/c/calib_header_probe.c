/* Applies the calibrations of a header written by pyfusion.c_header
 * (tests/test_calib.py): "cal.h", found first on the include path, defines
 * CAL_GYRO, CAL_ACC and CAL_MAG. Reads lines "<ax> <ay> <az> <mx> <my> <mz>
 * <gx> <gy> <gz>" from stdin (the accelerometer and magnetometer samples as
 * float32 bit patterns in hex, the gyro's raw counts in decimal) and prints,
 * per line, the three calibrated vectors as float32 bit patterns in hex. */
#include <stdint.h>
#include <stdio.h>
#include <string.h>
#include "cal.h"

static float from_bits(unsigned long u)
{
    uint32_t b = (uint32_t)u;
    float f;
    memcpy(&f, &b, sizeof f);
    return f;
}

static void put(pf_vec3_t v)
{
    uint32_t u[3];
    memcpy(&u[0], &v.x, 4);
    memcpy(&u[1], &v.y, 4);
    memcpy(&u[2], &v.z, 4);
    printf("%08x %08x %08x\n", (unsigned)u[0], (unsigned)u[1], (unsigned)u[2]);
}

int main(void)
{
    unsigned long a[3], m[3];
    int g[3];
    while (scanf("%lx %lx %lx %lx %lx %lx %d %d %d", &a[0], &a[1], &a[2], &m[0], &m[1], &m[2],
                 &g[0], &g[1], &g[2]) == 9) {
        put(pf_calib_sphere_apply(&CAL_ACC, pf_vec3(from_bits(a[0]), from_bits(a[1]), from_bits(a[2]))));
        put(pf_calib_ellipsoid_apply(&CAL_MAG, pf_vec3(from_bits(m[0]), from_bits(m[1]), from_bits(m[2]))));
        put(pf_calib_gyro_apply(&CAL_GYRO, (int16_t)g[0], (int16_t)g[1], (int16_t)g[2]));
    }
    return 0;
}
