/*
 * main.c - a flashable STM32F103 application running the pyfusion attitude
 * solver on an MPU6050 and an HMC5883L or QMC5883L, register-level (no
 * vendor HAL), with a serial link to a host (docs/protocol.md).
 *
 * Wiring: the chips on I2C1, PB6 = SCL, PB7 = SDA (4.7 kOhm pull-ups to
 * 3.3 V), MPU6050 AD0 low (address 0x68); a magnetometer on the MPU6050's
 * auxiliary bus (GY-86, GY-87) is reached through its bypass. USART1:
 * PA9 = TX to the adapter's RX, PA10 = RX to its TX, 230400 baud 8N1. An
 * 8 MHz crystal on HSE gives 72 MHz; without it the example runs from the
 * 8 MHz HSI.
 *
 * Start-up: the MPU6050 is configured and its bypass enabled; then the
 * HMC5883L (0x1E) or else the QMC5883L (0x0D) is identified and configured
 * (none: the filter runs on 6 axes). The calibration is the newest valid
 * record of the last two flash pages when it was taken with the chips and
 * ranges found, else the compiled-in one (PF_EXAMPLE_CALIB_HEADER), else
 * the data-sheet scales.
 *
 * Every 1 / PF_EXAMPLE_RATE_HZ s, TIM2's update interrupt
 *   1. reads the MPU6050's 14-byte burst and parses it,
 *   2. polls the magnetometer's data-ready bit and, when a new sample is
 *      there, reads and parses it (an overflowed sample is not used),
 *   3. applies the calibration, one affine map per sensor
 *      (pf_calib_affine_apply: c = M (raw - b)),
 *   4. runs one filter step: pf_fusion_update with a new magnetometer
 *      sample, else pf_fusion_update_imu,
 *   5. publishes the attitude in g_attitude (for a debugger) and sends the
 *      raw counts and / or the attitude over USART1, as selected.
 * The main loop handles the host's commands (stream selection, device
 * information, calibration read-back and write) and sleeps (WFI) between
 * interrupts.
 */
#include <stdint.h>

#include "flash.h"
#include "i2c.h"
#include "pf.h"
#include "pf_calib.h"
#include "pf_link.h"
#include "stm32f103.h"
#include "uart.h"

#define PF_EXAMPLE_FW_MAJOR 1u
#define PF_EXAMPLE_FW_MINOR 0u
#define PF_EXAMPLE_FW_PATCH 0u

/* ---- configuration (each overridable with -D) ---------------------------- */
#ifndef PF_EXAMPLE_RATE_HZ
#define PF_EXAMPLE_RATE_HZ 200u  /* filter = IMU read rate; 100..1000, divides 1000 */
#endif
#ifndef PF_EXAMPLE_MODE
#define PF_EXAMPLE_MODE PF_FUSION_MODE_ROBUST
#endif
#define GYRO_FS PF_MPU6050_GYRO_FS_500  /* a calibration is stored with its ranges */
#define ACCEL_FS PF_MPU6050_ACCEL_FS_8G
#define MPU_DLPF_CFG 3u                 /* 44 Hz bandwidth, 1 kHz gyro output rate */
#define HMC_GAIN PF_HMC5883L_GAIN_1090
#define HMC_RATE PF_HMC5883L_RATE_75HZ
#define QMC_RANGE PF_QMC5883L_RANGE_2G
#define QMC_RATE PF_QMC5883L_RATE_100HZ
#define QMC_OSR PF_QMC5883L_OSR_512

/* start-up results (g_attitude.init_status, the info message) */
#define INIT_OK 0
#define INIT_NO_IMU (-1)  /* the MPU6050 did not answer */
#define INIT_NO_MAG (-2)  /* no magnetometer answered: 6-axis filter */

/* ---- what a debugger reads ------------------------------------------------- */
typedef struct {
    pf_quat_t q;            /* attitude, body to earth (x east, y magnetic north, z up) */
    pf_euler_t euler;       /* ZYX roll, pitch, yaw in rad (eq. (20)) */
    float heading_rad;      /* clockwise from magnetic north */
    float temp_degc;        /* MPU6050 die temperature */
    uint32_t steps;         /* filter steps run */
    uint32_t mag_steps;     /* steps that used a new magnetometer sample */
    uint32_t saturated;     /* MPU6050 samples with an axis at a rail */
    uint32_t mag_rejected;  /* magnetometer samples that overflowed or were out of range */
    uint32_t i2c_errors;    /* bus errors (the step is skipped, the bus reset) */
    int32_t last_status;    /* pf_status_t of the last filter step */
    int32_t init_status;    /* INIT_* */
    uint32_t mag_chip;      /* PF_LINK_MAG_* found at start-up */
} pf_example_attitude_t;

volatile pf_example_attitude_t g_attitude;

/* The calibration area (two pages), from the linker script (only the
 * addresses mean anything). */
extern const uint8_t _cal_page[], _cal_page_size[];

#ifdef PF_EXAMPLE_CALIB_HEADER
/* Defines `static const pf_link_cal_t PF_EXAMPLE_CAL` (python -m pyfusion
 * upload --c-header): used when the page holds no valid calibration. */
#include PF_EXAMPLE_CALIB_HEADER
#endif

static pf_fusion_t s_filter;
static pf_mpu6050_scale_t s_imu_scale;
static pf_mag_scale_t s_mag_scale;
static uint8_t s_mag_chip = PF_LINK_MAG_NONE;
static uint8_t s_who_am_i;
static int8_t s_init_status;
static pf_link_cal_t s_cal;
static uint8_t s_cal_source;
static uint32_t s_cal_seq;
static volatile uint8_t s_stream = PF_LINK_STREAM_ATTITUDE;
static uint8_t s_tx_seq;
static pf_link_rx_t s_link_rx;
static uint32_t s_rx_rejected;
static uint32_t s_t_us;
static uint32_t s_pclk1_hz = 8000000u; /* set by clock_init */
static uint32_t s_pclk2_hz = 8000000u;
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
    s_pclk2_hz = 72000000u;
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

static uint32_t irq_save(void)
{
    uint32_t primask;
    __asm__ volatile("mrs %0, primask\n\tcpsid i" : "=r"(primask)::"memory");
    return primask;
}

static void irq_restore(uint32_t primask)
{
    __asm__ volatile("msr primask, %0" ::"r"(primask) : "memory");
}

/* ---- the sensors ------------------------------------------------------- */

static int8_t sensors_init(void)
{
    uint8_t id[3];
    uint8_t ctrl1 = 0u;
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
    /* the auxiliary bus onto the main one: its own master off, bypass on */
    rc |= i2c_write_reg(PF_MPU6050_I2C_ADDR, PF_MPU6050_REG_USER_CTRL, 0x00u);
    rc |= i2c_write_reg(PF_MPU6050_I2C_ADDR, PF_MPU6050_REG_INT_PIN_CFG,
                        PF_MPU6050_INT_PIN_CFG_BYPASS_EN);
    rc |= i2c_read(PF_MPU6050_I2C_ADDR, PF_MPU6050_REG_WHO_AM_I, &s_who_am_i, 1u);
    if (rc != 0 || pf_mpu6050_check_id(s_who_am_i) != PF_OK) {
        return INIT_NO_IMU;
    }
    /* HMC5883L: identification 'H43'; 1-sample average, 75 Hz, gain, continuous */
    if (i2c_read(PF_HMC5883L_I2C_ADDR, PF_HMC5883L_REG_ID_A, id, 3u) == 0 &&
        pf_hmc5883l_check_id(id) == PF_OK) {
        rc |= i2c_write_reg(PF_HMC5883L_I2C_ADDR, PF_HMC5883L_REG_CONFIG_A,
                            (uint8_t)(HMC_RATE << 2));
        rc |= i2c_write_reg(PF_HMC5883L_I2C_ADDR, PF_HMC5883L_REG_CONFIG_B,
                            (uint8_t)(HMC_GAIN << 5));
        rc |= i2c_write_reg(PF_HMC5883L_I2C_ADDR, PF_HMC5883L_REG_MODE, 0x00u);
        (void)pf_hmc5883l_scale_init(&s_mag_scale, HMC_GAIN);
        s_mag_chip = PF_LINK_MAG_HMC5883L;
        return rc != 0 ? INIT_NO_MAG : INIT_OK;
    }
    /* QMC5883L: chip ID 0xFF; soft reset, SET/RESET period, continuous */
    if (i2c_read(PF_QMC5883L_I2C_ADDR, PF_QMC5883L_REG_CHIP_ID, id, 1u) == 0 &&
        pf_qmc5883l_check_id(id[0]) == PF_OK) {
        rc |= i2c_write_reg(PF_QMC5883L_I2C_ADDR, PF_QMC5883L_REG_CONTROL_2,
                            PF_QMC5883L_CONTROL_2_SOFT_RST);
        delay_ms(10u);
        rc |= i2c_write_reg(PF_QMC5883L_I2C_ADDR, PF_QMC5883L_REG_SET_RESET,
                            PF_QMC5883L_SET_RESET_VALUE);
        (void)pf_qmc5883l_control_1(QMC_RATE, QMC_RANGE, QMC_OSR, &ctrl1);
        rc |= i2c_write_reg(PF_QMC5883L_I2C_ADDR, PF_QMC5883L_REG_CONTROL_1, ctrl1);
        (void)pf_qmc5883l_scale_init(&s_mag_scale, QMC_RANGE);
        s_mag_chip = PF_LINK_MAG_QMC5883L;
        return rc != 0 ? INIT_NO_MAG : INIT_OK;
    }
    s_mag_scale.mag_ut_per_lsb = 1.0f;
    return INIT_NO_MAG;
}

static uint8_t mag_range(void)
{
    return s_mag_chip == PF_LINK_MAG_HMC5883L   ? (uint8_t)HMC_GAIN
           : s_mag_chip == PF_LINK_MAG_QMC5883L ? (uint8_t)QMC_RANGE
                                                : 0u;
}

static uint8_t mag_rate(void)
{
    return s_mag_chip == PF_LINK_MAG_HMC5883L   ? (uint8_t)HMC_RATE
           : s_mag_chip == PF_LINK_MAG_QMC5883L ? (uint8_t)QMC_RATE
                                                : 0u;
}

/* ---- calibration ------------------------------------------------------------ */

static void affine_scale(pf_calib_affine_t *a, float k)
{
    unsigned i, j;
    a->b = pf_vec3(0.0f, 0.0f, 0.0f);
    for (i = 0u; i < 3u; ++i) {
        for (j = 0u; j < 3u; ++j) {
            a->m[i][j] = i == j ? k : 0.0f;
        }
    }
}

/* A calibration is used only with the chips and ranges it was taken with. */
static int cal_matches(const pf_link_cal_t *c)
{
    return c->gyro_fs == (uint8_t)GYRO_FS && c->accel_fs == (uint8_t)ACCEL_FS &&
           c->mag_chip == s_mag_chip && c->mag_range == mag_range();
}

/* The calibration area is two flash pages. A record goes into the next blank
 * slot of the page that holds the newest record; when that page is full it
 * goes into the other page, which is erased first if it must be. So an erase
 * never touches the page with the newest record: a power cut at any moment
 * leaves the old record or the new one in use. */
#define CAL_PAGES 2u

static uint32_t cal_page_size(void)
{
    return (uint32_t)(uintptr_t)_cal_page_size;
}

static const uint8_t *cal_page_at(uint32_t k)
{
    return _cal_page + k * cal_page_size();
}

/* The newest valid committed slot of both pages: its offset (or -1 when
 * there is none), its page in *page (0 when none), its sequence number in
 * *seq (0 when none), and each page's first blank slot in free_off (-1: the
 * page must be erased before the next write). */
static int32_t cal_scan(uint32_t *page, uint32_t *seq, int32_t free_off[CAL_PAGES])
{
    int32_t best = -1;
    uint32_t k;
    *page = 0u;
    *seq = 0u;
    for (k = 0u; k < CAL_PAGES; ++k) {
        uint32_t s = 0u;
        int32_t off = pf_link_page_scan(cal_page_at(k), cal_page_size(), &s, &free_off[k]);
        if (off >= 0 && (best < 0 || s > *seq)) {
            best = off;
            *page = k;
            *seq = s;
        }
    }
    return best;
}

/* The newest valid record of the calibration area when it fits, else the
 * compiled-in calibration, else the data-sheet scales (rad/s, m/s^2, uT). */
static void cal_load(void)
{
    pf_link_cal_t c;
    uint32_t seq = 0u, page = 0u;
    int32_t free_off[CAL_PAGES];
    int32_t off = cal_scan(&page, &seq, free_off);
    if (off >= 0 && pf_link_cal_unpack(cal_page_at(page) + off + 8, &c) == PF_OK &&
        cal_matches(&c)) {
        s_cal = c;
        s_cal_source = PF_LINK_CAL_FLASH;
        s_cal_seq = seq;
        return;
    }
#ifdef PF_EXAMPLE_CALIB_HEADER
    if (cal_matches(&PF_EXAMPLE_CAL)) {
        s_cal = PF_EXAMPLE_CAL;
        s_cal_source = PF_LINK_CAL_BUILTIN;
        s_cal_seq = 0u;
        return;
    }
#endif
    s_cal.gyro_fs = (uint8_t)GYRO_FS;
    s_cal.accel_fs = (uint8_t)ACCEL_FS;
    s_cal.mag_chip = s_mag_chip;
    s_cal.mag_range = mag_range();
    affine_scale(&s_cal.gyro, s_imu_scale.gyr_rad_s_per_lsb);
    affine_scale(&s_cal.acc, s_imu_scale.acc_m_s2_per_lsb);
    affine_scale(&s_cal.mag, s_mag_scale.mag_ut_per_lsb);
    s_cal_source = PF_LINK_CAL_DEFAULT;
    s_cal_seq = 0u;
}

/* Writes a record into the next blank slot (see above), then its commit
 * half-word, and reads the area back. 0 with *seq_out, or -1 with the
 * newest valid record unchanged. */
static int cal_store(const uint8_t record[PF_LINK_CAL_LEN], uint32_t *seq_out)
{
    static uint8_t slot[PF_LINK_SLOT_LEN];
    static const uint8_t commit[2] = {0u, 0u};
    uint32_t page = 0u, seq = 0u, page2 = 0u, seq2 = 0u, base;
    int32_t free_off[CAL_PAGES], free2[CAL_PAGES], off;
    (void)cal_scan(&page, &seq, free_off);
    if (free_off[page] < 0) {
        page ^= 1u; /* the page without the newest record */
        if (free_off[page] < 0) {
            if (flash_erase_page((uint32_t)(uintptr_t)cal_page_at(page), cal_page_size()) != 0) {
                return -1;
            }
            free_off[page] = 0;
        }
    }
    base = (uint32_t)(uintptr_t)cal_page_at(page) + (uint32_t)free_off[page];
    pf_link_slot_encode(record, seq + 1u, slot);
    if (flash_program(base, slot, PF_LINK_SLOT_COMMIT_OFFSET) != 0 ||
        flash_program(base + PF_LINK_SLOT_COMMIT_OFFSET, commit, 2u) != 0) {
        return -1;
    }
    off = cal_scan(&page2, &seq2, free2);
    if (off != free_off[page] || page2 != page || seq2 != seq + 1u) {
        return -1;
    }
    *seq_out = seq2;
    return 0;
}

/* ---- the filter ----------------------------------------------------------- */

static void filter_init(void)
{
    pf_fusion_params_t p = PF_FUSION_PARAMS_DEFAULT;
    p.dt_s = 1.0f / (float)PF_EXAMPLE_RATE_HZ;
    p.mode = PF_EXAMPLE_MODE;
    (void)pf_fusion_init(&s_filter, &p);
}

/* ---- the link ------------------------------------------------------------- */

/* Sends one frame; callable from the main loop and from the timer interrupt
 * (the sequence number and the frame go out together). */
static void link_send(uint8_t type, const uint8_t *payload, uint32_t len)
{
    uint8_t frame[PF_LINK_MAX_FRAME];
    uint32_t primask = irq_save();
    uint32_t n = pf_link_encode(type, s_tx_seq++, payload, len, frame);
    (void)uart_send(frame, n);
    irq_restore(primask);
}

static void send_ack(uint8_t cmd, uint8_t seq, int8_t result)
{
    uint8_t p[PF_LINK_ACK_LEN];
    p[0] = cmd;
    p[1] = seq;
    p[2] = (uint8_t)(result < 0 ? result + 256 : result);
    link_send(PF_LINK_MSG_ACK, p, sizeof p);
}

static void send_info(void)
{
    pf_link_info_t m;
    uint8_t p[PF_LINK_INFO_LEN];
    m.fw_major = PF_EXAMPLE_FW_MAJOR;
    m.fw_minor = PF_EXAMPLE_FW_MINOR;
    m.fw_patch = PF_EXAMPLE_FW_PATCH;
    m.build = (uint8_t)((PF_FIXED ? PF_LINK_BUILD_FIXED : 0u) |
                        (PF_EXAMPLE_MODE == PF_FUSION_MODE_ROBUST ? PF_LINK_BUILD_ROBUST : 0u));
    m.who_am_i = s_who_am_i;
    m.mag_chip = s_mag_chip;
    m.gyro_fs = (uint8_t)GYRO_FS;
    m.accel_fs = (uint8_t)ACCEL_FS;
    m.mag_range = mag_range();
    m.mag_rate = mag_rate();
    m.init_status = s_init_status;
    m.cal_source = s_cal_source;
    m.stream = s_stream;
    m.rate_hz = (uint16_t)PF_EXAMPLE_RATE_HZ;
    m.cal_seq = s_cal_seq;
    m.rx_frames = s_link_rx.frames;
    m.rx_crc_errors = s_link_rx.crc_errors;
    m.rx_skipped = s_link_rx.skipped + s_link_rx.bad_length + uart_rx_overruns();
    m.rx_rejected = s_rx_rejected;
    m.tx_dropped = uart_tx_dropped();
    m.i2c_errors = g_attitude.i2c_errors;
    m.mag_rejected = g_attitude.mag_rejected;
    m.saturated = g_attitude.saturated;
    link_send(PF_LINK_MSG_INFO, p, pf_link_info_pack(&m, p));
}

static void send_cal(void)
{
    uint8_t p[5u + PF_LINK_CAL_LEN];
    p[0] = s_cal_source;
    p[1] = (uint8_t)(s_cal_seq & 0xFFu);
    p[2] = (uint8_t)((s_cal_seq >> 8) & 0xFFu);
    p[3] = (uint8_t)((s_cal_seq >> 16) & 0xFFu);
    p[4] = (uint8_t)(s_cal_seq >> 24);
    pf_link_cal_pack(&s_cal, p + 5);
    link_send(PF_LINK_MSG_CAL, p, sizeof p);
}

/* A calibration write: checked, stored, then used from the next sample on
 * with a freshly started filter (its state was learnt under the old one). */
static int8_t cal_write(const pf_link_frame_t *f)
{
    pf_link_cal_t c;
    uint32_t seq = 0u;
    uint32_t primask;
    if (f->len != PF_LINK_CAL_LEN) {
        return PF_LINK_ACK_LENGTH;
    }
    if (pf_link_cal_unpack(f->payload, &c) != PF_OK || !cal_matches(&c)) {
        return PF_LINK_ACK_REFUSED;
    }
    if (cal_store(f->payload, &seq) != 0) {
        return PF_LINK_ACK_FLASH;
    }
    primask = irq_save();
    s_cal = c;
    s_cal_source = PF_LINK_CAL_FLASH;
    s_cal_seq = seq;
    filter_init();
    irq_restore(primask);
    return PF_LINK_ACK_OK;
}

static void handle(const pf_link_frame_t *f)
{
    int8_t result = PF_LINK_ACK_OK;
    switch (f->type) {
    case PF_LINK_CMD_STREAM:
        if (f->len != 1u) {
            result = PF_LINK_ACK_LENGTH;
        } else {
            s_stream = f->payload[0] & (PF_LINK_STREAM_RAW | PF_LINK_STREAM_ATTITUDE);
        }
        send_ack(f->type, f->seq, result);
        break;
    case PF_LINK_CMD_INFO:
    case PF_LINK_CMD_CAL_READ:
        if (f->len != 0u) {
            result = PF_LINK_ACK_LENGTH;
            send_ack(f->type, f->seq, result);
        } else if (f->type == PF_LINK_CMD_INFO) {
            send_info();
        } else {
            send_cal();
        }
        break;
    case PF_LINK_CMD_CAL_WRITE:
        result = cal_write(f);
        send_ack(f->type, f->seq, result);
        break;
    default:
        result = PF_LINK_ACK_UNKNOWN;
        send_ack(f->type, f->seq, result);
        break;
    }
    if (result != PF_LINK_ACK_OK) {
        s_rx_rejected++;
    }
}

static void link_service(void)
{
    pf_link_frame_t f;
    uint8_t b;
    while (uart_recv(&b)) {
        pf_link_rx_push(&s_link_rx, b);
        while (pf_link_rx_next(&s_link_rx, &f)) {
            handle(&f);
        }
    }
}

/* ---- the sample step, in the TIM2 interrupt ---------------------------------- */

/* Reads the status register of a magnetometer and, when it shows a new
 * sample, its six data bytes: 1 new sample in buf, 0 none, -1 bus error. */
static int mag_poll(uint8_t dev, uint8_t status_reg, uint8_t ready, uint8_t data_reg,
                    uint8_t buf[6], uint8_t *status)
{
    if (i2c_read(dev, status_reg, status, 1u) != 0) {
        return -1;
    }
    if ((*status & ready) == 0u) {
        return 0;
    }
    return i2c_read(dev, data_reg, buf, 6u) != 0 ? -1 : 1;
}

/* Polls the magnetometer: 1 with a usable new sample in *mag, 0 without
 * one, -1 on a bus error; *flags gets PF_LINK_RAW_MAG_NEW / _OVERFLOW. */
static int mag_read(pf_mag_sample_t *mag, uint8_t *flags)
{
    uint8_t buf[6];
    uint8_t stat = 0u;
    pf_status_t st;
    int rc;
    if (s_mag_chip == PF_LINK_MAG_HMC5883L) {
        rc = mag_poll(PF_HMC5883L_I2C_ADDR, PF_HMC5883L_REG_STATUS, 1u,
                      PF_HMC5883L_REG_DATA_X_MSB, buf, &stat);
        if (rc <= 0) {
            return rc;
        }
        st = pf_hmc5883l_parse(buf, &s_mag_scale, mag);
    } else if (s_mag_chip == PF_LINK_MAG_QMC5883L) {
        rc = mag_poll(PF_QMC5883L_I2C_ADDR, PF_QMC5883L_REG_STATUS, PF_QMC5883L_STATUS_DRDY,
                      PF_QMC5883L_REG_DATA_X_LSB, buf, &stat);
        if (rc <= 0) {
            return rc;
        }
        st = pf_qmc5883l_parse(buf, stat, &s_mag_scale, mag);
    } else {
        return 0;
    }
    *flags |= PF_LINK_RAW_MAG_NEW;
    if (st != PF_OK) {
        *flags |= PF_LINK_RAW_MAG_OVERFLOW;
        g_attitude.mag_rejected++;
        return 0;
    }
    return 1;
}

static void step(void)
{
    static pf_mag_sample_t mag; /* the last sample, sent until a new one comes */
    uint8_t buf[PF_MPU6050_BURST_LEN];
    uint8_t p[PF_LINK_RAW_LEN];
    pf_mpu6050_sample_t imu;
    pf_link_raw_t raw;
    pf_link_attitude_t att;
    pf_vec3_t gyr, acc;
    pf_status_t st;
    uint32_t t_us = s_t_us;
    unsigned i;
    int have_mag;

    s_t_us += 1000000u / PF_EXAMPLE_RATE_HZ;
    if (i2c_read(PF_MPU6050_I2C_ADDR, PF_MPU6050_REG_ACCEL_XOUT_H, buf, sizeof buf) != 0) {
        g_attitude.i2c_errors++;
        return;
    }
    raw.flags = 0u;
    if (pf_mpu6050_parse(buf, &s_imu_scale, &imu) == PF_E_SENSOR_SATURATED) {
        g_attitude.saturated++; /* still converted; the filter copes with one */
        raw.flags |= PF_LINK_RAW_SATURATED;
    }
    have_mag = mag_read(&mag, &raw.flags);
    if (have_mag < 0) {
        g_attitude.i2c_errors++;
        have_mag = 0;
    }
    gyr = pf_calib_affine_apply(&s_cal.gyro, pf_vec3((float)imu.raw.gyr[0], (float)imu.raw.gyr[1],
                                                     (float)imu.raw.gyr[2]));
    acc = pf_calib_affine_apply(&s_cal.acc, pf_vec3((float)imu.raw.acc[0], (float)imu.raw.acc[1],
                                                    (float)imu.raw.acc[2]));
    if (have_mag) {
        pf_vec3_t m = pf_calib_affine_apply(
            &s_cal.mag, pf_vec3((float)mag.raw[0], (float)mag.raw[1], (float)mag.raw[2]));
        st = pf_fusion_update(&s_filter, gyr, acc, m);
        g_attitude.mag_steps++;
    } else {
        st = pf_fusion_update_imu(&s_filter, gyr, acc);
    }
    att.t_us = t_us;
    att.q = pf_fusion_quat(&s_filter);
    att.status = (int8_t)st;
    att.flags = (uint8_t)(pf_fusion_flags(&s_filter) & 0xFFu);
    g_attitude.q = att.q;
    g_attitude.euler = pf_euler_from_quat(att.q);
    g_attitude.heading_rad = pf_euler_heading(att.q);
    g_attitude.temp_degc = imu.temp_degc;
    g_attitude.last_status = (int32_t)st;
    g_attitude.steps++;
    if ((s_stream & PF_LINK_STREAM_RAW) != 0u) {
        raw.t_us = t_us;
        for (i = 0u; i < 3u; ++i) {
            raw.acc[i] = imu.raw.acc[i];
            raw.gyr[i] = imu.raw.gyr[i];
            raw.mag[i] = mag.raw[i];
        }
        raw.temp = imu.raw.temp;
        link_send(PF_LINK_MSG_RAW, p, pf_link_raw_pack(&raw, p));
    }
    if ((s_stream & PF_LINK_STREAM_ATTITUDE) != 0u) {
        uint8_t a[PF_LINK_ATTITUDE_LEN];
        link_send(PF_LINK_MSG_ATTITUDE, a, pf_link_attitude_pack(&att, a));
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
    clock_init();
    i2c_init(s_pclk1_hz);
    uart_init(s_pclk2_hz);
    pf_link_rx_init(&s_link_rx);
    (void)pf_mpu6050_scale_init(&s_imu_scale, GYRO_FS, ACCEL_FS);
    s_init_status = sensors_init();
    g_attitude.init_status = s_init_status;
    g_attitude.mag_chip = s_mag_chip;
    cal_load();
    filter_init();
    send_info(); /* announces the board */
    timer_init(PF_EXAMPLE_RATE_HZ);
    for (;;) {
        link_service();
        __asm__ volatile("wfi");
    }
}
