/*
 * uart.c - USART1, interrupt driven (RM0008 27.3).
 *
 * Single producer, single consumer rings: the interrupt is the only writer
 * of rx_head and tx_tail, the rest of the program the only writer of
 * rx_tail and tx_head. uart_send() masks interrupts while it fills the
 * transmit ring, since both the timer interrupt and the main loop send.
 */
#include "uart.h"

#include "stm32f103.h"

static volatile uint8_t s_tx[UART_TX_SIZE];
static volatile uint8_t s_rx[UART_RX_SIZE];
static volatile uint32_t s_tx_head, s_tx_tail, s_rx_head, s_rx_tail;
static volatile uint32_t s_tx_dropped, s_rx_overruns;

void uart_init(uint32_t pclk2_hz)
{
    RCC_APB2ENR |= RCC_APB2ENR_IOPAEN | RCC_APB2ENR_USART1EN;
    /* PA9: alternate-function push-pull, 50 MHz (CNF 10, MODE 11); PA10:
     * input with pull-up (CNF 10, MODE 00, ODR 1), so an unconnected RX
     * line idles high instead of reading noise */
    GPIOA_CRH = (GPIOA_CRH & ~(0xFFu << 4)) | (0xBu << 4) | (0x8u << 8);
    GPIOA_ODR |= 1u << 10;
    /* 16x oversampling: BRR = f / baud, rounded */
    USART1_BRR = (pclk2_hz + UART_BAUD / 2u) / UART_BAUD;
    USART1_CR1 = USART_CR1_UE | USART_CR1_TE | USART_CR1_RE | USART_CR1_RXNEIE;
    NVIC_ISER1 = 1u << (USART1_IRQN - 32u);
}

int uart_send(const uint8_t *p, uint32_t n)
{
    uint32_t i, head, primask;
    int ok = 0;
    /* mask interrupts, and restore the caller's mask (it may be an interrupt) */
    __asm__ volatile("mrs %0, primask\n\tcpsid i" : "=r"(primask) :: "memory");
    head = s_tx_head;
    if (n <= UART_TX_SIZE - 1u - ((head - s_tx_tail) & (UART_TX_SIZE - 1u))) {
        for (i = 0u; i < n; ++i) {
            s_tx[(head + i) & (UART_TX_SIZE - 1u)] = p[i];
        }
        s_tx_head = (head + n) & (UART_TX_SIZE - 1u);
        USART1_CR1 |= USART_CR1_TXEIE;
        ok = 1;
    } else {
        s_tx_dropped++;
    }
    __asm__ volatile("msr primask, %0" :: "r"(primask) : "memory");
    return ok;
}

int uart_recv(uint8_t *b)
{
    uint32_t tail = s_rx_tail;
    if (tail == s_rx_head) {
        return 0;
    }
    *b = s_rx[tail];
    s_rx_tail = (tail + 1u) & (UART_RX_SIZE - 1u);
    return 1;
}

uint32_t uart_tx_dropped(void)
{
    return s_tx_dropped;
}

uint32_t uart_rx_overruns(void)
{
    return s_rx_overruns;
}

void USART1_IRQHandler(void)
{
    uint32_t sr = USART1_SR;
    if ((sr & (USART_SR_RXNE | USART_SR_ORE)) != 0u) {
        /* reading DR after SR clears RXNE and ORE */
        uint8_t b = (uint8_t)USART1_DR;
        uint32_t next = (s_rx_head + 1u) & (UART_RX_SIZE - 1u);
        if ((sr & USART_SR_ORE) != 0u) {
            s_rx_overruns++;
        }
        if (next != s_rx_tail) {
            s_rx[s_rx_head] = b;
            s_rx_head = next;
        } else {
            s_rx_overruns++;
        }
    }
    if ((sr & USART_SR_TXE) != 0u && (USART1_CR1 & USART_CR1_TXEIE) != 0u) {
        if (s_tx_tail != s_tx_head) {
            USART1_DR = s_tx[s_tx_tail];
            s_tx_tail = (s_tx_tail + 1u) & (UART_TX_SIZE - 1u);
        } else {
            USART1_CR1 &= ~USART_CR1_TXEIE;
        }
    }
}
