/*
 * pf_status.h - status codes shared by every pyfusion module.
 *
 * 0 means success; negative values are errors or rejected samples. Each
 * module owns a range, so a code alone tells where it came from:
 *   -1 .. -19   fusion (pf_fusion.h)
 *   -20 .. -39  calibration (pf_calib.h)
 *   -40 .. -59  sensor parsing (pf_sensors.h)
 *   -60 .. -79  serial link and calibration record (pf_link.h)
 */
#ifndef PF_STATUS_H
#define PF_STATUS_H

typedef enum {
    PF_OK = 0,

    /* ---- fusion ---- */
    PF_E_PARAM = -1,        /* init: a parameter is out of range or not finite */
    PF_E_GYR = -2,          /* update: gyro sample not finite; attitude held */
    PF_E_ACC = -3,          /* update: accelerometer not finite or zero; gyro-only step */
    PF_E_MAG = -4,          /* update: magnetometer not finite or zero; accelerometer-only step */
    PF_E_MAG_PARALLEL = -5, /* update: acc and mag (anti)parallel, no plane normal;
                               accelerometer-only step */
    PF_E_SLOW = -6,         /* init, robust mode: dt too long for the bias learning's time
                               scales (the supervisor's tick longer than half of
                               rest_min_s or tau_bias_rest_s); the filter is initialised
                               and runs, with bias learning turned off */

    /* ---- calibration ---- */
    PF_E_CALIB_PARAM = -20,    /* init/solve: a parameter is out of range or not finite */
    PF_E_CALIB_SAMPLE = -21,   /* add: sample not finite or absurd; rejected, counted */
    PF_E_CALIB_OVERFLOW = -22, /* add: sensor overflow / saturation marker; rejected, counted */
    PF_E_CALIB_FULL = -23,     /* add: accumulator holds its maximum number of samples */
    PF_E_CALIB_FEW = -24,      /* solve: fewer samples than required */
    PF_E_CALIB_MOTION = -25,   /* gyro solve: spread above the rest threshold, or saturation */
    PF_E_CALIB_SINGULAR = -26, /* solve: normal matrix singular or too ill-conditioned
                                  (identical samples, samples on a plane) */
    PF_E_CALIB_SHAPE = -27,    /* solve: the best quadric is not an ellipsoid */
    PF_E_CALIB_COVERAGE = -28, /* solve: directions cover too little of the sphere */
    PF_E_CALIB_RESIDUAL = -29, /* solve: residual rms above the accepted limit */
    PF_E_CALIB_AXES = -30,     /* IMU solve: rotations about too few axes (degenerate) */
    PF_E_CALIB_SATURATED = -31, /* IMU solve: a gyro axis saturated during a motion */
    PF_E_CALIB_STUCK = -32,    /* gyro solve: an axis reads one value throughout, or a mean
                                  beyond any zero-rate offset: a stuck or railed sensor */

    /* ---- sensor parsing ---- */
    PF_E_SENSOR_PARAM = -40,     /* scale_init: full-scale or gain setting out of range */
    PF_E_SENSOR_SATURATED = -41, /* MPU6050: an axis at -32768 or +32767 (sample still converted) */
    PF_E_MAG_OVERFLOW = -42,     /* magnetometer ADC overflow (HMC5883L -4096, QMC5883L OVL
                                    or an axis at a rail); sample unusable */
    PF_E_SENSOR_RANGE = -43,     /* HMC5883L: an axis outside -2048..2047 (bus error); unusable */
    PF_E_SENSOR_ID = -44,        /* identification register does not match the chip */

    /* ---- serial link ---- */
    PF_E_LINK_FORMAT = -60, /* calibration record: format or reserved bytes wrong */
    PF_E_LINK_VALUE = -61   /* calibration record: a value not finite or implausible */
} pf_status_t;

#endif /* PF_STATUS_H */
