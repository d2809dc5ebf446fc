# Stub of the extension pyfusion._sensors (pyx/_sensors.pyx): the MPU6050 /
# HMC5883L register parsers (csrc/pf_sensors.h) over validated, C-contiguous
# arrays; the outputs are written into the arrays given.
from typing import Dict, Tuple

import numpy as np
from numpy.typing import NDArray

_F32 = NDArray[np.float32]

STATUS_CODES: Dict[str, int]
MPU6050_I2C_ADDR: int
MPU6050_REG: Dict[str, int]
MPU6050_WHO_AM_I_VALUE: int
MPU6050_USER_CTRL_I2C_MST_EN: int
MPU6050_INT_PIN_CFG_BYPASS_EN: int
MPU6050_BURST_LEN: int
SAT_ACC_X: int
SAT_GYR_X: int
HMC5883L_I2C_ADDR: int
HMC5883L_REG: Dict[str, int]
HMC5883L_DATA_LEN: int
HMC5883L_OVERFLOW: int
HMC5883L_RAW_MIN: int
HMC5883L_RAW_MAX: int
QMC5883L_I2C_ADDR: int
QMC5883L_REG: Dict[str, int]
QMC5883L_CHIP_ID_VALUE: int
QMC5883L_DATA_LEN: int
QMC5883L_STATUS_DRDY: int
QMC5883L_STATUS_OVL: int
QMC5883L_STATUS_DOR: int
QMC5883L_CONTROL_2_SOFT_RST: int
QMC5883L_SET_RESET_VALUE: int
# The data sheets' tables, from csrc/pf_sensors.h (float32 values).
MPU6050_GYRO_LSB_PER_DPS: Tuple[float, ...]
MPU6050_ACCEL_LSB_PER_G: Tuple[float, ...]
HMC5883L_LSB_PER_GAUSS: Tuple[float, ...]
HMC5883L_RATES_HZ: Tuple[float, ...]
MPU6050_GYRO_DELAY_S: Tuple[float, ...]
MPU6050_ACCEL_DELAY_S: Tuple[float, ...]
QMC5883L_LSB_PER_GAUSS: Tuple[float, ...]
QMC5883L_RATES_HZ: Tuple[float, ...]

def mpu6050_scale(gyro_fs: int, accel_fs: int) -> Tuple[int, float, float]: ...
def hmc5883l_scale(gain: int) -> Tuple[int, float]: ...
def mpu6050_parse_batch(buf: NDArray[np.uint8], gyro_fs: int, accel_fs: int, raw_out: NDArray[np.int16],
                        acc_out: _F32, gyr_out: _F32, temp_out: _F32, sat_out: NDArray[np.uint8],
                        status_out: NDArray[np.int8]) -> int: ...
def hmc5883l_parse_batch(buf: NDArray[np.uint8], gain: int, raw_out: NDArray[np.int16], mag_out: _F32,
                         status_out: NDArray[np.int8]) -> int: ...
def qmc5883l_scale(rng: int) -> Tuple[int, float]: ...
def qmc5883l_control_1(rate: int, rng: int, osr: int) -> Tuple[int, int]: ...
def qmc5883l_parse_batch(buf: NDArray[np.uint8], status: NDArray[np.uint8], rng: int,
                         raw_out: NDArray[np.int16], mag_out: _F32, status_out: NDArray[np.int8]) -> int: ...
def qmc5883l_check_id(chip_id: int) -> int: ...
def mpu6050_check_id(who_am_i: int) -> int: ...
def hmc5883l_check_id(ident: bytes) -> int: ...
