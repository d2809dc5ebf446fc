/*
 * pf_sensors.c - MPU6050, HMC5883L and QMC5883L register data into SI units.
 *
 * The MPU6050 and HMC5883L send big-endian, the QMC5883L little-endian
 * two's-complement int16. The sign is restored with an integer subtraction
 * rather than a cast of an out-of-range value (implementation-defined in
 * C99), so the result is the same on every compiler.
 */
#include "pf_sensors.h"

/* Degrees to radians and standard gravity, in float. */
#define PF_SENSORS_DEG2RAD 0.017453292519943295f
#define PF_SENSORS_G_M_S2 9.80665f

/* Big-endian two's-complement int16 from two bytes, without an
 * implementation-defined conversion. */
static int16_t be16(const uint8_t *p)
{
    int32_t u = ((int32_t)p[0] << 8) | (int32_t)p[1];
    if (u >= 32768) {
        u -= 65536;
    }
    return (int16_t)u;
}

/* Little-endian two's-complement int16. */
static int16_t le16(const uint8_t *p)
{
    const uint8_t b[2] = {p[1], p[0]};
    return be16(b);
}

static int is_rail(int16_t v)
{
    return v == INT16_MIN || v == INT16_MAX;
}

pf_status_t pf_mpu6050_scale_init(pf_mpu6050_scale_t *s, pf_mpu6050_gyro_fs_t gyro_fs,
                                  pf_mpu6050_accel_fs_t accel_fs)
{
    unsigned g = (unsigned)gyro_fs;
    unsigned a = (unsigned)accel_fs;
    pf_status_t st = PF_OK;
    PF_ASSERT(s != NULL);
    if (g > 3u || a > 3u) {
        g = 0u;
        a = 0u;
        st = PF_E_SENSOR_PARAM;
    }
    s->gyr_rad_s_per_lsb = PF_SENSORS_DEG2RAD / pf_mpu6050_gyro_lsb_per_dps((pf_mpu6050_gyro_fs_t)g);
    s->acc_m_s2_per_lsb = PF_SENSORS_G_M_S2 / pf_mpu6050_accel_lsb_per_g((pf_mpu6050_accel_fs_t)a);
    return st;
}

void pf_mpu6050_parse_raw(const uint8_t buf[14], pf_mpu6050_raw_t *raw)
{
    PF_ASSERT(buf != NULL && raw != NULL);
    raw->acc[0] = be16(buf + 0);
    raw->acc[1] = be16(buf + 2);
    raw->acc[2] = be16(buf + 4);
    raw->temp = be16(buf + 6);
    raw->gyr[0] = be16(buf + 8);
    raw->gyr[1] = be16(buf + 10);
    raw->gyr[2] = be16(buf + 12);
}

pf_status_t pf_mpu6050_parse(const uint8_t buf[14], const pf_mpu6050_scale_t *s,
                             pf_mpu6050_sample_t *out)
{
    uint32_t sat = 0u;
    unsigned i;
    float ka, kg;
    PF_ASSERT(buf != NULL && s != NULL && out != NULL);
    pf_mpu6050_parse_raw(buf, &out->raw);
    for (i = 0u; i < 3u; ++i) {
        if (is_rail(out->raw.acc[i])) {
            sat |= 1u << i;
        }
        if (is_rail(out->raw.gyr[i])) {
            sat |= 8u << i;
        }
    }
    ka = s->acc_m_s2_per_lsb;
    kg = s->gyr_rad_s_per_lsb;
    /* int16 -> float is exact, so each axis is one correctly rounded multiply. */
    out->acc_m_s2 = pf_vec3((float)out->raw.acc[0] * ka, (float)out->raw.acc[1] * ka,
                            (float)out->raw.acc[2] * ka);
    out->gyr_rad_s = pf_vec3((float)out->raw.gyr[0] * kg, (float)out->raw.gyr[1] * kg,
                             (float)out->raw.gyr[2] * kg);
    /* Register map rev 4.2, TEMP_OUT: T = raw / 340 + 36.53 deg C. */
    out->temp_degc = (float)out->raw.temp / 340.0f + 36.53f;
    out->saturated = sat;
    return sat != 0u ? PF_E_SENSOR_SATURATED : PF_OK;
}

pf_status_t pf_mpu6050_check_id(uint8_t who_am_i)
{
    /* Bits 6:1 hold the address; bit 0 and 7 read 0 on the MPU6050. */
    return who_am_i == PF_MPU6050_WHO_AM_I_VALUE ? PF_OK : PF_E_SENSOR_ID;
}

pf_status_t pf_hmc5883l_scale_init(pf_hmc5883l_scale_t *s, pf_hmc5883l_gain_t gain)
{
    unsigned g = (unsigned)gain;
    pf_status_t st = PF_OK;
    PF_ASSERT(s != NULL);
    if (g > 7u) {
        g = 1u;
        st = PF_E_SENSOR_PARAM;
    }
    s->mag_ut_per_lsb = 100.0f / pf_hmc5883l_lsb_per_gauss((pf_hmc5883l_gain_t)g);
    return st;
}

pf_status_t pf_hmc5883l_parse(const uint8_t buf[6], const pf_hmc5883l_scale_t *s,
                              pf_hmc5883l_sample_t *out)
{
    pf_status_t st = PF_OK;
    unsigned i;
    float k;
    PF_ASSERT(buf != NULL && s != NULL && out != NULL);
    /* The chip sends X, Z, Y: reorder to body X, Y, Z here, once. */
    out->raw[0] = be16(buf + 0);
    out->raw[2] = be16(buf + 2);
    out->raw[1] = be16(buf + 4);
    for (i = 0u; i < 3u; ++i) {
        int16_t v = out->raw[i];
        if (v == PF_HMC5883L_OVERFLOW) {
            st = PF_E_MAG_OVERFLOW; /* overflow wins over a range error */
        } else if ((v < PF_HMC5883L_RAW_MIN || v > PF_HMC5883L_RAW_MAX) && st == PF_OK) {
            st = PF_E_SENSOR_RANGE;
        }
    }
    if (st != PF_OK) {
        out->mag_ut = pf_vec3(NAN, NAN, NAN);
        return st;
    }
    k = s->mag_ut_per_lsb;
    out->mag_ut = pf_vec3((float)out->raw[0] * k, (float)out->raw[1] * k, (float)out->raw[2] * k);
    return PF_OK;
}

pf_status_t pf_hmc5883l_check_id(const uint8_t id[3])
{
    PF_ASSERT(id != NULL);
    return (id[0] == (uint8_t)'H' && id[1] == (uint8_t)'4' && id[2] == (uint8_t)'3')
               ? PF_OK
               : PF_E_SENSOR_ID;
}

pf_status_t pf_qmc5883l_control_1(pf_qmc5883l_rate_t rate, pf_qmc5883l_range_t range,
                                  pf_qmc5883l_osr_t osr, uint8_t *ctrl1)
{
    unsigned r = (unsigned)rate;
    unsigned g = (unsigned)range;
    unsigned o = (unsigned)osr;
    pf_status_t st = PF_OK;
    PF_ASSERT(ctrl1 != NULL);
    if (r > 3u || g > 1u || o > 3u) {
        r = 0u;
        g = 0u;
        o = 0u;
        st = PF_E_SENSOR_PARAM;
    }
    /* MODE 01: continuous measurement */
    *ctrl1 = (uint8_t)((o << 6) | (g << 4) | (r << 2) | 1u);
    return st;
}

pf_status_t pf_qmc5883l_scale_init(pf_mag_scale_t *s, pf_qmc5883l_range_t range)
{
    unsigned r = (unsigned)range;
    pf_status_t st = PF_OK;
    PF_ASSERT(s != NULL);
    if (r > 1u) {
        r = 0u;
        st = PF_E_SENSOR_PARAM;
    }
    s->mag_ut_per_lsb = 100.0f / pf_qmc5883l_lsb_per_gauss((pf_qmc5883l_range_t)r);
    return st;
}

pf_status_t pf_qmc5883l_parse(const uint8_t buf[6], uint8_t status, const pf_mag_scale_t *s,
                              pf_mag_sample_t *out)
{
    float k;
    PF_ASSERT(buf != NULL && s != NULL && out != NULL);
    out->raw[0] = le16(buf + 0);
    out->raw[1] = le16(buf + 2);
    out->raw[2] = le16(buf + 4);
    if ((status & PF_QMC5883L_STATUS_OVL) != 0u || is_rail(out->raw[0]) ||
        is_rail(out->raw[1]) || is_rail(out->raw[2])) {
        out->mag_ut = pf_vec3(NAN, NAN, NAN);
        return PF_E_MAG_OVERFLOW;
    }
    k = s->mag_ut_per_lsb;
    out->mag_ut = pf_vec3((float)out->raw[0] * k, (float)out->raw[1] * k, (float)out->raw[2] * k);
    return PF_OK;
}

pf_status_t pf_qmc5883l_check_id(uint8_t chip_id)
{
    return chip_id == PF_QMC5883L_CHIP_ID_VALUE ? PF_OK : PF_E_SENSOR_ID;
}
