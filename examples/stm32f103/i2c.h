/*
 * i2c.h - I2C1 master on PB6 (SCL) / PB7 (SDA), polling (RM0008 26.3.3,
 * AN2824). Every call returns 0, or I2C_E_TIMEOUT / I2C_E_NACK after which
 * the peripheral has been reset, so a stuck flag never stops later calls.
 */
#ifndef EXAMPLE_I2C_H
#define EXAMPLE_I2C_H

#include <stdint.h>

#define I2C_E_TIMEOUT (-1)
#define I2C_E_NACK (-2)

/* 400 kHz fast mode from the APB1 clock in Hz. */
void i2c_init(uint32_t pclk1_hz);
int i2c_write_reg(uint8_t dev, uint8_t reg, uint8_t val);
/* Reads n >= 1 bytes from register reg on. */
int i2c_read(uint8_t dev, uint8_t reg, uint8_t *buf, uint32_t n);

#endif /* EXAMPLE_I2C_H */
