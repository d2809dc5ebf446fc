# distutils: sources = csrc/pf_sensors.c
# cython: language_level=3
"""Low-level wrapper of csrc/pf_sensors.c.

Arguments are already validated and C-contiguous (``pyfusion.sensors`` does
that and is what users call). Loops run with the GIL released.
"""
from libc.stdint cimport uint8_t, int8_t, int16_t, uint32_t
from pf_math cimport *
from pf_sensors cimport *

STATUS_CODES = {
    "E_SENSOR_PARAM": PF_E_SENSOR_PARAM,
    "E_SENSOR_SATURATED": PF_E_SENSOR_SATURATED,
    "E_MAG_OVERFLOW": PF_E_MAG_OVERFLOW,
    "E_SENSOR_RANGE": PF_E_SENSOR_RANGE,
    "E_SENSOR_ID": PF_E_SENSOR_ID,
}

MPU6050_I2C_ADDR = PF_MPU6050_I2C_ADDR
MPU6050_REG = {
    "SMPLRT_DIV": PF_MPU6050_REG_SMPLRT_DIV,
    "CONFIG": PF_MPU6050_REG_CONFIG,
    "GYRO_CONFIG": PF_MPU6050_REG_GYRO_CONFIG,
    "ACCEL_CONFIG": PF_MPU6050_REG_ACCEL_CONFIG,
    "INT_PIN_CFG": PF_MPU6050_REG_INT_PIN_CFG,
    "INT_ENABLE": PF_MPU6050_REG_INT_ENABLE,
    "INT_STATUS": PF_MPU6050_REG_INT_STATUS,
    "ACCEL_XOUT_H": PF_MPU6050_REG_ACCEL_XOUT_H,
    "USER_CTRL": PF_MPU6050_REG_USER_CTRL,
    "PWR_MGMT_1": PF_MPU6050_REG_PWR_MGMT_1,
    "WHO_AM_I": PF_MPU6050_REG_WHO_AM_I,
}
MPU6050_WHO_AM_I_VALUE = PF_MPU6050_WHO_AM_I_VALUE
MPU6050_USER_CTRL_I2C_MST_EN = PF_MPU6050_USER_CTRL_I2C_MST_EN
MPU6050_INT_PIN_CFG_BYPASS_EN = PF_MPU6050_INT_PIN_CFG_BYPASS_EN
MPU6050_BURST_LEN = PF_MPU6050_BURST_LEN
SAT_ACC_X = PF_MPU6050_SAT_ACC_X
SAT_GYR_X = PF_MPU6050_SAT_GYR_X
HMC5883L_I2C_ADDR = PF_HMC5883L_I2C_ADDR
HMC5883L_REG = {
    "CONFIG_A": PF_HMC5883L_REG_CONFIG_A,
    "CONFIG_B": PF_HMC5883L_REG_CONFIG_B,
    "MODE": PF_HMC5883L_REG_MODE,
    "DATA_X_MSB": PF_HMC5883L_REG_DATA_X_MSB,
    "STATUS": PF_HMC5883L_REG_STATUS,
    "ID_A": PF_HMC5883L_REG_ID_A,
}
HMC5883L_DATA_LEN = PF_HMC5883L_DATA_LEN
HMC5883L_OVERFLOW = PF_HMC5883L_OVERFLOW
HMC5883L_RAW_MIN = PF_HMC5883L_RAW_MIN
HMC5883L_RAW_MAX = PF_HMC5883L_RAW_MAX
QMC5883L_I2C_ADDR = PF_QMC5883L_I2C_ADDR
QMC5883L_REG = {
    "DATA_X_LSB": PF_QMC5883L_REG_DATA_X_LSB,
    "STATUS": PF_QMC5883L_REG_STATUS,
    "TEMP_LSB": PF_QMC5883L_REG_TEMP_LSB,
    "CONTROL_1": PF_QMC5883L_REG_CONTROL_1,
    "CONTROL_2": PF_QMC5883L_REG_CONTROL_2,
    "SET_RESET": PF_QMC5883L_REG_SET_RESET,
    "CHIP_ID": PF_QMC5883L_REG_CHIP_ID,
}
QMC5883L_CHIP_ID_VALUE = PF_QMC5883L_CHIP_ID_VALUE
QMC5883L_DATA_LEN = PF_QMC5883L_DATA_LEN
QMC5883L_STATUS_DRDY = PF_QMC5883L_STATUS_DRDY
QMC5883L_STATUS_OVL = PF_QMC5883L_STATUS_OVL
QMC5883L_STATUS_DOR = PF_QMC5883L_STATUS_DOR
QMC5883L_CONTROL_2_SOFT_RST = PF_QMC5883L_CONTROL_2_SOFT_RST
QMC5883L_SET_RESET_VALUE = PF_QMC5883L_SET_RESET_VALUE

# The data sheets' tables, read from the C header (their only copy).
MPU6050_GYRO_LSB_PER_DPS = tuple(
    float(pf_mpu6050_gyro_lsb_per_dps(<pf_mpu6050_gyro_fs_t>i)) for i in range(4))
MPU6050_ACCEL_LSB_PER_G = tuple(
    float(pf_mpu6050_accel_lsb_per_g(<pf_mpu6050_accel_fs_t>i)) for i in range(4))
HMC5883L_LSB_PER_GAUSS = tuple(
    float(pf_hmc5883l_lsb_per_gauss(<pf_hmc5883l_gain_t>i)) for i in range(8))
HMC5883L_RATES_HZ = tuple(float(pf_hmc5883l_rate_hz(<pf_hmc5883l_rate_t>i)) for i in range(7))
MPU6050_GYRO_DELAY_S = tuple(float(pf_mpu6050_gyro_delay_s(i)) for i in range(7))
MPU6050_ACCEL_DELAY_S = tuple(float(pf_mpu6050_accel_delay_s(i)) for i in range(7))
QMC5883L_LSB_PER_GAUSS = tuple(
    float(pf_qmc5883l_lsb_per_gauss(<pf_qmc5883l_range_t>i)) for i in range(2))
QMC5883L_RATES_HZ = tuple(float(pf_qmc5883l_rate_hz(<pf_qmc5883l_rate_t>i)) for i in range(4))


def mpu6050_scale(int gyro_fs, int accel_fs):
    """(status, gyr_rad_s_per_lsb, acc_m_s2_per_lsb) of pf_mpu6050_scale_init."""
    cdef pf_mpu6050_scale_t s
    cdef pf_status_t st = pf_mpu6050_scale_init(&s, <pf_mpu6050_gyro_fs_t>gyro_fs,
                                                <pf_mpu6050_accel_fs_t>accel_fs)
    return st, s.gyr_rad_s_per_lsb, s.acc_m_s2_per_lsb


def hmc5883l_scale(int gain):
    """(status, mag_ut_per_lsb) of pf_hmc5883l_scale_init."""
    cdef pf_hmc5883l_scale_t s
    cdef pf_status_t st = pf_hmc5883l_scale_init(&s, <pf_hmc5883l_gain_t>gain)
    return st, s.mag_ut_per_lsb


def mpu6050_parse_batch(const uint8_t[:, ::1] buf, int gyro_fs, int accel_fs,
                        int16_t[:, ::1] raw_out, float[:, ::1] acc_out,
                        float[:, ::1] gyr_out, float[::1] temp_out,
                        uint8_t[::1] sat_out, int8_t[::1] status_out):
    """pf_mpu6050_parse over N bursts of 14 bytes; returns the init status."""
    cdef pf_mpu6050_scale_t s
    cdef pf_mpu6050_sample_t smp
    cdef Py_ssize_t i, k
    cdef pf_status_t st0 = pf_mpu6050_scale_init(&s, <pf_mpu6050_gyro_fs_t>gyro_fs,
                                                 <pf_mpu6050_accel_fs_t>accel_fs)
    if st0 != PF_OK:
        return st0
    with nogil:
        for i in range(buf.shape[0]):
            status_out[i] = <int8_t>pf_mpu6050_parse(&buf[i, 0], &s, &smp)
            for k in range(3):
                raw_out[i, k] = smp.raw.acc[k]
                raw_out[i, 4 + k] = smp.raw.gyr[k]
            raw_out[i, 3] = smp.raw.temp
            acc_out[i, 0] = smp.acc_m_s2.x
            acc_out[i, 1] = smp.acc_m_s2.y
            acc_out[i, 2] = smp.acc_m_s2.z
            gyr_out[i, 0] = smp.gyr_rad_s.x
            gyr_out[i, 1] = smp.gyr_rad_s.y
            gyr_out[i, 2] = smp.gyr_rad_s.z
            temp_out[i] = smp.temp_degc
            sat_out[i] = <uint8_t>smp.saturated
    return PF_OK


def hmc5883l_parse_batch(const uint8_t[:, ::1] buf, int gain, int16_t[:, ::1] raw_out,
                         float[:, ::1] mag_out, int8_t[::1] status_out):
    """pf_hmc5883l_parse over N reads of 6 bytes; returns the init status."""
    cdef pf_hmc5883l_scale_t s
    cdef pf_hmc5883l_sample_t smp
    cdef Py_ssize_t i
    cdef pf_status_t st0 = pf_hmc5883l_scale_init(&s, <pf_hmc5883l_gain_t>gain)
    if st0 != PF_OK:
        return st0
    with nogil:
        for i in range(buf.shape[0]):
            status_out[i] = <int8_t>pf_hmc5883l_parse(&buf[i, 0], &s, &smp)
            raw_out[i, 0] = smp.raw[0]
            raw_out[i, 1] = smp.raw[1]
            raw_out[i, 2] = smp.raw[2]
            mag_out[i, 0] = smp.mag_ut.x
            mag_out[i, 1] = smp.mag_ut.y
            mag_out[i, 2] = smp.mag_ut.z
    return PF_OK


def qmc5883l_scale(int rng):
    """(status, mag_ut_per_lsb) of pf_qmc5883l_scale_init."""
    cdef pf_mag_scale_t s
    cdef pf_status_t st = pf_qmc5883l_scale_init(&s, <pf_qmc5883l_range_t>rng)
    return st, s.mag_ut_per_lsb


def qmc5883l_control_1(int rate, int rng, int osr):
    """(status, CONTROL_1 byte) of pf_qmc5883l_control_1."""
    cdef uint8_t c = 0
    cdef pf_status_t st = pf_qmc5883l_control_1(<pf_qmc5883l_rate_t>rate,
                                                <pf_qmc5883l_range_t>rng,
                                                <pf_qmc5883l_osr_t>osr, &c)
    return st, c


def qmc5883l_parse_batch(const uint8_t[:, ::1] buf, const uint8_t[::1] status, int rng,
                         int16_t[:, ::1] raw_out, float[:, ::1] mag_out, int8_t[::1] status_out):
    """pf_qmc5883l_parse over N reads of 6 bytes with their status bytes;
    returns the init status."""
    cdef pf_mag_scale_t s
    cdef pf_mag_sample_t smp
    cdef Py_ssize_t i
    cdef pf_status_t st0 = pf_qmc5883l_scale_init(&s, <pf_qmc5883l_range_t>rng)
    if st0 != PF_OK:
        return st0
    with nogil:
        for i in range(buf.shape[0]):
            status_out[i] = <int8_t>pf_qmc5883l_parse(&buf[i, 0], status[i], &s, &smp)
            raw_out[i, 0] = smp.raw[0]
            raw_out[i, 1] = smp.raw[1]
            raw_out[i, 2] = smp.raw[2]
            mag_out[i, 0] = smp.mag_ut.x
            mag_out[i, 1] = smp.mag_ut.y
            mag_out[i, 2] = smp.mag_ut.z
    return PF_OK


def qmc5883l_check_id(int chip_id):
    return pf_qmc5883l_check_id(<uint8_t>chip_id)


def mpu6050_check_id(int who_am_i):
    return pf_mpu6050_check_id(<uint8_t>who_am_i)


def hmc5883l_check_id(bytes ident):
    cdef const uint8_t[::1] b = ident
    return pf_hmc5883l_check_id(&b[0])
