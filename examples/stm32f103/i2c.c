/*
 * i2c.c - I2C1 master, polling (RM0008 26.3.3, AN2824).
 */
#include "i2c.h"

#include "stm32f103.h"

#define I2C_TIMEOUT 20000u

static uint32_t s_pclk1_hz = 8000000u;

void i2c_init(uint32_t pclk1_hz)
{
    uint32_t mhz, ccr;
    s_pclk1_hz = pclk1_hz;
    mhz = s_pclk1_hz / 1000000u;
    ccr = s_pclk1_hz / (3u * 400000u); /* fast mode, Tlow = 2 Thigh */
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
    i2c_init(s_pclk1_hz); /* reset the peripheral: a stuck flag must not stop every later step */
    return rc;
}

int i2c_write_reg(uint8_t dev, uint8_t reg, uint8_t val)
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
int i2c_read(uint8_t dev, uint8_t reg, uint8_t *buf, uint32_t n)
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
