/*
 * startup.c - reset for the C vectors (tests/c/vectors.c) on
 * QEMU's Cortex-M boards (tests/test_cores.py): a vector table with the
 * initial stack pointer and the reset handler, .data copied, .bss zeroed,
 * the FPU enabled where the build uses it, newlib's semihosting I/O set up
 * (librdimon: stdio and files go to the host through QEMU), then main and
 * exit (semihosting SYS_EXIT ends QEMU with main's status).
 *
 * Test code: it is not part of csrc/.
 */
#include <stdint.h>
#include <stdlib.h>

extern uint32_t _sidata[], _sdata[], _edata[], _sbss[], _ebss[], _estack[];

int main(void);
void initialise_monitor_handles(void);
void Reset_Handler(void);
void Default_Handler(void);

/* The initial stack pointer, then the core's 15 exception vectors. */
typedef struct {
    uint32_t *initial_sp;
    void (*handler[15])(void);
} pf_core_vectors_t;

__attribute__((section(".isr_vector"), used)) const pf_core_vectors_t pf_core_vectors = {
    _estack,
    { Reset_Handler, Default_Handler, Default_Handler, Default_Handler, Default_Handler,
      Default_Handler, Default_Handler, Default_Handler, Default_Handler, Default_Handler,
      Default_Handler, Default_Handler, Default_Handler, Default_Handler, Default_Handler },
};

void Default_Handler(void)
{
    exit(99); /* a fault: end the run with a status the test reports */
}

void Reset_Handler(void)
{
    uint32_t *src = _sidata, *dst = _sdata;
    while (dst < _edata) {
        *dst++ = *src++;
    }
    for (dst = _sbss; dst < _ebss; ++dst) {
        *dst = 0u;
    }
#if defined(__ARM_FP)
    /* CPACR: full access to CP10 and CP11 (the FPU), then wait for it */
    *(volatile uint32_t *)0xE000ED88u |= 0xFu << 20;
    __asm volatile("dsb\n\tisb" ::: "memory");
#endif
    initialise_monitor_handles();
    exit(main());
}
