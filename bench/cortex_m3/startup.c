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

/* Linker symbols (sections.ld), declared as arrays: only their addresses
 * mean anything. */
extern uint32_t _sidata[], _sdata[], _edata[], _sbss[], _ebss[], _sstack[], _estack[];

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
    _estack,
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
    /* Lengths from the linker symbols' addresses as integers: comparing
     * pointers to different objects is undefined in C. */
    uint32_t n_data = (uint32_t)(((uintptr_t)_edata - (uintptr_t)_sdata) / 4u);
    uint32_t n_bss = (uint32_t)(((uintptr_t)_ebss - (uintptr_t)_sbss) / 4u);
    uint32_t i, n_paint, sp;

    for (i = 0u; i < n_data; ++i) {
        _sdata[i] = _sidata[i];
    }
    for (i = 0u; i < n_bss; ++i) {
        _sbss[i] = 0u;
    }
    /* Paint the stack below the current frame (64 bytes of margin for this
     * function's own frame), for the high-water mark. */
    __asm volatile("mov %0, sp" : "=r"(sp));
    n_paint = (sp - 64u - (uint32_t)(uintptr_t)_sstack) / 4u;
    for (i = 0u; i < n_paint; ++i) {
        _sstack[i] = PF_BENCH_STACK_PAINT;
    }
    (void)main();
    bench_halt();
}
