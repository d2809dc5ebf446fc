/*
 * pf.h - umbrella header of the pyfusion C module. Include this, or the
 * single module headers you need.
 */
#ifndef PF_H
#define PF_H

#include "pf_config.h"
#include "pf_status.h"
#include "pf_math.h"
#include "pf_fusion.h"
#include "pf_euler.h"
#include "pf_sensors.h"
#include "pf_calib.h"
#include "pf_calib_imu.h"

#endif /* PF_H */
