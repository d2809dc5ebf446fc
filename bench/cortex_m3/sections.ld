/* Section layout shared by every board script (the board script defines
 * MEMORY with regions FLASH and RAM). The stack grows down from the top of
 * RAM; startup.c paints it so the high-water mark can be read afterwards. */
ENTRY(Reset_Handler)

_stack_size = 0x2000;   /* 8 KB reserved (and painted) for the stack */

SECTIONS
{
    .isr_vector ORIGIN(FLASH) :
    {
        KEEP(*(.isr_vector))
    } > FLASH

    .text :
    {
        . = ALIGN(4);
        /* Entry points the host harness calls directly (m3run.py). */
        KEEP(*(.text.bench_*))
        KEEP(*(.rodata.bench_*))
        *(.text .text.*)
        *(.rodata .rodata.*)
        . = ALIGN(4);
    } > FLASH

    .ARM.exidx :
    {
        *(.ARM.exidx* .gnu.linkonce.armexidx.*)
    } > FLASH

    _sidata = LOADADDR(.data);

    .data :
    {
        . = ALIGN(4);
        _sdata = .;
        *(.data .data.*)
        . = ALIGN(4);
        _edata = .;
    } > RAM AT > FLASH

    .bss (NOLOAD) :
    {
        . = ALIGN(4);
        _sbss = .;
        *(.bss .bss.* COMMON)
        . = ALIGN(4);
        _ebss = .;
    } > RAM

    _estack = ORIGIN(RAM) + LENGTH(RAM);
    _sstack = _estack - _stack_size;
    ASSERT(_ebss <= _sstack, "RAM overflow: .data + .bss collide with the stack")

    /DISCARD/ : { *(.ARM.attributes.dummy) }
}
