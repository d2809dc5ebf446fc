/*
 * pf_sensors.h - raw register data of the MPU6050 (gyro + accelerometer)
 * and of the HMC5883L or QMC5883L (magnetometer) into SI units; the data
 * sheets' sensitivity and rate tables (the only copy: Python reads them
 * through the extension).
 *
 * The parsers take the bytes exactly as an I2C burst read returns them, so
 * the same code runs on the device and in the Python tests (the simulator
 * emits the same bytes). They touch no bus: reading the bytes is the
 * firmware's job (see examples/stm32f103/).
 *
 * Units: gyro rad/s, accelerometer m/s^2 (standard gravity 9.80665 m/s^2),
 * magnetometer uT (1 gauss = 100 uT), temperature deg C. Axes are the
 * sensors' own (as printed on the package); the magnetometer is returned
 * in X, Y, Z order (the HMC5883L sends X, Z, Y big-endian, the QMC5883L
 * X, Y, Z little-endian). Both magnetometers fill the same pf_mag_sample_t.
 *
 * Usage (firmware):
 *     pf_mpu6050_scale_t imu_scale;
 *     pf_hmc5883l_scale_t mag_scale;
 *     pf_mpu6050_scale_init(&imu_scale, PF_MPU6050_GYRO_FS_500, PF_MPU6050_ACCEL_FS_8G);
 *     pf_hmc5883l_scale_init(&mag_scale, PF_HMC5883L_GAIN_1090);
 *     read 14 bytes from PF_MPU6050_REG_ACCEL_XOUT_H into buf, then
 *     st = pf_mpu6050_parse(buf, &imu_scale, &imu);   (PF_OK or saturated)
 *     when the HMC5883L has a new sample: read 6 bytes from
 *     PF_HMC5883L_REG_DATA_X_MSB into mbuf, then
 *     if (pf_hmc5883l_parse(mbuf, &mag_scale, &mag) == PF_OK)
 *         pf_fusion_update(&filt, imu.gyr_rad_s, imu.acc_m_s2, mag.mag_ut);
 *     else
 *         pf_fusion_update_imu(&filt, imu.gyr_rad_s, imu.acc_m_s2);
 */
#ifndef PF_SENSORS_H
#define PF_SENSORS_H

#include <stdint.h>

#include "pf_config.h"
#include "pf_math.h"
#include "pf_status.h"

#ifdef __cplusplus
extern "C" {
#endif

/* ---- MPU6050 registers (register map rev 4.2) ------------------------- */

#define PF_MPU6050_I2C_ADDR 0x68u      /* 7-bit address with AD0 low (0x69 high) */
#define PF_MPU6050_REG_SMPLRT_DIV 0x19u
#define PF_MPU6050_REG_CONFIG 0x1Au    /* bits 2:0 DLPF_CFG */
#define PF_MPU6050_REG_GYRO_CONFIG 0x1Bu  /* bits 4:3 FS_SEL */
#define PF_MPU6050_REG_ACCEL_CONFIG 0x1Cu /* bits 4:3 AFS_SEL */
#define PF_MPU6050_REG_INT_PIN_CFG 0x37u
#define PF_MPU6050_REG_INT_ENABLE 0x38u
#define PF_MPU6050_REG_INT_STATUS 0x3Au
#define PF_MPU6050_REG_ACCEL_XOUT_H 0x3Bu /* start of the 14-byte burst */
#define PF_MPU6050_REG_USER_CTRL 0x6Au    /* bit 5 I2C_MST_EN */
#define PF_MPU6050_REG_PWR_MGMT_1 0x6Bu   /* resets to 0x40 (SLEEP) */
/* Auxiliary-bus bypass: with the MPU6050's own I2C master off (USER_CTRL
 * I2C_MST_EN = 0) and INT_PIN_CFG I2C_BYPASS_EN = 1, the auxiliary pins
 * XDA / XCL are connected to the main bus, so a magnetometer wired to them
 * (GY-86, GY-87) answers the host directly at its own address. */
#define PF_MPU6050_USER_CTRL_I2C_MST_EN 0x20u
#define PF_MPU6050_INT_PIN_CFG_BYPASS_EN 0x02u
#define PF_MPU6050_REG_WHO_AM_I 0x75u
#define PF_MPU6050_WHO_AM_I_VALUE 0x68u
#define PF_MPU6050_BURST_LEN 14u

/* Gyro full scale, the FS_SEL value of GYRO_CONFIG bits 4:3. */
typedef enum {
    PF_MPU6050_GYRO_FS_250 = 0,  /* +-250 deg/s, 131 LSB/(deg/s) */
    PF_MPU6050_GYRO_FS_500 = 1,  /* +-500 deg/s, 65.5 LSB/(deg/s) */
    PF_MPU6050_GYRO_FS_1000 = 2, /* +-1000 deg/s, 32.8 LSB/(deg/s) */
    PF_MPU6050_GYRO_FS_2000 = 3  /* +-2000 deg/s, 16.4 LSB/(deg/s) */
} pf_mpu6050_gyro_fs_t;

/* Accelerometer full scale, the AFS_SEL value of ACCEL_CONFIG bits 4:3. */
typedef enum {
    PF_MPU6050_ACCEL_FS_2G = 0,  /* +-2 g, 16384 LSB/g */
    PF_MPU6050_ACCEL_FS_4G = 1,  /* +-4 g, 8192 LSB/g */
    PF_MPU6050_ACCEL_FS_8G = 2,  /* +-8 g, 4096 LSB/g */
    PF_MPU6050_ACCEL_FS_16G = 3  /* +-16 g, 2048 LSB/g */
} pf_mpu6050_accel_fs_t;

/* Saturation flags of pf_mpu6050_sample_t.saturated: bit i for accelerometer
 * axis i (x, y, z), bit 3 + i for gyro axis i. */
#define PF_MPU6050_SAT_ACC_X 0x01u
#define PF_MPU6050_SAT_ACC_Y 0x02u
#define PF_MPU6050_SAT_ACC_Z 0x04u
#define PF_MPU6050_SAT_GYR_X 0x08u
#define PF_MPU6050_SAT_GYR_Y 0x10u
#define PF_MPU6050_SAT_GYR_Z 0x20u

/* Coefficients derived once from the full-scale settings. */
typedef struct {
    float gyr_rad_s_per_lsb; /* (pi / 180) / sensitivity */
    float acc_m_s2_per_lsb;  /* 9.80665 / sensitivity */
} pf_mpu6050_scale_t;

/* The 14-byte burst as signed counts, in the order the chip sends them. */
typedef struct {
    int16_t acc[3];  /* AX, AY, AZ */
    int16_t temp;    /* TEMP_OUT */
    int16_t gyr[3];  /* GX, GY, GZ */
} pf_mpu6050_raw_t;

/* One parsed sample. */
typedef struct {
    pf_vec3_t acc_m_s2;  /* specific force, +1 g along up at rest */
    pf_vec3_t gyr_rad_s; /* angular rate, body frame */
    float temp_degc;     /* die temperature: raw / 340 + 36.53 */
    pf_mpu6050_raw_t raw;
    uint32_t saturated;  /* PF_MPU6050_SAT_* flags */
} pf_mpu6050_sample_t;

/* Data-sheet sensitivity of a full-scale setting, LSB per deg/s; 0 outside
 * 0..3. The tables here are the only copy (header-inline, so a module that
 * needs one, pf_calib.c, does not link pf_sensors.c for it). */
PF_INLINE float pf_mpu6050_gyro_lsb_per_dps(pf_mpu6050_gyro_fs_t gyro_fs)
{
    static const float k[4] = {131.0f, 65.5f, 32.8f, 16.4f};
    return (unsigned)gyro_fs < 4u ? k[(unsigned)gyro_fs] : 0.0f;
}

/* Data-sheet sensitivity of a full-scale setting, LSB per g; 0 outside 0..3. */
PF_INLINE float pf_mpu6050_accel_lsb_per_g(pf_mpu6050_accel_fs_t accel_fs)
{
    static const float k[4] = {16384.0f, 8192.0f, 4096.0f, 2048.0f};
    return (unsigned)accel_fs < 4u ? k[(unsigned)accel_fs] : 0.0f;
}

/* Group delay in s of the digital low-pass filter for CONFIG DLPF_CFG
 * 0..6 (data sheet, register 26): how long the gyro's and the
 * accelerometer's samples lag the motion; 0 outside 0..6 (7 is reserved).
 * The robust mode's sensor_delay_s (pf_robust.h) takes the gyro's. */
PF_INLINE float pf_mpu6050_gyro_delay_s(uint32_t dlpf_cfg)
{
    static const float k[7] = {0.00098f, 0.0019f, 0.0028f, 0.0048f, 0.0083f, 0.0134f, 0.0186f};
    return dlpf_cfg < 7u ? k[dlpf_cfg] : 0.0f;
}

PF_INLINE float pf_mpu6050_accel_delay_s(uint32_t dlpf_cfg)
{
    static const float k[7] = {0.0f, 0.002f, 0.003f, 0.0049f, 0.0085f, 0.0138f, 0.019f};
    return dlpf_cfg < 7u ? k[dlpf_cfg] : 0.0f;
}

/* Sets the coefficients for the given full-scale settings. Returns PF_OK, or
 * PF_E_SENSOR_PARAM for a setting outside 0..3 (s then holds the +-250 deg/s
 * and +-2 g coefficients, so it never holds garbage). */
pf_status_t pf_mpu6050_scale_init(pf_mpu6050_scale_t *s, pf_mpu6050_gyro_fs_t gyro_fs,
                                  pf_mpu6050_accel_fs_t accel_fs);

/* Splits the 14-byte burst (big-endian int16 AX AY AZ TEMP GX GY GZ) into
 * counts. Never fails. */
void pf_mpu6050_parse_raw(const uint8_t buf[14], pf_mpu6050_raw_t *raw);

/* Parses the burst into *out (every field written). Returns PF_OK, or
 * PF_E_SENSOR_SATURATED when any axis reads -32768 or +32767: the sample is
 * still converted (the true value lies at or beyond the printed one) and
 * out->saturated says which axes. */
pf_status_t pf_mpu6050_parse(const uint8_t buf[14], const pf_mpu6050_scale_t *s,
                             pf_mpu6050_sample_t *out);

/* PF_OK when the WHO_AM_I register reads 0x68, else PF_E_SENSOR_ID. */
pf_status_t pf_mpu6050_check_id(uint8_t who_am_i);

/* ---- HMC5883L registers (data sheet) ---------------------------------- */

#define PF_HMC5883L_I2C_ADDR 0x1Eu
#define PF_HMC5883L_REG_CONFIG_A 0x00u   /* bits 6:5 averaging, 4:2 rate, 1:0 bias */
#define PF_HMC5883L_REG_CONFIG_B 0x01u   /* bits 7:5 gain */
#define PF_HMC5883L_REG_MODE 0x02u       /* 0 continuous, 1 single, 2/3 idle */
#define PF_HMC5883L_REG_DATA_X_MSB 0x03u /* X, Z, Y, each MSB first */
#define PF_HMC5883L_REG_STATUS 0x09u     /* bit 0 RDY */
#define PF_HMC5883L_REG_ID_A 0x0Au       /* 'H', '4', '3' */
#define PF_HMC5883L_DATA_LEN 6u
#define PF_HMC5883L_OVERFLOW (-4096)    /* an axis reading this overflowed */
#define PF_HMC5883L_RAW_MIN (-2048)
#define PF_HMC5883L_RAW_MAX 2047

/* Data output rates of config register A bits 4:2 (continuous mode). */
typedef enum {
    PF_HMC5883L_RATE_0_75HZ = 0,
    PF_HMC5883L_RATE_1_5HZ = 1,
    PF_HMC5883L_RATE_3HZ = 2,
    PF_HMC5883L_RATE_7_5HZ = 3,
    PF_HMC5883L_RATE_15HZ = 4, /* default */
    PF_HMC5883L_RATE_30HZ = 5,
    PF_HMC5883L_RATE_75HZ = 6
} pf_hmc5883l_rate_t;

/* Gain, the value of config register B bits 7:5. */
typedef enum {
    PF_HMC5883L_GAIN_1370 = 0, /* +-0.88 Ga, 1370 LSB/Ga */
    PF_HMC5883L_GAIN_1090 = 1, /* +-1.3 Ga, 1090 LSB/Ga (default) */
    PF_HMC5883L_GAIN_820 = 2,  /* +-1.9 Ga */
    PF_HMC5883L_GAIN_660 = 3,  /* +-2.5 Ga */
    PF_HMC5883L_GAIN_440 = 4,  /* +-4.0 Ga */
    PF_HMC5883L_GAIN_390 = 5,  /* +-4.7 Ga */
    PF_HMC5883L_GAIN_330 = 6,  /* +-5.6 Ga */
    PF_HMC5883L_GAIN_230 = 7   /* +-8.1 Ga */
} pf_hmc5883l_gain_t;

/* The coefficient of either magnetometer's range setting. */
typedef struct {
    float mag_ut_per_lsb; /* 100 / (LSB per gauss) */
} pf_mag_scale_t;

/* One parsed sample of either magnetometer. */
typedef struct {
    pf_vec3_t mag_ut; /* body X, Y, Z; NaN on every axis when the sample is unusable */
    int16_t raw[3];   /* counts in X, Y, Z order (not the HMC5883L's X, Z, Y) */
} pf_mag_sample_t;

typedef pf_mag_scale_t pf_hmc5883l_scale_t;
typedef pf_mag_sample_t pf_hmc5883l_sample_t;

/* Data-sheet sensitivity of a gain setting, LSB per gauss; 0 outside 0..7. */
PF_INLINE float pf_hmc5883l_lsb_per_gauss(pf_hmc5883l_gain_t gain)
{
    static const float k[8] = {1370.0f, 1090.0f, 820.0f, 660.0f, 440.0f, 390.0f, 330.0f, 230.0f};
    return (unsigned)gain < 8u ? k[(unsigned)gain] : 0.0f;
}

/* Output rate of config register A bits 4:2 in Hz; 0 outside 0..6. */
PF_INLINE float pf_hmc5883l_rate_hz(pf_hmc5883l_rate_t rate)
{
    static const float k[7] = {0.75f, 1.5f, 3.0f, 7.5f, 15.0f, 30.0f, 75.0f};
    return (unsigned)rate < 7u ? k[(unsigned)rate] : 0.0f;
}

/* Sets the coefficient for a gain setting. Returns PF_OK, or
 * PF_E_SENSOR_PARAM for a gain outside 0..7 (s then holds the default
 * 1090 LSB/Ga coefficient). */
pf_status_t pf_hmc5883l_scale_init(pf_hmc5883l_scale_t *s, pf_hmc5883l_gain_t gain);

/* Parses the 6 data bytes (X, Z, Y, each big-endian int16) into body X, Y, Z
 * (every field written). Returns
 *   PF_OK                  all three axes in -2048..2047;
 *   PF_E_MAG_OVERFLOW      an axis reads -4096 (ADC overflow): the whole sample
 *                          is unusable and mag_ut is NaN, so a filter step
 *                          given it falls back to the accelerometer
 *                          (pf_fusion_update returns PF_E_MAG); prefer calling
 *                          pf_fusion_update_imu for that step;
 *   PF_E_SENSOR_RANGE      an axis lies outside the output range and is not
 *                          -4096 (a bus error, or not an HMC5883L): mag_ut NaN.
 * raw always holds the counts read. */
pf_status_t pf_hmc5883l_parse(const uint8_t buf[6], const pf_hmc5883l_scale_t *s,
                              pf_hmc5883l_sample_t *out);

/* PF_OK when identification registers A, B, C read 'H', '4', '3', else
 * PF_E_SENSOR_ID. */
pf_status_t pf_hmc5883l_check_id(const uint8_t id[3]);

/* ---- QMC5883L registers (QST data sheet) ------------------------------- */

/* The magnetometer on most GY-271 / GY-273 / GY-87 boards sold as
 * "HMC5883L" today: another address, register map, byte order and range. */
#define PF_QMC5883L_I2C_ADDR 0x0Du
#define PF_QMC5883L_REG_DATA_X_LSB 0x00u /* X, Y, Z, each LSB first */
#define PF_QMC5883L_REG_STATUS 0x06u     /* DRDY, OVL, DOR */
#define PF_QMC5883L_REG_TEMP_LSB 0x07u   /* relative temperature, 100 LSB per deg C */
#define PF_QMC5883L_REG_CONTROL_1 0x09u  /* OSR 7:6, RNG 5:4, ODR 3:2, MODE 1:0 */
#define PF_QMC5883L_REG_CONTROL_2 0x0Au  /* SOFT_RST 7, ROL_PNT 6, INT_ENB 0 */
#define PF_QMC5883L_REG_SET_RESET 0x0Bu  /* SET/RESET period; the data sheet asks for 0x01 */
#define PF_QMC5883L_REG_CHIP_ID 0x0Du
#define PF_QMC5883L_CHIP_ID_VALUE 0xFFu
#define PF_QMC5883L_DATA_LEN 6u
#define PF_QMC5883L_STATUS_DRDY 0x01u    /* new data; cleared by reading a data register */
#define PF_QMC5883L_STATUS_OVL 0x02u     /* an axis beyond the range: outputs clip at the rails */
#define PF_QMC5883L_STATUS_DOR 0x04u     /* a sample was overwritten before it was read */
#define PF_QMC5883L_CONTROL_2_SOFT_RST 0x80u
#define PF_QMC5883L_SET_RESET_VALUE 0x01u

/* Field range, CONTROL_1 bits 5:4. */
typedef enum {
    PF_QMC5883L_RANGE_2G = 0, /* +-2 G, 12000 LSB/G */
    PF_QMC5883L_RANGE_8G = 1  /* +-8 G, 3000 LSB/G */
} pf_qmc5883l_range_t;

/* Output data rate, CONTROL_1 bits 3:2 (continuous mode). */
typedef enum {
    PF_QMC5883L_RATE_10HZ = 0,
    PF_QMC5883L_RATE_50HZ = 1,
    PF_QMC5883L_RATE_100HZ = 2,
    PF_QMC5883L_RATE_200HZ = 3
} pf_qmc5883l_rate_t;

/* Over-sampling ratio, CONTROL_1 bits 7:6: more samples per output, less
 * noise, more current. */
typedef enum {
    PF_QMC5883L_OSR_512 = 0,
    PF_QMC5883L_OSR_256 = 1,
    PF_QMC5883L_OSR_128 = 2,
    PF_QMC5883L_OSR_64 = 3
} pf_qmc5883l_osr_t;

/* Data-sheet sensitivity of a range setting, LSB per gauss; 0 outside 0..1. */
PF_INLINE float pf_qmc5883l_lsb_per_gauss(pf_qmc5883l_range_t range)
{
    static const float k[2] = {12000.0f, 3000.0f};
    return (unsigned)range < 2u ? k[(unsigned)range] : 0.0f;
}

/* Output rate of a rate setting in Hz; 0 outside 0..3. */
PF_INLINE float pf_qmc5883l_rate_hz(pf_qmc5883l_rate_t rate)
{
    static const float k[4] = {10.0f, 50.0f, 100.0f, 200.0f};
    return (unsigned)rate < 4u ? k[(unsigned)rate] : 0.0f;
}

/* The CONTROL_1 value for continuous measurement with these settings.
 * Returns PF_OK, or PF_E_SENSOR_PARAM for a setting out of range (*ctrl1
 * then holds 2 G, 10 Hz, OSR 512). */
pf_status_t pf_qmc5883l_control_1(pf_qmc5883l_rate_t rate, pf_qmc5883l_range_t range,
                                  pf_qmc5883l_osr_t osr, uint8_t *ctrl1);

/* Sets the coefficient for a range setting. Returns PF_OK, or
 * PF_E_SENSOR_PARAM for a range outside 0..1 (s then holds the 2 G one). */
pf_status_t pf_qmc5883l_scale_init(pf_mag_scale_t *s, pf_qmc5883l_range_t range);

/* Parses the 6 data bytes (X, Y, Z, each little-endian int16) with the
 * status register read before them (every field of *out written). Returns
 *   PF_OK              a sample within the range;
 *   PF_E_MAG_OVERFLOW  OVL set in status, or an axis at -32768 / +32767
 *                      (the chip clips an overflowing axis there): the
 *                      sample is unusable and mag_ut is NaN.
 * Data readiness (DRDY) is the caller's: parse only a new sample. raw
 * always holds the counts read. */
pf_status_t pf_qmc5883l_parse(const uint8_t buf[6], uint8_t status, const pf_mag_scale_t *s,
                              pf_mag_sample_t *out);

/* PF_OK when the chip ID register reads 0xFF, else PF_E_SENSOR_ID. */
pf_status_t pf_qmc5883l_check_id(uint8_t chip_id);

#ifdef __cplusplus
}
#endif

#endif /* PF_SENSORS_H */
