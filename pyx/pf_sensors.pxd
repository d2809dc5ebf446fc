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
        PF_MPU6050_REG_USER_CTRL
        PF_MPU6050_REG_PWR_MGMT_1
        PF_MPU6050_USER_CTRL_I2C_MST_EN
        PF_MPU6050_INT_PIN_CFG_BYPASS_EN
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
        PF_QMC5883L_I2C_ADDR
        PF_QMC5883L_REG_DATA_X_LSB
        PF_QMC5883L_REG_STATUS
        PF_QMC5883L_REG_TEMP_LSB
        PF_QMC5883L_REG_CONTROL_1
        PF_QMC5883L_REG_CONTROL_2
        PF_QMC5883L_REG_SET_RESET
        PF_QMC5883L_REG_CHIP_ID
        PF_QMC5883L_CHIP_ID_VALUE
        PF_QMC5883L_DATA_LEN
        PF_QMC5883L_STATUS_DRDY
        PF_QMC5883L_STATUS_OVL
        PF_QMC5883L_STATUS_DOR
        PF_QMC5883L_CONTROL_2_SOFT_RST
        PF_QMC5883L_SET_RESET_VALUE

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
    float pf_mpu6050_gyro_lsb_per_dps(pf_mpu6050_gyro_fs_t gyro_fs)
    float pf_mpu6050_accel_lsb_per_g(pf_mpu6050_accel_fs_t accel_fs)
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
    ctypedef struct pf_mag_scale_t:
        float mag_ut_per_lsb
    ctypedef struct pf_mag_sample_t:
        pf_vec3_t mag_ut
        int16_t raw[3]
    ctypedef pf_mag_scale_t pf_hmc5883l_scale_t
    ctypedef pf_mag_sample_t pf_hmc5883l_sample_t
    float pf_hmc5883l_lsb_per_gauss(pf_hmc5883l_gain_t gain)
    float pf_hmc5883l_rate_hz(pf_hmc5883l_rate_t rate)
    float pf_mpu6050_gyro_delay_s(uint32_t dlpf_cfg)
    float pf_mpu6050_accel_delay_s(uint32_t dlpf_cfg)
    pf_status_t pf_hmc5883l_scale_init(pf_hmc5883l_scale_t *s, pf_hmc5883l_gain_t gain)
    pf_status_t pf_hmc5883l_parse(const uint8_t *buf, const pf_hmc5883l_scale_t *s,
                                  pf_hmc5883l_sample_t *out)
    pf_status_t pf_hmc5883l_check_id(const uint8_t *id)

    ctypedef enum pf_qmc5883l_range_t:
        PF_QMC5883L_RANGE_2G
        PF_QMC5883L_RANGE_8G
    ctypedef enum pf_qmc5883l_rate_t:
        PF_QMC5883L_RATE_10HZ
        PF_QMC5883L_RATE_50HZ
        PF_QMC5883L_RATE_100HZ
        PF_QMC5883L_RATE_200HZ
    ctypedef enum pf_qmc5883l_osr_t:
        PF_QMC5883L_OSR_512
        PF_QMC5883L_OSR_256
        PF_QMC5883L_OSR_128
        PF_QMC5883L_OSR_64
    float pf_qmc5883l_lsb_per_gauss(pf_qmc5883l_range_t range)
    float pf_qmc5883l_rate_hz(pf_qmc5883l_rate_t rate)
    pf_status_t pf_qmc5883l_control_1(pf_qmc5883l_rate_t rate, pf_qmc5883l_range_t range,
                                      pf_qmc5883l_osr_t osr, uint8_t *ctrl1)
    pf_status_t pf_qmc5883l_scale_init(pf_mag_scale_t *s, pf_qmc5883l_range_t range)
    pf_status_t pf_qmc5883l_parse(const uint8_t *buf, uint8_t status, const pf_mag_scale_t *s,
                                  pf_mag_sample_t *out)
    pf_status_t pf_qmc5883l_check_id(uint8_t chip_id)
