import enum
import numpy as np
from numpy.typing import ArrayLike
from _typeshed import Incomplete
from typing import NamedTuple

__all__ = ['SensorStatus', 'MPU6050_GYRO_LSB_PER_DPS', 'MPU6050_ACCEL_LSB_PER_G', 'HMC5883L_LSB_PER_GAUSS', 'HMC5883L_RATES_HZ', 'QMC5883L_LSB_PER_GAUSS', 'QMC5883L_RATES_HZ', 'MPU6050_REG', 'HMC5883L_REG', 'QMC5883L_REG', 'Mpu6050Samples', 'Hmc5883lSamples', 'MagSamples', 'mpu6050_parse', 'hmc5883l_parse', 'qmc5883l_parse', 'mag_hold']

MPU6050_GYRO_LSB_PER_DPS: Incomplete
MPU6050_ACCEL_LSB_PER_G: Incomplete
HMC5883L_LSB_PER_GAUSS: Incomplete
HMC5883L_RATES_HZ: Incomplete
QMC5883L_LSB_PER_GAUSS: Incomplete
QMC5883L_RATES_HZ: Incomplete
MPU6050_REG: Incomplete
HMC5883L_REG: Incomplete
QMC5883L_REG: Incomplete

class SensorStatus(enum.IntEnum):
    OK = 0
    E_SENSOR_PARAM = ...
    E_SENSOR_SATURATED = ...
    E_MAG_OVERFLOW = ...
    E_SENSOR_RANGE = ...
    E_SENSOR_ID = ...

class Mpu6050Samples(NamedTuple):
    acc_m_s2: np.ndarray
    gyr_rad_s: np.ndarray
    temp_degc: np.ndarray
    raw: np.ndarray
    saturated: np.ndarray
    status: np.ndarray

class MagSamples(NamedTuple):
    mag_ut: np.ndarray
    raw: np.ndarray
    status: np.ndarray

Hmc5883lSamples = MagSamples

def mpu6050_parse(buf: bytes | ArrayLike, gyro_fs: int = 0, accel_fs: int = 0) -> Mpu6050Samples: ...
def hmc5883l_parse(buf: bytes | ArrayLike, gain: int = 1) -> MagSamples: ...
def qmc5883l_parse(buf: bytes | ArrayLike, status: int | ArrayLike | None = None, rng: int = 0) -> MagSamples: ...
def mag_hold(t_imu_s, t_mag_s, mag): ...
