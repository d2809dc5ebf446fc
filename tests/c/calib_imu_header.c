/* Prints the constants of a header written by ImuCalibration.to_c_header
 * (tests/test_calib_imu.py): "cal.h", first on the include path, defines
 * PF_CAL_GYRO, PF_CAL_ACC and PF_CAL_MAG; one line each, b then M row by
 * row, as C99 hex floats (exact). */
#include <stdio.h>
#include "cal.h"

static void p(const pf_calib_affine_t *a)
{
    int i, j;
    printf("%a %a %a ", (double)a->b.x, (double)a->b.y, (double)a->b.z);
    for (i = 0; i < 3; ++i) {
        for (j = 0; j < 3; ++j) printf("%a ", (double)a->m[i][j]);
    }
    printf("\n");
}

int main(void)
{
    p(&PF_CAL_GYRO);
    p(&PF_CAL_ACC);
    p(&PF_CAL_MAG);
    return 0;
}
