/*
 * main.c - a flashable STM32F103 application running the pyfusion attitude
 * solver on an MPU6050 + HMC5883L, register-level (no vendor HAL).
 *
 * Wiring: both chips on I2C1, PB6 = SCL, PB7 = SDA (4.7 kOhm pull-ups to
 * 3.3 V), MPU6050 AD0 low (address 0x68). An 8 MHz crystal on HSE gives a
 * 72 MHz system clock; without it the example runs from the 8 MHz HSI.
 *
 * Every 1 / PF_EXAMPLE_RATE_HZ s, TIM2's update interrupt
 *   1. reads the MPU6050's 14-byte burst and parses it (pf_mpu6050_parse),
 *   2. polls the HMC5883L's RDY bit and, when a new sample is there, reads
 *      and parses its 6 data bytes (pf_hmc5883l_parse; -4096 = overflow),
 *   3. applies the calibration of pf_calib_constants.h,
 *   4. runs one filter step: pf_fusion_update with a new magnetometer
 *      sample, else pf_fusion_update_imu (the magnetometer runs at 75 Hz,
 *      the filter at the IMU rate),
 *   5. publishes the attitude in g_attitude (read it with a debugger, e.g.
 *      `p g_attitude` in gdb, or send it from the main loop as telemetry).
 * The main loop sleeps (WFI) between interrupts.
 */
#include <stdint.h>

#include "pf.h"
#include "pf_calib.h"
#include "stm32f103.h"

#ifndef PF_EXAMPLE_CALIB_HEADER
#define PF_EXAMPLE_CALIB_HEADER "pf_calib_constants.h"
#endif
#include PF_EXAMPLE_CALIB_HEADER

/* ---- configuration (each overridable with -D) ---------------------------- */
#ifndef PF_EXAMPLE_RATE_HZ
#define PF_EXAMPLE_RATE_HZ 200u  /* filter = IMU read rate; 100..1000, divides 1000 */
#endif
#ifndef PF_EXAMPLE_ALPHA
#define PF_EXAMPLE_ALPHA 0.01f   /* eq. (19); time constant ~ dt / alpha = 0.5 s */
#endif
#ifndef PF_EXAMPLE_INCLINATION_RAD
#define PF_EXAMPLE_INCLINATION_RAD NAN /* NAN: from the first sample; else your dip */
#endif
#define GYRO_FS PF_MPU6050_GYRO_FS_500  /* must match PF_CAL_GYRO's gain */
#define ACCEL_FS PF_MPU6050_ACCEL_FS_8G
#define MPU_DLPF_CFG 3u                 /* 44 Hz bandwidth, 1 kHz gyro output rate */
#define MAG_GAIN PF_HMC5883L_GAIN_1090
#define MAG_RATE PF_HMC5883L_RATE_75HZ
#ifndef PF_EXAMPLE_ACC_APPLY
#define PF_EXAMPLE_ACC_APPLY(v) pf_calib_sphere_apply(&PF_CAL_ACC, (v))
#endif
#ifndef PF_EXAMPLE_MAG_APPLY
#define PF_EXAMPLE_MAG_APPLY(v) pf_calib_ellipsoid_apply(&PF_CAL_MAG, (v))
#endif

/* ---- what a debugger or telemetry reads ---------------------------------- */
typedef struct {
    pf_quat_t q;            /* attitude, body to earth (x east, y magnetic north, z up) */
    pf_euler_t euler;       /* ZYX roll, pitch, yaw in rad (eq. (20)) */
    float heading_rad;      /* clockwise from magnetic north */
    float temp_degc;        /* MPU6050 die temperature */
    uint32_t steps;         /* filter steps run */
    uint32_t mag_steps;     /* steps that used a new magnetometer sample */
    uint32_t saturated;     /* MPU6050 samples with an axis at a rail */
    uint32_t mag_rejected;  /* HMC5883L samples with -4096 overflow or out of range */
    uint32_t i2c_errors;    /* bus errors (the step is skipped, the bus reset) */
    int32_t last_status;    /* pf_status_t of the last filter step */
    int32_t init_status;    /* 0, or which chip failed to answer at start-up */
} pf_example_attitude_t;

volatile pf_example_attitude_t g_attitude;

static pf_fusion_t s_filter;
static pf_mpu6050_scale_t s_imu_scale;
static pf_hmc5883l_scale_t s_mag_scale;
static uint32_t s_pclk1_hz = 8000000u;  /* set by clock_init */
static uint32_t s_tim_hz = 8000000u;

/* ---- clocks --------------------------------------------------------------- */

static void clock_init(void)
{
    uint32_t n = 0u;
    RCC_CR |= RCC_CR_HSEON;
    while ((RCC_CR & RCC_CR_HSERDY) == 0u) {
        if (++n > 200000u) {
            return; /* no crystal: stay on HSI, 8 MHz everywhere */
        }
    }
    FLASH_ACR = FLASH_ACR_LATENCY_2 | FLASH_ACR_PRFTBE; /* 72 MHz needs 2 wait states */
    RCC_CFGR = RCC_CFGR_PLLSRC_HSE | RCC_CFGR_PLLMUL9 | RCC_CFGR_PPRE1_DIV2;
    RCC_CR |= RCC_CR_PLLON;
    while ((RCC_CR & RCC_CR_PLLRDY) == 0u) {
    }
    RCC_CFGR |= RCC_CFGR_SW_PLL;
    while ((RCC_CFGR & RCC_CFGR_SWS_MASK) != RCC_CFGR_SWS_PLL) {
    }
    s_pclk1_hz = 36000000u;
    s_tim_hz = 72000000u; /* APB1 prescaler != 1: timer clock is twice PCLK1 */
}

/* Roughly ms milliseconds at start-up (4 cycles per loop iteration or more). */
static void delay_ms(uint32_t ms)
{
    volatile uint32_t i;
    uint32_t per_ms = s_tim_hz / 4000u;
    for (; ms > 0u; --ms) {
        for (i = 0u; i < per_ms; ++i) {
        }
    }
}

/* ---- I2C1 master, polling (RM0008 26.3.3, AN2824) -------------------------- */

#define I2C_TIMEOUT 20000u
#define I2C_E_TIMEOUT (-1)
#define I2C_E_NACK (-2)

static void i2c_init(void)
{
    uint32_t mhz = s_pclk1_hz / 1000000u;
    uint32_t ccr = s_pclk1_hz / (3u * 400000u); /* fast mode, Tlow = 2 Thigh */
    RCC_APB2ENR |= RCC_APB2ENR_IOPBEN;
    RCC_APB1ENR |= RCC_APB1ENR_I2C1EN;
    /* PB6, PB7: alternate-function open-drain, 50 MHz (MODE 11, CNF 11) */
    GPIOB_CRL = (GPIOB_CRL & ~(0xFFu << 24)) | (0xFFu << 24);
    RCC_APB1RSTR |= RCC_APB1RSTR_I2C1RST;
    RCC_APB1RSTR &= ~RCC_APB1RSTR_I2C1RST;
    I2C1_CR1 = I2C_CR1_SWRST;
    I2C1_CR1 = 0u;
    I2C1_CR2 = mhz;
    I2C1_CCR = I2C_CCR_FS | (ccr < 1u ? 1u : ccr);
    I2C1_TRISE = mhz * 300u / 1000u + 1u; /* 300 ns maximum rise time */
    I2C1_CR1 = I2C_CR1_PE | I2C_CR1_ACK;
}

static int wait_sr1(uint32_t flag)
{
    uint32_t n = I2C_TIMEOUT;
    while ((I2C1_SR1 & flag) == 0u) {
        if ((I2C1_SR1 & I2C_SR1_AF) != 0u) {
            I2C1_SR1 = ~I2C_SR1_AF;
            return I2C_E_NACK;
        }
        if (--n == 0u) {
            return I2C_E_TIMEOUT;
        }
    }
    return 0;
}

static void clear_addr(void)
{
    (void)I2C1_SR1;
    (void)I2C1_SR2;
}

static int i2c_start(uint8_t addr_rw)
{
    int rc;
    I2C1_CR1 |= I2C_CR1_START;
    rc = wait_sr1(I2C_SR1_SB);
    if (rc != 0) {
        return rc;
    }
    I2C1_DR = addr_rw;
    return wait_sr1(I2C_SR1_ADDR);
}

static int i2c_fail(int rc)
{
    I2C1_CR1 |= I2C_CR1_STOP;
    i2c_init(); /* reset the peripheral: a stuck flag must not stop every later step */
    return rc;
}

static int i2c_write_reg(uint8_t dev, uint8_t reg, uint8_t val)
{
    int rc = i2c_start((uint8_t)(dev << 1));
    if (rc != 0) {
        return i2c_fail(rc);
    }
    clear_addr();
    I2C1_DR = reg;
    rc = wait_sr1(I2C_SR1_TXE);
    if (rc == 0) {
        I2C1_DR = val;
        rc = wait_sr1(I2C_SR1_BTF);
    }
    if (rc != 0) {
        return i2c_fail(rc);
    }
    I2C1_CR1 |= I2C_CR1_STOP;
    return 0;
}

/* Reads n >= 1 bytes from register reg on, with the single-, two- and
 * multi-byte endings the STM32F1 I2C needs to NACK the last byte in time. */
static int i2c_read(uint8_t dev, uint8_t reg, uint8_t *buf, uint32_t n)
{
    uint32_t i = 0u;
    int rc = i2c_start((uint8_t)(dev << 1));
    if (rc != 0) {
        return i2c_fail(rc);
    }
    clear_addr();
    I2C1_DR = reg;
    rc = wait_sr1(I2C_SR1_BTF);
    if (rc == 0) {
        I2C1_CR1 |= I2C_CR1_ACK;
        rc = i2c_start((uint8_t)((dev << 1) | 1u));
    }
    if (rc != 0) {
        return i2c_fail(rc);
    }
    if (n == 1u) {
        I2C1_CR1 &= ~I2C_CR1_ACK;
        clear_addr();
        I2C1_CR1 |= I2C_CR1_STOP;
        rc = wait_sr1(I2C_SR1_RXNE);
        if (rc == 0) {
            buf[0] = (uint8_t)I2C1_DR;
        }
    } else if (n == 2u) {
        I2C1_CR1 |= I2C_CR1_POS;
        I2C1_CR1 &= ~I2C_CR1_ACK;
        clear_addr();
        rc = wait_sr1(I2C_SR1_BTF);
        I2C1_CR1 |= I2C_CR1_STOP;
        buf[0] = (uint8_t)I2C1_DR;
        buf[1] = (uint8_t)I2C1_DR;
        I2C1_CR1 &= ~I2C_CR1_POS;
    } else {
        clear_addr();
        while (rc == 0 && n - i > 3u) {
            rc = wait_sr1(I2C_SR1_RXNE);
            if (rc == 0) {
                buf[i++] = (uint8_t)I2C1_DR;
            }
        }
        /* three left: N-2 in DR, N-1 in the shift register once BTF is set */
        if (rc == 0) {
            rc = wait_sr1(I2C_SR1_BTF);
        }
        if (rc == 0) {
            I2C1_CR1 &= ~I2C_CR1_ACK;
            buf[i++] = (uint8_t)I2C1_DR;
            rc = wait_sr1(I2C_SR1_BTF);
        }
        if (rc == 0) {
            I2C1_CR1 |= I2C_CR1_STOP;
            buf[i++] = (uint8_t)I2C1_DR;
            rc = wait_sr1(I2C_SR1_RXNE);
        }
        if (rc == 0) {
            buf[i] = (uint8_t)I2C1_DR;
        }
    }
    I2C1_CR1 |= I2C_CR1_ACK;
    return rc != 0 ? i2c_fail(rc) : 0;
}

/* ---- the sensors ------------------------------------------------------- */

static int32_t sensors_init(void)
{
    uint8_t id[3];
    uint8_t who = 0u;
    int rc = 0;
    /* MPU6050: reset, wake on the X gyro's PLL, DLPF, sample rate, ranges */
    rc |= i2c_write_reg(PF_MPU6050_I2C_ADDR, PF_MPU6050_REG_PWR_MGMT_1, 0x80u);
    delay_ms(100u);
    rc |= i2c_write_reg(PF_MPU6050_I2C_ADDR, PF_MPU6050_REG_PWR_MGMT_1, 0x01u);
    rc |= i2c_write_reg(PF_MPU6050_I2C_ADDR, PF_MPU6050_REG_CONFIG, MPU_DLPF_CFG);
    /* sample rate = 1 kHz / (1 + SMPLRT_DIV) with the DLPF on */
    rc |= i2c_write_reg(PF_MPU6050_I2C_ADDR, PF_MPU6050_REG_SMPLRT_DIV,
                        (uint8_t)(1000u / PF_EXAMPLE_RATE_HZ - 1u));
    rc |= i2c_write_reg(PF_MPU6050_I2C_ADDR, PF_MPU6050_REG_GYRO_CONFIG, (uint8_t)(GYRO_FS << 3));
    rc |= i2c_write_reg(PF_MPU6050_I2C_ADDR, PF_MPU6050_REG_ACCEL_CONFIG,
                        (uint8_t)(ACCEL_FS << 3));
    rc |= i2c_read(PF_MPU6050_I2C_ADDR, PF_MPU6050_REG_WHO_AM_I, &who, 1u);
    if (rc != 0 || pf_mpu6050_check_id(who) != PF_OK) {
        return -1;
    }
    /* HMC5883L: 1-sample average, 75 Hz, normal measurement; gain; continuous */
    rc |= i2c_write_reg(PF_HMC5883L_I2C_ADDR, PF_HMC5883L_REG_CONFIG_A, (uint8_t)(MAG_RATE << 2));
    rc |= i2c_write_reg(PF_HMC5883L_I2C_ADDR, PF_HMC5883L_REG_CONFIG_B, (uint8_t)(MAG_GAIN << 5));
    rc |= i2c_write_reg(PF_HMC5883L_I2C_ADDR, PF_HMC5883L_REG_MODE, 0x00u);
    rc |= i2c_read(PF_HMC5883L_I2C_ADDR, PF_HMC5883L_REG_ID_A, id, 3u);
    if (rc != 0 || pf_hmc5883l_check_id(id) != PF_OK) {
        return -2;
    }
    return 0;
}

/* One filter step; runs in the TIM2 interrupt. */
static void step(void)
{
    uint8_t buf[PF_MPU6050_BURST_LEN];
    uint8_t mbuf[PF_HMC5883L_DATA_LEN];
    uint8_t mstat = 0u;
    pf_mpu6050_sample_t imu;
    pf_hmc5883l_sample_t mag;
    pf_vec3_t gyr, acc;
    pf_status_t st;
    int have_mag = 0;

    if (i2c_read(PF_MPU6050_I2C_ADDR, PF_MPU6050_REG_ACCEL_XOUT_H, buf, sizeof buf) != 0) {
        g_attitude.i2c_errors++;
        return;
    }
    if (pf_mpu6050_parse(buf, &s_imu_scale, &imu) == PF_E_SENSOR_SATURATED) {
        g_attitude.saturated++; /* still converted; the filter copes with one */
    }
    /* RDY is set when a new sample is in the data registers */
    if (i2c_read(PF_HMC5883L_I2C_ADDR, PF_HMC5883L_REG_STATUS, &mstat, 1u) != 0) {
        g_attitude.i2c_errors++;
    } else if ((mstat & 1u) != 0u) {
        if (i2c_read(PF_HMC5883L_I2C_ADDR, PF_HMC5883L_REG_DATA_X_MSB, mbuf, sizeof mbuf) != 0) {
            g_attitude.i2c_errors++;
        } else if (pf_hmc5883l_parse(mbuf, &s_mag_scale, &mag) == PF_OK) {
            have_mag = 1;
        } else {
            g_attitude.mag_rejected++; /* -4096: this step runs without it */
        }
    }
    /* calibration from raw counts, eq. (2) for the gyro */
    gyr = pf_calib_gyro_apply(&PF_CAL_GYRO, imu.raw.gyr[0], imu.raw.gyr[1], imu.raw.gyr[2]);
    acc = PF_EXAMPLE_ACC_APPLY(pf_vec3((float)imu.raw.acc[0], (float)imu.raw.acc[1],
                                       (float)imu.raw.acc[2]));
    if (have_mag) {
        pf_vec3_t m = PF_EXAMPLE_MAG_APPLY(pf_vec3((float)mag.raw[0], (float)mag.raw[1],
                                                   (float)mag.raw[2]));
        st = pf_fusion_update(&s_filter, gyr, acc, m);
        g_attitude.mag_steps++;
    } else {
        st = pf_fusion_update_imu(&s_filter, gyr, acc);
    }
    {
        pf_quat_t q = pf_fusion_quat(&s_filter);
        g_attitude.q = q;
        g_attitude.euler = pf_euler_from_quat(q);
        g_attitude.heading_rad = pf_euler_heading(q);
        g_attitude.temp_degc = imu.temp_degc;
        g_attitude.last_status = (int32_t)st;
        g_attitude.steps++;
    }
}

void TIM2_IRQHandler(void)
{
    TIM2_SR = ~TIM_SR_UIF; /* rc_w0: writing 0 clears, 1 leaves the others */
    step();
}

static void timer_init(uint32_t rate_hz)
{
    RCC_APB1ENR |= RCC_APB1ENR_TIM2EN;
    TIM2_PSC = s_tim_hz / 10000u - 1u; /* 10 kHz tick */
    TIM2_ARR = 10000u / rate_hz - 1u;
    TIM2_EGR = TIM_EGR_UG;             /* load PSC now */
    TIM2_SR = 0u;
    TIM2_DIER = TIM_DIER_UIE;
    NVIC_ISER0 = 1u << TIM2_IRQN;
    TIM2_CR1 = TIM_CR1_CEN;
}

int main(void)
{
    pf_fusion_params_t p = PF_FUSION_PARAMS_DEFAULT;

    clock_init();
    i2c_init();
    g_attitude.init_status = sensors_init();
    (void)pf_mpu6050_scale_init(&s_imu_scale, GYRO_FS, ACCEL_FS);
    (void)pf_hmc5883l_scale_init(&s_mag_scale, MAG_GAIN);
    p.dt_s = 1.0f / (float)PF_EXAMPLE_RATE_HZ;
    p.mode = PF_FUSION_MODE_PAPER;
    p.paper.alpha = PF_EXAMPLE_ALPHA;
    p.paper.inclination_rad = PF_EXAMPLE_INCLINATION_RAD;
    (void)pf_fusion_init(&s_filter, &p);
    timer_init(PF_EXAMPLE_RATE_HZ);
    for (;;) {
        __asm__ volatile("wfi");
    }
}
