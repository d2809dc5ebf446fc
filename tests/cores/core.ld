/* Memory of the emulated board, given by the test with --defsym:
 * FLASH_ORIGIN, FLASH_LENGTH, RAM_ORIGIN, RAM_LENGTH. The heap (newlib's
 * malloc, librdimon's _sbrk) runs from `end` up to the stack. */
MEMORY
{
    FLASH (rx)  : ORIGIN = FLASH_ORIGIN, LENGTH = FLASH_LENGTH
    RAM   (rwx) : ORIGIN = RAM_ORIGIN, LENGTH = RAM_LENGTH
}
ENTRY(Reset_Handler)
_stack_size = 0x1000;

SECTIONS
{
    .isr_vector ORIGIN(FLASH) : { KEEP(*(.isr_vector)) } > FLASH
    .text : { *(.text .text.*) *(.rodata .rodata.*) . = ALIGN(4); } > FLASH
    .ARM.exidx : { *(.ARM.exidx* .gnu.linkonce.armexidx.*) } > FLASH
    .init_array : { KEEP(*(.init_array*)) } > FLASH
    .fini_array : { KEEP(*(.fini_array*)) } > FLASH
    _sidata = LOADADDR(.data);
    .data : { . = ALIGN(4); _sdata = .; *(.data .data.*) . = ALIGN(4); _edata = .; } > RAM AT > FLASH
    .bss (NOLOAD) : { . = ALIGN(4); _sbss = .; *(.bss .bss.* COMMON) . = ALIGN(4); _ebss = .; } > RAM
    end = _ebss;
    _end = _ebss;
    _estack = ORIGIN(RAM) + LENGTH(RAM);
    __stack = _estack;
    ASSERT(_ebss + _stack_size <= _estack, "RAM overflow: .data + .bss collide with the stack")
}
