/*
 * uart.h - USART1 on PA9 (TX) / PA10 (RX), 8N1, interrupt driven, with a
 * transmit and a receive ring buffer.
 *
 * uart_send() may be called from the main loop and from interrupts: a frame
 * goes into the transmit buffer whole or not at all (then it is counted in
 * uart_tx_dropped and the caller's sequence number shows the gap).
 */
#ifndef EXAMPLE_UART_H
#define EXAMPLE_UART_H

#include <stdint.h>

#ifndef UART_BAUD
#define UART_BAUD 230400u
#endif
#define UART_TX_SIZE 512u /* powers of two */
#define UART_RX_SIZE 256u

/* Baud rate from the APB2 clock in Hz. */
void uart_init(uint32_t pclk2_hz);
/* 1 when the n bytes were queued, 0 when they did not fit (nothing queued). */
int uart_send(const uint8_t *p, uint32_t n);
/* The next received byte in *b: 1, or 0 when none is waiting. */
int uart_recv(uint8_t *b);
uint32_t uart_tx_dropped(void);
uint32_t uart_rx_overruns(void);

#endif /* EXAMPLE_UART_H */
