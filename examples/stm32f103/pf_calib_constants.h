/*
 * pf_calib_constants.h - DEFAULT (identity) calibration of the STM32 example.
 *
 * Replace it with your device's calibration. Log raw counts (int16 as read
 * from the chips: gx,gy,gz at rest; ax,ay,az and mx,my,mz while turning the
 * board through many orientations) to a CSV file, then:
 *
 *     python -m pyfusion calibrate log.csv --header examples/stm32f103/pf_calib_constants.h
 *
 * (see `python -m pyfusion calibrate --help`; pyfusion.calib.c_header() does
 * the same from Python). main.c expects the command's default models, gyro
 * bias, accelerometer sphere (paper eq. (3)-(6)) and magnetometer ellipsoid,
 * under the names PF_CAL_GYRO, PF_CAL_ACC and PF_CAL_MAG; for other models
 * redefine PF_EXAMPLE_ACC_APPLY / PF_EXAMPLE_MAG_APPLY (see main.c). The gyro
 * gain must be that of the full scale main.c configures (+-500 deg/s here).
 *
 * The values below do nothing but scale: gyro bias 0 and the data-sheet gain
 * for +-500 deg/s (pi / 180 / 65.5 rad/s per count), accelerometer counts
 * to g for +-8 g (1 / 4096), magnetometer counts unchanged (only directions
 * enter the filter).
 */
#ifndef PF_CALIB_CONSTANTS_H
#define PF_CALIB_CONSTANTS_H

#include "pf_calib.h"

static const pf_calib_gyro_result_t PF_CAL_GYRO = {
    { 0.0f, 0.0f, 0.0f }, 0.000266462477f, { 0.0f, 0.0f, 0.0f }, 0u };

static const pf_calib_sphere_t PF_CAL_ACC = {
    { 0.0f, 0.0f, 0.0f }, { 0.000244140625f, 0.000244140625f, 0.000244140625f },
    { 0.0f, 0.0f, 0.0f, 0.0f, 0.0f, 0u, 0u, 0u } };

static const pf_calib_ellipsoid_t PF_CAL_MAG = {
    { 0.0f, 0.0f, 0.0f },
    { { 1.0f, 0.0f, 0.0f }, { 0.0f, 1.0f, 0.0f }, { 0.0f, 0.0f, 1.0f } },
    { 0.0f, 0.0f, 0.0f, 0.0f, 0.0f, 0u, 0u, 0u } };

#endif /* PF_CALIB_CONSTANTS_H */
