/*
 * startup.c - reset handler and vector table of the STM32F103 example.
 *
 * The table holds the initial stack pointer, the 15 Cortex-M3 system
 * exceptions and the 60 interrupts of the high-density STM32F103 (RM0008
 * table 63; the medium-density C8 / CB use the first 43 of them, the same
 * numbers). TIM2 and USART1 are used; everything else goes to
 * Default_Handler, which stops in a loop a debugger can see.
 */
#include <stdint.h>

/* Linker-script symbols: only their addresses mean anything. Declared as
 * arrays and compared as integers, since comparing pointers into different
 * objects is undefined in C. */
extern uint32_t _sidata[], _sdata[], _edata[], _sbss[], _ebss[], _estack[];

int main(void);
void Reset_Handler(void);
void Default_Handler(void);
void TIM2_IRQHandler(void);
void USART1_IRQHandler(void);
void HardFault_Handler(void);

void Default_Handler(void)
{
    for (;;) {
    }
}

/* A separate handler, so a fault is distinguishable from a stray interrupt. */
void HardFault_Handler(void)
{
    for (;;) {
    }
}

void Reset_Handler(void)
{
    uint32_t n_data = (uint32_t)(((uintptr_t)_edata - (uintptr_t)_sdata) / 4u);
    uint32_t n_bss = (uint32_t)(((uintptr_t)_ebss - (uintptr_t)_sbss) / 4u);
    uint32_t i;
    for (i = 0u; i < n_data; ++i) {
        _sdata[i] = _sidata[i];
    }
    for (i = 0u; i < n_bss; ++i) {
        _sbss[i] = 0u;
    }
    (void)main();
    for (;;) {
    }
}

typedef void (*vector_t)(void);

#define N_IRQ 60

/* ISO C forbids converting a data pointer to a function pointer, so the
 * initial stack pointer goes in through a union member of integer type. */
typedef union {
    vector_t fn;
    uint32_t *sp;
} vector_entry_t;

/* Every entry is filled: an unexpected interrupt lands in Default_Handler,
 * not at address 0. */
__attribute__((section(".isr_vector"), used))
const vector_entry_t g_vectors[16 + N_IRQ] = {
    {.sp = _estack},
    {.fn = Reset_Handler},
    {.fn = Default_Handler},   /* NMI */
    {.fn = HardFault_Handler},
    {.fn = Default_Handler},   /* MemManage */
    {.fn = Default_Handler},   /* BusFault */
    {.fn = Default_Handler},   /* UsageFault */
    {.fn = 0}, {.fn = 0}, {.fn = 0}, {.fn = 0}, /* reserved */
    {.fn = Default_Handler},   /* SVCall */
    {.fn = Default_Handler},   /* DebugMon */
    {.fn = 0},                 /* reserved */
    {.fn = Default_Handler},   /* PendSV */
    {.fn = Default_Handler},   /* SysTick */
    /* interrupts 0..59 (RM0008 table 63) */
    {.fn = Default_Handler},
    {.fn = Default_Handler},
    {.fn = Default_Handler},
    {.fn = Default_Handler},
    {.fn = Default_Handler},
    {.fn = Default_Handler},
    {.fn = Default_Handler},
    {.fn = Default_Handler},
    {.fn = Default_Handler},
    {.fn = Default_Handler},
    {.fn = Default_Handler},
    {.fn = Default_Handler},
    {.fn = Default_Handler},
    {.fn = Default_Handler},
    {.fn = Default_Handler},
    {.fn = Default_Handler},
    {.fn = Default_Handler},
    {.fn = Default_Handler},
    {.fn = Default_Handler},
    {.fn = Default_Handler},
    {.fn = Default_Handler},
    {.fn = Default_Handler},
    {.fn = Default_Handler},
    {.fn = Default_Handler},
    {.fn = Default_Handler},
    {.fn = Default_Handler},
    {.fn = Default_Handler},
    {.fn = Default_Handler},
    {.fn = TIM2_IRQHandler},  /* IRQ 28: TIM2 */
    {.fn = Default_Handler},
    {.fn = Default_Handler},
    {.fn = Default_Handler},
    {.fn = Default_Handler},
    {.fn = Default_Handler},
    {.fn = Default_Handler},
    {.fn = Default_Handler},
    {.fn = Default_Handler},
    {.fn = USART1_IRQHandler}, /* IRQ 37: USART1 */
    {.fn = Default_Handler},
    {.fn = Default_Handler},
    {.fn = Default_Handler},
    {.fn = Default_Handler},
    {.fn = Default_Handler},
    {.fn = Default_Handler},
    {.fn = Default_Handler},
    {.fn = Default_Handler},
    {.fn = Default_Handler},
    {.fn = Default_Handler},
    {.fn = Default_Handler},
    {.fn = Default_Handler},
    {.fn = Default_Handler},
    {.fn = Default_Handler},
    {.fn = Default_Handler},
    {.fn = Default_Handler},
    {.fn = Default_Handler},
    {.fn = Default_Handler},
    {.fn = Default_Handler},
    {.fn = Default_Handler},
    {.fn = Default_Handler},
    {.fn = Default_Handler},
};
