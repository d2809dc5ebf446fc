/*
 * pf_status.h - status codes shared by every pyfusion module.
 *
 * 0 means success; negative values are errors or rejected samples. Each
 * module owns a range, so a code alone tells where it came from:
 *   -1 .. -19   fusion (pf_fusion.h)
 *   -20 .. -39  calibration (pf_calib.h)
 *   -40 .. -59  sensor parsing (pf_sensors.h)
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
    PF_E_MAG_PARALLEL = -5  /* update: acc and mag (anti)parallel, no plane normal;
                               accelerometer-only step */
} pf_status_t;

#endif /* PF_STATUS_H */
