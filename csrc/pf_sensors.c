/*
 * pf_sensors.c - MPU6050 and HMC5883L register data into SI units.
 *
 * Both chips send big-endian two's-complement int16. The sign is restored
 * with an integer subtraction rather than a cast of an out-of-range value
 * (implementation-defined in C99), so the result is the same on every
 * compiler.
 */
#include "pf_sensors.h"

/* Degrees to radians and standard gravity, in float. */
#define PF_SENSORS_DEG2RAD 0.017453292519943295f
#define PF_SENSORS_G_M_S2 9.80665f

/* Data sheet sensitivities, LSB per deg/s and LSB per g, indexed by FS_SEL /
 * AFS_SEL. The per-LSB coefficients are single float divisions, so they are
 * correctly rounded and identical on the host and the target. */
static const float k_gyro_lsb_per_dps[4] = {131.0f, 65.5f, 32.8f, 16.4f};
static const float k_accel_lsb_per_g[4] = {16384.0f, 8192.0f, 4096.0f, 2048.0f};
/* HMC5883L LSB per gauss, indexed by config register B bits 7:5. */
static const float k_mag_lsb_per_gauss[8] = {1370.0f, 1090.0f, 820.0f, 660.0f,
                                             440.0f,  390.0f,  330.0f, 230.0f};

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
    s->gyr_rad_s_per_lsb = PF_SENSORS_DEG2RAD / k_gyro_lsb_per_dps[g];
    s->acc_m_s2_per_lsb = PF_SENSORS_G_M_S2 / k_accel_lsb_per_g[a];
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
    s->mag_ut_per_lsb = 100.0f / k_mag_lsb_per_gauss[g];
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
