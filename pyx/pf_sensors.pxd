# Mirrors csrc/pf_sensors.h.
from libc.stdint cimport uint8_t, int16_t, uint32_t
from pf_math cimport pf_vec3_t, pf_status_t

cdef extern from "pf_sensors.h" nogil:
    enum:
        PF_MPU6050_I2C_ADDR
        PF_MPU6050_REG_SMPLRT_DIV
        PF_MPU6050_REG_CONFIG
        PF_MPU6050_REG_GYRO_CONFIG
        PF_MPU6050_REG_ACCEL_CONFIG
        PF_MPU6050_REG_INT_PIN_CFG
        PF_MPU6050_REG_INT_ENABLE
        PF_MPU6050_REG_INT_STATUS
        PF_MPU6050_REG_ACCEL_XOUT_H
        PF_MPU6050_REG_PWR_MGMT_1
        PF_MPU6050_REG_WHO_AM_I
        PF_MPU6050_WHO_AM_I_VALUE
        PF_MPU6050_BURST_LEN
        PF_MPU6050_SAT_ACC_X
        PF_MPU6050_SAT_ACC_Y
        PF_MPU6050_SAT_ACC_Z
        PF_MPU6050_SAT_GYR_X
        PF_MPU6050_SAT_GYR_Y
        PF_MPU6050_SAT_GYR_Z
        PF_HMC5883L_I2C_ADDR
        PF_HMC5883L_REG_CONFIG_A
        PF_HMC5883L_REG_CONFIG_B
        PF_HMC5883L_REG_MODE
        PF_HMC5883L_REG_DATA_X_MSB
        PF_HMC5883L_REG_STATUS
        PF_HMC5883L_REG_ID_A
        PF_HMC5883L_DATA_LEN
        PF_HMC5883L_OVERFLOW
        PF_HMC5883L_RAW_MIN
        PF_HMC5883L_RAW_MAX

    ctypedef enum pf_mpu6050_gyro_fs_t:
        PF_MPU6050_GYRO_FS_250
        PF_MPU6050_GYRO_FS_500
        PF_MPU6050_GYRO_FS_1000
        PF_MPU6050_GYRO_FS_2000
    ctypedef enum pf_mpu6050_accel_fs_t:
        PF_MPU6050_ACCEL_FS_2G
        PF_MPU6050_ACCEL_FS_4G
        PF_MPU6050_ACCEL_FS_8G
        PF_MPU6050_ACCEL_FS_16G
    ctypedef struct pf_mpu6050_scale_t:
        float gyr_rad_s_per_lsb
        float acc_m_s2_per_lsb
    ctypedef struct pf_mpu6050_raw_t:
        int16_t acc[3]
        int16_t temp
        int16_t gyr[3]
    ctypedef struct pf_mpu6050_sample_t:
        pf_vec3_t acc_m_s2
        pf_vec3_t gyr_rad_s
        float temp_degc
        pf_mpu6050_raw_t raw
        uint32_t saturated
    pf_status_t pf_mpu6050_scale_init(pf_mpu6050_scale_t *s, pf_mpu6050_gyro_fs_t gyro_fs,
                                      pf_mpu6050_accel_fs_t accel_fs)
    void pf_mpu6050_parse_raw(const uint8_t *buf, pf_mpu6050_raw_t *raw)
    pf_status_t pf_mpu6050_parse(const uint8_t *buf, const pf_mpu6050_scale_t *s,
                                 pf_mpu6050_sample_t *out)
    pf_status_t pf_mpu6050_check_id(uint8_t who_am_i)

    ctypedef enum pf_hmc5883l_rate_t:
        PF_HMC5883L_RATE_0_75HZ
        PF_HMC5883L_RATE_1_5HZ
        PF_HMC5883L_RATE_3HZ
        PF_HMC5883L_RATE_7_5HZ
        PF_HMC5883L_RATE_15HZ
        PF_HMC5883L_RATE_30HZ
        PF_HMC5883L_RATE_75HZ
    ctypedef enum pf_hmc5883l_gain_t:
        PF_HMC5883L_GAIN_1370
        PF_HMC5883L_GAIN_1090
        PF_HMC5883L_GAIN_820
        PF_HMC5883L_GAIN_660
        PF_HMC5883L_GAIN_440
        PF_HMC5883L_GAIN_390
        PF_HMC5883L_GAIN_330
        PF_HMC5883L_GAIN_230
    ctypedef struct pf_hmc5883l_scale_t:
        float mag_ut_per_lsb
    ctypedef struct pf_hmc5883l_sample_t:
        pf_vec3_t mag_ut
        int16_t raw[3]
    pf_status_t pf_hmc5883l_scale_init(pf_hmc5883l_scale_t *s, pf_hmc5883l_gain_t gain)
    pf_status_t pf_hmc5883l_parse(const uint8_t *buf, const pf_hmc5883l_scale_t *s,
                                  pf_hmc5883l_sample_t *out)
    pf_status_t pf_hmc5883l_check_id(const uint8_t *id)
