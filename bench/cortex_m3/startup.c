/*
 * startup.c - vector table and reset handler for the STM32F103ZET6 (and the
 * same objects linked for QEMU's mps2-an385). No HAL, no CMSIS: the reset
 * handler copies .data from flash, zeroes .bss, paints the stack so its
 * high-water mark can be read afterwards, and calls main.
 *
 * The clock is left at the reset default (8 MHz HSI); the benchmark counts
 * instructions, and cycle figures come from the timing model in m3timing.py.
 */
#include <stdint.h>

#include "bench.h"

extern uint32_t _sidata, _sdata, _edata, _sbss, _ebss, _sstack, _estack;

int main(void);
void Reset_Handler(void);
void Default_Handler(void);

/* Core exceptions 1..15 plus the 60 interrupts of a high-density STM32F10x
 * (RM0008, vector table). Every one but reset parks in Default_Handler. */
#define PF_BENCH_N_HANDLERS (15 + 60)

typedef struct {
    uint32_t *initial_sp;
    void (*handler[PF_BENCH_N_HANDLERS])(void);
} pf_vector_table_t;

__attribute__((section(".isr_vector"), used)) const pf_vector_table_t pf_vector_table = {
    &_estack,
    {
        Reset_Handler,   Default_Handler, Default_Handler, Default_Handler, Default_Handler,
        Default_Handler, Default_Handler, Default_Handler, Default_Handler, Default_Handler,
        Default_Handler, Default_Handler, Default_Handler, Default_Handler, Default_Handler,
        Default_Handler, Default_Handler, Default_Handler, Default_Handler, Default_Handler,
        Default_Handler, Default_Handler, Default_Handler, Default_Handler, Default_Handler,
        Default_Handler, Default_Handler, Default_Handler, Default_Handler, Default_Handler,
        Default_Handler, Default_Handler, Default_Handler, Default_Handler, Default_Handler,
        Default_Handler, Default_Handler, Default_Handler, Default_Handler, Default_Handler,
        Default_Handler, Default_Handler, Default_Handler, Default_Handler, Default_Handler,
        Default_Handler, Default_Handler, Default_Handler, Default_Handler, Default_Handler,
        Default_Handler, Default_Handler, Default_Handler, Default_Handler, Default_Handler,
        Default_Handler, Default_Handler, Default_Handler, Default_Handler, Default_Handler,
        Default_Handler, Default_Handler, Default_Handler, Default_Handler, Default_Handler,
        Default_Handler, Default_Handler, Default_Handler, Default_Handler, Default_Handler,
        Default_Handler, Default_Handler, Default_Handler, Default_Handler, Default_Handler,
    },
};

void Default_Handler(void)
{
    for (;;) {
    }
}

void Reset_Handler(void)
{
    uint32_t *src = &_sidata;
    uint32_t *dst;
    uint32_t *sp;

    for (dst = &_sdata; dst < &_edata; ++dst) {
        *dst = *src++;
    }
    for (dst = &_sbss; dst < &_ebss; ++dst) {
        *dst = 0u;
    }
    /* Paint the stack below the current frame (keep 64 bytes of margin for
     * this function's own frame). */
    __asm volatile("mov %0, sp" : "=r"(sp));
    for (dst = &_sstack; dst < sp - 16; ++dst) {
        *dst = PF_BENCH_STACK_PAINT;
    }
    (void)main();
    bench_halt();
}
